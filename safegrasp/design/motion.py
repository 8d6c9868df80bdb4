"""The jaws' motion of a design: velocity segments, peak and final acceleration.

Up is positive (m/s, m/s^2).  An ideal velocity step is a jump of the jaw
velocity; its acceleration is an impulse.
"""
from __future__ import annotations

import math

from .design import Design

__all__ = ["motion_segments", "peak_acceleration", "final_acceleration"]


def motion_segments(design: Design):
    """Jaw velocity ``V(t)`` as segments ``(t_start, V_start, accel)``.

    ``V(t) = V_start[i] + accel[i]*(t - t_start[i])`` on ``(t_start[i],
    t_start[i+1]]`` and ``V(0) = 0``: ``V`` is left-continuous, so an ideal
    velocity step at ``t_s`` acts (as an impulse) in the time step
    ``[t_n, t_n+1)`` with ``t_n <= t_s < t_n+1``.  Up is positive (m/s, m/s^2).

    Returns
    -------
    t_start, v_start, accel : list of float
    """
    m = design.motion
    if m.kind == "stationary":
        return [0.0], [0.0], [0.0]
    if m.kind == "velocity_step":
        return [0.0, m.step_time], [0.0, m.step_velocity], [0.0, 0.0]
    ts, vs, acc = [], [], []
    t = vel = 0.0
    for dur, a in m.segments:
        ts.append(t)
        vs.append(vel)
        acc.append(a)
        t += dur
        vel += a * dur
    ts.append(t)
    vs.append(vel)
    acc.append(0.0)
    return ts, vs, acc


def peak_acceleration(design: Design) -> float:
    """The jaw acceleration of the motion that needs the most grip, i.e. argmax ``|g + a|`` (m/s^2, up +).

    ``0`` for a stationary motion; ``inf`` for an ideal velocity step (its
    acceleration is an impulse, which no finite force holds without slip).
    """
    m = design.motion
    if m.kind == "stationary":
        return 0.0
    if m.kind == "velocity_step":
        return math.inf if m.step_velocity > 0 else (-math.inf if m.step_velocity < 0 else 0.0)
    g = design.sim.gravity
    accs = [0.0] + [a for _, a in m.segments]
    return max(accs, key=lambda a: (abs(g + a), a))


def final_acceleration(design: Design) -> float:
    """Jaw acceleration at the end of the run (m/s^2, up +): the one a settled grip must hold."""
    ts, _, acc = motion_segments(design)
    T = design.sim.n_steps * design.sim.dt
    a = 0.0
    for t0, a0 in zip(ts, acc):
        if t0 < T:
            a = a0
    return float(a)
