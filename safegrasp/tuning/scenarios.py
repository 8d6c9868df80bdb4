"""Scenarios of the uncertainty set and their lower bounds, for the gain tuner (:mod:`safegrasp.tuning`).

Scenarios
    From ``[uncertainty]``: every corner of the box of the given ranges and
    its centre, plus seeded uniform draws (:func:`scenario_set`).  The
    validation draws come from an independent stream of the same seed.
Lower bound
    Each scenario's trajectory lower bound is the no-slip bound of
    :mod:`safegrasp.bounds.no_slip` for that scenario's object (nominal, not
    robust), ideal velocity steps excluded (``impulses="exclude"``), mean
    objective: the least time-mean normal force per jaw of any grip that
    keeps the object in stick at every instant but the impulse.  It is
    evaluated with the closed-form minimiser
    (:func:`safegrasp.bounds.requirement.least_envelope` of the pointwise
    requirement :func:`safegrasp.bounds.requirement.requirement`, which the
    bound's solvers are tested against), because a solver call per
    validation scenario would dominate the run time.
"""
from __future__ import annotations

import itertools

import numpy as np

from ..bounds.requirement import least_envelope, objective_value, requirement
from ..design.design import Design
from ..errors import SolverError

__all__ = ["SCENARIO_KEYS", "scenario_set", "validation_scenarios", "lower_bounds"]

#: The keys of a scenario (the uncertain parameters the tuner varies).
SCENARIO_KEYS = ("object.mass", "object.inertia", "object.com_offset", "contact.friction", "contact.stiffness")


def _ranges(design: Design) -> dict:
    return {k: v for k, v in design.uncertainty.ranges().items() if k in SCENARIO_KEYS}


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
