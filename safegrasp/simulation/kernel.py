"""The compiled closed-loop time stepper shared by :func:`safegrasp.simulate`
and the batch simulator.

A design is packed into a float vector ``P`` and an int vector ``Q`` (see
:func:`safegrasp.simulation.packing.pack`, also here as :func:`pack`; their entries are declared once in :mod:`safegrasp.physics.layout`);
:func:`run` steps one scenario and fills a summary vector ``S`` (and, if
asked, the time histories ``H`` and the controller's log ``CL``; when the
controller is called at exactly the kept rows, its log is part of the
history and ``CL`` is not written, see :func:`log_in_history`).  Keeping the
loop in one compiled function is what makes a 30 000-step closed loop take
milliseconds, and lets the batch simulator call exactly the same code per
scenario.

Time discretisation (step ``h``, rows ``i = 1..n`` at ``t_i = i*h``;
docs/physics.md sections 3.5 and 7), one stage per line of :func:`run`:

1. the drive: the jaws move exactly under the held command ``u`` (lag,
   acceleration limit, force stall; :mod:`safegrasp.physics.drive`):
   ``x_i``, ``N_i = min(k*max(x_i, 0), max_force)``; on a setpoint gripper
   the force follows the target of the setpoint that has arrived (sent
   ``actuator.latency`` earlier) through the gripper's own regulation,
   exactly (``setpoint_step``), and ``x_i = N_i/k``;
2. the contact: the exact proximal step with ``N_i`` and the free twist
   ``nu_hat = nu_{i-1} + (-h*g - (V(t_i) - V(t_{i-1})), 0)`` gives ``nu_i``
   and the friction ``(F_i, T_i)``; an ideal jaw velocity step is the
   impulse inside ``V(t_i) - V(t_{i-1})``; then ``y_i = y_{i-1} + h*w_i``,
   ``theta_i = theta_{i-1} + h*om_i``;
3. the sensor: the analog low-pass, then, every sensor period, a sample with
   noise and quantisation into the delay line (:mod:`safegrasp.physics.sensing`);
4. the controller: every controller period it reads the sample that has
   arrived (``sensor.delay`` after it was taken), updates its estimates and
   sets ``u`` for the steps that follow (zero-order hold;
   ``controller.rate = 0`` means every step); a custom law is a compiled C
   function passed to :func:`run` (:mod:`safegrasp.simulation.law_stage`);
5. the record: the kept history rows and the running summary.

At ``t = 0`` the sensor reads the initial state (the friction the first
step needs with ``N(0)``) and the controller makes its first call.  Every
row is self-consistent: ``(F_i, M_o_i)`` lies in the limit set of ``N_i``,
and ``nu_i = 0`` exactly in stick.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jitcache
from ..errors import SimulationError
from ..physics import layout as L
from ..physics.contact import STICK, prox_step
from ..physics.controllers import CONSTANT, CUSTOM, PREVIEW, feedback_step, law_step, speed_reset
from ..physics.drive import jaw_step, setpoint_step, setpoint_target, stall
from ..physics.layout import STATE_SIZE
from ..physics.sensing import measure, noise_key, sensor_filter, sensor_refill, sensor_start
from ..physics.setpoint import SETPOINT, setpoint_reset
from .law_stage import law_call, law_log_rows, law_start
from .packing import DIRECT_KEYS, Packed, law_pointer, pack
from .record import (LAW_NONFINITE, NO_VARIANT, NONFINITE, NOT_STOPPED, OK, STOP_ROTATION, STOP_SLIP, finish,
                     log_call, record_row, stop_code, store_stop, tally)

__all__ = ["pack", "Packed", "run", "variant", "check_variant", "jaw_velocity_grid", "P_FIELDS", "Q_FIELDS",
           "S_FIELDS", "H_FIELDS", "CL_FIELDS", "DIRECT_KEYS", "new_summary", "new_history", "new_controller_log",
           "history_rows", "controller_calls", "log_in_history", "controller_log_columns",
           "law_pointer", "NO_SCHEDULE", "OK", "NONFINITE", "LAW_NONFINITE", "NO_VARIANT", "NOT_STOPPED", "STOP_SLIP",
           "STOP_ROTATION"]

#: Names of the entries of the packed vectors and arrays, in order (:mod:`safegrasp.physics.layout`).
P_FIELDS, Q_FIELDS, S_FIELDS = L.names(L.P), L.names(L.Q), L.names(L.S)
H_FIELDS, CL_FIELDS = L.names(L.H), L.names(L.CL)


def new_summary():
    return np.zeros(len(L.S))


def history_rows(n_steps: int, record_every: int) -> int:
    """Columns of the history of a run of ``n_steps`` that keeps every ``record_every``-th row (and the last)."""
    return n_steps // record_every + (1 if n_steps % record_every else 0)


def controller_calls(n_steps: int, sample_every: int) -> int:
    """Controller calls of a run of ``n_steps`` (the first at ``t = 0``)."""
    return n_steps // sample_every + 1


def log_in_history(sample_every, record_every):
    """Whether the controller's log is a part of the history, and :func:`run` does not write ``CL``.

    That is when the controller is called every ``record_every`` steps: its
    calls are then the history's columns ``0, 1, ...`` (column 0 the call at
    ``t = 0``), and a second copy would cost a fifth of the recording.
    """
    return sample_every == record_every


# the same rule inlined into run (a Python call of a compiled one would compile it on its own)
_log_in_history = njit(**jitcache.JIT, inline="always")(log_in_history)


def controller_log_columns(n_steps: int, sample_every: int, record_every: int = 0) -> int:
    """Columns of the controller log ``CL`` of a run: every call, or none if :func:`log_in_history`."""
    return 0 if log_in_history(sample_every, record_every) else controller_calls(n_steps, sample_every)


def new_history(n_steps, record_every: int = 1):
    """The history array ``H`` of a run: the state at ``t = 0``, then every kept row."""
    return np.empty((len(L.H), 1 + history_rows(n_steps, record_every)))


def new_controller_log(n_steps, sample_every: int, record_every: int = 0, law_states: int = -1):
    """The controller log ``CL`` of a run (:func:`controller_log_columns`); a custom law's (``law_states >= 0``)
    has every call, and a row per state entry after those of :class:`safegrasp.physics.layout.CL`."""
    if law_states >= 0:
        return np.empty((law_log_rows(law_states), controller_calls(n_steps, sample_every)))
    return np.empty((len(L.CL), controller_log_columns(n_steps, sample_every, record_every)))


#: An empty schedule (closed loop).
NO_SCHEDULE = np.empty(0)


@njit(**jitcache.INNER)
def _jaw_velocity(t, j, seg_t, seg_v, seg_a, eps):
    # left-continuous V(t): a segment starting at t_s acts for t > t_s
    while j + 1 < seg_t.size and seg_t[j + 1] < t - eps:
        j += 1
    return seg_v[j] + seg_a[j] * (t - seg_t[j]), j


@njit(**jitcache.JIT)
def jaw_velocity_grid(seg_t, seg_v, seg_a, h, n):
    """``V(t_i)`` at ``t_i = i*h``, ``i = 0..n`` (m/s), exactly as :func:`run` evaluates it."""
    V = np.empty(n + 1)
    V[0] = seg_v[0]
    j = 0
    eps = 1e-9 * h
    for i in range(1, n + 1):
        V[i], j = _jaw_velocity(i * h, j, seg_t, seg_v, seg_a, eps)
    return V


def variant(P, Q) -> tuple:
    """``(preview, hardware, lawful, gripper)``, the last four arguments of :func:`run` for packed designs
    ``P, Q`` (one, or one row per scenario of a batch).

    Each is ``None`` when no scenario needs that code (the preview law, with
    its reflex and the setpoint law; a sensor with noise, quantisation or
    delay, with the noise generator; a custom law's calls; a setpoint
    gripper's drive), else ``True``.
    numba removes a test of an argument against ``None`` before it compiles,
    so a run compiled with ``None`` leaves that code out: each combination is
    a specialisation of its own, compiled (and cached) on its first use, and
    a first run compiles only what its design uses (issue 22).
    """
    # one rule for one run and a batch; one run's entries as Python numbers (numpy reductions cost more there)
    P, Q = np.asarray(P), np.asarray(Q)
    one = P.ndim == 1
    nf, nm, rf, rm = (P[..., f].item() if one else P[..., f] for f in
                      (L.P.noise_force, L.P.noise_moment, L.P.resolution_force, L.P.resolution_moment))
    kind, delay, iface = (Q[..., f].item() if one else Q[..., f] for f in
                          (L.Q.controller, L.Q.delay_samples, L.Q.interface))
    needs = (kind == PREVIEW, (nf > 0.0) | (nm > 0.0) | (rf > 0.0) | (rm > 0.0) | (delay != 0), kind == CUSTOM,
             iface == SETPOINT)
    return tuple(True if (x if one else x.any()) else None for x in needs)


@njit(**jitcache.JIT)
def run(P, Q, seg_t, seg_v, seg_a, N_sched, record, H, CL, S, law, preview, hardware, lawful, gripper):
    """Step one scenario; fill ``S`` (and ``H``, ``CL`` if ``record``).

    ``N_sched``: empty, or the prescribed normal force of every row (open
    loop: the controller is bypassed).  ``law``: the address of a custom
    law's compiled function (:func:`law_pointer`; called only when
    ``controller.kind = "custom"``, whose ``CL`` then has every call and the
    state; 0 there stops the run as a non-finite command).  ``preview``,
    ``hardware`` (the sensor), ``lawful`` (a custom law), ``gripper`` (a setpoint gripper): what the scenario
    may need, from :func:`variant` (``None``:
    that code is not compiled in; a scenario that needs it is not stepped: ``S[status] =``
    :data:`NO_VARIANT`, which :func:`check_variant` raises as a
    :class:`~safegrasp.errors.SimulationError`).  Returns the number of rows stepped
    (with ``record``: the number of rows kept, in ``H[:, 1:]``).
    """
    # one assignment a line: numba builds, iterates and unpacks a tuple assignment (~3 IR statements a name), and
    # plain-int indices (L.P_m for L.P.m, see the layout) are what the compile of the setup costs least (issue 22)
    m = P[L.P_m]
    I = P[L.P_I]
    c = P[L.P_c]
    b = P[L.P_b]
    mu = P[L.P_mu]
    g = P[L.P_g]
    h = P[L.P_h]
    k = P[L.P_k]
    tau = P[L.P_tau]
    a_max = P[L.P_max_accel]
    f_max = P[L.P_max_force]
    tol = P[L.P_tol]
    kind = Q[L.Q_controller]
    est = Q[L.Q_estimator]
    every = Q[L.Q_sample_every]
    n = Q[L.Q_n_steps]
    s_every, d, rec = Q[L.Q_sensor_every], Q[L.Q_delay_samples], Q[L.Q_record_every]
    sN = P[L.P_noise_force]
    sM = P[L.P_noise_moment]
    qF = P[L.P_resolution_force]
    qM = P[L.P_resolution_moment]
    # the loop's parameters as locals: the compiler cannot keep P's entries in registers across writes to S
    alpha = P[L.P_alpha]
    max_slip = P[L.P_max_slip]
    max_rot = P[L.P_max_rotation]
    contact = P[L.P_contact]
    kN = P[L.P_k_N]
    kmu = P[L.P_k_mu]
    v = P[L.P_v]
    vmax = P[L.P_max_speed]
    sF = P[L.P_sigma_F]
    sM_eff = P[L.P_sigma_M]
    eps = 1e-9 * h
    for q in range(S.size):
        S[q] = 0.0
    if _lacks_variant(P, Q, preview, hardware, lawful, gripper):
        S[L.S_status] = NO_VARIANT
        n = 0       # no step (the setup's code for what is missing is pruned; a return here costs 2 % of a run)
    open_loop = N_sched.size > 0
    N = N_sched[0] if open_loop else (P[L.P_normal_force] if kind == CONSTANT else P[L.P_N0])
    closed = kind != CONSTANT and not open_loop
    lag = math.exp(-h / tau) if tau > 0.0 else 0.0
    cs = np.empty(STATE_SIZE)       # speed_reset sets every entry
    speed_reset(cs, P, Q)           # controller_reset, its setpoint part below
    # a setpoint gripper: the setpoints on their way (row they take effect from, target), the target now
    setpoint = Q[L.Q_interface] == SETPOINT and not open_loop
    dL = Q[L.Q_latency_steps]
    f_floor = P[L.P_floor]
    res = P[L.P_setpoint_step]
    R = k * P[L.P_max_speed]
    q_head = 0
    q_n = 0
    u0_called = False
    s0 = 0.0
    # setpoint gripper, hardware sensor, custom law: behind tests of the variant arguments, pruned before typing
    if gripper is not None:
        if Q[L.Q_interface] == SETPOINT:
            setpoint_reset(cs, P, Q)
        q_cap = dL // every + 2
        # the setpoints in flight: an entry is read only after it is written (q_n), so no zero fill
        q_row = np.empty(q_cap, np.int64)
        q_T = np.empty(q_cap)
    if lawful is not None:
        xs, xn, pv, nx = law_start(P, Q)
    zero = np.int64(0)      # not the literal 0: numba would compile a callee once more for a literal argument
    false = zero < 0        # the same for False (stop_code's flag, the tally's)
    custom = closed and kind == CUSTOM
    bad = false
    u_lim = math.inf if setpoint else vmax      # on a setpoint gripper a custom law's command is a force (N)
    log = record and (kind == CUSTOM or not _log_in_history(every, rec))
    if gripper is not None and setpoint:
        if kind == CONSTANT:
            s0 = P[L.P_normal_force]
        elif Q[L.Q_closes] == 1:      # the grasp closes at the first setpoint: the law decides it at first touch
            if custom:
                if lawful is not None:
                    s0, bad = law_call(law, 0.0, 0.0, 0.0, 0.0, xs, xn, pv, nx, u_lim, log, CL, zero)
            elif preview is not None:    # the only other law a setpoint gripper takes
                s0 = law_step(cs, P, Q, seg_t, seg_v, seg_a, 0.0, 0.0, 0.0, 0.0, gripper)
            u0_called = True
        N = setpoint_target(s0, res, f_floor, f_max) if Q[L.Q_closes] == 1 else min(max(P[L.P_N0], f_floor), f_max)
        T_now = N
        if kind == CONSTANT or u0_called:
            q_row[0], q_T[0], q_n = dL + 1, setpoint_target(s0, res, f_floor, f_max), 1
    x = N / k

    # what the sensor reads at t = 0: the friction the first step needs with N(0)
    V_prev = seg_v[0]
    V1, _ = _jaw_velocity(h, zero, seg_t, seg_v, seg_a, eps)
    r0 = prox_step(-h * g - (V1 - V_prev), 0.0, N, m, I, mu, b, c, h, tol)
    Nf, Ff, Mf = N, r0[2], r0[3] + c * r0[2]
    # read only by the controller and the history: a constant grip without one need not draw it (counter noise)
    read = closed or record
    ideal = sN == 0.0 and sM == 0.0 and qF == 0.0 and qM == 0.0 and d == 0
    noisy = sN > 0.0 or sM > 0.0
    if hardware is not None:
        key = noise_key(Q[L.Q_seed])
        dev, words, line, B, Nm, Fm, Mm = sensor_start(key, n // s_every, d, ideal, noisy, sN, sM, qF, qM, Nf, Ff,
                                                       Mf, hardware)
    else:       # an ideal sensor (_lacks_variant): it reads the signal, as sensor_start's ideal sensor
        B = 1
        Nm = Nf
        Fm = Ff
        Mm = Mf
    slot = B                # the first sample draws the first block
    # counters instead of i % period: integer division costs more than the friction step's arithmetic
    to_sample = s_every
    to_call = every
    to_record = rec
    j_sample = 0
    k_call = zero
    u = 0.0
    if u0_called:
        u = s0
        if log and not custom:      # a custom law's call logged itself
            log_call(CL, zero, 0.0, 0.0, 0.0, 0.0, u)
    elif custom:
        if lawful is not None:
            u, bad = law_call(law, 0.0, Nm, Fm, Mm, xs, xn, pv, nx, u_lim, log, CL, zero)
        if gripper is not None and setpoint:
            q_row[0], q_T[0], q_n = dL + 1, setpoint_target(u, res, f_floor, f_max), 1
    elif closed:
        if kind != PREVIEW:     # the loop's call below, at t = 0
            u, cs[L.CS_mu_hat] = feedback_step(kind, est, cs[L.CS_mu_hat], Nm, Fm, Mm, b, mu, contact, sF, sM_eff,
                                               kmu, kN, v, vmax)
            cs[L.CS_u] = u
        elif preview is not None:
            u = law_step(cs, P, Q, seg_t, seg_v, seg_a, 0.0, Nm, Fm, Mm, gripper)
        if gripper is not None and setpoint:
            q_row[0], q_T[0], q_n = dL + 1, setpoint_target(u, res, f_floor, f_max), 1
        if log:
            log_call(CL, zero, 0.0, Nm, Fm, Mm, u)
    elif gripper is not None and setpoint:
        u = s0
    w = 0.0
    om = 0.0
    y = 0.0
    th = 0.0
    xd = 0.0
    F = 0.0
    Mo = 0.0
    j = zero
    mode = STICK
    rows = 0
    r_out = 0
    sumN = 0.0
    sumN2 = 0.0
    peakN = 0.0
    last_slide = zero       # typed, not literal: tally is compiled once
    was_stuck = false
    events = zero
    max_y = 0.0
    max_th = 0.0
    mu_used = cs[L.CS_mu_hat]
    if record:   # column 0: the state at t = 0, as the first controller call saw it
        seen = 0.0 if u0_called else 1.0     # a grasp that closed at its first setpoint: that call saw first touch
        r_out = record_row(H, zero, 0.0, N, Ff, Mf, 0.0, 0.0, 0.0, 0.0, x, mu_used, zero + STICK, V_prev, 0.0,
                           seen * Nm, seen * Fm, seen * Mm, u, cs[L.CS_c_hat], xd)
    for i in range(1, n + 1):
        t = i * h
        u_used = u
        mu_used = cs[L.CS_mu_hat]
        # 1. the drive
        if open_loop:
            N = N_sched[i - 1]
            x = N / k
        elif setpoint:
            if gripper is not None:
                while q_n > 0 and q_row[q_head] <= i:      # a setpoint that has arrived
                    T_now = q_T[q_head]
                    q_head = q_head + 1 if q_head + 1 < q_cap else 0
                    q_n -= 1
                N_old = N
                N = setpoint_step(N, T_now, h, tau, lag, R)
                x = N / k
                xd = (N - N_old) / (k * h)
        elif closed:
            x, xd = jaw_step(x, xd, u, h, tau, lag, a_max)
            x, xd, N = stall(x, xd, k, f_max)
        # 2. the contact
        Vt, j = _jaw_velocity(t, j, seg_t, seg_v, seg_a, eps)
        w, om, F, T, mode = prox_step(w - h * g - (Vt - V_prev), om, N, m, I, mu, b, c, h, tol)
        V_prev = Vt
        y += h * w
        th += h * om
        Mo = T + c * F
        # 3. the sensor
        Nf, Ff, Mf = sensor_filter(alpha, Nf, Ff, Mf, N, F, Mo)
        to_sample -= 1
        if to_sample == 0:
            to_sample = s_every
            j_sample += 1
            if not read:
                pass
            elif ideal:
                Nm, Fm, Mm = Nf, Ff, Mf
            elif hardware is not None:
                if slot == B:
                    slot = sensor_refill(key, j_sample, d, noisy, dev, words, line, hardware)
                Nq, Fq, Mq = measure(sN, sM, qF, qM, Nf, Ff, Mf, dev[3 * slot], dev[3 * slot + 1], dev[3 * slot + 2])
                if d == 0:
                    Nm, Fm, Mm = Nq, Fq, Mq
                else:               # into the delay line; out comes the reading d samples older
                    line[d + slot, 0], line[d + slot, 1], line[d + slot, 2] = Nq, Fq, Mq
                    Nm, Fm, Mm = line[slot, 0], line[slot, 1], line[slot, 2]
                slot += 1
        # 4. the controller
        to_call -= 1
        if to_call == 0:
            to_call = every
            if custom:
                k_call += 1
                if lawful is not None:
                    u, bad = law_call(law, t, Nm, Fm, Mm, xs, xn, pv, nx, u_lim, log, CL, k_call)
            elif closed:
                if kind == PREVIEW:
                    if preview is not None:
                        u = law_step(cs, P, Q, seg_t, seg_v, seg_a, t, Nm, Fm, Mm, gripper)
                else:   # the same law from plain floats: an array-passing call costs more than the law
                    u, cs[L.CS_mu_hat] = feedback_step(kind, est, cs[L.CS_mu_hat], Nm, Fm, Mm, b, mu, contact, sF,
                                                       sM_eff, kmu, kN, v, vmax)
                    cs[L.CS_u] = u
                if log:
                    k_call += 1
                    log_call(CL, k_call, t, Nm, Fm, Mm, u)
            if setpoint and closed:     # on its way: it takes effect latency steps after this row
                if gripper is not None:
                    slot_q = q_head + q_n if q_head + q_n < q_cap else q_head + q_n - q_cap
                    q_row[slot_q], q_T[slot_q] = i + dL + 1, setpoint_target(u, res, f_floor, f_max)
                    q_n += 1
        # 5. the record
        rows = i
        to_record -= 1
        if record and (to_record == 0 or i == n):
            to_record = rec
            r_out = record_row(H, r_out, t, N, F, Mo, w, om, y, th, x, mu_used, mode, Vt, u_used, Nm, Fm, Mm, u,
                               cs[L.CS_c_hat], xd)
        S[L.MODE_COUNTS + mode] += 1.0
        sumN, sumN2, peakN, last_slide, was_stuck, events, max_y, max_th = tally(
            i, N, y, th, mode, sumN, sumN2, peakN, last_slide, was_stuck, events, max_y, max_th)
        stop = stop_code(w, om, x, N, y, th, F, Mo, max_slip, max_rot, bad)
        if stop != NOT_STOPPED:
            store_stop(S, stop)
            # the last row stepped is always kept (its own call: one more test above costs 4 % of a run)
            if record and to_record != rec and i != n:
                r_out = record_row(H, r_out, t, N, F, Mo, w, om, y, th, x, mu_used, mode, Vt, u_used, Nm, Fm,
                                   Mm, u, cs[L.CS_c_hat], xd)
            break
    S[L.S_slip_events], S[L.S_max_abs_slip], S[L.S_max_abs_rotation] = events, max_y, max_th
    finish(S, rows, N, peakN, y, th, last_slide, mode, sumN, sumN2, mu_used, w, om, F, Mo, cs[L.CS_c_hat])
    S[L.S_episodes], S[L.S_first_episode] = cs[L.CS_episodes], cs[L.CS_first_episode]
    S[L.S_needed_force] = cs[L.CS_needed]
    return r_out - 1 if record else rows


# a status, not an exception: the code that raises one from compiled code costs more to compile than the run's setup;
# its sensor test is run's `ideal` again: passing that in instead measured 2 % slower runs (the loop's code layout)
@njit(**jitcache.INNER)
def _lacks_variant(P, Q, preview, hardware, lawful, gripper):
    """Whether the scenario needs code its variant of :func:`run` was compiled without (:func:`variant`)."""
    kind = Q[L.Q_controller]
    quiet = (P[L.P_noise_force] == 0.0 and P[L.P_noise_moment] == 0.0 and P[L.P_resolution_force] == 0.0
             and P[L.P_resolution_moment] == 0.0 and Q[L.Q_delay_samples] == 0)
    return ((preview is None and kind == PREVIEW) or (hardware is None and not quiet)
            or (gripper is None and Q[L.Q_interface] == SETPOINT) or (lawful is None and kind == CUSTOM))


def check_variant(S) -> None:
    """Raise :class:`~safegrasp.errors.SimulationError` if :func:`run` refused a scenario (``S``: its summary
    vector, or a batch's ``(n, len(S))`` array) because a variant argument was ``None`` that it needs."""
    bad = np.flatnonzero(np.asarray(S).reshape(-1, len(L.S))[:, L.S.status] == NO_VARIANT)
    if bad.size:
        raise SimulationError(f"kernel.run: scenario {bad[0]} needs code compiled out of this variant (its "
                              "preview law, sensor noise/delay, setpoint gripper or custom law; see kernel.variant)")


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
