"""The gain tuner against a gradient-free baseline (issue: safe controllers).

For each case it runs, ``--repeat`` times (after one warm-up of each, which
compiles the simulator):

* ``safegrasp.tune`` (exact Sobol batch, exact compass search, CasADi/IPOPT
  trust-region steps, exact validation; see :mod:`safegrasp.tuning.tune`);
* the baseline: ``scipy.optimize.differential_evolution`` on the exact
  batch simulator -- popsize 10, 30 generations, Sobol initialisation,
  seed 1, no polish, constraint violations as a penalty (objective + 10 *
  violation) -- on the same tuning scenarios (the same noise realisations),
  the same lower bounds, ranges, stability limit and constraints, and then
  the same exact validation;

and prints both validated objectives (mean over the tuning and the random
validation scenarios of mean N / lower bound; lower is better) with the
violations, the worst peak against the crush limit, and the median wall
times.  Both times include the validation of the result; ``tune``'s also
includes the validation of the paper's gains, which it reports besides.

Cases: ``paper_moving`` (the paper's force law, corners and centre of the
uncertainty set) and ``gripper_1khz`` (the preview law at 1 kHz with its
delay and noise, crush limit 25 N).

Run: ``python bench/tuning.py [--repeat 3] [--case paper_moving|gripper_1khz|all]``.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

import safegrasp as sg
from safegrasp.tuning import validation as tv
from safegrasp.tuning.exact_search import Evaluator, to_gains
from safegrasp.tuning.scenarios import prepare

ROOT = Path(__file__).resolve().parents[1]
PREVIEW = {"controller.kind": "preview", "controller.horizon": 0.3, "controller.probe": 100.0,
           "controller.k_N": 0.02, "controller.k_mu": 1.03, "controller.v": 0.002,
           "estimator.kind": "limit_surface", "estimator.com": "moment"}
CASES = {"paper_moving": ("paper_moving.toml", {}, "force"),
         "gripper_1khz": ("gripper_1khz.toml", PREVIEW, "preview")}


def baseline(design, controller):
    """Differential evolution on the exact batch simulator; returns ``(gains, validation, seconds)``."""
    t0 = time.perf_counter()
    s = prepare(design, controller, None, 0, 0, 1000, 3)
    tn = s.design.tuning
    ev = Evaluator(s.design, s.scenarios, s.bounds, tn.slip_tol, tn.rot_tol)

    def f(z):
        sc = ev.evaluate(z[None, :])
        return float(sc.J[0] + 10.0 * sc.V[0])

    r = differential_evolution(f, list(zip(s.zlo, s.zhi)), popsize=10, maxiter=30, init="sobol", seed=1,
                               polish=False, tol=0.0, atol=0.0)
    g = to_gains(r.x)
    va = tv.validate(s.design, g, s.scenarios, s.bounds, tn.slip_tol, tn.rot_tol)
    vb = tv.validate(s.design, g, s.val_scenarios, s.val_bounds, tn.slip_tol, tn.rot_tol)
    return g, tv.merge(va, vb), time.perf_counter() - t0, ev.evaluations


def ours(design, controller):
    t0 = time.perf_counter()
    try:
        r = sg.tune(design, controller=controller)
    except sg.SolverError as e:
        r = e.result
    return r.gains, r.validation, time.perf_counter() - t0, r.evaluations


def _line(name, g, v, secs, evals):
    s = v.summary()
    peak = f", worst peak {s['peak_force_max']:.4g} N (limit {s['crush_limit']:g})" if s["crush_limit"] else ""
    print(f"  {name:9s} {statistics.median(secs):7.2f} s (runs {', '.join(f'{x:.1f}' for x in secs)}), "
          f"{evals} candidates; validated objective {v.mean_ratio:.6f}, {v.violations} of {v.scenarios} violate"
          f"{peak}; gains k_N {g['k_N']:.4g}, k_mu {g['k_mu']:.4g}, v {g['v']:.4g}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--case", default="all", choices=("all", *CASES))
    a = ap.parse_args()
    for name in (CASES if a.case == "all" else [a.case]):
        file, over, kind = CASES[name]
        d = sg.load_design(ROOT / "designs" / file, over)
        sg.simulate(d)     # warm-up: compiles the simulator
        res = {}
        for who, fn in (("tune", ours), ("baseline", baseline)):
            runs = [fn(d, kind) for _ in range(max(1, a.repeat))]
            res[who] = (runs[-1][0], runs[-1][1], [r[2] for r in runs], runs[-1][3])
            same = all(np.isclose(r[1].mean_ratio, runs[0][1].mean_ratio, rtol=0, atol=0) for r in runs)
            if not same:
                print(f"  note: {who} gave different results across runs")
        print(f"{name} ({kind} law):")
        for who in ("tune", "baseline"):
            _line(who, *res[who])
        t, b = res["tune"], res["baseline"]
        print(f"  tune/baseline: time {statistics.median(t[2]) / statistics.median(b[2]):.3f}, objective "
              f"{t[1].mean_ratio / b[1].mean_ratio:.6f}; violations {t[1].violations} vs {b[1].violations}")


if __name__ == "__main__":
    main()
