"""Closed forms the report sets beside the simulations.

Small helpers that only combine :func:`safegrasp.controllers.settled_force`
and :func:`safegrasp.contact.n_min` (the settled force of a controller, its
critical CoM offset and mass, the ramp-from-rest closed form) and pick the
controller variants and slip episodes the report shows.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .contact import TRANSLATIONAL_SLIP, n_min
from .controllers import PAPER_GAINS, settled_force
from .design import Design, motion_segments

__all__ = ["CONSTANT_FACTOR", "claim_design", "final_acceleration", "settled", "need", "critical_offset",
           "critical_mass", "constant_grip_force", "variant", "variants", "ramp_closed_form", "slip_episodes",
           "windows"]

#: The constant grip compared with the feedback laws holds this times N_min(c nominal).
CONSTANT_FACTOR = 1.05


def claim_design(designs) -> Design | None:
    """The design the paper's claims are set against: the first with the paper's law (``force``)."""
    return next((d for d in designs if d.controller.kind == "force"), None)


def final_acceleration(design: Design) -> float:
    """Jaw acceleration at the end of the run (m/s^2, up +): the one the settled grip must hold."""
    ts, _, acc = motion_segments(design)
    T = design.sim.n_steps * design.sim.dt
    a = 0.0
    for t0, a0 in zip(ts, acc):
        if t0 < T:
            a = a0
    return float(a)


def need(design: Design, c: float | None = None, m: float | None = None) -> float:
    """``N_min`` at the final acceleration (N, one jaw), at offset ``c`` and mass ``m`` (default the design's)."""
    o = design.object
    return float(n_min(final_acceleration(design), o.com_offset if c is None else c, o.mass if m is None else m,
                       design.contact.friction, design.contact.width, design.sim.gravity))


def settled(design: Design, c: float | None = None, m: float | None = None) -> float:
    """Equilibrium normal force of the design's controller in stick (N), estimate ``mu_hat = mu``.

    ``force``/``limit_surface``: :func:`safegrasp.controllers.settled_force`;
    ``constant``: its ``normal_force``.
    """
    cn, o = design.controller, design.object
    if cn.kind == "constant":
        return float(cn.normal_force)
    return float(settled_force(cn.kind, cn.k_N, cn.k_mu, cn.v, o.mass if m is None else m,
                               design.contact.friction, design.contact.width, o.com_offset if c is None else c,
                               final_acceleration(design), design.sim.gravity))


def critical_offset(design: Design, m: float | None = None) -> tuple[float | None, str]:
    """Analytic critical CoM offset: the least ``|c|`` with ``N*(c) = N_min(c)`` (m).

    Solved by :func:`scipy.optimize.brentq` on ``N*(c) - N_min(c)`` over
    ``[0, b/2)``; assumes the estimate has converged to ``mu_hat = mu``.
    Returns ``(c_crit, status)``: ``"crossing"``, or ``(None, "holds_all")``
    if the grip holds every ``|c| < b/2``, or ``(0.0, "never")`` if it does
    not even hold ``c = 0``.
    """
    b = design.contact.width
    f = lambda c: settled(design, c, m) - need(design, c, m)  # noqa: E731
    hi = 0.5 * b * (1 - 1e-9)
    if f(0.0) < 0:
        return 0.0, "never"
    if f(hi) >= 0:
        return None, "holds_all"
    return float(brentq(f, 0.0, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)), "crossing"


def critical_mass(design: Design, c: float) -> float | None:
    """Largest mass the design's controller holds at offset ``c`` (kg); None if it holds any mass."""
    f = lambda m: settled(design, c, m) - need(design, c, m)  # noqa: E731
    lo, hi = 1e-9, max(design.object.mass, 1.0)
    if f(lo) < 0:
        return 0.0
    while f(hi) >= 0:
        hi *= 2
        if hi > 1e9:
            return None
    return float(brentq(f, lo, hi, xtol=1e-12, rtol=4 * np.finfo(float).eps))


def constant_grip_force(design: Design) -> float:
    """The constant grip compared with the feedback laws: the design's, else ``CONSTANT_FACTOR*N_min(c)``."""
    if design.controller.kind == "constant":
        return float(design.controller.normal_force)
    return CONSTANT_FACTOR * need(design)


def variant(design: Design, kind: str) -> tuple[Design, dict]:
    """The design with the controller ``kind`` (same gains; paper gains if it has none)."""
    if kind == design.controller.kind:
        return design, {}
    ov = {"controller.kind": kind}
    if kind == "constant":
        ov["controller.normal_force"] = constant_grip_force(design)
    else:
        for g in ("k_N", "k_mu", "v"):
            if design.get(f"controller.{g}") is None:
                ov[f"controller.{g}"] = PAPER_GAINS[g]
    return design.replace(ov), ov


def variants(design: Design) -> list[tuple[str, Design, dict]]:
    """``(kind, design, overrides)`` for the three controllers, the design's own first."""
    kinds = [design.controller.kind] + [k for k in ("force", "limit_surface", "constant")
                                        if k != design.controller.kind]
    return [(k, *variant(design, k)) for k in kinds]


def ramp_closed_form(design: Design) -> dict | None:
    """Ramp from rest, ``c = 0`` (PHYSICS.md section 5): stop time, force and slip; None if it does not apply.

    It applies while the jaws are still and the law closes at exactly ``v``
    in translational slip: a feedback law with ``k_mu = 1``, first touch at
    ``N = 0``, no actuator limit or lag, no sensor filter.
    """
    cn, act, ct, o = design.controller, design.actuator, design.contact, design.object
    if cn.kind == "constant" or cn.k_mu != 1.0 or design.sensor.cutoff > 0:
        return None
    if (act.initial_normal_force or 0.0) > 0 or act.time_constant > 0 or (act.max_speed or math.inf) < cn.v:
        return None
    g = design.sim.gravity
    t_s = o.mass * g / (ct.friction * ct.stiffness * cn.v)
    ts, vs, acc = motion_segments(design)
    still_until = next((t for t, v, a in zip(ts[1:], vs[1:], acc[1:]) if v != 0 or a != 0), math.inf)
    if acc[0] != 0 or still_until <= t_s:
        return None
    return {"t_s": t_s, "kv": ct.stiffness * cn.v, "N_at_stop": ct.stiffness * cn.v * t_s,
            "slip": g * t_s ** 2 / 6}


def slip_episodes(t, mode, max_n: int = 3) -> list[tuple[int, int]]:
    """Row ranges ``[i0, i1)`` of sliding (translational or rotational slip), short gaps merged."""
    sl = np.asarray(mode) >= TRANSLATIONAL_SLIP
    if not sl.any():
        return []
    d = np.diff(np.concatenate([[0], sl.astype(int), [0]]))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    gap = max(2, int(0.01 * len(t)))
    eps = [[int(starts[0]), int(stops[0])]]
    for a, b in zip(starts[1:], stops[1:]):
        if a - eps[-1][1] <= gap:
            eps[-1][1] = int(b)
        else:
            eps.append([int(a), int(b)])
    return [tuple(e) for e in eps[:max_n]]


def windows(t, episodes):
    """Time windows (s) of a history figure: the whole run, then a zoom on each finite slip episode."""
    T = float(t[-1])
    wins = [(0.0, T)]
    for i0, i1 in episodes:
        t0, t1 = float(t[i0]), float(t[min(i1, len(t) - 1)])
        L = max(t1 - t0, 20 * (t[1] - t[0]) if len(t) > 1 else 0.0)
        w = (max(0.0, t0 - 0.1 * L - 0.002 * T), min(T, t1 + 0.5 * L + 0.002 * T))
        if i1 < len(t) and w[1] - w[0] < 0.5 * T:
            wins.append(w)
    return wins
