"""Section steps: compute gives the data, format gives the blocks; a failed tuning is reported, not raised."""
from __future__ import annotations

import json
from concurrent.futures import Future
from pathlib import Path
from types import SimpleNamespace

import safegrasp as sg
from safegrasp import status
from safegrasp.errors import SolverError
from safegrasp.report.blocks import Note, Section
from safegrasp.report.build import ReportContext, ReportResult
from safegrasp.report.sections.designs import compute_designs, format_designs, section_designs
from safegrasp.report.sections.tuning import (TuningFailure, compute_tuning, format_tuning, tuned, tuned_variant)
from safegrasp.util.progress import Progress

ROOT = Path(__file__).resolve().parents[2]
STAT = str(ROOT / "designs" / "paper_stationary.toml")


def _ctx(designs, failed: Exception | None = None) -> ReportContext:
    """A report context; ``failed``: what the background tuning job raised."""
    ctx = ReportContext(designs, True, Progress(1, "test", enabled=False))
    if failed is not None:
        fut = Future()
        fut.set_exception(failed)
        ctx.background["tuning"] = fut
    return ctx


def test_report_result_status_and_summary(tmp_path):
    r = ReportResult(out_dir=tmp_path, files=["index.html"], data={"findings": ["a 1"]}, sections=["A"],
                     seconds=1.0, message="wrote 1 section")
    assert r.status == status.COMPLETED and r.success
    s = json.loads(json.dumps(r.summary()))
    assert s["status"] == "completed" and s["success"] is True and s["message"] == "wrote 1 section"
    assert not ReportResult(out_dir=tmp_path, files=[], data={}, sections=[], seconds=0.0,
                            status=status.SOLVER_ERROR).success


def test_section_is_format_of_compute():
    ctx = _ctx([sg.load_design(STAT)])
    data = compute_designs(ctx)
    s = format_designs(ctx, data)
    assert isinstance(s, Section) and s.data == data.to_json()
    assert section_designs(_ctx([sg.load_design(STAT)])).data == s.data


def test_tuning_error_without_result_is_reported_in_the_section():
    d = sg.load_design(STAT)
    ctx = _ctx([d], SolverError("infeasible: no stable k_N", status=status.INFEASIBLE))
    t = tuned(ctx)
    assert isinstance(t, TuningFailure) and t.status == status.INFEASIBLE and not t.success
    assert tuned_variant(ctx, d) is None
    data = compute_tuning(ctx)
    assert data.to_json()["tuning"] == {"design": d.name, "status": "infeasible", "message": "infeasible: no stable k_N"}
    assert set(data.linear[d.name]) == {"paper"}
    s = format_tuning(ctx, data)
    notes = [b.text for b in s.blocks if isinstance(b, Note)]
    assert any("failed" in n and "`infeasible`" in n for n in notes)
    assert s.data == data.to_json()


def test_tuning_error_with_partial_result_uses_it():
    d = sg.load_design(STAT)
    partial = SimpleNamespace(status=status.VALIDATION_FAILED, gains={"k_N": 1.0, "k_mu": 1.0, "v": 0.1})
    ctx = _ctx([d], SolverError("validation failed", status=status.VALIDATION_FAILED, result=partial))
    assert tuned(ctx) is partial
    assert tuned_variant(ctx, d) is None
