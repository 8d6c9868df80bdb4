"""Least force with bounded slip: never above the no-slip bound, and the exact replay respects it."""
import json
from pathlib import Path

import numpy as np
import pytest

import safegrasp as sg
from safegrasp.util.io import read_csv
from safegrasp.errors import SolverError
from safegrasp.bounds.slip_allowed import optimize_grasp
from safegrasp.bounds.no_slip import no_slip_bound

from conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]
LIFT = ROOT / "designs" / "lift.toml"


def lift(over=None, dt=1e-2):
    ov = {"sim.dt": dt}
    ov.update(over or {})
    return sg.load_design(LIFT, ov)


CASES = [
    # overrides, objective, slip_tol (m), rot_tol (rad), taxels
    ({}, "mean", 1e-3, 0.02, 6),
    ({"object.com_offset": -0.004, "object.mass": 1.3, "actuator.initial_normal_force": 30.0}, "mean", 5e-4,
     0.01, 5),
    ({"motion.segments": [[0.05, 0.0], [0.1, 5.0], [0.2, -2.5], [0.15, 0.0]], "sim.duration": 0.5,
      "object.com_offset": 0.01}, "squared", 1e-3, 0.02, 6),
    ({"object.com_offset": 0.0, "contact.friction": 0.6}, "mean", 2e-3, 0.05, 4),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_optimum_is_never_above_the_no_slip_bound_and_replays_within_tolerance(case):
    over, kind, slip_tol, rot_tol, K = CASES[case]
    d = lift(over)
    r = optimize_grasp(d, slip_tol, rot_tol, taxels=K, objective=kind)
    bound = no_slip_bound(d, "cvxpy", kind, robust=False)      # computed independently
    assert r.objective <= bound.objective * (1 + 1e-7)
    assert r.status == "optimal" and r.eps == 0.0 and r.complementarity < 1e-6
    # the replay in the exact simulator respects the tolerances (within 10 %)
    assert r.replay["slip"] <= 1.1 * slip_tol
    assert r.replay["rotation"] <= 1.1 * rot_tol
    # the taxel model itself respects the model tolerances
    assert np.max(np.abs(r.slip)) <= r.model_slip_tol * (1 + 1e-6)
    assert np.max(np.abs(r.rotation)) <= r.model_rot_tol * (1 + 1e-6)
    # a feasible force: non-negative, rate limited, the initial force
    assert np.all(r.N >= -1e-9)
    rate = d.contact.stiffness * d.actuator.max_speed
    assert np.all(np.abs(np.diff(r.N)) <= rate * d.sim.dt * (1 + 1e-6))
    assert r.N[0] == pytest.approx(d.actuator.initial_normal_force, rel=1e-7)
    s = r.summary()
    json.dumps(s, allow_nan=False)
    assert s["replay"]["held"] in (True, False)


def test_replay_agrees_with_the_taxel_model():
    """The exact simulator and the (aligned) taxel model see nearly the same slip."""
    d = lift()
    r = optimize_grasp(d, 1e-3, 0.02, taxels=6)
    sim = sg.simulate(d, normal_force=(r.t, r.N))
    model_slip = r.slip[1:]
    assert np.max(np.abs(sim.slip - model_slip)) < 0.1 * 1e-3
    assert r.replay["slip"] == pytest.approx(np.max(np.abs(sim.slip)))


def test_uniform_nodes_need_tightening_and_say_so():
    """With uniform nodes the exact line creeps where the taxels stick: the replay breaks the tolerance, the
    model tolerance is tightened and the problem solved again."""
    d = lift({"object.com_offset": 0.003}, dt=5e-3)
    try:
        r = optimize_grasp(d, 3e-4, 0.02, taxels=6, layout="nodes")
    except SolverError as e:           # allowed outcome, but it must say why and carry the result
        assert e.status == "replay_exceeds_tolerance" and e.result is not None and e.result.tightened == 3
        return
    assert r.tightened >= 1
    assert r.model_slip_tol < 3e-4
    assert any("tightened" in n for n in r.notes)
    assert r.replay["slip"] <= 1.1 * 3e-4


def test_slip_is_the_only_way_when_the_initial_force_is_too_low():
    d = lift({"object.com_offset": -0.02, "object.mass": 1.5})   # needs 22.4 N at rest, starts at 20 N
    with pytest.raises(SolverError):
        no_slip_bound(d, robust=False)
    r = optimize_grasp(d, 5e-4, 0.01, taxels=5)
    assert r.no_slip_objective is None
    assert r.replay["slip"] <= 1.1 * 5e-4
    assert np.max(np.abs(r.slip)) > 1e-5           # it does slip


def test_impossible_tolerance_is_a_solver_error():
    d = lift({"actuator.initial_normal_force": 5.0, "actuator.max_speed": 0.001, "controller.v": 0.001})
    with pytest.raises(SolverError) as e:
        optimize_grasp(d, 1e-4, 0.01, taxels=4)
    assert e.value.status and e.value.iterations is not None


def test_bad_inputs_are_design_errors():
    d = lift()
    for kw in (dict(slip_tol=-1.0, rot_tol=0.02), dict(slip_tol=1e-3, rot_tol=0.0),
               dict(slip_tol=1e-3, rot_tol=0.02, taxels=1), dict(slip_tol=1e-3, rot_tol=0.02, objective="x")):
        with pytest.raises(sg.DesignError):
            optimize_grasp(d, **kw)


def test_cli_optimize_json_and_csv(tmp_path):
    p = run_cli("optimize", LIFT, "--set", "sim.dt=0.01", "--slip-tol", "1e-3", "--rot-tol", "0.02",
                "--taxels", "5", "--json", "-o", tmp_path)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    for key in ("mean_normal_force", "peak_normal_force", "status", "solve_time", "iterations", "replay"):
        assert key in out
    assert set(out["replay"]) >= {"slip", "rotation", "held"}
    csv = read_csv(tmp_path / "normal_force.csv")
    assert list(csv) == ["t", "N"] and csv["N"].size == 101
    p = run_cli("optimize", LIFT, "--slip-tol", "0", "--rot-tol", "0.02")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_peak_objective_without_initial_force():
    """Without a prescribed initial force the peak is a real trade-off: slip during the lift lowers it."""
    d = lift()
    doc = d.to_dict()
    doc["actuator"] = {"max_speed": d.actuator.max_speed}
    d = sg.design_from_dict(doc)
    r = optimize_grasp(d, 2e-3, 0.05, taxels=5, objective="peak")
    bound = no_slip_bound(d, "cvxpy", "peak", robust=False)
    assert r.objective <= bound.objective * (1 + 1e-7)
    assert r.objective < bound.objective * (1 - 1e-3)      # the slip budget is worth something here
    assert r.replay["slip"] <= 1.1 * 2e-3 and r.replay["rotation"] <= 1.1 * 0.05


def test_cli_optimize_infeasible_exit_3_one_line():
    p = run_cli("optimize", LIFT, "--set", "sim.dt=0.01", "--set", "actuator.initial_normal_force=5",
                "--set", "actuator.max_speed=0.001", "--set", "controller.v=0.001", "--slip-tol", "1e-4",
                "--rot-tol", "0.01", "--taxels", "4", "--json")
    assert p.returncode == 3 and p.stdout == ""
    assert len(p.stderr.strip().splitlines()) == 1 and "out of reach" in p.stderr
