"""The top-level entry points: :func:`solve` and :func:`available_methods`."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from .certify import certified_solve, checked
from .errors import InvalidInputError
from .formulations import SolverSettings, available_methods, get_method
from .formulations.base import InaccurateWarning
from .metrics import grid_violation
from .problem import Problem
from .result import Result

log = logging.getLogger(__name__)

__all__ = ["solve", "available_methods", "GRID_VIOLATION_LIMIT"]

#: a result whose limit rows are exceeded by more than this (normalised; docs/design.md, Metrics) is never "optimal".
GRID_VIOLATION_LIMIT = 1e-6


def solve(
    problem: Problem,
    method: str = "socp",
    solver: str | None = None,
    *,
    options: object = None,
    settings: SolverSettings | Mapping[str, object] | None = None,
    certify: bool | None = None,
    refine: bool = True,
    **option_values: object,
) -> Result:
    """Compute the time-optimal time law of ``problem`` with the formulation ``method``.

    Parameters
    ----------
    problem : Problem
    method : str
        A name from :func:`available_methods` (``"socp"``, ``"toppra-lp"``, …).
    solver : str, optional
        Solver name for that method (CVXPY solver names; ``"exact"`` for toppra-lp when available).
    options : dataclass or mapping, optional
        The method's options (:attr:`MethodSpec.options <cvxtopp.formulations.MethodSpec>`, e.g.
        :class:`~cvxtopp.formulations.SocpOptions`), or a mapping of their names; ``**option_values`` add to it.
    settings : SolverSettings or mapping, optional
        What goes to the solver (``solver_options``) and the backend switches
        (:class:`~cvxtopp.formulations.SolverSettings`).
    certify : bool, optional
        Make the profile keep every limit on every whole interval (:func:`cvxtopp.certify.certified_solve`).
        Default: True for the ``interpolation`` scheme (the Problem's default), False for ``collocation`` and
        ``midpoint``, whose results are then marked ``feasibility="grid-only"`` when the dense check finds an
        excess between grid points.
    refine : bool
        With ``certify``: split the intervals around the switches of s̈ after the first solve
        (:func:`cvxtopp.certify.refined_grid`), which buys back most of the time the one-s̈-per-interval
        discretisation costs there; the Result is then on that non-uniform grid (``result.s``,
        ``result.problem``).
    **option_values
        Method options by name, e.g. ``max_jump=0.05`` for smooth-socp or ``reachable=True`` for toppra-lp.

    Raises
    ------
    InvalidInputError
        An unknown method, option or setting (the message names it and lists the valid ones), or a value of
        the wrong type.

    Returns
    -------
    Result
        Never ``None``: failures raise :class:`~cvxtopp.errors.CvxtoppError` subclasses. Every result is
        re-checked against the limits at the constraint points (``Result.grid_violation``); one that exceeds
        them by more than :data:`GRID_VIOLATION_LIMIT` (e.g. from a first-order solver) is marked
        ``"inaccurate"`` with a note and an :class:`~cvxtopp.formulations.base.InaccurateWarning`, whatever the
        solver said.
    """
    from .scaling import solve_normalised  # solves on s/λ with max|q′| = 1 when that is better conditioned

    if not isinstance(problem, Problem):
        raise InvalidInputError("problem", problem, f"must be a cvxtopp.Problem, not {type(problem).__name__}")
    if not isinstance(method, str):
        raise InvalidInputError("method", method, f"must be a method name (str), not {type(method).__name__}")
    if solver is not None and not isinstance(solver, str):
        raise InvalidInputError("solver", solver, f"must be a solver name (str) or None, not {type(solver).__name__}")
    for name, flag in (("certify", certify), ("refine", refine)):
        if flag is not None and not isinstance(flag, (bool, np.bool_)):
            raise InvalidInputError(name, flag, f"must be True or False, not {type(flag).__name__}")
    spec = get_method(method)
    opts = spec.make_options(options, values=option_values)
    solver_settings = spec.make_settings(settings, solver)

    def run(p: Problem) -> Result:
        return solve_normalised(p, lambda q: spec.run(q, solver, opts, solver_settings))

    if certify is None:
        certify = problem.scheme == "interpolation"
    result = certified_solve(problem, run, refine=refine) if certify else checked(run(problem))
    violation = grid_violation(result.problem, result.profile)
    result = replace(result, grid_violation=violation)
    if violation > GRID_VIOLATION_LIMIT:
        msg = (
            f"{result.method}/{result.solver}: the profile exceeds a limit by {violation:.3g} (relative to the"
            f" limit) at the constraint points, although the solver said {result.solver_status!r}"
        )
        log.warning(msg)
        warnings.warn(msg, InaccurateWarning, stacklevel=2)
        result = replace(result, status="inaccurate", notes=(*result.notes, msg))
    return result
