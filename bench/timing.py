"""Shared timing for the bench scripts: median of repeated runs, the cold first run apart."""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from typing import Any, Callable

__all__ = ["Timing", "timed", "paired_ratio"]


@dataclass
class Timing:
    """Wall times (s): ``cold`` is the first run (compilation, caches); the rest are warm."""
    cold: float
    median: float
    min: float
    max: float
    out: Any


def timed(fn: Callable[[], Any], repeat: int) -> Timing:
    """Run ``fn`` once cold, then ``repeat`` times warm; ``out`` is the last result."""
    t0 = time.perf_counter()
    out = fn()
    cold = time.perf_counter() - t0
    ts = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return Timing(cold, statistics.median(ts), min(ts), max(ts), out)


def paired_ratio(fn_a: Callable[[], Any], fn_b: Callable[[], Any], repeat: int) -> float:
    """Median over ``repeat`` pairs of ``time(fn_b)/time(fn_a)``, the two run alternately after a warm-up.

    On a machine whose speed drifts (a shared VM) the ratio of two separate
    medians mixes states; a pair runs within a few milliseconds, in one.
    """
    fn_a(), fn_b()
    ratios = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        fn_a()
        t1 = time.perf_counter()
        fn_b()
        ratios.append((time.perf_counter() - t1) / (t1 - t0))
    return statistics.median(ratios)
