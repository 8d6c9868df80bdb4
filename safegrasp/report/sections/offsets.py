"""Report section: the CoM-offset study (held, settled N, rotation, settle time against ``c``).

For each design and each controller (the paper law, the limit-surface law
with the same gains, a constant grip) the closed loop is simulated over a
symmetric grid of CoM offsets; the analytic critical offset, where the
settled force ``N*(c)`` meets ``N_min(c)``, is marked.  A second grid over
(offset, mass) shows for the design's own controller where the grip holds,
with the analytic boundary and the design's uncertainty box.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...plotting import figures
from ...errors import SimulationError, SolverError
from ..blocks import Finding, Heading, Section, Table, Text, fmt
from ..variants import (CONSTANT_FACTOR, claim_design, final_critical_mass, final_critical_offset, need,
                        preview_variant, settled, variants)

__all__ = ["section_offsets", "compute_offsets", "format_offsets", "OffsetsData", "DesignOffsets",
           "offset_grid", "legend_with_critical_offsets"]


def _nice_ceil(x: float) -> float:
    """Round ``x > 0`` up to 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten."""
    e = 10 ** math.floor(math.log10(x))
    return next(s * e for s in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10) if s * e >= x * (1 - 1e-12))


def offset_grid(design, crit: list, n: int) -> np.ndarray:
    """Symmetric grid of ``n`` (odd) offsets (m), wide enough for the uncertainty range and the critical offsets."""
    b = design.contact.width
    u = design.uncertainty.com_offset
    span = max([1.25 * abs(c) for c in crit if c] + [1.25 * max(map(abs, u)) if u else 0.0,
                                                     2 * abs(design.object.com_offset), b / 100])
    span = min(_nice_ceil(span), 0.45 * b)
    extra = [design.object.com_offset, -design.object.com_offset] + (list(u) + [-x for x in u] if u else [])
    return np.unique(np.round(np.concatenate([np.linspace(-span, span, n), extra]), 15))


def _sim_summary(ctx, d) -> dict:
    """Summary of a run; a run that blows up counts as not held (with why)."""
    try:
        return ctx.simulate(d).summary()
    except (SimulationError, SolverError) as e:
        return {"held": False, "final_normal_force": None, "rotation": None, "settle_time": None,
                "stopped": str(e), "final_mode": None}


def _bracket(c, held):
    """From a grid: the largest ``|c|`` up to which every offset held, and the least ``|c|`` that did not."""
    c, held = np.abs(np.asarray(c)), np.asarray(held, dtype=bool)
    dropped = c[~held]
    first_drop = float(dropped.min()) if dropped.size else None
    ok = c[held & (c < (first_drop if first_drop is not None else np.inf))]
    return (float(ok.max()) if ok.size else None), first_drop


@dataclass
class DesignOffsets:
    """One design's CoM-offset study and (offset, mass) map.

    Attributes
    ----------
    design : Design
    c : ndarray
        The offset grid (m).
    curves : dict
        ``controller -> {c, held, final_normal_force, ..., critical_analytic, held_up_to, ...}`` (``data.json``).
    n_min_curve : (c (m), N_min (N))
        ``N_min(c)`` on a fine grid (the figure's dotted line).
    mass_map : dict
        The (offset, mass) grid of the design's own controller, held or not, with the analytic boundary.
    robustness : dict
        The analytic largest mass held at the design's and the uncertainty box's worst offset.
    box : ((c_lo, c_hi), (m_lo, m_hi))
        The uncertainty box drawn on the map (the design's offset and mass where none is given).
    """
    design: object
    c: np.ndarray
    curves: dict
    n_min_curve: tuple
    mass_map: dict
    robustness: dict
    box: tuple

    def to_json(self) -> dict:
        return {"c": self.c.tolist(), "controllers": self.curves}


@dataclass
class OffsetsData:
    """What the CoM-offset study shows: one :class:`DesignOffsets` per design, and the critical offsets.

    Attributes
    ----------
    designs : list of DesignOffsets
    critical : dict
        ``controller -> {analytic, design, analytic_by_design, method}`` (``data.json`` ``critical``).
    reference : str
        The design whose findings are given in full (the paper's claims are set against it).
    """
    designs: list
    critical: dict
    reference: str

    def to_json(self) -> dict:
        """The section's part of ``data.json``."""
        return {"offset_study": {o.design.name: o.to_json() for o in self.designs}, "critical": self.critical,
                "mass_map": {o.design.name: o.mass_map for o in self.designs},
                "mass_robustness": {o.design.name: o.robustness for o in self.designs}}


@dataclass
class _Progress:
    """Runs done of the study's total, for the status line."""
    total: int
    done: int = 0

    def step(self, ctx, what: str):
        self.done += 1
        ctx.status(f"{what}: {self.done}/{self.total} runs")


def _controller_curve(ctx, d, kind, dv, cgrid, crit, progress) -> dict:
    """One controller over the offset grid, with where it holds against its analytic critical offset."""
    res = []
    for c in cgrid:
        res.append(_sim_summary(ctx, dv.replace({"object.com_offset": float(c)})))
        progress.step(ctx, f"offset study {d.name} {kind}")
    curve = {"c": cgrid.tolist(), "held": [s["held"] for s in res],
             "final_normal_force": [s["final_normal_force"] for s in res],
             "rotation": [s["rotation"] for s in res],
             "settle_time": [s["settle_time"] for s in res],
             "final_mode": [s["final_mode"] for s in res],
             "stopped": [s["stopped"] for s in res],
             "settled_force_c0": settled(dv, 0.0) if kind != "preview" else None,
             "normal_force": dv.controller.normal_force if kind == "constant" else None}
    cc, status = crit
    held_to, drop_from = _bracket(cgrid, curve["held"])
    # beyond the critical offset no grip can hold (a contradiction if one does); below it a grip may
    # not have settled yet when the run ends: settling slows down without bound as |c| -> c_crit
    ac, hv = np.abs(cgrid), np.asarray(curve["held"], dtype=bool)
    cut = np.inf if cc is None else cc
    beyond = sorted({float(x) for x in ac[hv & (ac > cut * (1 + 1e-9))]})
    unsettled = sorted({float(x) for x in ac[~hv & (ac < cut * (1 - 1e-9))]})
    stopped = sorted({float(x) for x, st in zip(ac, curve["stopped"]) if st and x in unsettled})
    curve.update(critical_analytic=cc, critical_status=status, held_up_to=held_to, dropped_from=drop_from,
                 held_beyond_critical=beyond, not_settled_below_critical=unsettled, stopped_below_critical=stopped)
    return curve


def _mass_grid(d, nmm: int) -> np.ndarray:
    m_lo, m_hi = d.uncertainty.mass or (d.object.mass, d.object.mass)
    return np.unique(np.concatenate([np.linspace(0.5 * min(m_lo, d.object.mass), 2.5 * max(m_hi, d.object.mass), nmm),
                                     [m_lo, d.object.mass, m_hi]]))


def _mass_map(ctx, d, cgrid, nmc: int, nmm: int, progress) -> dict:
    """Held or not over an (offset, mass) grid for the design's own controller, with the analytic boundary."""
    mgrid = _mass_grid(d, nmm)
    cmap = np.linspace(cgrid[0], cgrid[-1], nmc)
    held = np.zeros((mgrid.size, cmap.size), dtype=bool)
    for i, m in enumerate(mgrid):
        for j, c in enumerate(cmap):
            held[i, j] = _sim_summary(ctx, d.replace({"object.mass": float(m), "object.com_offset": float(c)}))[
                "held"]
            progress.step(ctx, f"mass map {d.name}")
    mf = np.linspace(mgrid[0], mgrid[-1], 200)
    cb = [final_critical_offset(d, m)[0] for m in mf]
    cb = np.array([np.nan if c is None else c for c in cb])
    return {"controller": d.controller.kind, "c": cmap.tolist(), "mass": mgrid.tolist(), "held": held.tolist(),
            "boundary_mass": mf.tolist(), "boundary_offset": [None if np.isnan(c) else float(c) for c in cb]}


def _mass_robustness(d, box) -> dict:
    """The analytic largest mass the design's controller holds, at its offset and at the box's worst one."""
    has_m = d.uncertainty.mass is not None
    c_wc = max(map(abs, box[0]))
    return {"controller": d.controller.kind, "critical_mass_nominal_offset": final_critical_mass(d, d.object.com_offset),
            "worst_offset": c_wc, "critical_mass_worst_offset": final_critical_mass(d, c_wc),
            "box": {"com_offset": list(d.uncertainty.com_offset) if d.uncertainty.com_offset else None,
                    "mass": list(d.uncertainty.mass) if has_m else None}}


def _design_offsets(ctx, d, nc: int, nmc: int, nmm: int, progress) -> DesignOffsets:
    vs = variants(d) + [("preview", *preview_variant(d))]
    # the preview law's settled force follows its online estimates: there is no closed form to set beside it
    crit = {k: final_critical_offset(dv) if k != "preview" else (None, "no_closed_form") for k, dv, _ in vs}
    cgrid = offset_grid(d, [c for c, _ in crit.values()], nc)
    curves = {kind: _controller_curve(ctx, d, kind, dv, cgrid, crit[kind], progress) for kind, dv, ov in vs}
    cfine = np.linspace(cgrid[0], cgrid[-1], 401)
    m_lo, m_hi = d.uncertainty.mass or (d.object.mass, d.object.mass)
    box = (tuple(d.uncertainty.com_offset or (d.object.com_offset,) * 2), (m_lo, m_hi))
    mass_map = _mass_map(ctx, d, cgrid, nmc, nmm, progress)
    return DesignOffsets(design=d, c=cgrid, curves=curves, n_min_curve=(cfine, np.array([need(d, c) for c in cfine])),
                         mass_map=mass_map, robustness=_mass_robustness(d, box), box=box)


def compute_offsets(ctx) -> OffsetsData:
    """Every design and controller over a grid of CoM offsets, and the design's own over (offset, mass)."""
    nc = 9 if ctx.quick else 41
    nmc, nmm = (5, 4) if ctx.quick else (17, 9)
    progress = _Progress(len(ctx.designs) * (3 * (nc + 4) + nmc * (nmm + 3)))
    designs = [_design_offsets(ctx, d, nc, nmc, nmm, progress) for d in ctx.designs]
    crit_by: dict = {}
    for o in designs:
        for kind, v in o.curves.items():
            crit_by.setdefault(kind, {})[o.design.name] = v["critical_analytic"]
    first = ctx.designs[0].name
    critical = {k: {"analytic": v[first], "design": first, "analytic_by_design": v,
                    "method": "analytic: least |c| with N*(c) = N_min(c) at mu_hat = mu (brentq); None: holds "
                              "every |c| < b/2"} for k, v in crit_by.items()}
    # findings in full for the design the paper's claims are set against, then for the others what differs
    ref = claim_design(ctx.designs) or ctx.designs[0]
    return OffsetsData(designs, critical, ref.name)


def legend_with_critical_offsets(fig, critical: dict):
    """The offset-study figure with one legend entry per controller's critical-offset lines.

    The dashed vertical lines are drawn in each controller's colour; the
    legend names them with their value (``"<law>: analytic critical offset
    +-X mm"``), and says which controllers have none.  Returns ``fig``.
    """
    from matplotlib.lines import Line2D
    ax = next((a for a in fig.axes if a.get_ylabel().startswith("final N")), fig.axes[0])
    handles, labels = ax.get_legend_handles_labels()
    for kind, cc in critical.items():
        st = figures.CONTROLLER_STYLE.get(kind, figures.CONTROLLER_STYLE["force"])
        lab = figures.CONTROLLER_LABEL.get(kind, kind)
        handles.append(Line2D([], [], color=st["color"], lw=0.8, ls=(0, (4, 2)) if cc is not None else "none"))
        labels.append(f"{lab}: analytic critical offset +-{cc * 1e3:.3g} mm" if cc is not None
                      else f"{lab}: no critical offset (holds at every |c| < b/2)")
    for leg in list(fig.legends):
        leg.remove()
    fig.legend(handles, labels, loc="outside lower center", ncol=2, frameon=False,
               fontsize=figures.STYLE["legend.fontsize"])
    return fig


def _study_blocks(ctx, o: DesignOffsets) -> list:
    """Heading, offset-study figure, critical-offset table and the finite-run note of one design."""
    d, cgrid = o.design, o.c
    rows = []
    for kind, v in o.curves.items():
        cc = v["critical_analytic"]
        rows.append([figures.CONTROLLER_LABEL.get(kind, kind), fmt(v["settled_force_c0"], "N", 6),
                     fmt(cc, "mm", 4, 1e3) if cc is not None else "none (holds every abs(c) < b/2)",
                     fmt(v["held_up_to"], "mm", 4, 1e3), fmt(v["dropped_from"], "mm", 4, 1e3),
                     _offsets_text(v["not_settled_below_critical"], v["stopped_below_critical"]),
                     ", ".join(fmt(x, "mm", 3, 1e3) for x in v["held_beyond_critical"]) or "none"])
    nan = {k: {**v, **{q: [np.nan if s is None else s for s in v[q]]
                       for q in ("settle_time", "final_normal_force", "rotation")}} for k, v in o.curves.items()}
    crit = {k: v["critical_analytic"] for k, v in o.curves.items()}
    fig = legend_with_critical_offsets(figures.offset_study(f"{d.name}: CoM-offset study", nan, crit, o.n_min_curve),
                                       crit)
    return [Heading(d.name),
            ctx.figure(fig, f"offsets_{ctx.slug(d.name)}",
                       f"{d.name}: held or not, final normal force, final rotation and settle time against "
                       "the CoM offset, per controller; dashed: analytic critical offsets."),
            Table(["controller", "N* at c = 0", "analytic critical abs(c)", "grid: held up to abs(c)",
                   "grid: first not held at abs(c)", "not settled within the run below c_crit",
                   "held beyond c_crit (must be none)"], rows,
                  caption=f"{d.name}: critical CoM offset ({len(cgrid)} offsets from "
                          f"{fmt(cgrid[0], 'mm', 3, 1e3)} to {fmt(cgrid[-1], 'mm', 3, 1e3)})"),
            Text(f"A run of finite duration ({fmt(d.sim.n_steps * d.sim.dt, 's', 3)} here) can end still sliding at "
                 "an offset the closed form says holds: settling slows down without bound as `|c|` approaches the "
                 "critical offset (the grip margin `N* - N_min` goes to zero), and after a velocity step a grip with "
                 "a small margin decelerates the object only slowly. Such offsets are listed. A grip held beyond the "
                 "critical offset would contradict the closed form.")]


def _mass_blocks(ctx, o: DesignOffsets) -> list:
    """The (offset, mass) map and the mass-robustness table of one design."""
    d, mm, rob = o.design, o.mass_map, o.robustness
    own = mm["controller"]
    lab = figures.CONTROLLER_LABEL.get(own, own)
    m_lo, m_hi = o.box[1]
    bo = [np.nan if c is None else c for c in mm["boundary_offset"]]
    fig = figures.held_map(f"{d.name}: where the {lab} holds", np.array(mm["c"]), np.array(mm["mass"]),
                           np.array(mm["held"], dtype=bool), (np.array(mm["boundary_mass"]), np.array(bo)), o.box, own)
    m_nom, m_wc = rob["critical_mass_nominal_offset"], rob["critical_mass_worst_offset"]
    return [ctx.figure(fig, f"mass_map_{ctx.slug(d.name)}",
                       f"{d.name}: held (o) or not (x) over CoM offset and mass for the design's controller "
                       "(inertia kept); line: analytic boundary; dashed box: the design's uncertainty set."),
            Table(["quantity", "value"], [
                ["largest mass held at the design's offset " + fmt(d.object.com_offset, "mm", 3, 1e3),
                 fmt(m_nom, "kg", 4) if m_nom is not None else "any"],
                ["largest mass held at the box's worst offset " + fmt(rob["worst_offset"], "mm", 3, 1e3),
                 fmt(m_wc, "kg", 4) if m_wc is not None else "any"],
                ["mass range of the uncertainty box",
                 f"{fmt(m_lo, 'kg', 4)} to {fmt(m_hi, 'kg', 4)}" if rob["box"]["mass"] is not None else "not given"]],
                caption=f"{d.name}: mass robustness of the {lab} (analytic)")]


def _all_findings(data: OffsetsData) -> list:
    """In full for the reference design; for the others only the controllers whose grid result differs."""
    by = {o.design.name: o for o in data.designs}
    ref = by[data.reference]
    findings = _findings(ref.design, ref.curves, ref.robustness)
    for o in data.designs:
        if o is not ref:
            diff = {k: v for k, v in o.curves.items()
                    if k not in ref.curves or ref.curves[k]["held"] != v["held"] or ref.curves[k]["c"] != v["c"]}
            findings += _findings(o.design, diff, None)
    return findings


_INTRO = (
    "Each controller simulated over a range of CoM offsets `c` (the rest of the design unchanged): the paper "
    "law, the limit-surface law with the same gains (it asks for the force the measured wrench needs, "
    f"moment included), and a constant grip of `{CONSTANT_FACTOR:g}*N_min` at the design's offset. "
    "Vertical dashed lines: the analytic critical offset, the least `|c|` with `N*(c) = N_min(c)`, where "
    "`N*` is the settled force in stick with the estimate converged (`mu_hat = mu`); solved with brentq.")


def format_offsets(ctx, data: OffsetsData) -> Section:
    """The CoM-offset study's blocks from :func:`compute_offsets`."""
    blocks = [Text(_INTRO)]
    for o in data.designs:
        blocks += _study_blocks(ctx, o) + _mass_blocks(ctx, o)
    return Section("offsets", "CoM-offset study", blocks, [], data.to_json(), _all_findings(data))


def section_offsets(ctx) -> Section:
    """Section: the CoM-offset study for every design and controller."""
    return format_offsets(ctx, compute_offsets(ctx))


def _offsets_text(xs, stopped=()) -> str:
    """A list of offsets for a table cell: every one if few, else the range and the count."""
    if not xs:
        return "none"
    few = len(xs) <= 4
    txt = (", ".join(fmt(x, "mm", 3, 1e3) for x in xs) if few
           else f"{fmt(min(xs), 'mm', 3, 1e3)} to {fmt(max(xs), 'mm', 3, 1e3)}")
    why = [] if few else [f"{len(xs)} offsets"]
    if not stopped:
        why.append("still sliding")
    elif len(stopped) == len(xs):
        why.append("stopped by a sim limit")
    else:
        why.append(f"{len(stopped)} stopped by a sim limit, the rest still sliding")
    return f"{txt} ({', '.join(why)})"


def _grid_text(d, v) -> str:
    """What the simulated grid shows for one controller (held up to, dropped from, not settled, contradictions)."""
    c = np.abs(np.asarray(v["c"]))
    if v["held_up_to"] is None:
        grid = "in the simulated grid it holds at no offset"
    elif v["dropped_from"] is None:
        grid = f"in the simulated grid it holds at every offset tried, up to |c| = {fmt(v['held_up_to'], 'mm', 4, 1e3)}"
    else:
        grid = f"in the simulated grid it holds up to |c| = {fmt(v['held_up_to'], 'mm', 4, 1e3)}"
    if v["held_up_to"] is not None:
        ts = [t for x, t in zip(c, v["settle_time"]) if abs(x - v["held_up_to"]) < 1e-15 and t is not None]
        if ts and max(ts) > 0:
            grid += f" (settling in {fmt(max(ts), 'ms', 3, 1e3)} there)"
        elif ts:
            grid += " (without ever slipping)"
    if v["dropped_from"] is not None and v["held_up_to"] is not None:
        grid += f" and is not held from {fmt(v['dropped_from'], 'mm', 4, 1e3)}"
        if v["not_settled_below_critical"]:
            grid += (f"; at {_offsets_text(v['not_settled_below_critical'], v['stopped_below_critical'])}, "
                     f"below the critical offset, it has not settled when the "
                     f"{fmt(d.sim.n_steps * d.sim.dt, 's', 3)} run ends")
    if v["held_beyond_critical"]:
        grid += (f"; it holds beyond the critical offset at "
                 f"{', '.join(fmt(x, 'mm', 3, 1e3) for x in v['held_beyond_critical'])}, which contradicts the "
                 "closed form (check the estimator and the design)")
    return grid


def _mass_finding(d, rob) -> Finding:
    """How much mass the design's controller holds, against the uncertainty box."""
    m_nom, m_wc = rob["critical_mass_nominal_offset"], rob["critical_mass_worst_offset"]
    lab = figures.CONTROLLER_LABEL.get(rob["controller"], rob["controller"])
    txt = (f"at the design's offset c = {fmt(d.object.com_offset, 'mm', 3, 1e3)} the {lab} "
           + (f"holds any mass up to {fmt(m_nom, 'kg', 4)}" if m_nom is not None else "holds any mass"))
    m_at = m_nom
    if rob["box"]["com_offset"] is not None and rob["worst_offset"] != abs(d.object.com_offset):
        m_at = m_wc
        txt += (f"; at the uncertainty range's worst offset {fmt(rob['worst_offset'], 'mm', 3, 1e3)} "
                + (f"only up to {fmt(m_wc, 'kg', 4)}" if m_wc is not None else "still any mass"))
    if rob["box"]["mass"] is not None and m_at is not None:
        lo, hi = rob["box"]["mass"]
        rng = f"{fmt(lo, 'kg', 3)} to {fmt(hi, 'kg', 3)}"
        txt += (f", above the whole mass range {rng}" if m_at >= hi else
                f": none of the mass range {rng}" if m_at < lo else f": only part of the mass range {rng}")
        if m_at < hi and m_nom is not None and m_nom >= hi:
            txt += ". It is robust to the mass only while the CoM offset is small"
    txt += "."
    return Finding(txt, claim="the controller is robust in presence of mass uncertainties"
                   if rob["controller"] == "force" else None)


def _findings(d, curves, rob):
    out = []
    for kind, v in curves.items():
        lab = figures.CONTROLLER_LABEL.get(kind, kind)
        cc = v["critical_analytic"]
        grid = _grid_text(d, v)
        if v["critical_status"] == "no_closed_form":
            out.append(Finding(f"`{d.name}`: the {lab}, with its online CoM and mass estimates and friction probe, "
                               f"{grid}."))
        elif cc is None:
            out.append(Finding(f"`{d.name}`: the {lab} holds at every |c| < b/2 by the closed form; {grid}."))
        elif v["critical_status"] == "never":
            out.append(Finding(f"`{d.name}`: the {lab} settles below N_min even at c = 0 "
                               f"(N* = {fmt(v['settled_force_c0'], 'N', 5)}), so it holds at no offset; {grid}."))
        else:
            out.append(Finding(f"`{d.name}`: the {lab} holds only for |c| < {fmt(cc, 'mm', 4, 1e3)} (analytic "
                               f"critical offset); {grid}."))
    if rob is not None:
        out.append(_mass_finding(d, rob))
    return out
