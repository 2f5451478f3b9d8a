"""A ROS ``trajectory_msgs/JointTrajectory`` message as JSON: written and read back.

The JSON is the message's own shape (ROS 2 field names, as ``rosbridge`` and ``rclpy``'s
``set_message_fields`` read it)::

    {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
     "joint_names": ["joint1", ...],
     "points": [{"positions": [...], "velocities": [...], "accelerations": [...], "effort": [...],
                 "time_from_start": {"sec": 0, "nanosec": 0}}, ...]}

A zero header stamp means "start on receipt" to a JointTrajectory controller. Times are integer nanoseconds
(``builtin_interfaces/Duration``); every other number is written with Python's shortest round-trip
representation, so reading the file gives the same doubles back. The reader also takes ROS 1 durations
(``secs``/``nsecs``) and empty ``velocities``, ``accelerations`` or ``effort`` lists (arrays of shape (P, 0)).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InvalidInputError
from .files import atomic_write_text

__all__ = ["RosTrajectory", "NANOSECONDS"]

#: nanoseconds per second (``builtin_interfaces/Duration``: ``sec`` and ``nanosec`` < 1e9)
NANOSECONDS = 1_000_000_000
#: the per-point arrays of a JointTrajectoryPoint, in message order
POINT_FIELDS = ("positions", "velocities", "accelerations", "effort")


@dataclass(frozen=True, eq=False)
class RosTrajectory:
    """The data of a JointTrajectory message.

    Attributes
    ----------
    joint_names : tuple of str, shape (n,)
        One distinct name per joint, in the order of the columns below.
    time_from_start_ns : ndarray of int64, shape (P,)
        Time of each point from the start [ns], ≥ 0 and strictly increasing (controllers refuse anything else).
    positions : ndarray, shape (P, n)
        q [rad, or m for a prismatic joint].
    velocities, accelerations, effort : ndarray, shape (P, n) or (P, 0)
        q̇ [rad/s], q̈ [rad/s²], τ [N·m]; (P, 0) when the message leaves them empty.
    """

    joint_names: tuple[str, ...]
    time_from_start_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    effort: np.ndarray

    def __post_init__(self) -> None:
        names = tuple(self.joint_names)
        if not all(isinstance(name, str) and name for name in names):
            raise InvalidInputError("joint_names", names, "must be non-empty strings")
        if len(set(names)) != len(names):
            raise InvalidInputError("joint_names", names, "must be distinct")
        object.__setattr__(self, "joint_names", names)
        ns = np.asarray(self.time_from_start_ns)
        if ns.ndim != 1 or ns.size == 0 or not np.issubdtype(ns.dtype, np.integer):
            raise InvalidInputError("time_from_start_ns", ns.shape, "need a non-empty 1-D array of integers [ns]")
        ns = ns.astype(np.int64)
        if ns[0] < 0 or (np.diff(ns) <= 0).any():
            raise InvalidInputError("time_from_start_ns", ns[:3].tolist(), "must be >= 0 and strictly increasing")
        object.__setattr__(self, "time_from_start_ns", ns)
        shape = (ns.shape[0], len(names))
        for label in POINT_FIELDS:
            values = np.asarray(getattr(self, label), dtype=float)
            allowed = (shape,) if label == "positions" else (shape, (shape[0], 0))
            if values.shape not in allowed:
                raise InvalidInputError(label, values.shape, f"need shape {' or '.join(map(str, allowed))}")
            if not np.isfinite(values).all():
                raise InvalidInputError(label, "nan/inf", "a JointTrajectory holds finite numbers only")
            object.__setattr__(self, label, values)

    @property
    def t(self) -> np.ndarray:
        """time_from_start of each point [s], shape (P,)."""
        return self.time_from_start_ns / NANOSECONDS

    def to_dict(self) -> dict[str, object]:
        """The message as plain JSON-ready values (lists, ints, floats, strings)."""
        points = []
        for p, ns in enumerate(self.time_from_start_ns.tolist()):
            point: dict[str, object] = {label: getattr(self, label)[p].tolist() for label in POINT_FIELDS}
            point["time_from_start"] = {"sec": ns // NANOSECONDS, "nanosec": ns % NANOSECONDS}
            points.append(point)
        return {
            "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
            "joint_names": list(self.joint_names),
            "points": points,
        }

    def to_json(self, path: str | Path) -> None:
        """Write the message as JSON to ``path``, atomically (:func:`cvxtopp.files.atomic_write`)."""
        text = json.dumps(self.to_dict(), separators=(",", ":"))
        try:
            atomic_write_text(path, text + "\n")
        except OSError as exc:  # a directory, a read-only place, a full disk: bad output path, not a bug
            raise InvalidInputError("trajectory_json", str(path), f"cannot be written: {exc}") from exc

    @classmethod
    def from_dict(cls, message: object, source: str = "message") -> RosTrajectory:
        """The trajectory of a JointTrajectory message given as a mapping (``json.load`` of the file).

        ``source`` names the message in errors (the file, for :meth:`from_json`).
        """
        if not isinstance(message, Mapping):
            raise InvalidInputError("trajectory_json", source, "must be a JSON object (a JointTrajectory)")
        names = message.get("joint_names")
        points = message.get("points")
        if not isinstance(names, Sequence) or isinstance(names, str):
            raise InvalidInputError("trajectory_json", source, "needs a list 'joint_names'")
        if not isinstance(points, Sequence) or isinstance(points, str) or not points:
            raise InvalidInputError("trajectory_json", source, "needs a non-empty list 'points'")
        n = len(names)
        columns: dict[str, list[list[float]]] = {label: [] for label in POINT_FIELDS}
        times = []
        for p, point in enumerate(points):
            where = f"{source}: points[{p}]"
            if not isinstance(point, Mapping):
                raise InvalidInputError("trajectory_json", where, "must be an object")
            times.append(_duration_ns(point.get("time_from_start"), where))
            for label in POINT_FIELDS:
                values = point.get(label, [])
                if not isinstance(values, Sequence) or isinstance(values, str):
                    raise InvalidInputError("trajectory_json", f"{where}.{label}", "must be a list of numbers")
                if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
                    raise InvalidInputError("trajectory_json", f"{where}.{label}", "must be a list of numbers")
                if len(values) not in ((n,) if label == "positions" else (0, n)):
                    raise InvalidInputError(
                        "trajectory_json", f"{where}.{label}", f"has {len(values)} values for {n} joint names"
                    )
                try:
                    columns[label].append([float(v) for v in values])
                except OverflowError as exc:
                    raise InvalidInputError(
                        "trajectory_json", f"{where}.{label}", f"a number is too large: {exc}"
                    ) from exc
        arrays = {}
        for label, rows in columns.items():
            widths = {len(row) for row in rows}
            if len(widths) > 1:
                raise InvalidInputError("trajectory_json", f"{source}: {label}", "empty in some points only")
            arrays[label] = np.asarray(rows, dtype=float).reshape(len(rows), widths.pop())
        try:
            return cls(tuple(names), np.asarray(times, dtype=np.int64), **arrays)
        except OverflowError as exc:
            raise InvalidInputError("trajectory_json", f"{source}: time_from_start", f"too large: {exc}") from exc
        except InvalidInputError as exc:
            raise InvalidInputError("trajectory_json", source, f"{exc.field}: {exc.reason}") from exc

    @classmethod
    def from_json(cls, path: str | Path) -> RosTrajectory:
        """Read a JointTrajectory JSON file (as :meth:`to_json` writes it)."""
        path = Path(path)
        try:
            message = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidInputError("trajectory_json", str(path), f"unreadable: {exc}") from exc
        except json.JSONDecodeError as exc:
            raise InvalidInputError("trajectory_json", str(path), f"not JSON: {exc}") from exc
        return cls.from_dict(message, source=str(path))


def _duration_ns(value: object, where: str) -> int:
    """A ``builtin_interfaces/Duration`` (``sec``/``nanosec``, or ROS 1's ``secs``/``nsecs``) in nanoseconds."""
    if isinstance(value, Mapping):
        sec = value.get("sec", value.get("secs"))
        nanosec = value.get("nanosec", value.get("nsecs"))
        booleans = isinstance(sec, bool) or isinstance(nanosec, bool)
        if not booleans and isinstance(sec, int) and isinstance(nanosec, int) and 0 <= nanosec < NANOSECONDS:
            return sec * NANOSECONDS + nanosec
    raise InvalidInputError(
        "trajectory_json", f"{where}.time_from_start", "needs integers {sec, nanosec} with 0 <= nanosec < 1e9"
    )
