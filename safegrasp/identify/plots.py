"""Figures of an identification: the ratio and its slip windows; the measured against the simulated wrench."""
from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ..plotting import figures

__all__ = ["identification_figure", "replay_figure"]


def identification_figure(ident) -> Figure:
    """Left: the limit-surface ratio against time, the slip windows shaded, the estimate or the bound.
    Right: ``M_o`` against ``F`` of the stick samples with the fitted line ``M_o = c*F``."""
    lg, ins = ident.log, ident.internals
    with matplotlib.rc_context(figures.STYLE):
        fig = figures.new_figure(7.6, 3.0)
        a1, a2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        tm = lg.t * 1e3
        a1.plot(tm, ins["ratio"], color="0.6", lw=0.6, label="ratio of each sample")
        a1.plot(tm, ins["smoothed_ratio"], color="#0072B2", lw=1.0, label="smoothed")
        for w in ident.friction["windows"]:
            a1.axvspan(w["t0"] * 1e3, w["t1"] * 1e3, color="#D55E00", alpha=0.2, lw=0)
        if ident.mu is not None:
            a1.axhline(ident.mu, color="#D55E00", lw=1.0, label=f"mu = {ident.mu:.4g} (slip windows shaded)")
        a1.axhline(ident.mu_lower_bound, color="black", lw=0.8, ls=":",
                   label=f"lower bound {ident.mu_lower_bound:.4g}")
        top = np.nanpercentile(ins["smoothed_ratio"], 99.9) if np.any(np.isfinite(ins["smoothed_ratio"])) else 1
        a1.set_ylim(0, 1.3 * top)
        a1.set_xlabel("t (ms)")
        a1.set_ylabel("(2|M_o| + sqrt(4M_o^2 + b^2F^2))/(bN)")
        a1.set_title("limit-surface ratio")
        a1.legend(loc="lower right", frameon=False)
        rows = ins["stick_rows"]
        a2.plot(lg.F[rows], lg.M_o[rows] * 1e3, ls="", marker=".", ms=2, color="#009E73", label="stick samples")
        if ident.com_offset_m is not None:
            f = np.linspace(min(0.0, lg.F[rows].min()), lg.F[rows].max(), 2)
            a2.plot(f, ident.com_offset_m * f * 1e3, color="black", lw=1.0,
                    label=f"M_o = c F, c = {ident.com_offset_m * 1e3:.4g} mm")
        a2.set_xlabel("F (N, up +)")
        a2.set_ylabel("M_o (N mm)")
        a2.set_title("CoM offset from stick")
        a2.legend(loc="best", frameon=False)
    return fig


def replay_figure(ident, result) -> Figure:
    """N, F and M_o of the log against the simulation under the log's N(t) with the identified values."""
    lg = ident.log
    with matplotlib.rc_context(figures.STYLE):
        fig = figures.new_figure(7.2, 5.6)
        axes = fig.subplots(3, 1, sharex=True)
        for ax, meas, sim, lab, s in ((axes[0], lg.N, result.N, "N (N, one jaw)", 1.0),
                                      (axes[1], lg.F, result.F, "F (N, up +)", 1.0),
                                      (axes[2], lg.M_o, result.M_o, "M_o (N mm)", 1e3)):
            ax.plot(lg.t * 1e3, meas * s, color="0.55", lw=0.7, label="measured (log)")
            ax.plot(result.t * 1e3, sim * s, color="#0072B2", lw=1.1, label="simulated")
            ax.set_ylabel(lab)
        axes[0].legend(loc="best", frameon=False)
        axes[2].set_xlabel("t (ms)")
        fig.suptitle(f"{result.design.name} under the log's N(t): measured against simulated")
    return fig
