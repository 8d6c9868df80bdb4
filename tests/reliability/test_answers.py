"""Late or misleading answers (issue 14): infeasibility flagged, solvers that agree, marginal stability
stated, tune -o a directory like every other command."""
from __future__ import annotations

import json

import numpy as np
import pytest

import safegrasp as sg
from safegrasp.bounds.no_slip import bounded_scenario, no_slip_bound
from safegrasp.bounds.requirement import least_envelope, objective_value, requirement
from safegrasp.bounds.static import static_bounds
from safegrasp.linear.force_loop import linear_analysis
from safegrasp.util.outdir import MANIFEST

from conftest import DESIGNS, run_cli

LIFT = DESIGNS / "lift.toml"
PAPER = DESIGNS / "paper_stationary.toml"


# ------------------------------------------------------------------ static feasibility

@pytest.mark.parametrize("over,what,words", [
    ({"actuator.initial_normal_force": 5.0}, "initial", ["initial_normal_force = 5 N", "t = 0"]),
    ({"actuator.initial_normal_force": 18.0, "actuator.max_force": 19.0}, "max_force", ["max_force = 19 N"]),
    ({"actuator.initial_normal_force": 18.0, "actuator.max_speed": 0.0001, "controller.v": 0.0001}, "rate",
     ["in time", "t = 0.1 s"]),
])
def test_static_bounds_flag_what_the_actuator_cannot_meet(over, what, words):
    b = static_bounds(sg.load_design(LIFT, over))
    assert b.feasible is False and all(w in b.binding for w in words), b.binding
    assert [c["what"] for c in b.checks if not c["ok"]][0] == what
    assert "infeasible" in b.message and b.summary()["feasible"] is False
    # the trajectory bound refuses the same design (exit 3), naming the same constraint
    with pytest.raises(sg.SolverError) as e:
        no_slip_bound(sg.load_design(LIFT, over))
    assert e.value.status == "infeasible"


def test_static_bounds_of_a_feasible_design():
    b = static_bounds(sg.load_design(LIFT))
    assert b.feasible and b.binding is None and {c["what"] for c in b.checks} == {"initial", "rate"}
    assert static_bounds(sg.load_design(PAPER)).feasible       # nothing limits the paper's actuator


# ------------------------------------------------------------------ the two solvers agree at any scale

@pytest.mark.parametrize("accel", [1e6, 1e9, 1e12])
def test_both_solvers_agree_with_the_closed_form_on_an_extreme_profile(accel):
    d = sg.load_design(PAPER, {"motion.kind": "profile", "motion.segments": [[0.1, 0.0], [0.1, accel], [0.1, 0.0]],
                               "sim.dt": 1e-3})
    sc = bounded_scenario(d, True)
    _, r, _ = requirement(d, sc)
    exact = objective_value(least_envelope(r, None, d.sim.dt), "mean")
    for solver in ("cvxpy", "casadi"):
        b = no_slip_bound(d, solver=solver)
        assert b.objective == pytest.approx(exact, rel=1e-6), solver


def test_a_fast_actuator_at_1e9_is_solved_right_by_clarabel():
    """Unscaled, Clarabel called this one optimal at 2.9 times the least envelope."""
    d = sg.load_design(LIFT, {"motion.segments": [[0.1, 0.0], [0.25, 1e9], [0.1, 0.0]], "actuator.max_speed": 1e9})
    sc = bounded_scenario(d, True)
    _, r, _ = requirement(d, sc)
    E = least_envelope(r, sc["contact.stiffness"] * d.actuator.max_speed, d.sim.dt, d.actuator.initial_normal_force)
    assert no_slip_bound(d, solver="cvxpy").objective == pytest.approx(objective_value(E, "mean"), rel=1e-6)


# ------------------------------------------------------------------ marginal stability

def test_no_feedback_is_marginal_with_the_ramp_as_its_step_response():
    d = sg.load_design(PAPER, {"controller.k_N": 0.0})
    a = linear_analysis(d, rates=False)
    s = a.summary()
    assert s["stability"] == "marginal" and s["stable"] is False and s["stability_tolerance"] == 1e-9
    assert s["settled_force"] is None and s["settle_time"] is None and "no feedback" in s["message"]
    k, v = d.contact.stiffness, d.controller.v
    assert np.allclose(a.N, k * v * a.t, rtol=1e-9, atol=1e-9)      # in stick N = k*v*t
    json.dumps(s, allow_nan=False)


@pytest.mark.parametrize("k_N,stability", [(1e-12, "marginal"), (0.75, "stable"), (30.0, "unstable")])
def test_stability_is_three_valued_with_its_tolerance(k_N, stability):
    s = linear_analysis(sg.load_design(PAPER, {"controller.k_N": k_N}), rates=False).summary()
    assert s["stability"] == stability and s["stable"] is (stability == "stable")
    json.dumps(s, allow_nan=False)


# ------------------------------------------------------------------ tune -o DIR

def test_tune_writes_its_design_and_summary_into_a_directory(tmp_path):
    src = tmp_path / "small.toml"
    d = sg.load_design(DESIGNS / "paper_moving.toml", {"sim.dt": 1e-4, "sim.duration": 0.12,
                                                      "motion.step_time": 0.05})
    src.write_text(d.to_toml("test design"))
    p = run_cli("tune", src, "-o", tmp_path / "t", "--json", "--set", "tuning.slip_tol=0.002", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    out = tmp_path / "t"
    assert s["output"] == str(out / "small_tuned.toml") and sorted(x.name for x in out.iterdir()) == [
        MANIFEST, "small_tuned.toml", "summary.json"]
    assert json.loads((out / "summary.json").read_text())["gains"] == s["gains"]
    assert sg.load_design(out / "small_tuned.toml").controller.k_N == s["gains"]["k_N"]
