"""Grip controllers (docs/physics.md section 4).

Controllers command the jaw closing speed ``x'`` (m/s, closing positive);
the jaws are springs, ``N = k*max(x, 0)`` per jaw.

``force`` (the paper's eq 16)
    ``x' = v - k_N*(N - k_mu*|F|/mu_hat)``.
``limit_surface``
    the same law with the friction demand ``k_mu*|F|/mu_hat`` replaced by
    ``k_mu*N_req(F, M_o)`` evaluated at ``mu_hat``: it asks for the force the
    measured wrench needs, moment included, so it does not read rotational
    slip as excess force.
``constant``
    the jaws hold ``normal_force`` from ``t = 0``.

Sign of ``k_N``: the paper prints ``k_N = -0.75``.  Its text says the second
term OPENS the gripper when ``N`` is excessive, which needs ``k_N > 0``; with
the printed sign the stick-mode pole is ``+k*|k_N|`` and the grip runs away.
safegrasp therefore requires ``k_N >= 0`` and reads the paper's gains as
``k_N = 0.75 m/(N s)``, ``k_mu = 1``, ``v = 0.225 m/s``.

The friction-coefficient estimate ``mu_hat`` is :mod:`safegrasp.physics.estimators`.
The compiled kernels (``*_kernel``) are what the simulator calls; the plain
functions are the same laws for floats.
"""
from __future__ import annotations

from numba import njit

from ..util import jitcache
from .contact import n_req_kernel
from .estimators import KNOWN, update_estimate_kernel

__all__ = ["CONTROLLERS", "FORCE", "LIMIT_SURFACE", "CONSTANT", "PAPER_GAINS", "closing_speed", "force_demand",
           "demand_kernel", "command_kernel", "controller_reset", "controller_step", "STATE_FIELDS",
           "STATE_SIZE"]

#: Controller kinds, indexed by the integer codes the compiled kernel uses.
CONTROLLERS = ("force", "limit_surface", "constant")
FORCE, LIMIT_SURFACE, CONSTANT = 0, 1, 2

#: The paper's gains with k_N read as +0.75 (see the module docstring).
PAPER_GAINS = {"k_N": 0.75, "k_mu": 1.0, "v": 0.225}

_JIT = dict(cache=True, nogil=True)


@njit(**_JIT)
def demand_kernel(kind, F, Mo, mu_hat, k_mu, b):
    """The force the controller asks for (N; compiled, ``kind`` an index into :data:`CONTROLLERS`)."""
    if mu_hat <= 0.0:  # no estimate yet: only before contact, where F = M_o = 0
        return 0.0
    if kind == FORCE:
        return k_mu * abs(F) / mu_hat
    return k_mu * n_req_kernel(F, Mo, mu_hat, b)


@njit(**_JIT)
def command_kernel(N, demand, k_N, v):
    """Eq 16's closing speed ``v - k_N*(N - demand)`` (m/s, compiled)."""
    return v - k_N * (N - demand)


#: The controller's state, in the order of its state vector (what a caller keeps between calls).
STATE_FIELDS = ("u", "mu_hat", "c_hat")
STATE_SIZE = 8      # room for the estimators' own statistics

# indices into the simulator's parameter vector (safegrasp.simulation.kernel.P_FIELDS) and int vector (Q)
_B, _MU, _KN, _KMU, _V, _VMAX, _CONTACT = 3, 4, 7, 8, 9, 16, 25
_KIND, _EST = 0, 1


@njit(**_JIT)
def controller_reset(cs, P, Q):
    """Set the state ``cs`` of the controller packed in ``P, Q`` to its value before the first call."""
    for i in range(cs.size):
        cs[i] = 0.0
    if Q[_EST] == KNOWN:
        cs[1] = P[_MU]


@njit(**_JIT)
def controller_step(cs, P, Q, t, N_meas, F_meas, M_meas):
    """One call of the sampled controller at time ``t`` (s): update its state and return the command ``u``.

    ``N_meas, F_meas, M_meas``: the measurement it reads (N, N, N m).  The
    friction estimate is updated first, then eq 16 (or its limit-surface
    variant) gives the closing speed, limited to ``actuator.max_speed``;
    ``u`` is held until the next call.
    """
    mu_hat = update_estimate_kernel(Q[_EST], cs[1], F_meas, M_meas, N_meas, P[_B], P[_MU], P[_CONTACT])
    u = command_kernel(N_meas, demand_kernel(Q[_KIND], F_meas, M_meas, mu_hat, P[_KMU], P[_B]), P[_KN], P[_V])
    vmax = P[_VMAX]
    if u > vmax:
        u = vmax
    elif u < -vmax:
        u = -vmax
    cs[0] = u
    cs[1] = mu_hat
    return u


def force_demand(kind, F, M_o, mu_hat, k_mu, b):
    """The force the controller asks for (N): ``k_mu*|F|/mu_hat`` (``force``)
    or ``k_mu*N_req(F, M_o)`` at ``mu_hat`` (``limit_surface``)."""
    if kind not in ("force", "limit_surface"):
        raise ValueError(f'kind = "{kind}": must be "force" or "limit_surface"')
    k = FORCE if kind == "force" else LIMIT_SURFACE
    return demand_kernel(k, float(F), float(M_o), float(mu_hat), float(k_mu), float(b))


def closing_speed(kind, N, F, M_o, mu_hat, k_N, k_mu, v, b):
    """Commanded jaw closing speed (m/s, closing positive) of eq 16 or its limit-surface variant."""
    return command_kernel(float(N), force_demand(kind, F, M_o, mu_hat, k_mu, b), float(k_N), float(v))


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
