"""Report section 3: the exact limit set, the measured wrench path on it, tolerable offsets."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...plotting import figures
from ...physics.contact import TRANSLATIONAL_SLIP, limit_moment
from ..blocks import Finding, Note, Section, Table, Text, fmt
from ..variants import claim_design, variants

__all__ = ["section_limit_set", "compute_limit_set", "format_limit_set", "LimitSetData", "tolerable_offsets"]


def _wrench_path(r, n_keep=1500):
    """Normalised wrench ``(F/(mu N), M_o/(mu N b/4), mode)`` of a run: every sliding row, stick subsampled."""
    mu, b = r.design.contact.friction, r.design.contact.width
    ok = r.N > 1e-9 * max(float(np.max(r.N)), 1e-300)
    sl = (r.mode >= TRANSLATIONAL_SLIP) | (np.diff(np.concatenate([[-1], r.mode])) != 0)
    keep = ok & (sl | (np.arange(r.t.size) % max(1, r.t.size // n_keep) == 0))
    keep[-1] = ok[-1]
    idx = np.flatnonzero(keep)
    muN = mu * r.N[idx]
    return r.F[idx] / muN, r.M_o[idx] / (muN * b / 4), r.mode[idx]


def tolerable_offsets(N: float, F: float, mu: float, b: float) -> tuple[float, float]:
    """Largest ``|c|`` held in stick by ``N`` with friction ``F``: exact (parabola) and soft-finger ellipse (m)."""
    r = mu * N / abs(F)
    if r < 1:
        return 0.0, 0.0
    return 0.5 * b * (r * r - 1) / (2 * r), 0.25 * b * math.sqrt(r * r - 1)


@dataclass
class LimitSetData:
    """What the limit-set section shows.

    Attributes
    ----------
    panels : list of (design name, paths)
        ``paths``: ``(controller, F/(mu N), M_o/(mu N b/4), mode)`` per controller (the figure's points).
    zooms : list of ((x0, x1), (y0, y1))
        The zoomed axis of each panel.
    designs : dict
        ``name -> {settled_force, tolerable_offset_exact, tolerable_offset_ellipse, ellipse_overstatement,
        max_excess_beyond_parabola}``.
    finding_design : str or None
        The design the tolerable-offset finding is about: the claim design if it holds, else the first that holds.
    """
    panels: list
    zooms: list
    designs: dict
    finding_design: str | None

    def to_json(self) -> dict:
        """The section's part of ``data.json``."""
        return {"limit_set": self.designs}


def _design_paths(ctx, d):
    """Wrench paths of every controller on ``d``, the zoom around them and the largest excess beyond the parabola."""
    paths = []
    lo, hi = np.array([np.inf, np.inf]), np.array([-np.inf, -np.inf])
    excess = 0.0
    for kind, dv, ov in variants(d):
        r = ctx.simulate(dv)
        x, y, mode = _wrench_path(r)
        paths.append((kind, x, y, mode))
        late = slice(len(x) // 20, None) if len(x) > 40 else slice(None)
        pts = np.c_[x[late], y[late]]
        lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
        ok = r.N > 0
        lim = limit_moment(r.F[ok], r.N[ok], d.contact.friction, d.contact.width)
        excess = max(excess, float(np.max((np.abs(r.M_o[ok]) - lim) / (d.contact.friction * r.N[ok]
                                                                       * d.contact.width / 4))))
    pad = np.maximum(0.15 * (hi - lo), [0.01, 0.01])
    zoom = ((lo[0] - pad[0], min(hi[0] + pad[0], 1.02)), (lo[1] - pad[1], hi[1] + pad[1]))
    return paths, zoom, excess


def compute_limit_set(ctx) -> LimitSetData:
    """The measured wrench paths of every run, and the offsets the settled grips tolerate."""
    panels, zooms, data = [], [], {}
    for d in ctx.designs:
        paths, zoom, excess = _design_paths(ctx, d)
        zooms.append(zoom)
        panels.append((d.name, paths))
        s = ctx.result(d).summary()
        c_ex, c_el = tolerable_offsets(s["final_normal_force"], s["final_friction"], d.contact.friction,
                                       d.contact.width)
        data[d.name] = {"settled_force": s["final_normal_force"], "tolerable_offset_exact": c_ex,
                        "tolerable_offset_ellipse": c_el, "ellipse_overstatement": c_el / c_ex if c_ex > 0 else None,
                        "max_excess_beyond_parabola": excess}
    held = [d for d in ctx.designs if ctx.result(d).summary()["held"]]
    d0 = claim_design(held) or (held[0] if held else None)
    return LimitSetData(panels, zooms, data, None if d0 is None else d0.name)


def _findings(data: LimitSetData) -> list:
    d0 = data.finding_design
    if d0 is None or not data.designs[d0]["ellipse_overstatement"]:
        return []
    e = data.designs[d0]
    return [Finding(
        f"at the settled grip of `{d0}` ({fmt(e['settled_force'], 'N', 6)}) the exact limit set tolerates "
        f"|c| <= {fmt(e['tolerable_offset_exact'], 'mm', 4, 1e3)}; the soft-finger ellipse would claim "
        f"{fmt(e['tolerable_offset_ellipse'], 'mm', 4, 1e3)}, "
        f"{e['ellipse_overstatement']:.3g} times too much.")]


def format_limit_set(ctx, data: LimitSetData) -> Section:
    """The limit-set section's blocks from :func:`compute_limit_set`."""
    rows = [[n, fmt(e["settled_force"], "N", 6), fmt(e["tolerable_offset_exact"], "mm", 4, 1e3),
             fmt(e["tolerable_offset_ellipse"], "mm", 4, 1e3), fmt(e["ellipse_overstatement"], "", 3),
             fmt(e["max_excess_beyond_parabola"], "", 2)] for n, e in data.designs.items()]
    ctx.status("drawing the limit set")
    fig = figures.limit_set(data.panels, data.zooms)
    blocks = [
        Text("The wrenches one jaw can transmit are exactly `|F| <= mu*N`, `|M_o| <= (mu*N*b/4)*(1 - (F/(mu*N))^2)`: "
             "a parabola with corners at `F = +-mu*N`. Normalised by `mu*N` (and `mu*N*b/4` for the moment) it is "
             "the same for every run. The points are the measured wrench of each run (every sliding step, stick "
             "steps thinned), coloured by friction mode; open markers are the final wrench. Translational slip "
             "sits on a corner, rotational slip on the parabola, stick inside."),
        ctx.figure(fig, "limit_set", "Normalised limit set (parabola) with the measured wrench paths; the dashed "
                   "soft-finger ellipse lies outside it."),
        Note("The ellipse used for soft fingers, `(F/(mu*N))^2 + (M_o/(mu*N*b/4))^2 <= 1`, lies outside the exact "
             "set: it is not conservative for a line contact and overstates the CoM offset a grip tolerates."),
        Table(["design", "final N (settled if held)", "tolerable abs(c): exact", "soft-finger ellipse", "ellipse / exact",
               "largest excess beyond the parabola (normalised)"], rows,
              caption="Tolerable CoM offset at the settled grip, exact against the ellipse"),
    ]
    return Section("limit_set", "The limit set", blocks, [], data.to_json(), _findings(data))


def section_limit_set(ctx) -> Section:
    """Section: the exact limit set with the path of the measured wrench of every run."""
    return format_limit_set(ctx, compute_limit_set(ctx))
