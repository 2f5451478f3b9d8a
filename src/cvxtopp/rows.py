"""The normalised limit rows and the interior points of the certificate, and how the rows are built.

Every limit is a normalised row  lo ≤ F·a + G·b̂ + H·√(b̂ + E·a) ≤ hi  at a constraint point, written on that
point's pair (a_k, b̂_k) (:class:`ConstraintRows`, docs/design.md "Limits as rows"). E = 2(θ − w1)Δ_k moves the
√ argument to the row's own point s_k + θΔ_k, and is 0 for the scheme's own point:

* torque:  (τ_lower − g − τ_c) ≤ m·a + c·b̂ + K_v q′·√b̂ ≤ (τ_upper − g − τ_c), divided by τmax_j;
* acceleration: −α_j ≤ q′_j·a + q″_j·b̂ ≤ α_j, divided by α_j (rows only for finite α_j);
* velocity (interior points only; at the grid points it is the bound ``b_upper``): q′_j(s)²·b(s)/v_j² ≤ 1,
  and the same for the end-effector speed of a :class:`~cvxtopp.constraints.CartesianSpeed`,
  ‖J_v(q)q′(s)‖²·b(s)/v_max² ≤ 1;
* user rows (:class:`~cvxtopp.constraints.UserRows`): the function's rows, divided by its ``scale``.

:class:`InteriorPoints` are the points s_k + θΔ_k inside the intervals where the exchange rounds of
:mod:`cvxtopp.certify` add a row of one limit channel; :func:`interior_rows` writes them as one block.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .constraints import CartesianSpeed, frame_speed, user_row_values
from .dynamics import PathCoefficients, path_coefficients
from .errors import InvalidInputError

if TYPE_CHECKING:
    from .problem import Problem

__all__ = [
    "ConstraintRows",
    "InteriorPoints",
    "constraint_rows",
    "coulomb_shift",
    "interior_rows",
    "point_rows",
    "stack_rows",
    "trivial_rows",
]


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
        The limit each row was divided by (τmax_j, α_j, v_j, a frame's v_max or a user row's scale).
    kind : tuple of str, length r
        ``"torque"``, ``"acceleration"``, ``"velocity"``, ``"ee-speed"`` or ``"user"`` for each row;
        ``"interior"`` for the columns of interior points, which hold rows of any channel (joint −1).
    joint : ndarray of int, shape (r,)
        Joint index of each row (−1 for the rows of :attr:`Problem.constraints`).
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


def stack_rows(*blocks: ConstraintRows) -> ConstraintRows:
    """The rows of several blocks side by side (same N)."""
    return ConstraintRows(
        **{name: np.hstack([getattr(b, name) for b in blocks]) for name in ("F", "G", "H", "lo", "hi", "E")},
        scale=np.concatenate([b.scale for b in blocks]),
        kind=tuple(k for b in blocks for k in b.kind),
        joint=np.concatenate([b.joint for b in blocks]),
    )


def trivial_rows(N: int, c: int) -> ConstraintRows:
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


def coulomb_shift(
    problem: Problem, nodes: PathCoefficients, points: PathCoefficients, stage: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-point (upper, lower) friction shifts τ_c to subtract from the torque band, shape (P, n).

    ``stage`` (P,) is the interval of each point; the conservative convention looks at its end nodes.
    """
    fc = problem.robot.coulomb[None, :]
    sign = np.sign(points.dq)
    if problem.coulomb_convention == "toppra":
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


def point_rows(
    problem: Problem,
    nodes: PathCoefficients,
    points: PathCoefficients,
    stage: np.ndarray,
    E: np.ndarray,
    velocity: bool,
) -> ConstraintRows:
    """Rows of every channel at ``points`` (P of them, on intervals ``stage``), written on (a_k, b̂_k).

    E (P,) places each point: its b(s) = b̂ + E·a, so F = F(s) + E·G(s). Velocity rows (of the joints and of
    the :class:`~cvxtopp.constraints.CartesianSpeed` frames) only when asked; the columns are in the order of
    :attr:`Problem.channels` (without the velocity channels when not asked).
    """
    robot = problem.robot
    n, P = robot.dof, points.s.shape[0]
    scale_t = robot.torque_scale
    up_shift, lo_shift = coulomb_shift(problem, nodes, points, stage)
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
    for block in constraint_rows(problem, points, velocity):
        for out, value in zip((F, G, H, lo, hi), block[:5], strict=True):
            out.append(value)
        width = block[0].shape[1]
        kind += [block[5]] * width
        joints += [-1] * width
        scales += [block[6]] * width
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


def constraint_rows(
    problem: Problem, points: PathCoefficients, velocity: bool
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, str, float]]:
    """(F, G, H, lo, hi, kind, scale) of each of ``problem.constraints`` at ``points``, normalised, (P, r) each.

    A :class:`~cvxtopp.constraints.CartesianSpeed` is the row ‖J_v q′‖²·b/v_max² ≤ 1 (only with ``velocity``:
    at the grid points it is part of ``b_upper``); a :class:`~cvxtopp.constraints.UserRows` is its function's
    rows, which must have as many columns as :attr:`Problem.extra_columns` gave it.
    """
    P = points.s.shape[0]
    out = []
    for i, item in enumerate(problem.constraints):
        if isinstance(item, CartesianSpeed):
            if velocity:
                speed = frame_speed(problem.robot, item.frame, points.q, points.dq)
                zero = np.zeros((P, 1))
                G = ((speed / item.limit) ** 2)[:, None]
                out.append((zero, G, zero, -np.ones((P, 1)), np.ones((P, 1)), item.kind, float(item.limit)))
            continue
        F, G, H, lo, hi = user_row_values(item, i, points.s, points.q, points.dq, points.ddq)
        width = sum(1 for owner, _ in problem.extra_columns if owner == i)
        if F.shape[1] != width:
            raise InvalidInputError(
                f"constraints[{i}]", item.name, f"the row function returned {F.shape[1]} rows here and {width} before"
            )
        out.append((F, G, H, lo, hi, item.kind, float(item.scale)))
    return out


def interior_rows(problem: Problem, nodes: PathCoefficients) -> ConstraintRows:
    """The rows of :attr:`interior`: one block, a column per point of the busiest stage."""
    pts = problem.interior
    N = problem.N
    if pts.stage.min() < 0 or pts.stage.max() >= N:
        raise InvalidInputError("interior.stage", int(pts.stage.max()), f"interval index outside 0…{N - 1}")
    channels = problem.channels
    if pts.channel.min() < 0 or pts.channel.max() >= len(channels):
        raise InvalidInputError("interior.channel", int(pts.channel.max()), f"channel outside 0…{len(channels) - 1}")
    s_pt = problem.s[pts.stage] + pts.theta * np.diff(problem.s)[pts.stage]
    unique_s, inverse = np.unique(s_pt, return_inverse=True)
    coeffs = path_coefficients(problem.robot, problem.path, unique_s)
    w1 = problem.weights[1]
    # column of each point: its rank among the points of its stage (so the block is as narrow as the
    # busiest stage); a column mixes channels, so its kind is "interior" and its joint −1
    order = np.lexsort((pts.theta, pts.channel, pts.stage))
    st_sorted = pts.stage[order]
    first = np.r_[True, st_sorted[1:] != st_sorted[:-1]]
    run_start = np.maximum.accumulate(np.where(first, np.arange(st_sorted.size), 0))
    column = np.empty(st_sorted.size, dtype=int)
    column[order] = np.arange(st_sorted.size) - run_start
    width = int(column.max()) + 1
    E = 2.0 * (pts.theta - w1) * np.diff(problem.s)[pts.stage]
    # columns in the order of ``channels``
    full = point_rows(problem, nodes, coeffs.take(inverse), pts.stage, E, velocity=True)
    block = trivial_rows(N, width)
    every = np.arange(len(pts))
    for name in ("F", "G", "H", "lo", "hi", "E"):
        getattr(block, name)[pts.stage, column] = getattr(full, name)[every, pts.channel]
    return block
