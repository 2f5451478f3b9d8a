"""Metrics, one definition each (docs/design.md, Metrics), used by tests, the CLI and the benchmark alike.

* ``duration`` T [s] = Σ 2Δ_k/(√b_k + √b_{k+1}).
* ``torque_jump`` = max over interior grid points k and joints j of |τ_j(s_k⁺) − τ_j(s_k⁻)|/τmax_j, with
  left/right using a_{k−1}/a_k at the same b_k, i.e. |m_j(s_k)(a_k − a_{k−1})|/τmax_j. A bang–bang switch
  scores ≈ 2; a smooth profile O(Δ).
* ``torque_rate`` [1/s] = max |Δτ_j|/Δt / τmax_j over consecutive time samples.
* ``grid_violation`` = max normalised excess of any limit row at the constraint points (torque rows:
  (|τ_j| − τmax_j)₊/τmax_j with the formulation's linear model), and of the velocity bound at the grid points.
* ``continuous_violation`` = the largest relative excess of any limit (torque with friction, joint velocity,
  joint acceleration) anywhere on the path, τ re-evaluated by RNEA from (q, q̇, q̈)(s) on every whole interval
  (:func:`cvxtopp.feasibility.dense_check`: 16 points per interval, local maxima, the path's breakpoints),
  independent of any linear model. O(Δ) for collocation and midpoint, O(Δ²) for interpolation, ≤ 1e-6 for a
  certified result.
* ``gap`` = T / T_socp − 1 against the SOCP on the same grid.
* ``ee_speed_ratios`` = for each end-effector speed limit of ``Problem.constraints``, max over the path of
  ‖v_ee‖/v_max by the same dense check (1 where the limit binds).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from .feasibility import dense_check

if TYPE_CHECKING:
    from .problem import Problem
    from .result import Profile, Result
    from .samples import Samples

__all__ = [
    "Metrics",
    "ee_speed_ratios",
    "torque_jump",
    "torque_rate",
    "grid_violation",
    "velocity_excess",
    "continuous_violation",
    "result_continuous_violation",
    "gap",
    "evaluate",
    "evaluate_samples",
]


def torque_jump(problem: Problem, profile: Profile) -> float:
    """max_k,j |m_j(s_k)(a_k − a_{k−1})| / τmax_j over interior grid points (dimensionless)."""
    if profile.a.shape[0] < 2:
        return 0.0
    m = problem.nodes.m[1:-1]
    jump = np.abs(m * np.diff(profile.a)[:, None]) / problem.robot.torque_scale
    return float(jump.max(initial=0.0))


def torque_rate(problem: Problem, samples: Samples) -> float:
    """max |Δτ_j|/Δt / τmax_j over consecutive samples [1/s]."""
    dt = np.diff(samples.t)
    keep = dt > 1e-12
    if not keep.any():
        return 0.0
    rate = np.abs(np.diff(samples.tau, axis=0))[keep] / dt[keep, None] / problem.robot.torque_scale
    return float(rate.max(initial=0.0))


def velocity_excess(b: np.ndarray, b_upper: np.ndarray) -> np.ndarray:
    """Normalised excess (√(b/b_upper) − 1)₊ at every grid point, 0 where the cap is infinite; shape of ``b``."""
    out = np.zeros(np.shape(b))
    finite = np.isfinite(b_upper) & (b_upper > 0)
    out[finite] = np.maximum(np.sqrt(b[finite] / b_upper[finite]) - 1.0, 0.0)
    return out


def grid_violation(problem: Problem, profile: Profile) -> float:
    """Max normalised limit excess at the constraint points (rows) and grid points (velocity)."""
    rows = problem.rows.violation(profile.a, problem.b_hat(profile.b))
    return max(float(rows.max(initial=0.0)), float(velocity_excess(profile.b, problem.b_upper).max(initial=0.0)))


def worst_grid_violation(problem: Problem, profile: Profile) -> tuple[float, str, int, float]:
    """(excess, limit kind, joint (0-based, −1 unknown), s) of the largest :func:`grid_violation` excess."""
    rows = problem.rows.violation(profile.a, problem.b_hat(profile.b))
    vel = velocity_excess(profile.b, problem.b_upper)
    if vel.size and (not rows.size or vel.max() > rows.max()):
        k = int(np.argmax(vel))
        dq = np.abs(problem.nodes.dq[k])
        with np.errstate(divide="ignore", invalid="ignore"):
            joint = int(np.argmin(np.where(dq > 0, problem.robot.velocity_limits / dq, np.inf)))
        return float(vel[k]), "velocity", joint, float(problem.s[k])
    if not rows.size:
        return 0.0, "", -1, float("nan")
    k, i = (int(v) for v in np.unravel_index(int(np.argmax(rows)), rows.shape))
    kind, joint = problem.rows.kind[i], int(problem.rows.joint[i])
    return float(rows[k, i]), kind if kind != "interior" else "", joint, float(problem.points.s[k])


def continuous_violation(problem: Problem, profile: Profile) -> float:
    """Max relative limit excess anywhere between (and at) the grid points, by the dense RNEA check."""
    return dense_check(problem, profile).worst


def result_continuous_violation(result: Result) -> float:
    """:func:`continuous_violation` of ``result``: the excess its own dense check recorded (the same check of
    the same profile), or the check now when it has none (``feasibility == "unchecked"``, e.g. a peer's)."""
    if result.feasibility != "unchecked":
        return float(result.continuous_excess)
    return continuous_violation(result.problem, result.profile)


def ee_speed_ratios(problem: Problem, profile: Profile) -> tuple[float, ...]:
    """max over the path of ‖v_ee‖/v_max for each :class:`~cvxtopp.constraints.CartesianSpeed` of
    ``problem.constraints``, in their order, by the dense check (1 where the limit binds, dimensionless)."""
    from .constraints import CartesianSpeed

    check = dense_check(problem, profile)
    columns = [i for i, (kind, _) in enumerate(check.channels) if kind == CartesianSpeed.kind]
    return tuple(1.0 + float(check.excess[:, c].max()) for c in columns)


def gap(duration: float, socp_duration: float) -> float:
    """T / T_socp − 1."""
    return float(duration / socp_duration - 1.0)


@dataclass(frozen=True)
class Metrics:
    """All metrics of one result (see module docstring for the definitions)."""

    duration: float
    torque_jump: float
    torque_rate: float
    grid_violation: float
    continuous_violation: float

    def as_dict(self) -> dict[str, float]:
        """Plain dict of the metric values."""
        return asdict(self)


def evaluate(result: Result, dt: float = 1e-3) -> Metrics:
    """Compute every metric for ``result``; the trajectory is sampled every ``dt`` seconds."""
    return evaluate_samples(result, result.trajectory().sample(dt))


def evaluate_samples(result: Result, samples: Samples) -> Metrics:
    """Every metric for ``result``, torque_rate from its trajectory's ``samples`` (taken at any period)."""
    if result.trajectory().continuous_acceleration:
        # jerk-scp's law: s̈ continuous, so no step of τ at the grid points; its profile is only a stand-in for
        # the law, and the law's own dense check (which covers the grid points) bounds the violation
        jump, at_grid = 0.0, max(float(result.continuous_excess), 0.0)
    else:
        jump, at_grid = torque_jump(result.problem, result.profile), grid_violation(result.problem, result.profile)
    return Metrics(
        duration=result.duration,
        torque_jump=jump,
        torque_rate=torque_rate(result.problem, samples),
        grid_violation=at_grid,
        continuous_violation=result_continuous_violation(result),
    )
