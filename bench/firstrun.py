"""The first run after an install: ``safegrasp simulate`` with an empty compile cache against a warm one (issue 22).

Goal: the cold run (empty ``NUMBA_CACHE_DIR``: numba compiles the simulator) at
most 6 s above the warm one (the same command again, the compiled code loaded
from that cache).

Each round makes a new empty cache directory, runs the command there once
(cold) and once more (warm): the two of a round see the same state of the
machine, so the difference of each round is the compile cost at that moment;
the script prints the medians of the cold and warm runs and of the rounds'
differences, as wall time and as CPU time (user + system of the child: on a
shared machine the wall time of a compile stretches with the load, its CPU time
much less).  Python's bytecode is compiled before the first round, so only
numba's cache differs.

Run: ``python bench/firstrun.py [--repeat 5] [--source DIR] [DESIGN]``.  ``--source``
runs the package of another checkout (e.g. an unpacked ``git archive`` of an
earlier commit) instead of this one, for before/after figures.

Measured (``--repeat 3``, medians; 2 cores shared with other work, whose load
stretched the wall times: compare the CPU times; ``cat /proc/loadavg`` at the
start and end of each measurement):

=========================  ==========  ===============  ===============  ==================  =========
design, source             load        cold wall / cpu  warm wall / cpu  cold - warm (wall)  (cpu)
=========================  ==========  ===============  ===============  ==================  =========
paper_stationary, before   0.55..4.52  60.8 s / 40.5 s  3.5 s / 2.3 s    57.5 s              38.2 s
paper_stationary, after    4.29..6.47  66.3 s / 21.9 s  7.9 s / 2.7 s    58.4 s              19.2 s
gripper_1khz_preview, bef  3.65..5.48  105 s / 43.3 s   8.3 s / 2.8 s    95.4 s              40.6 s
gripper_1khz_preview, aft  6.51..5.43  145 s / 49.3 s   9.3 s / 3.1 s    136 s               45.6 s
=========================  ==========  ===============  ===============  ==================  =========

("before": main at 438a6d3; "after": the compile-time variants of
``kernel.run``, :func:`safegrasp.simulation.kernel.variant`.)  The goal is
NOT met: the paper case's compile cost halved in CPU time (38 s to 19 s), the
preview law's did not change beyond the noise of the load (its variant still
compiles the whole preview law, its reflex and the noise generator).  What is
left is mostly numba's own front end (typing and lowering: with
``NUMBA_OPT=0`` the paper case's cold run still took 17.9 s of CPU against
20.1 s), about half of it in ``run`` itself, the rest in ~38 small callees
compiled (and cached) one by one.  The warm speed did not suffer (paired
ratios after/before, load ~5: paper case 0.97, with the hardware sensor 0.93,
``gripper_1khz_preview`` 1.00, a serial batch of 100 paper offsets 1.00; the
summaries and the batch's summary array equal bit for bit).

Second step (main at 5eda948 against 8e87c39, ``--repeat 3``, the machine idle, load ~1):

=========================  ==========  ===============  ===============  ==================  =========
design, source             load        cold wall / cpu  warm wall / cpu  cold - warm (wall)  (cpu)
=========================  ==========  ===============  ===============  ==================  =========
paper_stationary, before   0.95        18.7 s / 18.9 s  2.20 s / 2.46 s  16.6 s              16.5 s
paper_stationary, after    1.08        13.7 s / 13.9 s  2.21 s / 2.47 s  11.1 s              11.0 s
gripper_1khz_preview, bef  1.01        45.4 s / 45.6 s  2.61 s / 2.86 s  42.8 s              42.8 s
gripper_1khz_preview, aft  1.03        59.0 s / 59.2 s  4.06 s / 4.32 s  54.9 s              54.8 s
=========================  ==========  ===============  ===============  ==================  =========

The paper case's compile cost fell by a third (16.6 s to 11.1 s); the goal
(6 s) is still NOT met.  The preview rows are not comparable: the VM's speed
changed between them (the same warm run took 2.6 s, then 4.1 s; a pure-Python
loop of 1e7 additions took 0.5 s to 4 s within the hour).  Counted instead of
timed, the Python work of numba's front end in the cold run (cProfile's call
count) fell from 27.9 M to 23.0 M calls on the paper case and from 51.2 M to
47.9 M on the preview design; the LLVM side (the wrappers) is not in those
counts.  What changed:

* ``kernel.run`` keeps the code of the setpoint gripper, of the hardware
  sensor and of a custom law behind tests of their variant arguments, which
  numba prunes before it types the function: the plain variant no longer
  compiles ``sensor_start``, the noise key, the setpoint queue, its
  allocations or ``law_start``;
* no C-callable (cfunc) wrapper for any function, and no CPython wrapper for
  the 19 functions only compiled code calls (``jitcache.INNER``): a small
  function's first compile halves (15 one-line functions called from one:
  3.4 s with both wrappers, 1.6 s without; measured in a scratch module);
* no literal-integer specialisation of ``_jaw_velocity`` (it was compiled twice).

What is left, per function (exclusive, cold, paper case): ``run`` itself
~6.5 s (3 850 IR statements: 1 390 of setup, 1 340 of the loop, 755 of the
inlined contact step, 300 of the inlined drive), the contact step called once
for the reading at t = 0 ~1.3 s (a second copy of the inlined one: calling a
non-inlined step from the loop instead costs 12 % of a warm run, measured),
and ~25 callees of 0.05 to 0.5 s.  Warm speed unchanged (kernel-only paired
ratios after/before: 0.999 paper case, 0.978 ``gripper_1khz_preview``, 1.003
``gripper_1khz_setpoint``, 0.997 ``paper_moving``), every array of
``simulate`` and ``simulate_batch`` on every shipped design and variant equal
bit for bit (603 arrays).

Third step (main at d3ac2ac against 8c54180, ``--repeat 3``, one after the
other, the machine idle, load ~1; the same warm run in both):

=========================  ==========  ===============  ===============  ==================  =========
design, source             load        cold wall / cpu  warm wall / cpu  cold - warm (wall)  (cpu)
=========================  ==========  ===============  ===============  ==================  =========
paper_stationary, before   1.00        13.8 s / 14.1 s  2.23 s / 2.49 s  11.5 s              11.5 s
paper_stationary, after    1.08        11.7 s / 11.9 s  2.35 s / 2.62 s  9.3 s               9.2 s
=========================  ==========  ===============  ===============  ==================  =========

The goal (6 s) is still NOT met; the compile cost fell by a fifth in time, by
a third in numba's Python work (cProfile's call count of the cold run less the
warm one: 20.6 M to 13.9 M calls on the paper case, 46.0 M to 37.0 M on
``gripper_1khz_preview``, whose preview law is most of its compile; timed
``--repeat 2`` back to back, idle: its cold - warm 28.8 s before, 27.5 s after
the kernel's part of this step, before the preview law's plain-int indices).
What changed:

* the loop's stages (the contact step, the drive, the sensor's filter, the
  tally and the stop test) are compiled once each and inlined by LLVM
  (``jitcache.STAGE``, numba's ``forceinline``) instead of by numba
  (``inline="always"``), which typed and lowered them again inside ``run``:
  the contact step is now compiled once, not twice (no ``prox_step_call``),
  and ``run`` alone fell from 11.2 M to 5.8 M calls to compile;
* no exception raised from compiled code: a scenario its variant cannot step
  gets ``S[status] = NO_VARIANT`` and the callers raise
  (``kernel.check_variant``);
* the setpoint gripper's controller reset is pruned from the plain variant
  (``speed_reset``), and ``min``/``max`` in the cubic's roots are written
  out (numba compiles each builtin as a function of its own);
* the kernel and the controllers index their vectors with plain ints
  (``L.P_mu``, the same entries as ``L.P.mu``): numba types an IntEnum member
  through its conversion rules at every use (9 % of ``run``'s compile, 4 % of
  the preview design's);
* one assignment a line in ``run``'s setup: a tuple assignment of n names is
  about 3n IR statements, one a line n.

Measured and rejected on the way: numba-inlining the small helpers that are
called once (``_finish``, the variant test, the reset: more Python work than
compiling them apart), and numba-inlining helpers called at several sites
(the cubic's Newton polish, the drive's lag and ramp: each copy is typed
again).  Warm speed unchanged (kernel-only paired ratios after/before:
1.000 ``paper_moving``, 0.991 the paper case, 1.002 ``gripper_1khz_preview``,
1.019 ``gripper_1khz_setpoint``; an early ``return`` in ``run`` for the
refused scenario had cost 2-3 % and was replaced).  What is left: ``run``
itself (~40 % of the compile; numba's SSA reconstruction and lowering of its
2 045 typed IR statements, 3 850 before the second step), ~30 small callees at 0.05-0.3 s each (most of it
numba's per-function lowering and LLVM code generation), and LLVM on the
linked kernel (~20 %).

Fourth step (main at 79b7972 and 3fa5837 against 70f122b, and against 438a6d3, the
version the issue timed; ``--repeat 3`` or 5, one source after the other, the
machine idle, load 0.4 to 1.1).  This VM has a fast and a slow state, about 2.5x
apart in compile time, that change from one minute to the next: the third
step's 9.3 s was measured in the slow state; the rows below in the fast
one (but the pairs noted below the table), in which 438a6d3 takes the issue's own figures (cold 20.0 s, warm 1.5 s,
against the issue's 19.5 s and 2.3 s):

=========================  ==========  ===============  ===============  ==================  =========
design, source             load        cold wall / cpu  warm wall / cpu  cold - warm (wall)  (cpu)
=========================  ==========  ===============  ===============  ==================  =========
paper_stationary, 438a6d3  0.92        20.0 s / 20.2 s  1.48 s / 1.68 s  18.5 s              18.5 s
paper_stationary, 438a6d3  0.90        16.6 s / 16.8 s  1.21 s / 1.41 s  15.4 s              15.4 s
paper_stationary, 70f122b  0.67, 1.04  5.7, 5.0 s       1.50, 1.29 s     4.35, 3.62 s (x5)   4.32, 3.60
paper_stationary, 70f122b  0.42, 0.80  5.5, 4.6 s       1.63, 1.23 s     3.99, 3.27 s        3.96, 3.25
paper_stationary, 79b7972  0.74, 0.86  4.8, 4.9 s       1.15, 1.63 s     3.65, 3.24 s        3.63, 3.21
paper_stationary, 438a6d3  1.00        18.4 s / 18.5 s  1.42 s / 1.62 s  16.9 s (x2)         16.9 s
paper_stationary, 3fa5837  1.00        4.69 s / 4.87 s  1.29 s / 1.49 s  3.41 s (x5)         3.39 s
gripper_1khz_preview, 438  0.61        18.7 s / 18.9 s  1.28 s / 1.49 s  17.3 s              17.3 s
gripper_1khz_preview, 70f  0.17, 0.96  13.6, 12.0 s     1.34, 1.26 s     12.2, 10.8 s        12.1, 10.8
gripper_1khz_preview, 79b  0.98        11.8 s / 12.0 s  1.29 s / 1.49 s  10.5 s              10.5 s
gripper_1khz_preview, 70f  0.43, 0.79  15.5, 20.1 s     1.64, 1.94 s     13.8, 18.1 s (x2)   13.7, 18.1
gripper_1khz_preview, 3fa  0.69, 1.00  11.1, 12.7 s     1.64, 1.49 s     9.5, 11.2 s (x2)    9.5, 11.1
=========================  ==========  ===============  ===============  ==================  =========

(the last two pairs alternated 70f122b, 3fa5837, 70f122b, 3fa5837; the
machine's state moved between them, the paired ratios are 0.69 and 0.62.)

The goal is met for the first ``simulate`` a new user runs (the paper case of
the README, built-in law, ideal sensor): 3.2 to 4.4 s above the warm run in
the fast state (3.4 s, median of 5, at 3fa5837), from 15 to 18.5 s; in the
slow state it is about 2.5x that (the third step's 9.3 s).  It is not met by the preview law on the 1 kHz
hardware loop (``gripper_1khz_preview``: 9.5 to 11.2 s, from 17.3 s), whose
variant compiles ~75 functions (the preview law, its reflex, the noise generator).
This step's share, counted as cProfile's count of numba's Python work,
which the VM's state does not change: paper case 15.5 M to 14.8 M calls (-5 %,
within the noise of the timings), preview 38.4 M to 32.7 M (-15 %; timed,
the alternated pairs' ratios are 0.69 and 0.62, the state moving under them):

* the preview law's variant without a setpoint gripper leaves the setpoint
  schedule out (its planner, ~15 % of that compile): the simulator calls
  ``controllers.law_step`` with its variant argument ``gripper``, which
  numba prunes when it is ``None``; ``controller_step``, the Python API,
  keeps both;
* no callee compiled twice for a literal argument: numba types ``0`` and
  ``False`` as literals first and compiled the callee for them, then again
  for the unified type (the tally, from its counters' initial values; the
  three noise deviates of ``t = 0``; a word of the noise stream; the stop
  test's flag, across variants);
* the noise block is a flat array (numba compiles ``reshape``'s shape check
  as a function of its own), and ``np.zeros``, ``min``/``max`` of ints in
  the sensor's and the reflex's setup are written out;
* the preview law's, the reflex's, the setpoint planner's and the noise
  generator's helpers that only compiled code calls, and the loop's stages
  that Python does not call, have no CPython wrapper (``jitcache.INNER``,
  ``jitcache.STAGE``; the contact step and the drives, which Python calls,
  are ``jitcache.PUBLIC_STAGE``).

What is left in the paper case (in-process, fast state, ~3.1 s): numba's
first-use set-up (~0.3 s for any first compile), ``run`` itself (~0.95 s),
the contact step (~0.4 s), ~30 callees at 0.02-0.1 s, and LLVM, which
optimises and generates machine code again at every level of the call tree
for everything linked below it (the preview design: 3.4 s of its ~10 s).
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL = 6.0      # s: cold at most this much above warm

#: Runs the CLI from the package in sys.argv[1], ahead of any installed (or editable) safegrasp.
_RUNNER = """
import sys
src = sys.argv[1]
sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
sys.path.insert(0, src)
import safegrasp
assert safegrasp.__file__.startswith(src), safegrasp.__file__
from safegrasp.cli import main
sys.exit(main(sys.argv[2:]))
"""


def run_once(source: Path, cache: Path, args: list[str]) -> tuple[float, float]:
    """``(wall, cpu)`` seconds of one ``safegrasp ARGS`` in a child process with ``NUMBA_CACHE_DIR=cache``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", _RUNNER, str(source), *args], cwd=ROOT, env=env,
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"safegrasp {' '.join(args)} failed (exit {p.returncode}): {p.stderr.strip()[-500:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("design", nargs="?", default="designs/paper_stationary.toml")
    ap.add_argument("--repeat", type=int, default=5, help="rounds of one cold and one warm run (default 5)")
    ap.add_argument("--source", type=Path, default=ROOT, help="checkout whose safegrasp/ runs (default: this one)")
    a = ap.parse_args()
    source = a.source.resolve()
    if not (source / "safegrasp" / "__init__.py").is_file():
        raise SystemExit(f"--source {source}: no safegrasp package there")
    args = ["simulate", a.design, "--json"]
    rows = []
    with tempfile.TemporaryDirectory(prefix="firstrun-") as tmp:
        # Python's bytecode first, as an install does: only numba's cache differs between cold and warm
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(source / "safegrasp")], check=True)
        for i in range(a.repeat):
            cache = Path(tmp) / f"cache{i}"
            cold = run_once(source, cache, args)
            warm = run_once(source, cache, args)
            rows.append((cold, warm))
            print(f"round {i + 1}: cold {cold[0]:6.2f} s (cpu {cold[1]:6.2f} s), warm {warm[0]:5.2f} s "
                  f"(cpu {warm[1]:5.2f} s)", flush=True)
    med = statistics.median
    cw, cc = med(r[0][0] for r in rows), med(r[0][1] for r in rows)
    ww, wc = med(r[1][0] for r in rows), med(r[1][1] for r in rows)
    dw, dc = med(r[0][0] - r[1][0] for r in rows), med(r[0][1] - r[1][1] for r in rows)
    print(f"safegrasp {' '.join(args)}  (source {source}, median of {len(rows)})")
    print(f"  cold (empty compile cache)  wall {cw:6.2f} s   cpu {cc:6.2f} s")
    print(f"  warm                        wall {ww:6.2f} s   cpu {wc:6.2f} s")
    print(f"  cold - warm (per round)     wall {dw:6.2f} s   cpu {dc:6.2f} s   goal <= {GOAL:g} s: "
          f"{'met' if dw <= GOAL else 'not met'} (wall), {'met' if dc <= GOAL else 'not met'} (cpu)")
    print(f"  load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
