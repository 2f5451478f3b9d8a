"""Verscheure's SOCP in b = ṡ² (Verscheure, Demeulenaere, Swevers, De Schutter, Diehl, IEEE TAC 2009).

Variables: b ∈ R^{N+1} (grid values of ṡ²), e ∈ R^{N+1} with e_k ≤ √b_k (rotated cone), d ∈ R^N with
d_k ≥ 1/(e_k + e_{k+1}) (hyperbolic cone). The objective Σ 2Δ_k d_k is the exact duration of the
piecewise-constant-s̈ profile. s̈ is eliminated: a_k = (b_{k+1} − b_k)/(2Δ_k), so each limit row is linear
in (b_k, b_{k+1}). Its optimum is the global optimum of the discrete problem on the grid.

Viscous friction (a row term H·√b̂) is handled by convex–concave iterations (Lipp & Boyd 2016):
the side of a row where H·√b̂ is concave is linearised by the tangent of √ at the previous iterate b̄
(clamped to b̄ ≥ ε so the tangent exists). The tangent lies above √, so each iterate satisfies the
true constraints, and because the previous iterate stays feasible the duration never increases. The
convex side is kept exact with a hypograph variable ê ≤ √b̂. The first linearisation point is the
optimum without viscous friction (Coulomb only); if its tangents admit no profile (heavy friction: the
tangent exceeds √ by √b̄/2 at b = 0), the point is lowered (b̄ ← b̄/4, at most four times). Iterations stop
when |ΔT| ≤ ``ccp_tol``·T, when T rises (in exact arithmetic it cannot, so a rise is the solver's accuracy
floor, ~1e-9·T), or after ``ccp_max_iter``; the best iterate is returned. e_0 and e_N are fixed to
ṡ_start and ṡ_end: otherwise e_0 ≤ √b_0 with b_0 = 0 met to a tolerance ε lets e_0 ≈ √ε buy ~1e-7·T.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from typing import TYPE_CHECKING

import numpy as np

from ..diagnose import infeasible_error
from ..errors import InfeasibleError, SolverError
from ..objectives import Objective, evaluate_objective
from ..problem import Problem
from ..result import ObjectiveValue, Profile, Result, Timings
from .base import SolveOutcome, check_outcome, conic_solvers, resolve_solver
from .ccp import Iterate, convex_concave, viscous_cap
from .options import SocpOptions, SolverSettings
from .polish import polish
from .registry import Capabilities, MethodSpec, register

if TYPE_CHECKING:  # the backends (and CVXPY) are imported when a model is built
    from .socp_direct import DirectClarabelSocp
    from .socp_model import CvxpySocp

log = logging.getLogger(__name__)

__all__ = ["solve_socp", "run_socp", "SocpModel", "SPEC", "OBJECTIVES"]

#: the objective terms the SOCP minimises (``socp`` and ``smooth-socp``; :mod:`cvxtopp.objectives`)
OBJECTIVES = ("time", "thermal", "tv", "linear", "user")


class SocpModel:
    """The SOCP of one Problem on its backend, built once, and the convex–concave loop for viscous friction.

    The backend is :class:`~.socp_direct.DirectClarabelSocp` for Clarabel on linear rows without jump rows and
    with the time objective (unless ``settings.socp_backend`` is ``"cvxpy"``), else the CVXPY model
    :class:`~.socp_model.CvxpySocp`, which minimises any :class:`~cvxtopp.objectives.Objective`.

    Parameters
    ----------
    problem : Problem
    solver : str
        CVXPY conic solver name.
    max_jump : float or None
        The torque-jump bound of ``smooth-socp`` (CVXPY backend).
    settings : SolverSettings
    objective : Objective
        What to minimise (default: the duration).
    """

    def __init__(
        self,
        problem: Problem,
        solver: str,
        *,
        max_jump: float | None = None,
        settings: SolverSettings | None = None,
        objective: Objective | None = None,
    ) -> None:
        self.problem = problem
        self.objective = objective if objective is not None else Objective()
        self.solver = solver
        self.settings = settings if settings is not None else SolverSettings()
        self.polish_moves: list[float] = []
        self.ccp_stop, self.ccp_lowered = "none", 0  # the convex–concave loop's stop and lowerings (friction)
        self.failed_seconds, self.failed_iterations = 0.0, 0
        direct = (
            self.settings.socp_backend == "direct"
            and solver == "CLARABEL"
            and max_jump is None
            and not problem.rows.has_sqrt
            and self.objective.time_only
        )
        from .socp_direct import DirectClarabelSocp
        from .socp_model import CvxpySocp
        from .socp_split import SplitTuning

        t0 = time.perf_counter()
        self.backend: DirectClarabelSocp | CvxpySocp
        if direct:
            split = SplitTuning(stages=self.settings.socp_split_stages) if self.settings.socp_split else None
            self.backend = DirectClarabelSocp(problem, self.settings.solver_options, split=split)
            self.build_time_s = time.perf_counter() - t0
            self.alpha = None
        else:
            self.backend = CvxpySocp(
                problem, solver, max_jump=max_jump, options=self.settings.solver_options, objective=self.objective
            )
            self.build_time_s = self.backend.build_time_s
            self.alpha = self.backend.alpha
        self.b = self.backend.b

    def solve_once(self, method: str) -> tuple[np.ndarray, SolveOutcome]:
        """One solve of the backend, checked and polished: (b, outcome)."""
        outcome = self.backend.solve()
        try:
            if outcome.status in ("infeasible", "infeasible_inaccurate"):
                raise infeasible_error(self.problem, method, self.solver, outcome.raw_status)
            check_outcome(outcome, method, self.solver)
            if self.b.value is None:
                raise SolverError(method, self.solver, outcome.raw_status, detail="no primal solution returned")
        except (InfeasibleError, SolverError):
            # a caller that retries (the friction loop) still counts this solve's time and iterations
            self.failed_seconds += outcome.seconds
            self.failed_iterations += outcome.iterations
            raise
        value = self.b.value
        b = np.maximum(np.asarray(value, dtype=float), 0.0)
        b[0], b[-1] = self.problem.b_start, self.problem.b_end
        b, moved, ok = polish(self.problem, b)
        self.polish_moves.append(moved)
        if not ok:
            log.warning("%s: the solver's profile was too far from feasible to polish", method)
        return b, outcome

    def value(self, profile: Profile) -> ObjectiveValue:
        """The objective (and each term) at ``profile``."""
        from .socp_model import CvxpySocp

        if isinstance(self.backend, CvxpySocp):
            return self.backend.goal.value(self.problem, profile)
        return evaluate_objective(self.objective, self.problem, profile)

    def score(self, b: np.ndarray) -> float:
        """What the friction loop compares: the duration of ``b``, or the objective's value when it is not time."""
        profile = Profile.from_b(self.problem.s, b)
        return profile.duration if self.objective.time_only else self.value(profile).value

    def run(
        self, method: str, *, ccp_tol: float = 1e-9, ccp_max_iter: int = 50
    ) -> tuple[Profile, str, str, int, float, tuple[float, ...], tuple[str, ...]]:
        """Solve (with the convex–concave loop of :mod:`.ccp` when the rows have viscous terms).

        Returns (profile, status, solver_status, iterations, solve_time_s, history, notes); ``history`` holds
        each friction iterate's duration, or its objective value when the objective is not time.
        """
        problem = self.problem
        if self.alpha is None:
            b, out = self.solve_once(method)
            return (
                Profile.from_b(problem.s, b),
                "inaccurate" if out.inaccurate else "optimal",
                out.raw_status,
                out.iterations,
                out.seconds,
                (),
                self.backend.notes,
            )
        try:
            return self._run_friction(method, ccp_tol, ccp_max_iter)
        except SolverError as exc:
            hint = (
                "in the convex–concave iterations for viscous friction; toppra-lp's stage LPs (--method toppra-lp,"
                " e.g. with --solver exact) solve viscous friction of any size"
            )
            detail = f"{exc.detail}; {hint}" if exc.detail else hint
            raise SolverError(exc.method, exc.solver, exc.status, exc.stage, detail) from exc

    def _run_friction(
        self, method: str, ccp_tol: float, ccp_max_iter: int
    ) -> tuple[Profile, str, str, int, float, tuple[float, ...], tuple[str, ...]]:
        """:meth:`run` with viscous friction: the convex–concave loop from the optimum without it."""
        problem = self.problem
        # the first linearisation point: the optimum without viscous friction (the same Problem with its √b̂
        # coefficients zeroed: no second pinocchio pass in a formulation)
        start = copy.copy(problem)
        object.__setattr__(start, "rows", dataclasses.replace(problem.rows, H=np.zeros_like(problem.rows.H)))
        b_bar, first = SocpModel(start, self.solver, settings=self.settings, objective=self.objective).solve_once(
            method
        )
        seconds, iterations, inaccurate, last = first.seconds, first.iterations, False, first

        def step(point: np.ndarray) -> Iterate[np.ndarray]:
            nonlocal seconds, iterations, inaccurate, last
            from .socp_model import CvxpySocp

            assert isinstance(self.backend, CvxpySocp)
            self.backend.set_tangent(point)
            b, out = self.solve_once(method)
            seconds += out.seconds
            iterations += out.iterations
            inaccurate = inaccurate or out.inaccurate
            last = out
            return Iterate(b, self.score(b), b)

        ccp = convex_concave(
            np.minimum(b_bar, viscous_cap(problem.rows, problem.N)), step, tol=ccp_tol, max_iter=ccp_max_iter
        )
        self.ccp_stop, self.ccp_lowered = ccp.stop, ccp.lowered
        assert ccp.best is not None  # every iterate of the SOCP meets the true rows
        inaccurate = inaccurate or ccp.stop == "failed"
        return (
            Profile.from_b(problem.s, ccp.best.value),
            "inaccurate" if inaccurate else "optimal",
            last.raw_status,
            iterations + self.failed_iterations,
            seconds + self.failed_seconds,
            ccp.history,
            ccp.notes,
        )


def run_socp(
    problem: Problem,
    method: str,
    solver: str | None,
    options: SocpOptions,
    settings: SolverSettings,
    max_jump: float | None = None,
) -> Result:
    """Solve ``problem`` as one SOCP (``max_jump``: the torque-jump rows of smooth-socp), as ``method``."""
    name = resolve_solver(solver, needs_soc=True)
    objective = options.goal
    model = SocpModel(problem, name, max_jump=max_jump, settings=settings, objective=objective)
    profile, status, raw, iters, t_solve, history, notes = model.run(
        method, ccp_tol=options.ccp_tol, ccp_max_iter=options.ccp_max_iter
    )
    moved = max(model.polish_moves, default=0.0)
    if moved == float("inf"):
        notes = (*notes, "feasibility polish impossible: the solver's profile is too far from feasible")
    elif moved > 1e-9:
        notes = (*notes, f"feasibility polish moved b by up to {moved:.2g} (relative to max b)")
    out: dict[str, object] = {
        "scheme": problem.scheme,
        "solver_options": dict(settings.solver_options),
        "objective": objective.label,
    }
    if max_jump is not None:
        out["max_jump"] = max_jump
    spans, gap = 0, float("nan")
    from .socp_direct import DirectClarabelSocp

    backend = model.backend
    if isinstance(backend, DirectClarabelSocp) and backend.parts >= 2:  # ≥ 2 only after a successful split solve
        spans, gap = len(backend.cuts) - 1, backend.split_gap
    return Result(
        problem=problem,
        profile=profile,
        method=method,
        solver=name,
        status=status,
        solver_status=raw,
        timings=Timings(coefficients_s=problem.coefficient_time_s, build_s=model.build_time_s, solve_s=t_solve),
        settings=out,
        iterations=iters,
        history=history,
        notes=notes,
        friction_stop=model.ccp_stop,
        friction_lowered=model.ccp_lowered,
        split_spans=spans,
        split_gap=gap,
        objective=model.value(profile),
    )


def solve_socp(problem: Problem, solver: str | None, options: SocpOptions, settings: SolverSettings) -> Result:
    """Solve the time-optimal problem as one SOCP.

    Parameters
    ----------
    problem : Problem
    solver : str, optional
        Any installed CVXPY conic solver (default ``"CLARABEL"``).
    options : SocpOptions
        The objective (:mod:`cvxtopp.objectives`; the direct Clarabel assembly for time, the CVXPY model for any
        other) and the convex–concave iterations for viscous friction.
    settings : SolverSettings
    """
    return run_socp(problem, "socp", solver, options, settings)


SPEC = register(
    MethodSpec(
        name="socp",
        description="Verscheure's SOCP in b = ṡ² (global optimum on the grid)",
        run=solve_socp,
        options=SocpOptions,
        capabilities=Capabilities(objectives=OBJECTIVES, global_optimum=True),
        solvers=lambda: tuple(conic_solvers()),
    )
)
