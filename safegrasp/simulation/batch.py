"""Many exact closed-loop simulations at once.

:func:`simulate_batch` steps a batch of scenarios -- one design with some
keys set per scenario, e.g. ``{"object.com_offset": c, "controller.normal_force": N}``
-- with exactly the compiled kernel of the single simulator
(:func:`safegrasp.simulation.kernel.run`), called scenario by scenario from one
compiled loop (spread over the cores with ``numba.prange``).  Nothing is
re-implemented, so every scenario's summary is the one
:func:`safegrasp.simulate` reports for the same design, bit for bit.

Scenario values are validated like a design: a value that
``design.replace({key: value})`` would refuse raises :class:`DesignError`
with one line naming the key, the scenario, the value and what is allowed.
Keys that enter the parameter vector directly (mass, inertia, offset, width,
friction, stiffness, gains, constant force, actuator limits, stop limits,
gravity, a custom law's parameters ``controller.params.NAME``) are checked and
packed with array operations; any other key
(``sim.dt``, ``controller.rate``, ``motion.*``, ``estimator.kind`` ...) goes
through ``design.replace`` per scenario (about 0.1 ms each).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
from numba import njit, prange

from .. import jitcache
from .. import status as st
from ..design.design import Design
from ..design.schema import SCHEMA, allows_interval, coerce, field_for, format_value, split_key
from ..errors import DesignError
from ..physics import layout as L
from ..physics.contact import MODES
from ..physics.sensing import noise_stream_seeds
from ..plotting.mixins import TableViews
from ..results import Result
from . import kernel
from .packing import derive
from .law_columns import param_column, refuse_law_keys, same_law
from .summary import STOP_CODES, meets, summarize, summary_dict

__all__ = ["simulate_batch", "check_scenarios", "with_noise_seeds", "BatchResult", "FAST_KEYS", "STOP_CODES", "TABLE_COLUMNS"]

#: Design keys that map one-to-one onto an entry of the kernel's parameter vector
#: (:data:`safegrasp.simulation.kernel.DIRECT_KEYS`); they are packed without rebuilding a design per scenario.
FAST_KEYS = {key: f for f, (key, _) in kernel.DIRECT_KEYS.items()}
#: Integer design keys that map one-to-one onto an entry of the kernel's int vector ``Q``.
INT_FAST_KEYS = {"sensor.seed": L.Q.seed}
#: Fast keys that a setpoint gripper's packing derives other entries from (they go through ``design.replace``).
SETPOINT_DERIVED = ("actuator.initial_normal_force", "actuator.max_speed")
#: Keys that only the summary reads (not the kernel).
SUMMARY_KEYS = ("object.max_normal_force",)
# the kernel's history and log sizes, for the empty arrays of a run that records nothing
_NH, _NCL = len(L.H), len(L.CL)

#: The summary columns of :meth:`BatchResult.table`, in order (after ``scenario`` and the varied keys).
TABLE_COLUMNS = (("held", "final_normal_force", "peak_normal_force", "mean_normal_force", "rms_normal_force",
                  "slip", "rotation", "max_abs_slip", "max_abs_rotation", "settle_time", "final_mode")
                 + tuple(f"mode_time.{m}" for m in MODES)
                 + ("final_mu_hat", "final_friction", "final_moment", "slip_events", "duration", "steps",
                    "status", "stopped", "crushed", "crush_margin", "final_c_hat", "slip_episodes",
                    "first_reflex_time", "grip_limited", "needed_force"))

# --------------------------------------------------------------------------
# the compiled loops over scenarios (each calls kernel.run unchanged; preview ... gripper: kernel.variant)
# --------------------------------------------------------------------------

@njit(**jitcache.JIT)
def _run_serial(P, Q, seg_t, seg_v, seg_a, seg_n, S, law, preview, hardware, lawful, gripper):
    H = np.empty((_NH, 0))
    CL = np.empty((_NCL, 0))
    none = np.empty(0)
    for i in range(P.shape[0]):
        m = seg_n[i]
        kernel.run(P[i], Q[i], seg_t[i, :m], seg_v[i, :m], seg_a[i, :m], none, False, H, CL, S[i], law, preview,
                   hardware, lawful, gripper)


# the same loop again: parallel=True is a compile-time flag, and one function compiled both ways would
# share one entry of numba's on-disk cache
@njit(**jitcache.JIT, parallel=True)
def _run_parallel(P, Q, seg_t, seg_v, seg_a, seg_n, S, law, preview, hardware, lawful, gripper):
    H = np.empty((_NH, 0))
    CL = np.empty((_NCL, 0))
    none = np.empty(0)
    for i in prange(P.shape[0]):
        m = seg_n[i]
        kernel.run(P[i], Q[i], seg_t[i, :m], seg_v[i, :m], seg_a[i, :m], none, False, H, CL, S[i], law, preview,
                   hardware, lawful, gripper)


# numba caches per file; the loops embed stepping/contact/controllers code
jitcache.refresh(__name__)


# --------------------------------------------------------------------------
# validation and packing
# --------------------------------------------------------------------------

def _scenario_error(key: str, i: int, value: Any, allowed: str) -> DesignError:
    return DesignError(f"{key} = {format_value(value)} (scenario {i}): {allowed}")


def _reindex(e: DesignError, key: str, i: int) -> DesignError:
    """Put the scenario index into a design error ``key = value: allowed``."""
    msg = str(e)
    head, sep, tail = msg.partition(": ")
    return DesignError(f"{head} (scenario {i}){sep}{tail}" if sep else f"{msg} (scenario {i})")


def _as_columns(scenarios: Mapping[str, Any]) -> tuple[int, dict]:
    if not isinstance(scenarios, Mapping) or not scenarios:
        raise DesignError(f"scenarios = {scenarios!r:.60}: must be a non-empty mapping "
                          '{"section.key": array, ...}, e.g. {"object.com_offset": [0.0, 0.002]}')
    cols, n = {}, None
    for key, v in scenarios.items():
        if np.ndim(v) == 0:
            split_key(key, _python_value(v))
        else:
            split_key(key)
        a = np.asarray(v)
        if a.ndim > 1 and FAST_KEYS.get(key) is not None:
            raise DesignError(f"{key} = array of shape {a.shape}: must be one value per scenario (1-D)")
        cols[key] = a
        if a.ndim >= 1:
            if n is not None and len(a) != n:
                lens = ", ".join(f"{k}: {len(x)}" for k, x in cols.items() if x.ndim >= 1)
                raise DesignError(f"scenarios = ({lens}): every key needs the same number of values "
                                  "(or a single value for all scenarios)")
            n = len(a)
    if n is None:
        n = 1
    if n == 0:
        raise DesignError("scenarios = (0 values): need at least one scenario")
    return n, cols


def _check_fast(key: str, a: np.ndarray, n: int) -> np.ndarray:
    """Validate a numeric column exactly like :func:`safegrasp.design.schema.coerce`; return float64 (n,)."""
    f = field_for(key)
    if a.dtype.kind not in "iuf":
        bad = next((i for i, x in enumerate(np.atleast_1d(a))
                    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.number))), 0)
        x = np.atleast_1d(a)[bad]
        raise _scenario_error(key, bad, x.item() if hasattr(x, "item") else x,
                              f"must be a finite number ({f.unit})")
    x = np.broadcast_to(a.astype(np.float64), (n,))
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise _scenario_error(key, int(bad[0]), float(x[bad[0]]), f"must be a finite number ({f.unit})")
    # the schema's checks are scalar predicates: apply them once per distinct value, or, when the allowed
    # values are an interval unbounded above, to the least value only (it fails first in either order)
    if allows_interval(f) and x.size:
        uniq, first = x[np.argmin(x)][None], np.array([int(np.argmin(x))])
    else:
        uniq, first = np.unique(x, return_index=True)
    for u, i in zip(uniq, first):
        try:
            coerce(key, f, float(u))
        except DesignError as e:
            raise _reindex(e, key, int(i)) from None
    return np.ascontiguousarray(x)


def _python_value(x):
    return x.item() if isinstance(x, np.generic) else (x.tolist() if isinstance(x, np.ndarray) else x)


def _pack_batch(design: Design, n: int, cols: dict):
    """Kernel inputs for every scenario: P, Q, padded segments, per-scenario step and crush limit."""
    refuse_law_keys(design, cols)
    # a setpoint gripper derives more from these two (whether the grasp closes at its first setpoint, the
    # rates its law plans with) than their own entries of P: they take the general path
    derived = SETPOINT_DERIVED if design.actuator.setpoint else ()
    if all((k in FAST_KEYS or k in INT_FAST_KEYS or k in SUMMARY_KEYS or k.startswith("controller.params."))
           and k not in derived for k in cols):
        return _pack_fast(design, n, cols)
    # general keys: build (and so validate) each scenario's design
    lists = {}
    for key, a in cols.items():
        lists[key] = [_python_value(a)] * n if a.ndim == 0 else [_python_value(x) for x in a]
    packs, steps, limits = [], np.empty(n), np.empty(n)
    for i in range(n):
        try:
            d = design.replace({k: lists[k][i] for k in lists})
        except DesignError as e:
            raise DesignError(f"{e} (scenario {i})") from None
        same_law(design, d, i)
        packs.append(kernel.pack(d))
        limit = d.object.max_normal_force
        steps[i], limits[i] = d.sim.dt, np.nan if limit is None else limit
    width = max(p.seg[0].size for p in packs)
    P = np.stack([p.P for p in packs])
    Q = np.stack([p.Q for p in packs])
    seg_t, seg_v, seg_a = (np.zeros((n, width)) for _ in range(3))
    seg_n = np.empty(n, dtype=np.int64)
    for i, p in enumerate(packs):
        m = p.seg[0].size
        seg_n[i] = m
        seg_t[i, :m], seg_v[i, :m], seg_a[i, :m] = p.seg
    return P, Q, seg_t, seg_v, seg_a, seg_n, steps, limits


def _pack_fast(design: Design, n: int, cols: dict):
    """Pack scenarios that only set kernel parameters, seeds or the crush limit, with array operations."""
    P0, Q0, seg = kernel.pack(design)
    P = np.tile(P0, (n, 1))
    Q = np.tile(Q0, (n, 1))
    limit = design.object.max_normal_force
    crush = np.full(n, np.nan if limit is None else limit)
    checked = {}
    for key, a in cols.items():
        if key in FAST_KEYS:
            checked[key] = P[:, FAST_KEYS[key]] = _check_fast(key, a, n)
        elif key.startswith("controller.params."):
            P[:, param_column(design, key)] = _check_fast(key, a, n)
        elif key in INT_FAST_KEYS:
            Q[:, INT_FAST_KEYS[key]] = _check_int(key, a, n)
        else:
            crush = _check_fast(key, a, n)
    design.check_columns(checked)
    derive(design, P, crush)     # the entries that follow from the columns: as each scenario's own pack
    L = seg[0].size
    seg_t, seg_v, seg_a = (np.tile(s, (n, 1)) for s in seg)
    return P, Q, seg_t, seg_v, seg_a, np.full(n, L, dtype=np.int64), np.full(n, design.sim.dt), crush


def _check_int(key: str, a: np.ndarray, n: int) -> np.ndarray:
    """Validate an integer column like the schema does; return int64 (n,)."""
    f = SCHEMA[key.split(".")[0]][key.split(".")[1]]
    x = np.broadcast_to(np.asarray(a), (n,))
    # integers of an interval unbounded above: the least one decides (the first of equal ones is reported)
    todo = [int(np.argmin(x))] if x.dtype.kind in "iu" and x.size and allows_interval(f) else range(len(x))
    for i in todo:
        v = x[i]
        try:
            coerce(key, f, v.item() if isinstance(v, np.generic) else v)
        except DesignError as e:
            raise _reindex(e, key, i) from None
    return np.ascontiguousarray(x.astype(np.int64))


def with_noise_seeds(design: Design, n: int, cols: dict) -> dict:
    """Give every scenario its own noise stream unless the caller set ``sensor.seed`` per scenario.

    Scenario ``i`` gets ``sensor.seed = noise_stream_seed(design.sensor.seed, i)``
    (:func:`safegrasp.physics.sensing.noise_stream_seed`); the column is added
    to the scenarios, so ``simulate(design.replace(scenario i))`` reproduces
    it bit for bit.  Without sensor noise the columns are returned as they are.
    """
    noisy = design.sensor.noisy or any(k in cols for k in ("sensor.noise_force", "sensor.noise_moment"))
    if not noisy or "sensor.seed" in cols:
        return cols
    return {**cols, "sensor.seed": noise_stream_seeds(design.sensor.seed, 0, n)}


# --------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------

@dataclass(repr=False)
class BatchResult(TableViews, Result):
    """Summaries of a batch of exact simulations, one array entry per scenario.

    The arrays are the fields of :meth:`safegrasp.SimulationResult.summary`
    (same names, same units; ``None`` there is ``nan`` here); the raw kernel
    summaries are in ``S`` (columns :class:`safegrasp.physics.layout.S`).

    Attributes
    ----------
    design : Design
        The base design.
    scenarios : dict of str to ndarray
        The values set per scenario (``n`` each).
    held : ndarray of bool
        Ends in stick (zero relative twist) and was not stopped.
    final_normal_force, peak_normal_force, mean_normal_force, rms_normal_force : ndarray
        Normal force of one jaw (N).
    slip, rotation : ndarray
        Final relative CoM displacement (m, up +) and rotation (rad).
    max_abs_slip, max_abs_rotation : ndarray
        Largest magnitudes over the run (m, rad).
    settle_time : ndarray
        Time after which the object stays in stick (s); ``nan`` unless held.
    final_mode : ndarray of int
        Index into :data:`safegrasp.physics.contact.MODES`.
    mode_time : ndarray, shape (n, 5)
        Time spent in each mode (s), columns in the order of ``MODES``.
    final_mu_hat, final_friction, final_moment : ndarray
        Final estimate of mu, friction F (N) and moment M_o (N m) of one jaw.
    slip_events : ndarray of int
        How often the object slid again after having stuck (> 0: chattering).
    crushed : ndarray of bool
        The peak normal force exceeded ``object.max_normal_force`` (False without one).
    crush_margin : ndarray
        ``max_normal_force - peak_normal_force`` (N; ``nan`` without a limit).
    final_c_hat : ndarray
        The controller's final CoM-offset estimate (m).
    slip_episodes : ndarray of int
        Slip episodes the preview law's reflex opened.
    first_reflex_time : ndarray
        When the first one opened (s; ``nan`` without one).
    grip_limited : ndarray of bool
        The preview law needed more than its cap (the crush limit less a margin) and held at the cap.
    needed_force : ndarray
        The largest force it needed then (N; ``nan`` unless ``grip_limited``).
    duration : ndarray
        Simulated time (s), shorter than ``sim.duration`` if stopped.
    steps : ndarray of int
    stop_reason : ndarray of int
        Index into :data:`STOP_CODES` (``0``: ran to the end).
    scenario_status : ndarray of int
        Per scenario: ``0`` if every value stayed finite, ``1`` if not.
    status : str
        ``"completed"`` if every scenario stayed finite, else ``"nonfinite"``.
    message : str
        One line: how many scenarios held, stopped, became non-finite.
    """
    design: Design
    scenarios: dict
    S: np.ndarray = field(repr=False)
    dt: np.ndarray = field(repr=False)
    max_slip: np.ndarray = field(repr=False)
    max_rotation: np.ndarray = field(repr=False)
    max_normal_force: np.ndarray = field(repr=False)
    held: np.ndarray = field(init=False)
    final_normal_force: np.ndarray = field(init=False, repr=False)
    peak_normal_force: np.ndarray = field(init=False, repr=False)
    mean_normal_force: np.ndarray = field(init=False, repr=False)
    rms_normal_force: np.ndarray = field(init=False, repr=False)
    slip: np.ndarray = field(init=False, repr=False)
    rotation: np.ndarray = field(init=False, repr=False)
    max_abs_slip: np.ndarray = field(init=False, repr=False)
    max_abs_rotation: np.ndarray = field(init=False, repr=False)
    settle_time: np.ndarray = field(init=False, repr=False)
    final_mode: np.ndarray = field(init=False, repr=False)
    mode_time: np.ndarray = field(init=False, repr=False)
    final_mu_hat: np.ndarray = field(init=False, repr=False)
    final_friction: np.ndarray = field(init=False, repr=False)
    final_moment: np.ndarray = field(init=False, repr=False)
    slip_events: np.ndarray = field(init=False, repr=False)
    crushed: np.ndarray = field(init=False, repr=False)
    crush_margin: np.ndarray = field(init=False, repr=False)
    final_c_hat: np.ndarray = field(init=False, repr=False)
    slip_episodes: np.ndarray = field(init=False, repr=False)
    first_reflex_time: np.ndarray = field(init=False, repr=False)
    grip_limited: np.ndarray = field(init=False, repr=False)
    needed_force: np.ndarray = field(init=False, repr=False)
    duration: np.ndarray = field(init=False, repr=False)
    steps: np.ndarray = field(init=False, repr=False)
    stop_reason: np.ndarray = field(init=False, repr=False)
    scenario_status: np.ndarray = field(init=False, repr=False)
    status: str = field(init=False)
    message: str = field(init=False)
    display_fields = ("scenarios", "held", "held_fraction", "keys")

    def __post_init__(self):
        fields = summarize(self.S, self.dt, self.max_normal_force)
        for k, v in fields.items():
            setattr(self, k, v)
        bad = int(np.sum(self.scenario_status != kernel.OK))
        self.status = st.NONFINITE if bad else st.COMPLETED
        n = len(self.held)
        self.message = (f"{int(self.held.sum())} of {n} scenarios held ({100 * self.held.mean():.4g} %), "
                        f"{int(np.sum(self.stop_reason == 1))} stopped on slip, {int(np.sum(self.stop_reason == 2))} "
                        f"on rotation, {bad} became non-finite"
                        + (f" ({law} by the custom law's output)" if (law := int(np.sum(self.stop_reason == 4))) else
                           ""))

    def meets(self, slip_tol: float | None = None, rot_tol: float | None = None) -> np.ndarray:
        """Per scenario: held with the final ``|slip| <= slip_tol`` and ``|rotation| <= rot_tol``, not crushed.

        The tolerances default to the design's ``tuning.slip_tol`` and
        ``tuning.rot_tol`` (the ones :func:`safegrasp.tune` holds a design to);
        :func:`safegrasp.simulation.summary.meets`.
        """
        tu = self.design.tuning
        return meets(self.held, self.slip, self.rotation, self.crushed, tu.slip_tol if slip_tol is None else slip_tol,
                     tu.rot_tol if rot_tol is None else rot_tol)

    @property
    def success(self) -> bool:
        """Every scenario stayed finite (whether they held is in :attr:`held`)."""
        return st.is_success(self.status)

    def __len__(self) -> int:
        return self.S.shape[0]

    @property
    def final_mode_label(self) -> list[str]:
        return [MODES[i] for i in self.final_mode]

    def summaries(self) -> list[dict]:
        """Each scenario's summary dict, exactly as :meth:`SimulationResult.summary` gives it."""
        fields = summarize(self.S, self.dt, self.max_normal_force)
        out = []
        for i in range(len(self)):
            s = summary_dict(fields, i, float(self.max_slip[i]), float(self.max_rotation[i]),
                             not np.isnan(self.max_normal_force[i]))
            s["open_loop"] = False
            out.append(s)
        return out

    def table(self) -> dict[str, np.ndarray]:
        """Every scenario's values and summary fields as columns (for tables and plots).

        Columns: ``scenario``, the varied keys, then the summary fields;
        ``mode_time`` is split into ``mode_time.<mode>``; ``final_mode`` and
        ``stopped`` (one of :data:`STOP_CODES`) are strings.
        """
        n = len(self)
        cols: dict[str, np.ndarray] = {"scenario": np.arange(n, dtype=np.int64)}
        for k, v in self.scenarios.items():
            cols[k] = np.broadcast_to(v, (n,)) if np.ndim(v) == 0 else np.asarray(v)
        for k in TABLE_COLUMNS:
            if k == "final_mode":
                cols[k] = np.array(self.final_mode_label, dtype=object)
            elif k == "status":
                cols[k] = self.scenario_status
            elif k == "stopped":
                cols[k] = np.array([STOP_CODES[i] for i in self.stop_reason], dtype=object)
            elif k.startswith("mode_time."):
                cols[k] = self.mode_time[:, MODES.index(k.split(".", 1)[1])]
            else:
                cols[k] = getattr(self, k)
        return cols

    def summary(self) -> dict:
        """Batch totals: ``scenarios``, ``held`` (count), ``held_fraction``, ``stopped`` counts."""
        n = len(self)
        return {"status": self.status, "message": self.message, "scenarios": n, "held": int(self.held.sum()),
                "held_fraction": float(self.held.mean()), "crushed": int(self.crushed.sum()),
                "stopped": {c: int((self.stop_reason == j).sum()) for j, c in enumerate(STOP_CODES) if j},
                "keys": list(self.scenarios)}


def check_scenarios(design: Design, scenarios: Mapping[str, Any]) -> int:
    """Validate scenarios as :func:`simulate_batch` does, without simulating; returns their number."""
    if not isinstance(design, Design):
        raise DesignError(f"design = {type(design).__name__}: must be a Design (safegrasp.load_design)")
    n, cols = _as_columns(scenarios)
    _pack_batch(design, n, cols)
    return n


def simulate_batch(design: Design, scenarios: Mapping[str, Any], parallel: bool = True) -> BatchResult:
    """Simulate many variants of a design exactly, in one compiled loop.

    Parameters
    ----------
    design : Design
        The base design; every key not set per scenario keeps its value.
    scenarios : mapping of str to array_like
        ``{"section.key": values}``; every array has one value per scenario
        (all the same length ``n``), a scalar applies to all.  Values are
        validated like a design's.
    parallel : bool
        Spread the scenarios over the cores (``numba.prange``).  Use
        ``False`` inside worker processes/threads that already run in
        parallel.

    Returns
    -------
    BatchResult
        ``result.summaries()[i]`` equals ``simulate(design.replace(scenario
        i)).summary()``.  A scenario whose state became non-finite does not
        raise (as :func:`safegrasp.simulate` does) but is reported with
        ``status = 1``, ``stop_reason = 3``, not held.

    Raises
    ------
    DesignError
        A key or value that a design would refuse (one line: key, scenario,
        value, what is allowed).
    """
    if not isinstance(design, Design):
        raise DesignError(f"design = {type(design).__name__}: must be a Design (safegrasp.load_design)")
    n, cols = _as_columns(scenarios)
    cols = with_noise_seeds(design, n, cols)
    P, Q, seg_t, seg_v, seg_a, seg_n, h, crush = _pack_batch(design, n, cols)
    S = np.zeros((n, len(L.S)))
    (_run_parallel if parallel and n > 1 else _run_serial)(P, Q, seg_t, seg_v, seg_a, seg_n, S,
                                                            kernel.law_pointer(design), *kernel.variant(P, Q))
    kernel.check_variant(S)
    return BatchResult(design=design, scenarios={k: (v if v.ndim else v[()]) for k, v in cols.items()}, S=S,
                       dt=h, max_slip=P[:, L.P.max_slip].copy(), max_rotation=P[:, L.P.max_rotation].copy(),
                       max_normal_force=crush)
