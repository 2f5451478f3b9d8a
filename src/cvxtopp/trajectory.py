"""The continuous trajectory of a profile: q(t), q̇(t), q̈(t) and τ(t) at any time t ∈ [0, T].

The time law is the profile's (docs/design.md, Math): on interval k, s̈ = a_k is constant, so with τ' = t − t_k
the time since the interval's start,

    ṡ(t) = ṡ_k + a_k τ',  s(t) = s_k + ṡ_k τ' + a_k τ'²/2,

exactly (b = ṡ² is linear in s). The joints follow the path: q̇ = q′(s)ṡ, q̈ = q′(s)s̈ + q″(s)ṡ², and the torque
is re-evaluated by the robot's inverse dynamics plus the friction model (f_c·sign(q̇) + K_v·q̇), independently of
the linear model the formulations use. At a grid time t_k, s̈ takes the value of the interval that starts there
(a_k; at T, a_{N−1}), so q̈ is right-continuous.

:class:`Trajectory` answers toppra's trajectory protocol (``traj(t, order)``, ``eval``/``evald``/``evaldd``,
``duration``, ``path_interval``, ``dof``; Pham & Pham 2018, https://github.com/hungpham2511/toppra) and
scipy's ``derivative(k)`` (k = 0, 1, 2; no third derivative: q‴ is not part of a path).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .errors import InvalidInputError
from .path import JointPath
from .robot import Robot
from .samples import Samples

if TYPE_CHECKING:
    from .result import Profile

__all__ = ["Trajectory", "Derivative", "MAX_SAMPLES"]

#: the most samples :meth:`Trajectory.sample` returns (about 0.5 GB for a 6-joint arm)
MAX_SAMPLES = 5_000_000
#: a sampling period is accepted when T/dt is this close to an integer count of periods (no extra last sample)
PERIOD_SLACK = 1e-9
#: the final sample T is appended when it lies more than this beyond the last multiple of dt [s]
FINAL_GAP = 1e-12


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The time law of ``profile`` along ``path``, executed by ``robot``: evaluable at any t ∈ [0, T].

    Attributes
    ----------
    robot : Robot
        Inverse dynamics and friction for τ(t).
    path : JointPath
        q(s), q′(s), q″(s).
    profile : Profile
        The time law on its grid (s, b = ṡ², a = s̈); the grid must lie within the path's range.

    Examples
    --------
    >>> traj = result.trajectory()                      # doctest: +SKIP
    >>> traj(0.5), traj(t, 1), traj.derivative(2)(t)    # q(0.5 s) (n,), q̇ (P, n), q̈ (P, n)  # doctest: +SKIP
    >>> traj.sample(1e-3).to_csv("traj.csv")            # doctest: +SKIP
    """

    robot: Robot
    path: JointPath
    profile: Profile
    _times: np.ndarray = field(init=False, repr=False)
    #: whether s̈(t) is continuous (False here: s̈ is constant on each interval and steps at the nodes)
    continuous_acceleration: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if not isinstance(self.robot, Robot):
            raise InvalidInputError("robot", self.robot, f"must be a Robot, not {type(self.robot).__name__}")
        if not isinstance(self.path, JointPath):
            raise InvalidInputError("path", self.path, f"must be a JointPath, not {type(self.path).__name__}")
        arrays = [getattr(self.profile, name, None) for name in ("s", "b", "a")]
        if not all(isinstance(v, np.ndarray) for v in arrays) or not callable(getattr(self.profile, "times", None)):
            raise InvalidInputError("profile", type(self.profile).__name__, "must be a cvxtopp Profile")
        if self.path.dof != self.robot.dof:
            raise InvalidInputError(
                "path", self.path.name, f"has {self.path.dof} joints but robot {self.robot.name!r} has {self.robot.dof}"
            )
        s = self.profile.s
        slack = 1e-9 * max(1.0, abs(self.path.length))
        if s[0] < self.path.s_start - slack or s[-1] > self.path.s_end + slack:
            where = f"outside the path range [{self.path.s_start}, {self.path.s_end}]"
            raise InvalidInputError("profile", (float(s[0]), float(s[-1])), where)
        times = self.profile.times()
        if not np.isfinite(times[-1]):
            raise InvalidInputError("profile", "b", "an interval has ṡ = 0 at both ends: infinite duration")
        object.__setattr__(self, "_times", times)

    # ------------------------------------------------------------------ toppra's protocol
    @property
    def duration(self) -> float:
        """T [s], the exact Σ_k 2Δ_k/(√b_k + √b_{k+1}) of the profile."""
        return float(self._times[-1])

    @property
    def path_interval(self) -> np.ndarray:
        """[0, T] [s], shape (2,)."""
        return np.array([0.0, self.duration])

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return self.path.dof

    def __call__(self, t: float | np.ndarray, order: int = 0) -> np.ndarray:
        """q(t) (``order`` 0), q̇(t) (1) or q̈(t) (2): shape (n,) for a number t, (P, n) for t of shape (P,).

        Units: rad, rad/s, rad/s² (m for a prismatic joint). ``t`` must lie in [0, T] [s].
        """
        if isinstance(order, (bool, np.bool_)) or not isinstance(order, numbers.Integral) or order not in (0, 1, 2):
            raise InvalidInputError("order", order, "must be 0 (q), 1 (q̇) or 2 (q̈)")
        times, scalar = self._check_times(t)
        out = self._joints(times)[int(order)]
        return out[0] if scalar else out

    def eval(self, t: float | np.ndarray) -> np.ndarray:
        """q(t) [rad] (toppra's name)."""
        return self(t, 0)

    def evald(self, t: float | np.ndarray) -> np.ndarray:
        """q̇(t) [rad/s] (toppra's name)."""
        return self(t, 1)

    def evaldd(self, t: float | np.ndarray) -> np.ndarray:
        """q̈(t) [rad/s²] (toppra's name)."""
        return self(t, 2)

    def derivative(self, k: int = 1) -> Derivative:
        """The k-th time derivative of q as a callable of t (k = 0: q itself, 1: q̇, 2: q̈)."""
        return Derivative(self, 0).derivative(k)

    def torque(self, t: float | np.ndarray) -> np.ndarray:
        """τ(t) = RNEA(q, q̇, q̈) + f_c·sign(q̇) + K_v·q̇ [N·m]: shape (n,) for a number t, (P, n) for (P,)."""
        times, scalar = self._check_times(t)
        q, dq, ddq = self._joints(times)
        tau = self.robot.inverse_dynamics(q, dq, ddq) + self.robot.friction_torque(dq)
        return tau[0] if scalar else tau

    # ------------------------------------------------------------------ samples
    def at(self, t: float | np.ndarray) -> Samples:
        """Every quantity (s, ṡ, s̈, q, q̇, q̈, τ) at the times ``t`` [s], shape (P,) (a number gives P = 1)."""
        times, _ = self._check_times(t)
        return self._samples(times)

    def sample(self, dt: float = 1e-3) -> Samples:
        """Samples every ``dt`` seconds from t = 0; the final time T is always included.

        Parameters
        ----------
        dt : float
            Sampling period [s], finite and > 0; at most :data:`MAX_SAMPLES` samples.

        Returns
        -------
        Samples
            At t = 0, dt, 2dt, …, and T (T − k·dt ≤ 1e-12 s replaces the last multiple instead).
        """
        if isinstance(dt, np.ndarray) and dt.ndim == 0:
            dt = dt[()]
        if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real):
            raise InvalidInputError("dt", dt, f"sampling period must be a real number [s], not {type(dt).__name__}")
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidInputError("dt", dt, "sampling period must be finite and > 0")
        dt = float(dt)
        T = self.duration
        periods = np.floor(T / dt + PERIOD_SLACK)  # a float: T/dt may be inf for a subnormal dt
        if not periods <= MAX_SAMPLES:
            raise InvalidInputError("dt", dt, f"would give {periods:.3g} samples for T={T:.6g} s; use a larger dt")
        count = int(periods)
        t = np.arange(count + 1) * dt
        if T - count * dt > FINAL_GAP:
            t = np.append(t, T)
        t[-1] = T
        return self._samples(t)

    # ------------------------------------------------------------------ internals
    def _check_times(self, t: float | np.ndarray) -> tuple[np.ndarray, bool]:
        """``t`` as a float array of shape (P,) within [0, T], and whether it was a number."""
        raw = np.asarray(t)
        if raw.dtype.kind not in "iuf" or raw.ndim > 1:  # not bool, complex, strings or ragged lists
            raise InvalidInputError("t", t, "must be a real number or a 1-D array of times [s]")
        arr = raw.astype(float)
        flat = np.atleast_1d(arr)
        outside = np.flatnonzero(~((flat >= 0.0) & (flat <= self.duration)))
        if outside.size:
            i = int(outside[0])
            raise InvalidInputError(
                "t", float(flat[i]), f"time {i} of {flat.size} is outside [0, T] = [0, {self.duration:.12g}] s"
            )
        return flat, arr.ndim == 0

    def _time_law(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, ṡ, s̈) at the times ``t`` (P,), exact for constant s̈ per interval."""
        profile = self.profile
        k = np.clip(np.searchsorted(self._times, t, side="right") - 1, 0, profile.a.shape[0] - 1)
        since = t - self._times[k]
        a = profile.a[k]
        sd0 = profile.sd[k]
        sd = np.maximum(sd0 + a * since, 0.0)
        s = np.clip(profile.s[k] + sd0 * since + 0.5 * a * since**2, profile.s[0], profile.s[-1])
        s[t == self.duration] = profile.s[-1]
        return s, sd, a

    def _joints(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) at the times ``t`` (P,), each (P, n)."""
        s, sd, sdd = self._time_law(t)
        return self._joints_at(s, sd, sdd)

    def _joints_at(self, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, dqs, ddqs = self.path.derivatives(s)
        return q, dqs * sd[:, None], dqs * sdd[:, None] + ddqs * (sd**2)[:, None]

    def _samples(self, t: np.ndarray) -> Samples:
        s, sd, sdd = self._time_law(t)
        q, dq, ddq = self._joints_at(s, sd, sdd)
        tau = self.robot.inverse_dynamics(q, dq, ddq) + self.robot.friction_torque(dq)
        return Samples(t=t, s=s, sd=sd, sdd=sdd, q=q, dq=dq, ddq=ddq, tau=tau, joint_names=self.robot.joint_names)


@dataclass(frozen=True)
class Derivative:
    """The ``order``-th time derivative of a trajectory's q, as a callable of t (see :meth:`Trajectory.derivative`).

    Attributes
    ----------
    trajectory : Trajectory
    order : int
        0 (q [rad]), 1 (q̇ [rad/s]) or 2 (q̈ [rad/s²]).
    """

    trajectory: Trajectory
    order: int

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """The derivative at ``t`` [s]: shape (n,) for a number, (P, n) for an array of shape (P,)."""
        return self.trajectory(t, self.order)

    def derivative(self, k: int = 1) -> Derivative:
        """The k-th time derivative of this one (the total order at most 2)."""
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, numbers.Integral) or k < 0:
            raise InvalidInputError("k", k, "must be an integer >= 0")
        if self.order + int(k) > 2:
            raise InvalidInputError(
                "k", k, f"derivative of order {self.order + int(k)}: only q, q̇ and q̈ are defined (order <= 2)"
            )
        return Derivative(self.trajectory, self.order + int(k))
