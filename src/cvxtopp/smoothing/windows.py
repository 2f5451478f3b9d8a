"""The smoothers' options and windows, and the checks of a window: its limit rows, its torque jumps and the time
it loses (see :mod:`.bezier`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInputError
from ..metrics import velocity_excess
from ..problem import Problem
from ..result import profile_duration
from .curves import RationalQuadraticBezier, SideFit, check_weight_rule
from .switches import Switch, SwitchRule

log = logging.getLogger(__name__)

__all__ = [
    "BezierOptions",
    "Window",
    "torque_gain",
    "window_excess",
    "window_violation",
    "jumps_between",
    "window_jump",
    "node_jumps",
    "window_loss",
]


@dataclass(frozen=True)
class BezierOptions:
    """Settings of the Bezier smoothers.

    Attributes
    ----------
    mse_tolerance : float
        RMS residual allowed for a side line, as a fraction of the profile's ṡ range (dimensionless).
    min_points : int
        Fewest points on a side [grid nodes].
    violation_tol : float
        Normalised limit excess a window may add (docs/design.md, Metrics: 1e-6).
    rule : SwitchRule
        Switch detection parameters.
    jump_target : float
        Torque jump [τmax] below which window candidates count as equally smooth and the one losing the least
        time wins (dimensionless).
    jump_accept : float
        When the best curve leaves a torque jump above this [τmax], repair c is tried as well and the smoother
        of the two is kept; nodes still above it after the switches are re-solved in step 6 (dimensionless).
    weight_rule : {"1/K", "K"}
        Weight of p1 in ``"improved-bezier"``: 1/K (default, the curve closer to the profile, as the seed
        describes it) or K (eq. 22 read literally); see the module docstring, step 4.
    window_penalty_max : float
        Largest time one window may add, as a fraction of the profile's duration (dimensionless); a candidate
        (curve or local re-solve) that costs more is not used.
    local_resolve : bool
        Allow repair c (re-solve a window that no Bezier candidate could make admissible by the smooth-SOCP
        on that window) and step 6 (kinks); without it such a window keeps the original profile and step 6
        is skipped.
    """

    mse_tolerance: float = 2e-3
    min_points: int = 4
    violation_tol: float = 1e-6
    rule: SwitchRule = field(default_factory=SwitchRule)
    local_resolve: bool = True
    jump_target: float = 0.05
    jump_accept: float = 0.1
    window_penalty_max: float = 0.005
    weight_rule: str = "1/K"

    def __post_init__(self) -> None:
        check_weight_rule(self.weight_rule)
        if not (math.isfinite(self.mse_tolerance) and self.mse_tolerance > 0):
            raise InvalidInputError("mse_tolerance", self.mse_tolerance, "must be finite and > 0")
        if self.min_points < 2:
            raise InvalidInputError("min_points", self.min_points, "need at least 2 points per side")
        if not (math.isfinite(self.violation_tol) and self.violation_tol >= 0):
            raise InvalidInputError("violation_tol", self.violation_tol, "must be finite and >= 0")


@dataclass(frozen=True)
class Window:
    """One smoothed (or kept) switch, or one span re-solved in step 6 (``switch.kind == "kink"``).

    Attributes
    ----------
    switch : Switch
    nodes : tuple of int
        (i0, i2): grid nodes of p0 and p2 (or the re-solved span's ends); the profile changed strictly between them.
    left, right : SideFit or None
        The side lines (None for a step-6 span, or where a side had fewer than 2 points).
    curve : RationalQuadraticBezier or None
        The curve used; None when the original profile was kept or the window was re-solved.
    repair : str
        ``""`` when the first candidate passed (and for step-6 spans, whose notes say what was done), else what
        was done.
    violation : float
        Worst normalised limit excess on the window after smoothing.
    jump : float
        Largest torque jump on the window after smoothing (nan when kept).
    resolved : ndarray or None
        b on nodes i0…i2 when the window was re-solved locally (repair c, step 6), else None.
    """

    switch: Switch
    nodes: tuple[int, int]
    left: SideFit | None
    right: SideFit | None
    curve: RationalQuadraticBezier | None
    repair: str
    violation: float
    jump: float
    resolved: np.ndarray | None = None


def torque_gain(problem: Problem) -> np.ndarray:
    """max_j |m_j(s_k)|/τmax_j at the grid nodes, shape (N+1,) [s²/path unit²]: torque jump per unit Δa."""
    return (np.abs(problem.nodes.m) / problem.robot.torque_scale).max(axis=1)


def window_excess(problem: Problem, b: np.ndarray, i0: int, i2: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised excess (≥ 0) of the rows at constraint points i0…i2−1, shape (i2−i0,), and of b ≤ b_upper at
    nodes i0…i2, shape (i2−i0+1,)."""
    bw = b[i0 : i2 + 1]
    a = np.diff(bw) / (2.0 * np.diff(problem.s[i0 : i2 + 1]))
    row_excess = problem.rows.violation(a, problem.b_hat(bw), slice(i0, i2)).max(axis=1, initial=0.0)
    return row_excess, velocity_excess(bw, problem.b_upper[i0 : i2 + 1])


def window_violation(problem: Problem, b: np.ndarray, i0: int, i2: int) -> float:
    """Worst normalised excess of the rows at constraint points i0…i2−1 and of b ≤ b_upper at nodes i0…i2."""
    row_excess, cap_excess = window_excess(problem, b, i0, i2)
    return float(max(row_excess.max(initial=0.0), cap_excess.max(initial=0.0)))


def jumps_between(gain: np.ndarray, s: np.ndarray, b: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Torque jump gain_k·|a_k − a_{k−1}| at the nodes k = lo+1…hi−1, shape (hi−lo−1,) [τmax]."""
    a = np.diff(b[lo : hi + 1]) / (2.0 * np.diff(s[lo : hi + 1]))
    return gain[lo + 1 : hi] * np.abs(np.diff(a))


def window_jump(gain: np.ndarray, s: np.ndarray, b: np.ndarray, i0: int, i2: int) -> float:
    """Largest torque jump over the interior nodes k of [i0, i2] (junctions included)."""
    lo, hi = max(i0 - 1, 0), min(i2 + 1, s.shape[0] - 1)
    return float(jumps_between(gain, s, b, lo, hi).max(initial=0.0))


def node_jumps(gain: np.ndarray, s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Torque jump gain_k·|a_k − a_{k−1}| at every grid node, shape (N+1,); 0 at the two path ends."""
    out = np.zeros(s.shape[0])
    out[1:-1] = jumps_between(gain, s, b, 0, s.shape[0] - 1)
    return out


def window_loss(s: np.ndarray, b: np.ndarray, trial: np.ndarray, i0: int, i2: int) -> float:
    """Time ``trial`` loses against ``b`` on nodes i0…i2 [s]."""
    return profile_duration(s[i0 : i2 + 1], trial[i0 : i2 + 1]) - profile_duration(s[i0 : i2 + 1], b[i0 : i2 + 1])
