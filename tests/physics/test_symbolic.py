"""The symbolic CasADi model against the numpy/numba law of safegrasp.physics.contact and the stepper."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import linprog

from safegrasp.physics import contact
from safegrasp.physics import symbolic as model

FRICTION = model.friction_function()


def _eval(w, om, N, mu, b, c):
    F, T = FRICTION(w, om, N, mu, b, c)
    return float(F), float(T)


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=400, deadline=None)
@given(w=st.one_of(st.just(0.0), st.floats(-2.0, 2.0, **finite), st.floats(-1e-4, 1e-4, **finite)),
       om=st.one_of(st.just(0.0), st.floats(-50.0, 50.0, **finite), st.floats(-1e-2, 1e-2, **finite)),
       N=st.one_of(st.just(0.0), st.floats(0.0, 100.0, **finite)),
       mu=st.floats(0.05, 1.5, **finite), b=st.floats(0.01, 0.5, **finite),
       cr=st.floats(-0.49, 0.49, **finite))
def test_casadi_friction_equals_numpy(w, om, N, mu, b, cr):
    c = cr * b
    F1, T1 = contact.friction_wrench(w, om, N, mu, b, c)
    F2, T2 = _eval(w, om, N, mu, b, c)
    scale = mu * N * (1 + b)
    assert F2 == pytest.approx(F1, rel=1e-12, abs=1e-12 * scale)
    assert T2 == pytest.approx(T1, rel=1e-12, abs=1e-12 * scale)


def test_casadi_friction_covers_both_slip_modes_on_random_inputs():
    rng = np.random.default_rng(1)
    n = 5000
    b = rng.uniform(0.05, 0.3, n)
    c = rng.uniform(-0.45, 0.45, n) * b
    w = rng.normal(size=n) * rng.choice([1e-3, 1.0], n)
    om = rng.normal(size=n) * rng.choice([0.0, 1e-2, 10.0], n)
    N = rng.uniform(0.1, 30, n)
    mu = rng.uniform(0.1, 1.0, n)
    F1, T1 = contact.friction_wrench(w, om, N, mu, b, c)
    F2, T2 = FRICTION.map(n)(w, om, N, mu, b, c)
    np.testing.assert_allclose(F2.full().ravel(), F1, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(T2.full().ravel(), T1, rtol=1e-12, atol=1e-12)
    modes = {contact.classify(w[i], om[i], F1[i], T1[i] + c[i] * F1[i], N[i], mu[i], b[i], c[i]) for i in range(n)}
    assert {"translational_slip", "rotational_slip"} <= modes


def test_symbolic_n_req_and_limit_set_match_numpy():
    import casadi as ca
    rng = np.random.default_rng(2)
    F, M, N = (ca.SX.sym(s) for s in ("F", "M", "N"))
    mu, b = 0.4, 0.2
    fn = ca.Function("f", [F, M], [model.n_req(F, M, mu, b)])
    S = ca.SX.sym("S")
    res = ca.Function("r", [F, S, N], list(model.limit_set_residuals(F, S, N, mu, b)))
    for _ in range(500):
        f, m_o = rng.normal(0, 5), rng.normal(0, 0.3)
        assert float(fn(f, m_o)) == pytest.approx(contact.n_req(f, m_o, mu, b), rel=1e-13)
        n = rng.uniform(0.5, 40)
        r1, r2 = (float(v) for v in res(f, abs(m_o), n))
        inside = contact.in_limit_set(f, m_o, n, mu, b)
        margin = contact.limit_moment(f, n, mu, b) - abs(m_o)
        if abs(margin) > 1e-9 and abs(abs(f) - mu * n) > 1e-9:
            assert inside == (r1 >= 0 and r2 >= 0)


def test_step_reproduces_the_simulator_given_its_friction():
    """Given the friction the exact stepper applies, the model's step gives the same next state."""
    step = model.step_function()
    rng = np.random.default_rng(3)
    m, I, c, b, mu, k, g = 1.0, 0.006, 0.001, 0.2, 0.4, 1e4, 9.81
    p = np.array([m, I, c, b, mu, k, g, 0.0])
    h = 1e-3
    for _ in range(200):
        w0, om0 = rng.normal(0, 0.05), rng.normal(0, 0.5)
        N = rng.uniform(0, 30)
        dV = rng.normal(0, 0.01)
        w, om, F, T, mode = contact.proximal_step(w0 - g * h - dV, om0, N, m, I, mu, b, c, h)
        x0 = np.array([w0, 0.01, om0, -0.02, 1e-3])
        u = rng.normal(0, 0.05)
        x1 = step(x0, u, F, T, p, h, dV).full().ravel()
        assert x1[0] == pytest.approx(w, abs=1e-14)
        assert x1[2] == pytest.approx(om, abs=1e-13)
        assert x1[1] == pytest.approx(0.01 + h * w, abs=1e-15)
        assert x1[3] == pytest.approx(-0.02 + h * om, abs=1e-15)
        assert x1[4] == pytest.approx(1e-3 + h * u, abs=1e-15)


def test_ode_is_the_equations_of_motion():
    f = model.ode_function()
    m, I, c, b, mu, k, g, a = 1.2, 0.006, 0.002, 0.2, 0.4, 1e4, 9.81, 2.0
    xd = f([0.1, 0.0, -0.3, 0.0, 1e-3], 0.05, 7.0, -0.01, [m, I, c, b, mu, k, g, a]).full().ravel()
    assert xd == pytest.approx([-(g + a) + 2 * 7.0 / m, 0.1, 2 * -0.01 / I, -0.3, 0.05])


def _taxel_n_req(z, share, F, M_o, mu):
    """Least N with (F, M_o) in the taxels' limit set: an LP in (f_1..f_K, N)."""
    K = len(z)
    A_eq = np.zeros((2, K + 1))
    A_eq[0, :K] = 1
    A_eq[1, :K] = z
    A_ub = np.zeros((2 * K, K + 1))
    for j in range(K):
        A_ub[2 * j, j], A_ub[2 * j, K] = 1, -mu * share[j]
        A_ub[2 * j + 1, j], A_ub[2 * j + 1, K] = -1, -mu * share[j]
    cost = np.zeros(K + 1)
    cost[K] = 1
    r = linprog(cost, A_ub=A_ub, b_ub=np.zeros(2 * K), A_eq=A_eq, b_eq=[F, M_o],
                bounds=[(None, None)] * K + [(0, None)], method="highs")
    assert r.status == 0
    return r.x[K]


@pytest.mark.parametrize("K", [3, 6, 10])
@pytest.mark.parametrize("c", [0.0, 0.001, -0.004, 0.03])
def test_taxel_layouts_sandwich_the_exact_contact(K, c):
    b, mu = 0.2, 0.4
    F = 4.905
    exact = contact.n_min(0.0, c, 1.0, mu, b)
    nodes = _taxel_n_req(*model.taxels(K, b, "nodes"), F, c * F, mu)
    centres = _taxel_n_req(*model.taxels(K, b, "centres"), F, c * F, mu)
    aligned = _taxel_n_req(*model.taxels(K, b, "aligned", c), F, c * F, mu)
    assert nodes <= exact * (1 + 1e-9)          # outer model: needs no more than the line
    assert centres >= exact * (1 - 1e-9)        # inner model: needs at least as much
    assert aligned == pytest.approx(exact, rel=1e-8)   # exact at the stick wrench
    # support functions: trapezoid >= integral >= midpoint, in every direction
    rng = np.random.default_rng(K)
    zc = np.linspace(-b / 2, b / 2, 20001)
    for _ in range(20):
        dF, dM = rng.normal(size=2)
        exact_h = mu / b * np.trapezoid(np.abs(dF + dM * zc), zc)
        for layout, sign in (("nodes", 1), ("aligned", 1), ("centres", -1)):
            z, share = model.taxels(K, b, layout, c)
            h = mu * np.sum(share * np.abs(dF + dM * z))
            assert sign * (h - exact_h) >= -1e-7


def test_taxel_shares_and_positions():
    for layout in ("nodes", "aligned", "centres"):
        z, share = model.taxels(7, 0.2, layout, 0.003)
        assert share.sum() == pytest.approx(1.0)
        assert np.all(np.diff(z) > 0) and z[0] >= -0.1 and z[-1] <= 0.1
    with pytest.raises(ValueError):
        model.taxels(1, 0.2)


def test_taxel_friction_converges_to_the_line_law():
    """K point contacts under a sliding twist approach the exact line friction as K grows."""
    w, om, N, mu, b, c = 0.01, 0.3, 10.0, 0.4, 0.2, 0.001
    F, T = contact.friction_wrench(w, om, N, mu, b, c)
    errs = []
    for K in (10, 100, 1000):
        Ft, Tt = model.taxel_function(K, b, "nodes")(w, om, N, mu, c)
        errs.append(abs(float(Ft) - F) + abs(float(Tt) - T) / b)
    for K, e in zip((10, 100, 1000), errs):
        assert e <= 4 * mu * N / (K - 1)       # O(1/K): the sign of the slip flips between two taxels
    assert errs[2] < 2e-3 * mu * N


def test_param_vector_uses_scenario():
    import safegrasp as sg
    from pathlib import Path
    d = sg.load_design(Path(__file__).resolve().parents[2] / "designs" / "lift.toml")
    p = model.param_vector(d, {"object.mass": 1.2}, a=2.0)
    assert list(p) == [1.2, 0.006, 0.001, 0.2, 0.4, 1e4, 9.81, 2.0]
    assert math.isclose(model.param_vector(d)[0], 1.0)
