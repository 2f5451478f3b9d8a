"""Path-projected dynamics coefficients via pinocchio (docs/design.md, Math).

Along q(s), with a = s̈ and b = ṡ², the rigid-body torque is τ = m(s)·a + c(s)·b + g(s) with

    g = rnea(q, 0, 0)            m = rnea(q, 0, q′) − g            c = rnea(q, q′, q″) − g

i.e. m = M(q)q′ and c = M(q)q″ + C(q, q′)q′ (Verscheure et al. 2009, eq. 6; seed eq. 7).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .path import JointPath
from .robot import Robot

__all__ = ["PathCoefficients", "path_coefficients"]


@dataclass(frozen=True, eq=False)
class PathCoefficients:
    """Coefficients at P path points, all arrays of shape (P, n) except ``s`` (P,).

    Attributes
    ----------
    s : path coordinates of the points.
    q, dq, ddq : q(s) [rad], q′(s), q″(s).
    m, c, g : torque coefficients [N·m per unit of s̈], [N·m per unit of ṡ²], [N·m].
    """

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    m: np.ndarray
    c: np.ndarray
    g: np.ndarray

    def take(self, index: np.ndarray | slice) -> PathCoefficients:
        """The coefficients at the points ``index`` selects (every field indexed alike)."""
        return PathCoefficients(*(getattr(self, f.name)[index] for f in fields(self)))

    def torque(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Rigid-body torque m·a + c·b + g for a, b of shape (P,), shape (P, n) [N·m] (no friction)."""
        return self.m * np.asarray(a)[:, None] + self.c * np.asarray(b)[:, None] + self.g


def path_coefficients(robot: Robot, path: JointPath, s: np.ndarray) -> PathCoefficients:
    """Evaluate q, q′, q″ and m, c, g at the points ``s`` (shape (P,)) with three RNEA calls each."""
    s = np.asarray(s, dtype=float).reshape(-1)
    q, dq, ddq = path.derivatives(s)
    zero = np.zeros_like(q)
    g = robot.inverse_dynamics(q, zero, zero)
    m = robot.inverse_dynamics(q, zero, dq) - g
    c = robot.inverse_dynamics(q, dq, ddq) - g
    return PathCoefficients(s=s, q=q, dq=dq, ddq=ddq, m=m, c=c, g=g)
