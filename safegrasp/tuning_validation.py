"""Scenarios, lower bounds and exact validation for the gain tuner (:mod:`safegrasp.tuning`).

Scenarios
    From ``[uncertainty]``: every corner of the box of the given ranges and
    its centre, plus seeded uniform draws (:func:`scenario_set`).  The
    validation draws come from an independent stream of the same seed.
Lower bound
    Each scenario's trajectory lower bound is the no-slip bound of
    :mod:`safegrasp.trajectory` for that scenario's object (nominal, not
    robust), ideal velocity steps excluded (``impulses="exclude"``), mean
    objective: the least time-mean normal force per jaw of any grip that
    keeps the object in stick at every instant but the impulse.  It is
    evaluated with the module's closed-form minimiser
    (:func:`safegrasp.trajectory.least_envelope` of its pointwise
    requirement :func:`safegrasp.trajectory.requirement`, which its solvers
    are tested against) -- one requirement for the design, rescaled per
    scenario exactly (``N_req`` is proportional to ``m``) -- because a
    solver call per validation scenario would dominate the run time.
Validation
    Always in the exact simulator (:func:`safegrasp.batch.simulate_batch`):
    held fraction, worst final ``|slip|`` and ``|rotation|``, and the mean
    of ``mean N / lower bound`` (:class:`Validation`).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from .batch import simulate_batch
from .design import Design
from .errors import SolverError
from .trajectory import least_envelope, objective_value, requirement

__all__ = ["scenario_set", "validation_scenarios", "lower_bounds", "Validation", "validate"]

_KEYS = ("object.mass", "object.inertia", "object.com_offset", "contact.friction", "contact.stiffness")


def _ranges(design: Design) -> dict:
    return {k: v for k, v in design.uncertainty.ranges().items() if k in _KEYS}


def scenario_set(design: Design, n_random: int = 0, seed: int = 0) -> list[dict]:
    """Corners and centre of the ``[uncertainty]`` box, then ``n_random`` seeded uniform draws.

    Each scenario is ``{"section.key": value}`` for the varied keys (the
    rest keep the design's values).  Ranges with ``lo == hi`` add no corners.
    """
    rng_ = _ranges(design)
    varied = {k: v for k, v in rng_.items() if v[1] > v[0]}
    fixed = {k: v[0] for k, v in rng_.items() if v[1] <= v[0]}
    out = []
    for combo in itertools.product(*[(v[0], v[1]) for v in varied.values()]):
        out.append({**fixed, **dict(zip(varied, combo))})
    centre = {**fixed, **{k: 0.5 * (v[0] + v[1]) for k, v in varied.items()}}
    if centre not in out:
        out.append(centre)
    out += _draws(design, n_random, np.random.SeedSequence(seed).spawn(2)[0]) if n_random else []
    return out


def validation_scenarios(design: Design, n: int = 200, seed: int = 0) -> list[dict]:
    """``n`` seeded uniform draws from the box, independent of the tuning draws of the same seed."""
    return _draws(design, n, np.random.SeedSequence(seed).spawn(2)[1])


def _draws(design: Design, n: int, ss) -> list[dict]:
    rng_ = _ranges(design)
    if not rng_:
        return [{} for _ in range(min(n, 1))]
    g = np.random.default_rng(ss)
    cols = {k: g.uniform(v[0], v[1], n) for k, v in rng_.items()}
    return [{k: float(cols[k][i]) for k in cols} for i in range(n)]


def lower_bounds(design: Design, scenarios: list[dict]) -> tuple[np.ndarray, list[str]]:
    """Each scenario's trajectory lower bound on the time-mean normal force per jaw (N).

    Returns the bounds and notes (e.g. a scenario for which no rate-limited
    grip can stay in stick: its pointwise requirement is used instead).
    """
    nom = design.scalar_nominal
    dt = design.sim.dt
    vmax = design.actuator.max_speed
    N0 = design.actuator.initial_normal_force
    out, notes = [], []
    for i, sc in enumerate(scenarios):
        v = dict(nom)
        v.update(sc)
        _, r, _ = requirement(design, {k: v[k] for k in ("object.mass", "object.com_offset", "contact.friction")},
                              "exclude")
        rate = None if vmax is None else v["contact.stiffness"] * vmax
        try:
            E = least_envelope(r, rate, dt, N0)
        except SolverError:
            E = np.maximum(r, 0.0)
            notes.append(f"scenario {i}: no rate-limited grip from the initial force stays in stick; "
                         "its pointwise requirement is used as the bound")
        out.append(objective_value(E, "mean"))
    return np.array(out), notes


@dataclass
class Validation:
    """Exact closed-loop validation of one set of gains over scenarios.

    Attributes
    ----------
    scenarios : int
    held_fraction : float
        Fraction that ends in stick and was not stopped.
    worst_slip, worst_rotation : float
        Largest final ``|slip|`` (m) and ``|rotation|`` (rad).
    mean_ratio : float
        Mean over scenarios of (time-mean normal force) / (lower bound).
    violations : int
        Scenarios that break a constraint: not held, ``|slip| > slip_tol``
        or ``|rotation| > rot_tol``.
    held, slip, rotation, mean_force, ratio : ndarray
        Per scenario.
    """
    scenarios: int
    held_fraction: float
    worst_slip: float
    worst_rotation: float
    mean_ratio: float
    violations: int
    slip_tol: float
    rot_tol: float
    held: np.ndarray = field(repr=False)
    slip: np.ndarray = field(repr=False)
    rotation: np.ndarray = field(repr=False)
    mean_force: np.ndarray = field(repr=False)
    ratio: np.ndarray = field(repr=False)
    max_abs_slip: np.ndarray = field(repr=False)

    @property
    def ok(self) -> bool:
        return self.violations == 0

    def violation(self) -> np.ndarray:
        """Per-scenario constraint violation, 0 where all constraints hold (not held counts 1)."""
        return np.maximum.reduce([np.where(self.held, 0.0, 1.0),
                                  np.maximum(np.abs(self.slip) / self.slip_tol - 1.0, 0.0),
                                  np.maximum(np.abs(self.rotation) / self.rot_tol - 1.0, 0.0)])

    def summary(self) -> dict:
        return {"scenarios": int(self.scenarios), "held_fraction": float(self.held_fraction),
                "worst_slip": float(self.worst_slip), "worst_rotation": float(self.worst_rotation),
                "mean_ratio": float(self.mean_ratio), "violations": int(self.violations),
                "worst_max_slip": float(np.max(self.max_abs_slip)) if self.max_abs_slip.size else 0.0,
                "mean_force_min": float(np.min(self.mean_force)), "mean_force_max": float(np.max(self.mean_force)),
                "ratio_max": float(np.max(self.ratio))}


def validate(design: Design, gains: dict, scenarios: list[dict], bounds: np.ndarray,
             slip_tol: float, rot_tol: float) -> Validation:
    """Simulate ``gains`` (``{"k_N", "k_mu", "v"}``) exactly on every scenario and score them."""
    cols = {k: np.array([sc.get(k, design.scalar_nominal[k]) for sc in scenarios], dtype=float)
            for k in _KEYS if any(k in sc for sc in scenarios)}
    for k in ("k_N", "k_mu", "v"):
        cols[f"controller.{k}"] = float(gains[k])
    if not any(np.ndim(v) for v in cols.values()):
        cols["object.mass"] = np.full(len(scenarios), design.object.mass)
    res = simulate_batch(design, cols)
    held = np.asarray(res.held, dtype=bool)
    slip, rot = np.asarray(res.slip), np.asarray(res.rotation)
    meanN = np.asarray(res.mean_normal_force)
    ratio = meanN / bounds
    ok = held & (np.abs(slip) <= slip_tol) & (np.abs(rot) <= rot_tol)
    finite = lambda a: float(np.max(np.abs(a))) if a.size else 0.0  # noqa: E731
    return Validation(scenarios=len(scenarios), held_fraction=float(held.mean()), worst_slip=finite(slip),
                      worst_rotation=finite(rot), mean_ratio=float(np.mean(ratio)),
                      violations=int((~ok).sum()), slip_tol=slip_tol, rot_tol=rot_tol, held=held, slip=slip,
                      rotation=rot, mean_force=meanN, ratio=ratio,
                      max_abs_slip=np.asarray(res.max_abs_slip))


def merge(a: Validation, b: Validation) -> Validation:
    """The validation over the union of two scenario sets."""
    cat = lambda x, y: np.concatenate([x, y])  # noqa: E731
    held, slip, rot = cat(a.held, b.held), cat(a.slip, b.slip), cat(a.rotation, b.rotation)
    ratio, meanN = cat(a.ratio, b.ratio), cat(a.mean_force, b.mean_force)
    ok = held & (np.abs(slip) <= a.slip_tol) & (np.abs(rot) <= a.rot_tol)
    return Validation(scenarios=held.size, held_fraction=float(held.mean()), worst_slip=float(np.max(np.abs(slip))),
                      worst_rotation=float(np.max(np.abs(rot))), mean_ratio=float(np.mean(ratio)),
                      violations=int((~ok).sum()), slip_tol=a.slip_tol, rot_tol=a.rot_tol, held=held, slip=slip,
                      rotation=rot, mean_force=meanN, ratio=ratio, max_abs_slip=cat(a.max_abs_slip, b.max_abs_slip))

