"""Certified solves: an exchange method that makes a profile keep every limit on every whole interval.

On interval k the time law is b(s) = b_k + 2a_k(s − s_k), so at a fixed s inside it every torque and
acceleration row is linear in (a_k, b_k), and so is the velocity row q′_j(s)²·b(s) ≤ v_j². "The row holds on
the whole interval" is the intersection of these half-spaces over s, a convex set (semi-infinite constraints;
Hettich & Kortanek, "Semi-infinite programming", SIAM Review 1993, §7 on exchange methods).

:func:`certified_solve` solves the problem (``interpolation``: rows at both ends of each interval), runs the
independent dense check (:func:`cvxtopp.feasibility.dense_check`, RNEA), adds rows at the worst point of every
(interval, channel) whose excess is above :data:`ADD_LIMIT` and spread over it (:func:`exchange_points`,
:class:`cvxtopp.rows.InteriorPoints`), and solves again, until the check finds no excess above
:data:`~cvxtopp.feasibility.CONTINUOUS_LIMIT` or :data:`MAX_ROUNDS` rounds have run. After the first solve the
grid is refined around the switches of s̈ (:func:`refined_grid`). On one grid each round's problem contains
the previous one's rows, so an optimiser's duration never falls from round to round.
"""

from __future__ import annotations

import dataclasses
import logging
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from .feasibility import CONTINUOUS_LIMIT, POINTS_PER_INTERVAL, ContinuousCheck, dense_check
from .problem import InteriorPoints, Problem
from .result import Profile, Result, Timings

log = logging.getLogger(__name__)

__all__ = [
    "certified_solve",
    "checked",
    "exchange",
    "exchange_points",
    "finish",
    "Exchange",
    "ContinuityWarning",
    "MAX_ROUNDS",
    "ADD_LIMIT",
]

T = TypeVar("T")

#: exchange rounds after the first solve
MAX_ROUNDS = 8
#: an (interval, channel) whose excess is above this gets rows (:func:`exchange_points`)
ADD_LIMIT = 0.1 * CONTINUOUS_LIMIT
#: the excess the spread rows of :func:`exchange_points` aim to leave
AIM = 0.2 * CONTINUOUS_LIMIT
#: at most this many spread rows per (interval, channel) and round
MAX_SPREAD = 7
#: a grid node where some joint's torque jumps by more than this (a fraction of τmax, the torque_jump measure)
#: is a switch of s̈; the intervals within REFINE_WIDTH of a switch or of a path end are split in REFINE_FACTOR
SWITCH_JUMP = 0.25
REFINE_WIDTH = 2
REFINE_FACTOR = 4
#: samples per interval of the check that only guides the refined grid's rows (not a certificate)
GUIDE_POINTS = POINTS_PER_INTERVAL // 4


class ContinuityWarning(UserWarning):
    """A profile exceeds a limit between grid points by more than CONTINUOUS_LIMIT."""


def _with_check(result: Result, check: ContinuousCheck, rounds: int, check_s: float) -> Result:
    feasibility = "certified" if check.certified else "grid-only"
    t = result.timings
    return dataclasses.replace(
        result,
        continuous_excess=check.worst,
        feasibility=feasibility,
        exchange_rounds=rounds,
        timings=dataclasses.replace(t, check_s=t.check_s + check_s),
    )


def checked(result: Result) -> Result:
    """``result`` with its dense check recorded; a warning and a note when it is only grid-feasible."""
    check = dense_check(result.problem, result.profile)
    out = _with_check(result, check, 0, check.seconds)
    if not check.certified:
        msg = (
            f"{result.method}/{result.solver} ({result.problem.scheme}): grid-feasible only; between grid points"
            f" {_worst(result.problem, check)}"
        )
        log.info(msg)
        out = dataclasses.replace(out, notes=(*out.notes, msg))
    return out


def _worst(problem: Problem, check: ContinuousCheck) -> str:
    """ "the <kind> limit of joint j (or another channel's label) is exceeded by x (relative) at s=…": where
    ``check`` found its worst excess."""
    k, theta, channel = check.where_worst()
    s = problem.s[k] + theta * (problem.s[k + 1] - problem.s[k])
    return f"the {problem.channel_label(channel)} is exceeded by {check.worst:.3g} (relative) at s={s:.6g}"


def exchange_points(check: ContinuousCheck) -> InteriorPoints:
    """New rows for every (interval, channel) whose excess e is above :data:`ADD_LIMIT`.

    One at its worst point θ*, and m equally spaced ones, θ = j/(m + 1): where a limit is active along a whole
    arc (a saturated torque, a velocity plateau) the worst point moves between the rows after each solve, and
    with rows spaced h apart the excess left is about e·h² (the rows' second derivative in θ). m + 1 =
    √(e/:data:`AIM`) makes that ≈ AIM, so most channels need one round; m ≤ :data:`MAX_SPREAD`. The
    neighbouring intervals of the same channel get as many rows (at a switch of s̈ the worst point moves into
    them once this interval's rows hold).
    """
    k, c = np.nonzero(check.excess > ADD_LIMIT)
    e = check.excess[k, c]
    m = np.clip(np.ceil(np.sqrt(e / AIM)) - 1, 0, MAX_SPREAD).astype(int)
    # the same channel on the neighbouring intervals, with as many rows: at a switch of s̈ the worst point
    # moves to the next interval once this one's rows hold
    N = check.excess.shape[0]
    spread = np.zeros(check.excess.shape, dtype=int) - 1
    for shift in (-1, 1, 0):
        kk = k + shift
        ok = (kk >= 0) & (kk < N)
        np.maximum.at(spread, (kk[ok], c[ok]), m[ok])
    k, c = np.nonzero(spread >= 0)
    m = spread[k, c]
    reps = m + 1
    stage, channel = np.repeat(k, reps), np.repeat(c, reps)
    j = np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps)  # 0…m within each group
    theta = np.where(j == 0, np.repeat(check.theta[k, c], reps), j / np.repeat(reps, reps))
    return InteriorPoints(stage=stage, theta=theta, channel=channel)


@dataclass(frozen=True, eq=False)
class Exchange(Generic[T]):
    """What :func:`exchange` ends with.

    Attributes
    ----------
    problem : Problem
        The last round's problem (the caller's plus the interior rows added).
    value : object
        The last round's output of ``produce``.
    check : ContinuousCheck
        The dense check of its profile.
    rounds : int
        Exchange rounds after the first call.
    history : tuple of float
        The worst excess after each call.
    check_s : float
        Time spent in the dense checks [s].
    """

    problem: Problem
    value: T
    check: ContinuousCheck
    rounds: int
    history: tuple[float, ...]
    check_s: float

    def note(self, what: str) -> str:
        """One line for a Result's notes: how the certificate was reached, or where it failed."""
        check = self.check
        if check.certified:
            return (
                f"{what} certified: {self.rounds} exchange round(s), {len(self.problem.interior)} interior rows;"
                f" excess between grid points {check.worst:.2g} (dense check, {check.points} points per interval"
                " + local maxima)"
            )
        return (
            f"{what} not certified after {self.rounds} exchange rounds: {_worst(self.problem, check)}, between grid"
            f" points (excess by round: {', '.join(f'{w:.2g}' for w in self.history)})"
        )


def refined_grid(problem: Problem, profile: Profile) -> np.ndarray | None:
    """The grid with the intervals around the switches of s̈ split, or None when there is none to split.

    With one s̈ per interval, an interval that holds a switch must keep its rows at both ends with one a_k,
    and the duration pays for it to first order in Δ (T − T* is proportional to Δ). Splitting
    the REFINE_WIDTH intervals on either side of each switch (a node where some joint's torque jumps by more
    than SWITCH_JUMP·τmax, or a user row of ``problem.constraints`` by more than SWITCH_JUMP of its scale) and of
    the path's ends into REFINE_FACTOR pieces buys most of that back for a few per cent more intervals.
    """
    a = profile.a
    N = a.shape[0]
    if N < 2:
        return None
    jump = (np.abs(problem.nodes.m[1:-1] * np.diff(a)[:, None]) / problem.robot.torque_scale).max(axis=1)
    n_user = sum(1 for kind, _ in problem.channels if kind == "user")
    user = [c for c, kind in enumerate(problem.rows.kind) if kind == "user"][:n_user]
    if user:  # a user row's jump at its point k (the scheme's own point, the first block of rows)
        F = problem.rows.F[1:, user]
        jump = np.maximum(jump, np.abs(F * np.diff(a)[:, None]).max(axis=1))
    nodes = 1 + np.flatnonzero(jump > SWITCH_JUMP)
    mark = np.zeros(N, dtype=bool)
    for k in nodes:
        mark[max(k - REFINE_WIDTH, 0) : k + REFINE_WIDTH] = True
    mark[:REFINE_WIDTH] = True
    mark[-REFINE_WIDTH:] = True
    s = problem.s
    pieces = np.where(mark, REFINE_FACTOR, 1)
    steps = np.repeat(np.diff(s) / pieces, pieces)
    start = np.repeat(s[:-1], pieces)
    offset = np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    grid = np.append(start + offset * steps, s[-1])
    return grid


def on_grid(points: InteriorPoints, old: np.ndarray, new: np.ndarray) -> InteriorPoints:
    """``points`` (on the grid ``old``) placed on the grid ``new`` at the same path coordinates."""
    if not len(points):
        return points
    s = old[points.stage] + points.theta * np.diff(old)[points.stage]
    k = np.clip(np.searchsorted(new, s, side="right") - 1, 0, new.shape[0] - 2)
    theta = np.clip((s - new[k]) / np.diff(new)[k], 0.0, 1.0)
    return InteriorPoints(stage=k, theta=theta, channel=points.channel)


def exchange(
    problem: Problem,
    produce: Callable[[Problem], T],
    profile_of: Callable[[T], Profile],
    max_rounds: int = MAX_ROUNDS,
    refine: bool = False,
) -> Exchange[T]:
    """Call ``produce`` on ``problem``, then on it with :func:`exchange_points` added, until certified.

    Parameters
    ----------
    problem : Problem
        Any scheme; its own :attr:`~cvxtopp.Problem.interior` points are kept.
    produce : callable
        ``produce(problem)`` → a value whose profile ``profile_of`` gives (a Result, a smoothed profile, …).
    max_rounds : int
        Exchange rounds after the first call.
    refine : bool
        After the first call, split the intervals around its switches of s̈ (:func:`refined_grid`); the rows
        found so far move to the new grid, and the rounds go on there (one more call even when the first
        profile was certified already).
    """
    current = problem
    history: list[float] = []
    check_s = 0.0
    for rounds in range(max_rounds + 1):
        value = produce(current)
        profile = profile_of(value)
        grid = refined_grid(current, profile) if refine and rounds == 0 else None
        t0 = time.perf_counter()
        # every round: its local maxima place the next rows; a round that is followed by the refined grid's
        # only needs them, and takes GUIDE_POINTS samples per interval and one parabolic step
        check = (
            dense_check(current, profile, points=GUIDE_POINTS, steps=1)
            if grid is not None
            else dense_check(current, profile)
        )
        check_s += time.perf_counter() - t0
        history.append(check.worst)
        if (check.certified and grid is None) or rounds == max_rounds:
            break
        points = current.interior.merged(exchange_points(check)) if not check.certified else current.interior
        log.debug("certify round %d: %d interior rows (worst excess %.3g)", rounds + 1, len(points), check.worst)
        if grid is not None:
            points = on_grid(points, current.s, grid)
            current = current.refined(grid, points)
        else:
            current = current.with_interior(points)
    return Exchange(current, value, check, rounds, tuple(history), check_s)


def finish(result: Result, ex: Exchange, what: str) -> Result:
    """``result`` with the outcome of ``ex`` recorded: feasibility, excess, rounds, a note; a warning and
    status ``"inaccurate"`` when it is not certified."""
    out = _with_check(result, ex.check, ex.rounds, ex.check_s)
    note = ex.note(what)
    if not ex.check.certified:
        log.warning(note)
        warnings.warn(note, ContinuityWarning, stacklevel=3)
        out = dataclasses.replace(out, status="inaccurate")
    return dataclasses.replace(out, notes=(*out.notes, note))


def certified_solve(
    problem: Problem, run: Callable[[Problem], Result], max_rounds: int = MAX_ROUNDS, refine: bool = True
) -> Result:
    """Solve ``problem`` with ``run`` and exchange rounds until the dense check certifies the profile.

    Parameters
    ----------
    problem : Problem
        Any scheme; its own :attr:`~cvxtopp.Problem.interior` points are kept.
    run : callable
        ``run(problem) -> Result`` (a formulation on a problem).
    max_rounds : int
        Exchange rounds after the first solve.
    refine : bool
        Split the intervals around the first solve's switches of s̈ (:func:`refined_grid`): the Result is then
        on that non-uniform grid (``Result.s``, ``Result.problem``).

    Returns
    -------
    Result
        On the last round's problem (the caller's with the added interior rows, on the refined grid), ``feasibility``
        ``"certified"`` when its excess is ≤ CONTINUOUS_LIMIT; otherwise ``"grid-only"``, status
        ``"inaccurate"``, a note and a :class:`ContinuityWarning`. Timings and iterations add up every round.
    """
    runs: list[Result] = []

    def produce(p: Problem) -> Result:
        runs.append(run(p))
        return runs[-1]

    ex = exchange(problem, produce, lambda r: r.profile, max_rounds, refine=refine)
    result = runs[-1]
    timings = Timings(
        coefficients_s=ex.problem.coefficient_time_s,
        build_s=sum(r.timings.build_s for r in runs),
        solve_s=sum(r.timings.solve_s for r in runs),
        smoothing_s=result.timings.smoothing_s,
    )
    result = dataclasses.replace(
        result,
        timings=timings,
        iterations=sum(r.iterations for r in runs),
        settings={**dict(result.settings), "certify": True, "refine": refine},
    )
    return finish(result, ex, "profile")
