"""The seed's Bezier smoothers, ``"bezier"`` and ``"improved-bezier"`` (seed §3.3, eq. 21–23).

Around each switch of s̈ (:mod:`cvxtopp.smoothing.switches`) the profile is replaced, in the (s, ṡ) phase
plane, by a quadratic Bezier curve p0 → p1 → p2:

1. **Side lines.** On each side of the switch a least-squares line ṡ ≈ k·s + c is fitted to the grid points
   nearest the switch (the switch node itself included). The number of points follows the MSE criterion of
   eq. 23, with this rule: *grow the side one point at a time, away from the switch, while the root mean
   square residual of the fitted line stays ≤ ``mse_tolerance`` · (max ṡ − min ṡ)*, starting from
   ``min_points`` and never crossing half the gap to the neighbouring switch or the path end. Because the
   threshold is relative to the profile's own ṡ range and the line fits a piece of the curve, the window
   has the same extent in s for any grid size N.
2. **Shift.** Each line is moved down by its most negative residual, so it passes through its lowest point
   and lies under every fitted point of the profile.
3. **Control points.** p1 is the intersection of the two lines. When they do not cross strictly inside the
   fitted span (near-parallel sides, as at a short spike or notch), p1 is put at the switch abscissa on the
   lower of the two lines. p0 and p2 are profile points (the window ends), chosen on the fitted sides:
   every pair from up to ``END_CANDIDATES`` nodes per side is resampled and checked (step 5 and the safety
   check), and the admissible pair with the smallest largest torque jump on the window — the two junctions
   included — wins; jumps ≤ ``jump_target`` count as equal and then the pair losing the least time wins.
   On a convex side this finds the point where a line through p1 touches the profile (s̈ continuous at the
   junction); on a concave side no line from a point under the profile can touch it, and the junction keeps
   a jump of order curvature × side length, which the choice minimises.
4. **Curve.** ``"bezier"`` is the plain quadratic curve (eq. 21, n = 2). ``"improved-bezier"`` is the
   rational quadratic curve with the seed's factor K = max(|k1|, |k2|)/√(k1² + k2²) ∈ [1/√2, 1] (eq. 22) in
   the basis function of p1 and weight 1 on p0, p2. *Where K goes is a reading of the text*: the seed says
   the factor makes the curve "closer to the original velocity trajectory" (§3.3, Fig. 5; Fig. 9) and faster
   than the plain curve (Fig. 13, 1.4975 s against 1.5048 s). With p1 under a peak of the profile, a rational
   quadratic moves towards p1 — towards the profile, and up in ṡ at every s — exactly when p1's weight w
   exceeds 1; w = K ≤ 1 would move it towards the chord p0–p2, lower and slower than the plain curve on the
   same window. So by default K divides the basis function of p1, w = 1/K ∈ [1, √2] (``weight_rule="1/K"``),
   the simplest placement with every property the seed states; ``weight_rule="K"`` is the literal w = K,
   kept for comparison. K = 1 (one side flat) gives the plain curve either way. x(t) is monotone when
   p0.x < p1.x < p2.x.
5. **Resampling.** For each grid node s_k strictly inside the window, x(t) = s_k is solved for t (one root
   of a quadratic in [0, 1]); ṡ_k = y(t), b_k = ṡ_k², and a follows from b_{k+1} = b_k + 2 a_k Δ_k.

**Safety (repair rule).** For every candidate window the limit rows at its constraint points and the velocity
cap at its grid points are evaluated (:class:`~cvxtopp.problem.ConstraintRows`, ``problem.b_upper``). A
candidate is admissible when its worst normalised violation is ≤ max(``violation_tol``, the input profile's
own worst violation on that window) and it costs at most ``window_penalty_max`` of the profile's duration.
When no candidate is admissible, these repairs are tried in order until one is:

a. p1 lowered by 0.5, 1 and 2 times its depth below the profile (the ends are chosen again);
b. the window shrunk (each side's point count halved, lines refitted) with a. again, while each side keeps
   ≥ ``min_points`` points;
c. (``local_resolve``; also tried when the best curve still leaves a torque jump above
   ``jump_accept``, and then kept only if smoother) the window re-solved by the smooth-SOCP with torque-jump bound
   δ = 0.9, 2, 5 × ``jump_accept`` (0.09, 0.2, 0.5) on the window (viscous friction: convex–concave
   iterations), with b and the
   neighbouring s̈ fixed at both ends, for the window grown
   ×1, ×2, ×4 about its centre and last from the previous window's start to the path end (a window never
   starts inside an earlier one; it takes that one in). This is needed at notches (min-to-max switches):
   there the profile touches the maximum velocity curve between a decelerating arc that is the boundary of
   the controllable set and the fastest arc leaving the notch, so no curve under the profile is admissible.
   Switches inside a re-solved window are not smoothed again;
d. the input profile on that window (the switch is left as it was).

**Kinks (step 6).** After the switches, a node whose torque jump still exceeds ``jump_accept`` — in practice a
kink of s̈ where the binding joint changes on an acceleration arc, continuous in the limit but O(Δ)·Lip(s̈)
on the grid (0.147 at s≈0.088 on the seed's circle at N = 1000) — is re-solved locally like repair c, over the
span from just before it to the next smoothed window (see :func:`_smooth_kinks`). The Bezier curves stay
where they are unless that span takes them in. Without ``local_resolve`` this step is skipped.

Every repair is recorded in the Result's ``notes``. The smoothed profile is checked once more as a whole;
a violation there raises :class:`~cvxtopp.errors.InfeasibleError` — a violating profile is never returned.

References: the seed paper, "Smooth and Time-optimal Improved-Bezier Trajectory Planning Based on Dynamics
for Industrial Robots" (§3.3, eq. 21–23); G. Farin, *Curves and Surfaces for CAGD*, ch. on rational
quadratic conics (weights, end tangents).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInputError
from ..metrics import velocity_excess
from ..problem import InteriorPoints, Problem
from ..result import Profile, profile_duration
from .switches import Switch, SwitchRule, detect_switches

log = logging.getLogger(__name__)

__all__ = [
    "BezierOptions",
    "RationalQuadraticBezier",
    "SideFit",
    "Window",
    "slope_weight",
    "p1_weight",
    "fit_side",
    "smooth_profile",
]

#: Multiples of p1's depth below the profile by which a violating window's p1 is lowered (repair a).
LOWER_STEPS = (0.5, 1.0, 2.0)
#: Placements of the seed's factor K in the weight of p1 (:class:`BezierOptions` ``weight_rule``).
WEIGHT_RULES = ("1/K", "K")
#: Candidate window ends tried per side, spread evenly over the fitted side.
END_CANDIDATES = 16


def slope_weight(k1: float, k2: float) -> float:
    """The seed's factor K = max(|k1|, |k2|)/√(k1² + k2²) (eq. 22), in [1/√2, 1].

    Parameters
    ----------
    k1, k2 : float
        Slopes dṡ/ds of the left and right side lines [1/s].
    """
    norm = math.hypot(k1, k2)
    if norm == 0.0:
        return 1.0
    return max(abs(k1), abs(k2)) / norm


def _check_weight_rule(rule: str) -> None:
    if rule not in WEIGHT_RULES:
        raise InvalidInputError("weight_rule", rule, f"valid: {', '.join(WEIGHT_RULES)}")


def p1_weight(k1: float, k2: float, rule: str = "1/K") -> float:
    """The weight of p1 in ``"improved-bezier"`` (module docstring, step 4).

    Parameters
    ----------
    k1, k2 : float
        Slopes dṡ/ds of the left and right side lines [1/s].
    rule : {"1/K", "K"}
        ``"1/K"``: weight 1/K ∈ [1, √2] (default); ``"K"``: eq. 22 read literally, weight K ∈ [1/√2, 1].

    Returns
    -------
    float
        The weight (dimensionless).
    """
    _check_weight_rule(rule)
    k = slope_weight(k1, k2)
    return 1.0 / k if rule == "1/K" else k


@dataclass(frozen=True)
class RationalQuadraticBezier:
    """B(t) = [(1−t)² p0 + 2w t(1−t) p1 + t² p2] / [(1−t)² + 2w t(1−t) + t²], t ∈ [0, 1].

    Points are (s, ṡ) pairs [path units, path units/s]; w = 1 is the plain quadratic Bezier (eq. 21).
    B(0) = p0, B(1) = p2, B′(0) = 2w(p1 − p0), B′(1) = 2w(p2 − p1).
    """

    p0: tuple[float, float]
    p1: tuple[float, float]
    p2: tuple[float, float]
    weight: float = 1.0

    def __post_init__(self) -> None:
        pts = np.array([self.p0, self.p1, self.p2], dtype=float)
        if pts.shape != (3, 2) or not np.isfinite(pts).all():
            raise InvalidInputError("control points", pts.tolist(), "need three finite (x, y) points")
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise InvalidInputError("weight", self.weight, "must be finite and > 0")
        object.__setattr__(self, "p0", (float(pts[0, 0]), float(pts[0, 1])))
        object.__setattr__(self, "p1", (float(pts[1, 0]), float(pts[1, 1])))
        object.__setattr__(self, "p2", (float(pts[2, 0]), float(pts[2, 1])))

    @property
    def control(self) -> np.ndarray:
        """Control points, shape (3, 2)."""
        return np.array([self.p0, self.p1, self.p2])

    @property
    def x_monotone(self) -> bool:
        """True when p0.x < p1.x < p2.x, which makes x(t) strictly increasing."""
        return self.p0[0] < self.p1[0] < self.p2[0]

    def _parts(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        w = self.weight
        u = 1.0 - t
        basis = np.stack([u * u, 2.0 * w * t * u, t * t], axis=-1)  # (..., 3)
        dbasis = np.stack([-2.0 * u, 2.0 * w * (1.0 - 2.0 * t), 2.0 * t], axis=-1)
        return basis, dbasis, basis.sum(axis=-1), dbasis.sum(axis=-1)

    def point(self, t: np.ndarray | float) -> np.ndarray:
        """B(t), shape (..., 2) for t of shape (...)."""
        t = np.asarray(t, dtype=float)
        basis, _, den, _ = self._parts(t)
        return (basis @ self.control) / den[..., None]

    def derivative(self, t: np.ndarray | float) -> np.ndarray:
        """dB/dt, shape (..., 2): (N′D − N D′)/D² with N, D the numerator and denominator."""
        t = np.asarray(t, dtype=float)
        basis, dbasis, den, dden = self._parts(t)
        num = basis @ self.control
        dnum = dbasis @ self.control
        return (dnum * den[..., None] - num * dden[..., None]) / (den**2)[..., None]

    def parameter_at(self, x: np.ndarray | float) -> np.ndarray:
        """The t ∈ [0, 1] with x(t) = x, for p0.x ≤ x ≤ p2.x; shape of ``x``.

        x(t) = x ⇔ (1−t)²A0 + 2t(1−t)A1 + t²A2 = 0 with A0 = x0 − x ≤ 0, A1 = w(x1 − x), A2 = x2 − x ≥ 0, a
        quadratic with exactly one root in [0, 1] (it changes sign there).
        """
        if not self.x_monotone:
            raise InvalidInputError("control points", self.control.tolist(), "need p0.x < p1.x < p2.x")
        x = np.asarray(x, dtype=float)
        x0, x1, x2 = self.p0[0], self.p1[0], self.p2[0]
        a0 = x0 - x
        a1 = self.weight * (x1 - x)
        a2 = x2 - x
        qa = a0 - 2.0 * a1 + a2
        qb = 2.0 * (a1 - a0)
        qc = a0
        disc = np.sqrt(np.maximum(qb * qb - 4.0 * qa * qc, 0.0))
        # stable roots: q = −(b + sign(b)·√disc)/2, roots q/a and c/q
        sgn = np.where(qb >= 0.0, 1.0, -1.0)
        q = -0.5 * (qb + sgn * disc)
        with np.errstate(divide="ignore", invalid="ignore"):
            r1 = np.where(np.abs(qa) > 1e-300, q / qa, np.inf)
            r2 = np.where(np.abs(q) > 1e-300, qc / q, np.inf)
        ok1 = (r1 >= -1e-12) & (r1 <= 1.0 + 1e-12)
        t = np.where(ok1, r1, r2)
        # x = x0 or x = x2 exactly: the roots are 0 / 1
        t = np.where(a0 == 0.0, 0.0, np.where(a2 == 0.0, 1.0, t))
        return np.clip(t, 0.0, 1.0)

    def y_at(self, x: np.ndarray | float) -> np.ndarray:
        """y on the curve at abscissa x (p0.x ≤ x ≤ p2.x), shape of ``x``."""
        return self.point(self.parameter_at(x))[..., 1]


@dataclass(frozen=True)
class SideFit:
    """The least-squares line on one side of a switch, after the downward shift.

    Attributes
    ----------
    nodes : tuple of int
        (first, last) grid nodes fitted, first ≤ last.
    points : int
        Number of points fitted.
    slope : float
        k [1/s] (dṡ/ds).
    intercept : float
        c after the shift: the line is ṡ = k·s + c [path units/s].
    rmse : float
        Root mean square residual of the unshifted fit [path units/s].
    shift : float
        How far the line was moved down (≥ 0) [path units/s].
    """

    nodes: tuple[int, int]
    points: int
    slope: float
    intercept: float
    rmse: float
    shift: float

    def at(self, x: float) -> float:
        """ṡ on the (shifted) line at s = x."""
        return self.slope * x + self.intercept


def _line_fits(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares lines through the first n points for every n = 1…len(x).

    Returns (slope, intercept, rmse), each of shape (len(x),); entries for n < 2 are nan. x and y are
    centred on their first point for accuracy.
    """
    x0, y0 = x[0], y[0]
    xc, yc = x - x0, y - y0
    n = np.arange(1, x.shape[0] + 1, dtype=float)
    sx, sy = np.cumsum(xc), np.cumsum(yc)
    sxx, sxy, syy = np.cumsum(xc * xc), np.cumsum(xc * yc), np.cumsum(yc * yc)
    den = n * sxx - sx * sx
    with np.errstate(divide="ignore", invalid="ignore"):
        k = (n * sxy - sx * sy) / den
        c = (sy - k * sx) / n
        sse = syy - c * sy - k * sxy
        rmse = np.sqrt(np.maximum(sse, 0.0) / n)
    k[:1] = np.nan
    return k, c + y0 - k * x0, rmse


def fit_side(
    s: np.ndarray, sd: np.ndarray, start: int, step: int, limit: int, *, tolerance: float, min_points: int
) -> SideFit | None:
    """Fit one side of a switch by the MSE rule (module docstring, step 1) and shift the line down.

    Parameters
    ----------
    s, sd : ndarray, shape (N+1,)
        Grid and ṡ of the profile.
    start : int
        The switch node the side starts from (included).
    step : {-1, +1}
        Direction away from the switch.
    limit : int
        The farthest node the side may reach (included).
    tolerance : float
        Largest admissible RMS residual [path units/s].
    min_points : int
        Points used even when their RMS residual exceeds ``tolerance``.

    Returns
    -------
    SideFit or None
        None when fewer than 2 points are available.
    """
    idx = np.arange(start, limit + step, step)
    if idx.size < 2:
        return None
    x, y = s[idx], sd[idx]
    k, c, rmse = _line_fits(x, y)
    n_min = min(max(min_points, 2), idx.size)
    over = np.flatnonzero(rmse[n_min - 1 :] > tolerance)
    n = n_min + (int(over[0]) - 1 if over.size else idx.size - n_min)
    n = max(n, n_min)
    sel = slice(0, n)
    slope, intercept = float(k[n - 1]), float(c[n - 1])
    resid = y[sel] - (slope * x[sel] + intercept)
    shift = float(max(-resid.min(), 0.0))
    lo, hi = sorted((int(idx[0]), int(idx[n - 1])))
    return SideFit(
        nodes=(lo, hi),
        points=n,
        slope=slope,
        intercept=intercept - shift,
        rmse=float(rmse[n - 1]),
        shift=shift,
    )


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
        Normalised limit excess a window may add (DESIGN §2: 1e-6).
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
        _check_weight_rule(self.weight_rule)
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


def _torque_gain(problem: Problem) -> np.ndarray:
    """max_j |m_j(s_k)|/τmax_j at the grid nodes, shape (N+1,) [s²/path unit²]: torque jump per unit Δa."""
    return (np.abs(problem.nodes.m) / problem.robot.torque_scale).max(axis=1)


def _excess(problem: Problem, b: np.ndarray, i0: int, i2: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised excess (≥ 0) of the rows at constraint points i0…i2−1, shape (i2−i0,), and of b ≤ b_upper at
    nodes i0…i2, shape (i2−i0+1,)."""
    bw = b[i0 : i2 + 1]
    a = np.diff(bw) / (2.0 * np.diff(problem.s[i0 : i2 + 1]))
    row_excess = problem.rows.violation(a, problem.b_hat(bw), slice(i0, i2)).max(axis=1, initial=0.0)
    return row_excess, velocity_excess(bw, problem.b_upper[i0 : i2 + 1])


def _window_violation(problem: Problem, b: np.ndarray, i0: int, i2: int) -> float:
    """Worst normalised excess of the rows at constraint points i0…i2−1 and of b ≤ b_upper at nodes i0…i2."""
    row_excess, cap_excess = _excess(problem, b, i0, i2)
    return float(max(row_excess.max(initial=0.0), cap_excess.max(initial=0.0)))


def _jumps_between(gain: np.ndarray, s: np.ndarray, b: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Torque jump gain_k·|a_k − a_{k−1}| at the nodes k = lo+1…hi−1, shape (hi−lo−1,) [τmax]."""
    a = np.diff(b[lo : hi + 1]) / (2.0 * np.diff(s[lo : hi + 1]))
    return gain[lo + 1 : hi] * np.abs(np.diff(a))


def _window_jump(gain: np.ndarray, s: np.ndarray, b: np.ndarray, i0: int, i2: int) -> float:
    """Largest torque jump over the interior nodes k of [i0, i2] (junctions included)."""
    lo, hi = max(i0 - 1, 0), min(i2 + 1, s.shape[0] - 1)
    return float(_jumps_between(gain, s, b, lo, hi).max(initial=0.0))


def _intersection(sw: Switch, left: SideFit, right: SideFit, s: np.ndarray) -> tuple[tuple[float, float], bool]:
    """p1 and whether it is the lines' true intersection (strictly inside the fitted span)."""
    x_lo, x_hi = float(s[left.nodes[0]]), float(s[right.nodes[1]])
    margin = 1e-9 * max(1.0, x_hi - x_lo)
    dk = left.slope - right.slope
    if dk != 0.0:
        x1 = (right.intercept - left.intercept) / dk
        if x_lo + margin < x1 < x_hi - margin:
            return (x1, left.at(x1)), True
    x1 = min(max(sw.s, x_lo + margin), x_hi - margin)
    return (x1, min(left.at(x1), right.at(x1))), False


def _spread(nodes: np.ndarray, count: int) -> np.ndarray:
    """At most ``count`` nodes spread evenly over ``nodes`` (both ends kept)."""
    if nodes.size <= count:
        return nodes
    return np.unique(nodes[np.round(np.linspace(0, nodes.size - 1, count)).astype(int)])


def _apply(s: np.ndarray, b: np.ndarray, curve: RationalQuadraticBezier, i0: int, i2: int) -> np.ndarray:
    """b with the curve resampled at the grid nodes strictly between i0 and i2."""
    out = b.copy()
    inner = np.arange(i0 + 1, i2)
    if inner.size:
        y = curve.y_at(s[inner])
        out[inner] = np.maximum(y, 0.0) ** 2
    return out


@dataclass(frozen=True)
class _Candidate:
    i0: int
    i2: int
    curve: RationalQuadraticBezier
    violation: float
    jump: float
    resolved: np.ndarray | None = None


def _best_window(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    p1: tuple[float, float],
    weight: float,
    left: SideFit,
    right: SideFit,
    opts: BezierOptions,
) -> _Candidate | None:
    """The admissible window (i0, i2) on the fitted sides with the smallest largest torque jump.

    Candidates: up to ``END_CANDIDATES`` nodes per side, spread over the fitted side (left: s_i < p1.x,
    right: s_i > p1.x). Among the admissible ones, the smallest largest torque jump wins, except that every
    jump ≤ ``opts.jump_target`` counts as equal; ties go to the smallest time lost on the window. Candidates
    that lose more than ``opts.window_penalty_max`` of the profile's duration are not admissible.
    """
    s = problem.s
    sd = np.sqrt(b)
    x1 = p1[0]
    li = np.arange(left.nodes[0], left.nodes[1] + 1)
    li = li[s[li] < x1]
    ri = np.arange(right.nodes[0], right.nodes[1] + 1)
    ri = ri[s[ri] > x1]
    budget = opts.window_penalty_max * profile_duration(s, b)
    rows_before, caps_before = _excess(problem, b, 0, s.shape[0] - 1)  # the input's own excess, once
    best: _Candidate | None = None
    best_key: tuple[float, float] | None = None
    for i0 in _spread(li, END_CANDIDATES):
        for i2 in _spread(ri, END_CANDIDATES):
            i0_, i2_ = int(i0), int(i2)
            curve = RationalQuadraticBezier((s[i0_], sd[i0_]), p1, (s[i2_], sd[i2_]), weight)
            trial = _apply(s, b, curve, i0_, i2_)
            allowed = max(
                opts.violation_tol, rows_before[i0_:i2_].max(initial=0.0), caps_before[i0_ : i2_ + 1].max(initial=0.0)
            )
            viol = _window_violation(problem, trial, i0_, i2_)
            if viol > allowed:
                continue
            jump = _window_jump(gain, s, trial, i0_, i2_)
            loss = _window_loss(s, b, trial, i0_, i2_)
            if loss > budget:
                continue
            key = (max(round(jump, 3), opts.jump_target), loss)
            if best_key is None or key < best_key:
                best, best_key = _Candidate(i0_, i2_, curve, viol, jump), key
    return best


def smooth_profile(
    problem: Problem, profile: Profile, *, improved: bool, options: BezierOptions | None = None
) -> tuple[Profile, tuple[Window, ...], tuple[str, ...]]:
    """Smooth every switch of ``profile`` (module docstring) and return (profile, windows, notes).

    Parameters
    ----------
    problem : Problem
        The problem the profile solves (its rows are the safety check).
    profile : Profile
    improved : bool
        True: the weight of eq. 22's factor K on p1 (``"improved-bezier"``, ``options.weight_rule``); False:
        weight 1 (``"bezier"``).
    options : BezierOptions, optional

    Returns
    -------
    profile : Profile
        The smoothed profile (the input itself when no switch was found).
    windows : tuple of Window
        In order of s: one per switch that is not inside a later re-solved window, plus the spans re-solved in
        step 6.
    notes : tuple of str
        What was done where it was not the plain construction (repairs, kept windows, no switch).
    """
    opts = options or BezierOptions()
    s = profile.s
    b = profile.b.copy()
    name = "improved-bezier" if improved else "bezier"
    gain = _torque_gain(problem)
    switches = detect_switches(profile, opts.rule, gain=gain)
    if not switches:
        left = float(_node_jumps(gain, s, b).max(initial=0.0))
        return profile, (), (f"{name}: no switch of s̈ found; profile unchanged (largest torque jump {left:.3g} τmax)",)
    tolerance = opts.mse_tolerance * max(float(np.ptp(np.sqrt(b))), 1e-300)
    notes: list[str] = []
    windows: list[Window] = []
    N = s.shape[0] - 1
    for j, sw in enumerate(switches):
        lo_lim = 0 if j == 0 else (switches[j - 1].last + sw.first + 1) // 2
        hi_lim = N if j == len(switches) - 1 else (sw.last + switches[j + 1].first) // 2
        inside = [w for w in windows if w.resolved is not None and w.nodes[0] < sw.first and sw.last < w.nodes[1]]
        if inside:
            notes.append(
                f"{name}: switch at s={sw.s:.4g} ({sw.kind}): inside the re-solved window of s={inside[0].switch.s:.4g}"
            )
            continue
        sd = np.sqrt(b)
        left = fit_side(s, sd, sw.first, -1, lo_lim, tolerance=tolerance, min_points=opts.min_points)
        right = fit_side(s, sd, sw.last, +1, hi_lim, tolerance=tolerance, min_points=opts.min_points)
        where = f"switch at s={sw.s:.4g} ({sw.kind})"
        if left is None or right is None:
            notes.append(f"{name}: {where}: fewer than 2 points on one side; original kept there")
            windows.append(Window(sw, (sw.first, sw.last), left, right, None, "kept: no side points", 0.0, np.nan))
            continue
        window = _smooth_one(problem, gain, b, sw, left, right, improved, opts, windows)
        if window.resolved is not None:  # earlier windows it took in are gone (counted as inside it)
            windows = [w for w in windows if not (window.nodes[0] <= w.nodes[0] and w.nodes[1] <= window.nodes[1])]
        windows.append(window)
        if window.curve is not None:
            b = _apply(s, b, window.curve, *window.nodes)
        elif window.resolved is not None:
            b[window.nodes[0] : window.nodes[1] + 1] = window.resolved
        if window.repair:
            notes.append(f"{name}: {where}: {window.repair}")
            log.info(notes[-1])
    if opts.local_resolve:
        b, windows, kink_notes = _smooth_kinks(problem, gain, b, windows, opts, name)
        notes += kink_notes
    own = [w for w in windows if w.switch.kind != "kink"]
    counts = {
        "smoothed by the curve": sum(1 for w in own if w.curve is not None),
        "re-solved locally": sum(1 for w in own if w.resolved is not None),
        "inside a re-solved window": len(switches) - len(own),
        "kept as they were": sum(1 for w in own if w.curve is None and w.resolved is None),
    }
    summary = f"{name}: {len(switches)} switch(es) found: " + ", ".join(f"{v} {k}" for k, v in counts.items() if v)
    if len(windows) > len(own):
        summary += f"; {len(windows) - len(own)} span(s) re-solved for jumps left after the switches (step 6)"
    return Profile.from_b(s, b), tuple(windows), (summary, *notes)


def _smooth_one(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    sw: Switch,
    left: SideFit,
    right: SideFit,
    improved: bool,
    opts: BezierOptions,
    previous: Sequence[Window] = (),
) -> Window:
    """Try the candidates of the repair rule in order (curve, repairs a–b, then c when needed)."""
    curve = _bezier_window(problem, gain, b, sw, left, right, improved, opts)
    if curve is not None and (curve.jump <= opts.jump_accept or not opts.local_resolve):
        return curve
    rough = curve is not None
    local = _resolved_window(problem, gain, b, sw, left, right, opts, previous, rough) if opts.local_resolve else None
    if local is not None and (curve is None or local.jump < curve.jump):
        return local
    if curve is not None:
        return curve
    base = _window_violation(problem, b, left.nodes[0], right.nodes[1])
    return Window(
        sw,
        (sw.first, sw.last),
        left,
        right,
        None,
        f"every candidate window violated the limits or cost more than {opts.window_penalty_max:g} of the "
        f"duration (worst violation before smoothing {base:.2g}); original kept there",
        0.0,
        np.nan,
    )


def _bezier_window(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    sw: Switch,
    left: SideFit,
    right: SideFit,
    improved: bool,
    opts: BezierOptions,
) -> Window | None:
    """The curve on the MSE window, with repairs a (lower p1) and b (shrink); None when nothing is admissible."""
    s = problem.s
    sd = np.sqrt(b)
    shrunk = False
    while True:
        p1, crossed = _intersection(sw, left, right, s)
        depth = max(float(np.interp(p1[0], s, sd)) - p1[1], 0.0)
        weight = p1_weight(left.slope, right.slope, opts.weight_rule) if improved else 1.0
        for frac in (0.0, *LOWER_STEPS):
            q1 = (p1[0], p1[1] - frac * depth)
            found = _best_window(problem, gain, b, q1, weight, left, right, opts)
            if found is None:
                continue
            parts = []
            if not crossed:
                parts.append("side lines do not cross inside the window; p1 on the lower line at the switch")
            if shrunk:
                parts.append(f"window shrunk to {left.points}+{right.points} side points")
            if frac:
                parts.append(f"p1 lowered by {frac:g}x its depth below the profile")
            return Window(
                sw, (found.i0, found.i2), left, right, found.curve, "; ".join(parts), found.violation, found.jump
            )
        n_left, n_right = left.points // 2, right.points // 2
        if min(n_left, n_right) < opts.min_points:
            return None
        shrunk = True
        left = _refit(s, sd, n_left, sw.first, -1)
        right = _refit(s, sd, n_right, sw.last, +1)


def _resolved_window(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    sw: Switch,
    left: SideFit,
    right: SideFit,
    opts: BezierOptions,
    previous: Sequence[Window],
    rough: bool,
) -> Window | None:
    """Repair c: the window re-solved by the smooth-SOCP (first admissible span and δ); None if none is.

    ``rough``: a curve was admissible but left a jump above ``jump_accept``; then only the window grown ×1, ×2,
    ×4 is tried (not the last-resort span to the path end).
    """
    s = problem.s
    N = s.shape[0] - 1
    full = (left.nodes[0], right.nodes[1])
    centre, half = 0.5 * (full[0] + full[1]), 0.5 * (full[1] - full[0])
    spans = [
        (int(max(0, np.floor(centre - g * half))), int(min(N, np.ceil(centre + g * half))), f"window x{g:g}")
        for g in LOCAL_GROWTH
    ]
    if not rough:
        # last resort: from the previous window's start (or the path start) to the path end. A notch
        # (min-to-max switch) of a time-optimal profile sits on the maximum velocity curve between a decelerating
        # arc that ends there (the boundary of the controllable set) and the fastest arc that starts there; both
        # are forced, so a jump-free profile must leave the original before the previous peak and may rejoin it
        # only after the next one — in practice the rest of the path.
        spans.append((previous[-1].nodes[0] if previous else 0, N, "from the previous window to the path end"))
    budget = opts.window_penalty_max * profile_duration(s, b)
    why = "the best curve left a torque jump above the acceptance bar" if rough else "no Bezier window met the limits"
    for i0, i2, how in spans:
        absorbed = [w for w in previous if w.nodes[1] > i0]
        if absorbed:  # never start inside an earlier window: take it in whole
            i0 = min(i0, *(w.nodes[0] for w in absorbed))
        found = _local_trial(problem, gain, b, i0, i2, opts, budget)
        if found is None:
            continue
        delta, trial, viol = found
        return Window(
            sw,
            (i0, i2),
            left,
            right,
            None,
            f"{why}; nodes {i0}-{i2} ({how}"
            + (f", taking in the window at s={absorbed[0].switch.s:.4g}" if absorbed else "")
            + f") re-solved locally by smooth-SOCP with δ={delta:g}",
            viol,
            _window_jump(gain, s, trial, i0, i2),
            trial[i0 : i2 + 1].copy(),
        )
    return None


def _node_jumps(gain: np.ndarray, s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Torque jump gain_k·|a_k − a_{k−1}| at every grid node, shape (N+1,); 0 at the two path ends."""
    out = np.zeros(s.shape[0])
    out[1:-1] = _jumps_between(gain, s, b, 0, s.shape[0] - 1)
    return out


def _smooth_kinks(
    problem: Problem, gain: np.ndarray, b: np.ndarray, windows: Sequence[Window], opts: BezierOptions, name: str
) -> tuple[np.ndarray, list[Window], list[str]]:
    """Step 6: re-solve what is left above ``jump_accept`` after the switches; returns (b, windows, notes).

    A kink of s̈ (the binding joint changes, s̈ continuous but ds̈/ds not) is no switch (see
    :mod:`.switches`), but on a coarse grid its torque jump gain·Lip(s̈)·Δ can exceed the bar. It sits on a
    maximum- or minimum-acceleration arc, which a curve from below cannot rejoin, so no Bezier window applies;
    the only admissible change runs from just before the kink to where the profile next leaves that arc — the
    next smoothed window after it, else the path end. That span (taking in every window it overlaps) is
    re-solved by the smooth-SOCP (:func:`_local_resolve`) with the bounds of :func:`_local_jumps` below the
    node's jump, starting ``KINK_LEAD`` × N nodes before it (then ×4); the first admissible trial (limits, time
    budget, and a smaller largest jump on the span) is kept. Nodes are taken largest jump first; one that no
    trial helps is noted and passed over. At most ``KINK_PASSES`` nodes are tried.
    """
    s = problem.s
    N = s.shape[0] - 1
    budget = opts.window_penalty_max * profile_duration(s, b)
    done: list[Window] = []
    notes: list[str] = []
    skipped: set[int] = set()
    for _ in range(KINK_PASSES):
        jumps = _node_jumps(gain, s, b)
        jumps[list(skipped)] = 0.0
        k = int(np.argmax(jumps))
        if jumps[k] <= opts.jump_accept:
            break
        after = [w.nodes[1] for w in (*windows, *done) if w.nodes[0] > k]
        ends = ([min(after)] if after else []) + [N]
        lead = max(opts.min_points, int(round(KINK_LEAD * N)))
        found = None
        for i2 in dict.fromkeys(ends):
            for back in (lead, 4 * lead):
                i0 = max(k - back, 0)
                for w in (*windows, *done):  # never cut through a window: take it in whole
                    if w.nodes[0] < i2 and w.nodes[1] > i0:
                        i0, i2 = min(i0, w.nodes[0]), max(i2, w.nodes[1])
                worst = float(jumps[max(i0, 1) : i2 + 1].max(initial=0.0))
                trial = _local_trial(problem, gain, b, i0, i2, opts, budget, below=worst)
                found = None if trial is None else (i0, i2, *trial)
                if found is not None:
                    break
            if found is not None:
                break
        what = _why([*windows, *done], k)
        if found is None:
            notes.append(
                f"{name}: torque jump {jumps[k]:.3g} left at s={s[k]:.4g} ({what}): no local re-solve met the limits"
                " and the time budget; left as it was"
            )
            log.info(notes[-1])
            skipped.add(k)
            continue
        i0, i2, delta, trial, viol = found
        a = np.diff(b) / (2.0 * np.diff(s))
        da = float(abs(a[k] - a[k - 1]))
        sw = Switch(k, k, float(s[k]), float(a[k - 1]), float(a[k]), da, da / max(float(np.ptp(a)), 1e-300), "kink")
        jump = _window_jump(gain, s, trial, i0, i2)
        done.append(Window(sw, (i0, i2), None, None, None, "", viol, jump, trial[i0 : i2 + 1].copy()))
        notes.append(
            f"{name}: torque jump {jumps[k]:.3g} left at s={s[k]:.4g} ({what}): nodes {i0}-{i2} re-solved locally"
            f" by smooth-SOCP with δ={delta:g}, largest jump there now {jump:.3g}"
        )
        log.info(notes[-1])
        b = trial
    kept = []
    for w in windows:
        if any(d.nodes[0] <= w.nodes[0] and w.nodes[1] <= d.nodes[1] for d in done):
            notes.append(f"{name}: the window of the switch at s={w.switch.s:.4g} was taken into a later re-solve")
        else:
            kept.append(w)
    return b, sorted([*kept, *done], key=lambda w: w.nodes[0]), notes


def _why(windows: Sequence[Window], k: int) -> str:
    """What a jump left at node k after the switches is, for the notes."""
    if any(w.nodes[0] <= k <= w.nodes[1] and (w.curve is not None or w.resolved is not None) for w in windows):
        return "inside an earlier window, left by its curve or re-solve"
    return "no switch: a kink of s̈"


def _local_jumps(opts: BezierOptions) -> tuple[float, ...]:
    """Torque-jump bounds δ tried, in order, by the local re-solves (repair c, step 6) [τmax]."""
    return tuple(f * opts.jump_accept for f in LOCAL_JUMP_FACTORS)


def _window_loss(s: np.ndarray, b: np.ndarray, trial: np.ndarray, i0: int, i2: int) -> float:
    """Time ``trial`` loses against ``b`` on nodes i0…i2 [s]."""
    return profile_duration(s[i0 : i2 + 1], trial[i0 : i2 + 1]) - profile_duration(s[i0 : i2 + 1], b[i0 : i2 + 1])


def _local_trial(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    i0: int,
    i2: int,
    opts: BezierOptions,
    budget: float,
    below: float = math.inf,
) -> tuple[float, np.ndarray, float] | None:
    """The first admissible local re-solve of nodes i0…i2 over :func:`_local_jumps`: (δ, b, violation) or None.

    Admissible: no worse than the input on the window's limits (or ``violation_tol``), at most ``budget`` [s]
    slower there, and — with ``below`` (step 6: the largest jump on the span) — δ and the largest jump on the
    span both under ``below``. Used by repair c and step 6.
    """
    allowed = max(opts.violation_tol, _window_violation(problem, b, i0, i2))
    for delta in (d for d in _local_jumps(opts) if d < below):
        trial = _local_resolve(problem, b, i0, i2, delta, allowed)
        if trial is None or _window_loss(problem.s, b, trial, i0, i2) > budget:
            continue
        if _window_jump(gain, problem.s, trial, i0, i2) >= below:
            continue
        return delta, trial, _window_violation(problem, trial, i0, i2)
    return None


def _refit(s: np.ndarray, sd: np.ndarray, n: int, start: int, step: int) -> SideFit:
    """The side line refitted on its first ``n`` points from the switch (used when shrinking)."""
    fit = fit_side(s, sd, start, step, start + step * (n - 1), tolerance=np.inf, min_points=n)
    assert fit is not None
    return fit


#: Torque-jump bounds δ tried, in order, by the local re-solves, as multiples of ``jump_accept``.
LOCAL_JUMP_FACTORS = (0.9, 2.0, 5.0)
#: Growth factors of the window (about its centre) tried by the local re-solve repair.
LOCAL_GROWTH = (1.0, 2.0, 4.0)
#: A kink's re-solved span starts this fraction of N nodes before it (then 4x as many), step 6.
KINK_LEAD = 0.01
#: At most this many kinks are re-solved per profile, step 6.
KINK_PASSES = 4
#: Convex–concave iterations of a local re-solve with viscous friction.
LOCAL_CCP_ITERATIONS = 8


def _window_interior(points: InteriorPoints, lo: int, hi: int) -> InteriorPoints:
    """The interior points of intervals lo…hi−1, renumbered from 0 (the window's sub-problem keeps them)."""
    inside = (points.stage >= lo) & (points.stage < hi)
    return InteriorPoints(stage=points.stage[inside] - lo, theta=points.theta[inside], channel=points.channel[inside])


def _local_resolve(
    problem: Problem, b: np.ndarray, i0: int, i2: int, delta: float, allowed: float
) -> np.ndarray | None:
    """b with nodes i0+1…i2−1 re-solved by the smooth-SOCP on the window, or None if no admissible solution.

    Admissible: the worst normalised excess of the window's rows (:func:`_window_violation`) is ≤ ``allowed``.

    The sub-problem spans nodes i0−1…i2+1 (clipped to the grid); b is fixed at i0−1, i0, i2, i2+1, so s̈ outside
    the window and on its first/last interval's neighbours is unchanged, and the jump rows of
    :class:`~cvxtopp.formulations.socp.SocpModel` (``max_jump=δ``) bound the torque jump at every node
    i0…i2, the two junctions included. It minimises the window's duration. With viscous friction the √b̂ rows
    are linearised from above at the current window (convex–concave iterations, as the SOCP does; each iterate
    is feasible for the exact rows), at most :data:`LOCAL_CCP_ITERATIONS` times, stopping when the window's
    time changes by less than 1e-9 relative; the fastest admissible iterate is returned.
    """
    import cvxpy as cp

    from ..formulations.socp import SocpModel

    N = problem.N
    lo, hi = max(i0 - 1, 0), min(i2 + 1, N)
    if hi - lo < 3:
        return None
    sd = np.sqrt(b)
    sub = Problem(
        problem.robot,
        problem.path,
        problem.s[lo : hi + 1],
        scheme=problem.scheme,
        sd_start=float(sd[lo]),
        sd_end=float(sd[hi]),
        sd_max=problem.sd_max,
        coulomb_convention=problem.coulomb_convention,
        interior=_window_interior(problem.interior, lo, hi),
    )
    model = SocpModel(sub, "CLARABEL", max_jump=delta)
    if model.cvx is None:
        return None
    cons = list(model.cvx.constraints)
    if lo < i0:
        cons.append(model.b[i0 - lo] == b[i0])
    if hi > i2:
        cons.append(model.b[i2 - lo] == b[i2])
    local = cp.Problem(model.cvx.objective, cons)
    b_bar, best, best_t = b[lo : hi + 1], None, np.inf
    rounds = LOCAL_CCP_ITERATIONS if model.alpha is not None else 1
    for _ in range(rounds):
        if model.alpha is not None:
            model.set_tangent(b_bar)
        try:
            with warnings.catch_warnings():  # an inaccurate solve is judged by the window check, not trusted
                warnings.simplefilter("ignore")
                local.solve(solver="CLARABEL")
        except cp.error.SolverError:
            break
        if local.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or model.b.value is None:
            break
        b_bar = np.maximum(np.asarray(model.b.value, dtype=float), 0.0)
        t = profile_duration(sub.s, b_bar)
        if t >= best_t * (1.0 - 1e-9):
            break
        trial = b.copy()
        trial[i0 + 1 : i2] = b_bar[i0 + 1 - lo : i2 - lo]
        if _window_violation(problem, trial, i0, i2) <= allowed:
            best, best_t = trial, t
    else:
        if rounds > 1:
            log.info("local re-solve of nodes %d-%d: %d friction iterations without settling", i0, i2, rounds)
    return best
