"""Report section 2: the paper reproduction (each design's run against the closed forms)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...plotting import figures
from ...design.design import Design
from ...design.motion import final_acceleration
from ...physics.contact import MODES
from ..blocks import Finding, Heading, Section, Table, Text, fmt, pct
from ..variants import claim_design, need, ramp_closed_form, settled, slip_episodes, variants, windows

__all__ = ["section_reproduction", "compute_reproduction", "format_reproduction", "ReproductionData",
           "DesignRun"]

#: Rows of the closed-form table: key of ``closed_forms``, label, unit, scale.
_COMPARED = {"settled_force": ("settled normal force N*", "N", 1.0),
             "ramp_stop_time": ("first stick (ramp stop time t_s, c = 0)", "ms", 1e3),
             "ramp_peak_force": ("peak N on first contact (ramp: k*v*t_s = 2*N_min(c = 0))", "N", 1.0),
             "ramp_slip": ("slip at first stick (ramp: -g*t_s^2/6)", "mm", 1e3)}
#: The run's arrays the figures draw.
_HISTORY = ("t", "N", "F", "M_o", "slip", "rotation", "mode", "jaw_velocity")


@dataclass
class DesignRun:
    """One design's run as given, with the closed forms beside it.

    Attributes
    ----------
    design : Design
    summary : dict
        :meth:`SimulationResult.summary` of the run.
    refs : dict
        Closed forms drawn as reference lines (``N_star``, ``N_min``, ``F_stick``, ``M_stick``, ``ramp``).
    closed_forms : dict
        ``quantity -> {closed_form, simulated, relative_difference}`` (and ``n_min``).
    episodes : list of dict
        The slip episodes (start, end, slip and rotation change, peak N, ...).
    windows : list of (t0, t1)
        Time windows of the history figure (s).
    history : dict
        The run's arrays (``t``, ``N``, ``F``, ``M_o``, ``slip``, ``rotation``, ``mode``, ``jaw_velocity``).
    claim : bool
        Whether the paper's claims are set against this design.
    """
    design: Design
    summary: dict
    refs: dict
    closed_forms: dict
    episodes: list
    windows: list
    history: dict
    claim: bool

    def to_json(self) -> dict:
        return {"closed_forms": self.closed_forms, "episodes": self.episodes, "refs": self.refs}


@dataclass
class ReproductionData:
    """What the reproduction section shows: one :class:`DesignRun` per design, in order."""
    runs: list

    def to_json(self) -> dict:
        """The section's part of ``data.json``."""
        return {"reproduction": {r.design.name: r.to_json() for r in self.runs}}


def reference_lines(d: Design) -> dict:
    """Closed forms at the run's final acceleration: settled force, ``N_min``, stick friction and moment, ramp."""
    F = 0.5 * d.object.mass * (d.sim.gravity + final_acceleration(d))
    return {"N_star": settled(d), "N_min": need(d), "F_stick": F, "M_stick": d.object.com_offset * F,
            "ramp": ramp_closed_form(d)}


def episode_rows(r, eps) -> list:
    """What happens in each slip episode ``[i0, i1)`` of run ``r``."""
    out = []
    for i0, i1 in eps:
        j1 = min(i1, len(r.t) - 1)
        before = i0 - 1
        out.append({"start": float(r.t[i0] - r.design.sim.dt), "end": float(r.t[j1]) if i1 < len(r.t) else None,
                    "slip_change": float(r.slip[j1] - (r.slip[before] if before >= 0 else 0.0)),
                    "rotation_change": float(r.rotation[j1] - (r.rotation[before] if before >= 0 else 0.0)),
                    "peak_N": float(np.max(r.N[i0:i1 + 1])),
                    "rotational_slip_time": float(np.sum(r.mode[i0:i1] == MODES.index("rotational_slip"))
                                                  * r.design.sim.dt),
                    "N_after": float(r.N[j1])})
    return out


def _closed_forms(r, s, refs, eps, epi) -> dict:
    """The closed forms against the run, with the relative difference of each compared quantity."""
    ramp = refs["ramp"]
    i_fs = (eps[0][1] if eps and eps[0][1] < len(r.t) else None)
    cmp = {"settled_force": {"closed_form": refs["N_star"], "simulated": s["final_normal_force"] if s["held"]
                             else None},
           "n_min": refs["N_min"]}
    if ramp:
        cmp["ramp_stop_time"] = {"closed_form": ramp["t_s"], "simulated": epi[0]["end"] if epi else None}
        cmp["ramp_peak_force"] = {"closed_form": ramp["N_at_stop"], "simulated": epi[0]["peak_N"] if epi
                                  else None}
        cmp["ramp_slip"] = {"closed_form": -ramp["slip"],
                            "simulated": float(r.slip[i_fs]) if i_fs is not None else None}
    for k in _COMPARED:
        if k in cmp:
            cf, sim = cmp[k]["closed_form"], cmp[k]["simulated"]
            cmp[k]["relative_difference"] = (sim / cf - 1) if (sim is not None and cf) else None
    return cmp


def _run_variants(ctx) -> dict:
    """Every design with every controller, recorded in ``data["runs"]``; returns the runs as given by name."""
    results = {}
    for d in ctx.designs:
        for kind, dv, ov in variants(d):
            ctx.status(f"simulating {d.name} ({kind})")
            r = ctx.simulate(dv)
            ctx.add_run(d.name, kind, r.summary(), ov)
            if not ov:
                results[d.name] = r
    ctx.results.update(results)
    return results


def compute_reproduction(ctx) -> ReproductionData:
    """Run every design with every controller; the designs' own runs against the closed forms."""
    results = _run_variants(ctx)
    cd = claim_design(ctx.designs)
    runs = []
    for d in ctx.designs:
        r = results[d.name]
        s = r.summary()
        refs = reference_lines(d)
        eps = slip_episodes(r.t, r.mode)
        epi = episode_rows(r, eps)
        runs.append(DesignRun(design=d, summary=s, refs=refs, closed_forms=_closed_forms(r, s, refs, eps, epi),
                              episodes=epi, windows=windows(r.t, eps),
                              history={k: getattr(r, k) for k in _HISTORY}, claim=d is cd))
    return ReproductionData(runs)


def _history_figure(ctx, run: DesignRun):
    d, h = run.design, run.history
    ctx.status(f"drawing {d.name}")
    fig = figures.time_histories(f"{d.name}: time histories ({d.controller.kind} controller)", h["t"], h["N"],
                                 h["F"], h["M_o"], h["slip"], h["rotation"], h["mode"], run.refs, run.windows)
    return ctx.figure(fig, f"history_{ctx.slug(d.name)}",
                      f"{d.name}: N, friction F, moment M_o, slip, rotation and the friction mode "
                      f"(paper Fig {5 if d.motion.kind == 'stationary' else 6}); right: zooms on the "
                      "slip episodes.")


def _run_blocks(ctx, run: DesignRun) -> list:
    """Heading, history figure, closed-form table and slip-episode table of one design."""
    d, cmp = run.design, run.closed_forms
    rows = []
    for k, (lab, unit, sc) in _COMPARED.items():
        if k in cmp:
            rows.append([lab, fmt(cmp[k]["closed_form"], unit, 6, sc), fmt(cmp[k]["simulated"], unit, 6, sc),
                         pct(cmp[k]["relative_difference"], 3)])
    erows = [[fmt(e["start"], "ms", 5, 1e3), fmt(e["end"], "ms", 5, 1e3),
              fmt(e["slip_change"], "mm", 4, 1e3), fmt(e["rotation_change"], "mrad", 4, 1e3),
              fmt(e["rotational_slip_time"], "ms", 4, 1e3), fmt(e["peak_N"], "N", 5), fmt(e["N_after"], "N", 6)]
             for e in run.episodes]
    return [Heading(d.name), _history_figure(ctx, run),
            Table(["quantity", "closed form", "simulated", "difference"], rows,
                  caption=f"{d.name}: closed forms against the simulation "
                          f"(N_min(c) = {fmt(run.refs['N_min'], 'N', 6)}; the ramp forms are for c = 0, "
                          f"the design has c = {fmt(d.object.com_offset, 'mm', 4, 1e3)})"),
            Table(["starts", "sticks again", "slip", "rotation", "of it rotational slip", "peak N",
                   "N at stick"], erows, caption=f"{d.name}: slip episodes")]


def format_reproduction(ctx, data: ReproductionData) -> Section:
    """The reproduction section's blocks from :func:`compute_reproduction`."""
    blocks = [Text("Each design as given, simulated exactly (closed-form proximal step, no regularisation). "
                   "Dashed lines are closed forms: the settled force `N* = k_mu*m*(g + a)/(2*mu) + v/k_N` "
                   "(paper law), `N_min(c)`, the stick friction `m*(g + a)/2` and moment `c*F`; the dash-dot line is "
                   "the ramp from rest for `c = 0`: `N = k*v*t` until `t_s = m*g/(mu*k*v)`, slip `g*t_s^2/6`.")]
    vel = figures.velocity_profile([(r.design.name, r.history["t"], r.history["jaw_velocity"]) for r in data.runs])
    blocks.append(ctx.figure(vel, "jaw_velocity", "Desired jaw velocity of each design (paper Fig 4); an ideal "
                             "step is an impulse of acceleration."))
    findings = []
    for run in data.runs:
        blocks += _run_blocks(ctx, run)
        findings += _findings(run)
    return Section("reproduction", "Paper reproduction (Figs 4-6)", blocks, [], data.to_json(), findings)


def section_reproduction(ctx) -> Section:
    """Section: paper Figs 4-6 (jaw velocity, time histories) with the closed forms."""
    return format_reproduction(ctx, compute_reproduction(ctx))


def _held_findings(run: DesignRun) -> list:
    d, s, refs, epi = run.design, run.summary, run.refs, run.episodes
    nm = d.name
    if not s["held"]:
        return [Finding(f"`{nm}` does not hold the object: it ends in {s['final_mode']} with N = "
                        f"{fmt(s['final_normal_force'], 'N', 5)} against N_min = {fmt(refs['N_min'], 'N', 5)}"
                        + (f" ({s['stopped']})." if s["stopped"] else "."))]
    N = s["final_normal_force"]
    out = [Finding(
        f"`{nm}` settles at N = {fmt(N, 'N', 6)}, {pct(N / refs['N_min'] - 1, 3)} above "
        f"N_min(c = {fmt(d.object.com_offset, 'mm', 3, 1e3)}) = {fmt(refs['N_min'], 'N', 6)} "
        f"(closed form N* = {fmt(refs['N_star'], 'N', 6)}).",
        claim="the controller can hold the object with minimum necessary normal force" if run.claim else None)]
    if epi:
        pk = epi[0]["peak_N"]
        out.append(Finding(
            f"`{nm}`: on first contact N peaks at {fmt(pk, 'N', 4)}, {pk / refs['N_min']:.3g} times N_min, "
            f"during {fmt(epi[0]['end'] - epi[0]['start'], 'ms', 4, 1e3) if epi[0]['end'] else 'the run'} of "
            "slip; the settled force is minimal only after that transient."))
    return out


def _episode_finding(nm: str, s: dict, e: dict) -> Finding:
    """A later slip episode (a motion after the first stick)."""
    return Finding(
        f"`{nm}`: the motion at {fmt(e['start'], 'ms', 4, 1e3)} makes the object slip a further "
        f"{fmt(abs(e['slip_change']), 'mm', 3, 1e3)} {'down' if e['slip_change'] < 0 else 'up'} and rotate "
        f"{fmt(e['rotation_change'], 'mrad', 3, 1e3)} (N peaks at {fmt(e['peak_N'], 'N', 4)}); "
        + (f"it sticks again after {fmt(e['end'] - e['start'], 'ms', 3, 1e3)} (N = {fmt(e['N_after'], 'N', 4)})"
           + (f" and the law brings N back to {fmt(s['final_normal_force'], 'N', 6)}." if s["held"] else ".")
           if e["end"] is not None else "it does not stick again."))


def _findings(run: DesignRun) -> list:
    s, epi, nm = run.summary, run.episodes, run.design.name
    out = _held_findings(run)
    rot_t = sum(e["rotational_slip_time"] for e in epi)
    out.append(Finding(
        f"`{nm}`: the object rotates by {fmt(s['rotation'], 'mrad', 3, 1e3)} in total "
        f"({fmt(rot_t, 'ms', 3, 1e3)} of rotational slip) and slips {fmt(abs(s['slip']), 'mm', 3, 1e3)} "
        f"{'down' if s['slip'] < 0 else 'up'} relative to the jaws"
        + (", then stays in stick." if s["held"] else "."),
        claim="with this minimum normal force the object rotates due to mass distribution uncertainty"
        if run.claim else None))
    out += [_episode_finding(nm, s, e) for e in epi[1:]]
    return out
