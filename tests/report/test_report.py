"""The report: every file written, self-contained HTML, data.json equal to the API, atomic output."""
from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import safegrasp as sg
from safegrasp.bounds.static import static_bounds
from safegrasp.cli import main
from safegrasp.physics.contact import n_min
from safegrasp.report.build import build_report
from safegrasp.report.blocks import merge_data, Section, Table, Text, markdown_text, markdown_cell, render_html, render_markdown
from safegrasp.report.variants import final_critical_offset
from safegrasp.report.sections.designs import section_designs
from safegrasp.report.sections.findings import section_findings
from safegrasp.report.sections.offsets import section_offsets
from safegrasp.report.sections.reproduction import section_reproduction

ROOT = Path(__file__).resolve().parents[2]
STAT = str(ROOT / "designs" / "paper_stationary.toml")
MOVE = str(ROOT / "designs" / "paper_moving.toml")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    """The README's command in quick mode, through the CLI."""
    out = tmp_path_factory.mktemp("rep") / "paper"
    rc = main(["report", STAT, MOVE, "-o", str(out), "--quick", "--json"])
    assert rc == 0
    return out


def _snapshot(d: Path) -> dict:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("src", "href"):
                self.refs.append((tag, k, v))


# --------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------

def test_quick_report_writes_every_file(quick_report):
    out = quick_report
    for name in ("index.html", "report.md", "data.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0
    md = (out / "report.md").read_text()
    figs = re.findall(r"\]\(figures/([\w.-]+)\.png\)", md)
    # paper Fig 4, one history per design, the limit set, offset study and mass map per design
    # velocity, 2 histories, limit set, 2 x (offsets, mass map), 2 bounds, estimator bias, tuning validation,
    # beyond the set (one per design and the reflex's N(t)), verification (worst run and margins per design)
    assert len(figs) == 1 + 2 + 1 + 2 * 2 + 2 + 1 + 1 + (2 + 1) + 2 * 2
    for f in figs:
        png = (out / "figures" / f"{f}.png").read_bytes()
        assert png.startswith(PNG_MAGIC)
        svg = (out / "figures" / f"{f}.svg").read_text()
        assert "<svg" in svg and svg.rstrip().endswith("</svg>")
    # nothing else lies around (no temp files of the atomic writes)
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        [f"{f}.png" for f in figs] + [f"{f}.svg" for f in figs])
    assert not list(out.parent.glob(".paper.*"))


def test_html_is_self_contained(quick_report):
    page = (quick_report / "index.html").read_text()
    assert "http://" not in page and "https://" not in page
    p = _Refs()
    p.feed(page)
    imgs = [v for tag, k, v in p.refs if tag == "img"]
    assert len(imgs) == 19      # every figure of report.md (test_quick_report_writes_every_file)
    for v in imgs:
        assert v.startswith("data:image/png;base64,")
        assert base64.b64decode(v.split(",", 1)[1]).startswith(PNG_MAGIC)
    # links are internal anchors only, and each points at a section that exists
    for tag, k, v in p.refs:
        if tag == "a":
            assert v.startswith("#") and f'id="{v[1:]}"' in page
    assert "<style>" in page and "<link" not in page and "<script" not in page


def test_data_json_keys_and_strictness(quick_report):
    text = (quick_report / "data.json").read_text()
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    for key in ("runs", "critical", "bounds", "findings", "designs", "offset_study"):
        assert key in data
    assert data["quick"] is True
    assert {"design", "controller", "summary"} <= set(data["runs"][0])
    # each design is run with each controller
    pairs = {(r["design"], r["controller"]) for r in data["runs"]}
    every = {(d, k) for d in ("paper_stationary", "paper_moving") for k in ("force", "limit_surface", "constant",
                                                                             "tuned")}
    assert every <= pairs
    # besides: the section beyond the set's N(t) of the reflex catching a slip, the preview law on the first
    # design's object with a friction below its declared set
    extra = [r for r in data["runs"] if (r["design"], r["controller"]) not in every]
    assert len(extra) == 1 and extra[0]["controller"] == "preview" and extra[0]["design"] == "paper_stationary"
    assert extra[0]["overrides"]["contact.friction"] < 0.35
    for key in ("bounds_vs_controllers", "tuning", "linear_analysis", "estimator_study"):
        assert key in data
    assert set(data["critical"]) == {"force", "limit_surface", "constant", "preview"}
    # the preview law's settled force follows its online estimates: no closed-form critical offset
    assert data["critical"]["preview"]["analytic"] is None and "simulated" not in data["critical"]["preview"]
    assert all(isinstance(f, str) and re.search(r"\d", f) for f in data["findings"])


# --------------------------------------------------------------------------
# the numbers equal a direct API call
# --------------------------------------------------------------------------

def _run(data, design, controller):
    (r,) = [r for r in data["runs"] if r["design"] == design and r["controller"] == controller]
    return r


def test_runs_equal_simulate(quick_report):
    data = json.loads((quick_report / "data.json").read_text())
    for path in (STAT, MOVE):
        d = sg.load_design(path)
        s = sg.simulate(d).summary()
        r = _run(data, d.name, d.controller.kind)
        assert r["overrides"] == {}
        assert r["summary"]["final_normal_force"] == s["final_normal_force"]
        assert r["summary"] == json.loads(json.dumps(s))
    # a variant: the limit-surface law with the same gains
    d = sg.load_design(STAT).replace({"controller.kind": "limit_surface"})
    assert _run(data, "paper_stationary", "limit_surface")["summary"]["final_normal_force"] == \
        sg.simulate(d).summary()["final_normal_force"]


def test_bounds_equal_static_bounds(quick_report):
    data = json.loads((quick_report / "data.json").read_text())
    for path in (STAT, MOVE):
        d = sg.load_design(path)
        static = {k: v for k, v in data["bounds"][d.name].items() if k != "trajectory"}
        assert static == json.loads(json.dumps(static_bounds(d).summary()))
        # the trajectory bound of a design with constant acceleration is N_min everywhere (closed form)
        tr = data["bounds"][d.name]["trajectory"]
        assert tr["status"] == "optimal"
        assert tr["mean_normal_force"] == pytest.approx(static_bounds(d).n_min_static, rel=1e-6)


def test_controllers_against_bound_match_simulate(quick_report):
    data = json.loads((quick_report / "data.json").read_text())
    d = sg.load_design(STAT)
    rows = {r["controller"]: r for r in data["bounds_vs_controllers"][d.name]["controllers"]}
    s = sg.simulate(d).summary()
    lb = data["bounds"][d.name]["trajectory"]["mean_normal_force"]
    assert rows["force"]["mean_normal_force"] == s["mean_normal_force"]
    assert rows["force"]["mean_ratio"] == pytest.approx(s["mean_normal_force"] / lb, rel=1e-12)
    # the tuned run is the design with the tuned gains, simulated exactly
    t = data["tuning"]
    dt = d.replace({"controller.kind": "force", **{f"controller.{k}": v for k, v in t["gains"].items()}})
    assert rows["tuned"]["mean_normal_force"] == sg.simulate(dt).summary()["mean_normal_force"]


def test_simulated_critical_offset_beside_analytic(quick_report):
    data = json.loads((quick_report / "data.json").read_text())
    cf = data["critical"]["force"]
    lo, hi = cf["bracket"]
    assert lo <= cf["simulated"] <= hi and hi - lo <= 1.01e-6
    # a finite run stops holding at or a little before the settled-force closed form
    assert 0.9 * cf["analytic"] <= cf["simulated"] <= cf["analytic"] * (1 + 1e-9)
    d = sg.load_design(STAT)
    assert sg.simulate(d.replace({"object.com_offset": lo})).summary()["held"]
    assert not sg.simulate(d.replace({"object.com_offset": hi})).summary()["held"]


def test_critical_offset_matches_an_independent_closed_form(quick_report):
    data = json.loads((quick_report / "data.json").read_text())
    d = sg.load_design(STAT)
    m, mu, b, g = d.object.mass, d.contact.friction, d.contact.width, d.sim.gravity
    F = m * g / 2
    # paper law: N* = k_mu*F/mu + v/k_N does not depend on c; invert N_min(c) = (F/mu)*(q + sqrt(1 + q^2))
    Ns = d.controller.k_mu * F / mu + d.controller.v / d.controller.k_N
    r = Ns * mu / F
    c_force = (r * r - 1) / (2 * r) * b / 2
    assert data["critical"]["force"]["analytic"] == pytest.approx(c_force, rel=1e-12)
    assert n_min(0.0, c_force, m, mu, b, g) == pytest.approx(Ns, rel=1e-12)
    # the limit-surface law with k_mu >= 1 asks for at least N_min: no critical offset
    assert data["critical"]["limit_surface"]["analytic"] is None
    # constant grip at 1.05*N_min(c nominal)
    Nc = 1.05 * n_min(0.0, d.object.com_offset, m, mu, b, g)
    r = Nc * mu / F
    assert data["critical"]["constant"]["analytic"] == pytest.approx((r * r - 1) / (2 * r) * b / 2, rel=1e-12)


def test_offset_study_agrees_with_the_closed_form(quick_report):
    """No grip may hold beyond its critical offset; every grip holds at c = 0."""
    data = json.loads((quick_report / "data.json").read_text())
    for name, st in data["offset_study"].items():
        c = np.abs(np.array(st["c"]))
        for kind, v in st["controllers"].items():
            cc = v["critical_analytic"]
            held = np.array(v["held"])
            assert held[c == 0].all(), (name, kind)
            if cc is not None:
                assert not held[c > cc].any(), (name, kind)
                assert (~held[c > cc]).any()  # the grid reaches past the critical offset
            assert v["held_beyond_critical"] == []


def test_findings_carry_the_computed_numbers(quick_report):
    data = json.loads((quick_report / "data.json").read_text())
    d = sg.load_design(STAT)
    s = sg.simulate(d).summary()
    nmin = n_min(0.0, d.object.com_offset, d.object.mass, d.contact.friction, d.contact.width)
    (f,) = [f for f in data["findings"] if "minimum necessary normal force" in f and "settles at" in f]
    assert f"{s['final_normal_force']:.6g} N" in f and f"{nmin:.6g} N" in f
    assert f"{(s['final_normal_force'] / nmin - 1) * 100:.3g}%" in f
    (f,) = [f for f in data["findings"] if "robust in presence of mass" in f and "any mass up to" in f]
    m_crit = data["mass_robustness"]["paper_stationary"]["critical_mass_nominal_offset"]
    assert f"{m_crit:.4g} kg" in f


def test_markdown_mirrors_the_data(quick_report):
    md = (quick_report / "report.md").read_text()
    data = json.loads((quick_report / "data.json").read_text())
    assert "k_N = -0.75" in md and "eq 9 is right" in md
    for f in data["findings"]:
        text = f.split("Toolkit: ", 1)[-1]
        assert markdown_text(text) in md or markdown_cell(text) in md


# --------------------------------------------------------------------------
# a different design: no paper assumptions baked in
# --------------------------------------------------------------------------

def test_other_design_builds(tmp_path):
    doc = {"object": {"mass": 0.5, "inertia": 0.002, "com_offset": -0.003},
           "contact": {"width": 0.1, "friction": 0.6, "stiffness": 5e3},
           "motion": {"kind": "profile", "segments": [[0.03, 0.0], [0.02, 3.0]]},
           "controller": {"kind": "limit_surface", "k_N": 0.5, "k_mu": 1.2, "v": 0.1, "rate": 2000.0},
           "estimator": {"kind": "limit_surface"},
           "uncertainty": {"com_offset": [-0.004, 0.002], "mass": [0.4, 0.6]},
           "sim": {"duration": 0.08, "dt": 2e-5}}
    d = sg.design_from_dict(doc, name="other")
    # The sections whose numbers are checked here (design table and derived closed forms, the runs, the
    # offset study's analytic critical offsets) and the findings: build_report's default section list runs
    # end to end on every shipped design in tests/workflow/test_every_design.py (report-all-designs) and on
    # the paper's designs above; this test is about paper assumptions in those numbers (31 s -> 9 s).
    res = build_report([d], tmp_path / "r", quick=True, progress=False,
                       sections=[section_designs, section_reproduction, section_offsets, section_findings])
    data = res.data
    assert (tmp_path / "r" / "index.html").is_file()
    assert _run(data, "other", "limit_surface")["summary"] == json.loads(json.dumps(sg.simulate(d).summary()))
    assert data["critical"]["limit_surface"]["analytic"] is None
    # the ramp closed form needs k_mu = 1: not drawn, not claimed
    assert data["derived"]["other"]["ramp_stop_time"] is None
    assert "ramp_stop_time" not in data["reproduction"]["other"]["closed_forms"]
    # constant grip at 1.05*N_min of the final (constant-velocity) phase
    assert final_critical_offset(d.replace({"controller.kind": "constant", "controller.normal_force": 1.05 * n_min(
        0.0, -0.003, 0.5, 0.6, 0.1)}))[0] == pytest.approx(data["critical"]["constant"]["analytic"], rel=1e-12)
    assert res.summary()["files"][:3] == ["index.html", "report.md", "data.json"]


# --------------------------------------------------------------------------
# atomicity and errors
# --------------------------------------------------------------------------

def test_failed_build_leaves_previous_report(tmp_path):
    out = tmp_path / "rep"
    build_report([STAT], out, quick=True, progress=False, sections=[section_designs])
    before = _snapshot(out)
    assert "index.html" in before

    # a bad design path: refused before anything is touched
    with pytest.raises(sg.DesignError, match="no such file"):
        build_report([STAT, str(tmp_path / "missing.toml")], out, quick=True, progress=False)
    assert _snapshot(out) == before

    # a section that fails after others have drawn and rendered
    def broken(ctx):
        raise RuntimeError("section failed")

    with pytest.raises(RuntimeError, match="section failed"):
        build_report([STAT], out, quick=True, progress=False, sections=[section_designs, broken])
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # no half-built directory left


def test_write_failure_inside_the_directory_is_atomic(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    build_report([STAT], out, quick=True, progress=False, sections=[section_designs])
    before = _snapshot(out)
    import safegrasp.report.build as rep

    def fail(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rep, "atomic_write_json", fail)
    with pytest.raises(OSError):
        build_report([MOVE], out, quick=True, progress=False, sections=[section_designs])
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_cli_bad_design_is_one_line_exit_2(tmp_path, capsys):
    rc = main(["report", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "r"), "--quick"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "nope.toml" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


# --------------------------------------------------------------------------
# the building blocks
# --------------------------------------------------------------------------

def test_blocks_render_and_escape():
    s = Section("x", "A <title>", [Text("a `k*|F|` and **bold** <b> k*k_N*T_s"),
                                   Table(["q", "v"], [["|c|", "1 mm"]])])
    md = render_markdown("T", [], [s])
    assert "| \\|c\\| | 1 mm |" in md and "`k*|F|`" in md
    assert "**bold**" in md and "k\\*k_N\\*T_s" in md  # a literal star, never emphasis
    page = render_html("T", [], [s], {})
    assert "<code>k*|F|</code>" in page and "<strong>bold</strong>" in page and "&lt;b&gt;" in page
    assert "A &lt;title&gt;" in page


def test_merge_refuses_a_clash():
    d = {"critical": {"force": {"analytic": 1.0}}}
    merge_data(d, {"critical": {"force": {"simulated": 2.0}}})
    assert d == {"critical": {"force": {"analytic": 1.0, "simulated": 2.0}}}
    with pytest.raises(ValueError, match="critical.force.analytic"):
        merge_data(d, {"critical": {"force": {"analytic": 3.0}}})


def test_figures_are_reproducible():
    from safegrasp.plotting import figures
    t = np.linspace(0.001, 0.1, 50)
    a = figures.render(figures.velocity_profile([("d", t, 0.1 * (t > 0.05))]), "v")
    b = figures.render(figures.velocity_profile([("d", t, 0.1 * (t > 0.05))]), "v")
    assert a.png == b.png and a.svg == b.svg
    assert "<dc:date>" not in a.svg
