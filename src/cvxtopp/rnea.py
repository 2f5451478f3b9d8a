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

__all__ = ["TreeModel", "cached_tree", "tree_model", "inverse_dynamics"]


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
    out: dict[str, list[object]] = {
        k: [] for k in ("parent", "rotation", "translation", "axis", "revolute", "mass", "lever", "inertia")
    }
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


def cached_tree(model: pin.Model) -> TreeModel | None:
    """:func:`tree_model` of ``model``, computed once per model object (the cache holds the model)."""
    hit = _TREES.get(id(model))
    if hit is None or hit[0] is not model:
        if len(_TREES) > 64:
            _TREES.clear()
        hit = (model, tree_model(model))
        _TREES[id(model)] = hit
    return hit[1]


#: points evaluated together, lane by lane (the innermost loops run over them, so they vectorise)
LANES = 32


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
    """τ of the points k0 ≤ k < k1 into ``tau``, :data:`LANES` points at a time (arrays (joint, xyz, lane))."""
    n, B = q.shape[1], LANES
    R = np.empty((n, 3, 3, B))
    p = np.empty((n, 3, B))
    v, w, a, al, f, m = (
        np.empty((n, 3, B)),
        np.empty((n, 3, B)),
        np.empty((n, 3, B)),
        np.empty((n, 3, B)),
        np.empty((n, 3, B)),
        np.empty((n, 3, B)),
    )
    pw, pv, pal, pa, t1, t3 = (
        np.empty((3, B)),
        np.empty((3, B)),
        np.empty((3, B)),
        np.empty((3, B)),
        np.empty((3, B)),
        np.empty((3, B)),
    )
    cs, sn, qd, qdd = np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    K, U = np.empty((3, 3)), np.empty((3, 3))
    for start in range(k0, k1, B):
        L = min(B, k1 - start)
        for i in range(n):
            u0, u1, u2 = axis[i, 0], axis[i, 1], axis[i, 2]
            for e in range(L):
                qd[e] = dq[start + e, i]
                qdd[e] = ddq[start + e, i]
            if revolute[i]:
                for e in range(L):
                    cs[e] = np.cos(q[start + e, i])
                    sn[e] = np.sin(q[start + e, i])
                for r in range(3):
                    for e in range(L):
                        p[i, r, e] = translation[i, r]
                ax = principal[i]
                if ax >= 0:  # about ±e_ax: two columns of R0 turn, the third stays
                    cj, ck, sign = (ax + 1) % 3, (ax + 2) % 3, axis[i, ax]
                    for r in range(3):
                        r0, rj, rk = rotation[i, r, ax], rotation[i, r, cj], rotation[i, r, ck]
                        for e in range(L):
                            s = sn[e] * sign
                            R[i, r, ax, e] = r0
                            R[i, r, cj, e] = cs[e] * rj + s * rk
                            R[i, r, ck, e] = cs[e] * rk - s * rj
                else:  # R = R0·exp([u]× q) = c·R0 + s·R0[u]× + (1 − c)·R0 u uᵀ, p = p0
                    for r in range(3):
                        ru = rotation[i, r, 0] * u0 + rotation[i, r, 1] * u1 + rotation[i, r, 2] * u2
                        K[r, 0] = rotation[i, r, 1] * u2 - rotation[i, r, 2] * u1
                        K[r, 1] = rotation[i, r, 2] * u0 - rotation[i, r, 0] * u2
                        K[r, 2] = rotation[i, r, 0] * u1 - rotation[i, r, 1] * u0
                        U[r, 0], U[r, 1], U[r, 2] = ru * u0, ru * u1, ru * u2
                    for r in range(3):
                        for col in range(3):
                            r0, k_, u_ = rotation[i, r, col], K[r, col], U[r, col]
                            for e in range(L):
                                R[i, r, col, e] = cs[e] * r0 + sn[e] * k_ + (1.0 - cs[e]) * u_
            else:  # R = R0, p = p0 + R0·u q
                for r in range(3):
                    d = rotation[i, r, 0] * u0 + rotation[i, r, 1] * u1 + rotation[i, r, 2] * u2
                    for e in range(L):
                        p[i, r, e] = translation[i, r] + d * q[start + e, i]
                    for col in range(3):
                        for e in range(L):
                            R[i, r, col, e] = rotation[i, r, col]
            # the parent's motion (the root's parent is at rest with a = −gravity, pinocchio's convention)
            j = parent[i]
            for r in range(3):
                for e in range(L):
                    if j < 0:
                        pw[r, e], pv[r, e], pal[r, e], pa[r, e] = 0.0, 0.0, 0.0, -gravity[r]
                    else:
                        pw[r, e], pv[r, e], pal[r, e], pa[r, e] = w[j, r, e], v[j, r, e], al[j, r, e], a[j, r, e]
            # in this frame: ω' = Rᵀω, v' = Rᵀ(v − p × ω), α' = Rᵀα, a' = Rᵀ(a − p × α)
            for e in range(L):
                p0, p1, p2 = p[i, 0, e], p[i, 1, e], p[i, 2, e]
                t1[0, e] = pv[0, e] - (p1 * pw[2, e] - p2 * pw[1, e])
                t1[1, e] = pv[1, e] - (p2 * pw[0, e] - p0 * pw[2, e])
                t1[2, e] = pv[2, e] - (p0 * pw[1, e] - p1 * pw[0, e])
                t3[0, e] = pa[0, e] - (p1 * pal[2, e] - p2 * pal[1, e])
                t3[1, e] = pa[1, e] - (p2 * pal[0, e] - p0 * pal[2, e])
                t3[2, e] = pa[2, e] - (p0 * pal[1, e] - p1 * pal[0, e])
            for r in range(3):
                for e in range(L):
                    R0, R1, R2 = R[i, 0, r, e], R[i, 1, r, e], R[i, 2, r, e]
                    w[i, r, e] = R0 * pw[0, e] + R1 * pw[1, e] + R2 * pw[2, e]
                    v[i, r, e] = R0 * t1[0, e] + R1 * t1[1, e] + R2 * t1[2, e]
                    al[i, r, e] = R0 * pal[0, e] + R1 * pal[1, e] + R2 * pal[2, e]
                    a[i, r, e] = R0 * t3[0, e] + R1 * t3[1, e] + R2 * t3[2, e]
            # the joint's own motion S q̇ and S q̈ with the cross terms v × S q̇
            for e in range(L):
                x0, x1, x2 = u0 * qd[e], u1 * qd[e], u2 * qd[e]
                if revolute[i]:
                    w0, w1, w2 = w[i, 0, e] + x0, w[i, 1, e] + x1, w[i, 2, e] + x2
                    w[i, 0, e], w[i, 1, e], w[i, 2, e] = w0, w1, w2
                    v0, v1, v2 = v[i, 0, e], v[i, 1, e], v[i, 2, e]
                    al[i, 0, e] += u0 * qdd[e] + (w1 * x2 - w2 * x1)
                    al[i, 1, e] += u1 * qdd[e] + (w2 * x0 - w0 * x2)
                    al[i, 2, e] += u2 * qdd[e] + (w0 * x1 - w1 * x0)
                    a[i, 0, e] += v1 * x2 - v2 * x1
                    a[i, 1, e] += v2 * x0 - v0 * x2
                    a[i, 2, e] += v0 * x1 - v1 * x0
                else:
                    v[i, 0, e] += x0
                    v[i, 1, e] += x1
                    v[i, 2, e] += x2
                    w0, w1, w2 = w[i, 0, e], w[i, 1, e], w[i, 2, e]
                    a[i, 0, e] += u0 * qdd[e] + (w1 * x2 - w2 * x1)
                    a[i, 1, e] += u1 * qdd[e] + (w2 * x0 - w0 * x2)
                    a[i, 2, e] += u2 * qdd[e] + (w0 * x1 - w1 * x0)
            # f = I a + v ×* (I v); I(v, ω) = (M(v − c × ω), I_c ω + c × M(v − c × ω))
            c0, c1, c2, M = lever[i, 0], lever[i, 1], lever[i, 2], mass[i]
            I00, I01, I02 = inertia[i, 0, 0], inertia[i, 0, 1], inertia[i, 0, 2]
            I10, I11, I12 = inertia[i, 1, 0], inertia[i, 1, 1], inertia[i, 1, 2]
            I20, I21, I22 = inertia[i, 2, 0], inertia[i, 2, 1], inertia[i, 2, 2]
            for e in range(L):
                w0, w1, w2 = w[i, 0, e], w[i, 1, e], w[i, 2, e]
                v0, v1, v2 = v[i, 0, e], v[i, 1, e], v[i, 2, e]
                b0, b1, b2 = al[i, 0, e], al[i, 1, e], al[i, 2, e]
                h0 = M * (v0 - (c1 * w2 - c2 * w1))
                h1 = M * (v1 - (c2 * w0 - c0 * w2))
                h2 = M * (v2 - (c0 * w1 - c1 * w0))
                g0 = (c1 * h2 - c2 * h1) + (I00 * w0 + I01 * w1 + I02 * w2)
                g1 = (c2 * h0 - c0 * h2) + (I10 * w0 + I11 * w1 + I12 * w2)
                g2 = (c0 * h1 - c1 * h0) + (I20 * w0 + I21 * w1 + I22 * w2)
                f0 = M * (a[i, 0, e] - (c1 * b2 - c2 * b1))
                f1 = M * (a[i, 1, e] - (c2 * b0 - c0 * b2))
                f2 = M * (a[i, 2, e] - (c0 * b1 - c1 * b0))
                m0 = (c1 * f2 - c2 * f1) + (I00 * b0 + I01 * b1 + I02 * b2)
                m1 = (c2 * f0 - c0 * f2) + (I10 * b0 + I11 * b1 + I12 * b2)
                m2 = (c0 * f1 - c1 * f0) + (I20 * b0 + I21 * b1 + I22 * b2)
                f[i, 0, e] = f0 + (w1 * h2 - w2 * h1)
                f[i, 1, e] = f1 + (w2 * h0 - w0 * h2)
                f[i, 2, e] = f2 + (w0 * h1 - w1 * h0)
                m[i, 0, e] = m0 + ((w1 * g2 - w2 * g1) + (v1 * h2 - v2 * h1))
                m[i, 1, e] = m1 + ((w2 * g0 - w0 * g2) + (v2 * h0 - v0 * h2))
                m[i, 2, e] = m2 + ((w0 * g1 - w1 * g0) + (v0 * h1 - v1 * h0))
        # backward: τ_i = Sᵀ f_i, and f_parent += X f (f' = R f, n' = R n + p × R f)
        for i in range(n - 1, -1, -1):
            u0, u1, u2 = axis[i, 0], axis[i, 1], axis[i, 2]
            force = m if revolute[i] else f
            for e in range(L):
                tau[start + e, i] = force[i, 0, e] * u0 + force[i, 1, e] * u1 + force[i, 2, e] * u2
            j = parent[i]
            if j < 0:
                continue
            for e in range(L):
                fa, fb, fc = f[i, 0, e], f[i, 1, e], f[i, 2, e]
                ma, mb, mc = m[i, 0, e], m[i, 1, e], m[i, 2, e]
                F0 = R[i, 0, 0, e] * fa + R[i, 0, 1, e] * fb + R[i, 0, 2, e] * fc
                F1 = R[i, 1, 0, e] * fa + R[i, 1, 1, e] * fb + R[i, 1, 2, e] * fc
                F2 = R[i, 2, 0, e] * fa + R[i, 2, 1, e] * fb + R[i, 2, 2, e] * fc
                N0 = R[i, 0, 0, e] * ma + R[i, 0, 1, e] * mb + R[i, 0, 2, e] * mc
                N1 = R[i, 1, 0, e] * ma + R[i, 1, 1, e] * mb + R[i, 1, 2, e] * mc
                N2 = R[i, 2, 0, e] * ma + R[i, 2, 1, e] * mb + R[i, 2, 2, e] * mc
                p0, p1, p2 = p[i, 0, e], p[i, 1, e], p[i, 2, e]
                f[j, 0, e] += F0
                f[j, 1, e] += F1
                f[j, 2, e] += F2
                m[j, 0, e] += N0 + (p1 * F2 - p2 * F1)
                m[j, 1, e] += N1 + (p2 * F0 - p0 * F2)
                m[j, 2, e] += N2 + (p0 * F1 - p1 * F0)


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
    tree = cached_tree(model) if HAVE_NUMBA else None
    out = np.empty_like(q)
    if tree is not None:
        chunks = max(1, min(THREADS, q.shape[0] // CHUNK_POINTS))
        if chunks == 1:  # one thread's work: no parallel region (its start-up costs more than it saves)
            _rnea_points(
                tree.parent, tree.rotation, tree.translation, tree.axis, tree.revolute, tree.principal, tree.mass,
                tree.lever, tree.inertia, tree.gravity, q, dq, ddq, out, 0, q.shape[0],
            )  # fmt: skip
            return out
        _rnea_chunks(
            tree.parent, tree.rotation, tree.translation, tree.axis, tree.revolute, tree.principal, tree.mass,
            tree.lever, tree.inertia, tree.gravity, q, dq, ddq, out, chunks,
        )  # fmt: skip
        return out
    data = model.createData()
    for i in range(q.shape[0]):
        out[i] = pin.rnea(model, data, q[i], dq[i], ddq[i])
    return out
