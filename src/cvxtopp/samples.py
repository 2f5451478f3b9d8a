"""Time samples of a trajectory (t, s, ṡ, s̈, q, q̇, q̈, τ) and their exports: CSV and a ROS JointTrajectory JSON.

:meth:`cvxtopp.Trajectory.sample` (every dt seconds) and :meth:`cvxtopp.Trajectory.at` (at given times) make
them; both files are written atomically (:mod:`cvxtopp.files`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InvalidInputError
from .files import atomic_write_text
from .ros import NANOSECONDS, RosTrajectory

__all__ = ["Samples"]


@dataclass(frozen=True, eq=False)
class Samples:
    """Time samples; arrays of shape (P,) or (P, n).

    Attributes
    ----------
    t : [s]; s : [path units]; sd : [path units/s]; sdd : [path units/s²]
    q : [rad]; dq : [rad/s]; ddq : [rad/s²]; tau : [N·m] (RNEA + friction)
    joint_names : tuple of str, shape (n,) or ()
        The robot's joint names (the ROS export's ``joint_names``); empty means ``joint1`` … ``jointn``.
    """

    t: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    joint_names: tuple[str, ...] = field(default=())

    @property
    def duration(self) -> float:
        """Final time [s]."""
        return float(self.t[-1])

    def to_csv(self, path: str | Path) -> None:
        """Write ``t,s,sd,sdd,q1..qn,dq1..dqn,ddq1..ddqn,tau1..taun`` atomically (12 significant digits)."""
        n = self.q.shape[1]
        names = ["t", "s", "sd", "sdd"]
        for prefix in ("q", "dq", "ddq", "tau"):
            names += [f"{prefix}{j + 1}" for j in range(n)]
        table = np.column_stack([self.t, self.s, self.sd, self.sdd, self.q, self.dq, self.ddq, self.tau])
        lines = [",".join(names)]
        lines += [",".join(f"{v:.12g}" for v in row) for row in table]
        try:
            atomic_write_text(path, "\n".join(lines) + "\n")
        except OSError as exc:  # a directory, a read-only place, a full disk: bad output path, not a bug
            raise InvalidInputError("trajectory_csv", str(path), f"cannot be written: {exc}") from exc

    def to_ros(self, joint_names: tuple[str, ...] | list[str] = (), effort: bool = True) -> RosTrajectory:
        """The samples as a ROS JointTrajectory (:class:`cvxtopp.ros.RosTrajectory`).

        Parameters
        ----------
        joint_names : sequence of str, shape (n,)
            The names a controller knows the joints by; default :attr:`joint_names` (the robot's), or
            ``joint1`` … ``jointn`` when those are empty.
        effort : bool
            Include τ [N·m] as each point's ``effort`` (else an empty list).

        Times are rounded to the nearest nanosecond. Where two samples round to the same nanosecond (the final
        sample at T can lie closer than 1 ns to the one before it) only the later is kept, since a controller
        needs strictly increasing ``time_from_start``.
        """
        n = self.q.shape[1]
        if isinstance(joint_names, (str, bytes)) or not isinstance(joint_names, (list, tuple)):
            raise InvalidInputError("joint_names", joint_names, "must be a list or tuple of names, one per joint")
        names = tuple(joint_names) or self.joint_names or tuple(f"joint{j + 1}" for j in range(n))
        if len(names) != n:
            raise InvalidInputError("joint_names", names, f"need {n} names, one per joint")
        ns = np.rint(np.asarray(self.t, dtype=float) * NANOSECONDS).astype(np.int64)
        keep = np.append(ns[:-1] != ns[1:], True)
        empty = np.zeros((int(keep.sum()), 0))
        return RosTrajectory(
            joint_names=names,
            time_from_start_ns=ns[keep],
            positions=self.q[keep],
            velocities=self.dq[keep],
            accelerations=self.ddq[keep],
            effort=self.tau[keep] if effort else empty,
        )

    def to_ros_json(self, path: str | Path, joint_names: tuple[str, ...] | list[str] = (), effort: bool = True) -> None:
        """Write :meth:`to_ros` as a JointTrajectory JSON file, atomically (:meth:`RosTrajectory.to_json`)."""
        self.to_ros(joint_names, effort=effort).to_json(path)
