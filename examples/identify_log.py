"""Identify a recorded grasp log: the friction coefficient and the CoM offset, then replay it.

A lab log is a CSV file with columns ``t, N, F, M_o`` (SI, one jaw).  This
example records one itself: it simulates the paper's moving case with a
noisy force/torque sensor, writes what the sensor read, and then treats that
file as it would a real log -- ``safegrasp.load_log``, ``safegrasp.identify_log``, and a
replay of the log's ``N(t)`` in the design with the identified values.

Run: ``python examples/identify_log.py [LOG.csv] [--width 0.2]`` (without a
log it records one first); the CLI does the same:
``safegrasp identify LOG.csv --width 0.2 --design paper_moving``.
"""
import argparse
import tempfile
from pathlib import Path

import safegrasp
from safegrasp.identify import log_from_simulation, replay, write_log

#: The "true" object of the recorded run, and its sensor's noise.
TRUTH = {"contact.friction": 0.45, "object.com_offset": 0.0015, "estimator.kind": "known",
         "sensor.noise_force": 0.02, "sensor.noise_moment": 2e-4, "sensor.seed": 11}


def record(path: Path) -> Path:
    """Simulate the paper's moving case with a noisy sensor and write what the sensor read."""
    run = safegrasp.simulate(safegrasp.load_design("paper_moving", overrides=TRUTH))
    return write_log(path, log_from_simulation(run))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", nargs="?", help="CSV log with columns t, N, F, M_o (default: record one)")
    ap.add_argument("--width", type=float, default=0.2, help="contact line width (m)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.log) if args.log else record(Path(tmp) / "grasp.csv")
        log = safegrasp.load_log(path)
        ident = safegrasp.identify_log(log, args.width)
        print(ident.message)
        for w in ident.friction["windows"]:
            print(f"  slip window {w['t0'] * 1e3:.2f} to {w['t1'] * 1e3:.2f} ms, N from {w['N_min']:.3g} "
                  f"to {w['N_max']:.3g} N, mean ratio {w['mean_ratio']:.4f}")
        for q in ident.cannot_estimate:
            print(f"  cannot estimate {q['quantity']}: {q['reason']}")
        if not args.log:
            print(f"  (recorded with mu = {TRUTH['contact.friction']}, c = {TRUTH['object.com_offset'] * 1e3} mm)")
        replay(safegrasp.load_design("paper_moving"), ident)
        res = ident.replay["residuals"]
        print(f"replay under the log's N(t): residual rms F {res['F']['rms']:.3g} N, M_o {res['M_o']['rms']:.3g} N m")


if __name__ == "__main__":
    main()
