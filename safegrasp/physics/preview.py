"""The preview law's knowledge: the requirement of the planned motion, and online estimates of the object
(docs/physics.md section 8).

The gripper knows the jaws' planned motion (the design's ``[motion]``:
piecewise-constant acceleration ``a_j`` from ``t_j`` on, and any ideal
velocity step ``dV_j`` at ``t_j``).  At every call the preview law bounds the
normal force the motion will need, with the object's parameters it is not yet
sure of taken at the worst it still believes possible:

* ``m_req``: the heaviest mass in ``[uncertainty]``, narrowed to
  ``m_hat + 3*sigma_m`` once the friction measured in stick (``|F| =
  m*(g + a)/2``) has told it the mass (a measured mass above the set's is
  believed over the set);
* ``c_req``: the farthest CoM offset in ``[uncertainty]``, narrowed with
  ``estimator.com = "moment"`` to ``|c_hat| + 3*sigma_c`` from the moment
  measured in stick, ``M_o = c*F`` (least squares ``c_hat = sum(M_o*F)/sum(F^2)``;
  likewise believed beyond the set);
* ``mu_req``: the lowest friction in ``[uncertainty]``, raised only by
  evidence of a higher one (the estimator's lower confidence bound).

A measured sample counts as stick, and so informs ``m_hat`` and ``c_hat``, only
if it sits clearly inside the limit set of ``mu_req``: ``N >= (1 + delta)*N_req(F,
M_o; mu_req)`` with ``delta`` a few noise deviations of the ratio, and ``|F|``
is at least ten noise deviations (below that ``M_o/F`` is noise).  Since
``mu_req <= mu``, a sample that passes is inside the true limit set too.

The requirement of segment ``j`` is ``k_mu*N_min(a_j, c_req; m_req, mu_req)``;
an ideal velocity step ``dV`` needs, to keep the slip it causes within
``s = tuning.slip_tol``, a grip of ``k_mu*(m_req/(2*mu_req))*(g_e + dV^2/(2*s))*f(c_req)``
with ``g_e = +-(g + a)`` by the step's direction and ``f(c) = 2|c|/b + sqrt(1
+ 4c^2/b^2)``, for the ``2*s/|dV|`` the slip lasts.  The envelope
``E(t) = max_j (r_j - R*max(0, t_j - t - T_lead))`` over the pieces within the
horizon ``[t, t + H]`` is the least force from which a drive that raises the
force at most ``R = k*max_speed`` N/s, starting ``T_lead`` late (the
controller period and the drive's lag), still meets every coming
requirement -- the same rate-limited envelope as the no-slip bound, evaluated
online with no optimiser in the loop.
"""
from __future__ import annotations

import math

from numba import njit

from .. import jitcache
from . import layout as L
from .contact import n_req_kernel

__all__ = ["acceleration_at", "envelope", "update_estimates", "holding_factor", "velocity_jump"]


@njit(**jitcache.JIT)
def holding_factor(c, b):
    """``N_min/(|F|/mu) = 2|c|/b + sqrt(1 + 4c^2/b^2)``: what an offset costs over a centred object."""
    q = 2.0 * c / b
    return abs(q) + math.sqrt(1.0 + q * q)


@njit(**jitcache.JIT)
def acceleration_at(t, seg_t, seg_a):
    """The planned jaw acceleration at time ``t`` (m/s^2, up +; the segment with ``t_j < t``)."""
    j = 0
    while j + 1 < seg_t.size and seg_t[j + 1] < t:
        j += 1
    return seg_a[j]


@njit(**jitcache.INNER)
def velocity_jump(j, seg_t, seg_v, seg_a):
    """The ideal velocity step at the start of segment ``j`` (m/s)."""
    if j == 0:
        return seg_v[0]
    return seg_v[j] - (seg_v[j - 1] + seg_a[j - 1] * (seg_t[j] - seg_t[j - 1]))


@njit(**jitcache.INNER)
def _reach(r, t0, t, R, lead):
    """The force needed now to meet ``r`` from ``t0`` on with a drive of rate ``R`` starting ``lead`` late."""
    if t0 <= t + lead:
        return r
    if math.isinf(R):
        return -math.inf
    return r - R * (t0 - t - lead)


@njit(**jitcache.JIT)
def envelope(t, horizon, seg_t, seg_v, seg_a, k_mu, m, c, mu, b, g, slip_target, R, lead):
    """The rate-limited requirement envelope ``E(t)`` (N per jaw) over ``[t, t + horizon]`` (module docstring)."""
    f = holding_factor(c, b)
    E = 0.0
    n = seg_t.size
    for j in range(n):
        t0 = seg_t[j]
        t1 = seg_t[j + 1] if j + 1 < n else math.inf
        if t1 <= t or t0 > t + horizon:     # a piece that ended at t needs nothing more
            continue
        a = seg_a[j]
        r = k_mu * 0.5 * m * abs(g + a) / mu * f
        E = max(E, _reach(r, t0, t, R, lead))
        dV = velocity_jump(j, seg_t, seg_v, seg_a) if j > 0 else 0.0
        if dV != 0.0 and slip_target > 0.0:
            ge = (g + a) if dV > 0.0 else -(g + a)
            r_imp = k_mu * m / (2.0 * mu) * (ge + dV * dV / (2.0 * slip_target)) * f
            if t0 + 2.0 * slip_target / abs(dV) >= t:       # still slipping through it, or to come
                E = max(E, _reach(r_imp, t0, t, R, lead))
    return E


@njit(**jitcache.INNER)
def update_estimates(cs, N, F, Mo, a, b, g, mu_req, sigma_F, sigma_M, use_moment, m_hi, c_worst, count):
    """Fold one measured sample into the mass and CoM estimates; set ``m_req`` and ``c_req`` in ``cs``.

    State ``cs`` (:class:`safegrasp.physics.layout.CS`): ``sum_F2`` (N^2),
    ``sum_MF`` (N^2 m), ``n_mass`` (stick samples), ``sum_m`` (kg), ``c_hat``,
    ``c_req`` (m), ``m_req`` (kg).  ``count = False``: the sample may not be
    taken for stick whatever it shows (the estimates are only recomputed).
    """
    aF = abs(F)
    if count and N > 0.0 and aF > 10.0 * sigma_F and aF > 0.0:
        nr = n_req_kernel(F, Mo, mu_req, b)
        delta = 0.02 + 3.0 * (sigma_F + 2.0 * sigma_M / b) / aF
        if N >= (1.0 + delta) * nr and g + a > 0.0:
            cs[L.CS_n_mass] += 1.0
            cs[L.CS_sum_m] += 2.0 * aF / (g + a)
            if use_moment:
                cs[L.CS_sum_F2] += F * F
                cs[L.CS_sum_MF] += Mo * F
    if cs[L.CS_n_mass] > 0.0:
        m_hat = cs[L.CS_sum_m] / cs[L.CS_n_mass]
        s_m = 2.0 * sigma_F / (g + a if g + a > 0.0 else g) / math.sqrt(cs[L.CS_n_mass])
        # narrowed within the set; a measured mass outside it is believed over the set
        m_up = m_hat + 3.0 * s_m + 1e-9 * m_hat
        cs[L.CS_m_req] = min(m_hi, m_up) if m_hat <= m_hi else m_up
    else:
        cs[L.CS_m_req] = m_hi
    if use_moment and cs[L.CS_sum_F2] > 0.0:
        c_hat = cs[L.CS_sum_MF] / cs[L.CS_sum_F2]
        s_c = math.sqrt((sigma_M * sigma_M + c_hat * c_hat * sigma_F * sigma_F) / cs[L.CS_sum_F2])
        cs[L.CS_c_hat] = c_hat
        c_up = abs(c_hat) + 3.0 * s_c + 1e-6
        cs[L.CS_c_req] = min(c_worst, c_up) if abs(c_hat) <= c_worst else c_up
    else:
        cs[L.CS_c_req] = c_worst


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
