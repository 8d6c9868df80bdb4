"""The report's figures say what they leave out: peaks above the force axis, the critical-offset lines."""
import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from safegrasp.plotting import figures  # noqa: E402
from safegrasp.report.sections.bounds import mark_clipped_peaks  # noqa: E402


def test_a_peak_above_the_force_axis_is_marked_with_its_value_and_time():
    t = np.linspace(0.0, 0.3, 3001)
    N = 12.0 + 171.0 * np.exp(-((t - 0.1) / 2e-3) ** 2)         # a 183 N peak at 100 ms
    fig = figures.new_figure(6.0, 3.0)
    ax = fig.subplots()
    ax.plot(t * 1e3, N, label="tuned")
    ax.plot(t * 1e3, np.full_like(t, 12.5), label="bound")
    ax.set_ylim(0.0, 68.0)
    ax.legend()
    notes = mark_clipped_peaks(fig, [("tuned", t, N, "C0"), ("bound", t, np.full_like(t, 12.5), "C1")])
    assert notes == ["tuned 183 N at 100 ms"]
    texts = [a.get_text() for a in ax.texts]
    assert texts == ["tuned: peak 183 N at 100 ms (off the axis)"]
    assert ax.get_ylim()[1] == 68.0                              # the axis itself is kept


def test_nothing_is_marked_when_everything_is_on_the_axis():
    t = np.linspace(0.0, 0.3, 301)
    fig = figures.new_figure(6.0, 3.0)
    ax = fig.subplots()
    ax.plot(t, 20.0 + 0 * t)
    ax.set_ylim(0.0, 68.0)
    assert mark_clipped_peaks(fig, [("law", t, 20.0 + 0 * t, "C0")]) == [] and not ax.texts


def test_the_offset_study_legend_names_the_critical_offset_lines():
    c = np.linspace(-0.01, 0.01, 5)
    curves = {"force": {"c": c, "held": c < 0.005, "final_normal_force": 12.0 + c, "rotation": c,
                        "settle_time": 0.01 + 0 * c}}
    fig = figures.offset_study("t", curves, {"force": 0.004}, (c, 12.0 + c))
    (legend,) = fig.legends
    labels = [x.get_text() for x in legend.get_texts()]
    assert "analytic critical offset +-c_crit" in labels and "N_min(c)" in labels
    dashed = [ln for ax in fig.axes for ln in ax.get_lines()
              if len(ln.get_xdata()) == 2 and np.allclose(ln.get_xdata(), [4.0, 4.0])]
    assert len(dashed) == 4                                      # +c_crit on each of the four panels
