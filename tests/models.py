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
