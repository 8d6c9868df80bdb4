"""The preview law: its envelope, its online estimates, its probe, its inputs; the crush limit in tuning."""

import numpy as np
import pytest

import safegrasp as sg
from safegrasp.physics.contact import n_min
from safegrasp.physics.preview import envelope, holding_factor

from conftest import DESIGNS, run_cli

GRIPPER = DESIGNS / "gripper_1khz.toml"
PREVIEW = {"controller.kind": "preview", "controller.horizon": 0.3, "controller.k_N": 0.015,
           "controller.k_mu": 1.0, "controller.v": 0.005, "estimator.kind": "limit_surface",
           "estimator.com": "moment"}


def test_envelope_is_the_forward_rate_limited_envelope_of_the_requirement():
    seg_t = np.array([0.0, 0.1, 0.35, 0.65, 0.9, 1.0])
    seg_a = np.array([0.0, 2.0, 0.0, -2.0, 0.0, 0.0])
    seg_v = np.concatenate([[0.0], np.cumsum(seg_a[:-1] * np.diff(seg_t))])
    m, c, mu, b, g, R = 1.2, 0.004, 0.35, 0.2, 9.81, 500.0
    t = np.linspace(0.0, 0.99, 991)
    fine = np.linspace(0.0, 1.5, 150001)
    a_f = seg_a[np.searchsorted(seg_t, fine, side="right") - 1]
    r_f = 0.5 * m * np.abs(g + a_f) / mu * holding_factor(c, b)
    for H, lead in ((0.3, 0.0), (0.05, 2e-3), (2.0, 0.0)):
        E = np.array([envelope(x, H, seg_t, seg_v, seg_a, 1.0, m, c, mu, b, g, 0.0, R, lead) for x in t])
        brute = np.array([np.max((r_f - R * np.maximum(0.0, fine - x - lead))[(fine >= x) & (fine <= x + H)])
                          for x in t])
        assert np.max(np.abs(E - brute)) <= R * 1e-5 + 1e-9
    # with full knowledge the requirement of a segment is N_min itself
    assert envelope(0.2, 0.01, seg_t, seg_v, seg_a, 1.0, m, c, mu, b, g, 0.0, R, 0.0) == pytest.approx(
        n_min(2.0, c, m, mu, b, g), rel=1e-12)


@pytest.mark.parametrize("c", [-0.005, -0.0025, 0.0, 0.001, 0.0025, 0.005])
def test_com_estimate_converges_within_02mm_within_02s_of_the_first_stick(c):
    for extra in ({}, {"object.mass": 0.85, "contact.friction": 0.44}, {"object.mass": 1.2, "contact.friction": 0.36}):
        d = sg.load_design(GRIPPER, {**PREVIEW, "object.com_offset": c, **extra})
        r = sg.simulate(d)
        stuck = np.flatnonzero(r.mode <= 2)
        t0 = r.t[stuck[0]]
        late = r.t >= t0 + 0.2
        assert np.max(np.abs(r.c_hat[late] - c)) <= 2e-4, (c, extra)
        assert r.summary()["held"]


def test_probe_finds_the_friction_at_rest_and_the_law_then_holds_near_the_bound():
    d = sg.load_design(GRIPPER, {**PREVIEW, "controller.probe": 100.0})
    for mu in (0.36, 0.4, 0.44):
        r0 = sg.simulate(d.replace({"contact.friction": mu, "controller.probe": 0.0}))
        r1 = sg.simulate(d.replace({"contact.friction": mu}))
        s0, s1 = r0.summary(), r1.summary()
        assert s0["held"] and s1["held"] and s1["max_abs_slip"] < 5e-4
        # without the probe it holds what the highest friction it has seen in stick needs (about 0.393 on this
        # lift); with it, what this friction needs: less once mu lies above that, never materially more
        assert s1["final_normal_force"] <= s0["final_normal_force"] * (1.0 + 1e-3)
        if mu >= 0.4:
            assert s1["final_normal_force"] < s0["final_normal_force"] - 0.1
        assert r1.mu_hat[-1] == pytest.approx(mu, rel=0.03)
        # at rest the law settles at its envelope plus the paper's offset v/k_N (docs/physics.md section 4)
        settled = n_min(0.0, 0.001, 1.0, mu, 0.2) + d.controller.v / d.controller.k_N
        assert s1["final_normal_force"] == pytest.approx(settled, rel=0.01)


def test_preview_preloads_before_an_ideal_velocity_step():
    # a drive that raises the grip at most R = k*max_speed = 500 N/s must start ~13 ms ahead of the step at 0.1 s
    d = sg.load_design(DESIGNS / "paper_moving.toml", {**PREVIEW, "controller.k_N": 0.5, "controller.v": 0.05,
                                                       "controller.horizon": 0.05, "estimator.com": "worst_case",
                                                       "actuator.max_speed": 0.05,
                                                       "actuator.initial_normal_force": 13.0})
    r = sg.simulate(d)
    at = lambda s: r.N[np.searchsorted(r.t, s)]          # noqa: E731
    hold, need = at(0.05), at(0.1)                       # the grip of the rest, and the step's
    assert need > 1.4 * hold
    start = (need - hold) / 500.0                        # the latest a 500 N/s ramp can start
    assert at(0.1 - start - 2e-3) == pytest.approx(hold, rel=1e-9)          # not squeezed before it must
    assert at(0.1 - start + 2e-3) > hold + 0.5                              # but squeezed ahead of the impulse
    assert at(0.0995) > need - 500.0 * 0.0005 - 0.2
    s = r.summary()
    assert s["held"] and s["max_abs_slip"] < 1e-3


@pytest.mark.parametrize("over,words", [
    ({"controller.horizon": 0.0}, "controller.horizon = 0.0: must be > 0"),
    ({"controller.horizon": -1.0}, "must be > 0"),
    ({"controller.horizon": 5.0}, "must be <= sim.duration"),
    ({"estimator.com": "guess"}, 'must be one of "worst_case", "moment"'),
    ({"controller.probe": -1.0}, "must be >= 0"),
])
def test_bad_preview_inputs_exit_2_with_one_line(over, words):
    args = []
    for k, v in {**PREVIEW, **over}.items():
        args += ["--set", f"{k}={v}"]
    p = run_cli("simulate", GRIPPER, *args)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], lines


def test_preview_without_horizon_is_refused():
    with pytest.raises(sg.DesignError, match=r"controller.horizon = \(missing\)"):
        sg.load_design(GRIPPER, {"controller.kind": "preview"})


def test_tune_refuses_a_crush_limit_below_the_force_the_motion_needs():
    p = run_cli("tune", GRIPPER, "--set", "object.max_normal_force=20", "--json")
    assert p.returncode == 3, p.stderr
    line = p.stderr.strip().splitlines()
    assert len(line) == 1
    assert "object.max_normal_force = 20 N lies below" in line[0] and "1.283 N above the limit" in line[0]
    assert "t = 0.1001 s" in line[0]


def test_tuned_preview_design_on_1000_noisy_scenarios():
    """The shipped tuned preview design: holds every scenario, never crushes, mean force near the bound."""
    from safegrasp.tuning.scenarios import lower_bounds, validation_scenarios
    from safegrasp.tuning.validation import validate
    d = sg.load_design(DESIGNS / "gripper_1khz_preview.toml")
    assert d.controller.kind == "preview" and d.sensor.noisy
    scen = validation_scenarios(d, 1000, seed=7)      # not the tuner's own draws
    assert len({sc["sensor.seed"] for sc in scen}) == 1000
    lb, _ = lower_bounds(d, scen)
    g = {k: getattr(d.controller, k) for k in ("k_N", "k_mu", "v")}
    v = validate(d, g, scen, lb, 1e-3, 0.02)
    assert v.held_fraction == 1.0 and v.worst_slip <= 1e-3 and v.worst_rotation <= 0.02
    assert v.crushed == 0 and np.max(v.peak_force) <= d.object.max_normal_force
    assert v.mean_ratio <= 1.15


def test_bound_refuses_a_crush_limit_below_the_force_the_motion_needs():
    p = run_cli("bound", GRIPPER, "--set", "object.max_normal_force=20")
    assert p.returncode == 3, p.stderr
    line = p.stderr.strip().splitlines()
    assert len(line) == 1 and "object.max_normal_force = 20 N lies below" in line[0]
    assert "from t = 0.1 s" in line[0] and "1.283 N above the limit" in line[0]


def test_tuned_preview_design_holds_the_velocity_step_below_a_30_N_crush_limit():
    """paper_moving with a 30 N crush limit: the shipped preview design holds within 1 mm and never crushes."""
    from safegrasp.tuning.scenarios import lower_bounds, validation_scenarios
    from safegrasp.tuning.validation import validate
    d = sg.load_design(DESIGNS / "paper_moving_preview.toml")
    assert d.controller.kind == "preview" and d.object.max_normal_force == 30.0
    scen = validation_scenarios(d, 200, seed=7)      # not the tuner's own draws
    lb, _ = lower_bounds(d, scen)
    g = {k: getattr(d.controller, k) for k in ("k_N", "k_mu", "v")}
    v = validate(d, g, scen, lb, 1e-3, 0.02)
    assert v.held_fraction == 1.0 and v.worst_slip <= 1e-3 and v.crushed == 0
    assert np.max(v.peak_force) <= 30.0
    # the paper's law on the same scenarios crushes the object
    paper = validate(d.replace({"controller.kind": "force", "estimator.kind": "max_ratio"}),
                     {"k_N": 0.75, "k_mu": 1.0, "v": 0.225}, scen, lb, 1e-3, 0.02)
    assert paper.crushed > 0
