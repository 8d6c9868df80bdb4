"""Benchmark: wall time of ``safegrasp report`` on the paper's designs (goal: full report <= 120 s).

Run ``python bench/report.py [--repeat 3]``.  Prints the median of several
builds (one warm-up build excluded: it loads the compiled kernels and
matplotlib's font cache), per section as well, full and --quick.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from safegrasp.report.build import build_report

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = [ROOT / "designs" / "paper_stationary.toml", ROOT / "designs" / "paper_moving.toml"]
GOAL_FULL = 120.0   # s, issue 6, for the whole report (all sections)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        build_report(DESIGNS, Path(tmp) / "warm", quick=True, progress=False)
        for quick in (False, True):
            walls, secs = [], {}
            for i in range(a.repeat):
                t0 = time.perf_counter()
                r = build_report(DESIGNS, Path(tmp) / f"r{i}", quick=quick, progress=False)
                walls.append(time.perf_counter() - t0)
                for k, v in r.section_seconds.items():
                    secs.setdefault(k, []).append(v)
            med = statistics.median(walls)
            label = "quick" if quick else "full "
            print(f"{label} report: median {med:6.2f} s over {a.repeat} (min {min(walls):.2f}, max {max(walls):.2f})"
                  + ("" if quick else f"   goal <= {GOAL_FULL:g} s: {'ok' if med <= GOAL_FULL else 'OVER GOAL'}"))
            print("   " + ", ".join(f"{k} {statistics.median(v):.2f} s" for k, v in secs.items()))


if __name__ == "__main__":
    main()
