"""Exact friction of a uniform line contact (docs/physics.md section 2).

One jaw touches the object along a line of width ``b`` with uniform normal
pressure ``n = N/b``; ``N`` is the normal force of ONE jaw.  Coordinates:
``z`` along the line from its midpoint ``o``; the CoM sits at ``z = c``.  The
twist of the object relative to the jaws is ``(w, om)``: ``w`` the CoM's
vertical velocity (m/s, up positive), ``om`` the angular velocity about the
jaw normal (rad/s).  The friction of one jaw on the object is the resultant
``F`` (N, up positive), its moment ``T`` about the CoM and ``M_o = T + c*F``
about ``o`` (N m).

The limit set (all wrenches the contact can transmit) is exactly

    |F| <= mu*N,   |M_o| <= (mu*N*b/4) * (1 - (F/(mu*N))**2),

a parabola with corners at ``(+-mu*N, 0)``.  (The ellipse used for soft
fingers lies outside it and is not conservative for this contact.)

This module is the single implementation of the law: the simulator calls
the compiled scalar kernels (``prox_step``, ``n_req_kernel`` ...), the public
functions below broadcast them over numpy arrays, and
:mod:`safegrasp.physics.symbolic` writes the same formula in CasADi (a test holds them
equal).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jitcache

__all__ = [
    "MODES", "STICK", "INCIPIENT_TRANSLATIONAL", "INCIPIENT_ROTATIONAL", "TRANSLATIONAL_SLIP",
    "ROTATIONAL_SLIP", "friction_wrench", "in_limit_set", "limit_moment", "n_min", "n_req",
    "mu_from_wrench", "grip_margin", "classify", "proximal_step", "dissipation", "prox_step", "n_req_kernel",
    "mu_from_wrench_kernel", "STICK_ROUNDING",
]

#: Mode labels, indexed by the integer codes used in arrays.
MODES = ("stick", "incipient_translational", "incipient_rotational", "translational_slip", "rotational_slip")
STICK, INCIPIENT_TRANSLATIONAL, INCIPIENT_ROTATIONAL, TRANSLATIONAL_SLIP, ROTATIONAL_SLIP = range(5)


# --------------------------------------------------------------------------
# scalar kernels (compiled; the one implementation)
# --------------------------------------------------------------------------


#: Relative rounding allowance of the stick test of :func:`prox_step`: a stick wrench at most this fraction of
#: ``mu*N`` outside the limit set is stick at the boundary (docs/physics.md section 3.2).
STICK_ROUNDING = 1e-12


@njit(**jitcache.INNER)
def _friction(w, om, N, mu, b, c):
    """Friction (F, T) of one jaw for a twist (w, om); (0, 0) at rest."""
    if N <= 0.0 or (w == 0.0 and om == 0.0):
        return 0.0, 0.0
    n = N / b
    a1 = -0.5 * b - c
    a2 = 0.5 * b - c
    # slip velocity at both ends of the line decides the mode without dividing by om
    s1 = w + om * a1
    s2 = w + om * a2
    if om == 0.0 or s1 * s2 >= 0.0:
        sg = 1.0 if (s1 + s2) > 0.0 else -1.0
        return -mu * N * sg, mu * N * c * sg
    sigma = 1.0 if om > 0.0 else -1.0
    zb = -w / om
    A = 0.5 * (a1 * a1 + a2 * a2)
    return sigma * mu * n * (2.0 * zb + 2.0 * c), sigma * mu * n * (zb * zb - A)


@njit(**jitcache.INNER)
def _limit_moment(F, N, mu, b):
    """Largest |M_o| the contact transmits with resultant F (negative if |F| > mu*N)."""
    muN = mu * N
    if muN <= 0.0:
        return -math.inf if F != 0.0 else 0.0
    r = F / muN
    return 0.25 * muN * b * (1.0 - r * r)


@njit(**jitcache.INNER)
def _in_limit_set(F, Mo, N, mu, b, rtol):
    muN = mu * N
    slack = rtol * (abs(muN) + 1e-300)
    if abs(F) > muN + slack:
        return False
    return abs(Mo) <= _limit_moment(F, N, mu, b) + slack * b


@njit(**jitcache.JIT)
def n_req_kernel(F, Mo, mu, b):
    """Compiled scalar :func:`n_req` (for other compiled code)."""
    return (2.0 * abs(Mo) + math.sqrt(4.0 * Mo * Mo + b * b * F * F)) / (mu * b)


@njit(**jitcache.INNER)
def mu_from_wrench_kernel(F, Mo, N, b):
    """Compiled scalar :func:`mu_from_wrench` (for other compiled code)."""
    if N <= 0.0:
        return 0.0
    return (2.0 * abs(Mo) + math.sqrt(4.0 * Mo * Mo + b * b * F * F)) / (b * N)


@njit(**jitcache.JIT)
def _dissipation_integral(w, om, a1, a2):
    """integral_{a1}^{a2} |w + om*z| dz (m^2/s)."""
    if om == 0.0:
        return abs(w) * (a2 - a1)
    z0 = -w / om
    if z0 <= a1 or z0 >= a2:
        return abs(w * (a2 - a1) + 0.5 * om * (a2 * a2 - a1 * a1))
    return 0.5 * abs(om) * ((a1 - z0) ** 2 + (a2 - z0) ** 2)


@njit(**jitcache.INNER)
def _prox_objective(w, om, w_hat, om_hat, N, m, I, mu, b, c, h):
    a1 = -0.5 * b - c
    a2 = 0.5 * b - c
    D = mu * (N / b) * _dissipation_integral(w, om, a1, a2)
    return 0.5 * (m * (w - w_hat) ** 2 + I * (om - om_hat) ** 2) + 2.0 * h * D


@njit(**jitcache.INNER)
def _newton_polish(z, p, q):
    for _ in range(2):  # two Newton steps take the closed form to full precision
        d = 3.0 * z * z + p
        if d == 0.0:
            break
        z = z - (z * z * z + p * z + q) / d
    return z


@njit(**jitcache.JIT)
def _cubic_roots(p, q):
    """Real roots of ``z^3 + p z + q = 0``: ``(count, r0, r1, r2)``."""
    D = 0.25 * q * q + p * p * p / 27.0
    if D > 0.0:
        sD = math.sqrt(D)
        # the larger-magnitude Cardano term first avoids cancellation
        u = -0.5 * q - sD if q > 0.0 else -0.5 * q + sD
        u = math.copysign(abs(u) ** (1.0 / 3.0), u)
        z = u - p / (3.0 * u) if u != 0.0 else 0.0
        return 1, _newton_polish(z, p, q), 0.0, 0.0
    if p == 0.0:
        return 1, 0.0, 0.0, 0.0
    r = 2.0 * math.sqrt(-p / 3.0)
    # clipped to [-1, 1] as min(1, max(-1, .)) does, written out: the builtins compile as functions of their own
    arg = 3.0 * q / (p * r)
    arg = arg if arg > -1.0 else -1.0
    arg = arg if arg < 1.0 else 1.0
    phi = math.acos(arg) / 3.0
    z0 = _newton_polish(r * math.cos(phi), p, q)
    z1 = _newton_polish(r * math.cos(phi - 2.0 * math.pi / 3.0), p, q)
    z2 = _newton_polish(r * math.cos(phi - 4.0 * math.pi / 3.0), p, q)
    return 3, z0, z1, z2


@njit(**jitcache.JIT)
def _stick_mode(F, Mo, N, mu, b, tol):
    if N <= 0.0:
        return STICK
    nr = n_req_kernel(F, Mo, mu, b)
    if nr <= 0.0 or N > (1.0 + tol) * nr:
        return STICK
    if abs(F) * (1.0 + tol) >= mu * N:
        return INCIPIENT_TRANSLATIONAL
    return INCIPIENT_ROTATIONAL


# inlined into its callers (jitcache.PUBLIC_STAGE): the simulator's step is a chain of dependent operations, and a call
# with its spills and returned tuple sits on that chain (measured: ~0.1 ms of a 30 000-step run)
@njit(**jitcache.PUBLIC_STAGE)
def prox_step(w_hat, om_hat, N, m, I, mu, b, c, h, tol):
    """One exact (Moreau-Jean) velocity step of the grasp.

    Solves ``min 1/2*|nu - nu_hat|_M^2 + 2h*D(nu)`` in closed form
    (docs/physics.md section 3), ``M = diag(m, I)``, ``D`` the dissipation of one
    jaw; the factor 2 counts both jaws.

    Returns ``(w, om, F, T, mode)``: the new twist, the friction of one jaw
    during the step (it obeys ``m*(w - w_hat) = 2h*F``, ``I*(om - om_hat) =
    2h*T``) and the mode code.  In stick the twist is exactly zero.
    """
    if N <= 0.0:  # no contact: free flight, no friction
        mode = STICK if (w_hat == 0.0 and om_hat == 0.0) else TRANSLATIONAL_SLIP
        return w_hat, om_hat, 0.0, 0.0, mode
    Fs = -m * w_hat / (2.0 * h)
    Ts = -I * om_hat / (2.0 * h)
    Mos = Ts + c * Fs
    # a stick wrench on the limit set's boundary may land a few ulps outside it: that is stick (the exact
    # minimiser is nu = 0 there), not a slide whose twist is rounding noise with no direction
    if _in_limit_set(Fs, Mos, N, mu, b, STICK_ROUNDING):
        return 0.0, 0.0, Fs, Ts, _stick_mode(Fs, Mos, N, mu, b, tol)

    muN = mu * N
    n = N / b
    a1 = -0.5 * b - c
    a2 = 0.5 * b - c
    A = 0.5 * (a1 * a1 + a2 * a2)
    # best consistent candidate, and best candidate overall as the fallback
    best_ok = math.inf
    best_any = math.inf
    r_ok = (0.0, 0.0, 0.0, 0.0, -1)
    r_any = (0.0, 0.0, Fs, Ts, STICK)
    best_any = _prox_objective(0.0, 0.0, w_hat, om_hat, N, m, I, mu, b, c, h)

    for sg in (1.0, -1.0):
        F = -muN * sg
        T = muN * c * sg
        w = w_hat + 2.0 * h * F / m
        om = om_hat + 2.0 * h * T / I
        J = _prox_objective(w, om, w_hat, om_hat, N, m, I, mu, b, c, h)
        if sg * w > 0.0 and sg * (w + om * a1) >= 0.0 and sg * (w + om * a2) >= 0.0:
            if J < best_ok:
                best_ok = J
                r_ok = (w, om, F, T, TRANSLATIONAL_SLIP)
        if J < best_any:
            best_any = J
            r_any = (w, om, F, T, TRANSLATIONAL_SLIP)

    for sigma in (1.0, -1.0):
        K = 2.0 * h * sigma * mu * n
        alpha = -m * K / I
        beta = m * K * A / I - m * om_hat - 2.0 * K
        gamma = -m * w_hat - 2.0 * K * c
        nr, z0, z1, z2 = _cubic_roots(beta / alpha, gamma / alpha)
        for j in range(nr):
            z = z0 if j == 0 else (z1 if j == 1 else z2)
            if not (a1 < z < a2):
                continue
            F = sigma * mu * n * (2.0 * z + 2.0 * c)
            T = sigma * mu * n * (z * z - A)
            w = w_hat + 2.0 * h * F / m
            om = om_hat + 2.0 * h * T / I
            J = _prox_objective(w, om, w_hat, om_hat, N, m, I, mu, b, c, h)
            if sigma * om > 0.0:
                if J < best_ok:
                    best_ok = J
                    r_ok = (w, om, F, T, ROTATIONAL_SLIP)
            if J < best_any:
                best_any = J
                r_any = (w, om, F, T, ROTATIONAL_SLIP)
    if r_ok[4] >= 0:
        return r_ok
    # Only reached when rounding puts the exact solution on a mode boundary:
    # the minimiser is still among the candidates, so take the least objective.
    return r_any


# --------------------------------------------------------------------------
# array kernels (broadcast loops over the scalar kernels)
# --------------------------------------------------------------------------

@njit(**jitcache.JIT)
def _friction_arr(w, om, N, mu, b, c, F, T):
    for i in range(w.size):
        F[i], T[i] = _friction(w[i], om[i], N[i], mu[i], b[i], c[i])


# One loop per kernel, not one loop taking the kernel as an argument: a cached
# function with a function-typed argument stores a new overload in every process
# (the argument's type is keyed on the dispatcher object), so the cache grows
# without end and, after ~130 entries, numba fails to load it.
@njit(**jitcache.JIT)
def _limit_moment_arr(F, N, mu, b, out):
    for i in range(out.size):
        out[i] = _limit_moment(F[i], N[i], mu[i], b[i])


@njit(**jitcache.JIT)
def _n_req_arr(F, Mo, mu, b, out):
    for i in range(out.size):
        out[i] = n_req_kernel(F[i], Mo[i], mu[i], b[i])


@njit(**jitcache.JIT)
def _mu_from_wrench_arr(F, Mo, N, b, out):
    for i in range(out.size):
        out[i] = mu_from_wrench_kernel(F[i], Mo[i], N[i], b[i])


@njit(**jitcache.JIT)
def _in_limit_set_arr(F, Mo, N, mu, b, rtol, out):
    for i in range(out.size):
        out[i] = _in_limit_set(F[i], Mo[i], N[i], mu[i], b[i], rtol[i])


@njit(**jitcache.JIT)
def _prox_arr(w_hat, om_hat, N, m, I, mu, b, c, h, tol, out, mode):
    for i in range(w_hat.size):
        r = prox_step(w_hat[i], om_hat[i], N[i], m[i], I[i], mu[i], b[i], c[i], h[i], tol[i])
        out[0, i], out[1, i], out[2, i], out[3, i] = r[0], r[1], r[2], r[3]
        mode[i] = r[4]


def _bcast(*args):
    arrs = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in args])
    shape = arrs[0].shape
    return shape, [np.ascontiguousarray(a).ravel() for a in arrs]


def _ret(shape, *flat):
    out = tuple(a.reshape(shape) for a in flat)
    if shape == ():
        out = tuple(o.item() for o in out)
    return out if len(out) > 1 else out[0]


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------

def friction_wrench(w, om, N, mu, b, c):
    """Friction of one jaw for a sliding twist.

    Parameters
    ----------
    w : array_like
        CoM velocity relative to the jaws (m/s, up positive).
    om : array_like
        Angular velocity relative to the jaws (rad/s).
    N : array_like
        Normal force of one jaw (N).
    mu, b, c : array_like
        Friction coefficient, line width (m), CoM offset from ``o`` (m).

    Returns
    -------
    F, T : ndarray or float
        Friction resultant on the object (N, up positive) and its moment about
        the CoM (N m); ``M_o = T + c*F``.  For ``om = 0`` or an ICR outside the
        line this is translational slip (``|F| = mu*N``), otherwise rotational
        slip.  At ``w = om = 0`` the law is set-valued (the whole limit set);
        the minimum-norm element ``(0, 0)`` is returned.
    """
    shape, (w, om, N, mu, b, c) = _bcast(w, om, N, mu, b, c)
    F = np.empty_like(w)
    T = np.empty_like(w)
    _friction_arr(w, om, N, mu, b, c, F, T)
    return _ret(shape, F, T)


def limit_moment(F, N, mu, b):
    """Largest ``|M_o|`` (N m) the contact transmits with resultant ``F``.

    ``(mu*N*b/4)*(1 - (F/(mu*N))**2)``; negative when ``|F| > mu*N``.
    """
    shape, arrs = _bcast(F, N, mu, b)
    out = np.empty_like(arrs[0])
    _limit_moment_arr(*arrs, out)
    return _ret(shape, out)


def in_limit_set(F, M_o, N, mu, b, rtol=0.0):
    """Whether the wrench ``(F, M_o)`` lies in the limit set of one jaw.

    ``rtol`` widens the set by ``rtol*mu*N`` in ``F`` and ``rtol*mu*N*b`` in
    ``M_o`` (for checking computed wrenches against round-off).
    """
    shape, arrs = _bcast(F, M_o, N, mu, b, rtol)
    out = np.empty(arrs[0].size, dtype=np.bool_)
    _in_limit_set_arr(*arrs, out)
    return _ret(shape, out)


def n_min(a, c, m, mu, b, g=9.81):
    """Least normal force per jaw that holds the object in stick (N).

    ``N_min = (|F|/mu)*(2|c|/b + sqrt(1 + 4c^2/b^2))`` with
    ``F = m*(g + a)/2``; ``a`` is the upward jaw acceleration (m/s^2), ``c``
    the CoM offset (m).  With ``c = 0`` it is ``m*(g + a)/(2*mu)``.
    """
    a, c, m, mu, b, g = (np.asarray(x, dtype=float) for x in (a, c, m, mu, b, g))
    F = 0.5 * m * (g + a)
    q = 2.0 * c / b
    out = np.abs(F) / mu * (np.abs(q) + np.sqrt(1.0 + q * q))
    return out.item() if out.shape == () else out


def n_req(F, M_o, mu, b):
    """Least normal force per jaw whose limit set contains ``(F, M_o)`` (N).

    ``N_req = (2|M_o| + sqrt(4*M_o^2 + b^2*F^2)) / (mu*b)``;
    ``N_req(F, c*F) = N_min``.
    """
    shape, arrs = _bcast(F, M_o, mu, b)
    out = np.empty_like(arrs[0])
    _n_req_arr(*arrs, out)
    return _ret(shape, out)


def mu_from_wrench(F, M_o, N, b):
    """Friction coefficient from a sliding wrench: ``(2|M_o| + sqrt(4M_o^2 + b^2F^2))/(b*N)``.

    Exact in any slip mode (the wrench is then on the boundary of the limit
    set); in stick it is the least coefficient that would hold, ``<= mu``.
    """
    shape, arrs = _bcast(F, M_o, N, b)
    out = np.empty_like(arrs[0])
    _mu_from_wrench_arr(*arrs, out)
    return _ret(shape, out)


def grip_margin(N, F, M_o, mu, b):
    """Grip margin ``N / N_req(F, M_o)``: >= 1 in stick, 1 on the boundary (inf for a zero wrench)."""
    nr = np.asarray(n_req(F, M_o, mu, b), dtype=float)
    with np.errstate(divide="ignore"):
        out = np.where(nr > 0, np.asarray(N, dtype=float) / np.where(nr > 0, nr, 1.0), np.inf)
    return out.item() if out.shape == () else out


def classify(w, om, F, M_o, N, mu, b, c, tol=1e-3):
    """Mode label of a state: twist ``(w, om)`` and the friction ``(F, M_o)`` of one jaw.

    With ``nu = 0``: ``stick`` if the grip margin ``N/N_req(F, M_o)`` exceeds
    ``1 + tol``; otherwise incipient, ``incipient_translational`` if the
    wrench is at a corner of the limit set (``|F| >= mu*N/(1 + tol)``), else
    ``incipient_rotational``.  With ``nu != 0``: ``translational_slip`` if
    ``om = 0`` or the ICR ``-w/om`` lies outside the line, else
    ``rotational_slip``.
    """
    if w == 0.0 and om == 0.0:
        return MODES[_stick_mode(float(F), float(M_o), float(N), float(mu), float(b), float(tol))]
    a1, a2 = -b / 2 - c, b / 2 - c
    s1, s2 = w + om * a1, w + om * a2
    return MODES[TRANSLATIONAL_SLIP if (om == 0.0 or s1 * s2 >= 0.0) else ROTATIONAL_SLIP]


def dissipation(w, om, N, mu, b, c):
    """Dissipation function of one jaw ``D = mu*(N/b)*integral |w + om*(z - c)| dz`` (W).

    ``D(nu) = -(F*w + T*om)`` for the friction of that twist: friction power
    is ``-D <= 0``.
    """
    a1, a2 = -b / 2 - c, b / 2 - c
    return mu * (N / b) * _dissipation_integral(float(w), float(om), float(a1), float(a2))


def proximal_step(w_hat, om_hat, N, m, I, mu, b, c, h, tol=1e-3):
    """Exact backward-Euler step of the relative twist (docs/physics.md section 3).

    Parameters
    ----------
    w_hat, om_hat : array_like
        Free twist after gravity, jaw acceleration and any velocity step
        (m/s, rad/s).
    N : array_like
        Normal force of one jaw during the step (N).
    m, I, mu, b, c : array_like
        Mass (kg), inertia about the CoM (kg m^2), friction coefficient,
        width (m), CoM offset (m).
    h : array_like
        Time step (s).
    tol : float
        Incipient tolerance on the grip margin.

    Returns
    -------
    w, om, F, T : ndarray or float
        New twist and the friction of one jaw over the step.
    mode : ndarray of int or int
        Index into :data:`MODES`.
    """
    shape, arrs = _bcast(w_hat, om_hat, N, m, I, mu, b, c, h, tol)
    out = np.empty((4, arrs[0].size))
    mode = np.empty(arrs[0].size, dtype=np.int64)
    _prox_arr(*arrs, out, mode)
    return _ret(shape, out[0], out[1], out[2], out[3], mode)


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
