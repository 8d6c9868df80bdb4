"""The linear analysis of the stick-mode loop: closed forms, python-control, and the exact simulator."""
import math

import control as ct
import numpy as np
import pytest

import safegrasp as sg
from safegrasp.linear.force_loop import (linear_analysis, max_k_N, max_stable_gain, modulus_margin, rate_stability,
                                sampled_plant)
from conftest import DESIGNS, run_json

PAPER = DESIGNS / "paper_stationary.toml"
K, KN = 1.0e4, 0.75


@pytest.fixture(scope="module")
def paper():
    return sg.load_design(PAPER)


def stick(design, **over):
    """A run that stays in stick: known mu, still jaws, N* = 2*m*g/(2*mu) + v/k_N well above N_min, from
    N0 = 30 N just above N* (so the transient's overshoot stays far above N_min); 20 ms."""
    base = {"actuator.initial_normal_force": 30.0, "estimator.kind": "known", "sim.duration": 0.02,
            "controller.k_mu": 2.0}
    base.update(over)
    return design.replace(base)


@pytest.mark.parametrize("rate", [0.0, 5000.0, 20000.0])
def test_sampled_integrator_closed_forms(paper, rate):
    """No lag, no filter: G = k*T/(z - 1); pole 1 - k*k_N*T; K_max = 2/(k*T); modulus margin 1 - k*k_N*T/2."""
    a = linear_analysis(paper, rate=rate, rates=False)
    T = 1.0 / rate if rate else paper.sim.dt
    KT = K * KN * T
    assert a.sample_period == pytest.approx(T, rel=1e-12)
    assert a.poles.size == 1 and a.poles[0] == pytest.approx(1.0 - KT, abs=1e-12)
    assert a.stable == (abs(1.0 - KT) < 1.0)
    assert a.max_stable_k_N == pytest.approx(2.0 / (K * T), rel=1e-9)
    assert a.gain_margin == pytest.approx(2.0 / KT, rel=1e-9)
    if a.stable:
        assert a.modulus_margin == pytest.approx(1.0 - KT / 2.0, rel=1e-6)
    num, den = a.summary()["transfer_function"]["num"], a.summary()["transfer_function"]["den"]
    assert num == pytest.approx([K * T]) and den == pytest.approx([1.0, -1.0])


def test_unstable_rate_is_reported(paper):
    a = linear_analysis(paper, rate=2000.0, rates=False)          # k*k_N*T = 3.75 > 2
    s = a.summary()
    assert s["stable"] is False and abs(s["poles"][0][0] - (1 - 3.75)) < 1e-12
    assert s["max_stable_k_N"] == pytest.approx(2.0 / (K * 5e-4))


@pytest.mark.parametrize("over", [
    {},
    {"controller.rate": 20000.0},
    {"actuator.time_constant": 2e-4},
    {"sensor.cutoff": 800.0},
    {"actuator.time_constant": 1e-4, "sensor.cutoff": 2000.0, "controller.rate": 25000.0,
     "controller.kind": "limit_surface"},
])
def test_step_response_equals_exact_simulator_in_stick(paper, over):
    d = stick(paper, **over)
    a = linear_analysis(d, rates=False)
    r = sg.simulate(d)
    assert set(r.modes) <= {"stick"}, "the check is only meaningful while the object sticks"
    assert r.t.shape == a.t.shape and np.allclose(r.t, a.t, rtol=0, atol=1e-15)
    assert np.max(np.abs(r.N - a.N)) < 1e-9 * np.max(np.abs(r.N))
    assert a.N[-1] == pytest.approx(a.settled_force, rel=1e-6)
    assert a.settled_force == pytest.approx(r.N[-1], rel=1e-6)


def test_max_stable_k_N_brackets_instability_and_matches_simulation(paper):
    """With lag and filter at 10 kHz: the poles cross the unit circle at the limit; 2 % below it the
    response (= the simulator's, row by row while it sticks) decays, 2 % above it grows."""
    d = stick(paper, **{"actuator.time_constant": 2e-4, "sensor.cutoff": 1000.0, "controller.rate": 10000.0,
                        "sim.duration": 0.05})
    Kmax = linear_analysis(d, rates=False).max_stable_k_N
    assert 0 < Kmax < math.inf
    at = lambda f: linear_analysis(d, k_N=f * Kmax, rates=False)  # noqa: E731
    assert at(0.999).stable and not at(1.001).stable
    assert np.max(np.abs(at(0.999).poles)) == pytest.approx(1.0, abs=1e-3)
    lo, hi = at(0.98), at(1.02)
    amp = lambda a, i, j: np.max(np.abs(a.N[i:j] - a.settled_force))  # noqa: E731
    assert amp(hi, 4000, 5000) > 1.5 * amp(hi, 1000, 2000)
    assert amp(lo, 4000, 5000) < amp(lo, 1000, 2000) / 1.5
    r = sg.simulate(d.replace({"controller.k_N": 1.02 * Kmax}))
    n = int(np.argmax(r.mode != 0)) or r.N.size
    assert n > 1000
    assert np.max(np.abs(r.N[:n] - hi.N[:n])) < 1e-8 * np.max(np.abs(r.N[:n]))


def test_gain_margin_agrees_with_python_control(paper):
    d = paper.replace({"actuator.time_constant": 2e-4, "controller.rate": 5000.0})
    G = sampled_plant(d)
    gm, pm, sm, *_ = ct.stability_margins(KN * G)
    a = linear_analysis(d, rates=False)
    assert math.isfinite(gm)
    assert a.gain_margin == pytest.approx(gm, rel=1e-6)
    assert a.phase_margin == pytest.approx(pm, rel=1e-6)
    assert a.modulus_margin == pytest.approx(sm, rel=1e-4)


def test_continuous_figures_closed_forms(paper):
    c = linear_analysis(paper, rates=False).continuous                      # L = K/s
    assert c["poles"] == [[pytest.approx(-K * KN), 0.0]]
    assert c["phase_margin"] == pytest.approx(90.0) and c["max_stable_k_N"] is None
    assert c["bandwidth"] == pytest.approx(K * KN, rel=1e-6)  # first-order closed loop
    tau = 3e-4
    c = linear_analysis(paper.replace({"actuator.time_constant": tau}), rates=False).continuous
    want = np.roots([tau, 1.0, K * KN])                       # tau s^2 + s + k k_N
    key = lambda z: (z.real, z.imag)  # noqa: E731
    got = sorted((complex(*p) for p in c["poles"]), key=key)
    assert np.allclose(sorted(want, key=key), got)


def test_rate_stability_of_the_paper_gains(paper):
    r = rate_stability(paper, margin=0.5)
    assert r["critical_rate"] == pytest.approx(K * KN / 2.0, rel=1e-6)          # 3750 Hz
    M = math.floor(2.0 / (K * KN * paper.sim.dt) - 1e-12)                       # largest stable sample_every
    assert r["min_stable_rate"] == pytest.approx(1.0 / (M * paper.sim.dt), rel=1e-12)
    Mm = math.floor(2.0 * 0.5 / (K * KN * paper.sim.dt) + 1e-12)
    assert r["min_rate_with_margin"] == pytest.approx(1.0 / (Mm * paper.sim.dt), rel=1e-12)
    assert r["stable_at_design_rate"] is True


@pytest.mark.parametrize("margin", [0.0, 0.3, 0.5])
def test_max_k_N_for_a_margin(paper, margin):
    d = paper.replace({"controller.rate": 2000.0})
    T = 5e-4
    want = 2.0 * (1.0 - margin) / (K * T) if margin > 0 else 2.0 / (K * T)
    assert max_k_N(d, margin) == pytest.approx(want, rel=1e-6)
    G = sampled_plant(d)
    if margin > 0:
        assert modulus_margin(G, 0.99 * want) > margin > modulus_margin(G, 1.01 * want)
    assert max_stable_gain(G) == pytest.approx(2.0 / (K * T), rel=1e-9)


def test_analyze_cli_json():
    s = run_json("analyze", PAPER)
    for k in ("stable", "max_stable_k_N", "poles", "gain_margin", "phase_margin", "bandwidth", "rates",
              "transfer_function", "step_response", "continuous"):
        assert k in s
    assert s["stable"] is True and s["max_stable_k_N"] == pytest.approx(20.0)
    assert s["rates"]["critical_rate"] == pytest.approx(3750.0, rel=1e-6)
    s2 = run_json("analyze", PAPER, "--rate", "2000")
    assert s2["stable"] is False
