"""Exceptions with one-line messages; the CLI maps them to exit codes.

* :class:`DesignError` (bad input): exit code 2.
* :class:`SolverError` (a solver stopped without a solution, an infeasible
  requirement) and :class:`~safegrasp.simulate.SimulationError`: exit code 3.
"""
from __future__ import annotations

__all__ = ["DesignError", "SolverError"]


class DesignError(ValueError):
    """A design (file, dict or override) is not allowed.

    The message is one line: ``key = value: what is allowed``.
    """


class SolverError(RuntimeError):
    """A solver failed: infeasible, iteration limit, numerical trouble.

    Attributes
    ----------
    status : str
        Solver status (e.g. ``"infeasible"``, ``"Maximum_Iterations_Exceeded"``).
    iterations : int or None
        Iterations used.
    result : object or None
        The partial result object, if any, for callers that want to inspect it.
    """

    def __init__(self, message: str, status: str = "failed", iterations: int | None = None, result=None):
        super().__init__(message)
        self.status = status
        self.iterations = iterations
        self.result = result
