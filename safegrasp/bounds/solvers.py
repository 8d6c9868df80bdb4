"""The two solvers of the no-slip trajectory bound (used by :mod:`safegrasp.bounds.no_slip`).

Each problem is built once per structure ``(n, objective, N0 given, rate
limited)`` and cached; a solve only sets parameter values.  Both return
``(N, iterations, solver_status)`` or raise :class:`SolverError`.

cvxpy / Clarabel (second-order-cone program), per grid point ``k``:
variables ``N_k >= 0``, friction ``F_k``, ``M_o,k`` and ``S_k >= |M_o,k|``;
stick ``2 F_k = m (g + a_k)``, ``M_o,k = c F_k``; the exact limit set as the
rotated cone ``F_k^2 <= (mu N_k)(mu N_k - 4 S_k/b)``, written
``||(2 F_k, 4 S_k/b)|| <= 2 mu N_k - 4 S_k/b``; rate ``|N_{k+1} - N_k| <=
R dt``; ``N_0 = N0``.  Forces are scaled by the largest requirement (and
``N0``), so that Clarabel's absolute tolerances mean the same for a 10 N
and a 10^9 N problem.  Feasibility is decided by the closed form
(:func:`safegrasp.bounds.requirement.first_violation`), so Clarabel
reporting a feasible problem infeasible is numerical trouble, and is
reported as such (status ``numerical_error``), never as infeasibility.

CasADi / IPOPT on :mod:`safegrasp.physics.symbolic` (multiple shooting, ``expand=True``):
states ``(w, y, om, theta, x)`` at every grid point, jaw speed ``u`` per
interval, friction ``(F, M_o, S)`` per grid point; shooting constraints
``X_{k} = step(X_{k-1}, u_{k-1}, F_k, T_k)`` (the simulator's scheme); no slip
``w_k = om_k = 0``; at ``t_0`` the continuous equations of motion with
``w' = om' = 0``; the limit set by :func:`safegrasp.physics.symbolic.limit_set_residuals`;
``N = k x``; ``|u| <= max_speed``.  Variables are scaled to O(1).
"""
from __future__ import annotations

import warnings
import numpy as np

from ..errors import SolverError
from ..physics import symbolic
from ..util.cache import LRUCache
from .requirement import first_violation, trapezoid_weights

__all__ = ["solve_cvxpy", "solve_casadi", "force_scale", "IPOPT_OPTIONS"]

_PROBLEMS = LRUCache(8)

#: IPOPT options of the bound (silent; tight tolerance so both solvers agree to 1e-6 or better).
IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "tol": 1e-10, "acceptable_iter": 0, "max_iter": 3000,
                 "bound_relax_factor": 0.0,
                 "mu_strategy": "adaptive"}


#: Clarabel's own default iteration limit.
_CLARABEL_MAX_ITER = 200


# --------------------------------------------------------------------------
# cvxpy + Clarabel
# --------------------------------------------------------------------------

def solve_cvxpy(kind, p, max_iter=None):
    """The second-order-cone program, built with the scenario's numbers as constants.

    Built per solve on purpose: cvxpy's parametrised (DPP) form keeps a
    parameter-to-data tensor that grows like ``n^2`` (27 GiB at 30 000
    steps), while the constant form canonicalises in linear time and is as
    fast at 1000 steps.
    """
    import cvxpy as cp
    n = p["mga"].size - 1
    sc = p["scenario"]
    c, mu, q = sc["object.com_offset"], sc["contact.friction"], 4.0 / p["design"].contact.width
    Ns = force_scale(p)           # every force in units of Ns: O(1) numbers for any magnitude of the motion
    N = cp.Variable(n + 1, nonneg=True, name="N")
    F = cp.Variable(n + 1, name="F")
    M = cp.Variable(n + 1, name="M_o")
    S = cp.Variable(n + 1, name="S")
    muN = mu * N
    # stick: 2 F_k = m (g + a_k), M_o = c F; the parabola as the rotated cone F^2 <= (mu N)(mu N - 4|M_o|/b)
    cons = [2 * F == p["mga"] / Ns, M == c * F, S >= M, S >= -M,
            cp.SOC(2 * muN - q * S, cp.vstack([2 * F, q * S]), axis=0)]
    if p["rate"] is not None:
        Rdt = p["rate"] * p["h"] / Ns
        cons += [cp.diff(N) <= Rdt, -cp.diff(N) <= Rdt]
    if p["N0"] is not None:
        cons.append(N[0] == p["N0"] / Ns)
    w = trapezoid_weights(n)
    if kind == "mean":
        obj = w @ N
    elif kind == "squared":
        obj = cp.sum(cp.multiply(w, cp.square(N)))
    else:
        obj = cp.max(N)
    prob = cp.Problem(cp.Minimize(obj), cons)
    opts = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10,
                max_iter=_CLARABEL_MAX_ITER if max_iter is None else int(max_iter))
    try:
        with warnings.catch_warnings():   # the status below says what happened, once
            warnings.simplefilter("ignore")
            prob.solve(solver=cp.CLARABEL, **opts)
    except cp.error.SolverError as e:
        raise SolverError(f"cvxpy/Clarabel failed: {str(e).splitlines()[0]}", status="solver_error") from None
    st = prob.status
    it = prob.solver_stats.num_iters if prob.solver_stats is not None else None
    if st != cp.OPTIMAL or N.value is None:
        if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE, cp.UNBOUNDED, cp.UNBOUNDED_INACCURATE) and _feasible(p):
            # the closed form says the problem is feasible: this is numerical trouble, not infeasibility
            raise SolverError(f"cvxpy/Clarabel: numerical trouble: it reports the problem {st}, but it is feasible "
                              f"(the least envelope exists; peak requirement {Ns:.6g} N); try --solver casadi "
                              f"({it} iterations)", status="numerical_error", iterations=it)
        what = {"user_limit": "stopped at its iteration limit",
                "optimal_inaccurate": "stopped with an inaccurate solution"}.get(st, f"status {st}")
        raise SolverError(f"cvxpy/Clarabel: {what} (status {st}, {it} iterations)", status=st, iterations=it)
    # the interior-point round-off (~1e-10 of the scale) can leave N a hair below the requirement, where the
    # exact simulator would slip by ~1e-11 m: lift it onto the requirement (N >= N_req holds exactly)
    r = np.asarray(p["r"], dtype=float)
    return np.maximum(Ns * np.asarray(N.value, dtype=float), np.maximum(r, 0.0)), int(it or 0), st


def _feasible(p) -> bool:
    """Whether the problem has a solution, by the closed form (the least envelope exists)."""
    if p["N0"] is None:
        return True
    R = np.inf if p["rate"] is None else p["rate"] * p["h"]
    return first_violation(np.maximum(np.asarray(p["r"], dtype=float), 0.0), R, p["N0"]) is None


def force_scale(p) -> float:
    """The force unit of the scaled problems (N): the largest requirement or ``N0``, at least 1e-6 N."""
    r = np.asarray(p["r"], dtype=float)
    return float(max(np.max(r[np.isfinite(r)], initial=0.0), p["N0"] or 0.0, 1e-6))


# --------------------------------------------------------------------------
# CasADi Opti + IPOPT
# --------------------------------------------------------------------------

class _Casadi:
    def __init__(self, n, kind, has_N0, has_rate):
        import casadi as ca
        self.ca = ca
        opti = ca.Opti()
        Z = opti.variable(5, n + 1)         # scaled states (w, y, om, theta, x)
        Un = opti.variable(1, n)            # scaled jaw closing speed
        Fn = opti.variable(1, n + 1)        # scaled friction per grid point
        Mn = opti.variable(1, n + 1)
        Sn = opti.variable(1, n + 1)        # |M_o| slack
        P = opti.parameter(len(symbolic.PARAMS))   # (m, I, c, b, mu, k, g, a0)
        h = opti.parameter()
        dV = opti.parameter(1, n)
        Ns = opti.parameter()               # force scale (N)
        m, I, c, b, mu, k, g, a0 = (P[i] for i in range(len(symbolic.PARAMS)))
        fs = mu * Ns                        # friction scale (N)
        ms = fs * b / 4                     # moment scale (N m)
        vs = g * h                          # one step of unbalanced gravity (m/s)
        oms = 2 * h * ms / I                # one step of unbalanced moment (rad/s)
        us = Ns / (k * 0.01)                # jaw speed that changes N by Ns in 10 ms (m/s)
        scale = ca.vertcat(vs, h * vs, oms, h * oms, Ns / k)
        X = ca.repmat(scale, 1, n + 1) * Z
        U = us * Un
        F, M, S = fs * Fn, ms * Mn, ms * Sn
        T = M - c * F
        N = Ns * Z[4, :]                    # N = k x
        step = symbolic.step_function().map(n)
        Xn = step(X[:, :-1], U, F[:, 1:], T[:, 1:], P, h, dV)
        opti.subject_to(Z[:, 1:] == Xn / ca.repmat(scale, 1, n))
        opti.subject_to(Z[1, 0] == 0)       # y(0) = 0
        opti.subject_to(Z[3, 0] == 0)       # theta(0) = 0
        opti.subject_to(Z[0, :] == 0)       # no slip: w = 0 (and w(0) = 0) ...
        opti.subject_to(Z[2, :] == 0)       # ... om = 0
        # at t_0: held statically, w' = om' = 0 under the initial acceleration
        xdot0 = symbolic.rhs(X[:, 0], U[0], F[0], T[0], P)
        opti.subject_to(xdot0[0] / g == 0)
        opti.subject_to(xdot0[2] * I / ms == 0)
        r1, r2 = symbolic.limit_set_residuals(F, S, N, mu, b)
        opti.subject_to(r1 / fs ** 2 >= 0)
        opti.subject_to(r2 / fs >= 0)
        opti.subject_to(Sn - Mn >= 0)
        opti.subject_to(Sn + Mn >= 0)
        opti.subject_to(Z[4, :] >= 0)
        if has_N0:
            self.N0 = opti.parameter()
            opti.subject_to(N[0] / Ns == self.N0 / Ns)
        if has_rate:
            self.vmax = opti.parameter()
            opti.subject_to(opti.bounded(-self.vmax / us, Un, self.vmax / us))
        w = trapezoid_weights(n)
        z = Z[4, :]
        if kind == "mean":
            obj = ca.mtimes(z, w)
        elif kind == "squared":
            obj = ca.mtimes(z * z, w)
        else:
            tp = opti.variable()
            opti.subject_to(z <= tp)
            obj = tp
            self.tp = tp
        opti.minimize(obj)
        self.opti, self.Z, self.Un, self.Fn, self.Mn, self.Sn = opti, Z, Un, Fn, Mn, Sn
        self.P, self.h, self.dV, self.Ns, self.kind = P, h, dV, Ns, kind
        self.max_iter = None

    def _set_solver(self, max_iter):
        opts = dict(IPOPT_OPTIONS)
        if max_iter is not None:
            opts["max_iter"] = int(max_iter)
        if opts != self.max_iter:
            self.opti.solver("ipopt", {"expand": True, "print_time": False, "error_on_fail": False}, opts)
            self.max_iter = opts

    def solve(self, p, max_iter):
        opti = self.opti
        self._set_solver(max_iter)
        d, sc = p["design"], p["scenario"]
        Pv = symbolic.param_vector(d, sc, a=p["a0"])
        r = p["r"]
        Ns = float(max(np.max(r), 1e-6))
        opti.set_value(self.P, Pv)
        opti.set_value(self.h, p["h"])
        opti.set_value(self.dV, p["dV"].reshape(1, -1))
        opti.set_value(self.Ns, Ns)
        if p["N0"] is not None:
            opti.set_value(self.N0, p["N0"])
        if p["rate"] is not None:
            opti.set_value(self.vmax, d.actuator.max_speed)
        # neutral initial guess: a constant grip above the largest requirement, still jaws
        n = r.size - 1
        N_init = 1.1 * Ns if p["N0"] is None else max(1.1 * Ns, p["N0"])
        opti.set_initial(self.Z, np.vstack([np.zeros((4, n + 1)), np.full((1, n + 1), N_init / Ns)]))
        opti.set_initial(self.Un, np.zeros((1, n)))
        c = sc["object.com_offset"]
        b = d.contact.width
        mu = sc["contact.friction"]
        Fg = 0.5 * p["mga"]
        opti.set_initial(self.Fn, (Fg / (mu * Ns)).reshape(1, -1))
        opti.set_initial(self.Mn, (c * Fg / (mu * Ns * b / 4)).reshape(1, -1))
        opti.set_initial(self.Sn, (np.abs(c * Fg) / (mu * Ns * b / 4) + 1e-3).reshape(1, -1))
        if self.kind == "peak":
            opti.set_initial(self.tp, N_init / Ns)
        try:
            sol = opti.solve_limited()
        except RuntimeError:        # Opti raises for a failure that is not a limit (infeasible, ...)
            sol = None
        st = opti.stats()
        status = st.get("return_status", "unknown")
        it = int(st.get("iter_count", -1))
        if sol is None or not st.get("success", False) or status not in ("Solve_Succeeded",
                                                                        "Solved_To_Acceptable_Level"):
            what = {"Maximum_Iterations_Exceeded": "stopped at its iteration limit",
                    "Infeasible_Problem_Detected": "found the problem infeasible",
                    "Restoration_Failed": "failed in its feasibility restoration"}.get(status, "did not converge")
            raise SolverError(f"CasADi/IPOPT {what} (status {status}, {it} iterations)", status=status,
                              iterations=it)
        N = Ns * np.asarray(sol.value(self.Z[4, :]), dtype=float).ravel()
        return np.maximum(N, 0.0), it, status


def solve_casadi(kind, p, max_iter=None):
    n = p["mga"].size - 1
    key = ("casadi", n, kind, p["N0"] is not None, p["rate"] is not None)
    return _PROBLEMS.get(key, lambda: _Casadi(n, kind, key[3], key[4])).solve(p, max_iter)
