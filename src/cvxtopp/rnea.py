"""Recursive Newton–Euler inverse dynamics for many configurations at once (a compiled loop over points).

The same recursion as pinocchio's ``rnea`` (Featherstone, "Rigid Body Dynamics Algorithms", 2008, §5.3;
Carpentier et al., "The Pinocchio C++ library", SII 2019), in pinocchio's conventions: local joint frames,
spatial motions and forces as (linear, angular), a_0 = −gravity. It covers trees of 1-DoF joints whose
motion subspace is a rotation about an axis through the joint frame's origin (revolute) or a translation
(prismatic), and reads only the model's kinematic tree and inertias: an evaluation of τ(q, q̇, q̈) independent
of the path coefficients m, c, g. With numba it runs compiled, the points split over the cores (several times
faster than calling pinocchio point by point from Python); :func:`inverse_dynamics` falls back to pinocchio's
``rnea`` for other joints or without numba.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .compiled import HAVE_NUMBA, THREADS, jit, jit_parallel, prange

__all__ = ["TreeModel", "tree_model", "inverse_dynamics"]


@dataclass(frozen=True, eq=False)
class TreeModel:
    """The arrays of a model's kinematic tree, for :func:`_rnea_points` (n joints).

    parent (n,) is −1 for the root's children; rotation (n, 3, 3), translation (n, 3): placement in the parent
    joint's frame at q = 0; axis (n, 3); revolute (n,); principal (n,): the coordinate axis i when axis = ±e_i,
    else −1; mass (n,); lever (n, 3): centre of mass; inertia
    (n, 3, 3): rotational inertia about it; gravity (3,).
    """

    parent: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    revolute: np.ndarray
    principal: np.ndarray
    mass: np.ndarray
    lever: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray


def tree_model(model: pin.Model) -> TreeModel | None:
    """The :class:`TreeModel` of ``model``, or None when a joint is not 1-DoF revolute or prismatic."""
    if model.nq != model.nv:
        return None
    n = model.njoints - 1
    out = {k: [] for k in ("parent", "rotation", "translation", "axis", "revolute", "mass", "lever", "inertia")}
    for i in range(1, model.njoints):
        jm = model.joints[i]
        if jm.nv != 1 or jm.idx_v != i - 1:
            return None
        jd = jm.createData()
        jm.calc(jd, np.zeros(jm.nq))
        S = np.asarray(jd.S, dtype=float).reshape(6)
        lin, ang = S[:3], S[3:]
        if np.linalg.norm(lin) < 1e-14 and abs(np.linalg.norm(ang) - 1.0) < 1e-12:
            out["axis"].append(ang)
            out["revolute"].append(True)
        elif np.linalg.norm(ang) < 1e-14 and abs(np.linalg.norm(lin) - 1.0) < 1e-12:
            out["axis"].append(lin)
            out["revolute"].append(False)
        else:
            return None
        placement, inertia = model.jointPlacements[i], model.inertias[i]
        out["parent"].append(int(model.parents[i]) - 1)
        out["rotation"].append(np.asarray(placement.rotation, dtype=float))
        out["translation"].append(np.asarray(placement.translation, dtype=float))
        out["mass"].append(float(inertia.mass))
        out["lever"].append(np.asarray(inertia.lever, dtype=float))
        out["inertia"].append(np.asarray(inertia.inertia, dtype=float))
    arrays = {k: np.ascontiguousarray(np.asarray(v)) for k, v in out.items()}
    arrays["parent"] = arrays["parent"].astype(np.int64).reshape(n)
    arrays["revolute"] = arrays["revolute"].astype(np.bool_).reshape(n)
    # the coordinate axis ±e_i a joint turns or slides about, or −1 for a general axis
    unit = np.abs(arrays["axis"]) == 1.0
    arrays["principal"] = np.where(unit.sum(axis=1) == 1, np.argmax(unit, axis=1), -1).astype(np.int64)
    return TreeModel(**arrays, gravity=np.asarray(model.gravity.linear, dtype=float).copy())


_TREES: dict[int, tuple[pin.Model, TreeModel | None]] = {}


def _cached_tree(model: pin.Model) -> TreeModel | None:
    """:func:`tree_model` of ``model``, computed once per model object (the cache holds the model)."""
    hit = _TREES.get(id(model))
    if hit is None or hit[0] is not model:
        if len(_TREES) > 64:
            _TREES.clear()
        hit = (model, tree_model(model))
        _TREES[id(model)] = hit
    return hit[1]


@jit
def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@jit
def _rnea_points(
    parent: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    axis: np.ndarray,
    revolute: np.ndarray,
    principal: np.ndarray,
    mass: np.ndarray,
    lever: np.ndarray,
    inertia: np.ndarray,
    gravity: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    tau: np.ndarray,
    k0: int,
    k1: int,
) -> None:
    n = q.shape[1]
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    v = np.empty((n, 3))
    w = np.empty((n, 3))
    a = np.empty((n, 3))
    al = np.empty((n, 3))
    f = np.empty((n, 3))
    m = np.empty((n, 3))
    t1, t2, t3, h, hw, x = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    RJ = np.empty((3, 3))
    for k in range(k0, k1):
        for i in range(n):
            u = axis[i]
            if revolute[i] and principal[i] >= 0:  # about ±e_ax: two columns of R0 turn, the third stays
                ax = principal[i]
                cj, ck = (ax + 1) % 3, (ax + 2) % 3
                c, s = np.cos(q[k, i]), np.sin(q[k, i]) * u[ax]
                for r in range(3):
                    p[i, r] = translation[i, r]
                    R[i, r, ax] = rotation[i, r, ax]
                    R[i, r, cj] = c * rotation[i, r, cj] + s * rotation[i, r, ck]
                    R[i, r, ck] = c * rotation[i, r, ck] - s * rotation[i, r, cj]
            elif revolute[i]:  # R = R0·exp([u]× q) = R0(c·I + s·[u]× + (1 − c)·u uᵀ), p = p0
                c, s = np.cos(q[k, i]), np.sin(q[k, i])
                for r in range(3):
                    for col in range(3):
                        RJ[r, col] = (1.0 - c) * u[r] * u[col]
                    RJ[r, r] += c
                RJ[0, 1] -= s * u[2]
                RJ[1, 0] += s * u[2]
                RJ[0, 2] += s * u[1]
                RJ[2, 0] -= s * u[1]
                RJ[1, 2] -= s * u[0]
                RJ[2, 1] += s * u[0]
                for r in range(3):
                    p[i, r] = translation[i, r]
                    for col in range(3):
                        R[i, r, col] = (
                            rotation[i, r, 0] * RJ[0, col]
                            + rotation[i, r, 1] * RJ[1, col]
                            + rotation[i, r, 2] * RJ[2, col]
                        )
            else:  # R = R0, p = p0 + R0·u q
                for r in range(3):
                    p[i, r] = translation[i, r]
                    for col in range(3):
                        R[i, r, col] = rotation[i, r, col]
                        p[i, r] += rotation[i, r, col] * u[col] * q[k, i]
            j = parent[i]
            # parent motion in this frame: ω' = Rᵀω, v' = Rᵀ(v − p × ω) (and the same for accelerations); the
            # root's parent is at rest with a = −gravity (pinocchio's convention)
            for r in range(3):
                h[r] = 0.0 if j < 0 else w[j, r]  # parent ω
                hw[r] = -gravity[r] if j < 0 else a[j, r]  # parent linear acceleration
                t2[r] = 0.0 if j < 0 else v[j, r]  # parent linear velocity
                x[r] = 0.0 if j < 0 else al[j, r]  # parent angular acceleration
            _cross(p[i], h, t1)
            _cross(p[i], x, t3)
            for r in range(3):
                w[i, r] = 0.0
                v[i, r] = 0.0
                al[i, r] = 0.0
                a[i, r] = 0.0
                for col in range(3):
                    w[i, r] += R[i, col, r] * h[col]
                    v[i, r] += R[i, col, r] * (t2[col] - t1[col])
                    al[i, r] += R[i, col, r] * x[col]
                    a[i, r] += R[i, col, r] * (hw[col] - t3[col])
            for r in range(3):
                x[r] = u[r] * dq[k, i]  # S q̇ (angular or linear part)
            if revolute[i]:
                for r in range(3):
                    w[i, r] += x[r]
                    al[i, r] += u[r] * ddq[k, i]
                _cross(w[i], x, t1)  # v × (0, ω_j) = (v × ω_j, ω × ω_j)
                _cross(v[i], x, t2)
                for r in range(3):
                    al[i, r] += t1[r]
                    a[i, r] += t2[r]
            else:
                for r in range(3):
                    v[i, r] += x[r]
                    a[i, r] += u[r] * ddq[k, i]
                _cross(w[i], x, t1)  # v × (v_j, 0) = (ω × v_j, 0)
                for r in range(3):
                    a[i, r] += t1[r]
            # f = I a + v ×* (I v); I(v, ω) = (M(v − c × ω), I_c ω + c × M(v − c × ω))
            c3 = lever[i]
            _cross(c3, w[i], t1)
            for r in range(3):
                h[r] = mass[i] * (v[i, r] - t1[r])
            _cross(c3, h, t2)
            for r in range(3):
                hw[r] = t2[r]
                for col in range(3):
                    hw[r] += inertia[i, r, col] * w[i, col]
            _cross(c3, al[i], t1)
            for r in range(3):
                f[i, r] = mass[i] * (a[i, r] - t1[r])
            _cross(c3, f[i], t2)
            for r in range(3):
                m[i, r] = t2[r]
                for col in range(3):
                    m[i, r] += inertia[i, r, col] * al[i, col]
            _cross(w[i], h, t1)
            _cross(w[i], hw, t2)
            _cross(v[i], h, t3)
            for r in range(3):
                f[i, r] += t1[r]
                m[i, r] += t2[r] + t3[r]
        for i in range(n - 1, -1, -1):
            u = axis[i]
            acc = 0.0
            for r in range(3):
                acc += (m[i, r] if revolute[i] else f[i, r]) * u[r]
            tau[k, i] = acc
            j = parent[i]
            if j >= 0:  # f_parent += X f: f' = R f, n' = R n + p × R f
                for r in range(3):
                    t1[r] = 0.0
                    t2[r] = 0.0
                    for col in range(3):
                        t1[r] += R[i, r, col] * f[i, col]
                        t2[r] += R[i, r, col] * m[i, col]
                _cross(p[i], t1, t3)
                for r in range(3):
                    f[j, r] += t1[r]
                    m[j, r] += t2[r] + t3[r]


@jit_parallel
def _rnea_chunks(
    parent: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    axis: np.ndarray,
    revolute: np.ndarray,
    principal: np.ndarray,
    mass: np.ndarray,
    lever: np.ndarray,
    inertia: np.ndarray,
    gravity: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    tau: np.ndarray,
    chunks: int,
) -> None:
    P = q.shape[0]
    for c in prange(chunks):
        k0, k1 = c * P // chunks, (c + 1) * P // chunks
        _rnea_points(
            parent, rotation, translation, axis, revolute, principal, mass, lever, inertia, gravity, q, dq, ddq, tau,
            k0, k1,
        )  # fmt: skip


#: points per thread below which the RNEA runs in one thread
CHUNK_POINTS = 512


def inverse_dynamics(model: pin.Model, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """τ = RNEA(q, q̇, q̈) for each row, shape (P, n) for inputs of shape (P, n) [N·m, no friction].

    Compiled (:func:`_rnea_points`) where numba is installed and :func:`tree_model` covers the model;
    pinocchio's ``rnea`` point by point otherwise.
    """
    q, dq, ddq = (np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=float))) for x in (q, dq, ddq))
    tree = _cached_tree(model) if HAVE_NUMBA else None
    out = np.empty_like(q)
    if tree is not None:
        chunks = max(1, min(THREADS, q.shape[0] // CHUNK_POINTS))
        _rnea_chunks(
            tree.parent, tree.rotation, tree.translation, tree.axis, tree.revolute, tree.principal, tree.mass,
            tree.lever, tree.inertia, tree.gravity, q, dq, ddq, out, chunks,
        )  # fmt: skip
        return out
    data = model.createData()
    for i in range(q.shape[0]):
        out[i] = pin.rnea(model, data, q[i], dq[i], ddq[i])
    return out
