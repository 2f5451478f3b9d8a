"""Which joints a Robot accepts, and the revolute model that stands in for continuous joints.

cvxtopp describes a robot by one coordinate per joint: the path q(s), the limits and the compiled RNEA of
:mod:`cvxtopp.rnea` all count joint angles [rad] (or displacements [m]). Pinocchio stores a continuous
(unbounded revolute) joint by (cos θ, sin θ), nq = 2 and nv = 1; its dynamics at angle θ are those of a
bounded revolute joint about the same axis at angle θ, so :func:`revolute_model` builds that model, and
:func:`configuration` maps angles back to the configuration of the model as given. Joints with other
configuration spaces (free-flyer, planar, spherical) and mimic joints are refused with a reason the user can
act on.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from .errors import InvalidInputError

__all__ = [
    "is_continuous",
    "check_joints",
    "check_urdf_mimic",
    "velocity_owners",
    "revolute_model",
    "configuration",
    "angles",
]

#: pinocchio joint types with nq != nv → the URDF name of that kind of joint
_KINDS = {
    "JointModelFreeFlyer": "floating",
    "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical",
}

_SUPPORTED = "cvxtopp handles fixed-base serial arms with revolute/prismatic joints"
_FIX_BASE = (
    'fix the base: make joint {name!r} type="fixed" in the URDF (or build the model without a root joint, or '
    "lock the joint with pinocchio.buildReducedModel)"
)
_FIX_JOINT = (
    'make joint {name!r} type="fixed" (or lock it with pinocchio.buildReducedModel), or replace it by a chain '
    "of revolute joints"
)


def is_continuous(joint: pin.JointModel) -> bool:
    """True for pinocchio's unbounded revolute joints (JointModelRUBX/Y/Z and the unaligned one)."""
    short = joint.shortname()
    return short.startswith("JointModelRUB") or short == "JointModelRevoluteUnboundedUnaligned"


def check_joints(model: pin.Model, name: str) -> None:
    """Refuse the joints cvxtopp would silently treat as a different robot.

    A mimic joint (pinocchio's JointModelMimic) is not independently actuated; a joint with nq != nv other
    than a continuous joint (free-flyer, planar, spherical) has no joint angle to follow a path in.

    Raises
    ------
    InvalidInputError
        Naming the joint, its type and what to change.
    """
    for j in range(1, model.njoints):
        joint = model.joints[j]
        joint_name = model.names[j]
        short = joint.shortname()
        if short == "JointModelMimic":
            pairs = zip(model.mimicked_joints, model.mimicking_joints, strict=True)
            leaders = [model.names[int(k)] for k, m in pairs if m == j]
            raise InvalidInputError(
                f"joint {joint_name!r} mimic",
                leaders[0] if leaders else "?",
                f"robot {name!r}: a mimic joint moves with another joint, and cvxtopp treats every joint as "
                f"independently actuated; build the model without mimic joints, or make joint {joint_name!r} fixed",
            )
        if joint.nq != joint.nv and not is_continuous(joint):
            kind = _KINDS.get(short, short)
            fix = (_FIX_BASE if kind in ("floating", "planar") else _FIX_JOINT).format(name=joint_name)
            raise InvalidInputError(
                f"joint {joint_name!r} type",
                kind,
                f"robot {name!r}: pinocchio {short} (nq={joint.nq}, nv={joint.nv}); {_SUPPORTED}; {fix}",
            )


def check_urdf_mimic(root: ET.Element, urdf: str) -> None:
    """Refuse a URDF ``<mimic>`` joint, which pinocchio's parser would otherwise load as an independent joint."""
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None or joint.get("type") == "fixed":
            continue
        name = joint.get("name", "?")
        raise InvalidInputError(
            f"joint {name!r} mimic",
            mimic.get("joint", "?"),
            f"in {urdf}: joint {name!r} follows joint {mimic.get('joint', '?')!r}, and cvxtopp treats every joint "
            f"as independently actuated; remove the <mimic> tag to drive {name!r} as an independent joint, "
            'or make it type="fixed"',
        )


def velocity_owners(model: pin.Model) -> list[str]:
    """The name of the joint of each velocity coordinate, shape (nv,)."""
    owners = [""] * model.nv
    for j in range(1, model.njoints):
        joint = model.joints[j]
        owners[joint.idx_v : joint.idx_v + joint.nv] = [model.names[j]] * joint.nv
    return owners


def _axis(joint: pin.JointModel) -> np.ndarray:
    """The unit rotation axis of a revolute joint, in its own frame (from the motion subspace)."""
    data = joint.createData()
    q0 = np.zeros(joint.nq)
    q0[0] = 1.0  # (cos 0, sin 0) for a continuous joint
    joint.calc(data, q0)
    return np.asarray(data.S, dtype=float).reshape(6)[3:].copy()


def _bounded(joint: pin.JointModel) -> pin.JointModel:
    """The bounded revolute joint with the axis of the continuous ``joint``."""
    short = joint.shortname()
    if short in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return getattr(pin, "JointModelR" + short[-1])()
    return pin.JointModelRevoluteUnaligned(_axis(joint))


def revolute_model(model: pin.Model) -> pin.Model:
    """``model`` with every continuous joint replaced by the bounded revolute joint about the same axis.

    The tree, names, joint placements, body inertias, frames (same names and indices), gravity and the
    per-velocity vectors (effort, velocity, friction, damping, armature, rotor) are copied; a replaced joint
    has position limits ±inf. Returns ``model`` itself when it has no continuous joint.
    """
    if not any(is_continuous(model.joints[j]) for j in range(1, model.njoints)):
        return model
    out = pin.Model()
    out.name = model.name
    out.inertias[0] = model.inertias[0].copy()  # bodies fixed to the universe
    lower: list[np.ndarray] = []
    upper: list[np.ndarray] = []
    margin: list[np.ndarray] = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        sl = slice(joint.idx_q, joint.idx_q + joint.nq)
        if is_continuous(joint):
            joint = _bounded(joint)
            lower.append(np.full(1, -np.inf))
            upper.append(np.full(1, np.inf))
            margin.append(np.zeros(1))
        else:
            lower.append(np.asarray(model.lowerPositionLimit[sl], dtype=float))
            upper.append(np.asarray(model.upperPositionLimit[sl], dtype=float))
            margin.append(np.asarray(model.positionLimitMargin[sl], dtype=float))
        index = out.addJoint(int(model.parents[j]), joint, model.jointPlacements[j], model.names[j])
        out.inertias[index] = model.inertias[j].copy()
    for name in (
        "lowerEffortLimit",
        "upperEffortLimit",
        "lowerVelocityLimit",
        "upperVelocityLimit",
        "lowerDryFrictionLimit",
        "upperDryFrictionLimit",
        "damping",
        "armature",
        "rotorInertia",
        "rotorGearRatio",
    ):
        setattr(out, name, np.asarray(getattr(model, name), dtype=float).copy())
    out.lowerPositionLimit = np.concatenate(lower)
    out.upperPositionLimit = np.concatenate(upper)
    out.positionLimitMargin = np.concatenate(margin)
    for f in range(1, model.nframes):  # frame 0, the universe, exists already
        out.addFrame(pin.Frame(model.frames[f]), False)  # the body inertias are copied above
    out.gravity = model.gravity.copy()
    for item in model.referenceConfigurations:  # a pinocchio map: items with key() and data()
        out.referenceConfigurations[item.key()] = angles(model, np.asarray(item.data(), dtype=float))
    return out


def configuration(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Joint angles ``q`` of shape (P, n) or (n,) as configurations of ``model``, shape (P, nq) or (nq,).

    A continuous joint at angle θ [rad] becomes (cos θ, sin θ); every other joint keeps its coordinate.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim not in (1, 2) or q.shape[-1] != model.nv:
        raise InvalidInputError("q", q.shape, f"must have shape (P, {model.nv}) or ({model.nv},): one angle per joint")
    out = np.zeros(q.shape[:-1] + (model.nq,))
    for j in range(1, model.njoints):
        joint = model.joints[j]
        iq, iv = joint.idx_q, joint.idx_v
        if is_continuous(joint):
            out[..., iq] = np.cos(q[..., iv])
            out[..., iq + 1] = np.sin(q[..., iv])
        else:
            out[..., iq : iq + joint.nq] = q[..., iv : iv + joint.nv]
    return out


def angles(model: pin.Model, configuration: np.ndarray) -> np.ndarray:
    """The inverse of :func:`configuration`: shape (..., nq) → (..., n), θ = atan2(sin, cos) in (−π, π]."""
    x = np.asarray(configuration, dtype=float)
    out = np.zeros(x.shape[:-1] + (model.nv,))
    for j in range(1, model.njoints):
        joint = model.joints[j]
        iq, iv = joint.idx_q, joint.idx_v
        if is_continuous(joint):
            out[..., iv] = np.arctan2(x[..., iq + 1], x[..., iq])
        else:
            out[..., iv : iv + joint.nv] = x[..., iq : iq + joint.nq]
    return out
