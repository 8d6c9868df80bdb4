"""Report section 2: the paper reproduction (each design's run against the closed forms)."""
from __future__ import annotations

import numpy as np

from .. import figures
from ...design.design import Design
from ...design.motion import final_acceleration
from ...physics.contact import MODES
from ..blocks import Finding, Heading, Section, Table, Text, fmt, pct
from ..variants import claim_design, need, ramp_closed_form, settled, slip_episodes, variants, windows

__all__ = ["section_reproduction"]


def _refs(d: Design) -> dict:
    F = 0.5 * d.object.mass * (d.sim.gravity + final_acceleration(d))
    return {"N_star": settled(d), "N_min": need(d), "F_stick": F, "M_stick": d.object.com_offset * F,
            "ramp": ramp_closed_form(d)}


def _episode_rows(r, eps):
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


def section_reproduction(ctx) -> Section:
    """Section: paper Figs 4-6 (jaw velocity, time histories) with the closed forms."""
    blocks = [Text("Each design as given, simulated exactly (closed-form proximal step, no regularisation). "
                   "Dashed lines are closed forms: the settled force `N* = k_mu*m*(g + a)/(2*mu) + v/k_N` "
                   "(paper law), `N_min(c)`, the stick friction `m*(g + a)/2` and moment `c*F`; the dash-dot line is "
                   "the ramp from rest for `c = 0`: `N = k*v*t` until `t_s = m*g/(mu*k*v)`, slip `g*t_s^2/6`.")]
    figs, data, findings = [], {"reproduction": {}}, []
    results = {}
    for d in ctx.designs:
        for kind, dv, ov in variants(d):
            ctx.status(f"simulating {d.name} ({kind})")
            r = ctx.simulate(dv)
            ctx.add_run(d.name, kind, r.summary(), ov)
            if not ov:
                results[d.name] = r
    ctx.results.update(results)
    vel = figures.velocity_profile([(n, r.t, r.jaw_velocity) for n, r in results.items()])
    blocks.append(ctx.figure(vel, "jaw_velocity", "Desired jaw velocity of each design (paper Fig 4); an ideal "
                             "step is an impulse of acceleration."))
    for d in ctx.designs:
        r = results[d.name]
        s = r.summary()
        refs = _refs(d)
        eps = slip_episodes(r.t, r.mode)
        epi = _episode_rows(r, eps)
        ctx.status(f"drawing {d.name}")
        fig = figures.time_histories(f"{d.name}: time histories ({d.controller.kind} controller)", r.t, r.N, r.F,
                                     r.M_o, r.slip, r.rotation, r.mode, refs, windows(r.t, eps))
        blocks.append(Heading(d.name))
        blocks.append(ctx.figure(fig, f"history_{ctx.slug(d.name)}",
                                 f"{d.name}: N, friction F, moment M_o, slip, rotation and the friction mode "
                                 f"(paper Fig {5 if d.motion.kind == 'stationary' else 6}); right: zooms on the "
                                 "slip episodes."))
        ramp = refs["ramp"]
        first_stick = epi[0]["end"] if epi else None
        i_fs = (eps[0][1] if eps and eps[0][1] < len(r.t) else None)
        cmp = {"settled_force": {"closed_form": refs["N_star"], "simulated": s["final_normal_force"] if s["held"]
                                 else None},
               "n_min": refs["N_min"]}
        if ramp:
            cmp["ramp_stop_time"] = {"closed_form": ramp["t_s"], "simulated": first_stick}
            cmp["ramp_peak_force"] = {"closed_form": ramp["N_at_stop"], "simulated": epi[0]["peak_N"] if epi
                                      else None}
            cmp["ramp_slip"] = {"closed_form": -ramp["slip"],
                                "simulated": float(r.slip[i_fs]) if i_fs is not None else None}
        rows = []
        labels = {"settled_force": ("settled normal force N*", "N", 1.0),
                  "ramp_stop_time": ("first stick (ramp stop time t_s, c = 0)", "ms", 1e3),
                  "ramp_peak_force": ("peak N on first contact (ramp: k*v*t_s = 2*N_min(c = 0))", "N", 1.0),
                  "ramp_slip": ("slip at first stick (ramp: -g*t_s^2/6)", "mm", 1e3)}
        for k, (lab, unit, sc) in labels.items():
            if k in cmp:
                cf, sim = cmp[k]["closed_form"], cmp[k]["simulated"]
                rel = (sim / cf - 1) if (sim is not None and cf) else None
                cmp[k]["relative_difference"] = rel
                rows.append([lab, fmt(cf, unit, 6, sc), fmt(sim, unit, 6, sc), pct(rel, 3)])
        blocks.append(Table(["quantity", "closed form", "simulated", "difference"], rows,
                            caption=f"{d.name}: closed forms against the simulation "
                                    f"(N_min(c) = {fmt(refs['N_min'], 'N', 6)}; the ramp forms are for c = 0, "
                                    f"the design has c = {fmt(d.object.com_offset, 'mm', 4, 1e3)})"))
        erows = [[fmt(e["start"], "ms", 5, 1e3), fmt(e["end"], "ms", 5, 1e3),
                  fmt(e["slip_change"], "mm", 4, 1e3), fmt(e["rotation_change"], "mrad", 4, 1e3),
                  fmt(e["rotational_slip_time"], "ms", 4, 1e3), fmt(e["peak_N"], "N", 5), fmt(e["N_after"], "N", 6)]
                 for e in epi]
        blocks.append(Table(["starts", "sticks again", "slip", "rotation", "of it rotational slip", "peak N",
                             "N at stick"], erows, caption=f"{d.name}: slip episodes"))
        data["reproduction"][d.name] = {"closed_forms": cmp, "episodes": epi, "refs": refs}
        findings += _reproduction_findings(d, s, refs, epi, first_design=(d is claim_design(ctx.designs)))
    return Section("reproduction", "Paper reproduction (Figs 4-6)", blocks, figs, data, findings)


def _reproduction_findings(d, s, refs, epi, first_design):
    out = []
    nm = d.name
    if s["held"]:
        N = s["final_normal_force"]
        out.append(Finding(
            f"`{nm}` settles at N = {fmt(N, 'N', 6)}, {pct(N / refs['N_min'] - 1, 3)} above "
            f"N_min(c = {fmt(d.object.com_offset, 'mm', 3, 1e3)}) = {fmt(refs['N_min'], 'N', 6)} "
            f"(closed form N* = {fmt(refs['N_star'], 'N', 6)}).",
            claim="the controller can hold the object with minimum necessary normal force" if first_design else None))
        if epi:
            pk = epi[0]["peak_N"]
            out.append(Finding(
                f"`{nm}`: on first contact N peaks at {fmt(pk, 'N', 4)}, {pk / refs['N_min']:.3g} times N_min, "
                f"during {fmt(epi[0]['end'] - epi[0]['start'], 'ms', 4, 1e3) if epi[0]['end'] else 'the run'} of "
                "slip; the settled force is minimal only after that transient."))
    else:
        out.append(Finding(f"`{nm}` does not hold the object: it ends in {s['final_mode']} with N = "
                           f"{fmt(s['final_normal_force'], 'N', 5)} against N_min = {fmt(refs['N_min'], 'N', 5)}"
                           + (f" ({s['stopped']})." if s["stopped"] else ".")))
    rot_t = sum(e["rotational_slip_time"] for e in epi)
    out.append(Finding(
        f"`{nm}`: the object rotates by {fmt(s['rotation'], 'mrad', 3, 1e3)} in total "
        f"({fmt(rot_t, 'ms', 3, 1e3)} of rotational slip) and slips {fmt(abs(s['slip']), 'mm', 3, 1e3)} "
        f"{'down' if s['slip'] < 0 else 'up'} relative to the jaws"
        + (", then stays in stick." if s["held"] else "."),
        claim="with this minimum normal force the object rotates due to mass distribution uncertainty"
        if first_design else None))
    for e in epi[1:]:
        out.append(Finding(
            f"`{nm}`: the motion at {fmt(e['start'], 'ms', 4, 1e3)} makes the object slip a further "
            f"{fmt(abs(e['slip_change']), 'mm', 3, 1e3)} {'down' if e['slip_change'] < 0 else 'up'} and rotate "
            f"{fmt(e['rotation_change'], 'mrad', 3, 1e3)} (N peaks at {fmt(e['peak_N'], 'N', 4)}); "
            + (f"it sticks again after {fmt(e['end'] - e['start'], 'ms', 3, 1e3)} (N = {fmt(e['N_after'], 'N', 4)})"
               + (f" and the law brings N back to {fmt(s['final_normal_force'], 'N', 6)}." if s["held"] else ".")
               if e["end"] is not None else "it does not stick again.")))
    return out
