"""Geometric joint paths q(s) with exact first and second derivatives (and third, where a method needs it).

A :class:`JointPath` maps a path coordinate s ∈ [s_start, s_end] to joint positions q(s) [rad], with
q′(s) = dq/ds and q″(s) = d²q/ds² evaluated analytically (never by finite differences). Paths come from
waypoints (cubic splines), the seed's circle, random waypoints, three callables (:meth:`JointPath.from_callable`)
or any toppra geometric path (:meth:`JointPath.from_toppra`; :mod:`cvxtopp.path_sources`). The built-in paths
(the seed's circle, splines) also give q‴(s) = d³q/ds³ (order 3), which jerk limits need.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InvalidInputError, integer, real, real_array
from .path_sources import PathFunction, checked_breakpoints, checked_evaluator, path_range, toppra_source
from .spline import SplineEvaluator, cubic_coefficients

__all__ = ["JointPath", "PATH_SPECS"]

#: the path specs understood by :meth:`JointPath.from_spec` (CLI ``--path`` and benchmark suites).
PATH_SPECS = ("circle", "waypoints:CSV", "random:SEED")
#: the range s[-1] - s[0] of waypoint paths (and the largest |s|): outside it the spline's coefficients
#: (~1/Δs³) or the problem's rows (~Δs²) overflow in double precision
S_SPAN_MIN, S_SPAN_MAX = 1e-100, 1e100

Evaluator = Callable[[np.ndarray, int], np.ndarray]


@dataclass(frozen=True, eq=False)
class JointPath:
    """A joint-space path q(s).

    Attributes
    ----------
    evaluate : callable
        ``evaluate(s, order)`` with ``s`` of shape (P,) returns q (order 0), q′ (1) or q″ (2), shape (P, n); the
        built-in paths also return q‴ (order 3), which only jerk limits ask for.
    s_start, s_end : float
        Path-coordinate range; ``s_end > s_start``.
    dof : int
        Number of joints n.
    name : str
        Label for reports.
    breakpoints : ndarray, shape (B,)
        Where q″ may have a kink (a spline's knots), for the continuous-time check; empty for smooth paths.
    """

    evaluate: Evaluator
    s_start: float
    s_end: float
    dof: int
    name: str = "path"
    breakpoints: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if not callable(self.evaluate):
            raise InvalidInputError("evaluate", self.evaluate, "must be a callable evaluate(s, order)")
        for label in ("s_start", "s_end"):
            value = getattr(self, label)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise InvalidInputError(label, value, f"must be a real number, not {type(value).__name__}")
        object.__setattr__(self, "dof", integer("dof", self.dof, minimum=1))
        if not (np.isfinite(self.s_start) and np.isfinite(self.s_end)):
            raise InvalidInputError("s", (self.s_start, self.s_end), "path range must be finite")
        if not self.s_end > self.s_start:
            raise InvalidInputError("s", (self.s_start, self.s_end), "zero-length path: need s_end > s_start")

    # ------------------------------------------------------------------ evaluation
    def _eval(self, s: np.ndarray | float, order: int) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(s, dtype=float))
        out = np.asarray(self.evaluate(arr, order), dtype=float)
        return out.reshape(arr.shape[0], self.dof)

    def q(self, s: np.ndarray | float) -> np.ndarray:
        """Joint positions q(s), shape (P, n) [rad]."""
        return self._eval(s, 0)

    def dq(self, s: np.ndarray | float) -> np.ndarray:
        """First derivative q′(s), shape (P, n) [rad per path unit]."""
        return self._eval(s, 1)

    def ddq(self, s: np.ndarray | float) -> np.ndarray:
        """Second derivative q″(s), shape (P, n) [rad per path unit²]."""
        return self._eval(s, 2)

    def dddq(self, s: np.ndarray | float) -> np.ndarray:
        """Third derivative q‴(s), shape (P, n) [rad per path unit³].

        Raises
        ------
        InvalidInputError
            When the path's evaluator has no order 3 (a user's ``evaluate`` that stops at q″).
        """
        try:
            return self._eval(s, 3)
        except (IndexError, KeyError, NotImplementedError, ValueError) as exc:
            raise InvalidInputError(
                "path", self.name, f"its evaluator gives no third derivative q‴ (order 3): {exc}"
            ) from exc

    def derivatives(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q′, q″) at ``s``, each of shape (P, n): one pass for a spline path, three calls otherwise."""
        if isinstance(self.evaluate, SplineEvaluator):
            arr = np.ascontiguousarray(np.atleast_1d(np.asarray(s, dtype=float)))
            return self.evaluate.all(arr)
        return self.q(s), self.dq(s), self.ddq(s)

    @property
    def length(self) -> float:
        """s_end − s_start, in path units."""
        return float(self.s_end - self.s_start)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_waypoints(cls, s: np.ndarray, q: np.ndarray, name: str = "waypoints") -> JointPath:
        """A cubic spline through waypoints (not-a-knot ends, as toppra's ``SplineInterpolator``).

        Parameters
        ----------
        s : ndarray, shape (W,)
            Strictly increasing path coordinates of the waypoints.
        q : ndarray, shape (W, n)
            Joint positions at the waypoints [rad].
        """
        if not isinstance(name, str):
            raise InvalidInputError("name", name, f"must be a string, not {type(name).__name__}")
        s = real_array("s", s).reshape(-1)
        q = real_array("q", q)
        if q.ndim == 0:
            raise InvalidInputError("q", q.tolist(), "need one row of joint values per waypoint")
        if q.ndim == 1:
            q = q[:, None]
        if q.ndim != 2 or q.shape[0] != s.shape[0]:
            raise InvalidInputError("q", q.shape, f"need one row of joint values per s value ({s.shape[0]})")
        if s.shape[0] < 2:
            raise InvalidInputError("s", s.tolist(), "need at least 2 waypoints")
        if not np.isfinite(s).all():
            raise InvalidInputError("s", s.tolist(), "contains NaN or inf")
        bad_q = np.argwhere(~np.isfinite(q))
        if bad_q.size:
            i, j = (int(v) for v in bad_q[0])
            raise InvalidInputError(f"q[{i}, {j}]", float(q[i, j]), "waypoints contain NaN or inf")
        steps = np.diff(s)
        if (steps <= 0).any():
            i = int(np.flatnonzero(steps <= 0)[0])
            raise InvalidInputError(
                "s", (float(s[i]), float(s[i + 1])), f"must be strictly increasing (rows {i} and {i + 1})"
            )
        span = float(s[-1] - s[0])
        if not (S_SPAN_MIN <= span <= S_SPAN_MAX) or float(np.abs(s).max()) > S_SPAN_MAX:
            raise InvalidInputError(
                "s",
                (float(s[0]), float(s[-1])),
                f"the path coordinate must span {S_SPAN_MIN:g} to {S_SPAN_MAX:g} (and |s| <= {S_SPAN_MAX:g});"
                " rescale s",
            )
        coefficients = cubic_coefficients(s, q)
        if not np.isfinite(coefficients).all():
            raise InvalidInputError(
                "s",
                (float(s[0]), float(s[-1])),
                "the spline through the waypoints overflows (s spans too many orders of magnitude); rescale s",
            )
        return cls(
            SplineEvaluator(s, coefficients), float(s[0]), float(s[-1]), q.shape[1], name, breakpoints=s[1:-1].copy()
        )

    @classmethod
    def from_callable(
        cls,
        q: PathFunction,
        dq: PathFunction,
        ddq: PathFunction,
        s_range: tuple[float, float],
        name: str = "callable",
        breakpoints: Sequence[float] | np.ndarray = (),
    ) -> JointPath:
        """A path given by three vectorised callables: q(s), q′(s) = dq/ds and q″(s) = d²q/ds².

        Parameters
        ----------
        q, dq, ddq : callable
            Each maps s of shape (P,) [path units] to an array of shape (P, n): q [rad], q′ [rad per path unit],
            q″ [rad per path unit²]. They must be exact derivatives of each other (the dynamics use q′ and q″ as
            given; nothing is differentiated numerically).
        s_range : (float, float)
            (s_start, s_end), finite, s_end > s_start.
        name : str
            Label for reports.
        breakpoints : sequence of float, shape (B,)
            Where q″ has kinks (knots of a piecewise polynomial), for the continuous-time check.

        Every evaluation is checked: a wrong shape or a NaN/inf raises :class:`InvalidInputError` naming ``q``,
        ``dq`` or ``ddq`` and the s; all three are tried at s_start, the middle and s_end here.
        """
        if not isinstance(name, str):
            raise InvalidInputError("name", name, f"must be a string, not {type(name).__name__}")
        s_start, s_end = path_range(s_range, "s_range")
        evaluate = checked_evaluator((q, dq, ddq), s_start, s_end, "{label}(s)")
        knots = checked_breakpoints(breakpoints, s_start, s_end)
        return cls(evaluate, s_start, s_end, evaluate.dof, name, breakpoints=knots)

    @classmethod
    def from_toppra(
        cls, path: object, name: str = "toppra", breakpoints: Sequence[float] | np.ndarray = ()
    ) -> JointPath:
        """A path that evaluates any object with toppra's path protocol, unchanged (e.g. ``SplineInterpolator``).

        Parameters
        ----------
        path : object
            Callable as ``path(s, order)`` (order 0, 1, 2; s of shape (P,) → shape (P, n), or (P,) for one
            joint), with ``path_interval`` = (s_start, s_end); its ``dof`` is checked when it has one.
        name : str
            Label for reports.
        breakpoints : sequence of float, shape (B,)
            Kinks of q″ besides the interior positions of ``path.waypoints``, which are taken when the object
            has toppra's (positions, values) pair there (a ``SplineInterpolator``'s knots).

        Outputs are checked as in :meth:`from_callable` (errors name ``q``, ``dq`` or ``ddq``, the call and s).
        """
        if not isinstance(name, str):
            raise InvalidInputError("name", name, f"must be a string, not {type(name).__name__}")
        source = toppra_source(path)
        knots = np.union1d(source.breakpoints, checked_breakpoints(breakpoints, source.s_start, source.s_end))
        return cls(source.evaluate, source.s_start, source.s_end, source.dof, name, breakpoints=knots)

    @classmethod
    def from_csv(cls, path: str | Path, dof: int | None = None) -> JointPath:
        """Read waypoints from a CSV with header ``s,q1,…,qn``; ``dof`` checks the column count."""
        path = Path(path)
        if path.is_dir():
            raise InvalidInputError("waypoints", str(path), "is a folder, not a CSV file")
        if not path.is_file():
            raise InvalidInputError("waypoints", str(path), "CSV file not found")
        try:
            text = path.read_text(encoding="utf-8-sig")  # a spreadsheet's UTF-8 byte-order mark is skipped
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidInputError("waypoints", str(path), f"unreadable: {exc}") from exc
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if not lines:
            raise InvalidInputError("waypoints", str(path), "CSV is empty")
        header = [h.strip() for h in lines[0].split(",")]
        if len(header) < 2 or header[0] != "s":
            raise InvalidInputError("waypoints", str(path), f"header must be 's,q1,...,qn', got {lines[0]!r}")
        rows = []
        for lineno, line in enumerate(lines[1:], start=2):
            cells = line.split(",")
            if len(cells) != len(header):
                raise InvalidInputError(
                    "waypoints", f"{path}:{lineno}", f"expected {len(header)} columns, got {len(cells)}"
                )
            try:
                rows.append([float(c) for c in cells])
            except ValueError as exc:
                raise InvalidInputError("waypoints", f"{path}:{lineno}", f"not a number: {exc}") from exc
        data = np.asarray(rows, dtype=float).reshape(-1, len(header))
        if dof is not None and data.shape[1] - 1 != dof:
            raise InvalidInputError(
                "waypoints", str(path), f"has {data.shape[1] - 1} joint columns but the robot has {dof} joints"
            )
        return cls.from_waypoints(data[:, 0], data[:, 1:], name=path.stem)

    @classmethod
    def two_link_circle(
        cls,
        center: tuple[float, float] = (0.0, 1.0),
        radius: float = 0.5,
        lengths: tuple[float, float] = (1.0, 1.0),
    ) -> JointPath:
        """The seed's circle (§4) for the planar two-link arm, by analytic inverse kinematics.

        The end effector runs once round the circle of ``radius`` [m] about ``center`` [m], starting at its
        leftmost point and counter-clockwise. s is arc length [m], s ∈ [0, 2π·radius]. The elbow branch is
        q2 ≥ 0. Derivatives come through the analytic Jacobian J: q′ = J⁻¹p′ and q″ = J⁻¹(p″ − J̇q′).
        """
        cx, cy = center
        l1, l2 = lengths
        r = float(radius)

        def evaluate(s: np.ndarray, order: int) -> np.ndarray:
            theta = np.pi + s / r
            x = cx + r * np.cos(theta)
            y = cy + r * np.sin(theta)
            d = (x**2 + y**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
            if np.any(np.abs(d) > 1.0):
                raise InvalidInputError("path", "circle", "circle leaves the two-link workspace")
            q2 = np.arctan2(np.sqrt(1.0 - d**2), d)
            q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
            if order == 0:
                return np.stack([q1, q2], axis=1)
            s1, c1 = np.sin(q1), np.cos(q1)
            s12, c12 = np.sin(q1 + q2), np.cos(q1 + q2)
            # J = dp/dq
            j11, j12 = -l1 * s1 - l2 * s12, -l2 * s12
            j21, j22 = l1 * c1 + l2 * c12, l2 * c12
            det = j11 * j22 - j12 * j21  # = l1 l2 sin(q2)
            dx, dy = -np.sin(theta), np.cos(theta)  # p' (unit speed)
            dq1 = (j22 * dx - j12 * dy) / det
            dq2 = (-j21 * dx + j11 * dy) / det
            if order == 1:
                return np.stack([dq1, dq2], axis=1)
            ddx, ddy = -np.cos(theta) / r, -np.sin(theta) / r  # p''
            w12 = dq1 + dq2
            hx = -l1 * c1 * dq1**2 - l2 * c12 * w12**2  # J̇ q'
            hy = -l1 * s1 * dq1**2 - l2 * s12 * w12**2
            rx, ry = ddx - hx, ddy - hy
            ddq1 = (j22 * rx - j12 * ry) / det
            ddq2 = (-j21 * rx + j11 * ry) / det
            if order == 2:
                return np.stack([ddq1, ddq2], axis=1)
            # absolute link angles θ1 = q1, θ2 = q1 + q2: p = l1 e(θ1) + l2 e(θ2) with e(θ) = (cos θ, sin θ), so
            # p‴ = Σ l_i (θ_i‴ e⊥_i − 3θ_i′θ_i″ e_i − θ_i′³ e⊥_i), e⊥ = (−sin θ, cos θ): solve for θ‴ with J
            w12dd = ddq1 + ddq2
            dddx, dddy = np.sin(theta) / r**2, -np.cos(theta) / r**2  # p‴
            rx3 = dddx + l1 * (3 * dq1 * ddq1 * c1 - dq1**3 * s1) + l2 * (3 * w12 * w12dd * c12 - w12**3 * s12)
            ry3 = dddy + l1 * (3 * dq1 * ddq1 * s1 + dq1**3 * c1) + l2 * (3 * w12 * w12dd * s12 + w12**3 * c12)
            dddq1 = (j22 * rx3 - j12 * ry3) / det
            dddq2 = (-j21 * rx3 + j11 * ry3) / det
            return np.stack([dddq1, dddq2], axis=1)

        return cls(evaluate, 0.0, 2.0 * np.pi * r, 2, "circle")

    @classmethod
    def from_spec(
        cls, spec: str, dof: int, lower: np.ndarray | None = None, upper: np.ndarray | None = None
    ) -> JointPath:
        """The path named by a CLI / suite spec: ``circle``, ``waypoints:CSV`` or ``random:SEED``.

        ``lower``/``upper`` (shape (n,)) bound the random waypoints (default ±1 rad); ``dof`` checks the robot.
        """
        if spec == "circle":
            if dof != 2:
                raise InvalidInputError("path", spec, f"the circle is for the two-link robot, not {dof} joints")
            return cls.two_link_circle()
        if spec.startswith("waypoints:"):
            return cls.from_csv(spec[len("waypoints:") :], dof=dof)
        if spec.startswith("random:"):
            try:
                seed = int(spec[len("random:") :])
            except ValueError:
                raise InvalidInputError("path", spec, "random:SEED needs an integer seed") from None
            if seed < 0:
                raise InvalidInputError("path", spec, "random:SEED needs a seed >= 0")
            return cls.random_waypoints(dof, seed=seed, lower=lower, upper=upper)
        raise InvalidInputError("path", spec, f"unknown path; valid: {', '.join(PATH_SPECS)}")

    @classmethod
    def random_waypoints(
        cls,
        dof: int,
        n_waypoints: int = 6,
        seed: int = 0,
        amplitude: float = 1.0,
        lower: np.ndarray | None = None,
        upper: np.ndarray | None = None,
    ) -> JointPath:
        """A seeded random spline path: ``n_waypoints`` uniform in ±``amplitude`` rad (or [lower, upper]),
        with s the cumulative joint-space chord length normalised to [0, 1]."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InvalidInputError("seed", seed, "must be an integer >= 0")
        dof = integer("dof", dof, minimum=1)
        n_waypoints = integer("n_waypoints", n_waypoints, minimum=2)
        amplitude = real("amplitude", amplitude, positive=True)
        rng = np.random.default_rng(seed)
        lo = -amplitude * np.ones(dof) if lower is None else real_array("lower", lower)
        hi = amplitude * np.ones(dof) if upper is None else real_array("upper", upper)
        for label, bound in (("lower", lo), ("upper", hi)):
            if bound.ndim > 1 or bound.size not in (1, dof) or not np.isfinite(bound).all():
                raise InvalidInputError(label, bound.tolist(), f"must be finite, one value or {dof} (one per joint)")
        if not (lo < hi).all():
            raise InvalidInputError("lower", (lo.tolist(), hi.tolist()), "must be < upper")
        q = rng.uniform(lo, hi, size=(n_waypoints, dof))
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
        return cls.from_waypoints(chord / chord[-1], q, name=f"random{seed}")
