"""What every formulation shares: the CVXPY solve path, solver names and the status map.

Statuses (cvxpy's conventions, Clarabel's own status kept verbatim):

* ``optimal``                 → Result.status ``"optimal"``
* ``optimal_inaccurate``      → Result.status ``"inaccurate"`` (Clarabel ``AlmostSolved``), with a warning
* ``infeasible``              → :class:`~cvxtopp.errors.InfeasibleError`
* anything else               → :class:`~cvxtopp.errors.SolverError` carrying the solver's own status
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..errors import InvalidInputError, SolverError

if TYPE_CHECKING:  # CVXPY is imported where a CVXPY problem is built or a solver is looked up
    import cvxpy as cp
    from cvxpy.reductions.solvers.solving_chain import SolvingChain

log = logging.getLogger(__name__)

__all__ = [
    "SolveOutcome",
    "CvxpySolve",
    "conic_solvers",
    "resolve_solver",
    "InaccurateWarning",
]


class InaccurateWarning(UserWarning):
    """A solver returned an inaccurate ("almost solved") solution."""


def conic_solvers() -> list[str]:
    """Installed CVXPY solvers that accept second-order cones (Clarabel first)."""
    import cvxpy as cp
    from cvxpy.reductions.solvers.defines import INSTALLED_CONIC_SOLVERS, SOLVER_MAP_CONIC

    names = [n for n in INSTALLED_CONIC_SOLVERS if cp.SOC in SOLVER_MAP_CONIC[n].SUPPORTED_CONSTRAINTS]
    names.sort(key=lambda n: (n != "CLARABEL", n))
    return names


def resolve_solver(solver: str | None, *, needs_soc: bool) -> str:
    """Normalise a CVXPY solver name; raise InvalidInputError listing the installed choices."""
    import cvxpy as cp

    name = "CLARABEL" if solver is None else str(solver).upper()
    valid = conic_solvers() if needs_soc else sorted(cp.installed_solvers())
    if name not in valid:
        raise InvalidInputError(
            "solver",
            solver,
            f"not an installed {'conic (SOC) ' if needs_soc else ''}CVXPY solver; valid: {', '.join(valid)}",
        )
    return name


def _raw_status(raw: object, fallback: str) -> str:
    """The solver's own status string from a raw ``solve_via_data`` result."""
    status = getattr(raw, "status", None)  # Clarabel DefaultSolution
    if status is not None:
        return str(status)
    if isinstance(raw, dict):
        info = raw.get("info")
        if isinstance(info, dict):
            for key in ("status", "infostring", "exitFlag"):
                if key in info:
                    return str(info[key])
        for key in ("status", "exitflag"):
            if key in raw:
                return str(raw[key])
    return fallback


@dataclass(frozen=True)
class SolveOutcome:
    """One solve: cvxpy status, the solver's own status, iterations and time [s]."""

    status: str
    raw_status: str
    iterations: int
    seconds: float

    @property
    def inaccurate(self) -> bool:
        """True for cvxpy's ``optimal_inaccurate``."""
        return self.status == "optimal_inaccurate"

    @property
    def ok(self) -> bool:
        """True when a solution is present (optimal or inaccurate)."""
        return self.status == "optimal" or self.status == "optimal_inaccurate"


class CvxpySolve:
    """A CVXPY problem compiled once for one solver and re-solved as its parameters change.

    ``build()`` compiles (timed as build time); ``solve()`` re-applies the current parameter values
    (cvxpy's DPP fast path), calls the solver and unpacks the variables, keeping the solver's status.
    """

    def __init__(self, problem: cp.Problem, solver: str, options: dict[str, object] | None = None) -> None:
        self.problem = problem
        self.solver = solver
        self.options = dict(options or {})
        t0 = time.perf_counter()
        self._compile()
        self.build_time_s = time.perf_counter() - t0

    def _compile(self) -> tuple[dict[str, Any], SolvingChain, Any]:
        return self.problem.get_problem_data(self.solver, solver_opts=self.options)

    def solve(self) -> SolveOutcome:
        """Solve with the current parameter values."""
        import cvxpy as cp

        t0 = time.perf_counter()
        data, chain, inverse = self._compile()
        try:
            raw = chain.solve_via_data(self.problem, data, False, False, self.options)
        except cp.error.SolverError as exc:
            return SolveOutcome("solver_error", str(exc), 0, time.perf_counter() - t0)
        try:
            self.problem.unpack_results(raw, chain, inverse)
        except cp.error.SolverError:
            raw_status = _raw_status(raw, "solver_error")
            return SolveOutcome(
                "solver_error", raw_status, int(getattr(raw, "iterations", 0) or 0), time.perf_counter() - t0
            )
        status = str(self.problem.status)
        iters = self.problem.solver_stats.num_iters or 0
        return SolveOutcome(status, _raw_status(raw, status), int(iters), time.perf_counter() - t0)


def check_outcome(outcome: SolveOutcome, method: str, solver: str, stage: int = -1) -> None:
    """Raise SolverError unless a solution is present; warn when it is inaccurate. A solver that caught SIGINT
    itself (SCS does, during its solve, and returns 'interrupted') raises KeyboardInterrupt: the user's Ctrl-C
    ends the program, not this one solve."""
    if not outcome.ok and "interrupt" in str(outcome.raw_status).lower():
        raise KeyboardInterrupt(f"{method}/{solver}: the solver was interrupted ({outcome.raw_status})")
    if not outcome.ok:
        raise SolverError(method, solver, outcome.raw_status, stage=stage, detail=f"cvxpy status {outcome.status}")
    if outcome.inaccurate:
        where = f" at stage {stage}" if stage >= 0 else ""
        msg = f"{method}/{solver}{where}: inaccurate solution (solver status {outcome.raw_status!r})"
        log.warning(msg)
        warnings.warn(msg, InaccurateWarning, stacklevel=3)
