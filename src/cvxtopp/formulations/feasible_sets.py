"""The feasible sets of a problem's linear rows: per point (the exact b̂-range, the maximum velocity curve, and
the pruning box) and over the path (TOPP-RA's controllable and reachable sets, exact), for the SOCP's pruning,
scaling and span split.
"""

from __future__ import annotations

import numpy as np

from ..problem import ConstraintRows, Problem
from . import stage_exact
from .toppra_stages import StageData

__all__ = [
    "point_bounds",
    "box_rows",
    "maximum_velocity_curve",
    "accel_limited",
    "can_prune",
    "controllable_reachable",
    "feasible_intervals",
    "PRUNE_MARGIN",
]

#: a row side is dropped when its extreme over the stage's polygon stays inside its bound by this (rows are
#: normalised by τmax); the state intervals are widened by this relative amount first
PRUNE_MARGIN = 1e-9
#: the exact pruning of :func:`feasible_intervals` is used when the compiled kernels are there (numba) and the
#: rows are linear; without numba the box test of :func:`point_bounds` alone is cheaper than plain-Python passes
EXACT_PRUNE = True
#: points per block in :func:`box_rows`: the (block, r, r) temporaries of :func:`point_bounds` stay in the L2 cache
BOX_BLOCK = 1024


def point_bounds(
    F: np.ndarray, G: np.ndarray, lo: np.ndarray, hi: np.ndarray, b_cap: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact b̂-range and a safe a-box of each constraint point's admissible set.

    At point k the admissible pairs are P_k = {(a, b̂) : lo ≤ F·a + G·b̂ ≤ hi, 0 ≤ b̂ ≤ b_cap}. Eliminating the
    single variable a by Fourier–Motzkin (every lower bound on a below every upper bound) gives the exact
    projection [b_lo, b_hi] of P_k on b̂ (b_hi is the maximum velocity curve). The a-box [a_lo, a_hi] is a
    superset of the projection on a: a_lo = max_i min_{b̂} L_i(b̂) ≤ min_{b̂} max_i L_i(b̂) (same for a_hi).

    Parameters
    ----------
    F, G, lo, hi : ndarray, shape (N, r)
        Normalised rows (no √b̂ terms).
    b_cap : ndarray, shape (N,)
        Upper bound on b̂ at each point (velocity limits / global cap).

    Returns
    -------
    b_lo, b_hi, a_lo, a_hi : ndarray, shape (N,)
        b_lo > b_hi means the point admits no pair.
    """
    nz = F != 0.0
    Fs = np.where(nz, F, 1.0)
    pos = F > 0.0
    L0 = np.where(nz, np.where(pos, lo, hi) / Fs, -np.inf)  # a ≥ L0 + L1·b̂
    U0 = np.where(nz, np.where(pos, hi, lo) / Fs, np.inf)  # a ≤ U0 + L1·b̂
    L1 = np.where(nz, -G / Fs, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = L1[:, :, None] - L1[:, None, :]  # pair (i lower, j upper): coef·b̂ ≤ rhs
        rhs = U0[:, None, :] - L0[:, :, None]
        ratio = rhs / coef
        b_hi = np.min(np.where(coef > 0, ratio, np.inf), axis=(1, 2))
        b_lo = np.max(np.where(coef < 0, ratio, -np.inf), axis=(1, 2))
        bad = ((coef == 0) & (rhs < 0)).any(axis=(1, 2))
        flat = ~nz  # rows without a: lo ≤ G·b̂ ≤ hi
        g_hi = np.where(flat & (G > 0), hi / G, np.where(flat & (G < 0), lo / G, np.inf))
        g_lo = np.where(flat & (G > 0), lo / G, np.where(flat & (G < 0), hi / G, -np.inf))
        bad |= (flat & (G == 0) & ((lo > 0) | (hi < 0))).any(axis=1)
    b_hi = np.minimum(np.minimum(b_hi, g_hi.min(axis=1, initial=np.inf)), b_cap)
    b_lo = np.maximum(np.maximum(b_lo, g_lo.max(axis=1, initial=-np.inf)), 0.0)
    b_lo = np.where(bad, np.inf, b_lo)
    with np.errstate(invalid="ignore"):
        a_lo = np.max(np.minimum(L0 + L1 * b_lo[:, None], L0 + L1 * b_hi[:, None]), axis=1)
        a_hi = np.min(np.maximum(U0 + L1 * b_lo[:, None], U0 + L1 * b_hi[:, None]), axis=1)
    return b_lo, b_hi, a_lo, a_hi


def box_rows(
    F: np.ndarray, G: np.ndarray, lo: np.ndarray, hi: np.ndarray, b_cap: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`point_bounds` and the box test, block by block (:data:`BOX_BLOCK` points).

    A row side is kept unless its extreme over the box [a_lo, a_hi] × [b_lo, b_hi] of its point stays inside
    its bound by :data:`PRUNE_MARGIN` (then it is no facet of the point's admissible set).

    Returns
    -------
    b_lo, b_hi : ndarray, shape (N,)
        As :func:`point_bounds`.
    keep_hi, keep_lo : ndarray of bool, shape (N, r)
        The upper / lower row sides that may bind (NaN bounds, at an empty point, keep the row).
    """
    parts = []
    for i in range(0, F.shape[0], BOX_BLOCK):
        block = slice(i, i + BOX_BLOCK)
        f, g, low, high = F[block], G[block], lo[block], hi[block]
        b_lo, b_hi, a_lo, a_hi = point_bounds(f, g, low, high, b_cap[block])
        with np.errstate(invalid="ignore"):  # F = 0 with an unbounded a-box: the a term is 0
            f_lo = np.where(f == 0.0, 0.0, f * a_lo[:, None])
            f_hi = np.where(f == 0.0, 0.0, f * a_hi[:, None])
            vmax = np.maximum(f_lo, f_hi) + np.maximum(g * b_lo[:, None], g * b_hi[:, None])
            vmin = np.minimum(f_lo, f_hi) + np.minimum(g * b_lo[:, None], g * b_hi[:, None])
        parts.append((b_lo, b_hi, ~(vmax <= high - PRUNE_MARGIN), ~(vmin >= low + PRUNE_MARGIN)))
    b_lo, b_hi, keep_hi, keep_lo = (np.concatenate(p) for p in zip(*parts, strict=True))
    return b_lo, b_hi, keep_hi, keep_lo


def maximum_velocity_curve(problem: Problem, iterations: int = 200) -> np.ndarray:
    """The maximum velocity curve (the one routine of the package): the largest b̂_k with some s̈ satisfying every
    row at constraint point k, viscous terms included.

    Bisection on b̂ ∈ [0, b_upper_k], vectorised over the points; for fixed b̂ every row is an interval on s̈, and
    the point is feasible when their intersection is non-empty.

    Parameters
    ----------
    problem : Problem
        The discretised problem (its constraint rows and velocity caps).
    iterations : int
        Bisection steps.

    Returns
    -------
    numpy.ndarray
        b̂ at each constraint point, shape (N,) [(path units/s)²].
    """
    rows = problem.rows
    F, G, H, lo, hi = rows.F, rows.G, rows.H, rows.lo, rows.hi
    cap = (
        np.minimum(problem.b_upper[:-1], problem.b_upper[1:]) if problem.scheme == "midpoint" else problem.b_upper[:-1]
    )

    def feasible(b: np.ndarray) -> np.ndarray:
        rest = G * b[:, None] + H * np.sqrt(b)[:, None]
        tiny = np.abs(F) <= 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            u1 = (lo - rest) / np.where(tiny, 1.0, F)
            u2 = (hi - rest) / np.where(tiny, 1.0, F)
        a_lo = np.where(tiny, -np.inf, np.minimum(u1, u2)).max(axis=1)
        a_hi = np.where(tiny, np.inf, np.maximum(u1, u2)).min(axis=1)
        static_ok = np.where(tiny, (rest >= lo - 1e-12) & (rest <= hi + 1e-12), True).all(axis=1)
        return static_ok & (a_lo <= a_hi)

    top = cap.copy()
    good = np.zeros_like(top)
    done = feasible(top)
    lo_b, hi_b = good.copy(), top.copy()
    for _ in range(iterations):
        mid = 0.5 * (lo_b + hi_b)
        ok = feasible(mid)
        lo_b = np.where(ok, mid, lo_b)
        hi_b = np.where(ok, hi_b, mid)
    return np.where(done, top, lo_b)


def accel_limited(problem: Problem, cap: np.ndarray, rows: ConstraintRows) -> np.ndarray:
    """A cheap estimate of the optimal b (N+1,), used only to scale the SOCP's variables.

    b rises from b_0 at most as fast as the largest admissible s̈ at rest allows and falls into b_N likewise,
    under ``cap``: x_{k+1} = min(cap_{k+1}, x_k + 2Δ_k·ā_k) has the closed form
    x_k = D_k + min_{j ≤ k}(c_j − D_j) with D the cumulative sum of 2Δ·ā (a running minimum); the
    backward sweep is the same from the end. Where the optimum stays far below the maximum velocity curve
    (slow, torque-starved robots) this keeps β = b/σ and the interval-time variables O(1).
    """
    F, lo, hi = rows.F, rows.lo, rows.hi
    nz = F != 0.0
    Fs = np.where(nz, F, 1.0)
    up = np.where(nz, np.where(F > 0, hi, lo) / Fs, np.inf).min(axis=1)  # max s̈ at b̂ = 0
    down = np.where(nz, np.where(F > 0, lo, hi) / Fs, -np.inf).max(axis=1)  # min s̈ at b̂ = 0
    two_delta = 2.0 * problem.delta
    floor = 1e-12 * max(1.0, float(np.max(cap)))
    rise = two_delta * np.clip(np.where(np.isfinite(up), up, np.inf), floor, float(np.max(cap)))
    fall = two_delta * np.clip(np.where(np.isfinite(down), -down, np.inf), floor, float(np.max(cap)))
    c = cap.copy()
    c[0], c[-1] = problem.b_start, problem.b_end
    D = np.concatenate([[0.0], np.cumsum(rise)])
    forward = D + np.minimum.accumulate(c - D)
    E = np.concatenate([[0.0], np.cumsum(fall[::-1])])  # from the end
    backward = (E + np.minimum.accumulate(c[::-1] - E))[::-1]
    return np.minimum(forward, backward)


def can_prune(problem: Problem) -> bool:
    """Exact pruning applies: it is switched on, numba's kernels are there and the rows are linear."""
    return EXACT_PRUNE and stage_exact.HAVE_NUMBA and not problem.rows.has_sqrt


def controllable_reachable(problem: Problem, data: StageData | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """TOPP-RA's controllable and reachable sets K, L (each (N+1, 2)) of the linear rows, or None.

    Computed exactly by the 2-variable stage LPs of :mod:`.stage_exact` (numba kernels; Pham & Pham 2018).
    None when numba is missing, the rows have √b̂ terms, or K is empty somewhere.
    ``data`` is ``StageData.linear(problem)`` when the caller has it already.
    """
    if not can_prune(problem):
        return None
    solver = stage_exact.ExactStageSolver(data if data is not None else StageData.linear(problem), {})
    K, bad, _ = solver.controllable_sets(problem.b_end)
    if bad >= 0:
        return None
    L, _, _ = solver.reachable_sets(problem.b_start)
    return K, L


def feasible_intervals(K: np.ndarray, L: np.ndarray) -> np.ndarray | None:
    """Intervals [lo_k, hi_k] (N+1, 2) that hold every feasible b_k of the whole problem, or None.

    They are K_k ∩ L_k (from :func:`controllable_reachable`), widened by :data:`PRUNE_MARGIN` relative. None
    when an intersection is empty (the solver then reports the infeasibility).
    """
    lo, hi = np.maximum(K[:, 0], L[:, 0]), np.minimum(K[:, 1], L[:, 1])
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return None  # NaN past an empty reachable set
    pad = PRUNE_MARGIN * max(1.0, float(hi.max(initial=0.0)))
    if (lo > hi + pad).any():
        return None
    return np.column_stack([np.maximum(lo - pad, 0.0), np.maximum(hi, lo) + pad])
