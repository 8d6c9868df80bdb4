"""safegrasp: safe grasping with a two-jaw gripper.

Exact line-contact friction through all five modes, an exact closed-loop
simulator, minimum-normal-force lower bounds, controller tuning and reports.
See ``../PHYSICS.md`` conventions, reproduced in the README: SI units, ``y`` up,
``N`` the normal force of ONE jaw, ``k_N >= 0`` (the paper prints -0.75).

Quick use::

    import safegrasp
    d = safegrasp.load_design("designs/paper_stationary.toml",
                              overrides={"object.com_offset": 0.002})
    r = safegrasp.simulate(d)
    r.summary()["held"], r.summary()["final_normal_force"]
"""
from .design import Design, DesignError, load_design, design_from_dict
from .simulate import simulate, SimulationResult, SimulationError
from .bounds import static_bounds, worst_case
from .batch import simulate_batch, BatchResult
from .critical import critical_value, CriticalResult
from . import contact, controllers

__version__ = "0.1.0"

# Solver-backed parts load on first use: importing cvxpy, CasADi and
# python-control costs about a second that `safegrasp simulate` need not pay.
_LAZY = {
    "no_slip_bound": "trajectory", "TrajectoryBound": "trajectory", "least_envelope": "trajectory",
    "optimize_grasp": "optimize", "GraspOptimum": "optimize",
    "tune": "tuning", "TuningResult": "tuning",
    "linear_analysis": "analysis", "LoopAnalysis": "analysis",
    "estimator_study": "estimators",   # (sweep: `from safegrasp.sweep import sweep`; the module has its name)
    "build_report": "report",
}

__all__ = ["Design", "DesignError", "load_design", "design_from_dict", "simulate", "SimulationResult",
           "SimulationError", "static_bounds", "worst_case", "contact", "controllers", "__version__",
           "simulate_batch", "BatchResult", "critical_value", "CriticalResult", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib
        mod = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(mod, name)
    raise AttributeError(f"module 'safegrasp' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
