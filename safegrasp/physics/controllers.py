"""Grip controllers (docs/physics.md section 4).

Controllers command the jaw closing speed ``x'`` (m/s, closing positive);
the jaws are springs, ``N = k*max(x, 0)`` per jaw.

``force`` (the paper's eq 16)
    ``x' = v - k_N*(N - k_mu*|F|/mu_hat)``.
``limit_surface``
    the same law with the friction demand ``k_mu*|F|/mu_hat`` replaced by
    ``k_mu*N_req(F, M_o)`` evaluated at ``mu_hat``: it asks for the force the
    measured wrench needs, moment included, so it does not read rotational
    slip as excess force.
``constant``
    the jaws hold ``normal_force`` from ``t = 0``.
``preview``
    knows the planned jaw motion: ``x' = v + E'/k + k_N*(E - N)`` with ``E(t)``
    the rate-limited envelope of the motion's requirement over the horizon,
    from the online estimates of the object (:mod:`safegrasp.physics.preview`);
    ``E'/k`` is the feed-forward of the envelope's rise over the next period.

Sign of ``k_N``: the paper prints ``k_N = -0.75``.  Its text says the second
term OPENS the gripper when ``N`` is excessive, which needs ``k_N > 0``; with
the printed sign the stick-mode pole is ``+k*|k_N|`` and the grip runs away.
safegrasp therefore requires ``k_N >= 0`` and reads the paper's gains as
``k_N = 0.75 m/(N s)``, ``k_mu = 1``, ``v = 0.225 m/s``.

The friction-coefficient estimate ``mu_hat`` is :mod:`safegrasp.physics.estimators`.
The compiled kernels (``*_kernel``) are what the simulator calls; the plain
functions are the same laws for floats.
"""
from __future__ import annotations

import math

from numba import njit

from .. import jitcache
from ..errors import DesignError
from . import layout as L
from .contact import n_req_kernel
from .estimators import KNOWN, update_estimate_kernel
from .layout import STATE_SIZE
from .setpoint import SETPOINT, setpoint_law, setpoint_reset
from .preview import acceleration_at, envelope, holding_factor, update_estimates
from .reflex import (T_PROBE_SLIDE, detect, drive_model, episode, friction_to_plan, mass_evidence, predicted,
                     reflex_command, steady_code)

__all__ = ["CONTROLLERS", "COM_ESTIMATORS", "FORCE", "LIMIT_SURFACE", "CONSTANT", "PREVIEW", "CUSTOM", "PAPER_GAINS", "closing_speed", "force_demand",
           "demand_kernel", "command_kernel", "controller_reset", "speed_reset", "controller_step", "law_step", "feedback_step", "STATE_FIELDS",
           "STATE_SIZE"]

#: Controller kinds, indexed by the integer codes the compiled kernel uses.
#: (``custom``: a law of the user's, called by the simulator's loop itself, :mod:`safegrasp.simulation.law_stage`.)
CONTROLLERS = ("force", "limit_surface", "constant", "preview", "custom")
FORCE, LIMIT_SURFACE, CONSTANT, PREVIEW, CUSTOM = 0, 1, 2, 3, 4
#: CoM-offset estimates of the preview law (``estimator.com``).
COM_ESTIMATORS = ("worst_case", "moment")

#: The paper's gains with k_N read as +0.75 (see the module docstring).
PAPER_GAINS = {"k_N": 0.75, "k_mu": 1.0, "v": 0.225}


@njit(**jitcache.JIT)
def demand_kernel(kind, F, Mo, mu_hat, k_mu, b):
    """The force the controller asks for (N; compiled, ``kind`` an index into :data:`CONTROLLERS`)."""
    if mu_hat <= 0.0:  # no estimate yet: only before contact, where F = M_o = 0
        return 0.0
    if kind == FORCE:
        return k_mu * abs(F) / mu_hat
    return k_mu * n_req_kernel(F, Mo, mu_hat, b)


@njit(**jitcache.JIT)
def command_kernel(N, demand, k_N, v):
    """Eq 16's closing speed ``v - k_N*(N - demand)`` (m/s, compiled)."""
    return v - k_N * (N - demand)


#: The controller's state, in the order of its state vector (what a caller keeps between calls;
#: :class:`safegrasp.physics.layout.CS`).
STATE_FIELDS = L.names(L.CS)


@njit(**jitcache.JIT)
def controller_reset(cs, P, Q):
    """Set the state ``cs`` of the controller packed in ``P, Q`` to its value before the first call."""
    speed_reset(cs, P, Q)
    if Q[L.Q_interface] == SETPOINT:
        setpoint_reset(cs, P, Q)


# inlined into the simulator, which calls setpoint_reset only in its variant with a setpoint gripper (issue 22)
@njit(**jitcache.INNER)
def speed_reset(cs, P, Q):
    """:func:`controller_reset` of a speed-driven gripper's controller (every entry of ``cs`` set)."""
    for i in range(cs.size):
        cs[i] = 0.0
    if Q[L.Q_estimator] == KNOWN:
        cs[L.CS_mu_hat] = P[L.P_mu]
    cs[L.CS_c_req], cs[L.CS_m_req] = P[L.P_c_worst], P[L.P_m_hi]


@njit(**jitcache.JIT)
def controller_step(cs, P, Q, seg_t, seg_v, seg_a, t, N_meas, F_meas, M_meas):
    """One call of the sampled controller at time ``t`` (s): update its state and return the command ``u``.

    ``N_meas, F_meas, M_meas``: the measurement it reads (N, N, N m);
    ``seg_*``: the planned jaw motion (:func:`safegrasp.design.motion.motion_segments`),
    which only the preview law reads.  The friction estimate is updated
    first, then the law gives the closing speed, limited to
    ``actuator.max_speed``; ``u`` is held until the next call.  On a
    setpoint gripper the preview law gives the setpoint instead (N;
    :func:`safegrasp.physics.setpoint.setpoint_law`), which reads no measurement.
    """
    return law_step(cs, P, Q, seg_t, seg_v, seg_a, t, N_meas, F_meas, M_meas, True)


# the simulator calls this with its variant argument `gripper`: None leaves the setpoint schedule (its planner,
# ~15 % of the preview design's first compile) out of a variant that steps no setpoint gripper (issue 22)
@njit(**jitcache.INNER)
def law_step(cs, P, Q, seg_t, seg_v, seg_a, t, N_meas, F_meas, M_meas, gripper):
    """:func:`controller_step`; ``gripper``: ``None`` when the caller steps no setpoint gripper, else ``True``."""
    kind, est = Q[L.Q_controller], Q[L.Q_estimator]
    if gripper is not None:
        if Q[L.Q_interface] == SETPOINT and kind == PREVIEW:    # a setpoint schedule, open loop in force
            u = setpoint_law(cs, P, Q, seg_t, seg_v, seg_a, t)
            cs[L.CS_u] = u
            return u
    if kind != PREVIEW:
        u, mu_hat = feedback_step(kind, est, cs[L.CS_mu_hat], N_meas, F_meas, M_meas, P[L.P_b], P[L.P_mu],
                                  P[L.P_contact], P[L.P_sigma_F], P[L.P_sigma_M], P[L.P_k_mu], P[L.P_k_N], P[L.P_v],
                                  P[L.P_max_speed])
    else:
        mu_hat = update_estimate_kernel(est, cs[L.CS_mu_hat], F_meas, M_meas, N_meas, P[L.P_b], P[L.P_mu],
                                        P[L.P_contact], P[L.P_sigma_F], P[L.P_sigma_M])
        u = _limit(_preview(cs, P, Q, seg_t, seg_v, seg_a, t, N_meas, F_meas, M_meas, mu_hat), P[L.P_max_speed])
        drive_model(cs, P, u)
    cs[L.CS_u] = u
    cs[L.CS_mu_hat] = mu_hat
    return u


@njit(**jitcache.INNER)
def _limit(u, vmax):
    if u > vmax:
        return vmax
    if u < -vmax:
        return -vmax
    return u


@njit(**jitcache.INNER)
def feedback_step(kind, est, mu_hat, N_meas, F_meas, M_meas, b, mu, contact, sigma_F, sigma_M, k_mu, k_N, v, vmax):
    """``(u, mu_hat)`` of one call of the ``force`` or ``limit_surface`` law, from plain floats.

    The same step as :func:`controller_step` for these laws (which calls it);
    the simulator calls it directly because a compiled call that passes
    arrays costs more than the law itself.
    """
    mu_hat = update_estimate_kernel(est, mu_hat, F_meas, M_meas, N_meas, b, mu, contact, sigma_F, sigma_M)
    u = command_kernel(N_meas, demand_kernel(kind, F_meas, M_meas, mu_hat, k_mu, b), k_N, v)
    return _limit(u, vmax), mu_hat


@njit(**jitcache.INNER)
def _envelope_at(t, cs, P, seg_t, seg_v, seg_a, mu_req):
    """The envelope at ``t`` for the object the law plans for now (``cs``: ``m_req``, ``c_req``)."""
    return envelope(t, P[L.P_horizon], seg_t, seg_v, seg_a, P[L.P_k_mu], cs[L.CS_m_req], cs[L.CS_c_req], mu_req,
                    P[L.P_b], P[L.P_g], P[L.P_slip_target], P[L.P_rate_limit], P[L.P_lead])


@njit(**jitcache.INNER)
def _preview(cs, P, Q, seg_t, seg_v, seg_a, t, N_meas, F_meas, M_meas, mu_hat):
    """The preview law's command (before the speed limit); updates its estimates and its reflex in ``cs``."""
    b, g, T = P[L.P_b], P[L.P_g], P[L.P_period]
    # the sample was taken sensor.delay ago, at the acceleration planned then
    ts = t - P[L.P_delay]
    a_s = acceleration_at(ts, seg_t, seg_a)
    code = steady_code(ts, seg_t, seg_v, seg_a, T, P[L.P_settle], P[L.P_slip_target])
    slip, changed, at_limit, steady, ended = detect(cs, P, N_meas, F_meas, M_meas, a_s, mu_hat, code)
    probing = P[L.P_probe] > 0.0 and (cs[L.CS_probe_target] > 0.0 or (
        cs[L.CS_probe_end] > 0.0 and t - cs[L.CS_probe_end] <= T_PROBE_SLIDE))
    known = Q[L.Q_estimator] == KNOWN
    mu_req = friction_to_plan(cs, P, known, mu_hat, slip, probing)
    n_before = cs[L.CS_n_mass]
    # a sample is taken for stick if the test is sound (its friction proven) or the load did not change
    update_estimates(cs, N_meas, F_meas, M_meas, a_s, b, g, mu_req, P[L.P_sigma_F], P[L.P_sigma_M],
                     Q[L.Q_com] == 1, P[L.P_m_hi], P[L.P_c_worst], known or mu_req <= mu_hat or not changed)
    confirmed = cs[L.CS_n_mass] > n_before
    if confirmed and changed:          # surely stuck: its load is the detector's new reference
        cs[L.CS_ref_F], cs[L.CS_ref_var] = abs(F_meas), 1.0
    mass_evidence(cs, P, N_meas, F_meas, a_s, changed, steady)
    N_now, committed = predicted(cs, P, N_meas)
    opened = (slip and not probing) or (cs[L.CS_episode] == 0.0 and not confirmed and at_limit and ended)
    episode(cs, P, t, F_meas, a_s, mu_hat, opened, confirmed, at_limit, steady, N_now,
            holding_factor(cs[L.CS_c_req], b))
    E0 = _envelope_at(t, cs, P, seg_t, seg_v, seg_a, mu_req)
    E1 = _envelope_at(t + T, cs, P, seg_t, seg_v, seg_a, mu_req)
    if P[L.P_probe] > 0.0 and cs[L.CS_probe_done] == 0.0 and cs[L.CS_n_mass] >= 20.0 and cs[L.CS_episode] == 0.0:
        E0, E1 = _probe(cs, P, seg_t, seg_v, seg_a, t, N_meas, F_meas, a_s, mu_req, E0, E1)
    else:
        cs[L.CS_probe_target] = 0.0
    E0 = max(E0, cs[L.CS_floor])
    E1 = max(E1, cs[L.CS_floor])
    cap = P[L.P_cap] - 3.0 * P[L.P_sigma_F]
    if E0 > cap and E0 > cs[L.CS_needed]:
        cs[L.CS_needed] = E0
    E0 = min(E0, cap)
    E1 = min(E1, cap)
    cs[L.CS_mu_req] = mu_req
    cs[L.CS_E] = E0
    u = P[L.P_v] + (E1 - E0) / (P[L.P_k] * T) + P[L.P_k_N] * (E0 - N_meas)
    return reflex_command(cs, P, u, N_now, committed, cap)


@njit(**jitcache.INNER)
def _probe(cs, P, seg_t, seg_v, seg_a, t, N_meas, F_meas, a_s, mu_req, E0, E1):
    """Lower the grip slowly to find the friction (``controller.probe`` N/s): ``(E0, E1)`` to track.

    While the object sticks the measured ``|F|`` is the load ``m_hat*(g + a)/2``
    and every lower force that still holds proves a higher ``mu`` (the
    estimator's running maximum of the ratio rises with it); once the load
    is no longer carried (``|F|`` four noise deviations below it) the object
    has begun to slide, the estimator has ``mu`` and the probe ends.  It also
    ends at the grip the most favourable friction of ``[uncertainty]`` would
    need, and it pauses whenever the force could not climb back in time for
    a coming requirement.
    """
    g, R, lead, step = P[L.P_g], P[L.P_rate_limit], P[L.P_lead], P[L.P_probe] * P[L.P_period]
    load = 0.5 * (cs[L.CS_sum_m] / cs[L.CS_n_mass]) * (g + a_s)
    if abs(F_meas) < load - 4.0 * P[L.P_sigma_F] - 1e-3 * load:
        cs[L.CS_probe_done] = 1.0
        cs[L.CS_probe_end] = t
        return E0, E1
    floor = 0.5 * cs[L.CS_m_req] * (g + a_s) / P[L.P_mu_hi] * holding_factor(cs[L.CS_c_req], P[L.P_b])
    back = (E0 - floor) / R + 2.0 * lead if R < math.inf else 2.0 * lead
    later = _envelope_at(t + back, cs, P, seg_t, seg_v, seg_a, mu_req)
    if later > E0 * (1.0 + 1e-9) or E1 > E0 * (1.0 + 1e-9):   # something harder is coming: hold, probe later
        cs[L.CS_probe_target] = 0.0
        return E0, E1
    start = cs[L.CS_probe_target] if cs[L.CS_probe_target] > 0.0 else min(N_meas, E0)
    target = max(floor, start - step)
    cs[L.CS_probe_target] = target
    if target <= floor:
        cs[L.CS_probe_done] = 1.0
        cs[L.CS_probe_end] = t
    return target, max(floor, target - step)


def force_demand(kind, F, M_o, mu_hat, k_mu, b):
    """The force the controller asks for (N): ``k_mu*|F|/mu_hat`` (``force``)
    or ``k_mu*N_req(F, M_o)`` at ``mu_hat`` (``limit_surface``)."""
    if kind not in ("force", "limit_surface"):
        raise DesignError(f'kind = "{kind}": must be "force" or "limit_surface" (the preview law asks for its '
                          "envelope, not a demand from the measured wrench)")
    k = FORCE if kind == "force" else LIMIT_SURFACE
    return demand_kernel(k, float(F), float(M_o), float(mu_hat), float(k_mu), float(b))


def closing_speed(kind, N, F, M_o, mu_hat, k_N, k_mu, v, b):
    """Commanded jaw closing speed (m/s, closing positive) of eq 16 or its limit-surface variant."""
    return command_kernel(float(N), force_demand(kind, F, M_o, mu_hat, k_mu, b), float(k_N), float(v))


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
