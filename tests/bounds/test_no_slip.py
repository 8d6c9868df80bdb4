"""The no-slip trajectory bound: two solvers, the closed form, the derived worst case, failures."""
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safegrasp as sg
from safegrasp.util.io import read_csv
from safegrasp.physics.contact import n_min
from safegrasp.errors import SolverError
from safegrasp.bounds.no_slip import no_slip_bound
from safegrasp.bounds.requirement import least_envelope, objective_value, requirement

from conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]
LIFT = ROOT / "designs" / "lift.toml"


def lift(**over):
    ov = {"sim.dt": 1e-2}
    ov.update({k.replace("__", "."): v for k, v in over.items()})
    return sg.load_design(LIFT, ov)


# a few motions, offsets, masses and actuators (coarse grids)
CASES = [
    {},
    {"object__com_offset": -0.004, "object__mass": 1.6, "actuator__initial_normal_force": 40.0},
    {"motion__segments": [[0.05, 0.0], [0.1, 6.0], [0.15, -3.0], [0.2, 0.0]], "sim__duration": 0.5,
     "sim__dt": 5e-3, "actuator__max_speed": 0.02, "controller__v": 0.005},
    {"motion__segments": [[0.2, -4.0], [0.2, 4.0]], "sim__duration": 0.4, "object__com_offset": 0.02,
     "contact__friction": 0.8},
]


def _no_N0(d):
    return d.replace({}) if d.actuator.initial_normal_force is None else sg.design_from_dict(
        {k: v for k, v in d.to_dict().items() if k != "actuator"}
        | {"actuator": {"max_speed": d.actuator.max_speed}})


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("robust", [True, False])
def test_both_solvers_equal_the_closed_form_mean(case, robust):
    d = lift(**CASES[case])
    a = no_slip_bound(d, "cvxpy", "mean", robust=robust)
    b = no_slip_bound(d, "casadi", "mean", robust=robust)
    E = least_envelope(a.requirement, a.rate, d.sim.dt, d.actuator.initial_normal_force)
    JE = objective_value(E, "mean")
    assert a.objective == pytest.approx(b.objective, rel=1e-6)
    assert a.objective == pytest.approx(JE, rel=1e-7)
    assert b.objective == pytest.approx(JE, rel=1e-6)
    # the mean objective has a unique minimiser: the envelope itself
    np.testing.assert_allclose(a.N, E, atol=1e-5 * E.max())
    np.testing.assert_allclose(b.N, E, atol=1e-4 * E.max())
    assert a.status == b.status == "optimal" and a.iterations > 0 and b.iterations > 0


@pytest.mark.parametrize("kind", ["squared", "peak"])
def test_other_objectives_agree_with_the_envelope(kind):
    d = lift(**CASES[2])
    d = _no_N0(d)
    a = no_slip_bound(d, "cvxpy", kind)
    b = no_slip_bound(d, "casadi", kind)
    E = least_envelope(a.requirement, a.rate, d.sim.dt)
    assert a.objective == pytest.approx(b.objective, rel=1e-6)
    assert a.objective == pytest.approx(objective_value(E, kind), rel=1e-6)
    for r in (a, b):   # feasible: above the requirement, within the rate limit
        assert np.all(r.N >= r.requirement - 1e-6 * r.requirement.max())
        assert np.all(np.abs(np.diff(r.N)) <= a.rate * d.sim.dt * (1 + 1e-6) + 1e-9)


def test_requirement_is_n_min_of_the_step_acceleration():
    d = lift()
    t, r, info = requirement(d)
    assert r[0] == pytest.approx(n_min(0.0, 0.001, 1.0, 0.4, 0.2))
    k_acc = int(round(0.2 / d.sim.dt))           # inside the +2 m/s^2 segment
    assert r[k_acc] == pytest.approx(n_min(2.0, 0.001, 1.0, 0.4, 0.2), rel=1e-9)
    k_dec = int(round(0.8 / d.sim.dt))
    assert r[k_dec] == pytest.approx(n_min(-2.0, 0.001, 1.0, 0.4, 0.2), rel=1e-9)


@pytest.mark.parametrize("case", [0, 1, 3])
@pytest.mark.parametrize("solver", ["cvxpy", "casadi"])
def test_nominal_bound_replays_without_slip_and_is_tight(case, solver):
    """The bound is sufficient in the exact simulator (no slip beyond round-off), and 0.1 % less slips."""
    d = lift(**CASES[case])
    b = no_slip_bound(d, solver, "mean", robust=False)
    ok = sg.simulate(d, normal_force=(b.t, b.N))
    assert ok.summary()["held"] and np.max(np.abs(ok.slip)) < 1e-12   # round-off of the solver
    low = sg.simulate(d, normal_force=(b.t, 0.999 * b.N))
    assert np.max(np.abs(low.slip)) > 1e-7


def test_worst_case_is_derived():
    d = lift()
    robust = no_slip_bound(d, "cvxpy", "mean", robust=True)
    wc = robust.scenario
    corner = d.replace({"object.mass": wc["object.mass"], "object.com_offset": wc["object.com_offset"],
                        "contact.friction": wc["contact.friction"]})
    at_corner = no_slip_bound(corner, "cvxpy", "mean", robust=False)
    assert at_corner.objective == pytest.approx(robust.objective, rel=1e-9)
    np.testing.assert_allclose(at_corner.requirement, robust.requirement, rtol=1e-12)
    rng = np.random.default_rng(7)
    u = d.uncertainty
    for _ in range(6):
        sc = {"object.mass": rng.uniform(*u.mass), "object.com_offset": rng.uniform(*u.com_offset),
              "contact.friction": rng.uniform(*u.friction)}
        r = no_slip_bound(d.replace(sc), "cvxpy", "mean", robust=False)
        assert np.all(r.requirement <= robust.requirement * (1 + 1e-12))
        assert r.objective <= robust.objective * (1 + 1e-9)


def test_uncertain_stiffness_uses_the_slowest_rate():
    d = lift(uncertainty__stiffness=[5e3, 2e4])
    b = no_slip_bound(d, "cvxpy", "mean")
    assert b.rate == pytest.approx(5e3 * d.actuator.max_speed)


@settings(max_examples=60, deadline=None)
@given(r=st.lists(st.floats(0, 50, allow_nan=False), min_size=2, max_size=40),
       rate=st.floats(1.0, 1e4), N0=st.one_of(st.none(), st.floats(0, 200)))
def test_least_envelope_is_the_brute_force_max(r, rate, N0):
    r = np.array(r)
    dt = 1e-2
    R = rate * dt
    k = np.arange(r.size)
    if N0 is not None and np.any(r > N0 + R * k + 1e-9 * max(1, N0)):
        with pytest.raises(SolverError):
            least_envelope(r, rate, dt, N0)
        return
    E = least_envelope(r, rate, dt, N0)
    brute = np.max(r[None, :] - R * np.abs(k[:, None] - k[None, :]), axis=1)
    if N0 is not None:
        brute = np.maximum(brute, N0 - R * k)
    np.testing.assert_allclose(E, np.maximum(brute, 0), rtol=1e-12, atol=1e-9)
    # a difference of two floats of size |E| carries a rounding error of order eps*|E|, whatever R is
    assert np.all(E >= r - 1e-12) and np.all(np.abs(np.diff(E)) <= R * (1 + 1e-12) + 4 * np.finfo(float).eps
                                              * np.max(np.abs(E)))
    if N0 is not None:
        assert E[0] == pytest.approx(N0)


def test_infeasible_squeeze_names_the_binding_constraint():
    d = sg.load_design(LIFT, {"actuator.initial_normal_force": 18.0, "actuator.max_speed": 0.001,
                              "controller.v": 0.001})
    with pytest.raises(SolverError) as e:
        no_slip_bound(d)
    assert e.value.status == "infeasible"
    msg = str(e.value)
    assert "\n" not in msg and "rate limit" in msg and "t = 0.101 s" in msg
    with pytest.raises(SolverError) as e:
        no_slip_bound(lift(actuator__initial_normal_force=10.0))
    assert e.value.status == "infeasible" and "t = 0 s" in str(e.value)


@pytest.mark.parametrize("solver", ["cvxpy", "casadi"])
def test_solvers_detect_infeasibility_themselves(solver):
    """Without the closed-form pre-check, Clarabel and IPOPT themselves report the infeasible squeeze."""
    from safegrasp.bounds import solvers as ts
    from safegrasp.bounds.no_slip import bounded_scenario
    d = lift(actuator__initial_normal_force=18.0, actuator__max_speed=0.001, controller__v=0.001)
    sc = bounded_scenario(d, True)
    t, r, info = requirement(d, sc)
    p = {"mga": info["mga"], "dV": info["dV"], "a0": info["a0"], "r": r, "rate": 1e4 * 0.001, "N0": 18.0,
         "h": d.sim.dt, "scenario": sc, "design": d}
    with pytest.raises(SolverError) as e:
        (ts.solve_cvxpy if solver == "cvxpy" else ts.solve_casadi)("mean", p)
    if solver == "cvxpy":
        assert "infeasible" in e.value.status
    else:
        assert e.value.status != "Solve_Succeeded" and e.value.iterations is not None


def test_velocity_step_is_an_impulse():
    d = sg.load_design(ROOT / "designs" / "paper_moving.toml", {"sim.dt": 1e-3})
    with pytest.raises(SolverError) as e:
        no_slip_bound(d)
    assert e.value.status == "infeasible" and "impulse" in str(e.value)
    for solver in ("cvxpy", "casadi"):
        b = no_slip_bound(d, solver, impulses="exclude")
        assert b.excluded == [pytest.approx(0.1)]
        # with the impulse absorbed the rest of the motion only needs the static worst case
        assert b.peak_normal_force == pytest.approx(n_min(0.0, 0.005, 1.2, 0.35, 0.2), rel=1e-6)


@pytest.mark.parametrize("solver", ["cvxpy", "casadi"])
def test_iteration_limit_is_a_solver_error(solver):
    with pytest.raises(SolverError) as e:
        no_slip_bound(lift(), solver, max_iter=2)
    assert e.value.iterations is not None and e.value.status not in ("optimal", "Solve_Succeeded")


def test_bad_options_are_design_errors():
    with pytest.raises(sg.DesignError):
        no_slip_bound(lift(), solver="gurobi")
    with pytest.raises(sg.DesignError):
        no_slip_bound(lift(), objective="median")


def test_cli_trajectory_json_and_csv(tmp_path):
    p = run_cli("bound", LIFT, "--set", "sim.dt=0.01", "--trajectory", "--solver", "both", "--json",
                "-o", tmp_path)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    tr = out["trajectory"]
    for key in ("objective", "mean_normal_force", "peak_normal_force", "status", "solver", "solve_time",
                "agreement"):
        assert key in tr
    assert tr["solver"] == "both" and tr["status"] == "optimal" and tr["agreement"] < 1e-6
    assert "n_min_static" in out
    csv = read_csv(tmp_path / "normal_force.csv")
    assert list(csv) == ["t", "N"] and csv["t"].size == 101
    assert np.mean(csv["N"]) > 0


def test_cli_infeasible_exit_3_one_line():
    p = run_cli("bound", LIFT, "--trajectory", "--set", "actuator.initial_normal_force=18",
                "--set", "actuator.max_speed=0.001", "--set", "controller.v=0.001", "--json")
    assert p.returncode == 3
    assert p.stdout == "" and len(p.stderr.strip().splitlines()) == 1 and "infeasible" in p.stderr
    p = run_cli("bound", ROOT / "designs" / "paper_moving.toml", "--trajectory")
    assert p.returncode == 3 and len(p.stderr.strip().splitlines()) == 1 and "impulse" in p.stderr


