"""Problem: robot + path + grid + boundary ṡ + scheme → constraint rows, computed once.

Discretisation (DESIGN §1): b = ṡ² is piecewise linear in s and a = s̈ is constant on each interval,
b_{k+1} = b_k + 2 a_k Δ_k. Constraint point k (k = 0…N−1) carries the pair (a_k, b̂_k) with

* ``collocation``: point s_k, b̂_k = b_k (toppra's default for torque);
* ``midpoint``: point s_{k+½}, b̂_k = (b_k + b_{k+1})/2 (Verscheure et al. 2009).

Every limit is a normalised row  lo ≤ F·a + G·b̂ + H·√b̂ ≤ hi  (one row per joint and limit kind):

* torque:  (τ_lower − g − τ_c) ≤ m·a + c·b̂ + K_v q′·√b̂ ≤ (τ_upper − g − τ_c), divided by τmax_j;
* acceleration: −α_j ≤ q′_j·a + q″_j·b̂ ≤ α_j, divided by α_j (rows only for finite α_j).

Joint velocity limits |q′_j|√b ≤ v_j become the upper bound ``b_upper`` at the grid points.

Coulomb friction τ_c = f_c·sign(q′) (ṡ ≥ 0 makes sign(q̇) = sign(q′)). Convention ``"conservative"``
(the default): where q′_j is zero at the point or changes sign on the point's interval, the limit must
hold for both signs, i.e. the band shrinks by f_c on both sides. Convention ``"toppra"``: f_c·sign(q′)
with sign(0) = 0, evaluated at the constraint point only (toppra's ``fs_coef``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .dynamics import PathCoefficients, path_coefficients
from .errors import InvalidInputError
from .path import JointPath
from .robot import Robot

__all__ = ["Problem", "ConstraintRows", "SCHEMES", "COULOMB_CONVENTIONS", "SD_CAP_JOINT_SPEED"]

SCHEMES = ("collocation", "midpoint")
#: default scale-aware ṡ cap: the fastest joint of the path may move at most this fast [rad/s].
SD_CAP_JOINT_SPEED = 1e3
COULOMB_CONVENTIONS = ("conservative", "toppra")


@dataclass(frozen=True, eq=False)
class ConstraintRows:
    """Normalised limit rows lo ≤ F·a + G·b̂ + H·√b̂ ≤ hi at the N constraint points.

    Attributes
    ----------
    F, G, H, lo, hi : ndarray, shape (N, r)
        Coefficients of a, b̂, √b̂ and the bounds, all divided by ``scale``.
    scale : ndarray, shape (r,)
        The limit each row was divided by (τmax_j or α_j).
    kind : tuple of str, length r
        ``"torque"`` or ``"acceleration"`` for each row.
    joint : ndarray of int, shape (r,)
        Joint index of each row.
    """

    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    scale: np.ndarray
    kind: tuple[str, ...]
    joint: np.ndarray

    @property
    def has_sqrt(self) -> bool:
        """True when any row carries a √b̂ (viscous friction) term."""
        return bool(np.any(self.H != 0.0))

    def value(self, a: np.ndarray, b_hat: np.ndarray, at: slice = slice(None)) -> np.ndarray:
        """Row values F·a + G·b̂ + H·√b̂ at the constraint points ``at`` (all by default).

        a, b̂ have one entry per selected point, shape (M,); the result has shape (M, r). b̂ < 0 counts as 0.
        """
        a = np.asarray(a)[:, None]
        b_hat = np.maximum(np.asarray(b_hat), 0.0)[:, None]
        return self.F[at] * a + self.G[at] * b_hat + self.H[at] * np.sqrt(b_hat)

    def violation(self, a: np.ndarray, b_hat: np.ndarray, at: slice = slice(None)) -> np.ndarray:
        """Normalised violation max(v − hi, lo − v, 0) at the constraint points ``at``, shape (M, r)."""
        v = self.value(a, b_hat, at)
        return np.maximum(np.maximum(v - self.hi[at], self.lo[at] - v), 0.0)


@dataclass(frozen=True, eq=False)
class Problem:
    """A discretised TOPP problem; coefficients are computed once, at construction.

    Parameters
    ----------
    robot : Robot
    path : JointPath
    grid : int or array_like
        N (number of uniform intervals over the path's s range), or the grid s_0 < … < s_N itself.
    scheme : {"collocation", "midpoint"}
    sd_start, sd_end : float
        Boundary path velocities ṡ(0), ṡ(T) ≥ 0 [path units/s].
    sd_max : float or None
        Global cap on ṡ [path units/s]; keeps b bounded where no limit bounds it (where q′ ≈ 0).
        ``None`` (the default) makes the cap scale-aware: ṡ·max_k‖q′(s_k)‖∞ ≤ ``SD_CAP_JOINT_SPEED``
        (1e3 rad/s), so it never binds where a joint moves at a physical speed, whatever the units of s.
        The resolved cap is :attr:`sd_cap`.
    coulomb_convention : {"conservative", "toppra"}
        How sign(q′) = 0 and sign changes are treated (see module docstring).
    """

    robot: Robot
    path: JointPath
    grid: object = 1000
    scheme: str = "collocation"
    sd_start: float = 0.0
    sd_end: float = 0.0
    sd_max: float | None = None
    coulomb_convention: str = "conservative"

    s: np.ndarray = field(init=False, repr=False)
    points: PathCoefficients = field(init=False, repr=False)
    nodes: PathCoefficients = field(init=False, repr=False)
    rows: ConstraintRows = field(init=False, repr=False)
    b_upper: np.ndarray = field(init=False, repr=False)
    sd_cap: float = field(init=False, repr=False)
    coefficient_time_s: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t0 = time.perf_counter()
        if self.path.dof != self.robot.dof:
            raise InvalidInputError(
                "path", self.path.name, f"has {self.path.dof} joints but robot {self.robot.name!r} has {self.robot.dof}"
            )
        if self.scheme not in SCHEMES:
            raise InvalidInputError("scheme", self.scheme, f"unknown; valid: {', '.join(SCHEMES)}")
        if self.coulomb_convention not in COULOMB_CONVENTIONS:
            raise InvalidInputError(
                "coulomb_convention", self.coulomb_convention, f"unknown; valid: {', '.join(COULOMB_CONVENTIONS)}"
            )
        for name in ("sd_start", "sd_end"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(name, value, "boundary path velocity must be finite and >= 0")
        if self.sd_max is not None and not (np.isfinite(self.sd_max) and self.sd_max > 0):
            raise InvalidInputError("sd_max", self.sd_max, "must be finite and > 0 (or None: scale-aware)")
        s = self._make_grid()
        object.__setattr__(self, "s", s)

        nodes = path_coefficients(self.robot, self.path, s)
        if self.scheme == "collocation":
            points = PathCoefficients(
                s=nodes.s[:-1],
                q=nodes.q[:-1],
                dq=nodes.dq[:-1],
                ddq=nodes.ddq[:-1],
                m=nodes.m[:-1],
                c=nodes.c[:-1],
                g=nodes.g[:-1],
            )
        else:
            points = path_coefficients(self.robot, self.path, 0.5 * (s[:-1] + s[1:]))
        dq_ref = float(np.abs(nodes.dq).max(initial=0.0))
        if not np.isfinite(dq_ref):
            raise InvalidInputError("path", self.path.name, "q′ is NaN or inf on the grid")
        if dq_ref == 0.0:
            raise InvalidInputError(
                "path", self.path.name, "q′ = 0 at every grid point: the path does not move (zero joint-space length)"
            )
        cap = SD_CAP_JOINT_SPEED / dq_ref if self.sd_max is None else float(self.sd_max)
        object.__setattr__(self, "sd_cap", cap)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "rows", self._make_rows(nodes, points))
        object.__setattr__(self, "b_upper", self._make_b_upper(nodes))
        for name, value in (("sd_start", self.sd_start), ("sd_end", self.sd_end)):
            idx = 0 if name == "sd_start" else self.N
            if value**2 > self.b_upper[idx] * (1 + 1e-12):
                raise InvalidInputError(
                    name, value, f"exceeds the velocity limit at s={s[idx]:.6g} (ṡ ≤ {np.sqrt(self.b_upper[idx]):.6g})"
                )
        object.__setattr__(self, "coefficient_time_s", time.perf_counter() - t0)

    # ------------------------------------------------------------------ construction helpers
    def _make_grid(self) -> np.ndarray:
        g = self.grid
        if isinstance(g, (int, np.integer)) and not isinstance(g, bool):
            if g < 2:
                raise InvalidInputError("grid", g, "need N >= 2 intervals")
            return np.linspace(self.path.s_start, self.path.s_end, int(g) + 1)
        try:
            s = np.asarray(g, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("grid", g, "must be an integer N or an array of grid points") from exc
        if s.shape[0] < 3:
            raise InvalidInputError("grid", s.tolist(), "need N >= 2 intervals (3 grid points)")
        if not np.isfinite(s).all() or (np.diff(s) <= 0).any():
            raise InvalidInputError("grid", s.tolist(), "grid points must be finite and strictly increasing")
        tol = 1e-9 * max(1.0, abs(self.path.length))
        if s[0] < self.path.s_start - tol or s[-1] > self.path.s_end + tol:
            raise InvalidInputError(
                "grid", (float(s[0]), float(s[-1])), f"outside the path range [{self.path.s_start}, {self.path.s_end}]"
            )
        return s

    def _coulomb_shift(self, nodes: PathCoefficients, points: PathCoefficients) -> tuple[np.ndarray, np.ndarray]:
        """Per-point (upper, lower) friction shifts τ_c to subtract from the torque band, shape (N, n)."""
        fc = self.robot.coulomb[None, :]
        sign = np.sign(points.dq)
        if self.coulomb_convention == "toppra":
            shift = fc * sign
            return shift, shift
        # conservative: ambiguous where q' is zero or changes sign on the interval [s_k, s_{k+1}]
        tiny = 1e-12 * max(1.0, float(np.abs(nodes.dq).max(initial=0.0)))
        left, right = np.sign(nodes.dq[:-1]), np.sign(nodes.dq[1:])
        ambiguous = (np.abs(points.dq) <= tiny) | (left != right) | (left != sign)
        shift = fc * sign
        upper = np.where(ambiguous, fc, shift)
        lower = np.where(ambiguous, -fc, shift)
        return upper, lower

    def _make_rows(self, nodes: PathCoefficients, points: PathCoefficients) -> ConstraintRows:
        robot = self.robot
        n = robot.dof
        scale_t = robot.torque_scale
        up_shift, lo_shift = self._coulomb_shift(nodes, points)
        F = [points.m / scale_t]
        G = [points.c / scale_t]
        H = [robot.viscous * points.dq / scale_t]
        hi = [(robot.torque_upper - points.g - up_shift) / scale_t]
        lo = [(robot.torque_lower - points.g - lo_shift) / scale_t]
        kind = ["torque"] * n
        joints = list(range(n))
        scales = list(scale_t)
        acc = robot.acceleration_limits
        finite = np.flatnonzero(np.isfinite(acc))
        if finite.size:
            alpha = acc[finite]
            F.append(points.dq[:, finite] / alpha)
            G.append(points.ddq[:, finite] / alpha)
            H.append(np.zeros((points.s.shape[0], finite.size)))
            hi.append(np.ones((points.s.shape[0], finite.size)))
            lo.append(-np.ones((points.s.shape[0], finite.size)))
            kind += ["acceleration"] * finite.size
            joints += finite.tolist()
            scales += alpha.tolist()
        return ConstraintRows(
            F=np.hstack(F),
            G=np.hstack(G),
            H=np.hstack(H),
            lo=np.hstack(lo),
            hi=np.hstack(hi),
            scale=np.asarray(scales, dtype=float),
            kind=tuple(kind),
            joint=np.asarray(joints, dtype=int),
        )

    def _make_b_upper(self, nodes: PathCoefficients) -> np.ndarray:
        vel = self.robot.velocity_limits
        cap = np.full(self.s.shape[0], self.sd_cap**2)
        finite = np.isfinite(vel)
        if finite.any():
            dq = np.abs(nodes.dq[:, finite])
            with np.errstate(divide="ignore"):
                bound = np.where(dq > 0, (vel[finite] / np.where(dq > 0, dq, 1.0)) ** 2, np.inf)
            cap = np.minimum(cap, bound.min(axis=1))
        return cap

    # ------------------------------------------------------------------ conveniences
    @property
    def N(self) -> int:
        """Number of intervals."""
        return int(self.s.shape[0] - 1)

    @property
    def delta(self) -> np.ndarray:
        """Interval lengths Δ_k = s_{k+1} − s_k, shape (N,)."""
        return np.diff(self.s)

    @property
    def b_start(self) -> float:
        """b_0 = ṡ_start²."""
        return float(self.sd_start**2)

    @property
    def b_end(self) -> float:
        """b_N = ṡ_end²."""
        return float(self.sd_end**2)

    @property
    def weights(self) -> tuple[float, float]:
        """(w0, w1) with b̂_k = w0·b_k + w1·b_{k+1} for this scheme."""
        return (1.0, 0.0) if self.scheme == "collocation" else (0.5, 0.5)

    def b_hat(self, b: np.ndarray) -> np.ndarray:
        """b̂ at the constraint points from grid values b (N+1,), shape (N,)."""
        w0, w1 = self.weights
        return w0 * b[:-1] + w1 * b[1:]

    def describe(self) -> dict[str, object]:
        """Settings as plain values (for JSON and reports)."""
        return {
            "robot": self.robot.name,
            "path": self.path.name,
            "dof": self.robot.dof,
            "grid": self.N,
            "scheme": self.scheme,
            "sd_start": self.sd_start,
            "sd_end": self.sd_end,
            "coulomb_convention": self.coulomb_convention,
        }
