"""The record stage of the simulator's loop (:func:`safegrasp.simulation.kernel.run`, stage 5): the kept
history rows, the controller's log, the running summary and why a run stopped.

Every function here is compiled code that only the kernel calls; the status
and stop codes are the kernel's (``S[status]``, ``S[stopped]``).
"""
from __future__ import annotations

from numba import njit

from .. import jitcache
from ..physics import layout as L
from ..physics.contact import INCIPIENT_ROTATIONAL

__all__ = ["OK", "NONFINITE", "LAW_NONFINITE", "NO_VARIANT", "NOT_STOPPED", "STOP_SLIP", "STOP_ROTATION",
           "STOP_NONFINITE", "STOP_LAW", "store_stop", "tally", "stop_code", "finish", "log_call", "record_row"]

# status / stopped codes (S[status], S[stopped]); LAW_NONFINITE: a custom law's command or next state was not
# finite; NO_VARIANT: the scenario needs code this variant of run was compiled without (nothing stepped);
# STOP_NONFINITE and STOP_LAW only between the loop's stages
OK, NONFINITE, LAW_NONFINITE, NO_VARIANT = 0, 1, 2, 3
NOT_STOPPED, STOP_SLIP, STOP_ROTATION, STOP_NONFINITE, STOP_LAW = 0, 1, 2, 3, 4


@njit(**jitcache.INNER)
def store_stop(S, stop):
    """Why the run stopped, into ``S``: a non-finite state or law output in ``status``, else ``stopped``."""
    if stop == STOP_NONFINITE:
        S[L.S_status] = NONFINITE
    elif stop == STOP_LAW:
        S[L.S_status] = LAW_NONFINITE
    else:
        S[L.S_stopped] = stop


# the stages inlined into the loop take and return scalars only: an array passed to an inlined function costs a
# reference count per step (measured: 10 % of a run), so the loop itself writes S, H and the delay line
@njit(**jitcache.STAGE)
def tally(i, N, y, th, mode, sumN, sumN2, peakN, last_slide, was_stuck, events, max_y, max_th):
    """Fold step ``i`` into the running summary: force sums and peak, slide events, largest |slip| and |rotation|."""
    sumN += N
    sumN2 += N * N
    if N > peakN:
        peakN = N
    if mode > INCIPIENT_ROTATIONAL:
        if last_slide < i - 1 and was_stuck:
            events += 1           # slid again after having stuck
        last_slide = i
    else:
        was_stuck = True
    if abs(y) > max_y:
        max_y = abs(y)
    if abs(th) > max_th:
        max_th = abs(th)
    return sumN, sumN2, peakN, last_slide, was_stuck, events, max_y, max_th


@njit(**jitcache.STAGE)
def stop_code(w, om, x, N, y, th, F, Mo, max_slip, max_rot, law_bad):
    """Whether the run ends at this step: :data:`STOP_LAW` (a custom law's non-finite output, ``law_bad``),
    :data:`STOP_NONFINITE`, :data:`STOP_SLIP`, :data:`STOP_ROTATION` or 0."""
    if law_bad:
        return STOP_LAW
    # all finite exactly when this sum is not NaN (x*0 is +-0 or NaN): one test, not eight (2.7 % of a run)
    z = w * 0.0 + om * 0.0 + x * 0.0 + N * 0.0 + y * 0.0 + th * 0.0 + F * 0.0 + Mo * 0.0
    if z != z:
        return STOP_NONFINITE
    if abs(y) > max_slip:
        return STOP_SLIP
    if abs(th) > max_rot:
        return STOP_ROTATION
    return NOT_STOPPED


@njit(**jitcache.INNER)
def finish(S, rows, N, peakN, y, th, last_slide, mode, sumN, sumN2, mu_hat, w, om, F, Mo, c_hat):
    """The summary's final values (the running ones are already in ``S``)."""
    S[L.S_rows] = rows
    S[L.S_final_N] = N
    S[L.S_peak_N] = peakN
    S[L.S_slip] = y
    S[L.S_rotation] = th
    S[L.S_last_slide_row] = last_slide
    S[L.S_final_mode] = mode
    S[L.S_mean_N] = sumN / rows
    S[L.S_final_mu_hat] = mu_hat
    S[L.S_final_w] = w
    S[L.S_final_om] = om
    S[L.S_mean_N2] = sumN2 / rows
    S[L.S_final_F] = F
    S[L.S_final_M_o] = Mo
    S[L.S_final_c_hat] = c_hat


@njit(**jitcache.INNER)
def log_call(CL, col, t, Nm, Fm, Mm, u):
    """Write controller call ``col`` into the log (in the order of :class:`safegrasp.physics.layout.CL`)."""
    CL[L.CL_t, col] = t
    CL[L.CL_N_meas, col] = Nm
    CL[L.CL_F_meas, col] = Fm
    CL[L.CL_M_o_meas, col] = Mm
    CL[L.CL_u, col] = u


@njit(**jitcache.INNER)
def record_row(H, r, t, N, F, Mo, w, om, y, th, x, mu_hat, mode, Vt, command, Nm, Fm, Mm, u, c_hat, xd):
    """Write history row ``r`` (in the order of :class:`safegrasp.physics.layout.H`); returns ``r + 1``."""
    H[L.H_t, r] = t
    H[L.H_N, r] = N
    H[L.H_F, r] = F
    H[L.H_M_o, r] = Mo
    H[L.H_w, r] = w
    H[L.H_om, r] = om
    H[L.H_slip, r] = y
    H[L.H_rotation, r] = th
    H[L.H_x, r] = x
    H[L.H_mu_hat, r] = mu_hat
    H[L.H_mode, r] = mode
    H[L.H_jaw_velocity, r] = Vt
    H[L.H_command, r] = command
    H[L.H_N_meas, r] = Nm
    H[L.H_F_meas, r] = Fm
    H[L.H_M_o_meas, r] = Mm
    H[L.H_u, r] = u
    H[L.H_c_hat, r] = c_hat
    H[L.H_jaw_speed, r] = xd
    return r + 1


# numba caches per file; the kernel embeds this code
jitcache.refresh(__name__)
