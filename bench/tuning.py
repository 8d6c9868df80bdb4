"""Speed of the gain tuner (issue: gain tuning).

Prints the median wall time over repeated runs (one warm-up run excluded:
it compiles the model with gcc and the simulator with numba) of

* ``tune`` on the paper's moving design (9 scenarios: corners and centre of
  ``[uncertainty]``; 3 starts, eps 1e-2 -> 1e-3 -> 1e-4, 209 exact validation
  scenarios for the tuned and 209 for the paper's gains included); goal <= 180 s;
* the exact validation of 200 random scenarios (one set of gains); goal <= 30 s;

and, for information, one cold ``safegrasp tune`` command (a fresh process:
imports, JIT compilation and all), and the tuned result.

Run: ``python bench/tuning.py [--repeat 3] [--controller force]``.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import safegrasp as sg
from timing import timed
from safegrasp.tuning import validation as tv
from safegrasp.tuning.tune import tune

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--controller", default="force", choices=("force", "limit_surface"))
    ap.add_argument("--no-cli", action="store_true", help="skip the cold CLI run")
    a = ap.parse_args()
    d = sg.load_design(ROOT / "designs" / "paper_moving.toml")

    tm = timed(lambda: tune(d, controller=a.controller), a.repeat)
    med, lo, hi, r = tm.median, tm.min, tm.max, tm.out
    val = tv.validation_scenarios(d, 200, seed=1)
    lb, _ = tv.lower_bounds(d, val)
    vt = timed(lambda: tv.validate(r.design, r.gains, val, lb, d.tuning.slip_tol, d.tuning.rot_tol),
               max(a.repeat, 5))
    vmed, vlo, vhi, v = vt.median, vt.min, vt.max, vt.out
    print(f"{'case':<58} {'median':>9} {'min':>9} {'max':>9} {'goal':>7}")
    for name, (m, l, h), goal in (
            (f"tune paper_moving, 9 scenarios, {a.controller} ({a.repeat} runs)", (med, lo, hi), 180.0),
            ("exact validation, 200 random scenarios", (vmed, vlo, vhi), 30.0)):
        print(f"{name:<58} {m:8.2f}s {l:8.2f}s {h:8.2f}s {goal:6.0f}s  {'ok' if m <= goal else 'OVER GOAL'}")
    if not a.no_cli:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            p = subprocess.run([sys.executable, "-m", "safegrasp", "tune", str(ROOT / "designs" / "paper_moving.toml"),
                                "--controller", a.controller, "-o", str(Path(tmp) / "tuned.toml"), "--json"],
                               capture_output=True, text=True)
            cold = time.perf_counter() - t0
        print(f"{'cold safegrasp tune (fresh process, compiles included)':<58} {cold:8.2f}s"
              f"{'':20s} exit {p.returncode}")
    s = r.summary()
    g = s["gains"]
    print(f"tuned: k_N = {g['k_N']:.5g}, k_mu = {g['k_mu']:.5g}, v = {g['v']:.5g}; status {s['status']}; "
          f"objective ratio {s['objective_ratio']:.5f} (model {s['model_objective_ratio']:.5f})")
    for name in ("validation", "paper_validation"):
        x = s[name]
        print(f"  {name:17s} held {x['held_fraction']:.3f} of {x['scenarios']}, worst slip "
              f"{x['worst_slip'] * 1e3:.4g} mm, worst rotation {x['worst_rotation']:.4g} rad, mean ratio "
              f"{x['mean_ratio']:.5f}, violations {x['violations']}")
    print(f"  200-scenario validation: held {v.held_fraction:.3f}, violations {v.violations}")
    its = sum(st["iterations"] for rec in s["starts"] for st in rec["stages"])
    print(f"  IPOPT iterations {its} over {len(s['starts'])} starts; grid {s['grid']}")


if __name__ == "__main__":
    main()
