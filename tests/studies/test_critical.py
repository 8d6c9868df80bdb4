"""Critical values by bisection on exact simulations, against closed forms solved independently here."""
import json
import math
from pathlib import Path

import pytest
from scipy.optimize import brentq

import safegrasp as sg
from safegrasp.physics.contact import n_min
from safegrasp.studies.critical import critical_value
from safegrasp.physics.closed_form import critical_offset_at_rest
from safegrasp.design.design import design_from_dict
from safegrasp.errors import DesignError

from conftest import run_cli, run_json

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "designs" / "paper_stationary.toml"
G = 9.81


def constant(N, m=1.0, mu=0.4, b=0.2, I=0.006, duration=0.2, dt=1e-4):
    return design_from_dict({"object": {"mass": m, "inertia": I},
                             "contact": {"width": b, "friction": mu, "stiffness": 1e4},
                             "controller": {"kind": "constant", "normal_force": N},
                             "sim": {"duration": duration, "dt": dt}})


def offset_where(N, m, mu, b):
    """The offset c >= 0 at which N_min(c) = N, by root finding on contact.n_min (not the closed form)."""
    return brentq(lambda c: n_min(0.0, c, m, mu, b) - N, 0.0, 0.5 * b * (1 - 1e-12), xtol=1e-15, rtol=1e-15)


@pytest.mark.parametrize("m,mu,b,ratio", [(1.0, 0.4, 0.2, 1.02), (0.35, 0.8, 0.05, 1.3), (2.5, 0.3, 0.12, 1.001)])
def test_constant_grip_critical_offset_is_N_min(m, mu, b, ratio):
    N = ratio * m * G / (2 * mu)
    d = constant(N, m=m, mu=mu, b=b)
    r = critical_value(d)
    c_ref = offset_where(N, m, mu, b)
    assert r.status == "fails_above"
    lo, hi = r.bracket
    assert hi - lo <= r.tol
    # held at lo (N >= N_min(lo)), failed at hi: the exact boundary is inside, up to round-off
    assert lo - 1e-12 <= c_ref <= hi + 1e-12
    assert r.analytic == pytest.approx(c_ref, rel=1e-12)
    assert critical_offset_at_rest(d.values)[0] == pytest.approx(c_ref, rel=1e-12)
    # the scan, then one simulation per halving of a scan cell down to tol
    w0 = (r.hi - r.lo) / (r.scan_values.size - 1)
    assert r.simulations == r.scan_values.size + math.ceil(math.log2(w0 / r.tol))


def paper(**over):
    base = {"sim.duration": 10.0, "sim.dt": 1e-4}
    base.update(over)
    return sg.load_design(PAPER, base)


def settled_offset(m, mu, b, k_N, k_mu, v):
    """Offset where the force law's N* = k_mu*m*g/(2*mu) + v/k_N meets N_min(c) (eq 16, stick)."""
    return offset_where(k_mu * m * G / (2 * mu) + v / k_N, m, mu, b)


@pytest.mark.parametrize("over", [
    {},                                                                       # the paper's case
    {"object.mass": 0.6, "contact.friction": 0.5, "controller.k_N": 0.4, "controller.v": 0.1},
    {"object.mass": 1.5, "controller.k_N": 1.2, "controller.v": 0.3, "controller.k_mu": 1.02,
     "estimator.kind": "limit_surface"},
])
def test_force_law_critical_offset_is_where_N_star_meets_N_min(over):
    d = paper(**over)
    r = critical_value(d, tol=1e-8)
    c_ref = settled_offset(d.object.mass, d.contact.friction, d.contact.width, d.controller.k_N,
                           d.controller.k_mu, d.controller.v)
    if not over:
        assert c_ref == pytest.approx(2.417e-3, abs=1e-6)   # docs/physics.md: N* = 12.5625 N
    assert r.status == "fails_above"
    assert r.analytic == pytest.approx(c_ref, rel=1e-10)
    # a finite run fails a little early (slow rotational creep re-sticks after ~1/margin), never late
    assert r.critical <= c_ref + r.tol
    assert r.critical == pytest.approx(c_ref, rel=2e-3)


def test_finite_duration_gap_closes_like_one_over_T():
    gaps = []
    for T in (1.0, 10.0):
        r = critical_value(paper(**{"sim.duration": T}), tol=1e-8)
        gaps.append(r.analytic - r.critical)
    assert gaps[0] > 0 and gaps[1] > 0
    assert gaps[1] < gaps[0] / 5


def test_limit_surface_law_below_unit_safety_factor():
    # N* = k_mu*N_min(c) + v/k_N >= N_min(c)  <=>  N_min(c) <= v/(k_N*(1 - k_mu))
    d = paper(**{"controller.kind": "limit_surface", "controller.k_mu": 0.98, "controller.v": 0.3,
                 "sim.max_rotation": 3.0, "sim.max_slip": 1.0})    # let the slow creep finish
    r = critical_value(d, tol=1e-8)
    c_ref = offset_where(0.3 / (0.75 * 0.02), 1.0, 0.4, 0.2)
    assert r.analytic == pytest.approx(c_ref, rel=1e-10)
    assert r.critical <= c_ref + r.tol
    assert r.critical == pytest.approx(c_ref, rel=3e-3)


def test_limit_surface_law_with_k_mu_at_least_one_holds_everywhere():
    d = paper(**{"controller.kind": "limit_surface", "sim.duration": 0.3})
    r = critical_value(d)
    assert r.status == "holds_over_range" and r.critical is None and r.bracket is None
    assert r.analytic is None and "every |c| < b/2" in r.analytic_note
    assert r.scan_held.all()
    assert critical_offset_at_rest(d.values)[0] is None


def test_fails_already_at_lo():
    d = constant(0.95 * 1.0 * G / (2 * 0.4))
    r = critical_value(d)
    assert r.status == "fails_over_range" and r.critical is None and r.analytic is None
    assert not r.scan_held.any()
    assert "fails" in r.analytic_note and critical_offset_at_rest(d.values)[0] == 0.0
    assert json.dumps(r.summary(), allow_nan=False)


def phi(c, b=0.2):
    """N_min(c)/N_min(0) = 2|c|/b + sqrt(1 + 4c^2/b^2)."""
    return 2 * abs(c) / b + math.hypot(1, 2 * c / b)


@pytest.mark.parametrize("param,lo,hi,status,ref", [
    # constant N = 12.5 N, c = 1.5 mm: closed forms of N = N_min(c) in each parameter
    ("object.mass", 0.5, 2.0, "fails_above", lambda N, c: 2 * 0.4 * N / (G * phi(c))),
    ("contact.friction", 0.2, 0.8, "fails_below", lambda N, c: G / (2 * N) * phi(c)),
    ("controller.normal_force", 5.0, 20.0, "fails_below", lambda N, c: G / (2 * 0.4) * phi(c)),
])
def test_other_parameters_against_closed_forms(param, lo, hi, status, ref):
    N, c = 12.5, 0.0015
    d = constant(N).replace({"object.com_offset": c})
    r = critical_value(d, param, lo=lo, hi=hi)
    x = ref(N, c)
    assert r.status == status
    assert r.bracket[0] - 1e-12 <= x <= r.bracket[1] + 1e-12 or r.bracket[1] - 1e-12 <= x <= r.bracket[0] + 1e-12
    assert r.analytic == pytest.approx(x, rel=1e-9)


def test_stability_limit_of_the_sampled_loop():
    # c = 0: N* - N_min = v/k_N > 0 for every k_N; what fails is the sampled loop, pole 1 - k*k_N*dt
    d = paper(**{"sim.duration": 0.3, "object.com_offset": 0.0})
    r = critical_value(d, "controller.k_N", lo=1.0, hi=3.0, tol=1e-5, min_stick=0.5)
    assert r.analytic == pytest.approx(2.0 / (1e4 * 1e-4), rel=1e-12)
    assert r.critical == pytest.approx(2.0, abs=0.01)
    # without min_stick, stick-slip limit cycles whose last row sticks count as held
    loose = critical_value(d, "controller.k_N", lo=1.0, hi=3.0, tol=1e-3)
    assert loose.critical > r.critical


def test_no_closed_form_for_unrelated_parameters():
    r = critical_value(constant(12.5), "object.inertia", lo=0.001, hi=0.01)
    assert r.analytic is None and "does not depend on object.inertia" in r.analytic_note


@pytest.mark.parametrize("kw,word", [
    ({"param": "object.colour"}, "unknown key"),
    ({"param": "controller.kind"}, "numeric design key"),
    ({"lo": 0.01, "hi": 0.0}, "lo < hi"),
    ({"tol": 0.0}, "tol"),
    ({"param": "actuator.max_speed"}, "give lo and hi"),
    ({"lo": 0.0, "hi": 0.2}, "width/2"),
    ({"min_stick": 1.5}, "min_stick"),
])
def test_bad_arguments(kw, word):
    with pytest.raises(DesignError) as e:
        critical_value(constant(12.5), **kw)
    assert word in str(e.value) and "\n" not in str(e.value)


def test_cli_json_and_errors():
    out = run_json("critical", PAPER, "--set", "sim.dt=1e-4", "--set", "controller.kind=constant",
                   "--set", "controller.normal_force=12.5")
    assert {"param", "critical", "analytic", "bracket", "simulations"} <= set(out)
    assert out["param"] == "object.com_offset" and out["status"] == "fails_above"
    assert out["bracket"][0] <= out["analytic"] <= out["bracket"][1]
    p = run_cli("critical", PAPER, "--param", "object.colour")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "object.colour" in p.stderr
