"""The force/moment sensor as built: analog low-pass, sampling, noise, quantisation, delay
(docs/physics.md section 7).

The sensor sees the friction wrench of one jaw and its normal force (``N``,
``F``, ``M_o``) through a first-order analog low-pass (``sensor.cutoff``,
applied on the simulator's grid).  It samples every ``sensor.rate``; each
sample carries independent white Gaussian noise (``noise_force`` on ``N``
and ``F``, ``noise_moment`` on ``M_o``) and is then quantised to steps of
``resolution_force`` / ``resolution_moment`` (mid-tread: ``q*floor(x/q + 1/2)``).
The controller reads a sample ``sensor.delay`` after it was taken.

Noise is counter-based: the noise of channel ``ch`` (0 ``N``, 1 ``F``, 2
``M_o``) in sample ``j`` (the sample taken at ``t = j/sensor.rate``) is a
fixed function of ``(seed, j, ch)``.  The pair ``(j, ch)`` picks a stream of
SplitMix64 words (hashes of ``(seed, j, ch)`` and a word counter), and the
words are turned into an exact standard normal deviate by the ziggurat
method (Marsaglia and Tsang, 2000, in Doornik's 2005 form with the layer
index and the uniform taken from separate bits of a word): 128 layers, one
word and a table look-up for 97.2 % of deviates, an exponential-wedge or
tail test (more words of the same stream) for the rest.  The same seed
therefore gives the same noise whatever else runs, in one process or many,
and a delay or a slower controller reads exactly the samples it would have
read; a sample nobody reads need not be drawn.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jitcache

__all__ = ["normal_deviate", "noise_key", "keyed_deviate", "fill_deviates", "quantise", "noise_stream_seed",
           "noise_stream_seeds",
           "NOISE_BLOCK", "measure", "sensor_filter", "sensor_start", "sensor_refill"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TWO53 = 1.0 / 9007199254740992.0


@njit(**jitcache.JIT)
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@njit(**jitcache.INNER)
def _word(stream, k):
    """Word ``k`` (>= 1) of the SplitMix64 stream seeded with ``stream``."""
    return _mix(stream + np.uint64(k) * _GOLDEN)


@njit(**jitcache.JIT)
def _unit(w):
    """The top 53 bits of ``w`` as a uniform deviate in (0, 1)."""
    return (float(w >> np.uint64(11)) + 0.5) * _TWO53


def _ziggurat_tables(n=128, r=3.442619855899, v=9.91256303526217e-3):
    """Layer edges ``x[0..n]`` and rectangle ratios ``x[i+1]/x[i]`` of the normal ziggurat (Doornik 2005)."""
    f = lambda x: math.exp(-0.5 * x * x)          # noqa: E731
    x = np.empty(n + 1)
    x[0], x[1], x[n] = v / f(r), r, 0.0
    for i in range(2, n):
        x[i] = math.sqrt(-2.0 * math.log(v / x[i - 1] + f(x[i - 1])))
    return x, x[1:] / x[:-1], r


_ZX, _ZR, _ZTAIL = _ziggurat_tables()
_ZF = np.exp(-0.5 * _ZX * _ZX)                  # the density (unnormalised) at the layer edges
_LAYER = np.uint64(127)


@njit(**jitcache.INNER)
def _layer_uniform(w):
    """The ziggurat layer of word ``w`` (its low 7 bits) and its uniform in (-1, 1) (its top 53 bits)."""
    return int(w & _LAYER), 2.0 * _unit(w) - 1.0


@njit(**jitcache.JIT)
def noise_key(seed):
    """The key of the noise ``seed`` (an int >= 0): what :func:`keyed_deviate` takes, computed once per run."""
    return _mix(np.uint64(seed) + _GOLDEN)


@njit(**jitcache.JIT)
def normal_deviate(seed, sample, channel):
    """Standard normal deviate of ``channel`` in ``sample`` for the noise ``seed`` (all ints >= 0; exact)."""
    return keyed_deviate(noise_key(seed), sample, channel)


@njit(**jitcache.JIT)
def keyed_deviate(key, sample, channel):
    """:func:`normal_deviate` from the seed's :func:`noise_key`."""
    # word 0 hashes (seed, sample, channel); the words after it are a SplitMix64 stream seeded with it.
    # (the cast: a key passed from Python arrives as int64, and int64 + uint64 would be float64 in numba)
    w0 = _mix(np.uint64(key) + (np.uint64(3) * np.uint64(sample) + np.uint64(channel) + np.uint64(1)) * _GOLDEN)
    i, u = _layer_uniform(w0)
    if abs(u) < _ZR[i]:
        return u * _ZX[i]                            # inside the layer's rectangle
    return _outside_rectangle(w0)


@njit(**jitcache.INNER)
def _outside_rectangle(w0):
    """The deviate whose first word ``w0`` failed its layer's rectangle test: the wedge or tail test, then
    the next words of the stream (word ``k`` is ``_word(w0, k)``)."""
    i, u = _layer_uniform(w0)
    k = np.int64(1)         # not the literal 1: _word is compiled once
    while True:
        if i == 0:                                   # the base layer's tail beyond r (Marsaglia 1964)
            while True:
                xt = math.log(_unit(_word(w0, k))) / _ZTAIL
                yt = math.log(_unit(_word(w0, k + 1)))
                k += 2
                if -2.0 * yt >= xt * xt:
                    return xt - _ZTAIL if u < 0.0 else _ZTAIL - xt
        x = u * _ZX[i]
        if _ZF[i + 1] + _unit(_word(w0, k)) * (_ZF[i] - _ZF[i + 1]) < math.exp(-0.5 * x * x):
            return x                                 # under the density in the layer's wedge
        w = _word(w0, k + 1)                         # a new layer and uniform
        k += 2
        i, u = _layer_uniform(w)
        if abs(u) < _ZR[i]:
            return u * _ZX[i]


@njit(**jitcache.JIT)
def fill_deviates(key, j0, out, words):
    """``out[3*s + ch] = keyed_deviate(key, j0 + s, ch)`` for every sample ``s`` and channel ``ch``.

    ``out``: a float array of ``3*B`` (a ``(B, 3)`` array's ``reshape(-1)``:
    flat, as numba compiles a reshape's shape check as a function of its own); ``words``: a scratch
    uint64 array of ``3*B``.  The same numbers as :func:`keyed_deviate`, a
    block at a time: the first words of all ``3*B`` deviates are hashed in
    one loop and the rectangle test that decides 97.2 % of them made in a
    second (both without branches, so the compiler vectorises them); the
    rest are left NaN there and finished as :func:`keyed_deviate` finishes
    them, from the same first word.
    """
    # deviate (s, ch) hashes the counter 3*(j0 + s) + ch + 1, and 3*s + ch is its index q in `out`
    _hash_words(np.uint64(key) + (np.uint64(3) * np.uint64(j0) + np.uint64(1)) * _GOLDEN, words)
    _rectangles(words, out)
    # the NaNs found eight at a time (a test the compiler vectorises), then one by one in the fifth of the
    # groups that hold one (measured: 1.6 % of a noisy run less than a scalar scan)
    n = out.size
    for g in range(0, n - 7, 8):
        bad = False
        for q in range(g, g + 8):
            bad |= out[q] != out[q]
        if bad:
            _finish(out, words, g, g + 8)
    _finish(out, words, n - n % 8, n)


@njit(**jitcache.INNER)
def _finish(o, words, lo, hi):
    """The deviates ``lo..hi-1`` of ``o`` that the rectangle test left NaN, from their first words."""
    for q in range(lo, hi):
        if o[q] != o[q]:
            o[q] = _outside_rectangle(words[q])


# the two loops as functions of their own: written inline in fill_deviates, the compiler left the second one
# scalar (measured: the vectorised form makes a noisy paper-case run 2 % faster)
@njit(**jitcache.INNER)
def _hash_words(k0, words):
    for q in range(words.size):
        words[q] = _mix(k0 + np.uint64(q) * _GOLDEN)


@njit(**jitcache.INNER)
def _rectangles(words, o):
    for q in range(o.size):
        # _layer_uniform written out: its int() index makes this loop 1 % slower in the simulator
        w = words[q]
        i = w & _LAYER
        u = 2.0 * _unit(w) - 1.0
        o[q] = u * _ZX[i] if abs(u) < _ZR[i] else np.nan


@njit(**jitcache.JIT)
def quantise(x, step):
    """Mid-tread quantisation ``step*floor(x*(1/step) + 1/2)`` (``step = 0``: none); a whole multiple of ``step``."""
    if step > 0.0:
        # by the reciprocal: in a loop over samples the compiler hoists 1/step, and a product costs a
        # fraction of a division; np.floor stays a float (math.floor would round-trip through an int64)
        return step * np.floor(x * (1.0 / step) + 0.5)
    return x


def noise_stream_seed(seed: int, index: int) -> int:
    """The noise seed of scenario ``index`` of a batch whose design has ``sensor.seed = seed``.

    A SplitMix64 hash of the pair, so that every scenario has its own
    stream, reproducible from the design's seed and the scenario's number.
    """
    return int(_stream_seed(int(seed), int(index)))


@njit(**jitcache.JIT)
def _stream_seed(seed, index):
    # kept below 2**63 so that it is a design value (a signed 64-bit int)
    return _mix(noise_key(seed) + np.uint64(index) * _GOLDEN) >> np.uint64(1)


def noise_stream_seeds(seed: int, first: int, count: int) -> np.ndarray:
    """:func:`noise_stream_seed` of scenarios ``first .. first + count - 1`` at once (int64, shape ``(count,)``)."""
    out = np.empty(max(0, int(count)), dtype=np.int64)
    _stream_seeds(int(seed), int(first), out)
    return out


@njit(**jitcache.JIT)
def _stream_seeds(seed, first, out):
    for i in range(out.size):
        out[i] = np.int64(_stream_seed(seed, first + i))


# --------------------------------------------------------------------------
# the sensor as a stage of the simulator's loop (inlined into it, like the drive's jaw_step)
# --------------------------------------------------------------------------

#: Samples of noise drawn at a time (:func:`fill_deviates`; fewer if the run has fewer).  Measured on the
#: paper case with noise: 1024 costs 4 % less than 64, larger blocks no less.
NOISE_BLOCK = 1024


@njit(**jitcache.INNER)
def measure(sN, sM, qF, qM, Nf, Ff, Mf, dN, dF, dM):
    """A sample of the filtered signals ``(N, F, M_o)`` with the noise deviates ``(dN, dF, dM)``, quantised.

    ``sN``, ``sM``: the noise's standard deviations (N, N m); ``qF``, ``qM``:
    the quantisation steps (0: none).
    """
    if sN > 0.0:
        Nf = Nf + sN * dN
        Ff = Ff + sN * dF
    if sM > 0.0:
        Mf = Mf + sM * dM
    return quantise(Nf, qF), quantise(Ff, qF), quantise(Mf, qM)


@njit(**jitcache.STAGE)
def sensor_filter(alpha, Nf, Ff, Mf, N, F, Mo):
    """One simulator step of the analog low-pass ``y <- alpha*y + (1 - alpha)*x`` (``alpha = 0``: none)."""
    if alpha > 0.0:
        return alpha * Nf + (1.0 - alpha) * N, alpha * Ff + (1.0 - alpha) * F, alpha * Mf + (1.0 - alpha) * Mo
    return N, F, Mo


@njit(**jitcache.INNER)
def sensor_start(key, samples, d, ideal, noisy, sN, sM, qF, qM, Nf, Ff, Mf, noise):
    """The sensor's buffers and its reading at ``t = 0`` (sample 0 of the filtered signals).

    ``samples``: sensor samples in the run; ``d``: the delay in samples;
    ``ideal``: no noise, no quantisation, no delay (the reading is the
    signal); ``noisy``: noise on some channel; ``noise``: ``None`` when the
    run has none (the noise generator is then not compiled in: numba removes
    a test of an argument against ``None``), else ``True``.  The noise is drawn a block of
    ``B`` samples at a time, off the loop's critical path: entries ``3*s .. 3*s + 2`` of
    ``dev`` the noise of the block's sample ``s``; row ``d + s`` of ``line``
    its reading, rows ``0..d-1`` the ``d`` readings before the block (the
    reading at ``t = 0`` until ``d`` samples exist), so that the controller
    reads row ``s``, ``d`` samples late.  Returns ``(dev, words, line, B,
    (N, F, M_o) read at t = 0)``; the first sample calls :func:`sensor_refill`.
    """
    dN = dF = dM = 0.0      # what measure() reads only with noise
    if noise is not None:
        z = np.int64(0)         # not literals: numba compiles a callee once per literal argument value
        dN, dF, dM = keyed_deviate(key, z, z), keyed_deviate(key, z, z + 1), keyed_deviate(key, z, z + 2)
    Nm, Fm, Mm = measure(sN, sM, qF, qM, Nf, Ff, Mf, dN, dF, dM)
    # min/max of ints written out: numba compiles each builtin's overload as a function of its own
    B = 1 if ideal or samples < 1 else (NOISE_BLOCK if samples > NOISE_BLOCK else samples)
    dev = np.empty(3 * B)
    for q in range(3 * B):  # zero: the noise of a noiseless sensor (np.zeros compiles three functions more)
        dev[q] = 0.0
    words = np.empty(3 * B if noisy else 0, np.uint64)
    line = np.empty((d + B, 3))
    for q in range(d):
        line[B + q, 0], line[B + q, 1], line[B + q, 2] = Nm, Fm, Mm
    return dev, words, line, B, Nm, Fm, Mm


@njit(**jitcache.INNER)
def sensor_refill(key, j, d, noisy, dev, words, line, noise):
    """Start the block of samples from sample ``j`` on: returns its first slot, 0.

    The last ``d`` readings of the block before move to the front of ``line``
    (forward: safe also when the block is shorter than the delay), and the
    block's noise is drawn into ``dev``.  The simulator then takes sample
    ``j + s`` into row ``d + s`` of ``line`` and reads row ``s``, ``d``
    samples late (:func:`sensor_start`).  Called once per block, so not
    inlined: the per-sample part is a few array reads and writes in the loop.
    ``noise`` as for :func:`sensor_start`.
    """
    B = dev.size // 3
    for q in range(d):
        line[q, 0], line[q, 1], line[q, 2] = line[B + q, 0], line[B + q, 1], line[B + q, 2]
    if noise is not None:
        if noisy:
            fill_deviates(key, j, dev, words)
    return 0


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
