"""Batch forward kinematics for frame speeds: the linear velocity of a frame's origin at many points at once.

For a tree of 1-DoF revolute and prismatic joints (:class:`cvxtopp.rnea.TreeModel`, pinocchio's conventions:
joint i's placement is M_parent·M_placement,i·M_joint(q_i)), the world rotation R_i, origin p_i, angular
velocity ω_i and origin velocity v_i follow the tree from the root (Featherstone, *Rigid Body Dynamics
Algorithms*, 2008, ch. 3):

    R_i = R_par R_pl,i R_joint(q_i),   p_i = p_par + R_par (t_pl,i + R_pl,i a_i q_i [prismatic]),
    ω_i = ω_par + R_par R_pl,i a_i q̇_i [revolute],   v_i = v_par + ω_par × (p_i − p_par) + R_par R_pl,i a_i q̇_i
    [prismatic],

and a frame with placement (R_f, t_f) on joint j moves at v_f = v_j + ω_j × (R_j t_f): pinocchio's
``getFrameVelocity(..., LOCAL_WORLD_ALIGNED).linear`` and ``computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)[:3] @ q̇``.
A test compares them to 1e-12.
"""

from __future__ import annotations

import numpy as np

from .compiled import jit
from .rnea import TreeModel

__all__ = ["frame_velocities"]


def frame_velocities(tree: TreeModel, joint: int, translation: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """The world-frame linear velocity of a frame's origin at each point, shape (P, 3).

    Parameters
    ----------
    tree : TreeModel
        The robot's kinematic tree.
    joint : int
        The frame's parent joint, as pinocchio numbers it (0: the universe, which does not move).
    translation : ndarray, shape (3,)
        The frame's origin in its joint's frame (its placement's translation; the rotation does not move it).
    q, dq : ndarray, shape (P, n)
        Joint positions [rad or m] and velocities (or any joint-space direction, e.g. q′(s)).
    """
    q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
    dq = np.ascontiguousarray(np.atleast_2d(dq), dtype=float)
    out = np.zeros((q.shape[0], 3))
    if joint > 0:
        _velocities(
            tree.parent,
            tree.rotation,
            tree.translation,
            tree.axis,
            tree.revolute,
            joint - 1,
            np.ascontiguousarray(translation, dtype=float),
            q,
            dq,
            out,
        )
    return out


@jit
def _velocities(parent, rotation, translation, axis, revolute, joint, frame_translation, q, dq, out):
    """v_f at each point into ``out`` (P, 3) (module docstring); joints are numbered from 0, parents first.
    The 3×3 products are written out, so that nothing is allocated per point."""
    n = q.shape[1]
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    w = np.empty((n, 3))
    v = np.empty((n, 3))
    Rb = np.empty((3, 3))
    Rj = np.empty((3, 3))
    off = np.empty(3)
    ax = np.empty(3)
    d = np.empty(3)
    for k in range(q.shape[0]):
        for i in range(n):
            par = parent[i]
            for r in range(3):  # Rb = R_par·R_pl
                for c in range(3):
                    if par < 0:
                        Rb[r, c] = rotation[i, r, c]
                    else:
                        Rb[r, c] = R[par, r, 0] * rotation[i, 0, c] + R[par, r, 1] * rotation[i, 1, c]
                        Rb[r, c] += R[par, r, 2] * rotation[i, 2, c]
            for r in range(3):  # the axis in the world frame, and the offset in the parent's frame
                ax[r] = Rb[r, 0] * axis[i, 0] + Rb[r, 1] * axis[i, 1] + Rb[r, 2] * axis[i, 2]
                off[r] = translation[i, r]
            if revolute[i]:  # Rodrigues: R_joint = I + sin θ K + (1 − cos θ) K²
                x, y, z = axis[i, 0], axis[i, 1], axis[i, 2]
                c_, s_ = np.cos(q[k, i]), np.sin(q[k, i])
                t = 1.0 - c_
                Rj[0, 0], Rj[0, 1], Rj[0, 2] = c_ + x * x * t, x * y * t - z * s_, x * z * t + y * s_
                Rj[1, 0], Rj[1, 1], Rj[1, 2] = y * x * t + z * s_, c_ + y * y * t, y * z * t - x * s_
                Rj[2, 0], Rj[2, 1], Rj[2, 2] = z * x * t - y * s_, z * y * t + x * s_, c_ + z * z * t
                for r in range(3):
                    for c in range(3):
                        R[i, r, c] = Rb[r, 0] * Rj[0, c] + Rb[r, 1] * Rj[1, c] + Rb[r, 2] * Rj[2, c]
            else:
                for r in range(3):
                    for c in range(3):
                        R[i, r, c] = Rb[r, c]
                    off[r] += (rotation[i, r, 0] * axis[i, 0] + rotation[i, r, 1] * axis[i, 1]) * q[k, i]
                    off[r] += rotation[i, r, 2] * axis[i, 2] * q[k, i]
            for r in range(3):
                if par < 0:
                    p[i, r] = off[r]
                    w[i, r] = 0.0
                    v[i, r] = 0.0
                else:
                    p[i, r] = p[par, r] + R[par, r, 0] * off[0] + R[par, r, 1] * off[1] + R[par, r, 2] * off[2]
            if par >= 0:  # v_i = v_par + ω_par × (p_i − p_par)
                for r in range(3):
                    d[r] = p[i, r] - p[par, r]
                    w[i, r] = w[par, r]
                v[i, 0] = v[par, 0] + w[par, 1] * d[2] - w[par, 2] * d[1]
                v[i, 1] = v[par, 1] + w[par, 2] * d[0] - w[par, 0] * d[2]
                v[i, 2] = v[par, 2] + w[par, 0] * d[1] - w[par, 1] * d[0]
            for r in range(3):
                if revolute[i]:
                    w[i, r] += ax[r] * dq[k, i]
                else:
                    v[i, r] += ax[r] * dq[k, i]
        for r in range(3):  # the frame's origin relative to its joint, in the world frame
            d[r] = (
                R[joint, r, 0] * frame_translation[0]
                + R[joint, r, 1] * frame_translation[1]
                + R[joint, r, 2] * frame_translation[2]
            )
        out[k, 0] = v[joint, 0] + w[joint, 1] * d[2] - w[joint, 2] * d[1]
        out[k, 1] = v[joint, 1] + w[joint, 2] * d[0] - w[joint, 0] * d[2]
        out[k, 2] = v[joint, 2] + w[joint, 0] * d[1] - w[joint, 1] * d[0]
