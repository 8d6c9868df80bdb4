"""Grip controllers and friction-coefficient estimators (PHYSICS.md section 4).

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

Estimators of ``mu`` (``mu_hat``):

``known``
    ``mu_hat = mu``.
``max_ratio``
    running maximum of ``|F|/N`` over the samples: exact in translational
    slip, biased low in rotational slip, never above ``mu``.
``limit_surface``
    running maximum of ``(2|M_o| + sqrt(4 M_o^2 + b^2 F^2))/(b N)``, which is
    exact in any slip mode and never above ``mu``.
Before any contact (``N = 0``) the running estimates are 0 and the demand
is 0 (the measured friction is then 0 too).
"""
from __future__ import annotations

import math

from numba import njit

from . import jitcache

from .contact import _n_req, _mu_from_wrench

__all__ = [
    "CONTROLLERS", "ESTIMATORS", "PAPER_GAINS", "closing_speed", "force_demand", "update_estimate",
    "settled_force", "stick_pole",
]

CONTROLLERS = ("force", "limit_surface", "constant")
ESTIMATORS = ("known", "max_ratio", "limit_surface")
FORCE, LIMIT_SURFACE, CONSTANT = 0, 1, 2
KNOWN, MAX_RATIO, EST_LIMIT_SURFACE = 0, 1, 2

#: The paper's gains with k_N read as +0.75 (see the module docstring).
PAPER_GAINS = {"k_N": 0.75, "k_mu": 1.0, "v": 0.225}

_JIT = dict(cache=True, nogil=True)


@njit(**_JIT)
def _update_estimate(kind, mu_hat, F, Mo, N, b, mu):
    if kind == KNOWN:
        return mu
    if N <= 0.0:
        return mu_hat
    if kind == MAX_RATIO:
        r = abs(F) / N
    else:
        r = _mu_from_wrench(F, Mo, N, b)
    return r if r > mu_hat else mu_hat


@njit(**_JIT)
def _demand(kind, F, Mo, mu_hat, k_mu, b):
    if mu_hat <= 0.0:  # no estimate yet: only before contact, where F = M_o = 0
        return 0.0
    if kind == FORCE:
        return k_mu * abs(F) / mu_hat
    return k_mu * _n_req(F, Mo, mu_hat, b)


@njit(**_JIT)
def _command(N, demand, k_N, v):
    return v - k_N * (N - demand)


# --------------------------------------------------------------------------
# public (numpy) versions of the same laws
# --------------------------------------------------------------------------

def force_demand(kind, F, M_o, mu_hat, k_mu, b):
    """The force the controller asks for (N): ``k_mu*|F|/mu_hat`` (``force``)
    or ``k_mu*N_req(F, M_o)`` at ``mu_hat`` (``limit_surface``)."""
    if kind not in ("force", "limit_surface"):
        raise ValueError(f'kind = "{kind}": must be "force" or "limit_surface"')
    k = FORCE if kind == "force" else LIMIT_SURFACE
    return _demand(k, float(F), float(M_o), float(mu_hat), float(k_mu), float(b))


def closing_speed(kind, N, F, M_o, mu_hat, k_N, k_mu, v, b):
    """Commanded jaw closing speed (m/s, closing positive) of eq 16 or its limit-surface variant."""
    return _command(float(N), force_demand(kind, F, M_o, mu_hat, k_mu, b), float(k_N), float(v))


def update_estimate(kind, mu_hat, F, M_o, N, b, mu=None):
    """One update of the friction-coefficient estimate from a measured wrench.

    ``mu`` (the true coefficient) is used only by ``kind = "known"``.
    """
    if kind not in ESTIMATORS:
        raise ValueError(f'kind = "{kind}": must be one of {", ".join(ESTIMATORS)}')
    if kind == "known" and mu is None:
        raise ValueError('kind = "known" needs mu')
    return _update_estimate(ESTIMATORS.index(kind), float(mu_hat), float(F), float(M_o), float(N),
                            float(b), float(mu if mu is not None else 0.0))


def settled_force(kind, k_N, k_mu, v, m, mu, b, c, a=0.0, g=9.81, mu_hat=None):
    """Equilibrium normal force per jaw in stick (N), with the estimate ``mu_hat`` (default ``mu``).

    ``force``: ``N* = k_mu*|F|/mu_hat + v/k_N``; ``limit_surface``:
    ``N* = k_mu*N_req(F, c*F)|_{mu_hat} + v/k_N``; ``F = m*(g + a)/2``.
    Whether the grip holds there is ``N* >= N_min(a, c)``.
    """
    if k_N <= 0:
        return math.inf
    mh = mu if mu_hat is None else mu_hat
    F = 0.5 * m * (g + a)
    return force_demand(kind, F, c * F, mh, k_mu, b) + v / k_N


def stick_pole(k, k_N, rate=0.0, dt=None):
    """Pole of the stick-mode force loop.

    Continuous (``rate = 0`` and ``dt`` None): ``-k*k_N`` (1/s).  Sampled with a
    zero-order hold at period ``T_s = 1/rate`` (or ``dt``): ``1 - k*k_N*T_s``,
    stable only if ``k*k_N*T_s < 2``.
    """
    if rate and rate > 0:
        return 1.0 - k * k_N / rate
    if dt is not None:
        return 1.0 - k * k_N * dt
    return -k * k_N


# numba caches per file; compiled callers embed code from other modules
jitcache.refresh(__name__)
