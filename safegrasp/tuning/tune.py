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
Several starts -- the paper's gains (:data:`safegrasp.physics.controllers.PAPERGAINS`,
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
tolerances, the new validation).  The rounds are the project's one
solve-verify-tighten loop, :func:`safegrasp.util.refine.solve_verify_tighten`.
A returned result passes (status ``"solved"`` or
``"solved_after_tightening"``); otherwise :func:`tune` raises
:class:`~safegrasp.errors.SolverError` with status ``"validation_failed"``
(the tuned gains still break a constraint after ``max_rounds``) or
``"infeasible"`` (the model finds the tuned gains infeasible) and the
:class:`TuningResult` in ``.result``.

Phases
------
:func:`tune` runs, in order: :func:`safegrasp.tuning.scenarios.prepare`
(the design with the controller kind and rate, gain ranges, scenario sets,
lower bounds, the stability limit on ``k_N``, the starts); :meth:`_Tuner.multistart`;
:meth:`_Tuner.continuation` of the best start; the validation of the
paper's gains; the rounds (:meth:`_Tuner.solve`, :meth:`_Tuner.verify`,
:meth:`_Tuner.tighten` driven by ``solve_verify_tighten``); and
:func:`_assemble` of the :class:`TuningResult`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np

from .. import status as st
from ..linear.force_loop import rate_stability
from ..util.refine import Refinement, solve_verify_tighten
from .smooth_model import ClosedLoopModel
from ..design.design import Design
from ..errors import SolverError
from ..util.progress import Progress
from .scenarios import GAINS, TuningSetup, lower_bounds, prepare
from . import validation
from .validation import TuningResult, Validation, merge

__all__ = ["tune", "TuningResult", "EPS_SCHEDULE", "expected_steps"]

#: Continuation of the friction-surrogate smoothing.
EPS_SCHEDULE = (1e-2, 1e-3, 1e-4)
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
        stats = solver.stats()
        zs = np.clip(np.asarray(r["x"]).ravel()[:3], zlo, zhi)
        lam = (np.asarray(r["lam_x"]).ravel(), np.asarray(r["lam_g"]).ravel())
        return zs, stats.get("return_status", "unknown"), int(stats.get("iter_count", 0)), lam


def _violation(out, bounds, slip_tol, rot_tol, hold_ub):
    """Largest relative constraint violation of model outputs (0: feasible)."""
    v = [np.abs(out[1]) / slip_tol - 1.0, np.abs(out[2]) / rot_tol - 1.0, (out[3] - hold_ub) / hold_ub]
    return float(max(0.0, max(float(np.max(a)) for a in v)))


def _key(objective, violation):
    """Ranking of a solution: feasible first, then the lower objective (feasible) or violation (infeasible)."""
    return violation > _FEAS_TOL, objective if violation <= _FEAS_TOL else violation


def _better(a, b):
    """Whether the ``(objective, violation)`` pair ``a`` ranks before ``b``."""
    return _key(*a) < _key(*b)


def _rank(rec):
    """The ranking of a start or round record."""
    return _key(rec["objective"], rec["violation"])


def expected_steps(n_starts: int, eps_schedule=EPS_SCHEDULE) -> int:
    """Progress units of :func:`tune` without tightening rounds (each round adds one)."""
    return n_starts + len(eps_schedule) - 1 + 2


# --------------------------------------------------------------------------
# phases 2-5: multi-start, continuation, validation, tightening rounds
# --------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class _ModelSettings:
    """The model's constraints of one solve: what a tightening round changes."""
    slip_tol: float              # the model's slip and rotation tolerances (m, rad)
    rot_tol: float
    hold_margin: float           # the model must end with N >= (1 + hold_margin)*N_req
    scenarios: list              # the tuning set (rounds add violating random scenarios) and its lower bounds
    bounds: np.ndarray
    round: int = 0               # 0: the multi-start and continuation; k: tightening round k

    @property
    def hold_ub(self) -> float:
        return 1.0 / (1.0 + self.hold_margin)


@dataclass(eq=False)
class _Candidate:
    """A model solution: the point, IPOPT's multipliers and the record of the solve that produced it."""
    z: np.ndarray
    lam: tuple | None
    record: dict                 # "stages", "status", "objective", "violation", "gains" (and start details)
    round: int = 0

    @property
    def feasible(self) -> bool:
        return self.record["violation"] <= _FEAS_TOL

    @property
    def gains(self) -> dict:
        return _to_gains(self.z)


class _Check(NamedTuple):
    """The exact validation of a candidate (the verdict of :meth:`_Tuner.verify`)."""
    tuning: Validation           # on the original tuning scenarios
    random: Validation           # on the random validation scenarios
    merged: Validation           # both
    candidate: _Candidate


class _Tuner:
    """The NLP of the current scenario set and the solves, validations and tightenings on it."""

    def __init__(self, setup: TuningSetup, model: ClosedLoopModel, settings: _ModelSettings, eps_schedule: tuple,
                 max_iter: int, refine_iter: int, threads: int, progress: Progress):
        self.setup, self.model, self.settings, self.eps = setup, model, settings, eps_schedule
        self.max_iter, self.refine_iter, self.threads = max_iter, refine_iter, threads
        self.prog = progress
        self.prob = self._problem(settings)
        self.last: _Candidate | None = None      # the latest solution

    def _problem(self, settings: _ModelSettings) -> _Problem:
        return _Problem(self.model, settings.scenarios, settings.bounds, self.max_iter, self.refine_iter,
                        self.threads)

    def score(self, z, eps):
        """``(objective, violation)`` of the model at ``z`` under the current settings."""
        s, b = self.settings, self.prob.bounds
        out = self.prob.evaluate(z, eps, s.slip_tol, s.rot_tol)
        return float(np.mean(out[0] / b)), _violation(out, b, s.slip_tol, s.rot_tol, s.hold_ub)

    def stage(self, z, eps, lam, tag: str, rec: dict):
        """One IPOPT solve at ``eps`` from ``(z, lam)``, recorded in ``rec``: the new ``(z, lam)``.

        A refinement (``rec`` has stages already) that ends worse than its
        start (kinks at small eps) is not taken: its start is kept.
        """
        s = self.settings
        before = self.score(z, eps) if rec["stages"] else None
        zn, status, it, lamn = self.prob.solve(z, eps, self.setup.zlo, self.setup.zhi, s.slip_tol, s.rot_tol,
                                               s.hold_ub, lam)
        after = self.score(zn, eps)
        kept = before is not None and not _better(after, before)
        if kept:
            after, lamn = before, lam
        else:
            z = zn
        J, viol = after
        rec["stages"].append({"eps": eps, "status": status, "iterations": it, "objective": J, "violation": viol,
                              "gains": _to_gains(z), "kept_previous": kept})
        rec.update(status=status, objective=J, violation=viol, gains=_to_gains(z))
        self.prog.update(1, note=f"{tag} eps={eps:.0e} J={J:.4f} violation={viol:.2g}")
        return z, lamn

    def multistart(self) -> list[_Candidate]:
        """Phase 2: every start solved on the smoothest model (the first eps)."""
        lo, hi, n = self.setup.lo, self.setup.hi, len(self.setup.starts)
        out = []
        for i, g0 in enumerate(self.setup.starts):
            g0 = {k: float(np.clip(g0[k], lo[j], hi[j])) for j, k in enumerate(GAINS)}
            rec = {"start": i + 1, "initial": g0, "stages": []}
            z, lam = self.stage(_to_z(g0), self.eps[0], None, f"start {i + 1}/{n}", rec)
            out.append(_Candidate(z, lam, rec))
        return out

    def continuation(self, starts: list[_Candidate]) -> _Candidate:
        """Phase 3: the best start continued down the eps schedule, each stage warm-started."""
        ib = min(range(len(starts)), key=lambda i: _rank(starts[i].record))
        best = starts[ib]
        z, lam = best.z, best.lam
        for eps in self.eps[1:]:
            z, lam = self.stage(z, eps, lam, f"start {ib + 1} (best)", best.record)
        for i, c in enumerate(starts):
            c.record["chosen"] = i == ib
            if i != ib:
                c.record["note"] = f"stopped after eps = {self.eps[0]:g}: start {ib + 1} was better there"
        self.last = _Candidate(z, lam, best.record)
        return self.last

    def validate_all(self, gains: dict):
        """Exact validation: ``(tuning scenarios, random scenarios, merged)``.

        Always the original tuning scenarios and the random set, so that every
        round and the paper's gains are scored on the same scenarios
        (scenarios moved into the model stay in the random set).
        """
        s = self.setup
        tn = s.design.tuning
        a = validation.validate(s.design, gains, s.scenarios, s.bounds, tn.slip_tol, tn.rot_tol)
        b = validation.validate(s.design, gains, s.val_scenarios, s.val_bounds, tn.slip_tol, tn.rot_tol)
        return a, b, merge(a, b)

    # the three steps of solve_verify_tighten

    def solve(self, settings: _ModelSettings) -> _Candidate:
        """Round 0: the continuation's solution; round k: the last eps solved again under ``settings``."""
        if settings.round == 0:
            return self.last
        lam = self.last.lam
        if len(settings.scenarios) != self.prob.S:       # scenarios were added: a new NLP, solved cold
            self.prob, lam = self._problem(settings), None
        self.settings = settings
        self.prog.total = (self.prog.total or 0) + 1
        rec = {"start": f"round {settings.round}", "stages": []}
        z, lam = self.stage(self.last.z, self.eps[-1], lam, f"round {settings.round}", rec)
        self.last = _Candidate(z, lam, rec, settings.round)
        return self.last

    def verify(self, cand: _Candidate):
        """Phase 4: the candidate's gains in the exact simulator: ``(ok, _Check)``."""
        va, vb, vall = self.validate_all(cand.gains)
        what = f"{vall.violations} of {vall.scenarios} break a constraint"
        self.prog.update(1, note=f"round {cand.round}: {what}" if cand.round else f"validated: {what}")
        return vall.ok, _Check(va, vb, vall, cand)

    def tighten(self, settings: _ModelSettings, cand: _Candidate, check: _Check):
        """Phase 5: tighten the model where the exact simulator broke a constraint, add the worst scenarios.

        Slip and rotation tolerances of a broken constraint by 0.7, the stick
        margin doubled; the (up to 4) worst violating random scenarios join
        the tuning set.  ``None`` (stop) when the model finds its own
        solution infeasible.
        """
        if not cand.feasible:
            return None
        tn, va, vb, vall = self.setup.design.tuning, check.tuning, check.random, check.merged
        bad_s = np.abs(np.concatenate([va.slip, vb.slip])) > tn.slip_tol
        bad_r = np.abs(np.concatenate([va.rotation, vb.rotation])) > tn.rot_tol
        bad_h = ~np.concatenate([va.held, vb.held])
        trigger = {"violations": int(vall.violations), "held_fraction": float(vall.held_fraction),
                   "worst_slip": float(vall.worst_slip), "worst_rotation": float(vall.worst_rotation),
                   "broken": [n for n, b in (("slip", bad_s), ("rotation", bad_r), ("stick", bad_h)) if b.any()]}
        viol_b = vb.violation()
        add = [self.setup.val_scenarios[j] for j in np.argsort(-viol_b)[:4] if viol_b[j] > 0]
        scen, lb = settings.scenarios, settings.bounds
        if add:
            scen, lb = scen + add, np.concatenate([lb, lower_bounds(self.setup.design, add)[0]])
        new = _ModelSettings(slip_tol=settings.slip_tol * 0.7 if bad_s.any() else settings.slip_tol,
                             rot_tol=settings.rot_tol * 0.7 if bad_r.any() else settings.rot_tol,
                             hold_margin=settings.hold_margin * 2.0 if bad_h.any() else settings.hold_margin,
                             scenarios=scen, bounds=lb, round=settings.round + 1)
        return new, {"because": trigger, "added_scenarios": add}


def _round_records(refinement: Refinement) -> list[dict]:
    """The ``rounds`` of the result: why, what was added, the new tolerances, the solve, the new validation."""
    return [{"round": r["round"], "because": r["note"]["because"], "added_scenarios": r["note"]["added_scenarios"],
             "model_slip_tol": r["settings"].slip_tol, "model_rot_tol": r["settings"].rot_tol,
             "hold_margin": r["settings"].hold_margin, "solve": r["verdict"].candidate.record,
             "validation": r["verdict"].merged.summary()} for r in refinement.rounds]


# --------------------------------------------------------------------------
# phase 6: the result
# --------------------------------------------------------------------------

def _assemble(tuner: _Tuner, starts: list[_Candidate], best: _Candidate, refinement: Refinement,
              paper_val: Validation, t0: float) -> TuningResult:
    """The :class:`TuningResult`: status from the exact validation, model objective, stability."""
    s, cand, check, settings = tuner.setup, refinement.candidate, refinement.verdict, refinement.settings
    d, rounds, gains = s.design, _round_records(refinement), cand.gains
    if check.merged.ok:     # the exact simulator's verdict is what counts
        status = st.SOLVED_AFTER_TIGHTENING if rounds else st.SOLVED
        if not cand.feasible:
            s.notes.append(f"the model's constraints are violated by {best.record['violation']:.2g} (relative) at "
                           "the tuned gains, but every exact validation scenario meets them")
    else:
        status = st.INFEASIBLE if not cand.feasible else st.VALIDATION_FAILED
    out = tuner.prob.evaluate(cand.z, tuner.eps[-1], settings.slip_tol, settings.rot_tol)
    tuned = d.replace({f"controller.{k}": gains[k] for k in GAINS})
    margin = d.tuning.stability_margin
    stab = {"paper": rate_stability(d.replace({f"controller.{k}": s.paper_gains[k] for k in GAINS}), margin=margin),
            "tuned": rate_stability(tuned, margin=margin)}
    g = tuner.model.grid
    return TuningResult(
        gains=gains, design=tuned, controller=d.controller.kind, rate=float(d.controller.rate),
        objective_ratio=float(check.tuning.mean_ratio),
        model_objective_ratio=float(np.mean(out[0] / tuner.prob.bounds)),
        validation=check.merged, paper_validation=paper_val, validation_tuning=check.tuning,
        validation_random=check.random, paper_gains=s.paper_gains, n_tuning_scenarios=len(settings.scenarios),
        n_random=s.n_random, seed=s.seed, starts=[c.record for c in starts], rounds=rounds, stability=stab,
        k_N_limit=s.k_N_limit, solve_time=time.perf_counter() - t0, status=status, notes=s.notes,
        grid={"friction_step": g.h, "substeps": g.r, "friction_steps": g.n, "eps": list(tuner.eps),
              "jit": tuner.model.jit})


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

    Returns
    -------
    TuningResult
        With a success status (``"solved"`` or ``"solved_after_tightening"``).

    Raises
    ------
    DesignError
        A controller that cannot be tuned, a rate the grid does not allow,
        empty or inverted ranges.
    SolverError
        ``status="infeasible"``: the stability margin leaves no ``k_N`` in
        range, or the model finds the tuned gains infeasible and the exact
        validation fails; ``status="validation_failed"``: the tuned gains
        still break a constraint in the exact simulator after ``max_rounds``.
        The :class:`TuningResult` is in ``.result`` (but for the first case).
    """
    t0 = time.perf_counter()
    setup = prepare(design, controller, rate, scenarios, seed, validation_scenarios, n_starts)
    model = ClosedLoopModel(setup.design, step=step)
    eps_schedule = tuple(eps_schedule)
    prog = progress or Progress(None, "tune", enabled=False)
    if prog.total is None:
        prog.total = expected_steps(len(setup.starts), eps_schedule)
    # the model's tolerances start a little inside the design's: the model's slip and rotation differ
    # from the exact simulator's by O(h) (a few tenths of a per cent on the paper's case)
    tn = setup.design.tuning
    settings = _ModelSettings(slip_tol=(1.0 - _MODEL_MARGIN) * tn.slip_tol, rot_tol=(1.0 - _MODEL_MARGIN) * tn.rot_tol,
                              hold_margin=_HOLD_MARGIN, scenarios=setup.scenarios, bounds=setup.bounds)
    tuner = _Tuner(setup, model, settings, eps_schedule, max_iter, refine_iter, threads, prog)
    starts = tuner.multistart()
    best = tuner.continuation(starts)
    paper_val = tuner.validate_all(setup.paper_gains)[2]
    prog.update(1, note="validated the paper's gains")
    refinement = solve_verify_tighten(tuner.solve, tuner.verify, tuner.tighten, settings, max_rounds)
    result = _assemble(tuner, starts, best, refinement, paper_val, t0)
    if not result.success:
        raise SolverError(result.message, status=result.status, iterations=result.iterations, result=result)
    return result
