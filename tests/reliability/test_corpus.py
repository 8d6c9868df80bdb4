"""A corpus of bad inputs and faults (issue 14): each is one command line with its setup, the exit code
it must give and the words its one-line message (or its output) must hold.

To add a case, append a :class:`Case` to :data:`CASES`: ``args`` may use ``{tmp}`` (a fresh
directory for the case), ``{paper}``, ``{lift}`` and ``{moving}`` (shipped designs); ``setup(tmp)``
prepares files; ``err`` are words of the single stderr line (exit code != 0), ``out`` words of
stdout, ``not_out`` words stdout must not hold; ``check(tmp)`` asserts what must still be there
afterwards (nothing a user had is lost); ``max_seconds`` bounds the wall time (a refusal must come
before the work, not after).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest

from safegrasp.cli import main

ROOT = Path(__file__).resolve().parents[2]
DESIGNS = {"paper": ROOT / "designs" / "paper_stationary.toml", "moving": ROOT / "designs" / "paper_moving.toml",
           "lift": ROOT / "designs" / "lift.toml"}
SMALL = ["--set", "sim.duration=0.02", "--set", "sim.dt=1e-4"]


@dataclass
class Case:
    id: str
    args: list
    rc: int
    err: list = field(default_factory=list)
    out: list = field(default_factory=list)
    not_out: list = field(default_factory=list)
    setup: Callable | None = None
    check: Callable | None = None
    max_seconds: float | None = None
    marks: tuple = ()


# ------------------------------------------------------------------ setups and checks

def user_file(tmp):
    (tmp / "thesis.txt").write_text("my thesis\n")


def user_dir(tmp):
    (tmp / "out").mkdir()
    (tmp / "out" / "notes.txt").write_text("my notes\n")


def kept_user_file(tmp):
    assert (tmp / "thesis.txt").read_text() == "my thesis\n"
    assert sorted(p.name for p in tmp.iterdir()) == ["thesis.txt"]     # no hidden .thesis.txt.old.<pid>


def kept_user_dir(tmp):
    assert sorted(p.name for p in (tmp / "out").iterdir()) == ["notes.txt"]
    assert (tmp / "out" / "notes.txt").read_text() == "my notes\n"


def sweep_manifest(content: bytes):
    def setup(tmp):
        (tmp / "s").mkdir()
        (tmp / "s" / "manifest.json").write_bytes(content)
        (tmp / "s" / "chunks").mkdir()
        (tmp / "s" / "chunks" / "chunk-00000.csv").write_text("scenario\n0\n")
    return setup


def kept_sweep(tmp):
    assert (tmp / "s" / "chunks" / "chunk-00000.csv").read_text() == "scenario\n0\n"


def damaged_own_manifest(tmp):
    (tmp / "out").mkdir()
    (tmp / "out" / ".safegrasp-manifest.json").write_text("{not json")


# ------------------------------------------------------------------ the corpus

LATE = 30.0      # s: a refusal must come before the tuning / report / optimisation starts

CASES = [
    # -- user data lost: -o is a file, or a directory that holds other things
    Case("report -o FILE", ["report", "{paper}", "-o", "{tmp}/thesis.txt", "--quick"], 2,
         err=["thesis.txt", "regular file", "not a directory"], setup=user_file, check=kept_user_file,
         max_seconds=LATE),
    Case("report -o DIR with other files", ["report", "{paper}", "-o", "{tmp}/out", "--quick"], 2,
         err=["notes.txt", "did not write", "--force"], setup=user_dir, check=kept_user_dir, max_seconds=LATE),
    Case("report -o /dev/null", ["report", "{paper}", "-o", "/dev/null", "--quick"], 2,
         err=["/dev/null", "character device", "not a directory"], max_seconds=LATE),
    Case("report -o DIR with a damaged manifest", ["report", "{paper}", "-o", "{tmp}/out", "--quick"], 2,
         err=[".safegrasp-manifest.json", "damaged", "--force"], setup=damaged_own_manifest, max_seconds=LATE),
    Case("report -o DIR/FILE/x", ["report", "{paper}", "-o", "{tmp}/thesis.txt/r", "--quick"], 2,
         err=["cannot be created", "not a directory"], setup=user_file, check=kept_user_file, max_seconds=LATE),
    Case("tune -o DIR with other files", ["tune", "{moving}", "-o", "{tmp}/out"], 2,
         err=["notes.txt", "did not write"], setup=user_dir, check=kept_user_dir, max_seconds=LATE),
    Case("tune -o FILE.toml", ["tune", "{moving}", "-o", "{tmp}/tuned.toml"], 2,
         err=["tuned.toml", "takes a directory", "_tuned.toml", "summary.json"], max_seconds=LATE),
    Case("tune -o FILE", ["tune", "{moving}", "-o", "{tmp}/thesis.txt"], 2,
         err=["regular file"], setup=user_file, check=kept_user_file, max_seconds=LATE),
    Case("bound -o FILE", ["bound", "{lift}", "--trajectory", "-o", "{tmp}/thesis.txt"], 2,
         err=["regular file"], setup=user_file, check=kept_user_file),
    Case("optimize -o DIR with other files", ["optimize", "{moving}", "-o", "{tmp}/out"], 2,
         err=["notes.txt", "did not write"], setup=user_dir, check=kept_user_dir, max_seconds=LATE),
    Case("sweep -o FILE", ["sweep", "{paper}", *SMALL, "--samples", "4", "--workers", "0", "-o", "{tmp}/thesis.txt"],
         2, err=["regular file"], setup=user_file, check=kept_user_file),
    Case("sweep -o DIR with other files", ["sweep", "{paper}", *SMALL, "--samples", "4", "--workers", "0", "-o",
                                           "{tmp}/out"], 2, err=["notes.txt", "--force"], setup=user_dir,
         check=kept_user_dir),
    # -- tracebacks instead of one line
    Case("sweep manifest bad JSON", ["sweep", "{paper}", *SMALL, "--samples", "4", "--workers", "0", "-o", "{tmp}/s"],
         2, err=["damaged", "manifest.json", "not valid JSON", "delete", "--force"], setup=sweep_manifest(b"{\"a\": "),
         check=kept_sweep),
    Case("sweep manifest binary", ["sweep", "{paper}", *SMALL, "--samples", "4", "--workers", "0", "-o", "{tmp}/s"],
         2, err=["damaged", "manifest.json", "not text"], setup=sweep_manifest(bytes(range(256))), check=kept_sweep),
    Case("sweep manifest []", ["sweep", "{paper}", *SMALL, "--samples", "4", "--workers", "0", "-o", "{tmp}/s"],
         2, err=["damaged", "manifest.json", "list"], setup=sweep_manifest(b"[]"), check=kept_sweep),
    Case("analyze k_N = 0", ["analyze", "{paper}", "--set", "controller.k_N=0"], 0,
         out=["marginal", "no feedback"]),
    Case("analyze k_N = 1e-12", ["analyze", "{paper}", "--set", "controller.k_N=1e-12", "--json"], 0,
         out=['"stability": "marginal"', '"stability_tolerance": 1e-09', '"stable": false']),
    Case("sim.dt = 1e-320", ["simulate", "{paper}", "--set", "sim.dt=1e-320"], 2, err=["sim.dt", "1e-320"]),
    Case("sim.dt = sim.duration", ["simulate", "{paper}", "--set", "sim.dt=0.3"], 2,
         err=["sim.dt = 0.3", "1 steps", "too short to judge holding"]),
    Case("a run of 9 steps", ["simulate", "{paper}", "--set", "sim.dt=0.03333333333333333", "--json"], 2,
         err=["9 steps", "fewer than 10"]),
    Case("tune --validation 10", ["tune", "{moving}", "--validation", "10"], 2,
         err=["validation_scenarios = 10", "at least 200"], max_seconds=LATE),
    Case("sweep of 1e12 samples", ["sweep", "{paper}", "--samples", "1000000000000", "--workers", "0"], 2,
         err=["samples", "memory", "available"], max_seconds=LATE),
    Case("sweep of a 1e12-point grid", ["sweep", "{paper}", "--grid", "object.mass=0.5:1.5:1000000", "--grid",
                                        "object.com_offset=0:0.001:1000000", "--workers", "0"], 2,
         err=["grid", "memory"], max_seconds=LATE),
    # -- late or misleading answers
    Case("design is a directory", ["simulate", "{tmp}"], 2, err=["is a directory"]),
    Case("design is /dev/null", ["simulate", "/dev/null"], 2, err=["not a regular file"]),
    Case("bound: initial force cannot hold", ["bound", "{lift}", "--set", "actuator.initial_normal_force=5"], 0,
         out=["feasible", "NO", "actuator.initial_normal_force = 5 N", "t = 0"]),
    Case("bound: initial force cannot hold (json)", ["bound", "{lift}", "--set", "actuator.initial_normal_force=5",
                                                     "--json"], 0,
         out=['"feasible": false', '"binding": "actuator.initial_normal_force']),
    Case("bound: force limit below the peak", ["bound", "{lift}", "--set", "actuator.max_force=19", "--set",
                                               "actuator.initial_normal_force=18", "--json"], 0,
         out=['"feasible": false', "actuator.max_force = 19 N"]),
    Case("bound --trajectory at 1e9 m/s^2", ["bound", "{paper}", "--trajectory", "--set", "motion.kind=profile",
                                             "--set", "motion.segments=[[0.1, 0.0], [0.1, 1e9], [0.1, 0.0]]",
                                             "--set", "sim.dt=1e-3", "--json"], 0,
         out=['"status": "optimal"', '"solver": "cvxpy"']),
    Case("sweep --help has no %%", ["sweep", "--help"], 0, out=["95 %"], not_out=["%%"]),
    Case("tune --help: -o is a directory", ["tune", "--help"], 0, out=["DIR/<name>_tuned.toml", "summary.json"]),
    Case("sweep --interval clopper-pearson", ["sweep", "{paper}", *SMALL, "--samples", "8", "--workers", "0",
                                              "--interval", "clopper-pearson"], 0, out=["Clopper-Pearson 95 %"]),
]


def _expand(arg, tmp):
    return str(arg).format(tmp=tmp, **DESIGNS)


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=c.marks) for c in CASES])
def test_corpus(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if case.setup is not None:
        case.setup(tmp_path)
    t0 = time.perf_counter()
    try:
        rc = main([_expand(a, tmp_path) for a in case.args])
    except SystemExit as e:         # --help, and argparse refusals
        rc = e.code
    seconds = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert rc == case.rc, (rc, err)
    if case.rc != 0:
        assert err.count("\n") == 1 and "Traceback" not in err, err
    for w in case.err:
        assert w in err, (w, err)
    for w in case.out:
        assert w in out, (w, out)
    for w in case.not_out:
        assert w not in out, (w, out)
    if case.check is not None:
        case.check(tmp_path)
    if case.max_seconds is not None:
        assert seconds < case.max_seconds, f"refused only after {seconds:.1f} s"
