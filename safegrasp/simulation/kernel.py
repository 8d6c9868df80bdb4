"""The compiled closed-loop time stepper shared by :func:`safegrasp.simulate`
and the batch simulator.

A design is packed into a float vector ``P`` and an int vector ``Q`` (see
:func:`pack`); :func:`run` steps one scenario and fills a summary vector
``S`` (and, if asked, the time histories ``H``).  Keeping the loop in one
compiled function is what makes a 30 000-step closed loop take milliseconds,
and lets the batch simulator call exactly the same code per scenario.

Time discretisation (step ``h``, rows ``i = 1..n`` at ``t_i = i*h``):

1. the controller samples the (filtered) measurement of row ``i-1`` every
   ``Q[2]`` steps, updates ``mu_hat`` and holds its command ``u`` (zero-order
   hold; ``controller.rate = 0`` means every step);
2. the jaws move exactly under the held command (with the actuator lag, if
   any): ``x_i``, ``N_i = k*max(x_i, 0)``;
3. the exact proximal step (docs/physics.md section 3) with ``N_i`` and the free
   twist ``nu_hat = nu_{i-1} + (-h*g - (V(t_i) - V(t_{i-1})), 0)`` gives
   ``nu_i`` and the friction ``(F_i, T_i)``; an ideal jaw velocity step is the
   impulse inside ``V(t_i) - V(t_{i-1})``;
4. positions ``y_i = y_{i-1} + h*w_i``, ``theta_i = theta_{i-1} + h*om_i``.

Every row is therefore self-consistent: ``(F_i, M_o_i)`` lies in the limit
set of ``N_i``, and ``nu_i = 0`` exactly in stick.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..design.design import Design
from ..design.motion import motion_segments
from ..physics.contact import INCIPIENT_ROTATIONAL, STICK, prox_step
from ..physics.controllers import CONSTANT, CONTROLLERS, command_kernel, demand_kernel
from ..physics.estimators import ESTIMATORS, KNOWN, update_estimate_kernel
from ..util import jitcache

__all__ = ["pack", "run", "jaw_velocity_grid", "P_FIELDS", "S_FIELDS", "H_FIELDS", "new_summary", "new_history", "NO_SCHEDULE"]

#: Names of the entries of the parameter vector ``P``.
P_FIELDS = ("m", "I", "c", "b", "mu", "k", "g", "k_N", "k_mu", "v", "normal_force", "h", "max_slip",
            "max_rotation", "tol", "N0", "max_speed", "tau", "alpha")
#: Names of the entries of the integer vector ``Q``.
Q_FIELDS = ("controller", "estimator", "sample_every", "n_steps")
#: Names of the entries of the summary vector ``S``.
S_FIELDS = ("status", "stopped", "rows", "final_N", "peak_N", "slip", "rotation", "last_slide_row",
            "final_mode", "mean_N", "final_mu_hat", "n_stick", "n_inc_trans", "n_inc_rot", "n_trans",
            "n_rot", "max_abs_slip", "max_abs_rotation", "final_w", "final_om", "mean_N2", "final_F",
            "final_M_o", "slip_events")
#: Names of the rows of the history array ``H``.
H_FIELDS = ("t", "N", "F", "M_o", "w", "om", "slip", "rotation", "x", "mu_hat", "mode", "jaw_velocity",
            "command")


# status / stopped codes
OK, NONFINITE = 0, 1
NOT_STOPPED, STOP_SLIP, STOP_ROTATION = 0, 1, 2


def pack(design: Design):
    """Pack a design for :func:`run`.

    Returns
    -------
    P : ndarray, float64, shape (len(P_FIELDS),)
    Q : ndarray, int64, shape (4,)
    seg : tuple of three float64 arrays
        Jaw-velocity segments ``(t_start, v_start, accel)`` of
        :func:`safegrasp.design.motion_segments`.
    """
    o, ct, cn, sim, act = design.object, design.contact, design.controller, design.sim, design.actuator
    h = sim.dt
    ck, ek = CONTROLLERS.index(cn.kind), ESTIMATORS.index(design.estimator.kind)
    fc = design.sensor.cutoff
    P = np.array([
        o.mass, o.inertia, o.com_offset, ct.width, ct.friction, ct.stiffness, sim.gravity,
        cn.k_N if cn.k_N is not None else 0.0,
        cn.k_mu if cn.k_mu is not None else 0.0,
        cn.v if cn.v is not None else 0.0,
        cn.normal_force if cn.normal_force is not None else 0.0,
        h, sim.max_slip, sim.max_rotation, sim.incipient_tol,
        act.initial_normal_force if act.initial_normal_force is not None else 0.0,
        act.max_speed if act.max_speed is not None else math.inf,
        act.time_constant,
        math.exp(-2.0 * math.pi * fc * h) if fc > 0 else 0.0,
    ], dtype=np.float64)
    every = int(round(1.0 / (cn.rate * h))) if cn.rate > 0 else 1
    Q = np.array([ck, ek, every, sim.n_steps], dtype=np.int64)
    seg = tuple(np.asarray(a, dtype=np.float64) for a in motion_segments(design))
    return P, Q, seg


def new_summary():
    return np.zeros(len(S_FIELDS))


def new_history(n_steps):
    return np.empty((len(H_FIELDS), n_steps))


#: An empty schedule (closed loop).
NO_SCHEDULE = np.empty(0)


@njit(cache=True, nogil=True)
def _jaw_velocity(t, j, seg_t, seg_v, seg_a, eps):
    # left-continuous V(t): a segment starting at t_s acts for t > t_s
    while j + 1 < seg_t.size and seg_t[j + 1] < t - eps:
        j += 1
    return seg_v[j] + seg_a[j] * (t - seg_t[j]), j


@njit(cache=True, nogil=True)
def jaw_velocity_grid(seg_t, seg_v, seg_a, h, n):
    """``V(t_i)`` at ``t_i = i*h``, ``i = 0..n`` (m/s), exactly as :func:`run` evaluates it."""
    V = np.empty(n + 1)
    V[0] = seg_v[0]
    j = 0
    eps = 1e-9 * h
    for i in range(1, n + 1):
        V[i], j = _jaw_velocity(i * h, j, seg_t, seg_v, seg_a, eps)
    return V


@njit(cache=True, nogil=True)
def run(P, Q, seg_t, seg_v, seg_a, N_sched, record, H, S):
    """Step one scenario; fill ``S`` (and ``H[:, :rows]`` if ``record``).

    ``N_sched``: empty, or the prescribed normal force of every row (open
    loop: the controller is bypassed).  Returns the number of rows stepped.
    """
    m, I, c, b, mu, k, g = P[0], P[1], P[2], P[3], P[4], P[5], P[6]
    kN, kmu, v, Nc, h = P[7], P[8], P[9], P[10], P[11]
    max_slip, max_rot, tol, N0, vmax, tau, alpha = P[12], P[13], P[14], P[15], P[16], P[17], P[18]
    ck, ek, every, n = Q[0], Q[1], Q[2], Q[3]
    eps = 1e-9 * h

    for q in range(S.size):
        S[q] = 0.0
    w = 0.0
    om = 0.0
    y = 0.0
    th = 0.0
    xd = 0.0
    if ck == CONSTANT:
        N = Nc
    else:
        N = N0
    x = N / k
    open_loop = N_sched.size > 0
    if open_loop:
        N = N_sched[0]
        x = N / k
    mu_hat = mu if ek == KNOWN else 0.0
    lag = math.exp(-h / tau) if tau > 0.0 else 0.0

    # what the sensor reads at t = 0: the friction the first step needs with N(0)
    j = 0
    V_prev = seg_v[0]
    V1, _ = _jaw_velocity(h, 0, seg_t, seg_v, seg_a, eps)
    r0 = prox_step(-h * g - (V1 - V_prev), 0.0, N, m, I, mu, b, c, h, tol)
    Nf = N
    Ff = r0[2]
    Mf = r0[3] + c * r0[2]
    u = 0.0
    sumN = 0.0
    sumN2 = 0.0
    peakN = 0.0
    last_slide = 0
    was_stuck = False
    mode = STICK
    rows = 0
    F = 0.0
    Mo = 0.0
    for i in range(1, n + 1):
        t = i * h
        if open_loop:
            N = N_sched[i - 1]
            x = N / k
        elif ck != CONSTANT:
            if (i - 1) % every == 0:
                mu_hat = update_estimate_kernel(ek, mu_hat, Ff, Mf, Nf, b, mu)
                u = command_kernel(Nf, demand_kernel(ck, Ff, Mf, mu_hat, kmu, b), kN, v)
                if u > vmax:
                    u = vmax
                elif u < -vmax:
                    u = -vmax
            if tau > 0.0:
                x += u * h + (xd - u) * tau * (1.0 - lag)
                xd = u + (xd - u) * lag
            else:
                x += u * h
                xd = u
            N = k * x if x > 0.0 else 0.0
        Vt, j = _jaw_velocity(t, j, seg_t, seg_v, seg_a, eps)
        dV = Vt - V_prev
        V_prev = Vt
        w, om, F, T, mode = prox_step(w - h * g - dV, om, N, m, I, mu, b, c, h, tol)
        y += h * w
        th += h * om
        Mo = T + c * F
        if alpha > 0.0:
            Nf = alpha * Nf + (1.0 - alpha) * N
            Ff = alpha * Ff + (1.0 - alpha) * F
            Mf = alpha * Mf + (1.0 - alpha) * Mo
        else:
            Nf = N
            Ff = F
            Mf = Mo
        rows = i
        if record:
            r = i - 1
            H[0, r] = t
            H[1, r] = N
            H[2, r] = F
            H[3, r] = Mo
            H[4, r] = w
            H[5, r] = om
            H[6, r] = y
            H[7, r] = th
            H[8, r] = x
            H[9, r] = mu_hat
            H[10, r] = mode
            H[11, r] = Vt
            H[12, r] = u
        sumN += N
        sumN2 += N * N
        if N > peakN:
            peakN = N
        S[11 + mode] += 1.0
        if mode > INCIPIENT_ROTATIONAL:
            if last_slide < i - 1 and was_stuck:
                S[23] += 1.0      # slid again after having stuck
            last_slide = i
        else:
            was_stuck = True
        if abs(y) > S[16]:
            S[16] = abs(y)
        if abs(th) > S[17]:
            S[17] = abs(th)
        if not (math.isfinite(w) and math.isfinite(om) and math.isfinite(x) and math.isfinite(N)
                and math.isfinite(y) and math.isfinite(th) and math.isfinite(F) and math.isfinite(Mo)):
            S[0] = NONFINITE
            break
        if abs(y) > max_slip:
            S[1] = STOP_SLIP
            break
        if abs(th) > max_rot:
            S[1] = STOP_ROTATION
            break
    S[2] = rows
    S[3] = N
    S[4] = peakN
    S[5] = y
    S[6] = th
    S[7] = last_slide
    S[8] = mode
    S[9] = sumN / rows
    S[10] = mu_hat
    S[18] = w
    S[19] = om
    S[20] = sumN2 / rows
    S[21] = F
    S[22] = Mo
    return rows


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
