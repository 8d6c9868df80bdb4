"""Report section 1: the designs as tables with units, with the sign and equation notes."""
from __future__ import annotations

from ...bounds.static import static_bounds
from ...design.design import Design
from ...design.motion import final_acceleration
from ...design.schema import SCHEMA, format_value
from ...physics.closed_form import stick_pole
from ...physics.controllers import PAPER_GAINS
from ..blocks import Finding, Note, Section, Table, Text, fmt, pct
from ..variants import need, ramp_closed_form, settled

__all__ = ["section_designs"]


_ALWAYS = ("object", "contact", "motion", "controller", "estimator", "uncertainty", "sim")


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
