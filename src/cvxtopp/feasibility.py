"""The continuous-time check: every limit on every whole interval, by pinocchio RNEA, independent of the rows.

A profile fixes the time law between grid points too: on interval k, s̈ = a_k and b(s) = b_k + 2a_k(s − s_k).
At s = s_k + θΔ_k the robot is at q(s) with q̇ = q′(s)√b(s) and q̈ = q′(s)a_k + q″(s)b(s), and needs

* the torque τ = RNEA(q, q̇, q̈) + f_c·sign(q̇) + K_v·q̇ within [τ_lower, τ_upper] (excess over τmax_j);
* |q̇_j| ≤ v_j and |q̈_j| ≤ α_j where those limits are finite (excess relative to the limit).

:func:`dense_check` evaluates these at ``points`` + 1 equally spaced θ of every interval (both ends included),
then refines the largest sample of every (interval, channel) within :data:`REFINE_BAND` of its limit by
successive parabolic steps on the neighbouring samples' bracket, and evaluates the path's breakpoints (where
q″ has kinks and a maximum may sit on a corner). Nothing here reads the Problem's rows or
coefficients: only the robot, the path and the profile, so it can certify a result of any formulation.
Coulomb friction takes the sign of q′_j (the direction of motion, also at rest); where q′_j = 0 the
``conservative`` convention takes the worse of ±f_c, as the rows do.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .errors import InvalidInputError

if TYPE_CHECKING:
    from .problem import Problem
    from .result import Profile

__all__ = [
    "ContinuousCheck",
    "dense_check",
    "excess_at",
    "brute_force_excess",
    "CONTINUOUS_LIMIT",
    "POINTS_PER_INTERVAL",
]

#: a result is certified when no limit is exceeded by more than this anywhere (relative to the limit)
CONTINUOUS_LIMIT = 1e-6
#: equally spaced samples per interval (plus the end point) before the local maximisation
POINTS_PER_INTERVAL = 16
#: samples within this of their limit (relative) are refined to the local maximum
REFINE_BAND = 1e-3
#: successive parabolic steps of the refinement
REFINE_STEPS = 2


@dataclass(frozen=True, eq=False)
class ContinuousCheck:
    """The worst excess of every limit channel on every interval.

    Attributes
    ----------
    excess : ndarray, shape (N, C)
        Largest relative excess (negative: margin) of channel c on interval k.
    theta : ndarray, shape (N, C)
        Where in the interval it is, 0 ≤ θ ≤ 1.
    channels : tuple of (str, int)
        The (kind, joint) of each column, as :attr:`cvxtopp.Problem.channels`.
    points : int
        Samples per interval before the refinement.
    evaluations : int
        RNEA evaluations spent.
    seconds : float
        Wall-clock time of the check [s].
    """

    excess: np.ndarray
    theta: np.ndarray
    channels: tuple[tuple[str, int], ...]
    points: int
    evaluations: int
    seconds: float = field(default=0.0)

    @property
    def worst(self) -> float:
        """max(0, largest excess anywhere)."""
        return max(0.0, float(self.excess.max(initial=0.0)))

    def worst_of(self, kind: str) -> float:
        """max(0, largest excess of the channels of ``kind``)."""
        cols = [i for i, (k, _) in enumerate(self.channels) if k == kind]
        return max(0.0, float(self.excess[:, cols].max(initial=0.0))) if cols else 0.0

    def where_worst(self) -> tuple[int, float, tuple[str, int]]:
        """(interval, θ, channel) of the largest excess."""
        k, c = np.unravel_index(int(np.argmax(self.excess)), self.excess.shape)
        return int(k), float(self.theta[k, c]), self.channels[c]

    @property
    def certified(self) -> bool:
        """True when no limit is exceeded by more than :data:`CONTINUOUS_LIMIT`."""
        return self.worst <= CONTINUOUS_LIMIT


def excess_at(problem: Problem, profile: Profile, stage: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Relative excess of every channel at s = s_k + θΔ_k under ``profile``, shape (M, C), by RNEA.

    Parameters
    ----------
    problem : Problem
        Supplies the robot, the path and the channels (not the rows).
    profile : Profile
    stage : ndarray of int, shape (M,)
    theta : ndarray, shape (M,)
    """
    robot, path = problem.robot, problem.path
    s_grid, b_grid, a_grid = profile.s, profile.b, profile.a
    delta = np.diff(s_grid)[stage]
    a = a_grid[stage]
    b = np.maximum(b_grid[stage] + 2.0 * a * theta * delta, 0.0)
    s = np.clip(s_grid[stage] + theta * delta, s_grid[0], s_grid[-1])
    q, dqs, ddqs = path.q(s), path.dq(s), path.ddq(s)
    sd = np.sqrt(b)[:, None]
    dq = dqs * sd
    ddq = dqs * a[:, None] + ddqs * b[:, None]
    tau = robot.inverse_dynamics(q, dq, ddq) + robot.viscous * dq
    # Coulomb friction opposes the direction of motion, sign(q̇) = sign(q′) for ṡ ≥ 0 (also at rest, where the
    # motion starts or ends along q′); where q′_j = 0 the conservative convention takes the worse of ±f_c
    fc = robot.coulomb
    direction = np.sign(dqs)
    if problem.coulomb_convention == "conservative":
        still = direction == 0.0
        up = tau + np.where(still, fc, fc * direction)
        low = tau + np.where(still, -fc, fc * direction)
    else:
        up = low = tau + fc * direction
    columns = [np.maximum(up - robot.torque_upper, robot.torque_lower - low) / robot.torque_scale]
    for values, limits in ((ddq, robot.acceleration_limits), (dq, robot.velocity_limits)):
        finite = np.flatnonzero(np.isfinite(limits))
        if finite.size:
            columns.append(np.abs(values[:, finite]) / limits[finite] - 1.0)
    return np.hstack(columns)


def dense_check(
    problem: Problem, profile: Profile, points: int = POINTS_PER_INTERVAL, refine: bool = True
) -> ContinuousCheck:
    """Evaluate every limit on every interval of ``profile`` (see the module docstring).

    Parameters
    ----------
    problem : Problem
        Its robot and path; ``profile`` must be on its grid.
    profile : Profile
    points : int
        Samples per interval (θ = 0, 1/points, …, 1), ≥ 2.
    refine : bool
        Refine the largest sample of every (interval, channel) near its limit to the local maximum.

    Returns
    -------
    ContinuousCheck
    """
    t0 = time.perf_counter()
    if points < 2:
        raise InvalidInputError("points", points, "need at least 2 samples per interval")
    if profile.s.shape != problem.s.shape or not np.allclose(
        profile.s, problem.s, rtol=0, atol=1e-12 * problem.path.length
    ):
        raise InvalidInputError("profile", profile.s.shape, "is not on the problem's grid")
    N = profile.a.shape[0]
    grid = np.linspace(0.0, 1.0, points + 1)
    stage = np.repeat(np.arange(N), points + 1)
    theta = np.tile(grid, N)
    values = excess_at(problem, profile, stage, theta).reshape(N, points + 1, -1)  # (N, S, C)
    evaluations = stage.size
    best_i = np.argmax(values, axis=1)  # (N, C)
    excess = np.take_along_axis(values, best_i[:, None, :], axis=1)[:, 0, :]
    where = grid[best_i]
    if refine:
        k, c = np.nonzero(excess > -REFINE_BAND)
        if k.size:
            i = best_i[k, c]
            h = 1.0 / points
            # bracket [θ_{i−1}, θ_{i+1}] ∩ [0, 1] and the parabola through the three samples
            lo_i, hi_i = np.maximum(i - 1, 0), np.minimum(i + 1, points)
            f_lo, f_mid, f_hi = values[k, lo_i, c], values[k, i, c], values[k, hi_i, c]
            x_lo, x_mid, x_hi = grid[lo_i], grid[i], grid[hi_i]
            x_best, f_best = x_mid.copy(), f_mid.copy()
            step = h
            for _ in range(REFINE_STEPS):
                x_new = _parabola_vertex(x_lo, x_mid, x_hi, f_lo, f_mid, f_hi)
                x_new = np.clip(x_new, np.maximum(x_best - step, 0.0), np.minimum(x_best + step, 1.0))
                f_new = excess_at(problem, profile, k, x_new)[np.arange(k.size), c]
                evaluations += k.size
                better = f_new > f_best
                x_best, f_best = np.where(better, x_new, x_best), np.where(better, f_new, f_best)
                # next bracket: around the best point, a quarter as wide
                step *= 0.25
                x_lo, x_hi = np.maximum(x_best - step, 0.0), np.minimum(x_best + step, 1.0)
                x_mid = x_best
                ev = excess_at(problem, profile, np.concatenate([k, k]), np.concatenate([x_lo, x_hi]))
                evaluations += 2 * k.size
                f_lo, f_hi = ev[: k.size][np.arange(k.size), c], ev[k.size :][np.arange(k.size), c]
                f_mid = f_best
                for x_side, f_side in ((x_lo, f_lo), (x_hi, f_hi)):
                    better = f_side > f_best
                    x_best, f_best = np.where(better, x_side, x_best), np.where(better, f_side, f_best)
            excess[k, c] = f_best
            where[k, c] = x_best
    # kinks of q″ (the path's breakpoints): a maximum can sit on one, where the parabolic steps cannot find it
    knots = np.asarray(problem.path.breakpoints, dtype=float)
    kk = np.searchsorted(profile.s, knots, side="right") - 1
    inside = (kk >= 0) & (kk < N)
    if inside.any():
        kk, knots = kk[inside], knots[inside]
        tk = np.clip((knots - profile.s[kk]) / np.diff(profile.s)[kk], 0.0, 1.0)
        at = excess_at(problem, profile, kk, tk)
        evaluations += kk.size
        for i in range(kk.size):
            better = at[i] > excess[kk[i]]
            excess[kk[i], better] = at[i, better]
            where[kk[i], better] = tk[i]
    return ContinuousCheck(
        excess=excess,
        theta=where,
        channels=problem.channels,
        points=points,
        evaluations=int(evaluations),
        seconds=time.perf_counter() - t0,
    )


def _parabola_vertex(
    x0: np.ndarray, x1: np.ndarray, x2: np.ndarray, f0: np.ndarray, f1: np.ndarray, f2: np.ndarray
) -> np.ndarray:
    """θ of the vertex of the parabola through three points; the middle point where it is not a maximum."""
    d1, d2 = x1 - x0, x2 - x1
    num = d1**2 * (f1 - f2) - d2**2 * (f1 - f0)
    den = d1 * (f1 - f2) + d2 * (f1 - f0)  # > 0 exactly when the parabola is concave
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = x1 - 0.5 * num / den
    return np.where((den > 0) & np.isfinite(vertex), vertex, x1)


def brute_force_excess(problem: Problem, profile: Profile, per_interval: int = 100) -> float:
    """The largest excess at ``per_interval`` + 1 equally spaced points of every interval, by pinocchio's own
    ``rnea`` called point by point: a reference for :func:`dense_check` that shares none of its code (no
    compiled RNEA, no refinement); slow (P·N pinocchio calls)."""
    import pinocchio as pin

    robot, path = problem.robot, problem.path
    model, data = robot.model, robot.model.createData()
    theta = np.linspace(0.0, 1.0, per_interval + 1)
    k = np.repeat(np.arange(profile.a.shape[0]), theta.size)
    th = np.tile(theta, profile.a.shape[0])
    delta = np.diff(profile.s)[k]
    a = profile.a[k]
    b = np.maximum(profile.b[k] + 2.0 * a * th * delta, 0.0)
    s = profile.s[k] + th * delta
    q, dqs, ddqs = path.q(s), path.dq(s), path.ddq(s)
    dq = dqs * np.sqrt(b)[:, None]
    ddq = dqs * a[:, None] + ddqs * b[:, None]
    tau = np.array([pin.rnea(model, data, q[i], dq[i], ddq[i]) for i in range(s.size)]) + robot.viscous * dq
    fc, sign = robot.coulomb, np.sign(dqs)
    if problem.coulomb_convention == "conservative":
        up, low = tau + np.where(sign == 0, fc, fc * sign), tau + np.where(sign == 0, -fc, fc * sign)
    else:
        up = low = tau + fc * sign
    worst = float((np.maximum(up - robot.torque_upper, robot.torque_lower - low) / robot.torque_scale).max())
    for values, limits in ((dq, robot.velocity_limits), (ddq, robot.acceleration_limits)):
        finite = np.isfinite(limits)
        if finite.any():
            worst = max(worst, float((np.abs(values[:, finite]) / limits[finite] - 1.0).max()))
    return max(worst, 0.0)
