"""The preview law's slip reflex and its evidence beyond the declared set (docs/physics.md section 8.2).

A declared ``[uncertainty]`` is a guess; these are the parts of the preview
law (:mod:`safegrasp.physics.controllers`) that believe the measurements when
they leave it.  Everything here reads only what the controller has: the
sampled, delayed, noisy measurement ``(N, F, M_o)``, the planned motion and
the law's own commands.

Slip detector (:func:`detect`)
    In stick the friction carries the load, ``|F| = m*(g + a)/2``, whatever
    the grip: while the planned acceleration is steady the measured ``|F|``
    does not change.  In any slip the wrench lies on the limit set of the
    true friction, and ``|F|`` follows the grip.  A sample is a *slip* when
    ``|F|`` has left its reference -- an exponentially weighted mean of the
    samples since the planned motion last changed (time constant
    :data:`TAU_REF`) -- by more than ``Z_DETECT`` noise deviations (plus
    :data:`REL_FLOOR` of it, the resolution of a noise-free sensor) *and*
    the wrench is at the limit set of the friction proven so far
    (``mu_from_wrench >= mu_hat - 3*sigma_r``; a sample strictly inside it
    surely sticks).  The planned motion is not steady around a change of
    acceleration (for the sensor filter's settling time ``P.settle`` and a
    period) nor through a planned slip (an ideal velocity step, for the
    ``2*slip_target/|dV|`` the law plans it to last).  False alarms: the
    deviation of a stick sample from its reference is Gaussian with standard
    deviation ``sigma_F*sqrt(1 + ref_var)``, so a sample raises one with
    probability ``2*Phi(-Z_DETECT) = 2.0e-9``, about 2e-6 over a run of a
    thousand samples.
Evidence over declaration
    After a slip the friction is the slip's: the law plans with the
    estimator's ``mu_hat`` (exact in slip, a lower bound always) instead of
    ``max(mu_lo, mu_hat)``.  If that lowers the friction it planned with, the
    samples it took for stick may have slid, and its mass and offset
    statistics start again.  Outside slip episodes the measured load proves
    a mass ``m_lb = max(2|F|/(g + a) - 3*sigma_m)`` (in stick ``2|F|/(g + a) =
    m``, sliding down it is less); a proven mass above the set's heaviest
    raises the mass the law plans with.
Reflex (:func:`episode`, :func:`reflex_command`)
    A slip opens an *episode* with a floor under the envelope: what holding
    needs with the evidence now, ``k_mu*m*(g + a)/(2*mu_hat)*f(c_req)``; the
    command rises at once, as fast as the drive allows, to it (deadbeat on
    the law's model of its drive).  While the wrench stays at the limit set,
    no sample confirms stick and the object is not being decelerated (its
    ``|F|`` below the load of the mass known), the floor is raised by
    ``delta + STEP`` every ``2*(lead + delay) + 5*T_s``; a creep that never
    ends is raised after ``0.01 s + 10`` such periods too.  The episode
    closes, and its floor goes, once stick is confirmed by the stick test of
    the evidence (``N_CONFIRM`` samples and ``T_CONFIRM`` s).
Drive model and cap (:func:`predicted`, :func:`drive_model`)
    The law replays its own commands through the drive's model (the lag and
    the acceleration limit, :func:`safegrasp.physics.drive.jaw_step`) and
    keeps the jaws' displacement over the last periods: the force now is the
    delayed sample plus ``k`` times what the jaws moved since it was taken,
    and the force the jaws' speed commits to is ``k`` times their stopping
    distance.  No command lets the committed force pass the cap (``P.cap``
    less three noise deviations): the law holds at most at the crush limit
    less a margin, and says so (``CS.needed``: what it would have needed).
"""
from __future__ import annotations

import math

from numba import njit

from .. import jitcache
from . import layout as L
from .contact import mu_from_wrench_kernel
from .drive import jaw_step
from .preview import velocity_jump

__all__ = ["Z_DETECT", "TAU_REF", "REL_FLOOR", "T_CONFIRM", "N_CONFIRM", "STEP", "T_PROBE_SLIDE", "STEADY", "CHANGING", "PLANNED_SLIP",
           "steady_code", "detect", "friction_to_plan", "mass_evidence", "episode", "ratchet_period", "stop_distance",
           "predicted", "reflex_command", "drive_model", "delay_periods"]

#: Noise deviations a change of the load must exceed to count as a slip.
Z_DETECT = 6.0
#: Time constant of the detector's reference load (s).
TAU_REF = 0.01
#: The detector's resolution without noise, relative to the load.
REL_FLOOR = 1e-3
#: An episode closes after stick has been confirmed for this long (s) ...
T_CONFIRM = 0.005
#: ... and in at least this many samples.
N_CONFIRM = 10.0
#: What a raise of the floor adds over the stick test's own margin ``delta`` (relative).
STEP = 0.01
#: A slip within this long after the friction probe ended is the probe's own slide, not one to react to (s).
T_PROBE_SLIDE = 0.02
#: The planned motion at a sample: steady, its acceleration changing, a planned slip (an ideal velocity step).
STEADY, CHANGING, PLANNED_SLIP = 0, 1, 2


@njit(**jitcache.INNER)
def steady_code(ts, seg_t, seg_v, seg_a, period, settle, slip_target):
    """What the planned motion does at the sample time ``ts`` (s): :data:`STEADY`, :data:`CHANGING` or
    :data:`PLANNED_SLIP`.

    Changing: an acceleration changes within ``[ts - settle - period, ts + period/2]``
    (the sample's load may belong to either side, the filter still settling);
    a planned slip: an ideal velocity step ``dV`` at ``t_j <= ts + period/2``
    with ``ts <= t_j + 2*slip_target/|dV| + settle + period``.
    """
    lo = ts - settle - period
    hi = ts + 0.5 * period
    code = STEADY
    for j in range(1, seg_t.size):
        tj = seg_t[j]
        dV = velocity_jump(j, seg_t, seg_v, seg_a)
        if dV != 0.0 and tj <= hi and ts <= tj + 2.0 * slip_target / abs(dV) + settle + period:
            code = PLANNED_SLIP
        elif code == STEADY and lo <= tj and tj <= hi and seg_a[j] != seg_a[j - 1]:
            code = CHANGING
    return code


@njit(**jitcache.JIT)
def detect(cs, P, N, F, Mo, a_s, mu_hat, code):
    """Fold a sample into the slip detector: ``(slip, changed, at_limit, steady, ended)`` (module docstring).

    ``changed``: ``|F|`` left its reference; ``at_limit``: the wrench is at
    the limit set of ``mu_hat``; ``steady``: the planned motion is steady and
    the sample shows contact; ``ended``: a planned slip ended at this sample.
    """
    b, sF, sM = P[L.P_b], P[L.P_sigma_F], P[L.P_sigma_M]
    touch = N > P[L.P_contact]
    rho = mu_from_wrench_kernel(F, Mo, N, b)
    q = 4.0 * sM / b
    s_r = math.sqrt(sF * sF * (1.0 + rho * rho) + q * q) / N
    at_limit = touch and rho >= mu_hat * (1.0 - 1e-6) - 3.0 * s_r
    ended = cs[L.CS_plan] == PLANNED_SLIP and code == STEADY
    cs[L.CS_plan] = code
    if not (touch and code == STEADY and P[L.P_g] + a_s > 0.0):
        cs[L.CS_ref_n] = 0.0
        return False, False, at_limit, False, ended
    load = abs(F)
    if cs[L.CS_ref_n] == 0.0:            # a new reference: from this sample on
        cs[L.CS_ref_F] = load
        cs[L.CS_ref_var] = 1.0
        cs[L.CS_ref_n] = 1.0
        return False, False, at_limit, True, ended
    ref = cs[L.CS_ref_F]
    changed = abs(load - ref) > Z_DETECT * sF * math.sqrt(1.0 + cs[L.CS_ref_var]) + REL_FLOOR * ref
    beta = max(min(1.0, P[L.P_period] / TAU_REF), 1.0 / (cs[L.CS_ref_n] + 1.0))
    cs[L.CS_ref_F] = ref + beta * (load - ref)
    cs[L.CS_ref_var] = (1.0 - beta) * (1.0 - beta) * cs[L.CS_ref_var] + beta * beta
    cs[L.CS_ref_n] += 1.0
    return changed and at_limit, changed, at_limit, True, ended


@njit(**jitcache.INNER)
def friction_to_plan(cs, P, known, mu_hat, slip, probing):
    """The friction the law plans with; a slip makes it the slip's (and restarts the statistics if lower).

    ``known``: the estimator is ``known`` (``mu_hat = mu``).  A slip ends the
    friction probe (``probing``: it was the probe's own slide).
    """
    before = mu_hat if (known or cs[L.CS_slip_seen] > 0.0) else max(P[L.P_mu_lo], mu_hat)
    if slip:        # the slip measured the friction: nothing is left for the probe to find
        cs[L.CS_slip_seen] = 1.0
        cs[L.CS_probe_done] = 1.0
    mu_req = mu_hat if (known or cs[L.CS_slip_seen] > 0.0) else max(P[L.P_mu_lo], mu_hat)
    if slip and not probing and mu_req < before:
        # the stick test took samples with a friction above the one this slip measured: they may have slid
        cs[L.CS_sum_F2] = 0.0
        cs[L.CS_sum_MF] = 0.0
        cs[L.CS_n_mass] = 0.0
        cs[L.CS_sum_m] = 0.0
    return mu_req


@njit(**jitcache.INNER)
def mass_evidence(cs, P, N, F, a_s, changed, steady):
    """Outside a slip episode, the mass the steady load proves; a proven mass above the set's raises ``m_req``."""
    g = P[L.P_g]
    if cs[L.CS_episode] == 0.0 and steady and not changed and cs[L.CS_ref_n] > 1.0:
        s_m = 2.0 * P[L.P_sigma_F] / (g + a_s)
        cs[L.CS_m_lb] = max(cs[L.CS_m_lb], 2.0 * abs(F) / (g + a_s) - 3.0 * s_m)
    if cs[L.CS_m_lb] > P[L.P_m_hi] and cs[L.CS_m_lb] > cs[L.CS_m_req]:
        cs[L.CS_m_req] = cs[L.CS_m_lb]


@njit(**jitcache.INNER)
def ratchet_period(P):
    """How long the floor waits before a raise (s): twice the loop's lead and delay, and five periods."""
    return 2.0 * (P[L.P_lead] + P[L.P_delay]) + 5.0 * P[L.P_period]


@njit(**jitcache.INNER)
def episode(cs, P, t, F, a_s, mu_hat, opened, confirmed, at_limit, steady, N_now, f_req):
    """Open, raise or close the slip episode and its floor (module docstring); ``f_req = f(c_req)``."""
    g = P[L.P_g]
    if cs[L.CS_seg_a] != a_s or t == 0.0:     # a new planned segment: the last one's floor is over
        cs[L.CS_seg_a] = a_s
        cs[L.CS_floor] = 0.0
    if opened and mu_hat > 0.0:
        need = P[L.P_k_mu] * 0.5 * max(cs[L.CS_m_req], cs[L.CS_m_lb]) * (g + a_s) / mu_hat * f_req
        if cs[L.CS_episode] == 0.0:
            cs[L.CS_episode] = 1.0
            cs[L.CS_t_raise] = t
            cs[L.CS_n_confirm] = 0.0
            if cs[L.CS_episodes] == 0.0:
                cs[L.CS_first_episode] = t
            cs[L.CS_episodes] += 1.0
        cs[L.CS_floor] = max(cs[L.CS_floor], need)
    if cs[L.CS_episode] == 0.0:
        return
    if confirmed:
        cs[L.CS_n_confirm] += 1.0
        if cs[L.CS_n_confirm] >= N_CONFIRM and cs[L.CS_n_confirm] * P[L.P_period] >= T_CONFIRM:
            cs[L.CS_episode] = 0.0
            cs[L.CS_floor] = 0.0
        return
    wait = ratchet_period(P)
    n = cs[L.CS_n_mass]
    falling = n == 0.0 or abs(F) < 0.5 * (cs[L.CS_sum_m] / n) * (g + a_s) + 3.0 * P[L.P_sigma_F]
    due = (falling and t - cs[L.CS_t_raise] > wait) or t - cs[L.CS_t_raise] > 0.01 + 10.0 * wait
    fl = cs[L.CS_floor]
    if at_limit and steady and due and N_now >= 0.99 * fl and N_now <= 1.05 * fl:
        aF = abs(F)
        delta = 0.02 + 3.0 * (P[L.P_sigma_F] + 2.0 * P[L.P_sigma_M] / P[L.P_b]) / aF if aF > 0.0 else 0.02
        cs[L.CS_floor] = fl * (1.0 + delta + STEP)
        cs[L.CS_t_raise] = t


@njit(**jitcache.INNER)
def stop_distance(xd, tau, a_max):
    """How far jaws closing at ``xd`` (m/s) still move when commanded to stop (m; the drive of
    :func:`safegrasp.physics.drive.jaw_step`: the lag ``tau``, the acceleration limit ``a_max``)."""
    if tau <= 0.0:
        if math.isinf(a_max):
            return 0.0
        return xd * abs(xd) / (2.0 * a_max)
    if not math.isinf(a_max) and abs(xd) > a_max * tau:
        s = 1.0 if xd > 0.0 else -1.0
        t1 = (abs(xd) - a_max * tau) / a_max
        return s * (abs(xd) * t1 - 0.5 * a_max * t1 * t1 + a_max * tau * tau)
    return xd * tau


@njit(**jitcache.INNER)
def predicted(cs, P, N_meas):
    """``(N_now, committed)``: the force now (the delayed sample plus what the jaws moved since) and what
    the jaws' speed still adds if stopped (N)."""
    unseen = 0.0
    for i in range(L.RING):
        unseen += cs[L.CS_ring + i]
    k = P[L.P_k]
    return N_meas + k * unseen, k * stop_distance(cs[L.CS_jaw_speed], P[L.P_tau], P[L.P_max_accel])


@njit(**jitcache.INNER)
def reflex_command(cs, P, u, N_now, committed, cap):
    """The command after the reflex (at once toward the floor) and the cap (never past it)."""
    kT = P[L.P_k] * P[L.P_period]
    if cs[L.CS_floor] > 0.0:
        u = max(u, (min(cs[L.CS_floor], cap) - N_now - committed) / kT)
    return min(u, (cap - N_now - committed) / kT)


@njit(**jitcache.INNER)
def delay_periods(P):
    """The sensor delay in whole controller periods (at most :data:`safegrasp.physics.layout.RING`)."""
    k = math.ceil(P[L.P_delay] / P[L.P_period] - 1e-9)     # an int64 in numba, as in Python
    return k if k < L.RING else L.RING      # not min(): numba compiles a builtin as a function of its own


@njit(**jitcache.INNER)
def drive_model(cs, P, u):
    """Advance the law's model of its drive by one period under the command ``u`` (m/s) it has just given."""
    tau, T = P[L.P_tau], P[L.P_period]
    lag = math.exp(-T / tau) if tau > 0.0 else 0.0
    dx, cs[L.CS_jaw_speed] = jaw_step(0.0, cs[L.CS_jaw_speed], u, T, tau, lag, P[L.P_max_accel])
    d = delay_periods(P)
    for i in range(L.RING - 1, 0, -1):
        cs[L.CS_ring + i] = cs[L.CS_ring + i - 1] if i < d else 0.0
    cs[L.CS_ring] = dx if d > 0 else 0.0


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
