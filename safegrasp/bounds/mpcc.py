"""The slip-allowed least-force problem as an MPCC on K taxels (used by :mod:`safegrasp.bounds.slip_allowed`).

Decision variables on the grid ``t_k = k*dt`` (all scaled to O(1)):
states ``(w, y, om, theta, x)`` at ``k = 0..n``, jaw speed ``u`` per step, and
per step ``k = 1..n`` and taxel ``j`` (position ``z_j``, load ``n_jk =
share_j N_k``): the friction ``f_jk = mu n_jk (1 - 2 alpha_jk)`` with
``0 <= alpha_jk <= 1``, and the slip velocity split ``s_jk = w_k + om_k (z_j -
c) = p_jk - q_jk`` with ``p, q >= 0``.  The point Coulomb law of the taxel in
the implicit (backward-Euler) step is the pair of complementarity conditions

    0 <= p_jk  _|_  1 - alpha_jk >= 0,      0 <= q_jk  _|_  alpha_jk >= 0

(sliding up forces ``f = -mu n``, sliding down ``f = +mu n``, otherwise
``|f| <= mu n`` and ``s = 0``): the maximal-dissipation step of
:mod:`safegrasp.simulation.kernel` with the taxels' limit set.  All inequalities
except the relaxed complementarity are simple bounds on variables, so the
KKT systems stay small (``detect_simple_bounds``).

Homotopy.  A Scholtes-type relaxation replaces the conditions of step ``k``
by ``sum_j p_jk (1 - alpha_jk) + q_jk alpha_jk <= eps`` (every term is
``>= 0`` on the bounds, so ``eps = 0`` is exactly complementarity); ``eps``
is driven from ``EPS[0]`` to ``EPS[-1]`` by factors of 10, each solve warm-
started (primal and dual) from the last.  The exact limit ``eps = 0`` is then
taken by identification: at the last relaxed solution each taxel and step is
classified as sliding up (``p > 1 - alpha``), sliding down (``q > alpha``) or
sticking, and the smooth NLP with that active set fixed by bounds -- ``alpha
= 1, q = 0``; ``alpha = 0, p = 0``; or ``p = q = 0`` -- is solved; its
solution satisfies complementarity exactly.  In that polish a step that
sticks must also transmit its wrench through the exact line's limit set
(the rotated cone of :func:`safegrasp.physics.symbolic.limit_set_residuals`, a subset
of the taxels' set), so it sticks in the exact simulator too from the same
state.  If the polish fails, the last relaxed solution is kept and its
``eps`` and residual are reported.

Scaling: ``N`` by the largest no-slip requirement ``Ns``; velocities by
``vs = sqrt(2 g slip_tol)``; slip and rotation by their tolerances; each
shooting constraint by one step of its unbalanced load.
"""
from __future__ import annotations

import numpy as np

from ..physics import symbolic
from ..util.cache import LRUCache
from .requirement import trapezoid_weights

__all__ = ["Mpcc", "get", "EPS"]

#: The relaxation parameters of the homotopy (scaled complementarity products).
EPS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)

# Each stage starts from the last one's primal-dual point with a small barrier parameter.
_IPOPT = {"print_level": 0, "sb": "yes", "tol": 1e-8, "max_iter": 1000, "mu_strategy": "adaptive",
          "acceptable_iter": 0, "warm_start_init_point": "yes", "mu_init": 1e-4, "warm_start_bound_push": 1e-6,
          "warm_start_mult_bound_push": 1e-6}
#: "No bound" for parametric bounds (CasADi parameters must be finite; IPOPT reads >= 1e19 as infinite).
_INF = 1e20
#: IPOPT statuses accepted as converged (the status is kept in the stage record).
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_PROBLEMS = LRUCache(4)


def get(n, K, kind, has_N0, has_rate, hold):
    """The cached problem of this structure (built on first use)."""
    key = (n, K, kind, has_N0, has_rate, hold)
    return _PROBLEMS.get(key, lambda: Mpcc(*key))


def _exact_set_where_stuck(opti, Nt, Ft, Mt, Sm, sig):
    """The exact line's rotated-cone limit set on the scaled wrench of the steps with ``sig = 1``.

    Elsewhere the constraints are relaxed by a constant (``sig = 0``), so one
    structure serves the relaxed homotopy and the exact polish.
    """
    off = 100 * (1 - sig)
    opti.subject_to(Nt * (Nt - Sm) - Ft * Ft + off >= 0)
    opti.subject_to(Nt - Sm + off >= 0)
    opti.subject_to(Sm - Mt + off >= 0)
    opti.subject_to(Sm + Mt + off >= 0)
    opti.subject_to(opti.bounded(0, Sm, 10))


def _set_objective(opti, zN, kind):
    """Minimise the trapezoid mean, mean square or peak of the scaled ``N``; returns the peak variable or None."""
    import casadi as ca
    w = trapezoid_weights(zN.shape[1] - 1)
    if kind == "mean":
        opti.minimize(ca.mtimes(zN, w))
        return None
    if kind == "squared":
        opti.minimize(ca.mtimes(zN * zN, w))
        return None
    tp = opti.variable()
    opti.subject_to(zN <= tp)
    opti.minimize(tp)
    return tp


class Mpcc:
    """One MPCC structure; :meth:`solve_homotopy` runs the relaxation and the exact polish.

    The taxel positions enter as parameters (``zeta``, per unit width), so
    one structure serves every object and layout with the same ``K``.
    """

    def __init__(self, n, K, kind, has_N0, has_rate, hold):
        import casadi as ca
        self.ca, self.n, self.K, self.kind = ca, n, K, kind
        opti = ca.Opti()
        Z = opti.variable(5, n + 1)     # scaled (w, y, om, theta, N)
        Un = opti.variable(1, n)        # scaled jaw closing speed
        Al = opti.variable(K, n)        # alpha: f = mu n (1 - 2 alpha)
        Pn = opti.variable(K, n)        # p / vs (sliding up)
        Qn = opti.variable(K, n)        # q / vs (sliding down)
        Sm = opti.variable(1, n)        # |M_o| slack / (mu Ns b/4), for the exact limit set in stick steps
        P = opti.parameter(len(symbolic.PARAMS))
        h, dV, Ns = opti.parameter(), opti.parameter(1, n), opti.parameter()
        vs, ys, ths = opti.parameter(), opti.parameter(), opti.parameter()     # velocity, slip, rotation scales
        zeta, share = opti.parameter(K), opti.parameter(K)                      # taxel positions / b, load shares
        slip_tol, rot_tol, eps = opti.parameter(), opti.parameter(), opti.parameter()
        lbA, ubA = opti.parameter(K, n), opti.parameter(K, n)                   # active-set fixing by bounds
        ubP, ubQ = opti.parameter(K, n), opti.parameter(K, n)
        sig = opti.parameter(1, n)                                              # 1: stick step (exact set)
        m, I, c, b, mu, k, g, _ = (P[i] for i in range(len(symbolic.PARAMS)))
        oms = vs / b
        us = Ns / (k * 0.01)
        scale = ca.vertcat(vs, ys, oms, ths, Ns / k)
        X = ca.repmat(scale, 1, n + 1) * Z
        U = us * Un
        z = b * zeta
        Nk = Ns * Z[4, 1:]                                  # N_k, k = 1..n (N)
        lam = 1 - 2 * Al                                    # f_jk / (mu n_jk)
        F = mu * Nk * ca.mtimes(share.T, lam)
        T = mu * Nk * ca.mtimes((share * (z - c)).T, lam)
        step = symbolic.step_function().map(n)
        Xn = step(X[:, :-1], U, F, T, P, h, dV)
        eq_scale = ca.vertcat(g * h, h * vs, 2 * h * mu * Ns * b / (4 * I), h * oms, 0.01 * Ns / k)
        opti.subject_to((X[:, 1:] - Xn) / ca.repmat(eq_scale, 1, n) == 0)
        opti.subject_to(Z[0:4, 0] == 0)
        if hold:   # held at the end: no relative motion over the last step (t_{n-1} to t_n)
            opti.subject_to(Z[0, n - 1:] == 0)
            opti.subject_to(Z[2, n - 1:] == 0)
        # slip velocity of each taxel, split into its up and down parts
        s = ca.repmat(Z[0, 1:], K, 1) + ca.repmat(Z[2, 1:], K, 1) * ca.repmat((z - c) / b, 1, n)
        opti.subject_to(s - (Pn - Qn) == 0)
        opti.subject_to(opti.bounded(lbA, Al, ubA))
        opti.subject_to(opti.bounded(0, Pn, ubP))
        opti.subject_to(opti.bounded(0, Qn, ubQ))
        opti.subject_to(ca.sum1(Pn * (1 - Al) + Qn * Al) <= eps)    # relaxed complementarity, one row per step
        # In a stick step the resultant must also lie in the exact line's limit set (which the taxels'
        # set contains): a step that sticks in the model then sticks in the exact simulator too.
        # Active only where sig = 1 (the polish); elsewhere relaxed by a constant.
        _exact_set_where_stuck(opti, Z[4, 1:], F / (mu * Ns), (T + c * F) / (mu * Ns * b / 4), Sm, sig)
        opti.subject_to(opti.bounded(-slip_tol / ys, Z[1, 1:], slip_tol / ys))
        opti.subject_to(opti.bounded(-rot_tol / ths, Z[3, 1:], rot_tol / ths))
        opti.subject_to(Z[4, :] >= 0)
        self.N0 = self.vmax = None
        if has_N0:
            self.N0 = opti.parameter()
            opti.subject_to(Z[4, 0] == self.N0 / Ns)
        if has_rate:
            self.vmax = opti.parameter()
            opti.subject_to(opti.bounded(-self.vmax / us, Un, self.vmax / us))
        self.tp = _set_objective(opti, Z[4, :], kind)
        opti.solver("ipopt", {"expand": True, "print_time": False, "error_on_fail": False,
                              "detect_simple_bounds": True}, dict(_IPOPT))
        self.opti = opti
        self.v = dict(Z=Z, Un=Un, Al=Al, Pn=Pn, Qn=Qn, Sm=Sm)
        self.p = dict(P=P, h=h, dV=dV, Ns=Ns, vs=vs, ys=ys, ths=ths, zeta=zeta, share=share, slip_tol=slip_tol,
                      rot_tol=rot_tol, eps=eps, lbA=lbA, ubA=ubA, ubP=ubP, ubQ=ubQ, sig=sig)

    # ------------------------------------------------------------------
    def set_params(self, Pv, h, dV, Ns, vs, ys, ths, N0, vmax, zeta, share):
        o, p = self.opti, self.p
        o.set_value(p["P"], Pv)
        o.set_value(p["h"], h)
        o.set_value(p["dV"], np.asarray(dV).reshape(1, -1))
        for name, val in (("Ns", Ns), ("vs", vs), ("ys", ys), ("ths", ths), ("zeta", zeta), ("share", share)):
            o.set_value(p[name], val)
        if self.N0 is not None:
            o.set_value(self.N0, N0)
        if self.vmax is not None:
            o.set_value(self.vmax, vmax)
        self.Ns, self.vs, self.h = Ns, vs, h
        self.zeta, self.share = np.asarray(zeta, dtype=float), np.asarray(share, dtype=float)

    def initial_guess(self, N, c, b, mu, mga):
        """Warm start at a no-slip trajectory ``N`` (N, k = 0..n): still object, least-norm taxel friction."""
        o, v, n, K = self.opti, self.v, self.n, self.K
        N = np.asarray(N, dtype=float)
        o.set_initial(v["Z"], np.vstack([np.zeros((4, n + 1)), (N / self.Ns).reshape(1, -1)]))
        o.set_initial(v["Un"], (np.diff(N) * 0.01 / (self.h * self.Ns)).reshape(1, -1))   # N' = k u
        # stick wrench F = m (g + a)/2, M_o = c F: least-norm lam = f/(mu n) with sum = F, moment = M_o
        F = 0.5 * mga[1:]
        Nk = np.maximum(N[1:], 1e-9)
        G = np.vstack([self.share, self.share * b * self.zeta])                 # 2 x K
        rhs = np.vstack([F, c * F]) / (mu * Nk)
        lam = np.clip(G.T @ np.linalg.solve(G @ G.T, rhs), -1.0, 1.0)
        o.set_initial(v["Al"], 0.5 * (1.0 - lam))
        o.set_initial(v["Pn"], np.zeros((K, n)))
        o.set_initial(v["Qn"], np.zeros((K, n)))
        Mt = 4.0 * (N[1:] / self.Ns) * ((self.share * self.zeta) @ lam)
        o.set_initial(v["Sm"], np.minimum(np.abs(Mt), 10.0).reshape(1, n))
        if self.tp is not None:
            o.set_initial(self.tp, float(np.max(N)) / self.Ns)

    def _solve(self, eps, fix=None):
        o, p, K, n = self.opti, self.p, self.K, self.n
        if fix is None:
            fix = dict(lbA=np.zeros((K, n)), ubA=np.ones((K, n)), ubP=np.full((K, n), _INF),
                       ubQ=np.full((K, n), _INF), sig=np.zeros((1, n)))
        for name, val in fix.items():
            o.set_value(p[name], val)
        o.set_value(p["eps"], eps)
        try:
            sol = o.solve_limited()
        except RuntimeError:            # IPOPT reported failure (infeasible, restoration failed, ...)
            sol = None
        st = o.stats()
        ok = sol is not None and bool(st.get("success", False)) and st.get("return_status") in _CONVERGED
        return sol, ok, st.get("return_status", "unknown"), int(st.get("iter_count", 0))

    def _warm(self, sol):
        o = self.opti
        o.set_initial(sol.value_variables())
        o.set_initial(o.lam_g, sol.value(o.lam_g))

    def values(self, sol):
        v, K, n = self.v, self.K, self.n
        return dict(Z=np.asarray(sol.value(v["Z"])), Al=np.asarray(sol.value(v["Al"])).reshape(K, n),
                    Pn=np.asarray(sol.value(v["Pn"])).reshape(K, n),
                    Qn=np.asarray(sol.value(v["Qn"])).reshape(K, n))

    def _moment(self, vals):
        """Scaled M_o / (mu Ns b/4) of the taxel friction per step."""
        Nk = vals["Z"][4, 1:]
        lam = 1 - 2 * vals["Al"]
        return 4.0 * Nk * ((self.share * self.zeta) @ lam)

    @staticmethod
    def residual(vals):
        """Largest scaled complementarity product ``max(p (1 - alpha), q alpha)``."""
        A = vals["Al"]
        return float(max(np.max(np.abs(vals["Pn"] * (1 - A))), np.max(np.abs(vals["Qn"] * A))))

    def solve_homotopy(self, slip_tol, rot_tol, eps_seq=EPS):
        """Run the relaxation homotopy and the exact polish at the given model tolerances.

        Returns ``(vals, info)``; ``info`` has ``stages`` (eps, status,
        iterations), ``iterations`` (total), ``exact`` (polish succeeded),
        ``eps`` (of the returned solution; 0 when exact), ``residual`` and
        ``status``.  ``vals`` is None if the first stage failed.
        """
        o, p, K, n = self.opti, self.p, self.K, self.n
        o.set_value(p["slip_tol"], slip_tol)
        o.set_value(p["rot_tol"], rot_tol)
        stages, total, last, last_eps = [], 0, None, None
        for eps in eps_seq:
            sol, ok, status, it = self._solve(eps)
            total += it
            stages.append({"eps": eps, "status": status, "iterations": it})
            if not ok:
                if last is None:
                    return None, dict(stages=stages, iterations=total, exact=False, eps=eps, residual=None,
                                      status=status)
                break
            last, last_eps = sol, eps
            self._warm(sol)
        vals = self.values(last)
        # The exact limit: fix the active sets identified at the last relaxed solution.  A step sticks
        # if every taxel's slip is below sqrt(eps): then p = q = 0 and every alpha is free.  In a
        # sliding step a saturated taxel keeps its side (alpha = 1 with q = 0, or alpha = 0 with
        # p = 0) and an unsaturated one -- the pivot of a rotational slip, whose ICR sits on a taxel
        # -- sticks (p = q = 0, alpha free).
        A, Pv, Qv = vals["Al"], vals["Pn"], vals["Qn"]
        tau = np.sqrt(last_eps)
        slide = np.max(np.abs(Pv - Qv), axis=0) > tau
        sat = np.minimum(A, 1 - A) <= tau
        up = slide[None, :] & sat & (A > 0.5)
        down = slide[None, :] & sat & (A <= 0.5)
        zero, one, big = np.zeros((K, n)), np.ones((K, n)), np.full((K, n), _INF)
        fix = dict(lbA=np.where(up, 1.0, zero), ubA=np.where(down, 0.0, one),
                   ubP=np.where(up, big, zero), ubQ=np.where(down, big, zero),
                   sig=(~slide).astype(float).reshape(1, n))
        # a feasible start for the |M_o| slack of the stick steps
        o.set_initial(self.v["Sm"], np.minimum(np.abs(self._moment(vals)), 10.0).reshape(1, n))
        sol, ok, status, it = self._solve(1.0, fix)
        total += it
        stages.append({"eps": 0.0, "status": status, "iterations": it, "sliding_steps": int(slide.sum())})
        if ok:
            vals = self.values(sol)
            self._warm(sol)
            return vals, dict(stages=stages, iterations=total, exact=True, eps=0.0, residual=self.residual(vals),
                              status=status)
        return vals, dict(stages=stages, iterations=total, exact=False, eps=last_eps,
                          residual=self.residual(vals), status=stages[-2]["status"])
