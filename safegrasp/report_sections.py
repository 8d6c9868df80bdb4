"""Report sections: the designs, the paper reproduction, the limit set, the findings.

A section builder is a function ``build(ctx: ReportContext) -> Section``
(see :mod:`safegrasp.report`).  It computes through the API, puts every
number it shows into ``Section.data`` and formats tables from those same
numbers, so that ``data.json`` and the report cannot disagree.  The closed
forms it sets beside the simulations are in :mod:`safegrasp.report_analytic`.
"""
from __future__ import annotations

import math

import numpy as np

from . import figures
from .bounds import static_bounds
from .contact import MODES, TRANSLATIONAL_SLIP, limit_moment
from .controllers import PAPER_GAINS, stick_pole
from .design import Design
from .report_analytic import (claim_design, final_acceleration, need, ramp_closed_form, settled, slip_episodes,
                              variants, windows)
from .report_blocks import Bullets, Finding, Heading, Note, Section, Table, Text, fmt, pct
from .schema import SCHEMA, format_value

__all__ = ["section_designs", "section_reproduction", "section_limit_set", "section_findings",
           "tolerable_offsets"]

#: The design sections shown in the design table (others only if a design sets them).
_ALWAYS = ("object", "contact", "motion", "controller", "estimator", "uncertainty", "sim")

# --------------------------------------------------------------------------
# section 1: the designs
# --------------------------------------------------------------------------

def _derived(d: Design) -> dict:
    cn, ct = d.controller, d.contact
    out = {"final_acceleration": final_acceleration(d), "n_min": need(d), "settled_force": settled(d)}
    out["settled_margin"] = out["settled_force"] / out["n_min"] - 1
    if cn.kind != "constant":
        Ts = 1.0 / cn.rate if cn.rate > 0 else d.sim.dt
        out.update(stick_pole=stick_pole(ct.stiffness, cn.k_N), stick_time_constant=1 / (ct.stiffness * cn.k_N)
                   if cn.k_N > 0 else None, sample_period=Ts, k_kN_Ts=ct.stiffness * cn.k_N * Ts,
                   printed_sign_pole=stick_pole(ct.stiffness, -cn.k_N))
    rc = ramp_closed_form(d)
    out["ramp_stop_time"] = rc["t_s"] if rc else None
    return out


def section_designs(ctx) -> Section:
    """Section: the designs as tables with units, the sign and equation notes."""
    ds = ctx.designs
    names = [d.name for d in ds]
    keys = [k for sec, fields in SCHEMA.items() for k in (f"{sec}.{f}" for f in fields)
            if any(k in d.values for d in ds) and (k.split(".")[0] in _ALWAYS or any(k in d.given for d in ds))]
    rows = []
    for k in keys:
        sec, key = k.split(".")
        f = SCHEMA[sec][key]
        cells = []
        for d in ds:
            v = d.values.get(k)
            cells.append("-" if v is None else format_value(v) + ("" if k in d.given else " (default)"))
        rows.append([f"`{k}`"] + cells + [f.unit or "-", f.doc])
    derived = {d.name: _derived(d) for d in ds}
    bounds = {d.name: static_bounds(d).summary() for d in ds}
    drows = []
    spec = [("n_min", "N_min(c) at the final acceleration", "N", 1.0),
            ("settled_force", "settled force N* of the design's controller (mu_hat = mu)", "N", 1.0),
            ("settled_margin", "N*/N_min - 1", "%", None),
            ("stick_pole", "stick-mode pole -k*k_N", "1/s", 1.0),
            ("stick_time_constant", "time constant 1/(k*k_N)", "ms", 1e3),
            ("k_kN_Ts", "k*k_N*T_s (sampled loop stable if < 2)", "-", 1.0),
            ("printed_sign_pole", "pole with the paper's printed sign, +k*|k_N|", "1/s", 1.0),
            ("ramp_stop_time", "ramp-from-rest stop time m*g/(mu*k*v) (c = 0)", "ms", 1e3)]
    for key, label, unit, sc in spec:
        cells = []
        for d in ds:
            v = derived[d.name].get(key)
            cells.append(pct(v, 4) if sc is None else fmt(v, "" if unit == "-" else unit, 6, sc))
        drows.append([label] + cells)
    for key, label in [("n_min_static", "static bound N_min at rest"), ("n_min_robust_static",
                       "worst case of [uncertainty] at rest"), ("n_min_robust", "worst case at the peak acceleration")]:
        drows.append([label] + [fmt(bounds[n][key], "N", 6) for n in names])
    blocks = [
        Text("Every design key with its value and unit (SI). Keys not set in a file show their default."),
        Table(["key"] + names + ["unit", "meaning"], rows, caption="Design values"),
        Table(["quantity"] + names, drows, caption="Derived quantities (closed forms)"),
        Note("**Sign of k_N.** The paper prints `k_N = -0.75`. Its text says the second term of eq 16 opens the "
             "gripper when N is excessive, which needs `k_N > 0`; with the printed sign the stick-mode pole is "
             "`+k*|k_N|` (see the row above) and the grip runs away. The toolkit reads the gain as `k_N = +0.75`."),
        Note("**Eq 11.** The paper's eq 11, `I*theta'' = -2*mu*N*(r^2 + 2*r*c - b^2/4)`, drops the `/b` of eq 9 "
             "(`tau_f = -mu*N*(r^2 + 2*r*c - b^2/4)/b`); eq 9 is right and is what the toolkit uses."),
        Note("Conventions: `y` up, `N` is the normal force of ONE jaw, `F` and `M_o` the friction of one jaw on "
             "the object (`M_o` about the midpoint `o` of the contact line)."),
    ]
    for n in names:
        if bounds[n]["note"]:
            blocks.append(Note(f"`{n}`: {bounds[n]['note']}."))
    findings = []
    # the paper's printed gain, if a design uses the paper's k_N
    d0 = next((d for d in ds if d.controller.kind != "constant" and d.controller.k_N == PAPER_GAINS["k_N"]), None)
    if d0 is not None:
        dv = derived[d0.name]
        findings.append(Finding(
            f"with the printed gain `k_N = {-d0.controller.k_N:g}` the stick-mode pole is "
            f"{fmt(dv['printed_sign_pole'], '1/s')} (unstable); read as `k_N = {d0.controller.k_N:g}` it is "
            f"{fmt(dv['stick_pole'], '1/s')}, a {fmt(dv['stick_time_constant'], 'ms', 3, 1e3)} time constant.",
            claim=f"k_N = {-d0.controller.k_N:g}"))
    data = {"designs": {d.name: {"source": d.source, "values": d.values, "given": sorted(d.given)} for d in ds},
            "derived": derived, "bounds": bounds}
    return Section("designs", "Designs", blocks, [], data, findings)


# --------------------------------------------------------------------------
# section 2: paper reproduction
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# section 3: the limit set
# --------------------------------------------------------------------------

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


def section_limit_set(ctx) -> Section:
    """Section: the exact limit set with the path of the measured wrench of every run."""
    panels, zooms, rows, data, findings = [], [], [], {}, []
    for d in ctx.designs:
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
        zooms.append(((lo[0] - pad[0], min(hi[0] + pad[0], 1.02)), (lo[1] - pad[1], hi[1] + pad[1])))
        panels.append((d.name, paths))
        s = ctx.result(d).summary()
        c_ex, c_el = tolerable_offsets(s["final_normal_force"], s["final_friction"], d.contact.friction,
                                       d.contact.width)
        data[d.name] = {"settled_force": s["final_normal_force"], "tolerable_offset_exact": c_ex,
                        "tolerable_offset_ellipse": c_el, "ellipse_overstatement": c_el / c_ex if c_ex > 0 else None,
                        "max_excess_beyond_parabola": excess}
        rows.append([d.name, fmt(s["final_normal_force"], "N", 6), fmt(c_ex, "mm", 4, 1e3), fmt(c_el, "mm", 4, 1e3),
                     fmt(data[d.name]["ellipse_overstatement"], "", 3), fmt(excess, "", 2)])
    ctx.status("drawing the limit set")
    fig = figures.limit_set(panels, zooms)
    held = [d for d in ctx.designs if ctx.result(d).summary()["held"]]
    cd = claim_design(held)
    d0 = (cd or (held[0] if held else None))
    d0 = d0.name if d0 is not None else None
    if d0 is not None and data[d0]["ellipse_overstatement"]:
        findings.append(Finding(
            f"at the settled grip of `{d0}` ({fmt(data[d0]['settled_force'], 'N', 6)}) the exact limit set tolerates "
            f"|c| <= {fmt(data[d0]['tolerable_offset_exact'], 'mm', 4, 1e3)}; the soft-finger ellipse would claim "
            f"{fmt(data[d0]['tolerable_offset_ellipse'], 'mm', 4, 1e3)}, "
            f"{data[d0]['ellipse_overstatement']:.3g} times too much."))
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
    return Section("limit_set", "The limit set", blocks, [], {"limit_set": data}, findings)


# --------------------------------------------------------------------------
# findings (must be the last section: it lists the findings of all others)
# --------------------------------------------------------------------------

def section_findings(ctx) -> Section:
    """Section: the findings of every earlier section, paper claims beside the measurements."""
    claims = [f for f in ctx.findings if f.claim]
    rest = [f for f in ctx.findings if not f.claim]
    blocks = [Text("Short statements, each with its number, all computed by this run.")]
    if claims:
        blocks.append(Table(["the paper says", "the toolkit measured"], [[f'"{f.claim}"', f.text] for f in claims],
                            caption="The paper's claims"))
    if rest:
        blocks.append(Heading("Further findings"))
        blocks.append(Bullets([f.text for f in rest]))
    return Section("findings", "Findings", blocks, [], {}, [])
