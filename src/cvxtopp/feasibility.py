"""The continuous-time check: every limit on every whole interval, by pinocchio RNEA, independent of the rows.

A profile fixes the time law between grid points too: on interval k, s̈ = a_k and b(s) = b_k + 2a_k(s − s_k).
At s = s_k + θΔ_k the robot is at q(s) with q̇ = q′(s)√b(s) and q̈ = q′(s)a_k + q″(s)b(s), and needs

* the torque τ = RNEA(q, q̇, q̈) + f_c·sign(q̇) + K_v·q̇ within [τ_lower, τ_upper] (excess over τmax_j);
* |q̇_j| ≤ v_j and |q̈_j| ≤ α_j where those limits are finite (excess relative to the limit);
* the limits of ``Problem.constraints`` (:mod:`cvxtopp.constraints`): the linear speed of a frame,
  ‖J_v(q)·q̇‖ ≤ v_max by pinocchio's frame Jacobian, and the user rows, their function evaluated at s.

:func:`dense_check` evaluates these at ``points`` + 1 equally spaced θ of every interval (both ends included),
then refines the largest sample of every (interval, channel) within :data:`REFINE_BAND` of its limit by
successive parabolic steps on the neighbouring samples' bracket, and evaluates the path's breakpoints (where
q″ has kinks and a maximum may sit on a corner). Nothing here reads the Problem's rows or
coefficients: only the robot, the path, the profile and the constraints, so it can certify a result of any
formulation.
Coulomb friction takes the sign of q′_j (the direction of motion, also at rest); where q′_j = 0 the
``conservative`` convention takes the worse of ±f_c, as the rows do.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .compiled import HAVE_NUMBA, jit
from .constraints import constraint_excess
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
REFINE_BAND = 5e-4
#: successive parabolic steps of the refinement (one RNEA evaluation each)
REFINE_STEPS = 3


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
    q, dqs, ddqs = path.derivatives(s)
    dq = dqs * np.sqrt(b)[:, None]
    ddq = dqs * a[:, None] + ddqs * b[:, None]
    tau = robot.inverse_dynamics(q, dq, ddq)
    acc = np.flatnonzero(np.isfinite(robot.acceleration_limits))
    vel = np.flatnonzero(np.isfinite(robot.velocity_limits))
    out = np.empty((s.shape[0], robot.dof + acc.size + vel.size))
    args = (
        tau, dq, ddq, dqs, robot.coulomb, robot.viscous, robot.torque_lower, robot.torque_upper, robot.torque_scale,
        problem.coulomb_convention == "conservative", acc, robot.acceleration_limits[acc], vel,
        robot.velocity_limits[vel], out,
    )  # fmt: skip
    (_channel_excess if HAVE_NUMBA else _channel_excess_numpy)(*args)
    if problem.constraints:
        out = np.hstack([out, constraint_excess(robot, problem.constraints, s, q, dqs, ddqs, a, b)])
    return out


@jit
def _channel_excess(tau, dq, ddq, dqs, fc, kv, lower, upper, scale, conservative, acc, acc_lim, vel, vel_lim, out):
    """:func:`_channel_excess_numpy`, compiled point by point."""
    P, n = tau.shape
    for k in range(P):
        for j in range(n):
            t = tau[k, j] + kv[j] * dq[k, j]
            d = 1.0 if dqs[k, j] > 0 else (-1.0 if dqs[k, j] < 0 else 0.0)
            if d == 0.0 and conservative:
                up, low = t + fc[j], t - fc[j]
            else:
                up = low = t + fc[j] * d
            out[k, j] = max(up - upper[j], lower[j] - low) / scale[j]
        for i in range(acc.shape[0]):
            out[k, n + i] = abs(ddq[k, acc[i]]) / acc_lim[i] - 1.0
        for i in range(vel.shape[0]):
            out[k, n + acc.shape[0] + i] = abs(dq[k, vel[i]]) / vel_lim[i] - 1.0


def _channel_excess_numpy(
    tau, dq, ddq, dqs, fc, kv, lower, upper, scale, conservative, acc, acc_lim, vel, vel_lim, out
):
    """Excess of every channel (torque with friction, acceleration, velocity) into ``out`` (P, C).

    Coulomb friction opposes the direction of motion, sign(q̇) = sign(q′) for ṡ ≥ 0 (also at rest, where the
    motion starts or ends along q′); where q′_j = 0 the conservative convention takes the worse of ±f_c.
    """
    tau = tau + kv * dq
    direction = np.sign(dqs)
    if conservative:
        still = direction == 0.0
        up, low = tau + np.where(still, fc, fc * direction), tau + np.where(still, -fc, fc * direction)
    else:
        up = low = tau + fc * direction
    n = tau.shape[1]
    out[:, :n] = np.maximum(up - upper, lower - low) / scale
    out[:, n : n + acc.size] = np.abs(ddq[:, acc]) / acc_lim - 1.0
    out[:, n + acc.size :] = np.abs(dq[:, vel]) / vel_lim - 1.0


def dense_check(
    problem: Problem,
    profile: Profile,
    points: int = POINTS_PER_INTERVAL,
    refine: bool = True,
    steps: int = REFINE_STEPS,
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
    steps : int
        Successive parabolic steps of that refinement (one RNEA evaluation each).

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
            # successive parabolic interpolation on the triple of samples around the best one (shifted inside
            # the interval at its ends), one evaluation per step, keeping a triple that brackets the best point
            mid = np.clip(best_i[k, c], 1, points - 1)
            xa, xb, xc = grid[mid - 1], grid[mid], grid[mid + 1]
            fa, fb, fc = values[k, mid - 1, c], values[k, mid, c], values[k, mid + 1, c]
            x_best, f_best = where[k, c].copy(), excess[k, c].copy()
            rows = np.arange(k.size)
            for _ in range(steps):
                # the triple's middle is its best point (or, at an interval end, its best neighbour)
                x_new = np.clip(_parabola_vertex(xa, xb, xc, fa, fb, fc), xa, xc)
                f_new = excess_at(problem, profile, k, x_new)[rows, c]
                evaluations += k.size
                better = f_new > f_best
                x_best, f_best = np.where(better, x_new, x_best), np.where(better, f_new, f_best)
                left = x_new < xb
                up = f_new > fb
                # new triple: (a, new, b) | (new, b, c) on the left; (b, new, c) | (a, b, new) on the right
                xa, fa = (
                    np.where(left, np.where(up, xa, x_new), np.where(up, xb, xa)),
                    np.where(left, np.where(up, fa, f_new), np.where(up, fb, fa)),
                )
                xc, fc = (
                    np.where(left, np.where(up, xb, xc), np.where(up, xc, x_new)),
                    np.where(left, np.where(up, fb, fc), np.where(up, fc, f_new)),
                )
                xb, fb = np.where(up, x_new, xb), np.where(up, f_new, fb)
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
