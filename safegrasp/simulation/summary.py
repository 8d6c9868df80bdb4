"""The summary rules of a run, written once: what the kernel's summary vector ``S`` means.

:func:`summarize` turns the rows of ``S`` (one per scenario; a single run is
one row) into named arrays with array operations, so that a single run
(:class:`safegrasp.SimulationResult`), a batch (:class:`safegrasp.BatchResult`),
sweeps, validation, tuning and verification all read the same rules:

``held``
    the run ends in a stick mode (zero relative twist) and was not stopped
    (by ``sim.max_slip``, ``sim.max_rotation``, a non-finite state or a
    custom law's non-finite command or next state);
``crushed``
    the peak normal force exceeded ``object.max_normal_force``; the
    ``crush_margin`` is ``max_normal_force - peak`` (N; nan without a limit);
``settle_time``
    the time after which the object stays in stick to the end (s; nan
    unless held);
``mode_time``
    the time spent in each of the five modes (s);
``stop_reason``
    an index into :data:`STOP_CODES`;
``slip_episodes``, ``first_reflex_time``
    the slip episodes the preview law's reflex opened, and when the first
    did (s; nan without one; docs/physics.md section 8.2);
``grip_limited``, ``needed_force``
    the preview law needed more than its cap (the crush limit less a
    margin): holding was impossible without crushing, by the law's own
    evidence, and it held at the cap; ``needed_force`` is the largest force it
    needed (N; nan when it never did).  :func:`summary_dict` names this case
    ("needs 31.2 N, limit 25 N"), apart from an ordinary slip.

:func:`meets` is the acceptance rule of tuning, validation and verification:
held within the final slip and rotation tolerances, and not crushed.
"""
from __future__ import annotations

import numpy as np

from ..physics import layout as L
from ..physics.contact import MODES
from .record import LAW_NONFINITE, NONFINITE, OK, STOP_ROTATION, STOP_SLIP   # the kernel's codes

__all__ = ["summarize", "summary_dict", "meets", "stop_message", "grip_limit_message", "STOP_CODES", "OK", "NONFINITE",
           "LAW_NONFINITE", "STOP_SLIP", "STOP_ROTATION"]

#: Why a run stopped early, as stored in ``stop_reason`` (0: it ran to the end).
#: ("law non-finite": a custom law's command or next state was not finite.)
STOP_CODES = ("none", "slip", "rotation", "non-finite", "law non-finite")
_NONFINITE_STOP, _LAW_STOP = STOP_CODES.index("non-finite"), STOP_CODES.index("law non-finite")
_STICK_MODES = 3        # MODES[:3] are the stick modes (stick, incipient translational, incipient rotational)
_COUNTS = slice(int(L.MODE_COUNTS), int(L.MODE_COUNTS) + len(MODES))     # the five modes' entries, in order
_SIZE = len(L.S)


def summarize(S, dt, crush_limit) -> dict:
    """The summary fields of every row of ``S`` (shape ``(n, len(layout.S))``, or one row).

    Parameters
    ----------
    S : array_like
        Kernel summary vectors (:class:`safegrasp.physics.layout.S`).
    dt : float or ndarray
        The simulator step of each row (s).
    crush_limit : float or ndarray
        ``object.max_normal_force`` of each row (N; nan: no limit).

    Returns
    -------
    dict of ndarray
        One entry per row: ``scenario_status`` (0 finite, 1 not: a state, or a
        custom law's output, which ``stop_reason`` tells apart), ``stop_reason``,
        ``held``, ``final_mode``, ``steps``, ``duration``, the force, slip and
        rotation fields, ``settle_time``, ``mode_time`` (``(n, 5)``),
        ``crushed``, ``crush_margin`` and the final estimates.
    """
    # one transposed copy: every field a contiguous row of it (a copy per field costs more than the rules)
    C = np.array(np.asarray(S, dtype=float).reshape(-1, _SIZE).T, order="C")
    n = C.shape[1]
    h = np.asarray(dt, dtype=float)
    h = h if h.shape == (n,) else np.full(n, float(h))
    code = C[L.S_status].astype(np.int64)
    status = (code != OK).astype(np.int64)
    stop = C[L.S_stopped].astype(np.int64)
    stop[code == NONFINITE] = _NONFINITE_STOP
    stop[code == LAW_NONFINITE] = _LAW_STOP
    final_mode = C[L.S_final_mode].astype(np.int64)
    held = (final_mode < _STICK_MODES) & (stop == 0)
    steps = C[L.S_rows].astype(np.int64)
    settle = C[L.S_last_slide_row] * h
    settle[~held] = np.nan
    margin = np.asarray(crush_limit, dtype=float) - C[L.S_peak_N]          # nan without a limit
    episodes, first, needed = C[L.S_episodes], C[L.S_first_episode].copy(), C[L.S_needed_force].copy()
    first[episodes <= 0] = np.nan
    limited = needed > 0
    needed[~limited] = np.nan
    return {
        "scenario_status": status, "stop_reason": stop, "held": held, "final_mode": final_mode,
        "steps": steps, "duration": steps * h,
        "final_normal_force": C[L.S_final_N], "peak_normal_force": C[L.S_peak_N], "mean_normal_force": C[L.S_mean_N],
        "rms_normal_force": np.sqrt(C[L.S_mean_N2]), "slip": C[L.S_slip], "rotation": C[L.S_rotation],
        "max_abs_slip": C[L.S_max_abs_slip], "max_abs_rotation": C[L.S_max_abs_rotation],
        "settle_time": settle, "mode_time": C[_COUNTS].T * h[:, None],
        "final_mu_hat": C[L.S_final_mu_hat], "final_friction": C[L.S_final_F], "final_moment": C[L.S_final_M_o],
        "slip_events": C[L.S_slip_events].astype(np.int64), "final_c_hat": C[L.S_final_c_hat],
        "crush_margin": margin, "crushed": margin < 0,
        "slip_episodes": episodes.astype(np.int64), "first_reflex_time": first,
        "grip_limited": limited, "needed_force": needed,
    }


def meets(held, slip, rotation, crushed, slip_tol: float, rot_tol: float) -> np.ndarray:
    """Held with ``|slip| <= slip_tol`` (m) and ``|rotation| <= rot_tol`` (rad) at the end, and not crushed."""
    return (np.asarray(held, dtype=bool) & (np.abs(slip) <= slip_tol) & (np.abs(rotation) <= rot_tol)
            & ~np.asarray(crushed, dtype=bool))


def stop_message(reason: int, t_end: float, max_slip: float, max_rotation: float) -> str | None:
    """Why a run ended early, in one line (None if it ran to the end)."""
    if reason == _NONFINITE_STOP:
        return f"non-finite state at t = {t_end:.6g} s"
    if reason == _LAW_STOP:
        return f"the custom law's command or next state was not finite at t = {t_end:.6g} s"
    if reason == STOP_SLIP:
        return f"|slip| exceeded sim.max_slip = {max_slip:g} m at t = {t_end:.6g} s"
    if reason == STOP_ROTATION:
        return f"|rotation| exceeded sim.max_rotation = {max_rotation:g} rad at t = {t_end:.6g} s"
    return None


def grip_limit_message(needed: float, limit: float | None) -> str:
    """The run whose holding needed more than the crush limit allows, in one line: ``needs 31.2 N, limit 25 N``."""
    if limit is None:
        return f"needs {needed:.1f} N, more than the drive's force"
    return f"needs {needed:.1f} N, limit {limit:g} N"


def summary_dict(fields: dict, i: int, max_slip: float, max_rotation: float, has_limit: bool) -> dict:
    """Row ``i`` of :func:`summarize`'s fields as the JSON-serialisable summary of one run.

    What :meth:`safegrasp.SimulationResult.summary` and
    :meth:`safegrasp.BatchResult.summaries` give (``None`` where the arrays
    hold nan: no settle time unless held, no crush margin without a limit).
    """
    f = {k: v[i] for k, v in fields.items()}
    held = bool(f["held"])
    return {
        "held": held,
        "final_normal_force": float(f["final_normal_force"]),
        "peak_normal_force": float(f["peak_normal_force"]),
        "mean_normal_force": float(f["mean_normal_force"]),
        "rms_normal_force": float(f["rms_normal_force"]),
        "slip": float(f["slip"]),
        "rotation": float(f["rotation"]),
        "max_abs_slip": float(f["max_abs_slip"]),
        "max_abs_rotation": float(f["max_abs_rotation"]),
        "settle_time": float(f["settle_time"]) if held else None,
        "final_mode": MODES[int(f["final_mode"])],
        "mode_time": {m: float(x) for m, x in zip(MODES, f["mode_time"])},
        "final_mu_hat": float(f["final_mu_hat"]),
        "final_friction": float(f["final_friction"]),
        "final_moment": float(f["final_moment"]),
        "slip_events": int(f["slip_events"]),
        "final_c_hat": float(f["final_c_hat"]),
        "crushed": bool(f["crushed"]),
        "crush_margin": float(f["crush_margin"]) if has_limit else None,
        "slip_episodes": int(f["slip_episodes"]),
        "first_reflex_time": float(f["first_reflex_time"]) if f["slip_episodes"] > 0 else None,
        "needed_force": float(f["needed_force"]) if f["grip_limited"] else None,
        "grip_limited": grip_limit_message(float(f["needed_force"]), float(f["crush_margin"] + f["peak_normal_force"])
                                           if has_limit else None) if f["grip_limited"] else None,
        "duration": float(f["duration"]),
        "steps": int(f["steps"]),
        "stopped": stop_message(int(f["stop_reason"]), float(f["duration"]), max_slip, max_rotation),
    }

