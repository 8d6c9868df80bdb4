"""The sensor's noise generator: exact normal deviates, reproducible from (seed, sample, channel)."""
import numpy as np
import pytest
from numba import njit
from scipy import stats

from safegrasp.physics.sensing import fill_deviates, keyed_deviate, noise_key, normal_deviate, quantise


@njit(cache=False)
def _draw(seed, n):
    out = np.empty((n, 3))
    for j in range(n):
        for ch in range(3):
            out[j, ch] = normal_deviate(seed, j, ch)
    return out


@pytest.fixture(scope="module")
def deviates():
    return _draw(12345, 400_000)          # 1.2 million deviates


def test_the_deviates_are_standard_normal(deviates):
    x = deviates.ravel()
    n = x.size
    assert abs(x.mean()) < 4.0 / np.sqrt(n) and abs(x.std() - 1.0) < 4.0 * np.sqrt(0.5 / n)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    edges = stats.norm.ppf(np.linspace(0.0, 1.0, 101))
    counts, _ = np.histogram(x, edges)
    assert stats.chisquare(counts).pvalue > 1e-3
    # the tail beyond the ziggurat's base layer (r = 3.4426) is drawn by a separate method: its mass is right
    for r in (3.442619855899, 4.0):
        p = 2.0 * stats.norm.sf(r)
        assert abs(np.mean(np.abs(x) > r) - p) < 5.0 * np.sqrt(p / n)


def test_channels_and_samples_are_uncorrelated(deviates):
    n = deviates.shape[0]
    for a, b in ((deviates[:, 0], deviates[:, 1]), (deviates[:, 1], deviates[:, 2]),
                 (deviates[:-1, 0], deviates[1:, 0]), (deviates[:-1, 2], deviates[1:, 2])):
        assert abs(np.corrcoef(a, b)[0, 1]) < 4.0 / np.sqrt(n)


def test_a_deviate_is_a_fixed_function_of_seed_sample_and_channel():
    assert normal_deviate(7, 1000, 2) == normal_deviate(7, 1000, 2) == keyed_deviate(noise_key(7), 1000, 2)
    assert normal_deviate(7, 1000, 2) != normal_deviate(8, 1000, 2)
    assert normal_deviate(7, 1000, 2) != normal_deviate(7, 1001, 2) != normal_deviate(7, 1000, 1)


def test_quantise_is_mid_tread():
    assert quantise(0.0149, 0.01) == pytest.approx(0.01) and quantise(-0.0151, 0.01) == pytest.approx(-0.02)
    assert quantise(0.123456, 0.0) == 0.123456


def test_a_block_of_deviates_is_the_same_numbers_one_at_a_time(deviates):
    # the block path (vectorised rectangle test, then the rest one at a time) against the per-deviate draw,
    # over blocks that start anywhere, including the 1.2 % that leave the rectangle (wedges and tail)
    key, words = noise_key(12345), np.empty(3 * 64, np.uint64)
    for j0 in (0, 1, 63, 1000, 99_937, 399_936):
        out = np.empty((64, 3))
        fill_deviates(key, j0, out.reshape(-1), words)
        assert np.array_equal(out, deviates[j0:j0 + 64])
    for rows in (1, 3, 7, 333):                  # blocks of any size (the scan takes groups of 8 deviates)
        out = np.empty((rows, 3))
        fill_deviates(key, 2000, out.reshape(-1), np.empty(3 * rows, np.uint64))
        assert np.array_equal(out, deviates[2000:2000 + rows])
    big = np.empty((4096, 3))
    fill_deviates(key, 5000, big.reshape(-1), np.empty(3 * 4096, np.uint64))
    assert np.array_equal(big, deviates[5000:9096])
    # the slow path was taken: the rectangles end at r = 3.4426, so a deviate beyond it came from the tail
    assert np.sum(np.abs(big) > 3.442619855899) > 0
