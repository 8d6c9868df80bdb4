"""The sensor's noise generator: exact normal deviates, reproducible from (seed, sample, channel)."""
import numpy as np
import pytest
from numba import njit
from scipy import stats

from safegrasp.physics.sensing import keyed_deviate, noise_key, normal_deviate, quantise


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
