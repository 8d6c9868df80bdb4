"""Speed of the batch simulator (issue 5: robustness at scale).

Prints the median wall time over repeated runs (compilation and thread-pool
start excluded) of

* the hold test: 1000 scenarios, c in {0, 0.02 m} (500 each), constant N
  from 0.8 to 1.2 times N_min(c), 1 s simulated at dt = 1 ms, paper object;
  goal <= 0.5 s.  (For scale: general-purpose engines with the line as 20
  point contacts take about 6 to 55 s for the same batch.)
* the same hold test with the hardware sensor on (``HARDWARE_HOLD`` of
  ``bench/simulate.py``: noise, quantisation, a 2 ms delay; every scenario its
  own noise stream); goal: at most 1.5x the time of the hold test before the
  hardware loop existed (issue 10);
* the paper's closed loop (designs/paper_stationary.toml, 0.3 s at
  dt = 1e-5, 30 000 steps) for 1000 CoM offsets over the design's
  uncertainty range [-5, 5] mm; goal <= 30 s.  Also over [0, 0.999*b/2]
  (most runs stop early on sim.max_rotation).

each with the scenarios spread over the cores (``parallel=True``, numba
prange) and in one thread, and for reference a Python loop over
``safegrasp.simulate``.  It also checks the hold verdicts against the
closed form ``N >= N_min(c)``.

Run: ``python bench/batch.py [--repeat 5]``.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

import safegrasp as sg
from timing import timed
from simulate import HARDWARE_HOLD
from safegrasp.physics.contact import n_min

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    paper = sg.load_design(ROOT / "designs" / "paper_stationary.toml")
    o, ct = paper.object, paper.contact

    hold = paper.replace({"controller.kind": "constant", "controller.normal_force": 12.0,
                          "sim.duration": 1.0, "sim.dt": 1e-3})
    c = np.repeat([0.0, 0.02], 500)
    N = np.concatenate([np.linspace(0.8, 1.2, 500) * n_min(0, ci, o.mass, ct.friction, ct.width)
                        for ci in (0.0, 0.02)])
    hold_sc = {"object.com_offset": c, "controller.normal_force": N}
    hold_hw = hold.replace(HARDWARE_HOLD)
    r = sg.simulate_batch(hold, hold_sc)
    expect = N >= n_min(0, c, o.mass, ct.friction, ct.width)
    print(f"hold test: {int(r.held.sum())}/1000 held, verdict == closed form N >= N_min(c): "
          f"{bool(np.array_equal(r.held, expect))}")

    loop_offsets = np.linspace(-0.005, 0.005, 1000)
    wide_offsets = np.linspace(0.0, 0.999 * ct.width / 2, 1000)
    rows = [
        ("hold test, parallel", lambda: sg.simulate_batch(hold, hold_sc), 0.5, a.repeat),
        ("hold test, one thread", lambda: sg.simulate_batch(hold, hold_sc, parallel=False), 0.5, a.repeat),
        ("hold test, noise + delay + quantisation, parallel",
         lambda: sg.simulate_batch(hold_hw, hold_sc), None, a.repeat),
        ("hold test, noise + delay + quantisation, one thread",
         lambda: sg.simulate_batch(hold_hw, hold_sc, parallel=False), None, a.repeat),
        ("hold test, loop over simulate()",
         lambda: [sg.simulate(hold.replace({"object.com_offset": float(c[i]),
                                            "controller.normal_force": float(N[i])})) for i in range(1000)],
         None, 3),
        ("paper closed loop, 1000 c in [-5, 5] mm, parallel",
         lambda: sg.simulate_batch(paper, {"object.com_offset": loop_offsets}), 30.0, 3),
        ("paper closed loop, 1000 c in [-5, 5] mm, one thread",
         lambda: sg.simulate_batch(paper, {"object.com_offset": loop_offsets}, parallel=False), 30.0, 3),
        ("paper closed loop, 1000 c in [0, b/2), parallel",
         lambda: sg.simulate_batch(paper, {"object.com_offset": wide_offsets}), 30.0, 3),
    ]
    print(f"{os.cpu_count()} cores; medians of --repeat runs after one warm-up")
    print(f"{'case':<52} {'median':>9} {'min':>9} {'max':>9} {'goal':>7}")
    for name, fn, goal, rep in rows:
        tm = timed(fn, rep)
        med, lo, hi = tm.median, tm.min, tm.max
        g = f"{goal:g} s" if goal else ""
        ok = "" if goal is None else ("  ok" if med <= goal else "  OVER GOAL")
        print(f"{name:<52} {med:8.3f}s {lo:8.3f}s {hi:8.3f}s {g:>7}{ok}")
    rl = sg.simulate_batch(paper, {"object.com_offset": loop_offsets})
    steps = int(rl.steps.sum())
    print(f"paper closed loop over [-5, 5] mm: {int(rl.held.sum())}/1000 held, {steps} steps in total")


if __name__ == "__main__":
    main()
