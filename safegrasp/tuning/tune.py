"""Robust tuning of the force-controller gains ``(k_N, k_mu, v)``, validated in the exact simulator.

Problem
-------
For the scenarios ``s`` of ``[uncertainty]`` (corners and centre of the
box, plus seeded random draws; :func:`safegrasp.tuning.validation.scenario_set`)

    minimise    (1/S) sum_s  mean_t N_s(t) / LB_s
    subject to  the run of scenario s ends in stick:   N_req(F, M_o)/N <= 1/(1 + hold_margin) at the end,
                |slip_s(T)| <= slip_tol,  |rotation_s(T)| <= rot_tol,
                the sampled stick loop at controller.rate has modulus margin >= stability_margin,
                (k_N, k_mu, v) within the [tuning] ranges,

with ``LB_s`` the scenario's trajectory lower bound (no-slip, impulses
excluded; see :mod:`safegrasp.tuning.validation`).  The stability
constraint is exact and a simple bound: the stick loop depends on ``k*k_N``
only and its modulus margin falls with the loop gain, so it reads
``k_N <= max_k_N`` (:func:`safegrasp.linear.force_loop.max_k_N` at the stiffest
scenario's ``k``).

Method
------
The closed loop of every scenario is the smooth CasADi model of
:mod:`safegrasp.tuning.smooth_model` (smoothed exact friction step, the
simulator's controller, jaws and filter at ``dt``, friction steps of about
0.1 ms), integrated on its fixed grid with ``mapaccum``; derivatives by
forward algorithmic differentiation.  IPOPT (limited-memory Hessian) solves
the problem in the variables ``(log k_N, k_mu, log v)`` lifted with the
per-scenario outputs (so each iteration needs one Jacobian of the
simulations, not two).  The smoothing ``eps`` of the friction surrogate is
driven down by continuation, ``1e-2 -> 1e-3 -> 1e-4``, each stage
warm-started (point and multipliers) from the last; a stage that ends worse
than it started (the model has kinks at small ``eps``) keeps its start.
Several starts -- the paper's gains (:data:`safegrasp.physics.controllers.PAPER_GAINS`,
clipped to the ranges), a settled-force heuristic and a fast-closing point
-- are solved on the smoothest model; the best feasible one is continued.
No gradient-free search is used.  The model's slip and rotation tolerances
start 2 % inside the design's and its end-of-run stick condition asks for
``N >= 1.005*N_req``, margins for the model's own discretisation error.

Validation, always
------------------
The tuned gains and the paper's gains are simulated exactly on every tuning
scenario and on at least 200 seeded random scenarios.  If the tuned gains
break a constraint there, the model's tolerance of each broken constraint is
tightened (slip, rotation by 0.7; the stick margin doubled), the (up to 4)
worst violating random scenarios are added to the tuning set, and the last
stage is solved again from the last solution -- at most ``max_rounds``
times; every round is recorded (``rounds``: why, what was added, the new
tolerances, the new validation).  The status says whether the final gains
pass (``"solved"``, ``"solved_after_tightening"``) or not
(``"validation_failed"``, ``"infeasible"``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..linear.force_loop import max_k_N, rate_stability
from ..util.io import finite_or_none
from .smooth_model import ClosedLoopModel
from ..physics.controllers import PAPER_GAINS
from ..physics.closed_form import settled_force
from ..physics.contact import n_min
from ..design.design import Design
from ..errors import DesignError, SolverError
from ..util.progress import Progress
from .scenarios import lower_bounds, scenario_set, validation_scenarios as draw_validation_scenarios
from . import validation
from .validation import Validation, merge

__all__ = ["tune", "TuningResult", "EPS_SCHEDULE", "expected_steps"]

#: Continuation of the friction-surrogate smoothing.
EPS_SCHEDULE = (1e-2, 1e-3, 1e-4)
_GAINS = ("k_N", "k_mu", "v")
_HOLD_MARGIN = 0.005     # the model must end with N >= (1 + margin)*N_req
_MODEL_MARGIN = 0.02     # the model's slip/rotation tolerances start 2 % inside the design's
_FEAS_TOL = 1e-4         # largest relative constraint violation counted as feasible
_IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
          "ipopt.hessian_approximation": "limited-memory", "ipopt.tol": 1e-5,
          "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 4, "ipopt.acceptable_obj_change_tol": 1e-6,
          "ipopt.mu_strategy": "adaptive"}
_WARM = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
         "ipopt.warm_start_mult_bound_push": 1e-6, "ipopt.mu_init": 1e-4}


def _to_z(g):
    return np.array([math.log(g["k_N"]), g["k_mu"], math.log(g["v"])])


def _to_gains(z):
    return {"k_N": float(math.exp(z[0])), "k_mu": float(z[1]), "v": float(math.exp(z[2]))}


class _Problem:
    """The lifted NLP over one scenario set; eps and the tolerances are parameters."""

    def __init__(self, model: ClosedLoopModel, scenarios: list[dict], bounds: np.ndarray, max_iter: int,
                 refine_iter: int, threads: int = 1):
        self.model = model
        self.S = S = len(scenarios)
        self.Z = model.scenario_matrix(scenarios)
        self.bounds = bounds
        z = ca.MX.sym("z", 3)
        Y = ca.MX.sym("y", 4, S)
        p = ca.MX.sym("p", 3)     # eps, slip_tol, rot_tol
        gains = ca.vertcat(ca.exp(z[0]), z[1], ca.exp(z[2]))
        F = model.function.map(S, "thread", threads) if S > 1 and threads > 1 else model.function.map(S)
        out = F(gains, ca.DM(self.Z), p[0])
        sim = ca.vertcat(out[0, :] / ca.DM(bounds).T, out[1, :] / p[1], out[2, :] / p[2], out[3, :])
        g = ca.vec(Y - sim)
        f = ca.sum2(Y[0, :]) / S
        x = ca.vertcat(z, ca.vec(Y))
        prob = {"x": x, "f": f, "g": g, "p": p}
        self.cold = ca.nlpsol("tune", "ipopt", prob, {**_IPOPT, "ipopt.max_iter": int(max_iter)})
        self.warm = ca.nlpsol("tune_warm", "ipopt", prob, {**_IPOPT, **_WARM, "ipopt.max_iter": int(refine_iter)})
        self.outputs = ca.Function("outputs", [z, p], [out])

    def evaluate(self, z, eps, slip_tol, rot_tol):
        return np.asarray(self.outputs(z, [eps, slip_tol, rot_tol]))

    def solve(self, z0, eps, zlo, zhi, slip_tol, rot_tol, hold_ub, lam=None):
        """One IPOPT solve from ``z0`` (warm-started with the multipliers ``lam`` if given).

        Returns ``(z, status, iterations, lam)``.
        """
        out = self.evaluate(z0, eps, slip_tol, rot_tol)
        y0 = np.vstack([out[0] / self.bounds, out[1] / slip_tol, out[2] / rot_tol, out[3]])
        S = self.S
        ylo = np.tile(np.array([[0.0], [-1.0], [-1.0], [-np.inf]]), (1, S))
        yhi = np.tile(np.array([[np.inf], [1.0], [1.0], [hold_ub]]), (1, S))
        args = dict(x0=np.concatenate([z0, y0.ravel(order="F")]), lbx=np.concatenate([zlo, ylo.ravel(order="F")]),
                    ubx=np.concatenate([zhi, yhi.ravel(order="F")]), lbg=0.0, ubg=0.0,
                    p=[eps, slip_tol, rot_tol])
        solver = self.cold
        if lam is not None:
            solver = self.warm
            args.update(lam_x0=lam[0], lam_g0=lam[1])
        r = solver(**args)
        st = solver.stats()
        zs = np.clip(np.asarray(r["x"]).ravel()[:3], zlo, zhi)
        lam = (np.asarray(r["lam_x"]).ravel(), np.asarray(r["lam_g"]).ravel())
        return zs, st.get("return_status", "unknown"), int(st.get("iter_count", 0)), lam


def _violation(out, bounds, slip_tol, rot_tol, hold_ub):
    """Largest relative constraint violation of model outputs (0: feasible)."""
    v = [np.abs(out[1]) / slip_tol - 1.0, np.abs(out[2]) / rot_tol - 1.0, (out[3] - hold_ub) / hold_ub]
    return float(max(0.0, max(float(np.max(a)) for a in v)))


@dataclass
class TuningResult:
    """Tuned gains and how they were found and validated.

    Attributes
    ----------
    gains : dict
        ``{"k_N", "k_mu", "v"}`` (m/(N s), -, m/s).
    design : Design
        The input design with the tuned ``[controller]`` (and the tuning's
        controller kind and rate).
    objective_ratio : float
        The objective at the tuned gains in the exact simulator: mean over
        the tuning scenarios of ``mean N / LB``.
    model_objective_ratio : float
        The same from the smooth model at the last ``eps``.
    validation, paper_validation : Validation
        Exact validation of the tuned and the paper's gains (tuning
        scenarios + random scenarios).
    status : str
        ``"solved"``, ``"solved_after_tightening"``, ``"validation_failed"``
        (the tuned gains still break a constraint in the exact simulator
        after ``max_rounds``) or ``"infeasible"`` (no start reached a point
        the model finds feasible).
    """
    gains: dict
    design: Design
    controller: str
    rate: float
    objective_ratio: float
    model_objective_ratio: float
    validation: Validation
    paper_validation: Validation
    validation_tuning: Validation
    validation_random: Validation
    paper_gains: dict
    n_tuning_scenarios: int
    n_random: int
    seed: int
    starts: list
    rounds: list
    stability: dict
    k_N_limit: float
    solve_time: float
    status: str
    grid: dict
    notes: list = field(default_factory=list)

    def summary(self) -> dict:
        return {
            "gains": dict(self.gains), "controller": self.controller, "rate": float(self.rate),
            "objective_ratio": float(self.objective_ratio),
            "model_objective_ratio": float(self.model_objective_ratio),
            "validation": self.validation.summary(), "paper_validation": self.paper_validation.summary(),
            "validation_detail": {"tuning_scenarios": self.validation_tuning.summary(),
                                  "random_scenarios": self.validation_random.summary()},
            "paper_gains": dict(self.paper_gains),
            "scenarios": {"tuning": int(self.n_tuning_scenarios), "random_tuning": int(self.n_random),
                          "added_in_rounds": int(sum(len(r["added_scenarios"]) for r in self.rounds)),
                          "validation": int(self.validation.scenarios), "seed": int(self.seed)},
            "objective": "mean over scenarios of (time-mean normal force per jaw) / (trajectory lower bound: "
                         "no-slip, nominal object of the scenario, impulses excluded)",
            "constraints": {"slip_tol": float(self.validation.slip_tol), "rot_tol": float(self.validation.rot_tol),
                            "stability_margin": float(self.design.tuning.stability_margin),
                            "k_N_max_for_margin": finite_or_none(self.k_N_limit)},
            "stability": self.stability, "starts": self.starts, "rounds": self.rounds,
            "solve_time": float(self.solve_time), "status": self.status, "grid": self.grid, "notes": self.notes,
        }


def _heuristic_starts(design: Design, scen: list[dict], lo, hi):
    """Starts besides the paper's: the settled-force heuristic and a fast-closing point."""
    b, g = design.contact.width, design.sim.gravity
    nom = design.scalar_nominal
    kind = design.controller.kind
    worst = 0.0
    need = []
    for sc in scen:
        v = dict(nom)
        v.update(sc)
        m, c, mu = v["object.mass"], v["object.com_offset"], v["contact.friction"]
        Nm = n_min(0.0, c, m, mu, b, g)
        dem = settled_force(kind, 1.0, lo[1], 0.0, m, mu, b, c, 0.0, g)   # k_mu*demand with v = 0
        need.append(1.05 * Nm - dem)
        worst = max(worst, Nm)
    gap = max(max(need), 0.01 * worst)       # v/k_N that holds every scenario with 5 % to spare
    v1 = math.sqrt(lo[2] * hi[2]) if hi[2] > lo[2] else lo[2]
    v2 = 0.8 * hi[2] + 0.2 * lo[2]
    out = []
    for v_, kmu in ((v1, lo[1]), (v2, min(hi[1], lo[1] + 0.05 * (hi[1] - lo[1]) + 0.02))):
        kN = min(max(v_ / gap, lo[0]), hi[0])
        out.append({"k_N": kN, "k_mu": kmu, "v": v_})
    return out


def expected_steps(n_starts: int, eps_schedule=EPS_SCHEDULE) -> int:
    """Progress units of :func:`tune` without tightening rounds (each round adds one)."""
    return n_starts + len(eps_schedule) - 1 + 2


def tune(design: Design, controller: str | None = None, scenarios: int = 0, seed: int = 0,
         rate: float | None = None, validation_scenarios: int = 200, eps_schedule=EPS_SCHEDULE,
         step: float = 1e-4, max_iter: int = 40, refine_iter: int = 25, max_rounds: int = 3, n_starts: int = 3,
         threads: int = 1, progress: Progress | None = None) -> TuningResult:
    """Tune ``(k_N, k_mu, v)`` robustly over the uncertainty set (see the module docstring).

    Parameters
    ----------
    design : Design
    controller : {"force", "limit_surface"}, optional
        Law to tune (default ``controller.kind``).
    scenarios : int
        Seeded random scenarios added to the corners and centre.
    seed : int
    rate : float, optional
        Controller rate to tune for (Hz, 0: every step); default ``controller.rate``.
    validation_scenarios : int
        Random validation scenarios (at least 200 are used).
    eps_schedule : sequence of float
        Continuation of the smoothing; the last value is the final model.
    step : float
        Friction step of the model (s).
    max_iter, refine_iter : int
        IPOPT iterations of the first stage of every start, and of each later
        (warm-started) stage.
    max_rounds : int
        Tighten-and-resolve rounds after a failed validation.
    n_starts : int
        Number of starts (the paper's gains first).
    threads : int
        Threads over which CasADi spreads the scenarios' simulations (1: serial;
        on a busy 2-core machine threads were slower).
    progress : Progress, optional

    Raises
    ------
    DesignError
        A controller that cannot be tuned, a rate the grid does not allow,
        empty or inverted ranges.
    """
    t0 = time.perf_counter()
    kind = controller or design.controller.kind
    if kind not in ("force", "limit_surface"):
        raise DesignError(f'controller = "{kind}": tuning needs a feedback law, "force" or "limit_surface"')
    over = {"controller.kind": kind}
    if rate is not None:
        over["controller.rate"] = float(rate)
    for k in _GAINS:   # a "constant" design has no gains yet: start from the paper's
        if design.get(f"controller.{k}") is None:
            over[f"controller.{k}"] = PAPER_GAINS[k]
    d = design.replace(over)
    tn = d.tuning
    lo = np.array([tn.k_N[0], tn.k_mu[0], tn.v[0]])
    hi = np.array([tn.k_N[1], tn.k_mu[1], tn.v[1]])
    vmax = d.actuator.max_speed
    if vmax is not None:
        hi[2] = min(hi[2], vmax)
        if hi[2] < lo[2]:
            raise DesignError(f"tuning.v = {list(tn.v)}: the range lies above actuator.max_speed = {vmax:g} m/s")
    n_val = max(int(validation_scenarios), 200)
    scen = scenario_set(d, scenarios, seed)
    val_scen = draw_validation_scenarios(d, n_val, seed)
    if not d.uncertainty.ranges():
        val_scen = val_scen[:1]
    # stability: k_N <= K/k for every stiffness of the set
    k_max = max([sc.get("contact.stiffness", d.contact.stiffness) for sc in scen + val_scen])
    kN_lim = max_k_N(d, tn.stability_margin, stiffness=k_max)
    hi[0] = min(hi[0], kN_lim)
    if hi[0] < lo[0]:
        raise SolverError(f"infeasible: the stability margin {tn.stability_margin:g} at controller.rate = "
                          f"{d.controller.rate:g} Hz needs k_N <= {kN_lim:.4g} m/(N s), below tuning.k_N = "
                          f"{list(tn.k_N)}", status="infeasible")
    zlo, zhi = np.array([math.log(lo[0]), lo[1], math.log(lo[2])]), np.array([math.log(hi[0]), hi[1],
                                                                             math.log(hi[2])])
    model = ClosedLoopModel(d, step=step)
    lb_all, notes = lower_bounds(d, scen + val_scen)
    lb_t, lb_v = lb_all[:len(scen)], lb_all[len(scen):]
    starts = [dict(PAPER_GAINS)] + _heuristic_starts(d, scen, lo, hi)
    starts = starts[:max(1, n_starts)]
    # the model's tolerances start a little inside the design's: the model's slip and rotation differ
    # from the exact simulator's by O(h) (a few tenths of a per cent on the paper's case)
    slip_tol, rot_tol, hold_m = (1.0 - _MODEL_MARGIN) * tn.slip_tol, (1.0 - _MODEL_MARGIN) * tn.rot_tol, _HOLD_MARGIN
    eps_schedule = tuple(eps_schedule)
    prog = progress or Progress(None, "tune", enabled=False)
    if prog.total is None:
        prog.total = expected_steps(len(starts), eps_schedule)
    prob = _Problem(model, scen, lb_t, max_iter, refine_iter, threads)
    scen0, lb_t0 = list(scen), lb_t.copy()

    def score(z, eps):
        out = prob.evaluate(z, eps, slip_tol, rot_tol)
        return float(np.mean(out[0] / prob.bounds)), _violation(out, prob.bounds, slip_tol, rot_tol,
                                                                1.0 / (1.0 + hold_m))

    def better(a, b):   # (objective, violation) pairs: feasible first, then the lower objective/violation
        return (a[1] > _FEAS_TOL, a[0] if a[1] <= _FEAS_TOL else a[1]) < \
            (b[1] > _FEAS_TOL, b[0] if b[1] <= _FEAS_TOL else b[1])

    def stage(z, eps, lam, tag, rec):
        before = score(z, eps) if rec["stages"] else None
        zn, status, it, lamn = prob.solve(z, eps, zlo, zhi, slip_tol, rot_tol, 1.0 / (1.0 + hold_m), lam)
        after = score(zn, eps)
        kept = before is not None and not better(after, before)
        if kept:    # a refinement that ends worse than its start (kinks at small eps) is not taken
            after, lamn = before, lam
        else:
            z = zn
        J, viol = after
        rec["stages"].append({"eps": eps, "status": status, "iterations": it, "objective": J, "violation": viol,
                              "gains": _to_gains(z), "kept_previous": kept})
        rec.update(status=status, objective=J, violation=viol, gains=_to_gains(z))
        prog.update(1, note=f"{tag} eps={eps:.0e} J={J:.4f} violation={viol:.2g}")
        return z, lamn

    def rank(rec):
        return (rec["violation"] > _FEAS_TOL, rec["objective"] if rec["violation"] <= _FEAS_TOL else rec["violation"])

    # multi-start on the smoothest model, then continuation of the best start down to the last eps
    records, states = [], []
    for i, g0 in enumerate(starts):
        g0 = {k: float(np.clip(g0[k], lo[j], hi[j])) for j, k in enumerate(_GAINS)}
        rec = {"start": i + 1, "initial": g0, "stages": []}
        z, lam = stage(_to_z(g0), eps_schedule[0], None, f"start {i + 1}/{len(starts)}", rec)
        records.append(rec)
        states.append((z, lam))
    ib = min(range(len(records)), key=lambda i: rank(records[i]))
    z, lam = states[ib]
    for eps in eps_schedule[1:]:
        z, lam = stage(z, eps, lam, f"start {ib + 1} (best)", records[ib])
    for i, rec in enumerate(records):
        rec["chosen"] = i == ib
        if i != ib:
            rec["note"] = f"stopped after eps = {eps_schedule[0]:g}: start {ib + 1} was better there"
    feasible = records[ib]["violation"] <= _FEAS_TOL

    def validate_all(gains):
        # always the original tuning scenarios and the random set, so that every round and the paper's
        # gains are scored on the same scenarios (scenarios moved into the model stay in the random set)
        a = validation.validate(d, gains, scen0, lb_t0, tn.slip_tol, tn.rot_tol)
        b = validation.validate(d, gains, val_scen, lb_v, tn.slip_tol, tn.rot_tol)
        return a, b, merge(a, b)

    paper_g = dict(PAPER_GAINS)
    if vmax is not None and paper_g["v"] > vmax:
        paper_g["v"] = float(vmax)
        notes.append(f"the paper's v = {PAPER_GAINS['v']:g} m/s exceeds actuator.max_speed = {vmax:g} m/s: "
                     "the paper's gains are validated with v = actuator.max_speed")
    paper_val = validate_all(paper_g)[2]
    prog.update(1, note="validated the paper's gains")
    va, vb, vall = validate_all(_to_gains(z))
    prog.update(1, note=f"validated: {vall.violations} of {vall.scenarios} break a constraint")
    rounds = []
    while not vall.ok and feasible and len(rounds) < max_rounds:
        # tighten the model's constraints where the exact simulator broke them, add the worst scenarios
        bad_s = np.abs(np.concatenate([va.slip, vb.slip])) > tn.slip_tol
        bad_r = np.abs(np.concatenate([va.rotation, vb.rotation])) > tn.rot_tol
        bad_h = ~np.concatenate([va.held, vb.held])
        if bad_s.any():
            slip_tol *= 0.7
        if bad_r.any():
            rot_tol *= 0.7
        if bad_h.any():
            hold_m *= 2.0
        trigger = {"violations": int(vall.violations), "held_fraction": float(vall.held_fraction),
                   "worst_slip": float(vall.worst_slip), "worst_rotation": float(vall.worst_rotation),
                   "broken": [n for n, b in (("slip", bad_s), ("rotation", bad_r), ("stick", bad_h)) if b.any()]}
        viol_b = vb.violation()
        add = [val_scen[j] for j in np.argsort(-viol_b)[:4] if viol_b[j] > 0]
        if add:
            scen = scen + add
            lb_t = np.concatenate([lb_t, lower_bounds(d, add)[0]])
            prob = _Problem(model, scen, lb_t, max_iter, refine_iter, threads)
            lam = None
        prog.total = (prog.total or 0) + 1
        rec = {"start": f"round {len(rounds) + 1}", "stages": []}
        z, lam = stage(z, eps_schedule[-1], lam, f"round {len(rounds) + 1}", rec)
        feasible = rec["violation"] <= _FEAS_TOL
        va, vb, vall = validate_all(_to_gains(z))
        prog.update(1, note=f"round {len(rounds) + 1}: {vall.violations} of {vall.scenarios} break a constraint")
        rounds.append({"round": len(rounds) + 1, "because": trigger, "added_scenarios": add,
                       "model_slip_tol": slip_tol,
                       "model_rot_tol": rot_tol, "hold_margin": hold_m, "solve": rec,
                       "validation": vall.summary()})
    gains = _to_gains(z)
    if vall.ok:     # the exact simulator's verdict is what counts
        status = "solved_after_tightening" if rounds else "solved"
        if not feasible:
            notes.append(f"the model's constraints are violated by {records[ib]['violation']:.2g} (relative) at "
                         "the tuned gains, but every exact validation scenario meets them")
    else:
        status = "infeasible" if not feasible else "validation_failed"
    out = prob.evaluate(z, eps_schedule[-1], slip_tol, rot_tol)
    tuned = d.replace({f"controller.{k}": gains[k] for k in _GAINS})
    margin = tn.stability_margin
    stab = {"paper": rate_stability(d.replace({f"controller.{k}": paper_g[k] for k in _GAINS}), margin=margin),
            "tuned": rate_stability(tuned, margin=margin)}
    g = model.grid
    return TuningResult(
        gains=gains, design=tuned, controller=kind, rate=float(d.controller.rate),
        objective_ratio=float(va.mean_ratio), model_objective_ratio=float(np.mean(out[0] / prob.bounds)),
        validation=vall, paper_validation=paper_val, validation_tuning=va, validation_random=vb,
        paper_gains=paper_g, n_tuning_scenarios=len(scen), n_random=scenarios, seed=seed,
        starts=records, rounds=rounds, stability=stab, k_N_limit=kN_lim, solve_time=time.perf_counter() - t0,
        status=status, notes=notes,
        grid={"friction_step": g.h, "substeps": g.r, "friction_steps": g.n, "eps": list(eps_schedule),
              "jit": model.jit})
