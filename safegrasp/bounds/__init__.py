"""Least-normal-force lower bounds: static, no-slip along the motion (cvxpy and CasADi), slip-allowed.

:mod:`.static` (closed form, the worst case of the uncertainty set) loads at
once; :mod:`.no_slip` and :mod:`.slip_allowed` import their solvers and are
loaded by ``safegrasp.no_slip_bound`` / ``safegrasp.optimize_grasp`` on use.
"""
from .static import StaticBounds, nominal_scenario, static_bounds, worst_case

__all__ = ["static_bounds", "StaticBounds", "worst_case", "nominal_scenario"]
