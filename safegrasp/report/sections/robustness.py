"""Report section: critical CoM offsets by exact simulation, and the estimators' bias.

The analytic critical offset of the CoM-offset study (where the settled
force meets ``N_min(c)``) is set beside the one found by bisection on exact
simulations (:func:`safegrasp.critical_value`), for every design and
controller.  The friction estimators are then compared against the offset
when the first slip is rotational -- the case where ``max |F|/N`` is biased
low -- by starting the jaws at ``N_min(c = 0)``.
"""
from __future__ import annotations

import numpy as np

from .. import figures
from ...physics.contact import n_min
from ...studies.critical import critical_value
from ...studies.estimator_study import estimator_study
from ..variants import claim_design, variants
from ..blocks import Finding, Heading, Section, Table, Text, fmt, merge_data
from .offsets import section_offsets

__all__ = ["section_robustness", "section_com_offset"]

#: Width of the final bisection bracket (m).
TOL = 1e-6


def section_com_offset(ctx) -> Section:
    """Section: the CoM-offset study, with critical offsets by exact simulation and the estimators' bias."""
    a = section_offsets(ctx)
    b = section_robustness(ctx, analytic=a.data.get("critical", {}))
    data: dict = {}
    merge_data(data, a.data)
    merge_data(data, b.data)
    return Section("offsets", "CoM-offset study", a.blocks + [Heading("Critical offsets by exact simulation")]
                   + b.blocks, data=data, findings=a.findings + b.findings)


def section_robustness(ctx, analytic: dict | None = None) -> Section:
    """Section part: simulated critical offsets and the friction estimators' bias.

    ``analytic``: the ``critical`` data of the offset study (``<kind>.analytic_by_design``);
    default what earlier sections put in ``ctx.data``.
    """
    blocks = [Text(
        "Critical CoM offset by bisection on exact simulations of each design's own run (same duration, "
        f"motion and time step), to a bracket of {fmt(TOL * 1e6, 'um')}: the least `|c|` at which the run no "
        "longer ends held. Beside it the analytic value of the CoM-offset study. Near the critical offset a "
        "feedback grip creeps in rotational slip before it re-sticks, in a time that grows as the margin "
        "`N* - N_min(c)` vanishes, so a finite run stops holding slightly before the analytic offset; for a "
        "moving design the run also has to absorb the velocity step in the time left.")]
    ref = claim_design(ctx.designs) or ctx.designs[0]
    crit_data: dict = {}
    rows, findings = [], []
    analytic = ctx.data.get("critical", {}) if analytic is None else analytic
    for d in ctx.designs:
        for kind, dv, _ in variants(d):
            ctx.status(f"critical offset: {d.name}, {kind}")
            cr = critical_value(dv, "object.com_offset", lo=0.0, tol=TOL)
            s = cr.summary()
            an = analytic.get(kind, {}).get("analytic_by_design", {}).get(d.name)
            rows.append([d.name, figures.CONTROLLER_LABEL[kind], fmt(s["critical"], "mm", 5, 1e3), fmt(an, "mm", 5, 1e3),
                         "-" if (an is None or s["critical"] is None) else fmt((s["critical"] / an - 1) * 100, "%", 3),
                         s["status"], str(s["simulations"])])
            e = crit_data.setdefault(kind, {})
            e.setdefault("simulated_by_design", {})[d.name] = {k: s[k] for k in ("critical", "bracket",
                                                                              "simulations", "status")}
            if d is ref:
                e["simulated"] = s["critical"]
                e["bracket"] = s["bracket"]
                e["simulations"] = s["simulations"]
                e["simulated_method"] = ("bisection on exact simulations of the design's run (safegrasp.critical_value),"
                                         f" bracket {TOL:g} m")
                if s["critical"] is not None and an:
                    findings.append(Finding(
                        f"`{d.name}`, {figures.CONTROLLER_LABEL[kind]}: exact simulation puts the critical CoM offset at "
                        f"{fmt(s['critical'] * 1e3, 'mm', 4)} (bracket {fmt(s['bracket'][0] * 1e3, '', 5)} to "
                        f"{fmt(s['bracket'][1] * 1e3, 'mm', 5)}), {fmt(abs(s['critical'] / an - 1) * 100, '%', 2)} "
                        f"{'below' if s['critical'] < an else 'above'} the analytic {fmt(an * 1e3, 'mm', 4)}."))
                elif s["critical"] is None and s["status"] == "holds_over_range":
                    findings.append(Finding(
                        f"`{d.name}`, {figures.CONTROLLER_LABEL[kind]}: exact simulation holds at every offset up to "
                        f"{fmt(cr.hi * 1e3, 'mm', 4)} (0.999 b/2)."))
    blocks.append(Table(["design", "controller", "simulated", "analytic", "simulated/analytic - 1", "status",
                         "simulations"], rows, caption="Critical CoM offset (|c|)"))

    # estimator bias: the first slip rotational
    blocks.append(Heading("Friction estimators against the CoM offset"))
    d0 = ref
    N0 = float(n_min(0.0, 0.0, d0.object.mass, d0.contact.friction, d0.contact.width, d0.sim.gravity))
    n = 9 if ctx.quick else 25
    span = min(0.05, 0.45 * d0.contact.width)
    offsets = np.linspace(0.0, span, n)
    dd = d0.replace({"actuator.initial_normal_force": N0}) if d0.controller.kind != "constant" else None
    est_data = {}
    if dd is not None:
        ctx.status("estimator study")
        st = estimator_study(dd, offsets)
        sm = st.summary()
        est_data = {"design": d0.name, "initial_normal_force": N0, **sm}
        ir = [i for i, m in enumerate(sm["modes"]) if m == "rotational_slip"][0]
        bias = {e: st.bias[j] for j, e in enumerate(st.estimators)}
        share = {e: st.mode_share[j, :, ir] for j, e in enumerate(st.estimators)}
        blocks.append(Text(
            f"`{d0.name}` with the jaws starting at `N(0) = N_min(c = 0)` = {fmt(N0, 'N')}: for `c != 0` this is "
            "below `N_min(c)`, so the object first slides rotationally, where `|F| < mu*N`. The running maximum "
            "of `|F|/N` then underestimates `mu`, which makes the paper law ask for more force (safe, but not "
            "minimal); the limit-surface estimate `(2|M_o| + sqrt(4*M_o^2 + b^2*F^2))/(b*N)` is exact in any "
            "slip mode. Right: the share of the run in rotational slip; where it is 100 % the design's law does "
            "not hold the object at that offset and it keeps sliding rotationally to the end."))
        fig = figures.estimator_bias(f"{d0.name}, N(0) = N_min(c = 0)", offsets, bias, share, st.estimators)
        blocks.append(ctx.figure(fig, "estimator_bias", "Final friction estimate minus mu, and the share of "
                                                         "the run in rotational slip, against the CoM offset."))
        worst = {e: float(np.min(bias[e])) for e in st.estimators}
        blocks.append(Table(["estimator", "largest underestimate of mu", "at c"],
                            [[e, fmt(-worst[e], "", 3), fmt(offsets[int(np.argmin(bias[e]))], "mm", 3, 1e3)]
                             for e in st.estimators], caption="Estimator bias over the offsets shown"))
        if "max_ratio" in worst and "limit_surface" in worst:
            j = int(np.argmin(bias["max_ratio"]))
            findings.append(Finding(
                f"when the first slip is rotational, the force-only estimate `max |F|/N` underestimates mu by up to "
                f"{fmt(-worst['max_ratio'], '', 3)} ({fmt(-worst['max_ratio'] / d0.contact.friction * 100, '%', 3)}"
                f" of mu, at c = {fmt(offsets[j] * 1e3, 'mm', 3)}); the limit-surface estimate is off by at most "
                f"{fmt(max(abs(worst['limit_surface']), float(np.max(np.abs(bias['limit_surface'])))), '', 2)}.",
                claim="investigate effect of mass centre uncertainty in estimation of friction coefficient"))
    return Section("robustness", "Critical offsets and estimator bias", blocks,
                   data={"critical": crit_data, "estimator_study": est_data}, findings=findings)
