"""The curves of the Bezier smoothers (seed §3.3, eq. 21–22): the side lines fitted to the profile, the
seed's slope factor K and the rational quadratic Bezier curve p0 → p1 → p2 (G. Farin, *Curves and Surfaces for
CAGD*, on rational quadratic conics).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from .switches import Switch

log = logging.getLogger(__name__)

__all__ = [
    "RationalQuadraticBezier",
    "SideFit",
    "slope_weight",
    "p1_weight",
    "fit_side",
    "check_weight_rule",
    "intersection",
    "apply_curve",
    "refit",
    "WEIGHT_RULES",
]


#: Placements of the seed's factor K in the weight of p1 (:class:`BezierOptions` ``weight_rule``).
WEIGHT_RULES = ("1/K", "K")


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


def check_weight_rule(rule: str) -> None:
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
    check_weight_rule(rule)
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


def intersection(sw: Switch, left: SideFit, right: SideFit, s: np.ndarray) -> tuple[tuple[float, float], bool]:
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


def apply_curve(s: np.ndarray, b: np.ndarray, curve: RationalQuadraticBezier, i0: int, i2: int) -> np.ndarray:
    """b with the curve resampled at the grid nodes strictly between i0 and i2."""
    out = b.copy()
    inner = np.arange(i0 + 1, i2)
    if inner.size:
        y = curve.y_at(s[inner])
        out[inner] = np.maximum(y, 0.0) ** 2
    return out


def refit(s: np.ndarray, sd: np.ndarray, n: int, start: int, step: int) -> SideFit:
    """The side line refitted on its first ``n`` points from the switch (used when shrinking)."""
    fit = fit_side(s, sd, start, step, start + step * (n - 1), tolerance=np.inf, min_points=n)
    assert fit is not None
    return fit
