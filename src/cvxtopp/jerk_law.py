"""The jerk-limited time law: s̈ continuous and piecewise linear in s, its time mapping and its dense check.

A time law with one s̈ per interval (:class:`cvxtopp.result.Profile`) has an impulsive s⃛ at every node, so
its joint jerk q⃛ = q′s⃛ + 3q″ṡs̈ + q‴ṡ³ is unbounded. :class:`JerkLaw` keeps s̈ continuous instead, the
representation of copp-py's third-order solvers (Wang et al., "Online time-optimal trajectory planning along
parametric toolpaths with strict constraint satisfaction and certifiable feasibility guarantee", IJMTM 215,
2026):

* on a regular interval k, x = s − s_k ∈ [0, Δ_k]: s̈(x) = a_k + c_k x with c_k = (a_{k+1} − a_k)/Δ_k and
  b(x) = ṡ² = b_k + 2a_k x + c_k x², so b_{k+1} = b_k + Δ_k(a_k + a_{k+1}); then s⃛ = ṡ·ds̈/ds = √b·c_k and
  q⃛_j = √b·(q′_j c_k + 3q″_j s̈ + q‴_j b);
* the first and the last interval (the law is rest to rest) are constant-s⃛ blocks, s − s_0 = C t³ (and its
  mirror at the end): b(x) = b_1 (x/Δ_0)^{4/3}, s̈(x) = a_1 (x/Δ_0)^{1/3} with b_1 = 1.5·Δ_0·a_1, s⃛ = 6C and
  C = b_1^{3/2}/(27Δ_0²), so q⃛_j = C(6q′_j + 54x q″_j + 27x² q‴_j); the block takes 3Δ_0/√b_1.

:func:`check_law` is the dense check of such a law: joint jerk, torque (RNEA with Coulomb friction), joint
velocity and acceleration at :data:`CHECK_POINTS` points per interval and on both sides of every path
breakpoint (where a spline's q‴ jumps), each (interval, channel) near its limit refined to its local maximum by
golden-section steps. It reads the robot, the path and the law, never the rows a
formulation solved.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .errors import InvalidInputError
from .problem import Problem
from .trajectory import Trajectory

__all__ = [
    "JerkLaw",
    "LawCheck",
    "check_law",
    "knot_points",
    "law_state",
    "joint_jerk",
    "LawTrajectory",
    "CHECK_POINTS",
    "CHECK_LIMIT",
]

#: samples per interval of the dense check (both ends included)
CHECK_POINTS = 33
#: a law passes the check when no channel exceeds its limit by more than this, relative
CHECK_LIMIT = 1e-6
#: (interval, channel) maxima within this of the limit are refined by golden-section steps
REFINE_BAND = 1e-2
REFINE_STEPS = 20
#: the points beside a path breakpoint are this fraction of their interval away from it
KNOT_SIDE = 1e-9
#: Gauss–Legendre nodes of the time integral over a regular interval
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


@dataclass(frozen=True, eq=False)
class JerkLaw:
    """A rest-to-rest time law with continuous s̈ (see the module docstring).

    Attributes
    ----------
    s : ndarray, shape (N+1,)
        Grid [path units], N ≥ 3.
    b : ndarray, shape (N+1,)
        ṡ² at the nodes [(path units/s)²]; b_0 = b_N = 0.
    sdd : ndarray, shape (N+1,)
        s̈ at the nodes [path units/s²]; s̈_0 = s̈_N = 0.
    """

    s: np.ndarray
    b: np.ndarray
    sdd: np.ndarray

    def __post_init__(self) -> None:
        s, b, a = (np.asarray(v, dtype=float).reshape(-1) for v in (self.s, self.b, self.sdd))
        if s.shape[0] < 4 or b.shape != s.shape or a.shape != s.shape:
            raise InvalidInputError(
                "law", (s.shape, b.shape, a.shape), "need s, b and sdd of the same shape (N+1,), N >= 3"
            )
        if not (np.isfinite(b).all() and np.isfinite(a).all()):
            raise InvalidInputError("law", "b/sdd", "contains NaN or inf")
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "sdd", a)

    @classmethod
    def consistent(cls, s: np.ndarray, sdd: np.ndarray) -> JerkLaw:
        """The law whose node b follows exactly from the node s̈ (a solver meets its equalities only to its tolerance).

        b_1 = 1.5Δ_0 a_1, b_{k+1} = b_k + Δ_k(a_k + a_{k+1}) for the regular intervals, and a_{N−1} chosen so
        that the end block holds exactly, b_{N−1} = −1.5Δ_{N−1} a_{N−1}.

        Parameters
        ----------
        s : ndarray, shape (N+1,)
        sdd : ndarray, shape (N+1,)
            Node s̈ [path units/s²]; its first and last entries are ignored (0 at rest).
        """
        s = np.asarray(s, dtype=float)
        a = np.asarray(sdd, dtype=float).copy()
        h = np.diff(s)
        n = h.shape[0]
        a[0] = a[-1] = 0.0
        b = np.zeros(n + 1)
        b[1] = 1.5 * h[0] * a[1]
        for k in range(1, n - 2):
            b[k + 1] = b[k] + h[k] * (a[k] + a[k + 1])
        a[n - 1] = -(b[n - 2] + h[n - 2] * a[n - 2]) / (h[n - 2] + 1.5 * h[n - 1])
        b[n - 1] = -1.5 * h[n - 1] * a[n - 1]
        return cls(s=s, b=np.maximum(b, 0.0), sdd=a)

    @property
    def N(self) -> int:
        """Number of intervals."""
        return int(self.s.shape[0] - 1)

    def scaled(self, factor: float) -> JerkLaw:
        """The law with ṡ → factor·ṡ (time stretched by 1/factor): b and s̈ times factor²."""
        return JerkLaw(s=self.s, b=self.b * factor**2, sdd=self.sdd * factor**2)

    def interval_times(self) -> np.ndarray:
        """Exact time of each interval, shape (N,) [s]: 3Δ/√b for the end blocks, ∫dx/√b(x) (Gauss–Legendre,
        16 nodes) on the regular ones."""
        h = np.diff(self.s)
        k = np.arange(1, self.N - 1)
        out = np.empty(self.N)
        out[1:-1] = _elapsed(self, k, h[k])
        with np.errstate(divide="ignore"):
            out[0] = 3.0 * h[0] / np.sqrt(self.b[1]) if self.b[1] > 0 else np.inf
            out[-1] = 3.0 * h[-1] / np.sqrt(self.b[-2]) if self.b[-2] > 0 else np.inf
        return out

    @property
    def duration(self) -> float:
        """T [s]."""
        return float(self.interval_times().sum())

    def times(self) -> np.ndarray:
        """Time at each node, shape (N+1,) [s]; t_0 = 0."""
        return np.concatenate([[0.0], np.cumsum(self.interval_times())])

    def at_times(self, t: np.ndarray) -> np.ndarray:
        """s(t) at the times ``t`` (shape (P,), within [0, T]) [path units]."""
        t = np.asarray(t, dtype=float)
        node_t = self.times()
        h = np.diff(self.s)
        k = np.clip(np.searchsorted(node_t, t, side="right") - 1, 0, self.N - 1)
        tau = np.clip(t - node_t[k], 0.0, None)
        x = np.zeros_like(t)
        head, tail = k == 0, k == self.N - 1
        if head.any():  # t = 3Δ^{2/3} x^{1/3}/√b_1
            x[head] = (tau[head] * np.sqrt(self.b[1]) / (3.0 * h[0] ** (2.0 / 3.0))) ** 3
        if tail.any():  # time left to the end, mirrored
            left = np.clip(node_t[-1] - t[tail], 0.0, None)
            x[tail] = h[-1] - (left * np.sqrt(self.b[-2]) / (3.0 * h[-1] ** (2.0 / 3.0))) ** 3
        mid = ~(head | tail)
        if mid.any():
            x[mid] = _invert(self, k[mid], tau[mid], h[k[mid]])
        return np.clip(self.s[k] + np.clip(x, 0.0, h[k]), self.s[0], self.s[-1])


def law_state(law: JerkLaw, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(ṡ, s̈, s⃛, interval index) at the path points ``s`` (shape (P,)); a node belongs to the interval after it
    (the last node to the last interval)."""
    s = np.asarray(s, dtype=float)
    k = np.clip(np.searchsorted(law.s, s, side="right") - 1, 0, law.N - 1)
    return (*_state_in(law, k, s - law.s[k]), k)


def _state_in(law: JerkLaw, k: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ṡ, s̈, s⃛) at offset x of interval k (arrays of the same shape): the side of interval k at its nodes."""
    h = np.diff(law.s)
    hk = h[k]
    a0, a1 = law.sdd[k], law.sdd[np.minimum(k + 1, law.N)]
    c = (a1 - a0) / hk
    b = np.maximum(law.b[k] + 2.0 * a0 * x + c * x * x, 0.0)
    sd, sdd, sddd = np.sqrt(b), a0 + c * x, np.sqrt(b) * c
    for block, node, off in ((k == 0, 1, x), (k == law.N - 1, law.N - 1, hk - x)):
        if block.any():
            bn, dn = law.b[node], h[0] if node == 1 else h[-1]
            r = np.clip(off[block] / dn, 0.0, 1.0)
            cc = bn**1.5 / (27.0 * dn**2)
            sd[block] = np.sqrt(bn) * r ** (2.0 / 3.0)
            sdd[block] = law.sdd[node] * np.cbrt(r)
            sddd[block] = 6.0 * cc
    return sd, sdd, sddd


def _elapsed(law: JerkLaw, k: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∫_0^x dξ/√b(ξ) on the regular intervals k (Gauss–Legendre on [0, x])."""
    xi = 0.5 * x[:, None] * (_GL_X[None, :] + 1.0)
    a0 = law.sdd[k][:, None]
    c = ((law.sdd[k + 1] - law.sdd[k]) / np.diff(law.s)[k])[:, None]
    b = law.b[k][:, None] + 2.0 * a0 * xi + c * xi * xi
    with np.errstate(divide="ignore", invalid="ignore"):
        return 0.5 * x * (_GL_W[None, :] / np.sqrt(np.maximum(b, 0.0))).sum(axis=1)


def _invert(law: JerkLaw, k: np.ndarray, tau: np.ndarray, h: np.ndarray) -> np.ndarray:
    """x with ∫_0^x dξ/√b = tau on regular intervals k: bisection to a bracket, then Newton (dt/dx = 1/√b)."""
    lo, hi = np.zeros_like(tau), h.copy()
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        below = _elapsed(law, k, mid) < tau
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    x = 0.5 * (lo + hi)
    for _ in range(3):
        sd = _state_in(law, k, x)[0]
        x = np.clip(x + (tau - _elapsed(law, k, x)) * sd, lo, hi)
    return x


def joint_jerk(problem: Problem, law: JerkLaw, k: np.ndarray, x: np.ndarray) -> np.ndarray:
    """q⃛ at offset x of interval k (shape (P,)), shape (P, n) [rad/s³]."""
    s = law.s[k] + x
    sd, sdd, sddd = _state_in(law, k, x)
    path = problem.path
    dq, ddq, dddq = path.dq(s), path.ddq(s), path.dddq(s)
    return dq * sddd[:, None] + 3.0 * ddq * (sd * sdd)[:, None] + dddq * (sd**3)[:, None]


@dataclass(frozen=True)
class LawCheck:
    """What :func:`check_law` found: the largest relative excess per channel kind (|value|/limit − 1 for jerk,
    velocity and acceleration; the excess beyond the band over τmax for torque), negative when within.

    Attributes
    ----------
    jerk, torque, velocity, acceleration : float
        Worst relative excess of each kind (−inf for a kind without finite limits).
    ratio_jerk, ratio_torque, ratio_velocity, ratio_acceleration : float
        The largest |value|/limit (torque: of the torque beyond gravity and Coulomb friction over the room the
        band leaves), ≥ 0: the time scaling ṡ → ṡ/ratio^{1/order} that brings each kind within its limit.
    where : float
        s of the worst excess overall [path units].
    """

    jerk: float
    torque: float
    velocity: float
    acceleration: float
    ratio_jerk: float
    ratio_torque: float
    ratio_velocity: float
    ratio_acceleration: float
    where: float

    @property
    def worst(self) -> float:
        """The largest excess of any kind."""
        return max(self.jerk, self.torque, self.velocity, self.acceleration)

    @property
    def passed(self) -> bool:
        """No excess above :data:`CHECK_LIMIT`."""
        return self.worst <= CHECK_LIMIT

    def scaling(self) -> float:
        """The largest factor λ ≤ 1 for ṡ (b, s̈ by λ²) that keeps every kind within its limit at the checked
        points: jerk scales with λ³, torque beyond its rest value and acceleration with λ², velocity with λ."""
        lam = min(
            1.0,
            self.ratio_jerk ** (-1.0 / 3.0) if self.ratio_jerk > 0 else 1.0,
            self.ratio_torque**-0.5 if self.ratio_torque > 0 else 1.0,
            self.ratio_acceleration**-0.5 if self.ratio_acceleration > 0 else 1.0,
            1.0 / self.ratio_velocity if self.ratio_velocity > 0 else 1.0,
        )
        return float(lam)


def _channels(
    problem: Problem, law: JerkLaw, jerk_limits: np.ndarray, k: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Ratios at offset x of interval k, shape (P, 4n): |q⃛|/J, the torque beyond its rest value over the room the
    band leaves, |q̇|/v, |q̈|/α; and (τ, τmax) for the torque excess."""
    robot, path = problem.robot, problem.path
    s = law.s[k] + x
    sd, sdd, sddd = _state_in(law, k, x)
    q, dqs, ddqs = path.derivatives(s)
    dddqs = path.dddq(s)
    dq = dqs * sd[:, None]
    ddq = dqs * sdd[:, None] + ddqs * (sd**2)[:, None]
    jerk = dqs * sddd[:, None] + 3.0 * ddqs * (sd * sdd)[:, None] + dddqs * (sd**3)[:, None]
    gravity = robot.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))
    rest = gravity + robot.friction_torque(dq)
    moving = robot.inverse_dynamics(q, dq, ddq) - gravity
    room = np.where(moving > 0, robot.torque_upper - rest, rest - robot.torque_lower)
    with np.errstate(divide="ignore", invalid="ignore"):
        torque = np.where(room > 0, np.abs(moving) / np.where(room > 0, room, 1.0), np.where(moving != 0, np.inf, 0.0))
        return np.hstack(
            [
                np.abs(jerk) / jerk_limits,
                torque,
                np.abs(dq) / robot.velocity_limits,
                np.abs(ddq) / robot.acceleration_limits,
            ]
        ), (rest + moving, robot.torque_scale)


def _excess(
    problem: Problem, law: JerkLaw, jerk_limits: np.ndarray, k: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(relative excess, ratio) per channel at offset x of interval k, each (P, 4n); the torque excess is the
    excess beyond the band over τmax."""
    robot = problem.robot
    ratios, (tau, scale) = _channels(problem, law, jerk_limits, k, x)
    n = robot.dof
    out = ratios - 1.0
    out[:, n : 2 * n] = np.maximum(tau - robot.torque_upper, robot.torque_lower - tau) / scale
    return out, np.nan_to_num(ratios, nan=0.0)


def knot_points(s: np.ndarray, breakpoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(interval, offset) just before and just after each path breakpoint inside the grid, where q‴ of a spline
    jumps: shape (2B,) each."""
    h = np.diff(s)
    knots = np.asarray(breakpoints, dtype=float)
    knots = knots[(knots > s[0]) & (knots < s[-1])]
    k = np.clip(np.searchsorted(s, knots, side="right") - 1, 0, h.shape[0] - 1)
    off = KNOT_SIDE * h[k]
    x = np.concatenate([knots - s[k] - off, knots - s[k] + off])
    kk = np.concatenate([k, k])
    return kk, np.clip(x, 0.0, h[kk])


def check_law(problem: Problem, law: JerkLaw, jerk_limits: np.ndarray, points: int = CHECK_POINTS) -> LawCheck:
    """The dense check of ``law`` on ``problem``'s robot and path (see the module docstring).

    Parameters
    ----------
    problem : Problem
        Supplies the robot (limits, friction) and the path (q′, q″, q‴, breakpoints).
    law : JerkLaw
    jerk_limits : ndarray, shape (n,)
        |q⃛_j| ≤ J_j [rad/s³].
    points : int
        Samples per interval, both ends included; besides them both sides of every path breakpoint.

    Returns
    -------
    LawCheck
    """
    h = np.diff(law.s)
    n = problem.robot.dof
    theta = np.linspace(0.0, 1.0, points)
    k = np.repeat(np.arange(law.N), points)
    x = (h[:, None] * theta[None, :]).reshape(-1)
    excess, ratios = _excess(problem, law, jerk_limits, k, x)
    # refine each (interval, channel) whose sampled maximum is near its limit, between the samples beside it
    ex3 = excess.reshape(law.N, points, 4 * n)
    imax = ex3.argmax(axis=1)
    cand = np.argwhere(ex3.max(axis=1) > -REFINE_BAND)
    kk, ch = cand[:, 0], cand[:, 1]
    i = imax[kk, ch]
    lo, hi = h[kk] * theta[np.maximum(i - 1, 0)], h[kk] * theta[np.minimum(i + 1, points - 1)]
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    pick = np.arange(kk.size)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1 = _excess(problem, law, jerk_limits, kk, x1)[0][pick, ch]
    f2 = _excess(problem, law, jerk_limits, kk, x2)[0][pick, ch]
    for _ in range(REFINE_STEPS if kk.size else 0):  # golden section: one new point per step
        right = f1 < f2  # the maximum lies in [x1, hi]
        lo, hi = np.where(right, x1, lo), np.where(right, hi, x2)
        new = np.where(right, lo + g * (hi - lo), hi - g * (hi - lo))
        f_new = _excess(problem, law, jerk_limits, kk, new)[0][pick, ch]
        x1, f1, x2, f2 = (
            np.where(right, x2, new),
            np.where(right, f2, f_new),
            np.where(right, new, x1),
            np.where(right, f_new, f1),
        )
    kb, xb = knot_points(law.s, problem.path.breakpoints)
    kx = np.concatenate([k, kk, kb])
    xx = np.concatenate([x, np.where(f1 > f2, x1, x2), xb])
    excess, ratios = _excess(problem, law, jerk_limits, kx, xx)

    def kind(j0: int) -> tuple[float, float]:
        cols = slice(j0 * n, (j0 + 1) * n)
        return float(np.max(excess[:, cols])), float(np.max(ratios[:, cols]))

    (ej, rj), (et, rt), (ev, rv), (ea, ra) = (kind(i) for i in range(4))
    flat = int(np.argmax(excess.max(axis=1)))
    return LawCheck(ej, et, ev, ea, rj, rt, rv, ra, float(law.s[kx[flat]] + xx[flat]))


@dataclass(frozen=True, eq=False)
class LawTrajectory(Trajectory):
    """The continuous trajectory of a :class:`JerkLaw`: :class:`~cvxtopp.trajectory.Trajectory`'s evaluation
    (q, q̇, q̈ and τ at any t, ``sample(dt)``, toppra's names) on the law's own s(t), whose s̈ is continuous.

    ``profile`` is the law's nodes as a :class:`~cvxtopp.result.Profile` (b at the nodes, the interval-mean s̈);
    every time, ṡ and s̈ come from ``law``.
    """

    law: JerkLaw = field(kw_only=True)
    continuous_acceleration: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "_times", self.law.times())

    def _time_law(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self.law.at_times(t)
        s[t == self.duration] = self.law.s[-1]
        sd, sdd, _, _ = law_state(self.law, s)
        return s, sd, sdd
