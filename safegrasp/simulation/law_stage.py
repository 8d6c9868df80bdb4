"""The controller stage of a custom law inside the compiled loop (:func:`safegrasp.simulation.kernel.run`).

A custom law (``controller.kind = "custom"``, :mod:`safegrasp.custom`) is a
compiled C function; the loop receives its address as an integer argument
(:func:`safegrasp.simulation.kernel.law_pointer`; 0: none) and calls it
through :func:`call_law`, a numba intrinsic that casts the address to a
pointer to ::

    double sg_law(double t, double N, double F, double M_o,
                  const double *x, const double *p, double *x_next);

An integer, not a ctypes function object, because numba types an integer
argument in its C dispatcher, while a ctypes function is typed in Python at
every call (measured: tens of microseconds a call, a tenth of a 1000-step
constant-grip run of a built-in law that never calls it).

:func:`law_start` unpacks its initial state and parameters from ``P``
(:data:`safegrasp.physics.layout.LAW_AT`); :func:`law_call` is one call: it
logs what the law read (the measurement and the state) and what it
commanded, steps the state and returns the command the drive receives --
the law's own, limited to ``actuator.max_speed`` as the built-in laws limit
theirs -- and whether the command or the next state was not finite (the
loop then stops with status ``LAW_NONFINITE``).  Both are inlined into the
loop; the built-in laws never reach them.
"""
from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .. import jitcache
from ..physics import layout as L

__all__ = ["law_start", "law_call", "call_law", "law_log_rows", "STATE_ROW"]

#: The row of ``CL`` where a custom law's state starts (after those of :class:`safegrasp.physics.layout.CL`).
STATE_ROW = len(L.CL)


@intrinsic
def call_law(typingctx, address, t, N, F, M_o, x, p, x_next):
    """``sg_law(t, N, F, M_o, x.data, p.data, x_next.data)`` at the integer ``address`` (compiled code only)."""
    sig = types.float64(address, t, N, F, M_o, x, p, x_next)

    def codegen(context, builder, signature, args):
        a, tt, nn, ff, mm, xa, pa, xna = args
        dbl = ir.DoubleType()
        ptr = ir.PointerType(dbl)
        fn = builder.inttoptr(a, ir.FunctionType(dbl, [dbl, dbl, dbl, dbl, ptr, ptr, ptr]).as_pointer())
        data = [context.make_array(ty)(context, builder, val).data
                for ty, val in ((signature.args[5], xa), (signature.args[6], pa), (signature.args[7], xna))]
        return builder.call(fn, [tt, nn, ff, mm, *data])
    return sig, codegen


def law_log_rows(n_state: int) -> int:
    """Rows of a custom law's controller log: :class:`safegrasp.physics.layout.CL`, then one per state entry."""
    return STATE_ROW + int(n_state)


@njit(**jitcache.JIT, inline="always")
def law_start(P, Q):
    """``(x, x_next, p, nx)``: the law's state (its initial value ``x0``), room for the next state, its
    parameters and the state size."""
    nx, npar = Q[L.Q_law_states], Q[L.Q_law_params]
    xs, xn, pv = np.zeros(max(1, nx)), np.zeros(max(1, nx)), np.zeros(max(1, npar))
    for q in range(nx):
        xs[q] = P[L.LAW_AT + q]
    for q in range(npar):
        pv[q] = P[L.LAW_AT + nx + q]
    return xs, xn, pv, nx


@njit(**jitcache.JIT, inline="always")
def law_call(law, t, Nm, Fm, Mm, xs, xn, pv, nx, vmax, log, CL, col):
    """One call of the law at ``t``: ``(u, bad)``, ``u`` the drive's command (m/s), ``bad`` not finite.

    With ``log``, column ``col`` of ``CL`` gets ``t``, the measurement, the
    law's own command and the state it read; then the state steps to ``x_next``.
    """
    u = call_law(law, t, Nm, Fm, Mm, xs, pv, xn) if law != 0 else np.nan
    if log:
        CL[L.CL_t, col] = t
        CL[L.CL_N_meas, col] = Nm
        CL[L.CL_F_meas, col] = Fm
        CL[L.CL_M_o_meas, col] = Mm
        CL[L.CL_u, col] = u
        for q in range(nx):
            CL[STATE_ROW + q, col] = xs[q]
    z = u * 0.0        # nan exactly when u or an entry of x_next is not finite
    for q in range(nx):
        z += xn[q] * 0.0
        xs[q] = xn[q]
    if u > vmax:
        u = vmax
    elif u < -vmax:
        u = -vmax
    return u, z != z


# numba caches per file
jitcache.refresh(__name__)
