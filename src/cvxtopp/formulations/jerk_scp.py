"""``jerk-scp``: the time-optimal rest-to-rest time law with joint jerk limits |q⃛_j| ≤ J_j, by sequential convex
programming on the continuous-s̈ law of :mod:`cvxtopp.jerk_law`.

The loop (each subproblem the one CVXPY model of :mod:`.jerk_model`, compiled once, its tangents re-set):

1. Solve with the jerk rows loosened (|L_j|/J_j ≤ :data:`~.jerk_model.FREE_ALPHA`; torque, velocity,
   acceleration and the end blocks' exact jerk bound as always). Its law keeps every limit but jerk; the dense
   check (:func:`cvxtopp.jerk_law.check_law`) measures its largest jerk ratio ρ, and the law is time-scaled by
   λ = ρ^{−1/3} (ṡ → λṡ: jerk × λ³, torque beyond its rest value × λ², so a law within the torque limits stays
   within them). This is the first iterate, feasible.
2. Linearise the jerk rows at the iterate (tangent of 1/√b, an inner approximation exact at the iterate) and
   solve: the iterate is feasible for the subproblem, and its optimum keeps the true jerk rows at the row
   points. The dense check of the new law decides; where it finds an excess between the row points (or from the
   solver's tolerance) above :data:`~cvxtopp.jerk_law.CHECK_LIMIT`, the law is time-scaled by the λ < 1 that
   removes it (:meth:`~cvxtopp.jerk_law.LawCheck.scaling`). So **every iterate passes the dense check**.
3. Linearise at the latest iterate and repeat. Stop when the exact duration changes by ≤ ``tol``·T
   (``converged``) or has risen :data:`MAX_RISES` times (``rose``: a time scaling after a solve, or the chord
   objective, can cost more than the solve gained); the best iterate is returned. After ``max_iter``
   subproblems without either, :class:`JerkScpError` (a :class:`~cvxtopp.errors.SolverError`) is raised,
   carrying the best iterate as ``best``; a subproblem the solver does not solve raises
   :class:`~cvxtopp.errors.SolverError` with its status. Nothing is returned silently.

What is guaranteed: the returned law passes the dense check (jerk, torque with Coulomb friction, joint velocity
and acceleration at 33 points per interval, local maxima refined; ``JerkResult.check``); its duration is exact
for that law (``JerkResult.duration``). It is a stationary point of the discretised problem in the sense of the
convex–concave procedure (Lipp & Boyd 2016), not a certified global optimum. What is not: viscous friction
(refused), a moving start or end (refused: the law is rest to rest), the Problem's scheme (the rows are this
method's own, at the points of :mod:`.jerk_model`), the exchange rounds of :mod:`cvxtopp.certify` (they refine
the constant-s̈ law; this method runs its own check instead).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InfeasibleError, InvalidInputError, SolverError
from ..jerk_law import JerkLaw, LawCheck, LawTrajectory, check_law
from ..result import Profile, Result, Timings
from .base import check_outcome, conic_solvers, resolve_solver
from .registry import Capabilities, MethodSpec, register

if TYPE_CHECKING:
    from ..problem import Problem
    from .options import SolverSettings

log = logging.getLogger(__name__)

__all__ = [
    "JerkScpOptions",
    "JerkResult",
    "JerkScpError",
    "solve_jerk_scp",
    "METHOD",
    "SCALE_MARGIN",
    "RISE_FLOOR",
    "MAX_RISES",
]

METHOD = "jerk-scp"
#: a time scaling that removes an excess aims this far inside the limits, relative
SCALE_MARGIN = 1e-9
#: a duration that rises by more than this, relative, counts as a rise (smaller changes are the solver's floor)
RISE_FLOOR = 1e-9
#: the iterations stop ("rose") at the MAX_RISES-th rise; the best iterate is returned
MAX_RISES = 3


@dataclass(frozen=True)
class JerkScpOptions:
    """Options of ``jerk-scp``.

    Attributes
    ----------
    jerk_limits : tuple of float
        J_j > 0 [rad/s³], one per joint (or one for all). Required.
    tol : float
        Stop when the duration changes by ≤ this, relative, between iterates.
    max_iter : int
        At most this many linearised subproblems; without convergence by then, :class:`JerkScpError`.
    """

    jerk_limits: tuple[float, ...] = ()
    tol: float = 1e-7
    max_iter: int = 30

    def __post_init__(self) -> None:
        if not self.jerk_limits:
            raise InvalidInputError("jerk_limits", None, "jerk-scp needs jerk_limits=(J1, …) [rad/s³], one per joint")
        if not all(math.isfinite(j) and j > 0 for j in self.jerk_limits):
            raise InvalidInputError("jerk_limits", self.jerk_limits, "jerk limits must be finite and > 0")
        if not (math.isfinite(self.tol) and self.tol > 0):
            raise InvalidInputError("tol", self.tol, "must be finite and > 0")
        if self.max_iter < 1:
            raise InvalidInputError("max_iter", self.max_iter, "must be >= 1")


@dataclass(frozen=True, eq=False, kw_only=True)
class JerkResult(Result):
    """A :class:`~cvxtopp.result.Result` whose time law is a :class:`~cvxtopp.jerk_law.JerkLaw`.

    ``profile`` holds the law's b at the nodes and, per interval, the mean s̈ (b_{k+1} − b_k)/(2Δ_k), which is
    the mean of the two node values on the regular intervals (¾ of the inner node's value in the two end
    blocks); ``duration`` and ``trajectory`` are the law's own.

    Attributes
    ----------
    law : JerkLaw
    jerk_limits : ndarray, shape (n,)
        [rad/s³].
    check : LawCheck
        The dense check of ``law``.
    scp_stop : {"converged", "rose"}
        How the iterations ended.
    scaled : int
        How many iterates were time-scaled to pass the dense check.
    """

    law: JerkLaw
    jerk_limits: np.ndarray
    check: LawCheck
    scp_stop: str
    scaled: int

    @property
    def duration(self) -> float:
        """The law's exact duration T [s]."""
        return self.law.duration

    def trajectory(self) -> LawTrajectory:
        """The law's continuous trajectory (:class:`cvxtopp.jerk_law.LawTrajectory`; ``.sample(dt)`` samples it)."""
        return LawTrajectory(self.problem.robot, self.problem.path, self.profile, law=self.law)


class JerkScpError(SolverError):
    """The iterations did not converge within ``max_iter``; ``best`` is the best iterate (it passes the dense
    check)."""

    def __init__(self, solver: str, iterations: int, best: JerkResult) -> None:
        self.best = best
        super().__init__(
            METHOD,
            solver,
            "not converged",
            detail=f"the duration still changes after max_iter={iterations} linearised subproblems"
            f" (best T = {best.duration:.9g} s, in .best); raise max_iter or tol",
        )


def _jerk_limits(problem: Problem, opts: JerkScpOptions) -> np.ndarray:
    n = problem.robot.dof
    lim = np.asarray(opts.jerk_limits, dtype=float)
    if lim.size == 1:
        lim = np.full(n, float(lim[0]))
    if lim.shape != (n,):
        raise InvalidInputError("jerk_limits", opts.jerk_limits, f"must have length {n} (one per joint) or 1")
    return lim


def _check_problem(problem: Problem) -> None:
    if problem.b_start != 0 or problem.b_end != 0:
        raise InvalidInputError(
            "sd_start" if problem.b_start != 0 else "sd_end",
            math.sqrt(problem.b_start if problem.b_start != 0 else problem.b_end),
            "jerk-scp solves rest-to-rest motions (ṡ = 0 at both ends)",
        )
    if problem.robot.has_viscous:
        raise InvalidInputError("viscous", problem.robot.viscous.tolist(), "jerk-scp handles no viscous friction")
    if problem.N < 4:
        raise InvalidInputError("grid", problem.N, "jerk-scp needs N >= 4 intervals")
    problem.path.dddq(problem.s[:1])  # a path without q‴ is refused here, naming itself


def _feasible(problem: Problem, law: JerkLaw, limits: np.ndarray) -> tuple[JerkLaw, LawCheck, bool]:
    """``law`` checked, time-scaled when the check finds an excess: (law, its check, whether it was scaled)."""
    check = check_law(problem, law, limits)
    if check.passed:
        return law, check, False
    lam = check.scaling() * (1.0 - SCALE_MARGIN)
    if not lam > 0:
        raise InfeasibleError(f"{METHOD}: the limits leave no room to move at s={check.where:.6g}")
    law = law.scaled(lam)
    check = check_law(problem, law, limits)
    if not check.passed:
        raise SolverError(
            METHOD, "dense check", "excess", detail=f"the time-scaled law still exceeds a limit by {check.worst:.3g}"
        )
    return law, check, True


def solve_jerk_scp(problem: Problem, solver: str | None, opts: JerkScpOptions, settings: SolverSettings) -> JerkResult:
    """Run ``jerk-scp`` on ``problem`` (see the module docstring).

    Parameters
    ----------
    problem : Problem
        Rest to rest, without viscous friction, on a path with q‴.
    solver : str, optional
        A CVXPY conic solver (Clarabel by default).
    opts : JerkScpOptions
    settings : SolverSettings
        Its ``solver_options`` go to the solver.

    Returns
    -------
    JerkResult

    Raises
    ------
    InvalidInputError
        A moving start or end, viscous friction, a path without q‴, jerk limits of the wrong length.
    InfeasibleError
        The jerk-free subproblem is infeasible.
    JerkScpError
        No convergence within ``max_iter``.
    SolverError
        A subproblem the solver does not solve.
    """
    from .jerk_model import JerkModel

    _check_problem(problem)
    limits = _jerk_limits(problem, opts)
    name = resolve_solver(solver, needs_soc=True)
    model = JerkModel(problem, limits, name, dict(settings.solver_options))
    build_s, solve_s, check_s, iters = model.solver.build_time_s, 0.0, 0.0, 0
    history: list[float] = []
    scaled = rises = 0

    def step(stage: int) -> tuple[JerkLaw, LawCheck, bool]:
        nonlocal solve_s, check_s, iters, scaled
        outcome = model.solve()
        solve_s += outcome.seconds
        iters += outcome.iterations
        if outcome.status in ("infeasible", "infeasible_inaccurate"):
            raise InfeasibleError(f"{METHOD}/{name} ({outcome.raw_status}): no time law keeps the limits on this grid")
        check_outcome(outcome, METHOD, name, stage=stage)
        t0 = time.perf_counter()
        law, check, was_scaled = _feasible(problem, model.law(), limits)
        check_s += time.perf_counter() - t0
        scaled += int(was_scaled)
        history.append(law.duration)
        return law, check, outcome.inaccurate

    law, check, inaccurate = step(0)  # jerk-free: the time scaling makes it the first feasible iterate
    best = (law, check, inaccurate)
    stop = ""
    for it in range(1, opts.max_iter + 1):
        previous = law.duration
        model.linearise(law)
        law, check, inaccurate = step(it)
        if law.duration < best[0].duration:
            best = (law, check, inaccurate)
        if abs(law.duration - previous) <= opts.tol * previous:
            stop = "converged"
        elif law.duration > previous * (1.0 + RISE_FLOOR):
            rises += 1
            stop = "rose" if rises >= MAX_RISES else ""
        if stop:
            break
    law, check, inaccurate = best
    result = JerkResult(
        problem=problem,
        profile=Profile.from_b(problem.s, law.b),
        method=METHOD,
        solver=name,
        status="inaccurate" if inaccurate else "optimal",  # its solve's; the law passes the dense check either way
        solver_status="AlmostSolved" if inaccurate else "Solved",
        timings=Timings(build_s=build_s, solve_s=solve_s, check_s=check_s),
        settings={**dataclasses.asdict(opts), "jerk_limits": tuple(limits.tolist())},
        iterations=iters,
        history=tuple(history),
        notes=(
            f"jerk-scp: {len(history) - 1} linearised subproblems ({stop or 'cap'}), {scaled} iterates time-scaled"
            f" to pass the dense check; worst excess {check.worst:.2e} (jerk {check.jerk:.2e})",
        ),
        feasibility="certified",
        continuous_excess=max(check.worst, 0.0),
        law=law,
        jerk_limits=limits,
        check=check,
        scp_stop=stop or "cap",
        scaled=scaled,
    )
    if not stop:
        raise JerkScpError(name, opts.max_iter, result)
    log.info("%s/%s: T = %.9g s after %d subproblems (%s)", METHOD, name, law.duration, len(history), stop)
    return result


SPEC = register(
    MethodSpec(
        name=METHOD,
        description="time-optimal rest-to-rest law with joint jerk limits (continuous s̈; sequential convex"
        " programming; needs jerk_limits)",
        run=solve_jerk_scp,
        options=JerkScpOptions,
        capabilities=Capabilities(
            schemes=("collocation", "interpolation", "midpoint"),
            friction=("coulomb",),
            limits=("torque", "velocity", "acceleration", "jerk"),
            requires=("jerk_limits",),
            checks_itself=True,
        ),
        solvers=lambda: tuple(conic_solvers()),
    )
)
