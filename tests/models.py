"""Small closed-form models shared by the tests (not test modules themselves)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import cvxtopp as ct


def unit_mass(force: float) -> ct.Robot:
    """1-DoF prismatic unit mass, no gravity, |τ| ≤ force [N]: τ = q′·s̈ + q″·ṡ²."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    model.appendBodyToJoint(joint, pin.Inertia(1.0, np.zeros(3), np.eye(3) * 1e-3), pin.SE3.Identity())
    model.gravity.linear = np.zeros(3)
    return ct.Robot.create(model, [force], name="unit-mass")


def line(length: float) -> ct.JointPath:
    """q(s) = s on [0, length] [m]."""
    return ct.JointPath.from_waypoints(np.linspace(0, length, 5), np.linspace(0, length, 5)[:, None], name="line")


def unaligned_chain(frames: bool = False) -> pin.Model:
    """A 4-joint chain with an unaligned revolute, a PZ, an RY and an unaligned prismatic joint (every branch of
    the compiled kinematics and RNEA), each with a body; with ``frames``, a frame off each joint's origin."""
    model = pin.Model()
    placement = pin.SE3(pin.utils.rpyToMatrix(0.3, -0.2, 0.5), np.array([0.1, -0.2, 0.3]))
    inertia = pin.Inertia(1.3, np.array([0.05, 0.1, -0.2]), np.diag([0.02, 0.03, 0.04]))
    parent = 0
    for joint in (
        pin.JointModelRevoluteUnaligned(np.array([0.6, 0.0, 0.8])),
        pin.JointModelPZ(),
        pin.JointModelRY(),
        pin.JointModelPrismaticUnaligned(np.array([0.0, 0.6, -0.8])),
    ):
        parent = model.addJoint(parent, joint, placement, f"j{parent}")
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        if frames:
            offset = pin.SE3(np.eye(3), np.array([0.2, 0.1, -0.3]))
            model.addFrame(pin.Frame(f"tip{parent}", parent, 0, offset, pin.OP_FRAME))
    return model
