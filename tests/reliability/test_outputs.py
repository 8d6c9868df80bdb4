"""Output directories: a command never deletes or renames what it did not create (issue 14).

A directory a command writes is new, empty or its own (``.safegrasp-manifest.json`` lists the files
it wrote, with their hashes); its files replace only those; ``--force`` writes beside other files.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import safegrasp as sg
from safegrasp.cli import main
from safegrasp.report.blocks import Section
from safegrasp.report.build import build_report
from safegrasp.report.sections.designs import section_designs
from safegrasp.util.outdir import MANIFEST, OutputDirectory, atomic_directory

ROOT = Path(__file__).resolve().parents[2]
STAT = str(ROOT / "designs" / "paper_stationary.toml")
MOVE = str(ROOT / "designs" / "paper_moving.toml")
LIFT = str(ROOT / "designs" / "lift.toml")


def snapshot(d: Path) -> dict:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def figure_per_design(ctx):
    """A section with one small figure per design (so that a report's file set depends on its designs)."""
    from safegrasp.plotting.figures import new_figure
    blocks = [ctx.figure(new_figure(1.0, 1.0), f"fig_{ctx.slug(d.name)}", d.name) for d in ctx.designs]
    return Section("figs", "Figures", blocks)


def quick(designs, out, **kw):
    return build_report(designs, out, quick=True, progress=False, sections=[section_designs, figure_per_design],
                        **kw)


# ------------------------------------------------------------------ the report

def test_report_into_a_file_refuses_and_keeps_it(tmp_path):
    f = tmp_path / "thesis.txt"
    f.write_text("my thesis\n")
    with pytest.raises(sg.DesignError, match="regular file"):
        quick([STAT], f)
    assert f.read_text() == "my thesis\n" and sorted(os.listdir(tmp_path)) == ["thesis.txt"]


def test_report_with_force_keeps_every_file_it_did_not_write(tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    (out / "figures").mkdir()
    (out / "figures" / "sketch.png").write_bytes(b"my sketch")
    with pytest.raises(sg.DesignError, match="notes.txt|sketch.png"):
        quick([STAT], out)
    r = quick([STAT], out, force=True)
    assert (out / "notes.txt").read_text() == "mine\n" and (out / "figures" / "sketch.png").read_bytes() == b"my sketch"
    assert {"index.html", "report.md", "data.json"} <= set(os.listdir(out))
    owned = json.loads((out / MANIFEST).read_text())["files"]
    assert set(owned) == set(r.files) and "notes.txt" not in owned
    # a second build needs no --force for its own files, prunes nothing of the user's
    quick([STAT], out, force=True)
    assert (out / "notes.txt").read_text() == "mine\n"


def test_rebuilt_report_replaces_only_its_own_files(tmp_path):
    out = tmp_path / "rep"
    first = quick([STAT, MOVE], out)
    assert any("paper_moving" in f for f in first.files)
    second = quick([STAT], out)         # its own directory: no --force needed
    names = set(snapshot(out))
    assert names == set(second.files) | {MANIFEST}      # the first build's extra figures are pruned
    # a file the user changed after the report wrote it is theirs now: refused, and kept with --force
    (out / "report.md").write_text("edited by hand\n")
    with pytest.raises(sg.DesignError, match="report.md.*changed"):
        quick([STAT], out)
    assert (out / "report.md").read_text() == "edited by hand\n"


def test_report_of_the_current_directory_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    (tmp_path / "data.csv").write_text("1,2\n")
    monkeypatch.chdir(tmp_path)
    rc = main(["report", STAT, "-o", ".", "--quick"])
    err = capsys.readouterr().err
    assert rc == 2 and "data.csv" in err and err.count("\n") == 1
    assert sorted(os.listdir(tmp_path)) == ["data.csv"]        # no temp directory left behind


def test_report_into_an_empty_current_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    quick([STAT], ".")
    assert (tmp_path / "index.html").is_file() and (tmp_path / MANIFEST).is_file()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".safegrasp-staging")]


# ------------------------------------------------------------------ the OutputDirectory rules

def test_staged_failure_leaves_nothing_and_removes_what_it_created(tmp_path):
    target = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError):
        with atomic_directory(target, "test") as tmp:
            (tmp / "x.txt").write_text("x")
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []


def test_leftover_temp_files_of_its_own_writes_are_not_foreign(tmp_path):
    with atomic_directory(tmp_path / "o", "test") as tmp:
        (tmp / "x.csv").write_text("1\n")
    (tmp_path / "o" / ".x.csv.k2j4h5.tmp").write_text("half")      # an interrupted atomic write of x.csv
    OutputDirectory(tmp_path / "o", "test")                        # accepted
    (tmp_path / "o" / ".y.csv.k2j4h5.tmp").write_text("half")      # not of one of its files
    with pytest.raises(sg.DesignError, match="y.csv"):
        OutputDirectory(tmp_path / "o", "test")


def test_symlinks_and_unwritable_targets(tmp_path):
    (tmp_path / "real").mkdir()
    d = tmp_path / "o"
    d.mkdir()
    os.symlink(tmp_path / "real", d / "inner")
    with pytest.raises(sg.DesignError, match="symbolic link"):
        OutputDirectory(d, "test")
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(sg.DesignError, match="permission"):
            OutputDirectory(ro / "x", "test")


# ------------------------------------------------------------------ the other commands

def test_bound_writes_into_its_own_directory_only(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["bound", LIFT, "--trajectory", "-o", str(out), "--json"]) == 0
    assert sorted(os.listdir(out)) == [MANIFEST, "normal_force.csv"]
    assert main(["bound", LIFT, "--trajectory", "-o", str(out), "--json"]) == 0     # its own: again
    (out / "mine.txt").write_text("x")
    capsys.readouterr()
    assert main(["bound", LIFT, "--trajectory", "-o", str(out)]) == 2
    assert "mine.txt" in capsys.readouterr().err
    assert main(["bound", LIFT, "--trajectory", "-o", str(out), "--force", "--json"]) == 0
    assert (out / "mine.txt").read_text() == "x"
