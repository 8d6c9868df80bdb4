"""Linear analysis of the stick-mode force loop, with python-control.

In stick the friction wrench is fixed by the motion (``F = m*(g + a)/2``,
``M_o = c*F``), so the force demand ``D = k_mu*|F|/mu_hat`` (``force``) or
``k_mu*N_req(F, M_o)`` (``limit_surface``) is a constant input and the loop
from the commanded closing speed ``u`` to the normal force is linear:

    u = v - k_N*(N_meas - D),    x' = xd,  tau*xd' = u - xd,    N = k*x,

with the measured ``N_meas`` the force-sensor output.  The controller
samples ``N_meas`` every ``T_s = 1/controller.rate`` and holds ``u``
(zero-order hold); ``controller.rate = 0`` means every simulation step, i.e.
``T_s = sim.dt``.  The model is exactly the simulator's
(:mod:`safegrasp.simulation.kernel`): per step ``dt`` the jaw moves exactly under the
held command (the lag ``actuator.time_constant`` is exact under a ZOH) and
the sensor filter ``sensor.cutoff`` is the first-order low-pass
``N_meas <- alpha*N_meas + (1 - alpha)*N``, ``alpha = exp(-2*pi*fc*dt)``,
applied every step; lifting over the ``M = T_s/dt`` steps of a sample
period gives the sampled plant ``G(z)`` from ``u`` to ``N_meas``.  Without
lag and filter ``G(z) = k*T_s/(z - 1)`` and the closed-loop pole is
``1 - k*k_N*T_s`` (docs/physics.md section 4).

:func:`linear_analysis` gives the transfer functions, closed-loop poles,
gain, phase and modulus margins, bandwidth, the largest stable ``k_N`` at
that rate, the step response of ``N`` on the simulator's rows (equal to the
exact simulator's in stick, ``tests/test_analysis.py``) and the same figures
for the continuous-time loop ``L(s) = k_N*k/(s*(tau*s + 1)) * wc/(s + wc)``.
:func:`rate_stability` says at which controller rates given gains are
stable.  The tuner's stability constraint (:mod:`safegrasp.tuning`) is
:func:`max_k_N`: the largest ``k_N`` whose sampled loop has the modulus
margin ``min |1 + L| = 1/||S||_inf`` of ``[tuning] stability_margin``.

Not modelled (it is a stick-mode, small-signal analysis): slip, the
actuator speed limit (saturation), and the running-maximum estimators
(``mu_hat`` is taken constant, ``= mu``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..physics.closed_form import settled_force
from ..util.io import finite_or_none
from ..design.design import Design
from .margins import (bandwidth, freq_grid, freqresp, is_stable, margins, max_stable_gain, modulus_margin,
                           tf_coeffs)

__all__ = ["LoopAnalysis", "linear_analysis", "sampled_plant", "continuous_plant", "max_stable_gain",
           "modulus_margin", "max_k_N", "rate_stability", "sample_every"]


# --------------------------------------------------------------------------
# the plant, per simulator step, sampled, continuous
# --------------------------------------------------------------------------

def sample_every(design: Design, rate: float | None = None) -> int:
    """Simulator steps per controller sample (``rate = 0``: 1)."""
    r = design.controller.rate if rate is None else rate
    return int(round(1.0 / (r * design.sim.dt))) if r and r > 0 else 1


def _step_matrices(k, tau, alpha, dt):
    """One simulator step under a held command: ``z+ = A z + B u``; outputs ``N = C_N z``, ``N_meas = C_m z``.

    States ``x`` (m), then ``xd`` (m/s) if ``tau > 0``, then ``N_meas`` (N) if ``alpha > 0``.
    """
    lag = math.exp(-dt / tau) if tau > 0 else 0.0
    a = tau * (1.0 - lag)            # x+ = x + a*xd + (dt - a)*u
    rows, B = [[1.0]], [dt - a]
    if tau > 0:
        rows[0].append(a)
        rows.append([0.0, lag])
        B.append(1.0 - lag)
    n = len(rows)
    A = np.zeros((n, n))
    for i, r in enumerate(rows):
        A[i, :len(r)] = r
    B = np.array(B, dtype=float)
    C_N = np.zeros(n)
    C_N[0] = k
    if alpha > 0:   # N_meas+ = alpha*N_meas + (1 - alpha)*k*x+
        A2 = np.zeros((n + 1, n + 1))
        A2[:n, :n] = A
        A2[n, :n] = (1.0 - alpha) * k * A[0]
        A2[n, n] = alpha
        B = np.append(B, (1.0 - alpha) * k * B[0])
        A, C_N = A2, np.append(C_N, 0.0)
        C_m = np.zeros(n + 1)
        C_m[n] = 1.0
    else:
        C_m = C_N.copy()
    return A, B, C_N, C_m


def _lift(A, B, M):
    """``(A^M, sum_{j<M} A^j B)`` from one power of the augmented matrix."""
    n = A.shape[0]
    E = np.zeros((n + 1, n + 1))
    E[:n, :n] = A
    E[:n, n] = B
    E[n, n] = 1.0
    EM = np.linalg.matrix_power(E, M)
    return EM[:n, :n], EM[:n, n]


def _loop_parameters(design: Design, rate=None, stiffness=None):
    k = design.contact.stiffness if stiffness is None else stiffness
    tau = design.actuator.time_constant
    fc = design.sensor.cutoff
    dt = design.sim.dt
    alpha = math.exp(-2.0 * math.pi * fc * dt) if fc > 0 else 0.0
    return k, tau, fc, alpha, dt, sample_every(design, rate)


def sampled_plant(design: Design, rate: float | None = None, stiffness: float | None = None) -> ct.StateSpace:
    """Sampled plant from the held closing-speed command ``u`` (m/s) to the measured ``N`` (N).

    Discrete-time ``StateSpace`` with ``dt = T_s`` (``rate`` default
    ``controller.rate``; 0: ``sim.dt``), exactly the simulator's scheme.
    """
    k, tau, fc, alpha, dt, M = _loop_parameters(design, rate, stiffness)
    A, B, _, C_m = _step_matrices(k, tau, alpha, dt)
    Phi, Gam = _lift(A, B, M)
    return ct.ss(Phi, Gam[:, None], C_m[None, :], [[0.0]], M * dt, name="plant")


def continuous_plant(design: Design, stiffness: float | None = None) -> ct.StateSpace:
    """Continuous-time plant ``k/(s*(tau*s + 1)) * wc/(s + wc)`` from ``u`` (m/s) to the measured ``N`` (N)."""
    k = design.contact.stiffness if stiffness is None else stiffness
    tau, fc = design.actuator.time_constant, design.sensor.cutoff
    G = ct.tf([k], [1.0, 0.0])
    if tau > 0:
        G = G * ct.tf([1.0], [tau, 1.0])
    if fc > 0:
        wc = 2.0 * math.pi * fc
        G = G * ct.tf([wc], [1.0, wc])
    return ct.ss(G, name="plant")


# --------------------------------------------------------------------------
# margins and gain limits
# --------------------------------------------------------------------------

def max_k_N(design: Design, margin: float, rate: float | None = None, stiffness: float | None = None) -> float:
    """Largest ``k_N`` (m/(N s)) whose sampled stick loop has modulus margin ``>= margin``.

    ``margin = 0`` gives the stability limit :func:`max_stable_gain`.  The
    margin falls monotonically with the loop gain here (type-1 loop with
    lags), so the limit is found by bisection; ``inf`` if every gain keeps it.
    """
    G = sampled_plant(design, rate, stiffness)
    Kmax = max_stable_gain(G)
    if margin <= 0:
        return Kmax
    w = freq_grid(G)
    H = freqresp(G, w)
    mm = lambda K: modulus_margin(G, K, w, H)  # noqa: E731
    hi = Kmax if math.isfinite(Kmax) else 1.0
    if not math.isfinite(Kmax):
        while mm(hi) >= margin and hi < 1e12:
            hi *= 10.0
        if hi >= 1e12:
            return math.inf
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mm(mid) >= margin:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-10 * hi:
            break
    return lo


# --------------------------------------------------------------------------
# the analysis
# --------------------------------------------------------------------------

@dataclass
class LoopAnalysis:
    """Linear analysis of the stick-mode force loop at one controller rate.

    Attributes
    ----------
    plant, loop, closed_loop : control.StateSpace / TransferFunction
        Sampled plant ``u -> N_meas`` (dt ``T_s``), loop ``L = k_N*G`` and the
        closed loop from the force reference ``N* = D + v/k_N`` to ``N``.
    poles : ndarray of complex
        Closed-loop poles (z-plane).
    stable : bool
        All poles strictly inside the unit circle at the design's gains and rate.
    gain_margin : float
        Factor by which ``k_N`` may grow before instability (``inf``: never).
    phase_margin : float or None
        Degrees (``None``: no gain crossover).
    modulus_margin : float
        ``min |1 + L|`` (0 if unstable).
    bandwidth : float or None
        -3 dB frequency of the closed loop (rad/s).
    max_stable_k_N : float
        Largest stable ``k_N`` at this rate (m/(N s)); ``inf`` if none.
    settled_force : float
        ``N*`` with ``mu_hat = mu`` (N).
    t, N : ndarray
        Step response of ``N`` on the simulator's rows ``t_i = i*dt`` from
        ``actuator.initial_normal_force`` (or 0) to ``N*``.
    continuous : dict
        The same figures for the continuous-time loop.
    rates : dict
        At which controller rates ``k_N`` is stable (:func:`rate_stability`,
        with the margin ``[tuning] stability_margin``).
    """
    design: Design
    k_N: float
    sample_period: float
    sample_every: int
    plant: object
    loop: object
    closed_loop: object
    poles: np.ndarray
    stable: bool
    gain_margin: float
    phase_margin: float | None
    modulus_margin: float
    crossover: float | None
    bandwidth: float | None
    max_stable_k_N: float
    settled_force: float
    t: np.ndarray = field(repr=False)
    N: np.ndarray = field(repr=False)
    continuous: dict = field(default_factory=dict)
    rates: dict = field(default_factory=dict)

    @property
    def rate(self) -> float:
        """Effective sampling rate ``1/T_s`` (Hz)."""
        return 1.0 / self.sample_period

    def settle_time(self, tol: float = 0.02) -> float | None:
        """Time after which the step response stays within ``tol*|N* - N0|`` of ``N*`` (s)."""
        span = max(abs(self.settled_force - (self.design.actuator.initial_normal_force or 0.0)), 1e-300)
        out = np.flatnonzero(np.abs(self.N - self.settled_force) > tol * span)
        if out.size == 0:
            return 0.0
        if out[-1] == self.N.size - 1:
            return None
        return float(self.t[out[-1] + 1])

    def summary(self) -> dict:
        """JSON-serialisable figures (what ``safegrasp analyze --json`` prints)."""
        num, den = tf_coeffs(self.plant)
        Ts = self.sample_period
        with np.errstate(divide="ignore"):
            ps = np.log(self.poles.astype(complex)) / Ts
        step = np.unique(np.linspace(0, self.t.size - 1, min(self.t.size, 200)).astype(int))
        return {
            "stable": bool(self.stable),
            "k_N": float(self.k_N),
            "rate": float(self.rate),
            "controller_rate": float(self.design.controller.rate),
            "sample_period": float(Ts),
            "sample_every": int(self.sample_every),
            "max_stable_k_N": finite_or_none(self.max_stable_k_N),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "pole_radius": float(np.max(np.abs(self.poles))) if self.poles.size else 0.0,
            "poles_s": [[finite_or_none(float(p.real)), finite_or_none(float(p.imag))] for p in ps],
            "gain_margin": finite_or_none(self.gain_margin),
            "gain_margin_db": finite_or_none(20.0 * math.log10(self.gain_margin)) if self.gain_margin > 0 else None,
            "phase_margin": self.phase_margin,
            "modulus_margin": float(self.modulus_margin),
            "crossover": self.crossover,
            "bandwidth": self.bandwidth,
            "bandwidth_hz": None if self.bandwidth is None else self.bandwidth / (2.0 * math.pi),
            "transfer_function": {"num": [float(x) for x in num], "den": [float(x) for x in den],
                                  "dt": float(Ts), "input": "closing speed command u (m/s)",
                                  "output": "measured normal force N (N)"},
            "settled_force": float(self.settled_force),
            "settle_time": self.settle_time(),
            "step_response": {"t": [float(self.t[i]) for i in step], "N": [float(self.N[i]) for i in step]},
            "continuous": self.continuous,
            "rates": self.rates,
        }


def _demand_force(design: Design, k_N: float) -> float:
    c = design.controller
    d = design
    g = d.sim.gravity
    return settled_force(c.kind, k_N, c.k_mu, c.v, d.object.mass, d.contact.friction, d.contact.width,
                         d.object.com_offset, 0.0, g)


def _step_response(design: Design, k_N: float, N_star: float):
    """``N`` on the rows ``i = 1..n`` from the lifted closed loop (python-control ``forced_response``)."""
    k, tau, fc, alpha, dt, M = _loop_parameters(design)
    A, B, C_N, C_m = _step_matrices(k, tau, alpha, dt)
    Phi, Gam = _lift(A, B, M)
    nz = A.shape[0]
    # outputs: N at the M rows of a sample period, from the state at its start and the held u
    Cl = np.empty((M, nz))
    Dl = np.empty(M)
    P, G = np.eye(nz), np.zeros(nz)
    for r in range(M):
        G = A @ G + B
        P = A @ P
        Cl[r], Dl[r] = C_N @ P, C_N @ G
    Acl = Phi - k_N * np.outer(Gam, C_m)
    Ccl = Cl - k_N * np.outer(Dl, C_m)
    sys = ct.ss(Acl, Gam[:, None], Ccl, Dl[:, None], M * dt)
    n_rows = design.sim.n_steps
    n_s = -(-n_rows // M)
    N0 = design.actuator.initial_normal_force or 0.0
    z0 = np.zeros(nz)
    z0[0] = N0 / k
    if alpha > 0:
        z0[-1] = N0
    resp = ct.forced_response(sys, timepts=np.arange(n_s) * M * dt, inputs=np.full(n_s, k_N * N_star),
                              initial_state=z0)
    y = np.asarray(resp.outputs).reshape(M, n_s).T.ravel()[:n_rows]
    return np.arange(1, n_rows + 1) * dt, y


def _continuous_figures(design: Design, k_N: float) -> dict:
    G = continuous_plant(design)
    L = k_N * G
    T = ct.feedback(L, 1)
    gm, pm, sm, wgc, Kmax = margins(G, k_N)
    w = freq_grid(G, k_N)
    poles = ct.poles(T)
    return {"poles": [[float(p.real), float(p.imag)] for p in poles],
            "stable": bool(np.all(poles.real < 0)), "max_stable_k_N": finite_or_none(Kmax), "gain_margin": finite_or_none(gm),
            "phase_margin": pm, "modulus_margin": float(sm), "crossover": wgc, "bandwidth": bandwidth(T, w)}


def linear_analysis(design: Design, k_N: float | None = None, rate: float | None = None,
                    rates: bool = True) -> LoopAnalysis:
    """Analyse the stick-mode force loop of a design (see the module docstring).

    Parameters
    ----------
    design : Design
        ``controller.kind`` ``force`` or ``limit_surface``.
    k_N : float, optional
        Feedback gain (m/(N s)); default ``controller.k_N``.
    rate : float, optional
        Controller rate (Hz, 0: every step); default ``controller.rate``.
        Must give a period that is a whole multiple of ``sim.dt``.
    rates : bool
        Also find the rates at which ``k_N`` is stable (:attr:`LoopAnalysis.rates`, about 1 s).
    """
    from ..errors import DesignError
    if design.controller.kind not in ("force", "limit_surface"):
        raise DesignError(f'controller.kind = "{design.controller.kind}": the loop analysis needs a feedback '
                          'law, "force" or "limit_surface"')
    if rate is not None and rate != design.controller.rate:
        design = design.replace({"controller.rate": float(rate)})
    kN = float(design.controller.k_N if k_N is None else k_N)
    if k_N is not None:
        design = design.replace({"controller.k_N": kN})
    G = sampled_plant(design)
    L = ct.tf(kN * G)
    T = ct.feedback(kN * G, 1)
    poles = np.asarray(ct.poles(T), dtype=complex)
    stable = bool(poles.size == 0 or np.max(np.abs(poles)) < 1.0 - 1e-12)
    gm, pm, sm, wgc, Kmax = margins(G, kN)
    bw = bandwidth(T, freq_grid(G)) if stable else None
    Nstar = _demand_force(design, kN)
    t, N = _step_response(design, kN, Nstar)
    return LoopAnalysis(design=design, k_N=kN, sample_period=G.dt, sample_every=sample_every(design), plant=G,
                        loop=L, closed_loop=T, poles=poles, stable=stable, gain_margin=gm, phase_margin=pm,
                        modulus_margin=sm, crossover=wgc, bandwidth=bw, max_stable_k_N=Kmax,
                        settled_force=Nstar, t=t, N=N, continuous=_continuous_figures(design, kN),
                        rates=rate_stability(design, kN, margin=design.tuning.stability_margin) if rates else {})


def rate_stability(design: Design, k_N: float | None = None, margin: float = 0.0,
                   stiffness: float | None = None) -> dict:
    """At which controller rates the gain ``k_N`` (default the design's) keeps the stick loop stable.

    Returns
    -------
    dict
        ``critical_rate`` (Hz): the sampling rate below which the loop with a
        continuous-time sensor filter and ZOH becomes unstable (``k*k_N/2``
        without lag and filter); ``min_stable_rate`` (Hz): the lowest rate
        ``1/(M*dt)`` the simulator allows at which the loop, and every faster
        allowed rate, is stable (``None``: not even ``rate = 0``);
        ``min_rate_with_margin`` (Hz): the same with modulus margin
        ``>= margin``; ``stable_at_design_rate`` and ``modulus_margin`` at the
        design's own rate.
    """
    kN = float(design.controller.k_N if k_N is None else k_N)
    dt = design.sim.dt
    M_max = max(1, design.sim.n_steps)

    def ok(M, need):
        G = sampled_plant(design, 1.0 / (M * dt), stiffness)
        return modulus_margin(G, kN) >= need if need > 0 else is_stable(G, kN)

    def lowest(need):
        if not ok(1, need):
            return None
        lo, hi = 1, 2
        while hi <= M_max and ok(hi, need):
            lo, hi = hi, hi * 2
        if hi > M_max:
            if ok(M_max, need):
                return 1.0 / (M_max * dt)
            hi = M_max
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if ok(mid, need) else (lo, mid)
        return 1.0 / (lo * dt)

    # continuous-time sensor filter sampled with a ZOH at period T: bisection on T
    Gc = continuous_plant(design, stiffness)

    def ok_T(T):
        return is_stable(ct.sample_system(Gc, T, "zoh"), kN)

    T_lo, T_hi = 1e-9, 1e-9
    while ok_T(T_hi) and T_hi < 1e6:
        T_lo, T_hi = T_hi, T_hi * 2
    crit = None
    if T_lo < T_hi < 1e6:   # else unstable even at the fastest sampling, or stable at every period tried
        for _ in range(40):
            mid = math.sqrt(T_lo * T_hi)
            T_lo, T_hi = (mid, T_hi) if ok_T(mid) else (T_lo, mid)
        crit = 1.0 / T_hi
    G0 = sampled_plant(design, None, stiffness)
    return {"k_N": kN, "critical_rate": crit, "min_stable_rate": lowest(0.0),
            "min_rate_with_margin": lowest(margin) if margin > 0 else None, "margin": float(margin),
            "design_rate": float(design.controller.rate), "stable_at_design_rate": bool(is_stable(G0, kN)),
            "modulus_margin": float(modulus_margin(G0, kN))}
