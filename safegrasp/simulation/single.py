"""Exact closed-loop simulation of a grasp through all five friction modes.

:func:`simulate` steps a design with the closed-form proximal step of
docs/physics.md section 3 (no regularisation: in stick the relative twist is
exactly zero) together with the jaws, the controller and its estimator.  It
returns a :class:`SimulationResult` of time histories, in the manner of
``scipy.integrate.solve_ivp``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import status as st
from ..design.design import Design
from ..design.schema import format_value
from ..errors import DesignError, SimulationError
from ..physics.contact import MODES
from ..results import Result
from ..util.formatting import array_columns, to_frame
from ..util.io import atomic_write_text, write_csv
from ..util.memory import check_fits
from ..physics import layout as L
from . import kernel
from .summary import summarize, summary_dict

__all__ = ["simulate", "SimulationResult", "summary_from_vector", "normal_force_schedule", "setpoint_schedule"]

#: Where each entry of the controller log sits in the history, when the log is part of it.
_LOG_ROWS = [(f.name, int(L.H[f.name])) for f in L.CL]


def summary_from_vector(S, h: float, max_slip: float, max_rotation: float, max_normal_force=None) -> dict:
    """The JSON-serialisable summary dict of one run from its kernel summary vector ``S``.

    The rules of :mod:`safegrasp.simulation.summary` for one row (what
    :meth:`SimulationResult.summary` gives).
    """
    limit = np.nan if max_normal_force is None else max_normal_force
    return summary_dict(summarize(S, h, limit), 0, max_slip, max_rotation, max_normal_force is not None)


@dataclass(repr=False)
class SimulationResult(Result):
    """Time histories of one closed-loop run.

    Rows are the steps ``i = 1..n`` at ``t_i = i*dt``; the contact
    quantities of a row belong together (``(F, M_o)`` is in the limit set of
    ``N`` of the same row).

    Attributes
    ----------
    t : ndarray
        Time (s).
    N : ndarray
        Normal force of one jaw (N).
    F, M_o : ndarray
        Friction of one jaw on the object: resultant (N, up positive) and
        moment about the line midpoint ``o`` (N m).
    w, om : ndarray
        Relative twist: CoM velocity (m/s, up positive) and angular velocity
        (rad/s) of the object relative to the jaws.
    slip, rotation : ndarray
        Relative CoM displacement (m, up positive) and rotation (rad).
    x : ndarray
        Jaw closing displacement from first touch (m).
    mu_hat : ndarray
        Controller's friction-coefficient estimate.
    mode : ndarray of int
        Friction mode, an index into :data:`safegrasp.physics.contact.MODES`.
    jaw_velocity : ndarray
        Jaw (gripper) velocity, up positive (m/s).
    command : ndarray
        The closing-speed command that acted during the step ending at the row (m/s).
    N_meas, F_meas, M_o_meas : ndarray
        The measurement that has reached the controller at the row: sampled,
        noisy, quantised and delayed (N, N, N m; ``sensor`` keys).
    u : ndarray
        The controller's command after its call at the row (held from the row
        on; between calls the held value), m/s.
    c_hat : ndarray
        The controller's CoM-offset estimate after its call at the row (m; 0 for
        laws without one).
    jaw_speed : ndarray
        The jaw's actual closing speed (m/s) after the actuator's lag,
        acceleration limit and stall.
    controller_log : dict of ndarray
        Every controller call from ``t = 0``: ``t``, ``N_meas``, ``F_meas``,
        ``M_o_meas`` (what it read) and ``u`` (what it commanded) -- the exact
        input and output sequence of the controller (empty for open loop or a
        constant grip).  A custom law's log also has ``x_0, x_1, ...``, the
        state each call read, and its ``u`` is the law's own command (the
        history's ``command`` and ``u`` are what the drive received, limited
        to ``actuator.max_speed``).
    initial : dict
        The state at ``t = 0`` as the first controller call saw it (the
        history's fields; the first row of ``history.csv``).
    status : str
        ``"completed"`` (ran to ``sim.duration``) or ``"stopped"`` (ended
        early by ``sim.max_slip`` or ``sim.max_rotation``: the object was
        not held); a run whose state becomes non-finite raises
        :class:`~safegrasp.errors.SimulationError` instead.
    success : bool
        The simulation itself succeeded (as for ``scipy.integrate.solve_ivp``,
        whose event-terminated runs also succeed): True for both statuses.
        Whether the grasp held is ``summary()["held"]``.
    message : str
        What happened, in one line (``"not held: ..."`` for a stopped run).
    """
    design: Design
    t: np.ndarray
    N: np.ndarray
    F: np.ndarray
    M_o: np.ndarray
    w: np.ndarray
    om: np.ndarray
    slip: np.ndarray
    rotation: np.ndarray
    x: np.ndarray
    mu_hat: np.ndarray
    mode: np.ndarray
    jaw_velocity: np.ndarray
    command: np.ndarray
    N_meas: np.ndarray
    F_meas: np.ndarray
    M_o_meas: np.ndarray
    u: np.ndarray
    c_hat: np.ndarray
    jaw_speed: np.ndarray
    controller_log: dict
    status: str
    message: str
    summary_values: dict = field(repr=False, default_factory=dict)
    initial: dict = field(repr=False, default_factory=dict)
    display_fields = ("held", "final_normal_force", "peak_normal_force", "slip", "rotation", "final_mode")

    def plot(self, windows=None, title: str | None = None):
        """The report's history figure (paper Figs 5, 6) of this run: a :class:`matplotlib.figure.Figure`.

        ``windows``: time windows (s) as columns, default the whole run and zooms on its slip episodes.
        """
        from ..plotting.results import history_figure
        return history_figure(self, windows, title)

    def to_pandas(self, initial: bool = False):
        """The time histories as a :class:`pandas.DataFrame`, one row per kept row (needs ``safegrasp[pandas]``).

        ``initial=True`` puts the state at ``t = 0`` first, as ``history.csv`` has it.
        """
        return to_frame(self._table(initial))

    def _table(self, initial: bool) -> dict:
        """The history's columns (``mode`` as labels, last), with the state at ``t = 0`` first if ``initial``."""
        cols = {k: v for k, v in array_columns(self, self.t.size).items() if k != "mode"}
        if initial and self.initial:
            cols = {k: np.concatenate([[self.initial[k]], v]) for k, v in cols.items()}
            return {**cols, "mode": [MODES[self.initial["mode"]]] + self.modes}
        return {**cols, "mode": self.modes}

    @property
    def modes(self) -> list[str]:
        """Mode labels per row."""
        return [MODES[i] for i in self.mode]

    @property
    def T(self) -> np.ndarray:
        """Friction moment of one jaw about the CoM, ``M_o - c*F`` (N m)."""
        return self.M_o - self.design.object.com_offset * self.F

    def summary(self) -> dict:
        """JSON-serialisable summary (what ``safegrasp simulate --json`` prints).

        Keys: ``held`` (the run ends in stick, i.e. zero relative twist, and
        was not stopped), ``final_normal_force``, ``peak_normal_force``,
        ``mean_normal_force`` (N, one jaw), ``slip`` (m, signed, up +),
        ``rotation`` (rad), ``settle_time`` (s after which the object stays in
        stick to the end; ``None`` unless held), ``final_mode``,
        ``mode_time`` (s in each of the five modes), ``stopped`` (``None`` or
        why the run ended early), ``slip_events`` (how often the object
        slid again after having stuck: > 0 reveals chattering, e.g. an
        unstable sampled loop in a stick-slip limit cycle) and a few more.
        """
        return dict(self.summary_values)

    def write(self, directory: str | Path) -> list[Path]:
        """Write ``history.csv``, ``controller.csv`` and ``summary.json`` into ``directory`` (atomically).

        ``history.csv`` has the state at ``t = 0``, then one row per kept row
        (``sim.record_every``), and the columns ``t, N, F, M_o, w, om, slip,
        rotation, x, mu_hat, jaw_velocity, command, N_meas, F_meas, M_o_meas,
        u, c_hat, jaw_speed, mode``; ``controller.csv`` is
        :attr:`controller_log` (``t, N_meas, F_meas, M_o_meas, u``, and a
        custom law's state ``x_0, ...``), one row per controller call from ``t = 0``.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        cols = self._table(initial=True)
        modes = cols.pop("mode")
        p1 = write_csv(d / "history.csv", cols, extra={"mode": modes})
        p2 = write_csv(d / "controller.csv", self.controller_log)
        p3 = atomic_write_text(d / "summary.json", json.dumps(self.summary(), indent=2) + "\n")
        return [p1, p2, p3]


def normal_force_schedule(design: Design, t, N) -> np.ndarray:
    """A prescribed ``N(t)`` on the simulation rows ``t_i = i*dt, i = 1..n``.

    ``N`` is interpolated linearly in ``t`` (held constant outside
    ``[t[0], t[-1]]``).  Values must be finite and >= 0 (N, one jaw).
    """
    t = np.asarray(t, dtype=float)
    N = np.asarray(N, dtype=float)
    if t.ndim != 1 or t.shape != N.shape or t.size == 0:
        raise DesignError(f"normal_force = (t, N) of shapes {t.shape}, {N.shape}: must be two equal-length "
                          "1-D arrays")
    if not (np.all(np.isfinite(N)) and np.all(N >= 0)) or np.any(np.diff(t) < 0):
        raise DesignError("normal_force = (t, N): N must be finite and >= 0 and t non-decreasing")
    rows = np.arange(1, design.sim.n_steps + 1) * design.sim.dt
    return np.interp(rows, t, N)


def simulate(design: Design, normal_force: np.ndarray | tuple | None = None) -> SimulationResult:
    """Simulate a design's closed loop exactly.

    Parameters
    ----------
    design : Design
        From :func:`safegrasp.load_design`.
    normal_force : array_like or (t, N), optional
        Replay a prescribed normal force open loop instead of the
        controller: an array of one value per row (``n_steps`` values, N at
        ``t_i = i*dt``), or a pair ``(t, N)`` interpolated linearly onto the
        rows (:func:`normal_force_schedule`).

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        If a state became non-finite (for instance an unstable sampled loop
        with an unlimited actuator).
    """
    P, Q, seg = kernel.pack(design)
    n, every, rec = int(Q[L.Q.n_steps]), int(Q[L.Q.sample_every]), int(Q[L.Q.record_every])
    sched = _schedule(design, normal_force, n)
    rows_kept = kernel.history_rows(n, rec)
    law = design.custom_law
    n_log = (kernel.controller_calls(n, every) * (len(L.CL) + law.n_state) if law is not None else
             len(L.CL) * kernel.controller_log_columns(n, every, rec))
    check_fits(8.0 * (len(L.H) * (rows_kept + 1) + n_log),
               "sim.record_every", rec, f"the history of {n} steps ({rows_kept} rows kept)",
               "keep fewer rows (sim.record_every), or shorten sim.duration / lengthen sim.dt")
    H = kernel.new_history(n, rec)
    CL = kernel.new_controller_log(n, every, rec, -1 if law is None else law.n_state)
    S = kernel.new_summary()
    kept = kernel.run(P, Q, seg[0], seg[1], seg[2], sched, True, H, CL, S, kernel.law_pointer(design),
                      *kernel.variant(P, Q))
    kernel.check_variant(S)
    sim = design.sim
    summ = summary_from_vector(S, sim.dt, sim.max_slip, sim.max_rotation, design.object.max_normal_force)
    summ["open_loop"] = normal_force is not None
    calls = 0 if (normal_force is not None or design.controller.kind == "constant") else int(S[L.S.rows]) // every + 1
    if int(S[L.S.status]) == kernel.LAW_NONFINITE:
        raise SimulationError(_law_failure(design, CL, min(calls, CL.shape[1]) - 1))
    if int(S[L.S.status]) != kernel.OK:
        raise SimulationError(f"simulation of {design.name}: {summ['stopped']} "
                              f"(N = {H[L.H.N, kept]:.6g} N, slip = {H[L.H.slip, kept]:.6g} m)")
    Hs = dict(zip(kernel.H_FIELDS, H[:, 1:kept + 1]))
    if law is not None:     # every call, with the state the law read: x_0, x_1, ...
        log = dict(zip(kernel.CL_FIELDS, CL[:len(L.CL), :calls]))
        log.update({f"x_{q}": CL[len(L.CL) + q, :calls] for q in range(law.n_state)})
    elif kernel.log_in_history(every, rec):
        log = {name: H[i, :calls] for name, i in _LOG_ROWS}
    else:
        log = dict(zip(kernel.CL_FIELDS, CL[:, :calls]))
    if summ["stopped"]:
        msg = f"not held: {summ['stopped']}"
    else:
        msg = f"held in {summ['final_mode']}" if summ["held"] else f"still sliding ({summ['final_mode']}) at the end"
    Hs["mode"] = Hs["mode"].astype(np.int64)
    initial = dict(zip(kernel.H_FIELDS, H[:, 0].tolist()))
    initial["mode"] = int(initial["mode"])
    return SimulationResult(design=design, **Hs, controller_log=log, initial=initial,
                            status=st.STOPPED if summ["stopped"] else st.COMPLETED, message=msg, summary_values=summ)


def setpoint_schedule(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """``(t, setpoint)``: the setpoints a setpoint gripper's law sends in an exact run of the design (s, N).

    The ``constant`` law sends ``controller.normal_force`` once, at ``t = 0``;
    the ``preview`` law one setpoint per call (every ``1/actuator.command_rate``).
    """
    if not design.actuator.setpoint:
        raise DesignError(f'actuator.interface = "{design.actuator.interface}": a setpoint schedule needs a '
                          'setpoint gripper (actuator.interface = "setpoint")')
    if design.controller.kind == "constant":
        return np.zeros(1), np.array([float(design.controller.normal_force)])
    log = simulate(design).controller_log
    return np.asarray(log["t"], dtype=float), np.asarray(log["u"], dtype=float)


def _law_failure(design: Design, CL: np.ndarray, k: int) -> str:
    """The one line of a custom law whose command or next state was not finite at its call ``k``."""
    t, Nm, Fm, Mm, u = (float(CL[f, k]) for f in L.CL)
    x = ", ".join(f"{v:.6g}" for v in CL[len(L.CL):, k])
    return (f"simulation of {design.name}: the custom law {format_value(design.controller.law)} gave a non-finite "
            f"command or next state (u = {u:.6g}) at t = {t:.6g} s on N_meas = {Nm:.6g} N, F_meas = {Fm:.6g} N, "
            f"M_o_meas = {Mm:.6g} N m, x = [{x}]")


def _schedule(design: Design, normal_force, n: int) -> np.ndarray:
    """The open-loop normal force of every row, or the kernel's empty schedule (closed loop)."""
    if normal_force is None:
        return kernel.NO_SCHEDULE
    if isinstance(normal_force, tuple) and len(normal_force) == 2:
        return normal_force_schedule(design, *normal_force)
    sched = np.ascontiguousarray(normal_force, dtype=float)
    if sched.shape != (n,) or not (np.all(np.isfinite(sched)) and np.all(sched >= 0)):
        raise DesignError(f"normal_force = array of shape {sched.shape}: must hold {n} finite values "
                          ">= 0 (one per row t_i = i*dt), or be a pair (t, N)")
    return sched
