"""Design files: schema, overrides, and one-line errors for bad input (API and CLI)."""
import pytest

import safegrasp as sg
from safegrasp.design.design import parse_set, design_from_dict
from conftest import DESIGNS, run_cli

PAPER = DESIGNS / "paper_stationary.toml"


def test_shipped_designs_load():
    for p in sorted(DESIGNS.glob("*.toml")):
        d = sg.load_design(p)
        assert d.sim.n_steps >= 1


def test_paper_design_values():
    d = sg.load_design(PAPER)
    assert (d.object.mass, d.object.inertia, d.object.com_offset) == (1.0, 0.006, 0.001)
    assert (d.contact.width, d.contact.friction, d.contact.stiffness) == (0.2, 0.4, 1e4)
    assert (d.controller.k_N, d.controller.k_mu, d.controller.v) == (0.75, 1.0, 0.225)


def test_overrides_api_and_replace():
    d = sg.load_design(PAPER, overrides={"object.com_offset": 0.002})
    assert d.object.com_offset == 0.002
    d2 = d.replace({"controller.kind": "constant", "controller.normal_force": 13.0})
    assert d2.controller.kind == "constant" and d.controller.kind == "force"
    assert sg.load_design(PAPER).object.com_offset == 0.001


@pytest.mark.parametrize("text,key,value", [
    ("object.com_offset=0.002", "object.com_offset", 0.002),
    ("uncertainty.com_offset=[0, 0.005]", "uncertainty.com_offset", [0, 0.005]),
    ("controller.kind=constant", "controller.kind", "constant"),
    ('controller.kind="constant"', "controller.kind", "constant"),
    ("sim.dt=1e-4", "sim.dt", 1e-4),
])
def test_parse_set(text, key, value):
    assert parse_set(text) == (key, value)


BAD = [
    ("object.mass=-1", "object.mass", "-1", "> 0"),
    ("object.mass=0", "object.mass", "0", "> 0"),
    ("object.inertia=0", "object.inertia", "0", "> 0"),
    ("contact.width=-0.2", "contact.width", "-0.2", "> 0"),
    ("contact.friction=0", "contact.friction", "0", "> 0"),
    ("object.com_offset=0.1", "object.com_offset", "0.1", "width/2"),
    ("object.com_offset=-0.15", "object.com_offset", "-0.15", "width/2"),
    ("sim.dt=0", "sim.dt", "0", "> 0"),
    ("sim.dt=1.0", "sim.dt", "1.0", "sim.duration"),
    ("uncertainty.mass=[1.2, 0.8]", "uncertainty.mass", "[1.2, 0.8]", "lo <= hi"),
    ("uncertainty.friction=[0.5]", "uncertainty.friction", "[0.5]", "[lo, hi]"),
    ("object.mas=1", "object.mas", "1", "allowed keys are mass, inertia, com_offset"),
    ("objekt.mass=1", "objekt.mass", "1", "allowed sections"),
    ("object.mass=heavy", "object.mass", '"heavy"', "number"),
    ("object.mass=true", "object.mass", "true", "number"),
    ("controller.kind=pid", "controller.kind", '"pid"', '"force", "limit_surface", "constant"'),
    ("controller.k_N=-0.75", "controller.k_N", "-0.75", "paper prints"),
    ("controller.rate=3333", "controller.rate", "3333", "multiple of sim.dt"),
    ("motion.kind=velocity_step", "motion.step_time", "(missing)", "velocity_step"),
    ("nonsense", "nonsense", "?", "section.key=value"),
    ("object.mass=", "object.mass", "(empty)", "value"),
]


@pytest.mark.parametrize("setting,key,value,allowed", BAD)
def test_bad_input_api(setting, key, value, allowed):
    with pytest.raises(sg.DesignError) as e:
        k, v = parse_set(setting)
        sg.load_design(PAPER, {k: v})
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(key) or f"{key} " in msg, msg
    assert value in msg and allowed in msg, msg


@pytest.mark.parametrize("setting,key,value,allowed", BAD[::3])
def test_bad_input_cli_exit_2_one_line(setting, key, value, allowed):
    p = run_cli("simulate", PAPER, "--set", setting, "--json")
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr
    assert key in lines[0] and value in lines[0] and allowed in lines[0]


def test_missing_file_and_malformed_toml(tmp_path):
    p = run_cli("simulate", tmp_path / "nope.toml")
    assert p.returncode == 2 and "no such file" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    bad = tmp_path / "bad.toml"
    bad.write_text("[object]\nmass = = 1\n")
    p = run_cli("bound", bad, "--json")
    assert p.returncode == 2 and "malformed TOML" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    with pytest.raises(sg.DesignError, match="malformed TOML"):
        sg.load_design(bad)


def test_unknown_section_and_required_keys():
    with pytest.raises(sg.DesignError, match=r"\[gripper\]"):
        design_from_dict({"gripper": {"x": 1}})
    doc = {"object": {"mass": 1, "inertia": 0.01}, "contact": {"width": 0.1, "friction": 0.5, "stiffness": 1e4},
           "controller": {"kind": "constant"}, "sim": {"duration": 1, "dt": 0.01}}
    with pytest.raises(sg.DesignError, match=r"controller.normal_force = \(missing\)"):
        design_from_dict(doc)


def test_toml_roundtrip(tmp_path):
    d = sg.load_design(PAPER, {"object.com_offset": -0.002})
    p = tmp_path / "x.toml"
    p.write_text(d.to_toml("made by a test"))
    d2 = sg.load_design(p)
    assert d2.values == d.values


def test_schema_documented():
    from safegrasp.design.schema import SCHEMA
    doc = (DESIGNS / "README.md").read_text()
    for sec, fields in SCHEMA.items():
        assert f"## [{sec}]" in doc, sec
        for k in fields:
            assert f"| `{k}` |" in doc, f"{sec}.{k} not documented in designs/README.md"
