"""Problem: robot + path + grid + boundary ṡ + scheme → constraint rows, computed once.

Discretisation (docs/design.md, Math): b = ṡ² is piecewise linear in s and a = s̈ is constant on each interval,
b_{k+1} = b_k + 2 a_k Δ_k. Constraint point k (k = 0…N−1) carries the pair (a_k, b̂_k) with

* ``collocation``: point s_k, b̂_k = b_k (toppra's default for torque);
* ``midpoint``: point s_{k+½}, b̂_k = (b_k + b_{k+1})/2 (Verscheure et al. 2009);
* ``interpolation``: the rows of interval k hold at both of its ends with that interval's a_k, b̂_k = b_k
  (Pham & Pham 2018, §VI "first-order interpolation"): the rows at s_{k+1} are written on (a_k, b_k) with
  b(s_{k+1}) = b_k + 2Δ_k a_k, so point k carries 2r rows.

Every limit is a normalised row  lo ≤ F·a + G·b̂ + H·√(b̂ + E·a) ≤ hi  (one row per joint and limit kind;
E = 2(θ − w1)Δ_k moves the √ argument to the row's own point s_k + θΔ_k, and is 0 for the scheme's own point):

* torque:  (τ_lower − g − τ_c) ≤ m·a + c·b̂ + K_v q′·√b̂ ≤ (τ_upper − g − τ_c), divided by τmax_j;
* acceleration: −α_j ≤ q′_j·a + q″_j·b̂ ≤ α_j, divided by α_j (rows only for finite α_j).

Joint velocity limits |q′_j|√b ≤ v_j become the upper bound ``b_upper`` at the grid points.

``interior`` adds rows at points s_k + θΔ_k inside the intervals (:class:`InteriorPoints`, the exchange
rounds of :mod:`cvxtopp.certify`): torque and acceleration rows as above, and velocity rows
q′_j(s)²·b(s)/v_j² ≤ 1, all on the pair (a_k, b̂_k) of their interval.

Coulomb friction τ_c = f_c·sign(q′) (ṡ ≥ 0 makes sign(q̇) = sign(q′)). Convention ``"conservative"``
(the default): where q′_j is zero at the point or changes sign on the point's interval, the limit must
hold for both signs, i.e. the band shrinks by f_c on both sides. Convention ``"toppra"``: f_c·sign(q′)
with sign(0) = 0, evaluated at the constraint point only (toppra's ``fs_coef``).
"""

from __future__ import annotations

import copy
import dataclasses
import numbers
import os
import time
from dataclasses import dataclass, field

import numpy as np

from .dynamics import PathCoefficients, path_coefficients
from .errors import InvalidInputError
from .path import JointPath
from .robot import Robot

__all__ = ["Problem", "ConstraintRows", "InteriorPoints", "SCHEMES", "COULOMB_CONVENTIONS", "SD_CAP_JOINT_SPEED"]

SCHEMES = ("interpolation", "collocation", "midpoint")
#: default scale-aware ṡ cap: the fastest joint of the path may move at most this fast [rad/s].
SD_CAP_JOINT_SPEED = 1e3
COULOMB_CONVENTIONS = ("conservative", "toppra")


@dataclass(frozen=True, eq=False)
class ConstraintRows:
    """Normalised limit rows lo ≤ F·a + G·b̂ + H·√(b̂ + E·a) ≤ hi at the N constraint points.

    Attributes
    ----------
    F, G, H, lo, hi : ndarray, shape (N, r)
        Coefficients of a, b̂, √(b̂ + E·a) and the bounds, all divided by ``scale``.
    E : ndarray, shape (N, r)
        Coefficient of a inside the square root [path units]: the row's b(s) = b̂ + E·a at its own point
        (0 for rows at the scheme's constraint point; empty (0, 0) means all zero).
    scale : ndarray, shape (r,)
        The limit each row was divided by (τmax_j or α_j).
    kind : tuple of str, length r
        ``"torque"`` or ``"acceleration"`` for each row; ``"interior"`` for the columns of interior points,
        which hold rows of any channel (joint −1).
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
    E: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self) -> None:
        if self.E.shape != self.F.shape:
            object.__setattr__(self, "E", np.zeros_like(self.F))

    def sqrt_arg(self, a: np.ndarray, b_hat: np.ndarray, at: slice = slice(None)) -> np.ndarray:
        """b(s) = b̂ + E·a at each row's point, clipped at 0, shape (M, r) for a, b̂ of shape (M,)."""
        a = np.asarray(a)[:, None]
        return np.maximum(np.asarray(b_hat)[:, None] + self.E[at] * a, 0.0)

    @property
    def has_sqrt(self) -> bool:
        """True when any row carries a √b̂ (viscous friction) term."""
        return bool(np.any(self.H != 0.0))

    def value(self, a: np.ndarray, b_hat: np.ndarray, at: slice = slice(None)) -> np.ndarray:
        """Row values F·a + G·b̂ + H·√(b̂ + E·a) at the constraint points ``at`` (all by default).

        a, b̂ have one entry per selected point, shape (M,); the result has shape (M, r). b̂ < 0 counts as 0.
        """
        root = np.sqrt(self.sqrt_arg(a, b_hat, at)) if self.has_sqrt else 0.0
        a = np.asarray(a)[:, None]
        b_hat = np.maximum(np.asarray(b_hat), 0.0)[:, None]
        return self.F[at] * a + self.G[at] * b_hat + self.H[at] * root

    def violation(self, a: np.ndarray, b_hat: np.ndarray, at: slice = slice(None)) -> np.ndarray:
        """Normalised violation max(v − hi, lo − v, 0) at the constraint points ``at``, shape (M, r)."""
        v = self.value(a, b_hat, at)
        return np.maximum(np.maximum(v - self.hi[at], self.lo[at] - v), 0.0)


def _ints(values: object = ()) -> np.ndarray:
    return np.asarray(values, dtype=int).reshape(-1)


def _floats(values: object = ()) -> np.ndarray:
    return np.asarray(values, dtype=float).reshape(-1)


@dataclass(frozen=True, eq=False)
class InteriorPoints:
    """Points s_k + θ·Δ_k inside intervals where one limit channel gets a row of its own.

    Attributes
    ----------
    stage : ndarray of int, shape (M,)
        Interval index k of each point (0…N−1).
    theta : ndarray, shape (M,)
        Position in the interval, 0 ≤ θ ≤ 1.
    channel : ndarray of int, shape (M,)
        Index into :attr:`Problem.channels` (which limit, which joint).
    """

    stage: np.ndarray = field(default_factory=_ints)
    theta: np.ndarray = field(default_factory=_floats)
    channel: np.ndarray = field(default_factory=_ints)

    def __post_init__(self) -> None:
        stage, theta, channel = _ints(self.stage), _floats(self.theta), _ints(self.channel)
        if not (stage.shape == theta.shape == channel.shape):
            raise InvalidInputError("interior", (stage.shape, theta.shape, channel.shape), "need arrays of one length")
        if theta.size and not (np.all(theta >= 0.0) and np.all(theta <= 1.0)):
            raise InvalidInputError("interior.theta", float(theta[(theta < 0) | (theta > 1)][0]), "must lie in [0, 1]")
        object.__setattr__(self, "stage", stage)
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "channel", channel)

    def __len__(self) -> int:
        return int(self.stage.shape[0])

    def merged(self, other: InteriorPoints) -> InteriorPoints:
        """Both sets of points, each distinct (stage, θ, channel) once."""
        key = np.unique(
            np.column_stack(
                [
                    np.concatenate([self.stage, other.stage]),
                    np.concatenate([self.theta, other.theta]),
                    np.concatenate([self.channel, other.channel]),
                ]
            ),
            axis=0,
        )
        return InteriorPoints(stage=key[:, 0].astype(int), theta=key[:, 1], channel=key[:, 2].astype(int))


def _stack_rows(*blocks: ConstraintRows) -> ConstraintRows:
    """The rows of several blocks side by side (same N)."""
    return ConstraintRows(
        **{name: np.hstack([getattr(b, name) for b in blocks]) for name in ("F", "G", "H", "lo", "hi", "E")},
        scale=np.concatenate([b.scale for b in blocks]),
        kind=tuple(k for b in blocks for k in b.kind),
        joint=np.concatenate([b.joint for b in blocks]),
    )


def _trivial_rows(N: int, c: int) -> ConstraintRows:
    """c columns of rows −1 ≤ 0 ≤ 1 (always met) at N points, kind ``"interior"``, to be filled where a point
    needs them."""
    zero = np.zeros((N, c))
    return ConstraintRows(
        F=zero.copy(),
        G=zero.copy(),
        H=zero.copy(),
        lo=-np.ones((N, c)),
        hi=np.ones((N, c)),
        scale=np.ones(c),
        kind=("interior",) * c,
        joint=np.full(c, -1, dtype=int),
        E=zero.copy(),
    )


@dataclass(frozen=True, eq=False)
class Problem:
    """A discretised TOPP problem; coefficients are computed once, at construction.

    Parameters
    ----------
    robot : Robot
    path : JointPath
    grid : int or array_like
        N (number of uniform intervals over the path's s range), or the grid s_0 < … < s_N itself.
    scheme : {"interpolation", "collocation", "midpoint"}
        Where the rows hold (module docstring). ``interpolation`` (the default) holds them at both ends of
        each interval; :func:`cvxtopp.solve` then certifies the whole interval (:mod:`cvxtopp.certify`).
    sd_start, sd_end : float
        Boundary path velocities ṡ(0), ṡ(T) ≥ 0 [path units/s].
    sd_max : float or None
        Global cap on ṡ [path units/s]; keeps b bounded where no limit bounds it (where q′ ≈ 0).
        ``None`` (the default) makes the cap scale-aware: ṡ·max_k‖q′(s_k)‖∞ ≤ ``SD_CAP_JOINT_SPEED``
        (1e3 rad/s), so it never binds where a joint moves at a physical speed, whatever the units of s.
        The resolved cap is :attr:`sd_cap`.
    coulomb_convention : {"conservative", "toppra"}
        How sign(q′) = 0 and sign changes are treated (see module docstring).
    interior : InteriorPoints
        Extra rows inside the intervals (see module docstring); none by default.
    """

    robot: Robot
    path: JointPath
    grid: object = 1000
    scheme: str = "interpolation"
    sd_start: float = 0.0
    sd_end: float = 0.0
    sd_max: float | None = None
    coulomb_convention: str = "conservative"
    interior: InteriorPoints = field(default_factory=InteriorPoints)

    s: np.ndarray = field(init=False, repr=False)
    points: PathCoefficients = field(init=False, repr=False)
    nodes: PathCoefficients = field(init=False, repr=False)
    rows: ConstraintRows = field(init=False, repr=False)
    b_upper: np.ndarray = field(init=False, repr=False)
    sd_cap: float = field(init=False, repr=False)
    coefficient_time_s: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t0 = time.perf_counter()
        if not isinstance(self.robot, Robot):
            swapped = " (the order is Problem(robot, path, grid))" if isinstance(self.robot, JointPath) else ""
            raise InvalidInputError(
                "robot",
                getattr(self.robot, "name", self.robot),
                f"must be a Robot, not {type(self.robot).__name__}{swapped}",
            )
        if not isinstance(self.path, JointPath):
            raise InvalidInputError(
                "path", getattr(self.path, "name", self.path), f"must be a JointPath, not {type(self.path).__name__}"
            )
        if not isinstance(self.interior, InteriorPoints):
            raise InvalidInputError("interior", self.interior, "must be an InteriorPoints")
        for name in ("scheme", "coulomb_convention"):
            if not isinstance(getattr(self, name), str):
                raise InvalidInputError(
                    name, getattr(self, name), f"must be a string, not {type(getattr(self, name)).__name__}"
                )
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
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise InvalidInputError(
                    name, value, f"boundary path velocity must be a real number, not {type(value).__name__}"
                )
            number = float(value)
            if not (np.isfinite(number) and number >= 0):
                raise InvalidInputError(name, value, "boundary path velocity must be finite and >= 0")
            object.__setattr__(self, name, number)
        if self.sd_max is not None:
            value = self.sd_max
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise InvalidInputError(
                    "sd_max", value, f"must be a real number (or None: scale-aware), not {type(value).__name__}"
                )
            number = float(value)
            if not (np.isfinite(number) and number > 0):
                raise InvalidInputError("sd_max", value, "must be finite and > 0 (or None: scale-aware)")
            object.__setattr__(self, "sd_max", number)
        s = self._make_grid()
        object.__setattr__(self, "s", s)

        self._derive(path_coefficients(self.robot, self.path, s))
        object.__setattr__(self, "coefficient_time_s", time.perf_counter() - t0)

    def _derive(self, nodes: PathCoefficients) -> None:
        """Everything that follows from the grid nodes' coefficients: points, ṡ cap, rows, velocity caps."""
        s = nodes.s
        if self.scheme != "midpoint":
            points = nodes.take(slice(None, -1))
        else:
            points = path_coefficients(self.robot, self.path, 0.5 * (s[:-1] + s[1:]))
        for coeffs in (nodes, points) if points is not nodes else (nodes,):
            self._check_finite(coeffs)
        dq_ref = float(np.abs(nodes.dq).max(initial=0.0))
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

    # ------------------------------------------------------------------ construction helpers
    def _check_finite(self, coeffs: PathCoefficients) -> None:
        """Refuse NaN or inf in q, q′, q″ (the path's evaluator) or m, c, g (the robot's dynamics) at any point."""
        for name, label, what in (
            ("q", "q", "path"),
            ("dq", "q′", "path"),
            ("ddq", "q″", "path"),
            ("m", "m", "robot"),
            ("c", "c", "robot"),
            ("g", "g", "robot"),
        ):
            values = getattr(coeffs, name)
            bad = np.argwhere(~np.isfinite(values))
            if bad.size:
                k, j = (int(v) for v in bad[0])
                where = f"{label}[joint {j + 1}] = {values[k, j]} at s={coeffs.s[k]:.6g} (point {k} of {coeffs.s.size})"
                if what == "path":
                    raise InvalidInputError("path", self.path.name, f"the path evaluator returned NaN or inf: {where}")
                raise InvalidInputError(
                    "robot",
                    self.robot.name,
                    f"the dynamics coefficient {where} is NaN or inf (check the model's inertias)",
                )

    def _make_grid(self) -> np.ndarray:
        g = self.grid
        if isinstance(g, np.ndarray) and g.ndim == 0:
            g = g[()]
        if isinstance(g, (bool, np.bool_, str, bytes)) or g is None:
            raise InvalidInputError("grid", g, "must be an integer N or an array of grid points")
        if isinstance(g, numbers.Real) and not isinstance(g, (int, np.integer)):
            # a float N (e.g. 1e3) is accepted when it is integral
            as_float = float(g)
            if not (np.isfinite(as_float) and as_float.is_integer()):
                raise InvalidInputError(
                    "grid", g, "a number of intervals must be an integer N (or pass the grid points)"
                )
            g = int(as_float)
        if isinstance(g, (int, np.integer)):
            if g < 2:
                raise InvalidInputError("grid", g, "need N >= 2 intervals")
            check_memory(int(g), self.robot.dof)
            return np.linspace(self.path.s_start, self.path.s_end, int(g) + 1)
        if isinstance(g, numbers.Number):  # complex
            raise InvalidInputError("grid", g, "must be an integer N or an array of real grid points")
        try:
            arr = np.asarray(g)
        except (TypeError, ValueError) as exc:  # ragged nested lists
            raise InvalidInputError("grid", g, "must be an integer N or an array of grid points") from exc
        if arr.ndim != 1:
            raise InvalidInputError("grid", arr.tolist(), f"grid points must be a 1-D array, got shape {arr.shape}")
        if arr.dtype.kind not in "iuf":
            raise InvalidInputError("grid", arr.tolist(), f"grid points must be real numbers, got dtype {arr.dtype}")
        s = arr.astype(float)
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

    def _coulomb_shift(
        self, nodes: PathCoefficients, points: PathCoefficients, stage: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-point (upper, lower) friction shifts τ_c to subtract from the torque band, shape (P, n).

        ``stage`` (P,) is the interval of each point; the conservative convention looks at its end nodes.
        """
        fc = self.robot.coulomb[None, :]
        sign = np.sign(points.dq)
        if self.coulomb_convention == "toppra":
            shift = fc * sign
            return shift, shift
        # conservative: ambiguous where q' is zero or changes sign on the interval [s_k, s_{k+1}]
        tiny = 1e-12 * max(1.0, float(np.abs(nodes.dq).max(initial=0.0)))
        left, right = np.sign(nodes.dq[stage]), np.sign(nodes.dq[stage + 1])
        ambiguous = (np.abs(points.dq) <= tiny) | (left != right) | (left != sign)
        shift = fc * sign
        upper = np.where(ambiguous, fc, shift)
        lower = np.where(ambiguous, -fc, shift)
        return upper, lower

    @property
    def channels(self) -> tuple[tuple[str, int], ...]:
        """The limit channels (kind, joint): torque of every joint, then finite acceleration and velocity limits."""
        robot = self.robot
        out = [("torque", j) for j in range(robot.dof)]
        out += [("acceleration", int(j)) for j in np.flatnonzero(np.isfinite(robot.acceleration_limits))]
        out += [("velocity", int(j)) for j in np.flatnonzero(np.isfinite(robot.velocity_limits))]
        return tuple(out)

    def _point_rows(
        self, nodes: PathCoefficients, points: PathCoefficients, stage: np.ndarray, E: np.ndarray, velocity: bool
    ) -> ConstraintRows:
        """Rows of every channel at ``points`` (P of them, on intervals ``stage``), written on (a_k, b̂_k).

        E (P,) places each point: its b(s) = b̂ + E·a, so F = F(s) + E·G(s). Velocity rows only when asked.
        """
        robot = self.robot
        n, P = robot.dof, points.s.shape[0]
        scale_t = robot.torque_scale
        up_shift, lo_shift = self._coulomb_shift(nodes, points, stage)
        F = [points.m / scale_t]
        G = [points.c / scale_t]
        H = [robot.viscous * points.dq / scale_t]
        hi = [(robot.torque_upper - points.g - up_shift) / scale_t]
        lo = [(robot.torque_lower - points.g - lo_shift) / scale_t]
        kind = ["torque"] * n
        joints = list(range(n))
        scales = list(scale_t)
        limits = [("acceleration", robot.acceleration_limits)] + ([("velocity", robot.velocity_limits)] * velocity)
        for name, limit in limits:
            finite = np.flatnonzero(np.isfinite(limit))
            if not finite.size:
                continue
            bound = limit[finite]
            if name == "acceleration":
                F.append(points.dq[:, finite] / bound)
                G.append(points.ddq[:, finite] / bound)
            else:  # q′(s)²·b(s)/v² ≤ 1; ≥ −1 always holds
                F.append(np.zeros((P, finite.size)))
                G.append((points.dq[:, finite] / bound) ** 2)
            H.append(np.zeros((P, finite.size)))
            hi.append(np.ones((P, finite.size)))
            lo.append(-np.ones((P, finite.size)))
            kind += [name] * finite.size
            joints += finite.tolist()
            scales += bound.tolist()
        Gs = np.hstack(G)
        Es = np.repeat(E[:, None], Gs.shape[1], axis=1)
        return ConstraintRows(
            F=np.hstack(F) + Es * Gs,
            G=Gs,
            H=np.hstack(H),
            lo=np.hstack(lo),
            hi=np.hstack(hi),
            scale=np.asarray(scales, dtype=float),
            kind=tuple(kind),
            joint=np.asarray(joints, dtype=int),
            E=np.where(np.hstack(H) != 0.0, Es, 0.0),
        )

    def _make_rows(self, nodes: PathCoefficients, points: PathCoefficients) -> ConstraintRows:
        N = points.s.shape[0]
        stage = np.arange(N)
        rows = self._point_rows(nodes, points, stage, np.zeros(N), velocity=False)
        if self.scheme == "interpolation":
            ends = nodes.take(slice(1, None))
            rows = _stack_rows(rows, self._point_rows(nodes, ends, stage, 2.0 * np.diff(self.s), velocity=False))
        if len(self.interior):
            rows = _stack_rows(rows, self._interior_rows(nodes))
        return rows

    def _interior_rows(self, nodes: PathCoefficients) -> ConstraintRows:
        """The rows of :attr:`interior`: one block, a column per point of the busiest stage."""
        pts = self.interior
        N = self.N
        if pts.stage.min() < 0 or pts.stage.max() >= N:
            raise InvalidInputError("interior.stage", int(pts.stage.max()), f"interval index outside 0…{N - 1}")
        channels = self.channels
        if pts.channel.min() < 0 or pts.channel.max() >= len(channels):
            raise InvalidInputError(
                "interior.channel", int(pts.channel.max()), f"channel outside 0…{len(channels) - 1}"
            )
        s_pt = self.s[pts.stage] + pts.theta * np.diff(self.s)[pts.stage]
        unique_s, inverse = np.unique(s_pt, return_inverse=True)
        coeffs = path_coefficients(self.robot, self.path, unique_s)
        w1 = self.weights[1]
        # column of each point: its rank among the points of its stage (so the block is as narrow as the
        # busiest stage); a column mixes channels, so its kind is "interior" and its joint −1
        order = np.lexsort((pts.theta, pts.channel, pts.stage))
        st_sorted = pts.stage[order]
        first = np.r_[True, st_sorted[1:] != st_sorted[:-1]]
        run_start = np.maximum.accumulate(np.where(first, np.arange(st_sorted.size), 0))
        column = np.empty(st_sorted.size, dtype=int)
        column[order] = np.arange(st_sorted.size) - run_start
        width = int(column.max()) + 1
        E = 2.0 * (pts.theta - w1) * np.diff(self.s)[pts.stage]
        # columns in the order of ``channels``
        full = self._point_rows(nodes, coeffs.take(inverse), pts.stage, E, velocity=True)
        block = _trivial_rows(N, width)
        every = np.arange(len(pts))
        for name in ("F", "G", "H", "lo", "hi", "E"):
            getattr(block, name)[pts.stage, column] = getattr(full, name)[every, pts.channel]
        return block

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
        return (0.5, 0.5) if self.scheme == "midpoint" else (1.0, 0.0)

    def refined(self, grid: np.ndarray, interior: InteriorPoints) -> Problem:
        """The same problem on ``grid``, a refinement of this one's (every node kept), with ``interior``.

        The nodes' coefficients are reused and only the new nodes are evaluated; the result equals
        ``dataclasses.replace(self, grid=grid, interior=interior)``.
        """
        t0 = time.perf_counter()
        grid = np.asarray(grid, dtype=float)
        at = np.searchsorted(grid, self.s)
        if at.max(initial=0) >= grid.size or not np.array_equal(grid[at], self.s):
            return dataclasses.replace(self, grid=grid, interior=interior)
        fresh_at = np.setdiff1d(np.arange(grid.size), at)
        fresh = path_coefficients(self.robot, self.path, grid[fresh_at])
        merged = {}
        for name in ("q", "dq", "ddq", "m", "c", "g"):
            values = np.empty((grid.size, self.robot.dof))
            values[at] = getattr(self.nodes, name)
            values[fresh_at] = getattr(fresh, name)
            merged[name] = values
        out = copy.copy(self)
        for name, value in (("grid", grid), ("interior", interior), ("s", grid)):
            object.__setattr__(out, name, value)
        out._derive(PathCoefficients(s=grid, **merged))
        object.__setattr__(out, "coefficient_time_s", self.coefficient_time_s + time.perf_counter() - t0)
        return out

    def with_interior(self, interior: InteriorPoints) -> Problem:
        """The same problem with the rows of ``interior`` added (grid nodes' coefficients are reused)."""
        out = copy.copy(self)
        object.__setattr__(out, "interior", interior)
        t0 = time.perf_counter()
        object.__setattr__(out, "rows", out._make_rows(self.nodes, self.points))
        object.__setattr__(out, "coefficient_time_s", self.coefficient_time_s + time.perf_counter() - t0)
        return out

    def b_hat(self, b: np.ndarray) -> np.ndarray:
        """b̂ at the constraint points from grid values b (N+1,), shape (N,)."""
        w0, w1 = self.weights
        return w0 * b[:-1] + w1 * b[1:]


#: peak memory of a certified solve, [bytes] = MEMORY_BASE + N·(MEMORY_PER_INTERVAL + MEMORY_PER_JOINT·n), with a
#: margin of 1.5 over the peaks measured for socp and toppra-lp (docs/performance-notes.md)
MEMORY_BASE = 0.5e9
MEMORY_PER_INTERVAL = 1.5 * 5.0e3
MEMORY_PER_JOINT = 1.5 * 0.8e3


def memory_estimate(N: int, dof: int) -> float:
    """Estimated peak memory of a certified solve on N intervals of an n-joint robot [bytes]."""
    return MEMORY_BASE + N * (MEMORY_PER_INTERVAL + MEMORY_PER_JOINT * dof)


def available_memory() -> float:
    """The memory this machine can give now [bytes] (Linux ``MemAvailable``, else the physical memory; inf when
    neither is known)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def check_memory(N: int, dof: int) -> None:
    """Refuse a grid whose solve would not fit in memory, before anything is allocated."""
    need, have = memory_estimate(N, dof), available_memory()
    if need > have:
        largest = int((have - MEMORY_BASE) / (MEMORY_PER_INTERVAL + MEMORY_PER_JOINT * dof))
        raise InvalidInputError(
            "grid",
            N,
            f"a solve on {N} intervals needs about {need / 1e9:.3g} GB, more than the {have / 1e9:.3g} GB available"
            f" (the largest N that fits for {dof} joints is about {max(largest, 0)})",
        )
