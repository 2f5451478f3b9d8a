"""The top-level entry points: :func:`solve` and :func:`available_methods`."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from .certify import certified_solve, checked
from .errors import InvalidInputError
from .formulations import SocpOptions, SolverSettings, available_methods, get_method
from .formulations.base import InaccurateWarning
from .metrics import grid_violation, worst_grid_violation
from .objectives import Objective, evaluate_objective
from .problem import Problem
from .result import ObjectiveValue, Result, TermValue
from .wellposed import check_magnitudes

log = logging.getLogger(__name__)

__all__ = ["solve", "available_methods", "inaccuracy", "remedy", "GRID_VIOLATION_LIMIT"]

#: a result whose limit rows are exceeded by more than this (normalised; docs/design.md, Metrics) is never "optimal".
GRID_VIOLATION_LIMIT = 1e-6

#: the settings that tighten each solver's tolerances (its own names), quoted when a result is inaccurate.
TOLERANCE_SETTINGS = {
    "CLARABEL": ("tol_feas", "tol_gap_abs", "tol_gap_rel"),
    "SCS": ("eps_abs", "eps_rel"),
    "OSQP": ("eps_abs", "eps_rel"),
}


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
        Method options by name, e.g. ``max_jump=0.05`` for smooth-socp, ``reachable=True`` for toppra-lp, or
        ``objective="time+0.1*thermal"`` for socp and smooth-socp (:mod:`cvxtopp.objectives`; a method that
        minimises time only refuses any other objective).

    Raises
    ------
    InvalidInputError
        An unknown method, option or setting (the message names it and lists the valid ones), a value of
        the wrong type, a limit that makes the problem meaningless (:func:`cvxtopp.wellposed.check_magnitudes`),
        or ``problem.constraints`` the method cannot keep (its ``Capabilities.limits``).

    Returns
    -------
    Result
        Never ``None``: failures raise :class:`~cvxtopp.errors.CvxtoppError` subclasses. Every result is
        re-checked against the limits at the constraint points (``Result.grid_violation``); one that exceeds
        them by more than :data:`GRID_VIOLATION_LIMIT` (e.g. from a first-order solver) is marked
        ``"inaccurate"`` with a note (what is exceeded, by how much, the remedy) and an
        :class:`~cvxtopp.formulations.base.InaccurateWarning`, whatever the solver said — or, when the exact
        diagnosis of its rows finds no admissible time law, raises that :class:`~cvxtopp.errors.InfeasibleError`.
        A method whose capabilities say ``checks_itself`` (``jerk-scp``: its own continuous-s̈ law and dense
        check) is returned as it is, without path rescaling, exchange rounds or that re-check.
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
    spec.check_limits(problem)
    opts = spec.make_options(options, values=option_values)
    solver_settings = spec.make_settings(settings, solver)
    check_magnitudes(problem)  # a limit that makes the problem meaningless is named before any solver runs
    goal = opts.goal if isinstance(opts, SocpOptions) else Objective()

    if spec.capabilities.checks_itself:  # its own time law and dense check (e.g. jerk-scp's continuous s̈)
        own = spec.run(problem, solver, opts, solver_settings)
        time = TermValue("time", 1.0, own.duration, "s")  # it minimises time: the law's exact duration
        excess = max(float(own.continuous_excess), 0.0)  # its check covers the grid points too
        return replace(own, objective=ObjectiveValue("time", own.duration, (time,)), grid_violation=excess)

    if certify is None:
        certify = problem.scheme == "interpolation"
    if goal.grid_bound and certify and refine:
        raise InvalidInputError(
            "refine", refine, f"the objective {goal.label!r} has coefficients on the given grid: pass refine=False"
        )

    def run(p: Problem) -> Result:
        return solve_normalised(p, lambda q: spec.run(q, solver, opts, solver_settings), rescale=goal.scale_free)

    result = certified_solve(problem, run, refine=refine) if certify else checked(run(problem))
    violation = grid_violation(result.problem, result.profile)
    result = replace(result, grid_violation=violation)
    if not result.objective.terms:  # a time-only method: its objective is the duration
        result = replace(result, objective=evaluate_objective(goal, result.problem, result.profile))
    if violation > GRID_VIOLATION_LIMIT:
        _raise_if_infeasible(result, violation)
        msg = f"{result.method}/{result.solver}: {inaccuracy(result)}; {remedy(result)}"
        log.warning(msg)
        warnings.warn(msg, InaccurateWarning, stacklevel=2)
        result = replace(result, status="inaccurate", notes=(*result.notes, msg))
    return result


def _raise_if_infeasible(result: Result, violation: float) -> None:
    """Raise the diagnosis's InfeasibleError when a profile beyond the limits solves a problem that has none.

    A solver can end "solved" (or "almost solved") at a point beyond its tolerances on a problem just past
    the edge of feasibility, where a method that decides by empty sets (toppra-lp) raises InfeasibleError:
    the exact diagnosis of the same rows decides for both. With viscous friction, which the diagnosis leaves
    out, it is not conclusive, and the result stays "inaccurate".
    """
    from .diagnose import diagnose

    if result.problem.rows.has_sqrt:
        return
    status = f"{result.solver_status}, but the limits are exceeded by {violation:.3g}"
    diagnosis = diagnose(result.problem, result.method, result.solver, status)
    if not diagnosis.feasible:
        raise diagnosis.error()


def _measured(result: Result) -> tuple[float, str, int, float] | None:
    """The excess that made ``result`` inaccurate, when one was measured: at a constraint point, or between grid
    points after a certified solve (kind "" and joint −1 there); None when only the solver's status did."""
    worst = worst_grid_violation(result.problem, result.profile)
    if worst[0] > GRID_VIOLATION_LIMIT:
        return worst
    if result.feasibility == "grid-only" and result.settings.get("certify"):
        return float(result.continuous_excess), "", -1, float("nan")
    return None


def inaccuracy(result: Result) -> str:
    """Why ``result`` is ``"inaccurate"``: what is exceeded, by how much, against which tolerance."""
    from .feasibility import CONTINUOUS_LIMIT

    said = f"the solver said {result.solver_status!r}"
    measured = _measured(result)
    if measured is None:
        return f"{said}: its solution meets only the solver's reduced ('almost solved') tolerances"
    excess, kind, joint, s = measured
    if s != s:  # between grid points
        return (
            f"{said}, but between grid points a limit is exceeded by {excess:.3g} of itself"
            f" (tolerance {CONTINUOUS_LIMIT:.0e})"
        )
    limit = f"the {kind} limit" if kind else "a limit"
    where = f"{limit} of joint {joint + 1}" if joint >= 0 else limit
    return (
        f"{said}, but the profile exceeds {where} by {excess:.3g} of the limit near s={s:.3g} (at a constraint"
        f" point; tolerance {GRID_VIOLATION_LIMIT:.0e})"
    )


def remedy(result: Result, flags: bool = False) -> str:
    """What to do about an inaccurate ``result``: another solver, tighter tolerances where an excess was measured;
    with ``flags`` as ``cvxtopp solve`` options (and --accept-inaccurate)."""
    solver = result.solver.upper()
    names = TOLERANCE_SETTINGS.get(solver, ()) if _measured(result) is not None else ()
    if flags:
        out = [] if solver == "CLARABEL" else ["--solver CLARABEL"]
        out += [" ".join(f"--setting solver_options.{name}=1e-9" for name in names[:2])] if names else []
        return "pass " + ", or ".join([*out, "--accept-inaccurate to accept it"])
    out = [] if solver == "CLARABEL" else ["use the solver CLARABEL"]
    out += [f"tighten {result.solver}'s tolerances (solver_options {', '.join(names)})"] if names else []
    return " or ".join(out)
