"""Where a history figure zooms: the slip episodes of a run and the time windows around them.

Shared by the report's history figures and :meth:`safegrasp.SimulationResult.plot`.
"""
from __future__ import annotations

import numpy as np

from ..physics.contact import TRANSLATIONAL_SLIP

__all__ = ["slip_episodes", "windows"]


def slip_episodes(t, mode, max_n: int = 3) -> list[tuple[int, int]]:
    """Row ranges ``[i0, i1)`` of sliding (translational or rotational slip), short gaps merged.

    Parameters
    ----------
    t : array_like
        Row times (s).
    mode : array_like of int
        Friction mode per row (an index into :data:`safegrasp.physics.contact.MODES`).
    max_n : int
        At most this many episodes, the first ones.
    """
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


def windows(t, episodes) -> list[tuple[float, float]]:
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
