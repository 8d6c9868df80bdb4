"""The line-contact friction law against closed forms, quadrature and a brute-force solver."""
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st, HealthCheck

from safegrasp.physics import contact
from safegrasp.physics.contact import (friction_wrench, n_min, n_req, mu_from_wrench, limit_moment, in_limit_set,
                               proximal_step, dissipation, classify, MODES)

G = 9.81


# -------------------------------------------------------------- closed forms

def test_paper_numbers():
    # docs/physics.md section 5: c = 1 mm, m = 1 kg, mu = 0.4, b = 0.2 m
    assert n_min(0.0, 0.001, 1.0, 0.4, 0.2) == pytest.approx(12.3857, abs=5e-5)
    assert n_min(0.0, 0.0, 1.0, 0.4, 0.2) == pytest.approx(G / (2 * 0.4), rel=1e-15)


@given(a=st.floats(-5, 20), c=st.floats(-0.099, 0.099), m=st.floats(0.05, 10), mu=st.floats(0.05, 2))
def test_n_req_of_stick_wrench_is_n_min(a, c, m, mu):
    b = 0.2
    F = m * (G + a) / 2
    assert n_req(F, c * F, mu, b) == pytest.approx(n_min(a, c, m, mu, b), rel=1e-12)
    # the stick wrench is on the boundary of the limit set at exactly N_min
    N = n_min(a, c, m, mu, b)
    assert abs(c * F) == pytest.approx(limit_moment(F, N, mu, b), rel=1e-9, abs=1e-12)


def test_n_min_monotone():
    b, mu = 0.2, 0.4
    cs = np.linspace(0, 0.099, 50)
    assert np.all(np.diff(n_min(0.0, cs, 1.0, mu, b)) > 0)
    assert n_min(0.0, 0.01, 1.0, mu, b) == pytest.approx(n_min(0.0, -0.01, 1.0, mu, b), rel=1e-15)


def test_ellipse_is_not_conservative():
    # the soft-finger ellipse (F/muN)^2 + (M/(muN b/4))^2 <= 1 admits wrenches the parabola does not
    b, mu, N = 0.2, 0.4, 10.0
    F = 0.9 * mu * N
    M_ellipse = (mu * N * b / 4) * math.sqrt(1 - 0.9 ** 2)
    assert M_ellipse > limit_moment(F, N, mu, b)
    assert not in_limit_set(F, M_ellipse, N, mu, b)


# -------------------------------------------------------- friction of a twist

def _quadrature_wrench(w, om, N, mu, b, c, n=200001):
    """Pointwise Coulomb law integrated numerically (independent of the closed form)."""
    z = np.linspace(-b / 2, b / 2, n)
    s = w + om * (z - c)
    f = -mu * (N / b) * np.sign(s)
    F = np.trapezoid(f, z)
    T = np.trapezoid(f * (z - c), z)
    return F, T


twists = st.tuples(st.floats(-1, 1), st.floats(-20, 20)).filter(lambda t: abs(t[0]) + abs(t[1]) > 1e-6)


@settings(max_examples=60, deadline=None)
@given(tw=twists, c=st.floats(-0.095, 0.095), N=st.floats(0.1, 100), mu=st.floats(0.05, 1.5))
def test_wrench_matches_quadrature(tw, c, N, mu):
    b = 0.2
    w, om = tw
    F, T = friction_wrench(w, om, N, mu, b, c)
    Fq, Tq = _quadrature_wrench(w, om, N, mu, b, c)
    scale = mu * N
    assert F == pytest.approx(Fq, abs=1e-4 * scale)
    assert T == pytest.approx(Tq, abs=1e-4 * scale * b)


@given(tw=twists, c=st.floats(-0.099, 0.099), N=st.floats(0.01, 100), mu=st.floats(0.05, 1.5))
def test_sliding_wrench_on_boundary_and_dissipative(tw, c, N, mu):
    b = 0.2
    w, om = tw
    F, T = friction_wrench(w, om, N, mu, b, c)
    Mo = T + c * F
    assert in_limit_set(F, Mo, N, mu, b, rtol=1e-12)
    # sliding friction lies ON the boundary: at a corner or on the parabola
    on_parabola = abs(abs(Mo) - limit_moment(F, N, mu, b)) <= 1e-9 * mu * N * b
    at_corner = abs(abs(F) - mu * N) <= 1e-12 * mu * N
    assert on_parabola or at_corner
    # friction power is never positive and equals minus the dissipation
    P = F * w + T * om
    assert P <= 1e-12 * mu * N * (abs(w) + abs(om) * b)
    assert -P == pytest.approx(dissipation(w, om, N, mu, b, c), rel=1e-9, abs=1e-12)
    # the friction coefficient is recovered exactly from a sliding wrench
    assert mu_from_wrench(F, Mo, N, b) == pytest.approx(mu, rel=1e-9)


def test_translational_and_rotational_closed_forms():
    b, mu, N, c = 0.2, 0.4, 10.0, 0.01
    F, T = friction_wrench(-0.1, 0.0, N, mu, b, c)   # pure translation down (paper eq 4, 5)
    assert F == pytest.approx(mu * N) and T == pytest.approx(-mu * N * c)
    # rotation about the CoM: ICR at z' = 0 -> F = 2*mu*n*c, T = mu*n*(-A)
    F, T = friction_wrench(0.0, 1.0, N, mu, b, c)
    n, A = N / b, ((b / 2 + c) ** 2 + (b / 2 - c) ** 2) / 2
    assert F == pytest.approx(mu * n * 2 * c) and T == pytest.approx(-mu * n * A)
    # at rest the law is set-valued: the minimum-norm element
    assert friction_wrench(0.0, 0.0, N, mu, b, c) == (0.0, 0.0)


def test_classify_labels():
    b, mu, c = 0.2, 0.4, 0.01
    F = 4.905
    Nm = n_min(0, c, 1, mu, b)
    assert classify(0, 0, F, c * F, 2 * Nm, mu, b, c) == "stick"
    assert classify(0, 0, F, c * F, Nm * (1 + 1e-4), mu, b, c) == "incipient_rotational"
    N0 = n_min(0, 0, 1, mu, b)
    assert classify(0, 0, F, 0.0, N0 * (1 + 1e-4), mu, b, 0.0) == "incipient_translational"
    assert classify(-0.1, 0.0, mu * 10, 0, 10, mu, b, c) == "translational_slip"
    assert classify(-0.001, -1.0, 0, 0, 10, mu, b, c) == "rotational_slip"
    assert classify(-1.0, -1.0, 0, 0, 10, mu, b, c) == "translational_slip"   # ICR at z' = -1 m, outside


# ------------------------------------------------------------ proximal step

@st.composite
def prox_inputs(draw, smallest=1e-6):
    b = draw(st.floats(0.02, 0.5))
    c = draw(st.floats(-0.45, 0.45)) * b
    m = draw(st.floats(0.05, 5))
    I = m * b * b * draw(st.floats(0.01, 1.0))
    mu = draw(st.floats(0.1, 1.2))
    N = draw(st.floats(0.05, 50))
    h = draw(st.sampled_from([1e-5, 1e-4, 1e-3]))
    # free twist on the scale of what friction can stop in one step, so all modes occur
    sw = 2 * h * mu * N / m
    so = 2 * h * mu * N * b / I
    # zero, or at least `smallest` of what friction stops in one step (smaller is round-off, not physics)
    scale = st.one_of(st.just(0.0), st.floats(smallest, 3.0).flatmap(lambda x: st.sampled_from([x, -x])))
    w_hat = draw(scale) * sw
    om_hat = draw(scale) * so
    return dict(w_hat=w_hat, om_hat=om_hat, N=N, m=m, I=I, mu=mu, b=b, c=c, h=h)


def _objective(w, om, p):
    return (0.5 * (p["m"] * (w - p["w_hat"]) ** 2 + p["I"] * (om - p["om_hat"]) ** 2)
            + 2 * p["h"] * dissipation(w, om, p["N"], p["mu"], p["b"], p["c"]))


@settings(max_examples=300, deadline=None)
@given(p=prox_inputs())
def test_prox_step_consistent(p):
    w, om, F, T, mode = proximal_step(**p)
    m, I, h, N, mu, b, c = (p[k] for k in ("m", "I", "h", "N", "mu", "b", "c"))
    # momentum balance of the impulse
    assert m * (w - p["w_hat"]) == pytest.approx(2 * h * F, rel=1e-9, abs=1e-15 * m)
    assert I * (om - p["om_hat"]) == pytest.approx(2 * h * T, rel=1e-9, abs=1e-15 * I)
    # friction inside the limit set; stick means exactly zero twist
    assert in_limit_set(F, T + c * F, N, mu, b, rtol=1e-9)
    if MODES[mode] in ("stick", "incipient_translational", "incipient_rotational"):
        assert w == 0.0 and om == 0.0
    else:
        assert (w, om) != (0.0, 0.0)
        # maximum dissipation: the friction is the law's wrench of the new twist
        Fw, Tw = friction_wrench(w, om, N, mu, b, c)
        assert F == pytest.approx(Fw, rel=1e-7, abs=1e-9 * mu * N)
        assert T == pytest.approx(Tw, rel=1e-7, abs=1e-9 * mu * N * b)
        assert MODES[mode] == classify(w, om, F, T + c * F, N, mu, b, c)
    # friction never adds energy: the step is a contraction toward rest in the M-norm
    assert m * w * w + I * om * om <= (m * p["w_hat"] ** 2 + I * p["om_hat"] ** 2) * (1 + 1e-12)


cvxpy = pytest.importorskip("cvxpy")


def _brute_force(p, n=32000):
    """The same convex problem solved by a conic solver, D by midpoint quadrature."""
    b, c = p["b"], p["c"]
    z = (np.arange(n) + 0.5) / n * b - b / 2 - c      # CoM coordinates
    dz = b / n
    sm, si = math.sqrt(p["m"]), math.sqrt(p["I"])
    # solve in M-normalised coordinates x = M^(1/2) nu / s, s = |nu_hat|_M: the quadratic term is
    # isotropic (curvature 1 in both directions), so the solver's tolerance means the same for w and om
    s = math.sqrt(p["m"] * p["w_hat"] ** 2 + p["I"] * p["om_hat"] ** 2)
    x = cvxpy.Variable(2)
    x_hat = np.array([sm * p["w_hat"], si * p["om_hat"]]) / s
    w, om = (s / sm) * x[0], (s / si) * x[1]
    J = (0.5 * cvxpy.sum_squares(x - x_hat)
         + 2 * p["h"] * p["mu"] * p["N"] / b * dz / s ** 2 * cvxpy.sum(cvxpy.abs(w + om * z)))
    prob = cvxpy.Problem(cvxpy.Minimize(J))
    # the reference solver's tolerance: as tight as Clarabel manages on this instance
    for tol in (1e-10, 1e-9, 1e-8):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)   # "may be inaccurate": judged by the status below
                prob.solve(solver="CLARABEL", tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
            break
        except cvxpy.error.SolverError:
            continue
    # at a stick optimum (the kink of D) Clarabel may flag its last digits; the point is still compared
    assert prob.status in ("optimal", "optimal_inaccurate")
    return (s / sm) * float(x.value[0]), (s / si) * float(x.value[1])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=prox_inputs(smallest=1e-3))   # deeper in stick the conic solve is ill-conditioned (answer: 0)
def test_prox_step_agrees_with_brute_force(p):
    w, om, F, T, mode = proximal_step(**p)
    if p["w_hat"] == 0.0 and p["om_hat"] == 0.0:
        assert (w, om) == (0.0, 0.0)
        return
    wb, ob = _brute_force(p)
    # the closed form is the exact minimiser: never worse than the conic solution
    assert _objective(w, om, p) <= _objective(wb, ob, p) + 1e-9 * (1e-12 + abs(_objective(wb, ob, p)))
    # and the same point (to quadrature and solver accuracy, relative to the free twist)
    # (32 000 quadrature cells: the reference's own error is ~1e-6 of the free twist)
    assert w == pytest.approx(wb, abs=5e-5 * abs(p["w_hat"]) + 5e-5 * p["b"] * abs(p["om_hat"]) + 1e-12)
    assert om == pytest.approx(ob, abs=5e-5 * abs(p["om_hat"]) + 5e-5 * abs(p["w_hat"]) / p["b"] + 1e-12)


def test_cubic_roots_accuracy():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        p, q = rng.normal(size=2) * 10.0 ** rng.uniform(-6, 2, size=2)
        k, *r = contact._cubic_roots(p, q)
        ref = np.roots([1, 0, p, q])
        real = np.sort(ref[np.abs(ref.imag) < 1e-7 * (1 + np.abs(ref.real))].real)
        got = np.sort(np.array(r[:k]))
        for z in got:
            assert abs(z ** 3 + p * z + q) <= 1e-9 * (abs(z) ** 3 + abs(p * z) + abs(q) + 1e-300)
        assert k >= 1
        if k == 3 and len(real) == 3:
            assert np.allclose(got, real, rtol=1e-6, atol=1e-9 * (1 + np.abs(real).max()))
