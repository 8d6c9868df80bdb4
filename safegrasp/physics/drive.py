"""The jaw drive: speed command, first-order lag, acceleration limit, force stall (docs/physics.md section 7);
and a setpoint gripper's own force regulation (section 7.5).

The controller commands a closing speed ``u`` (m/s, closing +), held over a
simulator step of length ``h``.  The jaw's closing speed ``xd`` follows it
through a first-order lag of time constant ``tau`` (``tau*xd' = u - xd``;
``tau = 0``: at once) whose acceleration is limited to ``|xd'| <= a_max``;
the closing displacement is ``x' = xd``.  :func:`jaw_step` integrates this
exactly over one step for a constant ``u``: where the lag would ask for more
than ``a_max`` the speed ramps at ``a_max`` until the lag's own acceleration
falls below it, then follows the exponential.  The drive exerts at most
``max_force`` per jaw: once ``k*x`` would exceed it the jaws stall
(:func:`stall`), closing no further while the force stays there.

A setpoint gripper (``actuator.interface = "setpoint"``) is commanded a
grasp force instead: :func:`setpoint_target` is the force it regulates to
(the nearest whole step of the resolution, floored, capped), and
:func:`regulate` / :func:`setpoint_step` integrate its regulation
``N' = clip((T - N)/tau, -R, R)`` (``R = k*max_speed``) exactly for a held
target: while ``|T - N| > R*tau`` the force ramps at ``R``, then it follows
the exponential from ``T -+ R*tau``.
"""
from __future__ import annotations

import math

from numba import njit

from .. import jitcache
from .sensing import quantise

__all__ = ["jaw_step", "stall", "setpoint_target", "regulate", "setpoint_step"]


@njit(**jitcache.INNER)
def _ramp(x, xd, s, a, t):
    """Constant acceleration ``s*a`` for a time ``t`` from ``(x, xd)``."""
    return x + xd * t + 0.5 * s * a * t * t, xd + s * a * t


@njit(**jitcache.INNER)
def _lag(x, xd, u, tau, t, e):
    """The first-order lag toward ``u`` for a time ``t`` (``e = exp(-t/tau)``)."""
    # x + (...) as one increment: the same rounding as the simulator has always had
    return x + (u * t + (xd - u) * tau * (1.0 - e)), u + (xd - u) * e


# inlined into the simulator's loop (jitcache.PUBLIC_STAGE), where a call sits on the step's chain of dependent operations
@njit(**jitcache.PUBLIC_STAGE)
def jaw_step(x, xd, u, h, tau, lag, a_max):
    """Jaw displacement and closing speed ``(x, xd)`` after one step ``h`` under the held command ``u``.

    ``lag = exp(-h/tau)`` (0 for ``tau = 0``); ``a_max = inf``: no
    acceleration limit.  Exact for a constant ``u`` over the step.
    """
    d = u - xd
    if not (abs(d) > 0.0 and math.isfinite(a_max)):
        if tau > 0.0:
            return _lag(x, xd, u, tau, h, lag)
        return x + u * h, u
    s = 1.0 if d > 0.0 else -1.0
    if tau > 0.0:
        if abs(d) <= a_max * tau:          # the lag never asks for more than a_max
            return _lag(x, xd, u, tau, h, lag)
        t1 = (abs(d) - a_max * tau) / a_max   # saturated until |u - xd| = a_max*tau
        if t1 >= h:
            return _ramp(x, xd, s, a_max, h)
        x1, xd1 = _ramp(x, xd, s, a_max, t1)
        return _lag(x1, xd1, u, tau, h - t1, math.exp(-(h - t1) / tau))
    t1 = abs(d) / a_max
    if t1 >= h:
        return _ramp(x, xd, s, a_max, h)
    x1, _ = _ramp(x, xd, s, a_max, t1)
    return x1 + u * (h - t1), u


@njit(**jitcache.STAGE)
def stall(x, xd, k, max_force):
    """Apply the drive's force limit: ``(x, xd, N)`` with ``N = min(k*max(x, 0), max_force)``.

    At the limit the jaws stall: ``x = max_force/k`` and the closing speed is
    at most 0 (they may still open).
    """
    if k * x > max_force:
        return max_force / k, (xd if xd < 0.0 else 0.0), max_force
    return x, xd, (k * x if x > 0.0 else 0.0)


@njit(**jitcache.JIT)
def setpoint_target(s, resolution, floor, cap):
    """The force (N) a gripper regulates to for the setpoint ``s``: nearest whole step, floored, capped."""
    T = quantise(s, resolution)
    if T < floor:
        T = floor
    if T > cap:
        T = cap
    return T


@njit(**jitcache.STAGE)
def _regulate(N, T, t, tau, e, R):
    """:func:`regulate` with ``e = exp(-t/tau)`` given (used when the rate limit does not bind)."""
    d = T - N
    if d == 0.0:
        return T
    if tau <= 0.0:
        if not R < math.inf:
            return T
        step = R * t
        if abs(d) <= step:
            return T
        return N + step if d > 0.0 else N - step
    if not R < math.inf or abs(d) <= R * tau:      # the regulation never asks for more than R
        return T - d * e
    sR = R if d > 0.0 else -R
    t1 = (abs(d) - R * tau) / R                     # on the rate limit until |T - N| = R*tau
    if t1 >= t:
        return N + sR * t
    return T - sR * tau * math.exp(-(t - t1) / tau)


@njit(**jitcache.JIT)
def regulate(N, T, t, tau, R):
    """The regulated force (N) a time ``t`` (s) after it was ``N``, the target ``T`` held meanwhile.

    Exact solution of ``N' = clip((T - N)/tau, -R, R)`` (``tau = 0``: the
    force moves at the rate ``R`` N/s; ``R = inf``: no rate limit).
    """
    e = math.exp(-t / tau) if tau > 0.0 else 0.0
    return _regulate(N, T, t, tau, e, R)


# inlined into the simulator's loop, like the velocity drive's jaw_step
@njit(**jitcache.PUBLIC_STAGE)
def setpoint_step(N, T, h, tau, lag, R):
    """The force after one simulator step ``h`` toward the held target ``T``; ``lag = exp(-h/tau)`` (0 if ``tau = 0``)."""
    return _regulate(N, T, h, tau, lag, R)


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
