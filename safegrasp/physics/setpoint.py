"""Setpoint grippers: the gripper's own force regulation, and the setpoint schedule of the preview law
(docs/physics.md section 7.5).

Most grippers do not let you close their force loop: they take a grasp-force
setpoint at a low rate (``actuator.command_rate``) and regulate the force
themselves.  The model, per jaw (N):

* the gripper acts on a setpoint ``s`` sent at ``t_j`` from ``t_j +
  latency`` on, as the target ``T = min(max(q(s), min_force), max_force)``:
  rounded to the nearest whole step ``q`` of ``resolution``, never below the
  floor of a closed grasp, never above the drive's force (:func:`setpoint_target`);
* the force follows the target through a first-order regulation of time
  constant ``tau`` whose rate is limited to ``R = k*max_speed`` (the jaws
  close and open at most at ``max_speed`` against the contact stiffness
  ``k``): ``N' = clip((T - N)/tau, -R, R)`` (``tau = 0``: at the rate
  limit; no rate limit either: at once).  For a held target this is
  integrated exactly over any interval (:func:`regulate`): while ``|T - N|
  > R*tau`` the force ramps at ``R``, then follows the exponential from
  ``T -+ R*tau``.

The same function with the step's ``exp(-h/tau)`` computed once is the
simulator's drive stage (:func:`safegrasp.physics.drive.setpoint_step`; the
target and the regulation live in :mod:`safegrasp.physics.drive`, beside the
velocity drive).

A setpoint gripper is open loop in force: the setpoint laws read no
measurement.  The preview law's setpoint schedule (:func:`plan_setpoint`)
plans each setpoint for the interval it governs, ``[t_j + latency, t_j +
latency + 1/command_rate]``, from the force the regulation will have reached
when it takes over: the least setpoint in whole steps (and at least the
floor) that keeps the force above the motion's requirement at every instant
of that interval and leaves it at the preview envelope ``E`` at its end, from
which the rest of the motion can still be met at the rate ``R``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .. import jitcache
from ..design.schema import SETPOINT_CONTROLLERS
from ..errors import DesignError
from . import layout as L
from .drive import regulate, setpoint_target
from .preview import envelope

__all__ = ["SETPOINT", "pack_setpoint", "plan_setpoint", "setpoint_law", "setpoint_reset", "force_response", "Regulation"]


#: ``Q[interface]`` of a setpoint gripper: the index of ``"setpoint"`` in :data:`safegrasp.design.schema.INTERFACES`.
SETPOINT = 1


@njit(**jitcache.INNER)
def _need(t, horizon, seg_t, seg_v, seg_a, k_mu, m, c, mu, b, g, slip_target, R):
    """The force needed at ``t``: the current requirement (``horizon = 0``) or the envelope of what comes."""
    return envelope(t, horizon, seg_t, seg_v, seg_a, k_mu, m, c, mu, b, g, slip_target, R, 0.0)


@njit(**jitcache.INNER)
def _covers(s, N_start, closing, a, e, seg_t, seg_v, seg_a, horizon, k_mu, m, c, mu, b, g, slip_target, R_lo, R_hi,
            tau, extra):
    """Whether the setpoint ``s`` held over ``[a, e]`` from ``N_start`` keeps the force above what is needed.

    The force is monotone between ``N_start`` and ``s`` and the requirement is
    piecewise constant, so the instants to check are both sides of each of its
    breakpoints in ``(a, e)``, and ``e`` (against the envelope of what comes).
    """
    R = R_lo if s >= N_start else R_hi      # the slowest rise and the fastest fall of the set of stiffnesses
    tol = 1e-12
    N_e = s if closing else regulate(N_start, s, e - a, tau, R)
    E_e = _need(e, horizon, seg_t, seg_v, seg_a, k_mu, m, c, mu, b, g, slip_target, R_lo)
    if N_e < E_e * (1.0 - tol):
        return False
    if closing and s < _need(a, 0.0, seg_t, seg_v, seg_a, k_mu, m, c, mu, b, g, slip_target, R_lo) * (1.0 - tol):
        return False
    eps = 1e-9 * (e - a)
    for q in range(seg_t.size + extra.size):
        tq = seg_t[q] if q < seg_t.size else extra[q - seg_t.size]
        if not (a < tq < e):
            continue
        Nq = s if closing else regulate(N_start, s, tq - a, tau, R)
        for side in (tq - eps, tq):
            if Nq < _need(side, 0.0, seg_t, seg_v, seg_a, k_mu, m, c, mu, b, g, slip_target, R_lo) * (1.0 - tol):
                return False
    return True


@njit(**jitcache.INNER)
def _impulse_ends(seg_t, seg_v, seg_a, slip_target):
    """When the preload of each ideal velocity step ends (s; the requirement's other breakpoints)."""
    out = np.empty(seg_t.size)
    k = 0
    for j in range(1, seg_t.size):
        dV = seg_v[j] - (seg_v[j - 1] + seg_a[j - 1] * (seg_t[j] - seg_t[j - 1]))
        if dV != 0.0 and slip_target > 0.0:
            out[k] = seg_t[j] + 2.0 * slip_target / abs(dV)
            k += 1
    return out[:k]


@njit(**jitcache.JIT)
def plan_setpoint(t, N_start, closing, seg_t, seg_v, seg_a, horizon, k_mu, m, c, mu, b, g, slip_target, R_lo, R_hi,
                  tau, period, latency, resolution, floor, cap):
    """The preview law's setpoint sent at ``t`` (s), and the force it leaves when the next one takes over.

    Parameters
    ----------
    t : float
        Time of the call (s); its setpoint governs ``[t + latency, t +
        latency + period]``.
    N_start : float
        The force (N) at ``t + latency``, as the regulation of the earlier
        setpoints leaves it.
    closing : bool
        The first call of a grasp that closes at its first setpoint: the
        force is the setpoint itself from ``t`` on (``N_start`` unused).
    seg_t, seg_v, seg_a : ndarray
        The planned jaw motion (:func:`safegrasp.design.motion.motion_segments`).
    horizon, k_mu, m, c, mu, b, g, slip_target
        What the requirement is computed with (the preview law's envelope,
        docs/physics.md section 8): look-ahead (s), safety factor, the
        object it plans for (kg, m, -), line width (m), gravity (m/s^2),
        slip allowed through an ideal velocity step (m).
    R_lo, R_hi : float
        The slowest and fastest force rate of the regulation over the set
        of stiffnesses (N/s): a rise is planned at ``R_lo``, a fall at ``R_hi``.
    tau, period, latency : float
        Regulation time constant, command period, latency (s).
    resolution, floor, cap : float
        Setpoint step, floor and the largest setpoint the law sends (N).

    Returns
    -------
    s : float
        The least setpoint in whole steps (or the floor) that covers the
        interval; ``cap`` if none up to it does.
    N_end : float
        The force at the end of the interval (N; the next call's ``N_start``).
    """
    a = t if closing else t + latency
    e = t + latency + period
    extra = _impulse_ends(seg_t, seg_v, seg_a, slip_target)
    args = (seg_t, seg_v, seg_a, horizon, k_mu, m, c, mu, b, g, slip_target, R_lo, R_hi, tau, extra)
    if _covers(floor, N_start, closing, a, e, *args):
        s = floor
    elif not _covers(cap, N_start, closing, a, e, *args):
        s = cap
    elif resolution > 0.0:
        # whole steps above the floor: k_lo fails, k_hi covers (the cap, or the last step below it)
        k_lo = math.floor(floor / resolution)
        k_hi = math.floor(cap / resolution)
        if k_hi * resolution <= floor or not _covers(k_hi * resolution, N_start, closing, a, e, *args):
            s = cap                                     # only the cap itself covers
        else:
            while k_hi - k_lo > 1:
                k = (k_lo + k_hi) // 2
                if k * resolution > floor and _covers(k * resolution, N_start, closing, a, e, *args):
                    k_hi = k
                else:
                    k_lo = k
            s = max(floor, k_hi * resolution)
    else:
        lo, hi = floor, cap
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if _covers(mid, N_start, closing, a, e, *args):
                hi = mid
            else:
                lo = mid
            if hi - lo <= 1e-9 * max(1.0, hi):
                break
        s = hi
    if closing:
        return s, s
    R = R_lo if s >= N_start else R_hi
    return s, regulate(N_start, s, e - a, tau, R)


@njit(**jitcache.INNER)
def setpoint_reset(cs, P, Q):
    """The setpoint law's state before the first call: the force its first setpoint will take over from.

    ``-1`` for a grasp that closes at its first setpoint (no initial force);
    else the initial force, floored and capped as the gripper holds it.
    """
    if Q[L.Q_closes] == 1:
        cs[L.CS_N_plan] = -1.0
    else:
        cs[L.CS_N_plan] = min(max(P[L.P_N0], P[L.P_floor]), P[L.P_max_force])


@njit(**jitcache.INNER)
def setpoint_law(cs, P, Q, seg_t, seg_v, seg_a, t):
    """One call of the preview law on a setpoint gripper at ``t`` (s): the setpoint to send (N; open loop).

    Plans for the worst case of ``[uncertainty]`` packed in ``P``
    (:func:`plan_setpoint`) and keeps the force its setpoint leaves in ``cs``.
    """
    closing = cs[L.CS_N_plan] < 0.0
    s, N_end = plan_setpoint(t, cs[L.CS_N_plan], closing, seg_t, seg_v, seg_a, P[L.P_horizon], P[L.P_k_mu],
                             P[L.P_m_hi], P[L.P_c_worst], P[L.P_mu_lo], P[L.P_b], P[L.P_g], P[L.P_slip_target],
                             P[L.P_rate_lo], P[L.P_rate_hi], P[L.P_tau], P[L.P_period], P[L.P_latency],
                             P[L.P_setpoint_step], P[L.P_floor], P[L.P_plan_cap])
    cs[L.CS_N_plan] = N_end
    cs[L.CS_E] = s
    return s


@njit(**jitcache.JIT)
def _response_kernel(N0, T, t, delay, tau, R, out):
    for i in range(t.size):
        out[i] = N0 if t[i] <= delay else regulate(N0, T, t[i] - delay, tau, R)


def force_response(N0, target, t, latency=0.0, tau=0.0, rate=math.inf) -> np.ndarray:
    """The force of a setpoint gripper at the times ``t`` (s) after one target (N) sent at ``t = 0``.

    It holds ``N0`` until ``latency``, then regulates toward ``target``
    (:func:`regulate`; ``rate`` in N/s).  Vectorised over ``t``.
    """
    t = np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
    out = np.empty_like(t)
    _response_kernel(float(N0), float(target), t, float(latency), float(tau), float(rate), out)
    return out


@dataclass(frozen=True)
class Regulation:
    """What a setpoint gripper does with a setpoint (per jaw, SI; the module docstring has the model).

    Attributes
    ----------
    command_rate : float or None
        Setpoints per second (Hz).
    latency : float
        From sending a setpoint to the gripper acting on it (s).
    resolution : float
        The setpoint's step (N; 0: none).
    floor, cap : float
        ``actuator.min_force`` and ``actuator.max_force`` (N; ``cap = inf``: none).
    tau : float
        The regulation's time constant (s).
    rate_lo, rate_hi : float
        The force rate limit ``k*max_speed`` at the lowest and highest
        stiffness of the design's set (N/s; ``inf``: no speed limit).
    initial : float or None
        ``actuator.initial_normal_force`` (N): the force before the first
        setpoint arrives; ``None``: the grasp closes at its first setpoint.
    """
    command_rate: float | None
    latency: float
    resolution: float
    floor: float
    cap: float
    tau: float
    rate_lo: float
    rate_hi: float
    initial: float | None

    @classmethod
    def from_design(cls, design) -> "Regulation":
        """The regulation of a design's ``[actuator]`` (stiffness range from ``[uncertainty]``)."""
        act, k = design.actuator, design.contact.stiffness
        ks = design.uncertainty.stiffness or (k, k)
        vmax = math.inf if act.max_speed is None else act.max_speed
        return cls(command_rate=act.command_rate, latency=act.latency, resolution=act.resolution,
                   floor=act.min_force, cap=math.inf if act.max_force is None else act.max_force,
                   tau=act.time_constant, rate_lo=ks[0] * vmax, rate_hi=ks[1] * vmax,
                   initial=act.initial_normal_force)

    def target(self, s: float) -> float:
        """The force the gripper regulates to for the setpoint ``s`` (N)."""
        return float(setpoint_target(float(s), self.resolution, self.floor, self.cap))

    def start(self, s: float) -> float:
        """``N(0)`` for a first setpoint ``s``: the initial force (floored, capped), or the setpoint's target."""
        if self.initial is None:
            return self.target(s)
        return min(max(float(self.initial), self.floor), self.cap)

    def step_up(self, x: float) -> float:
        """The least setpoint the gripper takes as is that is at least ``x`` (N): a whole step, or the floor."""
        if x <= self.floor:
            return self.floor
        if self.resolution <= 0:
            return float(x)
        k = math.ceil(x / self.resolution * (1.0 - 1e-12))
        return max(self.floor, k * self.resolution)

    def step_down(self, x: float) -> float:
        """The largest whole step at most ``x`` (N; ``x`` itself without a resolution or when infinite)."""
        if self.resolution <= 0 or not math.isfinite(x):
            return float(x)
        return math.floor(x / self.resolution * (1.0 + 1e-12)) * self.resolution

    def response(self, s: float, t) -> np.ndarray:
        """The force at the times ``t`` (s) of a grasp whose only setpoint ``s`` is sent at ``t = 0``."""
        N0, T = self.start(s), self.target(s)
        return force_response(N0, T, t, self.latency, self.tau, self.rate_lo if T >= N0 else self.rate_hi)


def pack_setpoint(design, v: dict) -> None:
    """``v`` (the simulator's parameters by name, :class:`safegrasp.physics.layout.P`): a setpoint gripper's
    regulation and what its laws plan with; refuses the speed laws on a setpoint gripper (one line: a design
    may hold one, for :func:`safegrasp.recommend` and ``--gripper`` to set the law it needs, but not run it)."""
    act = design.actuator
    if act.setpoint and design.controller.kind not in SETPOINT_CONTROLLERS:
        raise DesignError(f'controller.kind = "{design.controller.kind}": a setpoint gripper (actuator.interface = '
                          '"setpoint") takes "constant", "preview" or "custom" (whose command is then the setpoint, '
                          "N); the force laws command a jaw speed")
    reg = Regulation.from_design(design)
    v["latency"], v["setpoint_step"], v["floor"] = reg.latency, reg.resolution, reg.floor
    v["rate_lo"], v["rate_hi"] = reg.rate_lo, reg.rate_hi
    # the setpoint laws send whole steps up to the preview law's cap (the drive, 98 % of the crush limit)
    v["plan_cap"] = max(reg.floor, reg.step_down(v["cap"]))


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
