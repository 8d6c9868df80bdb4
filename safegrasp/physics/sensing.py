"""The force/moment sensor as built: analog low-pass, sampling, noise, quantisation, delay
(docs/physics.md section 7).

The sensor sees the friction wrench of one jaw and its normal force (``N``,
``F``, ``M_o``) through a first-order analog low-pass (``sensor.cutoff``,
applied on the simulator's grid).  It samples every ``sensor.rate``; each
sample carries independent white Gaussian noise (``noise_force`` on ``N``
and ``F``, ``noise_moment`` on ``M_o``) and is then quantised to steps of
``resolution_force`` / ``resolution_moment`` (mid-tread: ``q*round(x/q)``).
The controller reads a sample ``sensor.delay`` after it was taken.

Noise is counter-based: the noise of channel ``ch`` (0 ``N``, 1 ``F``, 2
``M_o``) in sample ``j`` (the sample taken at ``t = j/sensor.rate``) is a
fixed function of ``(seed, j, ch)`` -- a SplitMix64 hash turned into a
normal deviate by Box-Muller.  The same seed therefore gives the same noise
whatever else runs, in one process or many, and a delay or a slower
controller reads exactly the samples it would have read.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..util import jitcache

__all__ = ["normal_deviate", "quantise", "noise_stream_seed"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TWO53 = 1.0 / 9007199254740992.0


@njit(cache=True, nogil=True)
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True)
def _uniform(key, counter):
    """A uniform deviate in (0, 1) from a SplitMix64 stream ``key`` at position ``counter``."""
    z = _mix(key + (np.uint64(counter) + np.uint64(1)) * _GOLDEN)
    return (float(z >> np.uint64(11)) + 0.5) * _TWO53


@njit(cache=True, nogil=True)
def normal_deviate(seed, sample, channel):
    """Standard normal deviate of ``channel`` in ``sample`` for the noise ``seed`` (all ints >= 0)."""
    key = _mix(np.uint64(seed) + _GOLDEN)
    c = np.uint64(2) * (np.uint64(3) * np.uint64(sample) + np.uint64(channel))
    u1 = _uniform(key, c)
    u2 = _uniform(key, c + np.uint64(1))
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, nogil=True)
def quantise(x, step):
    """Mid-tread quantisation ``step*round(x/step)`` (``step = 0``: none)."""
    if step > 0.0:
        return step * math.floor(x / step + 0.5)
    return x


def noise_stream_seed(seed: int, index: int) -> int:
    """The noise seed of scenario ``index`` of a batch whose design has ``sensor.seed = seed``.

    A SplitMix64 hash of the pair, so that every scenario has its own
    stream, reproducible from the design's seed and the scenario's number.
    """
    mask = (1 << 64) - 1

    def mix(z):
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        return z ^ (z >> 31)
    return int(mix((mix((int(seed) + 0x9E3779B97F4A7C15) & mask) + int(index) * 0x9E3779B97F4A7C15) & mask)
               >> 1)   # kept below 2**63 so that it is a design value (a signed 64-bit int)


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
