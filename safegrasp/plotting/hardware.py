"""Figures of the hardware-loop section: each controller's worst run, the CoM estimate's convergence."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .figures import CONTROLLER_STYLE, STYLE, new_figure

__all__ = ["worst_runs", "com_convergence"]


def _style(kind):
    return CONTROLLER_STYLE.get(kind, CONTROLLER_STYLE["tuned"])


def worst_runs(title: str, runs: list, crush: float | None) -> Figure:
    """``N(t)`` of each controller's worst scenario, with its no-slip bound and the crush limit.

    ``runs``: ``(label, kind, t, N, t_bound, N_bound)`` per controller (s, N).
    """
    import matplotlib
    with matplotlib.rc_context(STYLE):
        fig = new_figure(7.0, 2.2 + 1.1 * len(runs))
        axes = fig.subplots(len(runs), 1, sharex=True, squeeze=False)[:, 0]
        for ax, (label, kind, t, N, tb, Nb) in zip(axes, runs):
            st = _style(kind)
            ax.plot(t, N, color=st["color"], lw=1.0, label=f"{label}: N(t)")
            ax.plot(tb, Nb, color="black", lw=0.8, ls="--", label="no-slip bound of the scenario")
            if crush is not None:
                ax.axhline(crush, color="#D55E00", lw=0.9, ls=":", label=f"crush limit {crush:g} N")
            ax.set_ylabel("N (N)")
            top = max(float(np.max(N)), float(np.max(Nb)), crush or 0.0)
            ax.set_ylim(0.0, 1.08 * top)
            ax.legend(loc="lower right", ncols=3)
        axes[-1].set_xlabel("t (s)")
        axes[0].set_title(title)
    return fig


def com_convergence(title: str, curves: list) -> Figure:
    """``c_hat(t)`` against the true offset for several offsets: ``curves`` of ``(c, t, c_hat)`` (m, s, m)."""
    import matplotlib
    with matplotlib.rc_context(STYLE):
        fig = new_figure(7.0, 3.0)
        ax = fig.subplots()
        for c, t, ch in curves:
            line, = ax.plot(t, ch * 1e3, lw=1.0, label=f"c = {c * 1e3:+.1f} mm")
            ax.axhline(c * 1e3, color=line.get_color(), lw=0.6, ls="--")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("c_hat (mm)")
        ax.set_title(title)
        ax.legend(loc="best", ncols=3)
    return fig
