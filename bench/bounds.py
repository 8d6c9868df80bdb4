"""Speed of the trajectory bounds and of the slip-allowed optimum (issue 3).

For ``designs/lift.toml`` on its 1 ms grid (1000 intervals) prints the
median wall time over repeated runs (the first, cold run -- problem build,
compilation -- is shown separately and excluded from the median) of

* the no-slip bound with cvxpy + Clarabel;          goal <= 1 s
* the no-slip bound with CasADi Opti + IPOPT;       goal <= 2 s
* ``optimize`` with K = 10 taxels (slip 1 mm, rotation 0.02 rad, replay
  and any tightening included);                      goal <= 60 s

Run: ``python bench/bounds.py [--repeat 7] [--repeat-optimize 3]``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import safegrasp as sg
from timing import timed
from safegrasp.bounds.slip_allowed import optimize_grasp
from safegrasp.bounds.no_slip import no_slip_bound
from safegrasp.bounds.requirement import least_envelope, objective_value

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="warm runs of each bound")
    ap.add_argument("--repeat-optimize", type=int, default=3, help="warm runs of optimize")
    a = ap.parse_args()
    d = sg.load_design(ROOT / "designs" / "lift.toml")
    print(f"designs/lift.toml: {d.sim.n_steps} intervals of {d.sim.dt * 1e3:g} ms, objective {d.bound.objective}")
    rows = [
        ("no-slip bound, cvxpy + Clarabel", lambda: no_slip_bound(d, "cvxpy"), a.repeat, 1.0),
        ("no-slip bound, CasADi + IPOPT", lambda: no_slip_bound(d, "casadi"), a.repeat, 2.0),
        ("optimize, K = 10 taxels", lambda: optimize_grasp(d, 1e-3, 0.02, taxels=10), a.repeat_optimize, 60.0),
    ]
    print(f"{'case':<34} {'cold':>9} {'median':>9} {'min':>9} {'max':>9} {'goal':>7}")
    res = {}
    for name, fn, rep, goal in rows:
        tm = timed(fn, rep)
        out, cold, med, lo, hi = tm.out, tm.cold, tm.median, tm.min, tm.max
        res[name] = out
        ok = "ok" if med <= goal else "OVER GOAL"
        print(f"{name:<34} {cold:8.3f}s {med:8.3f}s {lo:8.3f}s {hi:8.3f}s {goal:6.0f}s  {ok}  ({rep} warm runs)")
    a_, b_, o = (res[r[0]] for r in rows)
    E = least_envelope(a_.requirement, a_.rate, d.sim.dt, d.actuator.initial_normal_force)
    print(f"bound objective: cvxpy {a_.objective:.10g} N ({a_.iterations} it), casadi {b_.objective:.10g} N "
          f"({b_.iterations} it), closed form {objective_value(E, 'mean'):.10g} N; "
          f"agreement {abs(a_.objective - b_.objective) / a_.objective:.2e}")
    s = o.summary()
    print(f"optimize: {s['status']}, mean {s['mean_normal_force']:.6g} N (nominal no-slip bound "
          f"{s['no_slip_objective']:.6g} N), {s['iterations']} IPOPT iterations, tightened {s['tightened']}; "
          f"replay max|slip| {s['replay']['slip'] * 1e3:.4g} mm, max|rotation| {s['replay']['rotation']:.4g} rad, "
          f"held {s['replay']['held']}")


if __name__ == "__main__":
    main()
