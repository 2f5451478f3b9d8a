"""Robot: a thin wrapper over a pinocchio model with per-joint limits and friction.

Units: torques [N·m] (or [N] for prismatic joints), velocities [rad/s], accelerations [rad/s²],
Coulomb friction [N·m], viscous friction [N·m·s/rad].
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import joints, rnea
from .errors import InvalidInputError, real, real_array

log = logging.getLogger(__name__)

__all__ = ["Robot"]


@contextlib.contextmanager
def _captured_stderr_fd(sink: list[str]) -> Iterator[None]:
    """Capture what C++ code (urdfdom) writes to file descriptor 2 into ``sink`` instead of the terminal."""
    try:
        saved = os.dup(2)
    except OSError:  # no usable fd 2: nothing to capture
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            sink.append(tmp.read().decode(errors="replace"))


def _vector(name: str, value: object, n: int, default: float, *, positive: bool) -> np.ndarray:
    """Broadcast a scalar or length-n sequence to a float (n,) array and validate it."""
    if value is None:
        return np.full(n, default, dtype=float)
    arr = real_array(name, value, "a number or a list of numbers")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InvalidInputError(name, value, f"must have length {n} (one per joint), got shape {arr.shape}")
    if np.isnan(arr).any():
        raise InvalidInputError(name, value, "contains NaN")
    if not positive and not np.isfinite(arr).all():
        raise InvalidInputError(name, value, "friction coefficients must be finite")
    if positive and (arr <= 0).any():
        raise InvalidInputError(name, value, "limits must be > 0")
    if not positive and (arr < 0).any():
        raise InvalidInputError(name, value, "coefficients must be >= 0")
    return arr


def _urdf_number(text: str | None, default: float) -> float:
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        return float("nan")


def _check_urdf_physics(root: ET.Element, urdf: str) -> None:
    """Refuse what pinocchio would silently turn into a different robot: a link's mass or inertia that is
    not finite or negative (pinocchio drops a NaN inertia with a warning), a joint axis of zero length."""
    for link in root.iter("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = inertial.find("mass")
        if mass is not None:
            m = _urdf_number(mass.get("value"), 0.0)
            if not (np.isfinite(m) and m >= 0):
                raise InvalidInputError(
                    f"link {name!r} mass", mass.get("value"), f"in {urdf}: a mass must be finite and >= 0"
                )
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                v = _urdf_number(inertia.get(key), 0.0)
                if not np.isfinite(v) or (key in ("ixx", "iyy", "izz") and v < 0):
                    raise InvalidInputError(
                        f"link {name!r} inertia {key}",
                        inertia.get(key),
                        f"in {urdf}: inertia entries must be finite, the diagonal >= 0",
                    )
    for joint in root.iter("joint"):
        axis = joint.find("axis")
        if axis is None or joint.get("type") in ("fixed", "floating", "planar"):
            continue
        text = axis.get("xyz", "1 0 0")
        try:
            xyz = np.array([float(v) for v in text.split()])
        except ValueError:
            xyz = np.full(1, np.nan)
        if xyz.shape != (3,) or not np.isfinite(xyz).all() or np.linalg.norm(xyz) == 0:
            raise InvalidInputError(
                f"joint {joint.get('name', '?')!r} axis", text, f"in {urdf}: need three finite numbers, not all zero"
            )


def _check_model(model: pin.Model, name: str) -> None:
    """The same checks on a pinocchio model, however it was built: finite, non-negative masses and inertias,
    non-zero joint axes."""
    for j in range(1, model.njoints):
        joint_name = model.names[j]
        inertia = model.inertias[j]
        if not (np.isfinite(inertia.mass) and inertia.mass >= 0):
            raise InvalidInputError(
                f"joint {joint_name!r} body mass", float(inertia.mass), f"robot {name!r}: must be finite and >= 0"
            )
        rot = np.asarray(inertia.inertia)
        if not (np.isfinite(rot).all() and np.isfinite(np.asarray(inertia.lever)).all()) or (np.diag(rot) < 0).any():
            raise InvalidInputError(
                f"joint {joint_name!r} body inertia",
                np.diag(rot).tolist(),
                f"robot {name!r}: must be finite, the diagonal >= 0",
            )
        shape = model.joints[j].extract()
        axis = getattr(shape, "axis", None)
        if axis is not None and not (np.isfinite(axis).all() and np.linalg.norm(axis) > 0):
            raise InvalidInputError(
                f"joint {joint_name!r} axis", np.asarray(axis).tolist(), f"robot {name!r}: must be non-zero"
            )


@dataclass(frozen=True, eq=False)
class Robot:
    """A pinocchio model plus the limits and friction the time law must respect.

    Attributes
    ----------
    model : pinocchio.Model
        Kinematics and inertia with one coordinate per joint (nq = nv = n); gravity lives in
        ``model.gravity``. A model given with continuous joints is replaced by its equivalent with bounded
        revolute joints (same axes, placements, inertias, limits and frames; see :mod:`cvxtopp.joints`).
    torque_lower, torque_upper : ndarray, shape (n,)
        Torque limits [N·m]; ``torque_lower < torque_upper``.
    coulomb : ndarray, shape (n,)
        Coulomb friction magnitude f_c [N·m]: τ_f = f_c·sign(q̇).
    viscous : ndarray, shape (n,)
        Viscous friction K_v [N·m·s/rad]: τ_f = K_v·q̇.
    velocity_limits : ndarray, shape (n,)
        |q̇_j| ≤ v_j [rad/s]; ``inf`` means unlimited.
    acceleration_limits : ndarray, shape (n,)
        |q̈_j| ≤ α_j [rad/s²]; ``inf`` means unlimited.
    name : str
        Label used in reports.
    source_model : pinocchio.Model or None
        The model as given when it had continuous joints (configuration (cos θ, sin θ) per such joint, see
        :meth:`pinocchio_configuration`); None when ``model`` is the model as given.
    """

    model: pin.Model
    torque_lower: np.ndarray
    torque_upper: np.ndarray
    coulomb: np.ndarray = field(default_factory=lambda: np.zeros(0))
    viscous: np.ndarray = field(default_factory=lambda: np.zeros(0))
    velocity_limits: np.ndarray = field(default_factory=lambda: np.zeros(0))
    acceleration_limits: np.ndarray = field(default_factory=lambda: np.zeros(0))
    name: str = "robot"
    source_model: pin.Model | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.model, pin.Model):
            raise InvalidInputError("model", self.model, f"must be a pinocchio.Model, not {type(self.model).__name__}")
        _check_model(self.model, self.name)
        joints.check_joints(self.model, self.name)
        converted = joints.revolute_model(self.model)
        if converted is not self.model:
            object.__setattr__(self, "source_model", self.model)
            object.__setattr__(self, "model", converted)
        elif self.source_model is not None and (
            not isinstance(self.source_model, pin.Model) or self.source_model.nv != self.model.nv
        ):
            raise InvalidInputError(
                "source_model", self.source_model, f"must be a pinocchio.Model with nv={self.model.nv}"
            )
        n = self.model.nv
        lo = np.asarray(self.torque_lower, dtype=float).reshape(-1)
        hi = np.asarray(self.torque_upper, dtype=float).reshape(-1)
        if lo.shape != (n,) or hi.shape != (n,):
            raise InvalidInputError("torque_limits", (lo, hi), f"need {n} values per bound")
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise InvalidInputError("torque_limits", (lo.tolist(), hi.tolist()), "must be finite")
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            j = int(bad[0])
            raise InvalidInputError(
                "torque_limits", (float(lo[j]), float(hi[j])), f"joint {j + 1}: lower bound must be < upper bound"
            )
        object.__setattr__(self, "torque_lower", lo)
        object.__setattr__(self, "torque_upper", hi)
        for name, default, positive in (
            ("coulomb", 0.0, False),
            ("viscous", 0.0, False),
            ("velocity_limits", np.inf, True),
            ("acceleration_limits", np.inf, True),
        ):
            value = getattr(self, name)
            value = None if (isinstance(value, np.ndarray) and value.size == 0) else value
            object.__setattr__(self, name, _vector(name, value, n, default, positive=positive))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def create(
        cls,
        model: pin.Model,
        torque_limits: object,
        *,
        coulomb: object = None,
        viscous: object = None,
        velocity_limits: object = None,
        acceleration_limits: object = None,
        name: str = "robot",
    ) -> Robot:
        """Build a Robot from symmetric limits (shape (n,)) or [lower, upper] pairs (shape (n, 2))."""
        if not isinstance(model, pin.Model):
            raise InvalidInputError("model", model, f"must be a pinocchio.Model, not {type(model).__name__}")
        n = model.nv
        arr = real_array("torque_limits", torque_limits, "a number or a list of numbers")
        if arr.ndim == 2 and arr.shape == (n, 2):
            lo, hi = arr[:, 0], arr[:, 1]
        else:
            hi = _vector("torque_limits", torque_limits, n, np.nan, positive=True)
            lo = -hi
        return cls(
            model=model,
            torque_lower=lo,
            torque_upper=hi,
            coulomb=np.zeros(0) if coulomb is None else coulomb,  # type: ignore[arg-type]  # __post_init__ makes it an (n,) array
            viscous=np.zeros(0) if viscous is None else viscous,  # type: ignore[arg-type]  # __post_init__ makes it an (n,) array
            velocity_limits=np.zeros(0) if velocity_limits is None else velocity_limits,  # type: ignore[arg-type]  # __post_init__ makes it an (n,) array
            acceleration_limits=np.zeros(0) if acceleration_limits is None else acceleration_limits,  # type: ignore[arg-type]  # __post_init__ makes it an (n,) array
            name=name,
        )

    @classmethod
    def two_link(
        cls,
        torque_limits: object = (20.0, 10.0),
        *,
        length: float = 1.0,
        mass: float = 1.0,
        coulomb: object = None,
        viscous: object = None,
    ) -> Robot:
        """The seed paper's planar two-link arm (seed §4, eq. 24).

        Two revolute joints about z in the vertical x–y plane, gravity 9.81 m/s² along −y. Each link is a
        uniform thin rod of ``length`` [m] and ``mass`` [kg]: centre of mass at mid-link, inertia m·l²/12
        about the COM (perpendicular axes). Torque limits default to ±20 N·m and ±10 N·m.
        """
        length = real("length", length, positive=True)
        mass = real("mass", mass, positive=True)
        model = pin.Model()
        model.name = "two_link"
        rod = pin.Inertia(
            mass,
            np.array([length / 2.0, 0.0, 0.0]),
            np.diag([1e-12, mass * length**2 / 12.0, mass * length**2 / 12.0]),
        )
        parent = 0
        placement = pin.SE3.Identity()
        for j in range(2):
            parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{j + 1}")
            model.appendBodyToJoint(parent, rod, pin.SE3.Identity())
            placement = pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
        model.gravity.linear = np.array([0.0, -9.81, 0.0])
        return cls.create(model, torque_limits, coulomb=coulomb, viscous=viscous, name="two-link")

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        torque_limits: object = None,
        *,
        coulomb: object = None,
        viscous: object = None,
        velocity_limits: object = None,
        acceleration_limits: object = None,
        name: str | None = None,
    ) -> Robot:
        """Load a URDF with pinocchio.

        Limits default to the URDF's ``<limit effort velocity>``; friction defaults to the
        ``<dynamics friction damping>`` tags (Coulomb and viscous). Explicit arguments override them.
        Gravity is 9.81 m/s² along −z (pinocchio's default).
        """
        if not isinstance(path, (str, os.PathLike)):
            raise InvalidInputError(
                "urdf", path, f"must be a file path (str or os.PathLike), not {type(path).__name__}"
            )
        path = Path(path)
        if not path.is_file():
            raise InvalidInputError("urdf", str(path), "file not found")
        try:
            root = ET.parse(path).getroot()
        except (ET.ParseError, OSError, UnicodeDecodeError) as exc:
            raise InvalidInputError("urdf", str(path), f"not well-formed XML: {exc}") from exc
        if root.tag != "robot":
            raise InvalidInputError("urdf", str(path), f"root element is <{root.tag}>, not <robot>")
        _check_urdf_physics(root, str(path))
        joints.check_urdf_mimic(root, str(path))
        messages: list[str] = []
        try:
            with _captured_stderr_fd(messages):
                model = pin.buildModelFromUrdf(str(path))
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError on parse failures
            said = " ".join(" ".join(messages).split())[:200]
            raise InvalidInputError(
                "urdf", str(path), f"could not be parsed: {exc}" + (f" ({said})" if said else "")
            ) from exc
        if messages and messages[0].strip():
            log.warning("urdf parser said: %s", " ".join(messages[0].split()))
        if model.nv == 0:
            raise InvalidInputError("urdf", str(path), "has no movable joints")
        name = name or model.name or path.stem
        joints.check_joints(model, name)
        if torque_limits is None:
            effort = np.asarray(model.effortLimit, dtype=float)
            owner = joints.velocity_owners(model)
            bad = list(dict.fromkeys(owner[i] for i in np.flatnonzero(~(np.isfinite(effort) & (effort > 0)))))
            if bad:
                raise InvalidInputError(
                    "urdf",
                    str(path),
                    f"joint(s) {', '.join(map(repr, bad))} have no usable effort limit (<limit effort> is 0 or "
                    f"missing; efforts {effort.tolist()}); pass torque_limits= (API) or --torque-limit (CLI)",
                )
            torque_limits = effort
        if velocity_limits is None:
            vel = np.asarray(model.velocityLimit, dtype=float)
            velocity_limits = np.where((vel > 0) & np.isfinite(vel), vel, np.inf)
        if coulomb is None:
            coulomb = np.asarray(model.friction, dtype=float)
        if viscous is None:
            viscous = np.asarray(model.damping, dtype=float)
        return cls.create(
            model,
            torque_limits,
            coulomb=coulomb,
            viscous=viscous,
            velocity_limits=velocity_limits,
            acceleration_limits=acceleration_limits,
            name=name,
        )

    @classmethod
    def arm6(cls, **overrides: object) -> Robot:
        """The 6-DoF industrial arm that ships with cvxtopp (``data/arm6.urdf``, UR5-like geometry)."""
        urdf = Path(__file__).with_name("data") / "arm6.urdf"
        return cls.from_urdf(urdf, name="arm6", **overrides)

    # ------------------------------------------------------------------ helpers
    @property
    def dof(self) -> int:
        """Number of joints n."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The model's joint names in coordinate order (every joint has one coordinate), shape (n,)."""
        return tuple(str(name) for name in list(self.model.names)[1:])

    @property
    def torque_scale(self) -> np.ndarray:
        """τmax_j used to normalise metrics: max(|τ_lower|, |τ_upper|), shape (n,) [N·m]."""
        return np.maximum(np.abs(self.torque_lower), np.abs(self.torque_upper))

    @property
    def has_viscous(self) -> bool:
        """True when any viscous coefficient is non-zero."""
        return bool(np.any(self.viscous > 0))

    def with_limits(self, **changes: object) -> Robot:
        """A copy with some fields replaced (e.g. ``coulomb=...``, ``velocity_limits=...``)."""
        fields = {
            "model": self.model,
            "torque_lower": self.torque_lower,
            "torque_upper": self.torque_upper,
            "coulomb": self.coulomb,
            "viscous": self.viscous,
            "velocity_limits": self.velocity_limits,
            "acceleration_limits": self.acceleration_limits,
            "name": self.name,
            "source_model": self.source_model,
        }
        if "torque_limits" in changes:
            scaled = Robot.create(self.model, changes.pop("torque_limits"))
            fields["torque_lower"], fields["torque_upper"] = scaled.torque_lower, scaled.torque_upper
        for key, value in changes.items():
            if key not in fields:
                raise InvalidInputError("with_limits", key, f"unknown field; valid: {sorted(fields)}")
            fields[key] = np.zeros(0) if value is None else value
        return Robot(**fields)

    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """Joint angles ``q`` [rad or m], shape (P, n) or (n,), as configurations of the model as given.

        For a robot with continuous joints these are configurations of :attr:`source_model`, shape (P, nq):
        (cos θ, sin θ) for each continuous joint; otherwise ``q`` itself (a float copy).
        """
        return joints.configuration(self.model if self.source_model is None else self.source_model, q)

    def friction_torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torque f_c·sign(q̇) + K_v·q̇ for joint velocities ``dq`` of shape (..., n) [N·m]."""
        dq = np.asarray(dq, dtype=float)
        return self.coulomb * np.sign(dq) + self.viscous * dq

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Rigid-body torques RNEA(q, q̇, q̈) row by row, shape (P, n) for inputs of shape (P, n) [N·m].

        Friction is not included; add :meth:`friction_torque`. See :func:`cvxtopp.rnea.inverse_dynamics`.
        """
        return rnea.inverse_dynamics(self.model, q, dq, ddq)
