"""Problem: robot + path + grid + boundary ṡ + scheme → constraint rows, computed once.

Discretisation (docs/design.md, Math): b = ṡ² is piecewise linear in s and a = s̈ is constant on each interval,
b_{k+1} = b_k + 2 a_k Δ_k. Constraint point k (k = 0…N−1) carries the pair (a_k, b̂_k) with

* ``collocation``: point s_k, b̂_k = b_k (toppra's default for torque);
* ``midpoint``: point s_{k+½}, b̂_k = (b_k + b_{k+1})/2 (Verscheure et al. 2009);
* ``interpolation``: the rows of interval k hold at both of its ends with that interval's a_k, b̂_k = b_k
  (Pham & Pham 2018, §VI "first-order interpolation"): the rows at s_{k+1} are written on (a_k, b_k) with
  b(s_{k+1}) = b_k + 2Δ_k a_k, so point k carries 2r rows.

The rows themselves (torque, acceleration, the interior rows of the certificate) are built by
:mod:`cvxtopp.rows`. Joint velocity limits |q′_j|√b ≤ v_j become the upper bound ``b_upper`` at the grid points.

Coulomb friction τ_c = f_c·sign(q′) (ṡ ≥ 0 makes sign(q̇) = sign(q′)). Convention ``"conservative"``
(the default): where q′_j is zero at the point or changes sign on the point's interval, the limit must
hold for both signs, i.e. the band shrinks by f_c on both sides. Convention ``"toppra"``: f_c·sign(q′)
with sign(0) = 0, evaluated at the constraint point only (toppra's ``fs_coef``).
"""

from __future__ import annotations

import copy
import dataclasses
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from .constraints import CartesianSpeed, Constraint, UserRows, check_constraints, frame_speed, user_row_values
from .dynamics import PathCoefficients, path_coefficients
from .errors import InvalidInputError
from .memory import check_memory
from .path import JointPath
from .robot import Robot
from .rows import ConstraintRows, InteriorPoints, interior_rows, point_rows, stack_rows

__all__ = ["Problem", "ConstraintRows", "InteriorPoints", "SCHEMES", "COULOMB_CONVENTIONS", "SD_CAP_JOINT_SPEED"]

SCHEMES = ("interpolation", "collocation", "midpoint")
#: default scale-aware ṡ cap: the fastest joint of the path may move at most this fast [rad/s].
SD_CAP_JOINT_SPEED = 1e3
COULOMB_CONVENTIONS = ("conservative", "toppra")
#: the channels of the robot's own limits, indexed by joint (the others belong to Problem.constraints)
JOINT_CHANNELS = ("torque", "acceleration", "velocity")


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
    constraints : tuple of CartesianSpeed / UserRows
        Limits beyond the joint limits (:mod:`cvxtopp.constraints`): the end-effector speed of a frame (part of
        ``b_upper`` at the grid points, a row inside the intervals) and user rows (rows at every constraint point
        and inside the intervals). Each row is a limit channel of its own (:attr:`channels`; ``extra_columns``
        holds the (constraint index, row) of each). None by default.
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
    constraints: tuple[Constraint, ...] = ()

    s: np.ndarray = field(init=False, repr=False)
    points: PathCoefficients = field(init=False, repr=False)
    nodes: PathCoefficients = field(init=False, repr=False)
    rows: ConstraintRows = field(init=False, repr=False)
    b_upper: np.ndarray = field(init=False, repr=False)
    sd_cap: float = field(init=False, repr=False)
    coefficient_time_s: float = field(init=False, repr=False)
    extra_columns: tuple[tuple[int, int], ...] = field(init=False, repr=False)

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
        object.__setattr__(self, "constraints", check_constraints(self.constraints, self.robot))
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
        object.__setattr__(self, "extra_columns", self._extra_columns(nodes))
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

    def _extra_columns(self, nodes: PathCoefficients) -> tuple[tuple[int, int], ...]:
        """(constraint index, row) of every channel of :attr:`constraints`; a user function is called at the
        first two nodes to learn how many rows it has."""
        out: list[tuple[int, int]] = []
        two = nodes.take(slice(0, 2))
        for i, item in enumerate(self.constraints):
            width = 1
            if isinstance(item, UserRows):
                width = user_row_values(item, i, two.s, two.q, two.dq, two.ddq)[0].shape[1]
            out += [(i, column) for column in range(width)]
        return tuple(out)

    @property
    def channels(self) -> tuple[tuple[str, int], ...]:
        """The limit channels (kind, index): torque of every joint, then the finite acceleration and velocity
        limits (index: the joint), then one per row of :attr:`constraints`, ``("ee-speed", e)`` or
        ``("user", e)`` (index: e into :attr:`extra_columns`)."""
        robot = self.robot
        out = [("torque", j) for j in range(robot.dof)]
        out += [("acceleration", int(j)) for j in np.flatnonzero(np.isfinite(robot.acceleration_limits))]
        out += [("velocity", int(j)) for j in np.flatnonzero(np.isfinite(robot.velocity_limits))]
        out += [(self.constraints[i].kind, e) for e, (i, _) in enumerate(self.extra_columns)]
        return tuple(out)

    def channel_label(self, channel: tuple[str, int]) -> str:
        """How a message names a channel: "torque limit of joint 2", "user row 'tau1'[0]", …"""
        kind, index = channel
        if kind in JOINT_CHANNELS:
            return f"{kind} limit of joint {index + 1}"
        owner, column = self.extra_columns[index]
        return self.constraints[owner].label(column)

    def _make_rows(self, nodes: PathCoefficients, points: PathCoefficients) -> ConstraintRows:
        N = points.s.shape[0]
        stage = np.arange(N)
        rows = point_rows(self, nodes, points, stage, np.zeros(N), velocity=False)
        if self.scheme == "interpolation":
            ends = nodes.take(slice(1, None))
            rows = stack_rows(rows, point_rows(self, nodes, ends, stage, 2.0 * np.diff(self.s), velocity=False))
        if len(self.interior):
            rows = stack_rows(rows, interior_rows(self, nodes))
        return rows

    def _make_b_upper(self, nodes: PathCoefficients) -> np.ndarray:
        """min(ṡ cap², (v_j/|q′_j|)² of the joint velocity limits, (v_max/‖J_v q′‖)² of the frame speed limits)
        at every grid node, shape (N+1,)."""
        vel = self.robot.velocity_limits
        cap = np.full(self.s.shape[0], self.sd_cap**2)
        finite = np.isfinite(vel)
        if finite.any():
            dq = np.abs(nodes.dq[:, finite])
            with np.errstate(divide="ignore"):
                bound = np.where(dq > 0, (vel[finite] / np.where(dq > 0, dq, 1.0)) ** 2, np.inf)
            cap = np.minimum(cap, bound.min(axis=1))
        for item in self.constraints:
            if isinstance(item, CartesianSpeed):
                speed = frame_speed(self.robot, item.frame, nodes.q, nodes.dq)
                with np.errstate(divide="ignore"):
                    cap = np.minimum(
                        cap, np.where(speed > 0, (item.limit / np.where(speed > 0, speed, 1.0)) ** 2, np.inf)
                    )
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
