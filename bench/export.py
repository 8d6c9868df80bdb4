"""Speed of the exported controller (issue: export).

For each design below, over the measurements of one exact closed-loop run of it (its
``controller_log``):

* ``sg_step`` of the exported C (``safegrasp export``), compiled with ``cc -std=c99 -O2``: a small
  generated C program replays the whole log ``--inner`` times per run between two
  ``clock_gettime(CLOCK_MONOTONIC)`` readings (``sg_reset`` before each pass) and reports the time
  per call; the median over ``--repeat`` runs is printed; goal <= 1 us per call;
* ``Controller.step`` in Python (the simulator's compiled law behind a Python call): the time per call
  of a Python loop over the log, median over ``--repeat`` runs.

Both replay the same measurements and are checked against the simulator's commands first (bit for bit).
Run: ``python bench/export.py [--repeat 7] [--inner 200]``.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import safegrasp as sg
from safegrasp.export import Controller, export_sources
from safegrasp.export.verify import compile_program, replay_program
from tuning import PREVIEW          # the preview law of bench/tuning.py: the same starting design

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    ("paper_stationary (force, max_ratio)", "paper_stationary.toml", {}),
    ("lift (limit_surface, known)", "lift.toml", {}),
    ("gripper_1khz (force, max_ratio)", "gripper_1khz.toml", {}),
    ("gripper_1khz preview (limit_surface, moment, probe)", "gripper_1khz.toml", PREVIEW),
]
GOAL_C = 1e-6

_BENCH_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "controller.h"

int main(int argc, char **argv) {
  int inner = argc > 1 ? atoi(argv[1]) : 100, n = 0, cap = 1024, k, i;
  double *rows = malloc(sizeof(double) * 4 * cap), state[SG_STATE_SIZE], sink = 0.0;
  struct timespec a, b;
  while (scanf("%lf,%lf,%lf,%lf", rows + 4 * n, rows + 4 * n + 1, rows + 4 * n + 2, rows + 4 * n + 3) == 4) {
    if (++n == cap) rows = realloc(rows, sizeof(double) * 4 * (cap *= 2));
  }
  clock_gettime(CLOCK_MONOTONIC, &a);
  for (k = 0; k < inner; ++k) {
    sg_reset(state);
    for (i = 0; i < n; ++i) sink += sg_step(state, rows[4 * i], rows[4 * i + 1], rows[4 * i + 2], rows[4 * i + 3]);
  }
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%.6e %d %.17g\n", ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / ((double) inner * n), n, sink);
  free(rows);
  return 0;
}
"""


def _csv(L) -> str:
    return "".join(f"{t:.17g},{N:.17g},{F:.17g},{M:.17g}\n"
                   for t, N, F, M in zip(L["t"], L["N_meas"], L["F_meas"], L["M_o_meas"]))


def c_time_per_call(design, log, repeat: int, inner: int, tmp: Path) -> list[float]:
    """Seconds per ``sg_step`` call, one value per run of the generated timing program."""
    for name, text in export_sources(design).sources.items():
        (tmp / name).write_text(text)
    (tmp / "bench_main.c").write_text(_BENCH_MAIN)
    exe = compile_program(tmp, tmp / "sg_example")
    u = replay_program(exe, log["t"], log["N_meas"], log["F_meas"], log["M_o_meas"])
    assert np.array_equal(u, log["u"]), "the compiled C differs from the simulator"
    bench = compile_program(tmp, tmp / "sg_bench", sources=("bench_main.c", "controller.c"))
    text = _csv(log)
    out = []
    for _ in range(repeat):
        p = subprocess.run([str(bench), str(inner)], input=text, capture_output=True, text=True, check=True)
        out.append(float(p.stdout.split()[0]))
    return out


def python_time_per_call(design, log, repeat: int) -> list[float]:
    """Seconds per :meth:`Controller.step` call, one value per pass over the log."""
    c = Controller.from_design(design)
    rows = list(zip(*(log[k].tolist() for k in ("t", "N_meas", "F_meas", "M_o_meas"))))
    assert np.array_equal([c.step(*r) for r in rows], log["u"]), "Controller.step differs from the simulator"
    out = []
    for _ in range(repeat):
        c.reset()
        step = c.step
        t0 = time.perf_counter()
        for r in rows:
            step(*r)
        out.append((time.perf_counter() - t0) / len(rows))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs per measurement (median printed)")
    ap.add_argument("--inner", type=int, default=200, help="passes over the log per run of the C program")
    a = ap.parse_args()
    print(f"{'design':<52} {'calls':>6} {'C sg_step':>11} {'min':>9} {'Python step':>12} {'min':>9}  goal C <= 1 us")
    for name, path, ov in CASES:
        d = sg.load_design(ROOT / "designs" / path, ov)
        log = sg.simulate(d).controller_log
        with tempfile.TemporaryDirectory(prefix="safegrasp-bench-") as tmp:
            tc = c_time_per_call(d, log, a.repeat, a.inner if len(log["t"]) < 5000 else max(1, a.inner // 30),
                                 Path(tmp))
        tp = python_time_per_call(d, log, a.repeat)
        med = statistics.median(tc)
        ok = "ok" if med <= GOAL_C else "OVER GOAL"
        print(f"{name:<52} {len(log['t']):>6} {med * 1e9:9.1f}ns {min(tc) * 1e9:7.1f}ns "
              f"{statistics.median(tp) * 1e6:10.2f}us {min(tp) * 1e6:7.2f}us  {ok}")


if __name__ == "__main__":
    main()
