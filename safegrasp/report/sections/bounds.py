"""Report section: lower bounds against controllers.

For each design: the no-slip trajectory lower bound (cvxpy + Clarabel on the
exact limit set, the design's nominal object; an ideal velocity step is
excluded, since no finite force holds through it), for a moving design also
the least force that keeps slip and rotation within the ``[tuning]``
tolerances (complementarity on K taxels, replayed in the exact simulator),
and then every controller's mean and peak normal force as a ratio to the
no-slip bound, with its slip and rotation.
"""
from __future__ import annotations

from .. import figures
from ...errors import SolverError
from ...bounds.slip_allowed import optimize_grasp
from ..variants import variants
from .tuning import tuned_variant
from ..blocks import Finding, Heading, Note, Section, Table, Text, fmt
from ...bounds.no_slip import no_slip_bound

__all__ = ["section_bounds", "controller_variants", "lower_bound"]



def lower_bound(ctx, d):
    """The design's no-slip trajectory bound (nominal object; impulses excluded), memoised per report."""
    imp = "exclude" if d.motion.kind == "velocity_step" else "error"
    return ctx.memo(f"no_slip:{d.name}", lambda: no_slip_bound(d, solver="cvxpy", robust=False, impulses=imp))


def controller_variants(ctx, d):
    """``(kind, design, overrides)``: the three built-in laws and the tuned law (section 6's tuning)."""
    out = list(variants(d))
    tv = tuned_variant(ctx, d)
    if tv is not None:
        out.append(("tuned", *tv))
    return out


def _slip_allowed(ctx, d):
    """Least mean force with |slip| <= slip_tol, |rotation| <= rot_tol (moving designs only)."""
    if d.motion.kind == "stationary":
        return None
    dt = 2e-3 if ctx.quick else 1e-3
    K = 4 if ctx.quick else 10
    # the optimum has no controller: drop the rate so the coarser grid stays a valid design
    dd = d.replace({"sim.dt": max(dt, d.sim.dt), "controller.rate": 0.0})
    def run():
        try:
            return optimize_grasp(dd, d.tuning.slip_tol, d.tuning.rot_tol, taxels=K)
        except SolverError as e:   # a result too: the section says why (status), once
            return e
    return ctx.memo(f"optimize:{d.name}", run)


def section_bounds(ctx) -> Section:
    """Section: lower bounds against controllers."""
    blocks = [Text(
        "The no-slip lower bound is the least normal force `N(t)` with which no controller lets the object "
        "slip: at every step the stick wrench `(m*(g + a)/2, c*F)` must lie in the exact limit set of `N`, "
        "solved as a second-order-cone program (cvxpy + Clarabel) for the design's own object, with the "
        "actuator's rate limit if it has one. An ideal velocity step is an impulse that no finite force holds: "
        "it is excluded from the requirement, so for a moving design this bound holds the object before and "
        "after the step. For a moving design the least force that keeps `|slip|` and `|rotation|` within the "
        "`[tuning]` tolerances is computed too (full grasp dynamics, Coulomb friction on K taxels as "
        "complementarity constraints driven to the exact limit, IPOPT), and replayed in the exact simulator. "
        "Each controller's mean and peak force are given as ratios to the no-slip bound's mean.")]
    data, findings = {}, []
    # every bound first: they overlap the tuning running in the background, which the rows below need
    for d in ctx.designs:
        ctx.status(f"bounds: {d.name}")
        lower_bound(ctx, d)
        _slip_allowed(ctx, d)
    for d in ctx.designs:
        blocks.append(Heading(d.name))
        lb = lower_bound(ctx, d)
        sa = _slip_allowed(ctx, d)
        entry = {"trajectory": lb.summary()}
        bound_rows = [["no-slip bound (cvxpy)", fmt(lb.mean_normal_force, "N"), fmt(lb.peak_normal_force, "N"),
                       lb.status, fmt(lb.solve_time, "s", 3)]]
        if isinstance(sa, SolverError):
            entry["slip_allowed"] = {"status": sa.status, "message": str(sa)}
            blocks.append(Note(f"The slip-allowed optimum failed: {sa} (status `{sa.status}`)."))
        elif sa is not None:
            entry["slip_allowed"] = sa.summary()
            bound_rows.append([f"least force with |slip| <= {fmt(d.tuning.slip_tol * 1e3, 'mm', 3)}, |rotation| "
                               f"<= {fmt(d.tuning.rot_tol, 'rad', 3)} ({sa.summary()['taxels']} taxels)",
                               fmt(sa.mean_normal_force, "N"), fmt(sa.peak_normal_force, "N"), sa.status,
                               fmt(sa.solve_time, "s", 3)])
        blocks.append(Table(["bound", "mean N", "peak N", "status", "solve time"], bound_rows,
                            caption=f"Lower bounds for `{d.name}` (one jaw)"))
        LB = lb.mean_normal_force
        curves, rows = [], []
        for kind, dv, ov in controller_variants(ctx, d):
            r = ctx.simulate(dv)
            s = r.summary()
            if kind == "tuned":   # the built-in laws' runs are recorded by the reproduction/offset sections
                ctx.add_run(d.name, "tuned", s, ov)
            ratio_mean = s["mean_normal_force"] / LB
            ratio_peak = s["peak_normal_force"] / LB
            row = {"controller": kind, "mean_normal_force": s["mean_normal_force"],
                   "peak_normal_force": s["peak_normal_force"], "mean_ratio": ratio_mean, "peak_ratio": ratio_peak,
                   "held": s["held"], "slip": s["slip"], "rotation": s["rotation"],
                   "max_abs_slip": s["max_abs_slip"], "overrides": ov}
            rows.append(row)
            curves.append((kind, r.t, r.N))
        entry["controllers"] = rows
        data[d.name] = entry
        blocks.append(Table(
            ["controller", "mean N", "peak N", "mean / bound", "peak / bound", "held", "slip", "rotation"],
            [[figures.CONTROLLER_LABEL[x["controller"]], fmt(x["mean_normal_force"], "N"), fmt(x["peak_normal_force"], "N"),
              fmt(x["mean_ratio"], "", 4), fmt(x["peak_ratio"], "", 4), fmt(x["held"]),
              fmt(x["slip"], "mm", 3, 1e3), fmt(x["rotation"], "mrad", 3, 1e3)] for x in rows],
            caption=f"Controllers on `{d.name}` against its no-slip bound ({fmt(LB, 'N')} mean)"))
        sa_curve = None if (sa is None or isinstance(sa, SolverError)) else (sa.t, sa.N)
        fig = figures.bounds_vs_controllers(d.name, lb.t, lb.N, sa_curve, curves)
        blocks.append(ctx.figure(fig, f"bounds_{ctx.slug(d.name)}",
                                 f"`{d.name}`: normal force of each controller against the lower bounds."))
        findings += _findings(d, LB, rows, sa)
    return Section("bounds", "Lower bounds against controllers", blocks, data={"bounds_vs_controllers": data,
                   "bounds": {d: {"trajectory": v["trajectory"]} for d, v in data.items()}},
                   findings=findings)


section_bounds.deferred = True   # it waits for the background tuning (the tuned law's row)


def _findings(d, LB, rows, sa):
    out = []
    by = {r["controller"]: r for r in rows}
    held = [r for r in rows if r["held"]]
    if held:
        best = min(held, key=lambda r: r["mean_ratio"])
        out.append(Finding(
            f"`{d.name}`: the least mean force of the controllers that hold is the {figures.CONTROLLER_LABEL[best['controller']]}'s, "
            f"{fmt(best['mean_normal_force'], 'N', 4)}, {fmt((best['mean_ratio'] - 1) * 100, '%', 3)} above the "
            f"no-slip lower bound {fmt(LB, 'N', 5)}."))
    t = by.get("tuned")
    if t is not None and f"{t['peak_ratio']:.3g}" != f"{t['mean_ratio']:.3g}":
        out.append(Finding(
            f"`{d.name}`: the tuned law's mean force is {fmt(t['mean_ratio'], '', 4)} times the no-slip bound but "
            f"its peak is {fmt(t['peak_ratio'], '', 3)} times ({fmt(t['peak_normal_force'], 'N', 4)}): tuned for "
            "the mean force, its `k_mu > 1` makes the jaws close exponentially while the object slides; the tuner "
            "does not yet constrain the peak, which a delicate object needs."))
    f = by.get("force")
    if f is not None:
        out.append(Finding(
            f"`{d.name}`: the paper law's mean force is {fmt(f['mean_ratio'], '', 4)} times the no-slip bound and "
            f"its peak {fmt(f['peak_ratio'], '', 3)} times (the first-contact transient)"
            + ("" if f["held"] else "; it does not hold the object") + ".",
            claim="the controller can hold the object with minimum necessary normal force"
            if d.motion.kind == "stationary" else None))
    if sa is not None and not isinstance(sa, SolverError):
        rp = sa.summary()["replay"]
        out.append(Finding(
            f"`{d.name}`: allowing |slip| <= {fmt(d.tuning.slip_tol * 1e3, 'mm', 3)} through the velocity step, "
            f"the least mean force is {fmt(sa.mean_normal_force, 'N', 5)} (a {fmt(sa.peak_normal_force, 'N', 4)} "
            f"peak at the step); replayed exactly it slips {fmt(rp['slip'] * 1e3, 'mm', 3)} and turns "
            f"{fmt(rp['rotation'] * 1e3, 'mrad', 3)}."))
    return out
