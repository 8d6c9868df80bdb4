"""The report's section at the hardware rate, on the 1 kHz gripper (quick mode)."""
import numpy as np

import safegrasp as sg
from safegrasp.report.blocks import FigureRef, Table
from safegrasp.report.build import ReportContext
from safegrasp.report.sections.hardware import has_hardware, section_hardware
from safegrasp.util.progress import Progress

from conftest import DESIGNS


def test_hardware_section_on_the_1khz_gripper():
    d = sg.load_design(DESIGNS / "gripper_1khz.toml")
    assert has_hardware(d) and not has_hardware(sg.load_design(DESIGNS / "paper_stationary.toml"))
    ctx = ReportContext([d], True, Progress(1, "test", enabled=False))
    s = section_hardware(ctx)
    rows = s.data["hardware_rate"]["gripper_1khz"]
    assert set(rows) == {"paper law", "tuned force law", "tuned preview law"}
    paper, preview = rows["paper law"], rows["tuned preview law"]
    # the paper's gains are unstable with the delay at 1 kHz, and it shows in the Monte Carlo
    assert not paper["stability"]["stable"] and paper["held_fraction"] < 0.5
    assert paper["stability"]["max_stable_k_N"] < paper["gains"]["k_N"]
    # the preview law tuned at the hardware rate holds every noisy scenario without crushing
    assert preview["stability"]["stable"] and preview["held_fraction"] == 1.0 and preview["crushed"] == 0
    assert preview["scenarios"] == 200 and preview["peak_force_max"] <= 25.0
    assert preview["mean_ratio"] < rows["tuned force law"]["mean_ratio"] + 1e-9 or rows["tuned force law"]["crushed"]
    lo, hi = preview["held_interval"]
    assert 0.98 < lo <= 1.0 == hi
    figs = [b.name for b in s.blocks if isinstance(b, FigureRef)]
    assert figs == ["hardware_gripper_1khz", "com_gripper_1khz"]
    assert any(isinstance(b, Table) for b in s.blocks)
    assert np.isfinite(paper["mean_ratio"])
