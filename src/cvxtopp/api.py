"""The top-level entry points: :func:`solve` and :func:`available_methods`."""

from __future__ import annotations

from .formulations import available_methods, get_formulation
from .problem import Problem
from .result import Result

__all__ = ["solve", "available_methods"]


def solve(problem: Problem, method: str = "socp", solver: str | None = None, **options: object) -> Result:
    """Compute the time-optimal time law of ``problem`` with the formulation ``method``.

    Parameters
    ----------
    problem : Problem
    method : str
        A name from :func:`available_methods` (``"socp"``, ``"toppra-lp"``, …).
    solver : str, optional
        Solver name for that method (CVXPY solver names; ``"exact"`` for toppra-lp when available).
    **options
        Method-specific options (see each formulation's docstring).

    Returns
    -------
    Result
        Never ``None``: failures raise :class:`~cvxtopp.errors.CvxtoppError` subclasses.
    """
    from .scaling import solve_normalised  # solves on s/λ with max|q′| = 1 when that is better conditioned

    return solve_normalised(problem, get_formulation(method), solver=solver, **options)
