"""Verscheure's SOCP in b = ṡ² (Verscheure, Demeulenaere, Swevers, De Schutter, Diehl, IEEE TAC 2009).

Variables: b ∈ R^{N+1} (grid values of ṡ²), e ∈ R^{N+1} with e_k ≤ √b_k (rotated cone), d ∈ R^N with
d_k ≥ 1/(e_k + e_{k+1}) (hyperbolic cone). The objective Σ 2Δ_k d_k is the exact duration of the
piecewise-constant-s̈ profile. s̈ is eliminated: a_k = (b_{k+1} − b_k)/(2Δ_k), so each limit row is linear
in (b_k, b_{k+1}). Its optimum is the global optimum of the discrete problem on the grid.

Viscous friction (a row term H·√b̂) is handled by convex–concave iterations (Lipp & Boyd 2016):
the side of a row where H·√b̂ is concave is linearised by the tangent of √ at the previous iterate b̄
(clamped to b̄ ≥ ε so the tangent exists). The tangent lies above √, so each iterate satisfies the
true constraints, and because the previous iterate stays feasible the duration never increases. The
convex side is kept exact with a hypograph variable ê ≤ √b̂. The first linearisation point is the
optimum without viscous friction (Coulomb only); if its tangents admit no profile (heavy friction: the
tangent exceeds √ by √b̄/2 at b = 0), the point is lowered (b̄ ← b̄/4, at most four times). Iterations stop
when |ΔT| ≤ ``ccp_tol``·T, when T rises (in exact arithmetic it cannot, so a rise is the solver's accuracy
floor, ~1e-9·T), or after ``ccp_max_iter``; the best iterate is returned. e_0 and e_N are fixed to
ṡ_start and ṡ_end: otherwise e_0 ≤ √b_0 with b_0 = 0 met to a tolerance ε lets e_0 ≈ √ε buy ~1e-7·T.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..diagnose import infeasible_error
from ..errors import InfeasibleError, SolverError
from ..problem import Problem
from ..result import Profile, Result, Timings, profile_duration
from . import stage_exact
from .base import CvxpySolve, SolveOutcome, check_outcome, register, resolve_solver
from .polish import polish
from .toppra_lp import StageData

log = logging.getLogger(__name__)

__all__ = ["solve_socp", "SocpModel"]


def _row_matrices(problem: Problem) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray]:
    """Sparse maps from b (N+1,) to the flattened rows (N·r,).

    Returns (A, S, point) where A·b is the linear part F·a + G·b̂ with a eliminated, S·b is each row's √
    argument b̂ + E·a (weights 1 − θ, θ on b_k, b_{k+1}), and ``point[i]`` is the constraint-point index of
    flattened row i.
    """
    rows = problem.rows
    N, r = rows.F.shape
    w0, w1 = problem.weights
    two_delta = 2.0 * problem.delta[:, None]
    P = -rows.F / two_delta + w0 * rows.G  # coefficient of b_k
    Q = rows.F / two_delta + w1 * rows.G  # coefficient of b_{k+1}
    point = np.repeat(np.arange(N), r)
    idx = np.arange(N * r)
    A = sp.csr_matrix(
        (np.concatenate([P.ravel(), Q.ravel()]), (np.concatenate([idx, idx]), np.concatenate([point, point + 1]))),
        shape=(N * r, N + 1),
    )
    shift = (rows.E / two_delta).ravel()  # E·a = E/(2Δ)·(b_{k+1} − b_k)
    S = sp.csr_matrix(
        (
            np.concatenate([w0 - shift, w1 + shift]),
            (np.concatenate([idx, idx]), np.concatenate([point, point + 1])),
        ),
        shape=(N * r, N + 1),
    )
    S.eliminate_zeros()
    return A, S, point


#: Clarabel's own statuses → cvxpy's status names (as in cvxpy's Clarabel interface).
CLARABEL_STATUS = {
    "Solved": cp.OPTIMAL,
    "AlmostSolved": cp.OPTIMAL_INACCURATE,
    "PrimalInfeasible": cp.INFEASIBLE,
    "AlmostPrimalInfeasible": cp.INFEASIBLE_INACCURATE,
    "DualInfeasible": cp.UNBOUNDED,
    "AlmostDualInfeasible": cp.UNBOUNDED_INACCURATE,
    "MaxIterations": cp.USER_LIMIT,
    "MaxTime": cp.USER_LIMIT,
}

#: Clarabel settings of the direct SOCP path, matched to the accuracy the results need
#: (grid_violation ≤ 1e-6, durations to 1e-6): rows are normalised by τmax and b is scaled to O(1), so a
#: feasibility tolerance of 1e-7 is a row excess of ~1e-7 of the limit. Iterative refinement costs ≈ half
#: of the solve time and is not needed at that tolerance; the fallback turns it back on. The data is
#: already scaled (rows by τmax, b by σ), and Clarabel's own equilibration on top of that costs iterations
#: (UR5, N = 1000: 17 → 14; N = 10⁴: 23 → 20). A relative gap of 1e-7 bounds the duration's excess over the
#: optimum by 1e-7·T, ten times inside the 1e-6 the results promise (measured: ≤ 3e-8 on 54 problems), and
#: saves the last crawling iteration or two at large N (the objective is normalised, see
#: :data:`OBJECTIVE_SCALE`, so the absolute gap is a relative one too). Static regularisation is off: writing
#: it onto the permuted KKT diagonal and back every iteration is scattered memory traffic (CPU time at
#: N = 10⁴: −11 %, N = 1000: −5 %); QDLDL's dynamic regularisation still guards small pivots, iterations and
#: durations were unchanged (to 1e-11) on 76 problems, and the fallback runs with Clarabel's defaults.
DIRECT_SETTINGS: dict[str, object] = {
    "tol_feas": 1e-7,
    "tol_gap_abs": 1e-7,
    "tol_gap_rel": 1e-7,
    "iterative_refinement_enable": False,
    "equilibrate_enable": False,
    "static_regularization_enable": False,
}
#: the direct SOCP's objective at δ = 1 (Σ 2Δ_k ρ_k, the duration of b = σ, is scaled to this). Its duals
#: (interval cones, limit rows) are then ~30/N each rather than 1/N, closer to Clarabel's unit starting point.
#: Iterations on 60 problems (UR5 and arm6, ± velocity limits, both schemes, seeds 1-6, N = 1000 and, for 18
#: of them, 10⁴): scale 1 → 10: −10 %; 10 → 30: 849 → 820 (N = 10⁴: 213 → 206; 27 fewer, 3 more by one);
#: 60: 812 but 5 more; 100: 827. Durations alike to 3e-8. (Clarabel's path is invariant to column scaling:
#: scaling β, ε or δ changes no iteration count; row scalings of the cones only made it worse.)
OBJECTIVE_SCALE = 30.0
#: the second attempt when the first does not end "Solved": Clarabel's defaults with tol_feas 1e-7.
FALLBACK_SETTINGS: dict[str, object] = {"tol_feas": 1e-7}
#: the third: shorter steps (measured at N = 30000: "AlmostSolved" with the first settings, "Solved" here).
SHORT_STEP_SETTINGS: dict[str, object] = {"tol_feas": 1e-7, "max_step_fraction": 0.9}
#: the CVXPY model is the last resort only up to this N (its compile alone takes seconds beyond)
CVXPY_FALLBACK_MAX_N = 20000
#: the direct SOCP is solved in spans of at least this many stages (N // SPLIT_STAGES of them) when N allows two
SPLIT_STAGES = 1000
#: a split solve is accepted when its duration exceeds the spans' dual bound by at most this, relative
SPLIT_GAP = 2e-7
#: Clarabel settings of the spans: the direct settings with a relative gap of 3e-8, so that the sum of the spans'
#: gaps and dual residuals stays well inside SPLIT_GAP (UR5, N = 10⁵, 57 spans: gap 1.7e-7 → 5.9e-8 for 639 → 655
#: iterations; N = 10⁴: 5.5e-8 → 1.6e-8 for 86 → 89)
SPLIT_SETTINGS: dict[str, object] = {**DIRECT_SETTINGS, "tol_gap_abs": 3e-8, "tol_gap_rel": 3e-8}
#: the cap at a cut is max L_c lowered by this relative amount, so that it lies inside the feasible set
SPLIT_BACKOFF = 1e-9
#: a cut needs this relative slack between the controllable and the reachable bound, max K_c ≥ (1 + ·)·max L_c
SPLIT_SLACK = 1e-3
#: a span's optimum reaches its end cap when b_c ≥ (1 − this)·cap; below, the cut is dropped (the spans merge)
SPLIT_ACTIVE = 1e-5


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


#: points per block in :func:`box_rows`: the (block, r, r) temporaries of :func:`point_bounds` then stay in the
#: L2 cache (UR5, N = 10⁴: 11.1 → 7.6 ms for point_bounds; N ≤ 1024 is one block, as before)
BOX_BLOCK = 1024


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


def _accel_limited(problem: Problem, cap: np.ndarray, rows: object) -> np.ndarray:
    """A cheap estimate of the optimal b (N+1,), used only to scale the SOCP's variables.

    b rises from b_0 at most as fast as the largest admissible s̈ at rest allows and falls into b_N likewise,
    under ``cap``: x_{k+1} = min(cap_{k+1}, x_k + 2Δ_k·ā_k) has the closed form
    x_k = D_k + min_{j ≤ k}(c_j − D_j) with D the cumulative sum of 2Δ·ā (a running minimum); the
    backward sweep is the same from the end. Where the optimum stays far below the maximum velocity curve
    (slow, torque-starved robots) this keeps β = b/σ and the interval-time variables O(1).
    """
    F, lo, hi = rows.F, rows.lo, rows.hi  # type: ignore[attr-defined]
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


#: a row side is dropped when its extreme over the stage's polygon stays inside its bound by this (rows are
#: normalised by τmax); the state intervals are widened by this relative amount first
PRUNE_MARGIN = 1e-9
#: the exact pruning of :func:`feasible_intervals` is used when the compiled kernels are there (numba) and the
#: rows are linear; without numba the box test of :func:`point_bounds` alone is cheaper than plain-Python passes
EXACT_PRUNE = True
#: the pruned problem's optimum certifies the full one when it lies in the intervals X up to this, relative
#: to max X (the interior-point solution meets its rows to tol_feas = 1e-7; the polish then makes it exact)
RELAXATION_CHECK = 1e-7
#: with the intervals X, a cap b_k ≤ b_upper_k is dropped when max X_k < CAP_RELAX·b_upper_k (certified like the
#: dropped rows). Such caps lie near the path ends, where σ_k ~ Δ: their rhs b_upper_k/σ_k grows like N and
#: pulled Clarabel's least-squares start to β ≈ b_upper/σ ≫ 1 there; its cone shift, set by the worst margin,
#: rose from 3 to 18-26 at N = 10⁴ with velocity limits. Dropping them: 304 → 250 iterations on 12 such problems
#: at N = 10⁴ (UR5/arm6, seeds 1-6; solve time −15 %), 167 → 168 at N = 1000, durations alike to 3e-8;
#: dropping every cap above max X_k (ratio 1) saved as much at N = 10⁴ but cost 5 more at N = 1000.
#: Torque-only problems are unchanged.
CAP_RELAX = 0.1


def _can_prune(problem: Problem) -> bool:
    """Exact pruning applies: it is switched on, numba's kernels are there and the rows are linear."""
    return EXACT_PRUNE and stage_exact.HAVE_NUMBA and not problem.rows.has_sqrt


def controllable_reachable(problem: Problem, data: StageData | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """TOPP-RA's controllable and reachable sets K, L (each (N+1, 2)) of the linear rows, or None.

    Computed exactly by the 2-variable stage LPs of :mod:`.stage_exact` (numba kernels, ≈ 5 ms at N = 10⁴;
    Pham & Pham 2018). None when numba is missing, the rows have √b̂ terms, or K is empty somewhere.
    ``data`` is ``StageData.linear(problem)`` when the caller has it already.
    """
    if not _can_prune(problem):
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


#: what building or solving Clarabel data raises on a bad option or bad data
_CLARABEL_ERRORS = (ValueError, RuntimeError, TypeError, AttributeError)


@dataclasses.dataclass(frozen=True, eq=False)
class _SpanData:
    """Clarabel data of the direct SOCP over nodes i0…i1 (see :meth:`DirectClarabelSocp._assemble`).

    ``cut_rows`` are the rows on b at cut nodes (the zero-cone row that fixes b at a span's start inside the
    grid, the cap row at its end inside the grid); ``cut_relaxed`` is each one's right-hand side as the cap
    b_c ≤ max X_c, which every feasible profile of the whole problem meets.
    """

    A: sp.csc_matrix
    rhs: np.ndarray
    q: np.ndarray
    cones: list
    beta_cols: np.ndarray
    n_nonneg: int
    factor: float
    cut_rows: np.ndarray
    cut_relaxed: np.ndarray


class _BValue:
    """Holds the latest b (N+1,) of the direct path, read like a CVXPY variable's ``.value``."""

    value: np.ndarray | None = None


class DirectClarabelSocp:
    """The linear SOCP (no √b̂ rows, no jump rows) assembled as Clarabel data, without CVXPY.

    Same optimum as the CVXPY model, written for the interior-point method (Verscheure et al. 2009):

    * b_k = σ_k β_k with σ_k = min(b_upper_k, the maximum velocity curve implied at k) so β = O(1);
      e_k = √σ_k ε_k with ε_k² ≤ β_k (rotated cone); the interval time cone d_k·(e_k + e_{k+1}) ≥ 1 is
      written as δ_k·y_k ≥ 1 with y_k = ρ_k(√σ_k ε_k + √σ_{k+1} ε_{k+1}), ρ_k = 1/(√σ_k + √σ_{k+1}),
      d_k = ρ_k δ_k, minimise Σ 2Δ_k ρ_k δ_k (scaled to :data:`OBJECTIVE_SCALE` at δ = 1);
    * a is eliminated, a_k = (b_{k+1} − b_k)/(2Δ_k);
    * rows that provably cannot bind are dropped: a row side whose extreme over a box containing the
      point's admissible set (:func:`point_bounds`) stays inside its bound by 1e-9 is no facet of that set;
    * caps b_k ≤ b_upper_k are kept only where the maximum velocity curve does not already imply them, and
      (with ``exact_prune``) only where max X_k ≥ :data:`CAP_RELAX`·b_upper_k;
    * with ``exact_prune`` (and numba), far more rows go, by a relaxation with a certificate. Every feasible
      b_k lies in X_k = K_k ∩ L_k, TOPP-RA's controllable and reachable sets (Pham & Pham 2018), computed
      exactly by :func:`feasible_intervals`. A row side that stays inside its bound by 1e-9 over stage k's
      polygon (all rows of stage k, b_k ∈ X_k, b_{k+1} ∈ X_{k+1}; :func:`.stage_exact.row_ranges`) is
      dropped. With the bounds b ∈ X added, the reduced problem would have the same feasible set (a point of
      it that broke a dropped row would give, on the segment to a feasible point, a point of the polygon where
      that row is tight). The bounds are not added (UR5, N = 1000: they cost 14 → 20 iterations, as many rows
      as they save); the problem without them is a relaxation, and its optimum is the full problem's
      optimum whenever it lies in X, which :meth:`solve` checks. On UR5 this keeps 2.6 of the 12 row sides
      per stage (the box test keeps 5.8).

    * for N ≥ 2·:data:`SPLIT_STAGES` (and the sets K, L), the problem is solved in spans between cuts where
      reachability bounds b, and the joined profile is accepted only with a certificate: its duration is within
      :data:`SPLIT_GAP` of a lower bound from the spans' duals (:meth:`_solve_split`). Clarabel's time per
      iteration grows 15-17× for 10× N once the KKT system leaves the L2 cache; the spans stay in it.

    ``solve()`` returns a :class:`SolveOutcome` with Clarabel's raw status; when the first attempt is not
    "Solved" it is repeated with other settings (see :meth:`solve`).
    """

    def __init__(
        self,
        problem: Problem,
        options: dict[str, object] | None = None,
        *,
        exact_prune: bool = True,
        split: bool = True,
    ) -> None:
        import clarabel

        self._clarabel = clarabel
        self.problem = problem
        self.options = dict(options or {})
        self.b = _BValue()
        rows = problem.rows
        N, r = rows.F.shape
        w0, w1 = problem.weights
        ub = problem.b_upper
        b_lo, b_hi, keep_hi, keep_lo = box_rows(rows.F, rows.G, rows.lo, rows.hi, w0 * ub[:-1] + w1 * ub[1:])
        self.empty_points = np.flatnonzero(b_lo > b_hi * (1 + 1e-12) + 1e-12)
        if problem.scheme == "collocation":
            implied = np.append(b_hi, np.inf)
        else:  # b̂_k ≤ b_hi_k and b ≥ 0 imply b_k ≤ 2·b_hi_k and b_{k+1} ≤ 2·b_hi_k
            implied = 2.0 * np.minimum(np.append(b_hi, np.inf), np.insert(b_hi, 0, np.inf))
        sig = np.minimum(ub, implied)
        sig[-1] = min(sig[-1], sig[-2])  # b_0, b_N are fixed: scale them like their neighbours
        sig[0] = min(sig[0], sig[1])
        top = float(np.max(sig[np.isfinite(sig)], initial=1.0))
        sig = np.where(np.isfinite(sig), sig, top)
        sig = np.minimum(sig, _accel_limited(problem, sig, rows))
        sig[-1] = max(sig[-1], sig[-2])
        sig[0] = max(sig[0], sig[1])
        top = float(np.max(sig, initial=1.0))
        sig = np.clip(sig, 1e-6 * max(top, 1e-12), None)
        self.sigma = sig
        self.rows_box = int(keep_hi.sum() + keep_lo.sum())
        # exact pruning (a relaxation with a certificate, see the class docstring): drop the row sides that stay
        # inside their bounds over stage k's polygon (its rows, b_k ∈ X_k, b_{k+1} ∈ X_{k+1})
        data = StageData.linear(problem) if exact_prune and _can_prune(problem) else None
        sets = controllable_reachable(problem, data) if data is not None else None
        X = None if sets is None else feasible_intervals(*sets)
        self._sets = sets
        if X is not None:
            w_min, w_max, bad = stage_exact.row_ranges(data, X)
            if bad < 0:
                self._relaxed_hi = keep_hi & (w_max <= rows.hi - PRUNE_MARGIN)
                self._relaxed_lo = keep_lo & (w_min >= rows.lo + PRUNE_MARGIN)
                keep_hi &= ~self._relaxed_hi
                keep_lo &= ~self._relaxed_lo
            else:
                X = None
        self.intervals = X
        self.rows_kept = int(keep_hi.sum() + keep_lo.sum())
        self.rows_total = 2 * N * r

        two_delta = 2.0 * problem.delta[:, None]
        F, G = rows.F, rows.G
        self._P = (-F / two_delta + w0 * G) * sig[:-1, None]  # coefficient of β_k
        self._Q = (F / two_delta + w1 * G) * sig[1:, None]  # coefficient of β_{k+1}
        self._keep = (keep_hi, keep_lo)
        cap = np.flatnonzero(np.isfinite(ub) & (ub <= implied * (1 + 1e-12)))
        cap = cap[(cap > 0) & (cap < N)]
        self._relaxed_caps = np.zeros(0, dtype=int)
        if X is not None:
            # caps far above X_k cannot bind on the feasible set (see CAP_RELAX); _within_intervals certifies them
            far = X[cap, 1] < CAP_RELAX * ub[cap]
            self._relaxed_caps, cap = cap[far], cap[~far]
        self._caps = cap
        self.attempts: list[str] = []
        self.parts = N // SPLIT_STAGES if split and X is not None else 1
        self._full: _SpanData | None = None
        self.split_gap = self.split_lower = float("nan")
        self.notes: tuple[str, ...] = ()
        self.cuts = np.array([0, N])
        self.cut_value = np.zeros(N + 1)
        if self.parts >= 2:
            assert sets is not None
            self._choose_cuts(*sets)
        if len(self.cuts) < 3:
            self.parts = 1
            self._full = self._assemble(0, N)

    def _choose_cuts(self, K: np.ndarray, L: np.ndarray) -> None:
        """Cut nodes for :meth:`_solve_split` (:attr:`cuts`) and the cap on b at each (:attr:`cut_value`).

        A cut goes where reachability, not controllability, bounds b: max L_c < max K_c. Where the optimum rides
        the acceleration limits there, b*_c = max L_c (no profile arrives faster), and the span after the cut
        gains from every bit of its fixed start, so the start's multiplier is ≥ 0. That is typical, not certain
        (the discrete problem need not have a pointwise-largest profile); :meth:`_solve_split` checks it and
        merges the spans where it fails. On a velocity plateau (max K_c = max L_c = b_upper_c) a cut is as good
        when the limit rows of stages c−1 and c keep a margin at the profile of these bounds: b*_c = b_upper_c
        there, and a larger start would still pay. Near each of the ``parts − 1`` equally spaced nominal cuts
        (± a quarter span) the node with the largest slack is taken (the relative gap (max K_c − max L_c)/max K_c,
        or on a plateau the rows' margin, normalised by the limits); a nominal cut with slack below
        :data:`SPLIT_SLACK` nearby is dropped. The cap is max L_c lowered by :data:`SPLIT_BACKOFF`.
        """
        problem = self.problem
        N, ub, rows = problem.N, problem.b_upper, problem.rows
        k_hi, l_hi = K[:, 1], L[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            slack = np.where(k_hi > 0, (k_hi - l_hi) / k_hi, 0.0)
        # on a velocity plateau (max K_c = max L_c = b_upper_c) b*_c = b_upper_c when the limit rows of stages c−1
        # and c keep a margin at the profile of these caps: the span after the cut gains from a larger start too
        plateau = np.isfinite(ub) & (l_hi >= ub * (1 - 1e-9)) & (k_hi >= ub * (1 - 1e-9))
        if plateau[1:-1].any():
            hi = np.minimum(k_hi, l_hi)
            value = rows.value(np.diff(hi) / (2.0 * problem.delta), problem.b_hat(hi))
            margin = np.minimum(rows.hi - value, value - rows.lo).min(axis=1)  # per stage, rows normalised
            node = np.minimum(np.append(margin, -np.inf), np.insert(margin, 0, -np.inf))
            slack = np.where(plateau, node, slack)
        window = max(1, N // self.parts // 4)
        cuts = [0]
        for j in range(1, self.parts):
            nominal = round(j * N / self.parts)
            near = np.arange(nominal - window, nominal + window + 1)
            c = int(near[np.argmax(slack[near])])
            if slack[c] >= SPLIT_SLACK and c > cuts[-1]:
                cuts.append(c)
        self.cuts = np.array([*cuts, N])
        self.cut_value = np.maximum(l_hi, 0.0) * (1.0 - SPLIT_BACKOFF)

    def _assemble(self, i0: int, i1: int, start: float = 0.0) -> _SpanData:
        """Clarabel data of nodes i0…i1; the whole problem is (0, N).

        A span that starts inside the grid fixes b there to ``start`` (the previous span's last value); one that
        ends inside it caps b there by :attr:`cut_value`; e is free at both (only e ≤ √b). See
        :meth:`_solve_split`. The objective is the span's share of the duration times ``factor``.
        """
        problem, sig, N = self.problem, self.sigma, self.problem.N
        n = i1 - i0  # stages
        ib, ie, idd = 0, n + 1, 2 * (n + 1)
        nx = idd + n
        rows_i: list[np.ndarray] = []
        J: list[np.ndarray] = []
        V: list[np.ndarray] = []
        B: list[np.ndarray] = []
        # zero cone: b_0, b_N and e_0 = ṡ_start, e_N = ṡ_end (with e_0 only ≤ √b_0 = 0 met to the feasibility
        # tolerance ε, e_0 ≈ √ε would make the first interval look faster than it is)
        fixed = [(ib, problem.b_start / sig[0])] if i0 == 0 else []
        fixed += [(ib + n, problem.b_end / sig[N])] if i1 == N else []
        fixed += [(ie, problem.sd_start / np.sqrt(sig[0]))] if i0 == 0 else []
        fixed += [(ie + n, problem.sd_end / np.sqrt(sig[N]))] if i1 == N else []
        cut_rows = [len(fixed)] if i0 > 0 else []
        fixed += [(ib, start / sig[i0])] if i0 > 0 else []
        m = len(fixed)
        rows_i.append(np.arange(m))
        J.append(np.array([col for col, _ in fixed], dtype=int))
        V.append(np.ones(m))
        B.append(np.array([value for _, value in fixed]))
        n_zero = m
        stages = slice(i0, i1)
        P, Q = self._P[stages], self._Q[stages]
        point = np.broadcast_to(np.arange(n)[:, None], P.shape)
        rows = problem.rows
        for keep, sign, bound in ((self._keep[0], 1.0, rows.hi), (self._keep[1], -1.0, -rows.lo)):
            keep, bound = keep[stages], bound[stages]
            k = point[keep]
            ridx = m + np.arange(k.size)
            rows_i += [ridx, ridx]
            J += [ib + k, ib + k + 1]
            V += [sign * P[keep], sign * Q[keep]]
            B.append(bound[keep])
            m += k.size
        end = [i1] if i1 < N else []
        cap = self._caps[(self._caps > i0) & (self._caps < i1)]
        cut_rows += [m + cap.size] if end else []
        value = np.concatenate([problem.b_upper[cap], self.cut_value[end]])
        cap = np.concatenate([cap, end]).astype(int)
        rows_i.append(m + np.arange(cap.size))
        J.append(ib + cap - i0)
        V.append(np.ones(cap.size))
        B.append(value / sig[cap])
        m += cap.size
        n_nonneg = m - n_zero
        # rotated cones ε_k² ≤ β_k as (β+1, 2ε, β−1) ∈ SOC3 (Clarabel: s = b − A·x ∈ K)
        k = np.arange(n + 1)
        base = m + 3 * k
        rows_i += [base, base + 1, base + 2]
        J += [ib + k, ie + k, ib + k]
        V += [-np.ones(n + 1), np.full(n + 1, -2.0), -np.ones(n + 1)]
        B.append(np.tile([1.0, 0.0, -1.0], n + 1))
        m += 3 * (n + 1)
        # interval-time cones δ_k·y_k ≥ 1 as (δ + y, 2, δ − y) ∈ SOC3
        root = np.sqrt(sig[i0 : i1 + 1])
        rho = 1.0 / (root[:-1] + root[1:])
        c0, c1 = rho * root[:-1], rho * root[1:]
        k = np.arange(n)
        base = m + 3 * k
        rows_i += [base, base, base, base + 2, base + 2, base + 2]
        J += [idd + k, ie + k, ie + k + 1, idd + k, ie + k, ie + k + 1]
        V += [-np.ones(n), -c0, -c1, -np.ones(n), c0, c1]
        B.append(np.tile([0.0, 2.0, 0.0], n))
        m += 3 * n
        A = sp.csc_matrix((np.concatenate(V), (np.concatenate(rows_i), np.concatenate(J))), shape=(m, nx))
        rhs = np.concatenate(B)
        # objective Σ 2Δ_k ρ_k δ_k, scaled to OBJECTIVE_SCALE at δ = 1 (b = σ), so that it is O(10) and
        # Clarabel's absolute gap is a relative one too (tiny motions have T ~ 1e-3 s)
        q = np.zeros(nx)
        q[idd:] = 2.0 * problem.delta[stages] * rho
        factor = OBJECTIVE_SCALE / max(float(q.sum()), 1e-300)
        q *= factor
        # Rows and columns stay in assembly order, with all limit rows and caps in one nonnegative cone: Clarabel
        # orders the KKT system itself (AMD), and one cone object instead of one per stage is cheaper to set up
        # and to loop over (UR5, N = 10⁴: −3 to −7 % Clarabel CPU time against per-stage cones interleaved by stage).
        clarabel = self._clarabel
        soc = clarabel.SecondOrderConeT(3)
        cones: list[object] = [clarabel.ZeroConeT(n_zero)] if n_zero else []
        if n_nonneg:
            cones.append(clarabel.NonnegativeConeT(n_nonneg))
        cones += [soc] * (2 * n + 1)
        at = [c for c in (i0, i1) if 0 < c < N]
        relaxed = self.intervals[at, 1] / sig[at] if at else np.zeros(0)
        return _SpanData(
            A, rhs, q, cones, np.arange(ib, ib + n + 1), n_nonneg, factor, np.array(cut_rows, dtype=int), relaxed
        )

    def _settings(self, base: dict[str, object]) -> object:
        settings = self._clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in {**base, **self.options}.items():
            setattr(settings, key, value)
        return settings

    def _clarabel_solve(self, d: _SpanData, settings: object) -> object:
        """Clarabel's solution of the span data ``d`` (no quadratic term); raises :data:`_CLARABEL_ERRORS`."""
        P = sp.csc_matrix((d.q.size, d.q.size))
        return self._clarabel.DefaultSolver(P, d.q, d.A, d.rhs, d.cones, settings).solve()

    def _attempt(self, base: dict[str, object]) -> tuple[SolveOutcome, np.ndarray | None]:
        t0 = time.perf_counter()
        if self._full is None:
            self._full = self._assemble(0, self.problem.N)
        d = self._full
        try:
            sol = self._clarabel_solve(d, self._settings(base))
        except _CLARABEL_ERRORS as exc:  # bad option or data
            return SolveOutcome(cp.SOLVER_ERROR, str(exc), 0, time.perf_counter() - t0), None
        raw = str(sol.status)
        status = CLARABEL_STATUS.get(raw, cp.SOLVER_ERROR)
        self.attempts.append(f"direct:{raw}")
        x = np.asarray(sol.x, dtype=float)
        b = x[d.beta_cols] * self.sigma if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) else None
        return SolveOutcome(status, raw, int(sol.iterations), time.perf_counter() - t0), b

    def _cvxpy_attempt(self) -> tuple[SolveOutcome, np.ndarray | None]:
        """The CVXPY model of the same problem (Clarabel defaults), the cascade's last step."""
        model = SocpModel(self.problem, "CLARABEL", solver_options={**self.options, "socp_backend": "cvxpy"})
        out = model._solve.solve()
        self.attempts.append(f"cvxpy:{out.raw_status}")
        value = model.b.value if out.ok else None
        return out, (None if value is None else np.asarray(value, dtype=float))

    def solve(self) -> SolveOutcome:
        """Solve; sets ``self.b.value``; Clarabel's status is kept verbatim.

        Cascade: the fast settings; if that does not end "Solved" (and is not infeasible), Clarabel with
        iterative refinement (:data:`FALLBACK_SETTINGS`), then with shorter steps
        (:data:`SHORT_STEP_SETTINGS`), then (N ≤ :data:`CVXPY_FALLBACK_MAX_N`) the CVXPY model. The first
        "Solved" outcome wins, else the last one with a solution; iterations and seconds add up.
        """
        seconds, iters = 0.0, 0
        if self.parts >= 2:
            split = self._solve_split()
            if split.ok:
                return split
            seconds, iters = split.seconds, split.iterations
            self.parts = 1  # a second solve() goes straight to the whole problem
        steps = [
            lambda: self._attempt(DIRECT_SETTINGS),
            lambda: self._attempt(FALLBACK_SETTINGS),
            lambda: self._attempt(SHORT_STEP_SETTINGS),
        ]
        if self.problem.N <= CVXPY_FALLBACK_MAX_N:
            steps.append(self._cvxpy_attempt)
        best: tuple[SolveOutcome, np.ndarray | None] | None = None
        for i, step in enumerate(steps):
            out, b = step()
            seconds, iters = seconds + out.seconds, iters + out.iterations
            if best is None or out.ok or not best[0].ok:
                best = (out, b)
            if out.status == cp.OPTIMAL or out.status.startswith("infeasible"):
                break
            if i + 1 < len(steps):
                log.info("socp/CLARABEL direct: %s after %d iterations; next attempt", out.raw_status, out.iterations)
        assert best is not None
        out, b = best
        if b is not None and self.intervals is not None and not self._within_intervals(b):
            # the relaxation's optimum left X: it is no certificate; solve the problem with every row
            log.info("socp/CLARABEL direct: the pruned problem's optimum leaves K ∩ L; solving with all rows")
            full = DirectClarabelSocp(self.problem, self.options, exact_prune=False)
            out = full.solve()
            self.attempts += ["relaxation left K ∩ L", *full.attempts]
            seconds, iters = seconds + out.seconds, iters + out.iterations
            b = full.b.value
        self.b.value = b
        return SolveOutcome(out.status, out.raw_status, iters, seconds)

    def _solve_split(self) -> SolveOutcome:
        """Solve the problem span by span between the :attr:`cuts`, with a certificate of optimality.

        Spans are solved in order. A span ends with the cap b_c ≤ :attr:`cut_value` at its last node c and the
        next span starts with b_c fixed to the value the first one reached, so the joined profile is one
        profile of the whole problem (polished to its rows exactly like the whole solve's) with duration T ≥ T*.
        The lower bound: replace the fixed start and the end cap by the cap b_c ≤ max X_c, which every feasible
        profile meets (:func:`feasible_intervals`). Each span's problem becomes a relaxation of the whole problem
        restricted to the span's stages, and the durations of the spans add up; its dual solution z stays
        dual-feasible for that relaxation when the multiplier of the fixed start is ≥ 0 (the span gains from a
        larger start, as it does at a reachability-limited cut), and −(b_relaxed · z) is then a lower bound on
        the span's share of T* (weak duality: q·x = r·x − z·(b − s) ≥ r·x − b·z for every feasible x, with the
        dual residual r = Aᵀz + q, which the solver makes ≈ 0; the term |r·x̂| at the span's solution is
        subtracted as well, so the bound holds to first order in r). Their sum D ≤ T*. The result is accepted when
        |T − D| ≤ :data:`SPLIT_GAP`·T, which bounds its excess over the optimum (a D above T would be a wrong
        bound). A span that ends below its cap or starts with a multiplier < 0 is merged with its neighbour and
        re-solved (at most a quarter of the cuts, at least 2); otherwise (a span not "Solved", more merges, a
        failed polish or a wider gap) :meth:`solve` solves the whole problem, and the spans' time and iterations
        count.

        Why it pays: Clarabel's time per iteration grows 15-17× for 10× N once the KKT system leaves the L2
        cache (UR5: N = 1000 fits, N = 10⁴ does not); spans of about :data:`SPLIT_STAGES` stay in it.
        """
        problem, N = self.problem, self.problem.N
        b = np.zeros(N + 1)
        seconds, iters = 0.0, 0
        settings = self._settings(SPLIT_SETTINGS)
        cuts, lows = [int(c) for c in self.cuts], []  # lows[j]: the lower bound of span j
        merges_left = max(2, (len(cuts) - 1) // 4)
        j = 0
        while j < len(cuts) - 1:
            i0, i1 = cuts[j], cuts[j + 1]
            t0 = time.perf_counter()
            d = self._assemble(i0, i1, start=float(b[i0]))
            try:
                sol = self._clarabel_solve(d, settings)
            except _CLARABEL_ERRORS as exc:
                return SolveOutcome(cp.SOLVER_ERROR, str(exc), iters, seconds + time.perf_counter() - t0)
            iters += int(sol.iterations)
            raw, z = str(sol.status), np.asarray(sol.z, dtype=float)
            if raw != "Solved":
                self.attempts.append(f"split:{raw} in stages {i0}-{i1}")
                return SolveOutcome(cp.SOLVER_ERROR, raw, iters, seconds + time.perf_counter() - t0)
            span = np.maximum(np.asarray(sol.x, dtype=float)[d.beta_cols] * self.sigma[i0 : i1 + 1], 0.0)
            seconds += time.perf_counter() - t0
            start_negative = i0 > 0 and z[d.cut_rows[0]] < 0.0
            below_cap = i1 < N and span[-1] < self.cut_value[i1] * (1.0 - SPLIT_ACTIVE)
            if (start_negative or below_cap) and merges_left == 0:
                self.attempts.append(f"split:too many merges at {i0}-{i1}")
                return SolveOutcome(cp.SOLVER_ERROR, "split merges", iters, seconds)
            merges_left -= int(start_negative or below_cap)
            if start_negative:
                # the span would gain from a smaller start: cut i0 is not where b* = max L; merge with the span before
                del cuts[j]
                lows.pop()
                j -= 1
                self.attempts.append(f"split:merged at {i0} (start multiplier < 0)")
                continue
            if below_cap:
                # the optimum of this span stays below the cap at i1: merge with the span after
                del cuts[j + 1]
                self.attempts.append(f"split:merged at {i1} (cap not reached)")
                continue
            rhs = d.rhs.copy()
            rhs[d.cut_rows] = d.cut_relaxed
            x = np.asarray(sol.x, dtype=float)
            residual = float(abs((d.A.T @ z + d.q) @ x))
            lows.append((-float(rhs @ z) - residual) / d.factor)
            b[i0 + 1 : i1 + 1] = span[1:]
            j += 1
        self.cuts = np.array(cuts)
        lower = float(sum(lows))
        t0 = time.perf_counter()
        b[0], b[-1] = problem.b_start, problem.b_end
        b, _, ok = polish(problem, b)
        duration = profile_duration(problem.s, b)
        gap = (duration - lower) / duration if ok and np.isfinite(duration) else np.inf
        seconds += time.perf_counter() - t0
        self.split_gap, self.split_lower = gap, lower
        if not -SPLIT_GAP <= gap <= SPLIT_GAP:  # also NaN
            self.attempts.append(f"split gap {gap:.2g}")
            log.info(
                "socp/CLARABEL direct: %d spans, gap %.2g > %g; solving the whole problem",
                len(cuts) - 1,
                gap,
                SPLIT_GAP,
            )
            return SolveOutcome(cp.SOLVER_ERROR, "split gap", iters, seconds)
        self.attempts.append(f"split:{len(cuts) - 1} spans, gap {gap:.2g}")
        self.notes = (f"solved in {len(cuts) - 1} spans; certified within {gap:.1g}·T of the optimum",)
        self.b.value = b
        return SolveOutcome(cp.OPTIMAL, "Solved", iters, seconds)

    def _within_intervals(self, b: np.ndarray) -> bool:
        """The certificate: b (N+1,) lies in X and meets the rows only the exact pruning dropped.

        Both to the solver's accuracy, :data:`RELAXATION_CHECK` (b relative to max X; the rows are normalised).
        """
        assert self.intervals is not None
        X, problem, rows = self.intervals, self.problem, self.problem.rows
        slack = RELAXATION_CHECK * max(1.0, float(X[:, 1].max(initial=0.0)))
        if not (np.all(b >= X[:, 0] - slack) and np.all(b <= X[:, 1] + slack)):
            return False
        caps = self._relaxed_caps
        if not np.all(b[caps] <= problem.b_upper[caps] + slack):
            return False
        value = rows.value(np.diff(b) / (2.0 * problem.delta), problem.b_hat(b))
        excess_hi = (value - rows.hi)[self._relaxed_hi]
        excess_lo = (rows.lo - value)[self._relaxed_lo]
        return bool(excess_hi.max(initial=0.0) <= RELAXATION_CHECK and excess_lo.max(initial=0.0) <= RELAXATION_CHECK)


class SocpModel:
    """The SOCP for one Problem, built once; with viscous friction the tangents are parameters.

    Parameters
    ----------
    problem : Problem
    solver : str
        CVXPY conic solver name.
    max_jump : float or None
        When set, also bound the torque jump at every interior grid point,
        |m_j(s_k)(a_k − a_{k−1})| ≤ max_jump·τmax_j (the ``smooth-socp`` formulation).
    solver_options : dict
        Passed to the solver.
    """

    def __init__(
        self,
        problem: Problem,
        solver: str,
        *,
        max_jump: float | None = None,
        solver_options: dict[str, object] | None = None,
    ) -> None:
        self.problem = problem
        self.polish_moves: list[float] = []
        self.failed_seconds, self.failed_iterations = 0.0, 0
        rows = problem.rows
        N, _ = rows.F.shape
        options = dict(solver_options or {})
        backend = str(options.pop("socp_backend", "direct"))
        split = bool(options.pop("socp_split", True))
        self.alpha: cp.Parameter | None = None
        self.beta: cp.Parameter | None = None
        self.solver = solver
        if backend == "direct" and solver == "CLARABEL" and max_jump is None and not rows.has_sqrt:
            # fast path: Clarabel data assembled directly (scaled, pruned); see DirectClarabelSocp
            t0 = time.perf_counter()
            self._solve = DirectClarabelSocp(problem, options, split=split)  # type: ignore[assignment]
            self.b = self._solve.b  # type: ignore[assignment]
            self.cvx = None
            self.build_time_s = time.perf_counter() - t0
            return
        solver_options = options
        A, S, point = _row_matrices(problem)
        lo, hi, H = rows.lo.ravel(), rows.hi.ravel(), rows.H.ravel()
        pos, neg, lin = np.flatnonzero(H > 0), np.flatnonzero(H < 0), np.flatnonzero(H == 0)

        b = cp.Variable(N + 1, name="b")
        e = cp.Variable(N + 1, name="e")
        d = cp.Variable(N, name="d")
        cons: list[cp.Constraint] = [
            cp.SOC(b + 1.0, cp.vstack([2.0 * e, b - 1.0]), axis=0),  # e_k² ≤ b_k
            cp.SOC(d + e[:-1] + e[1:], cp.vstack([2.0 * np.ones(N), d - e[:-1] - e[1:]]), axis=0),  # d(e+e') ≥ 1
            b[0] == problem.b_start,
            b[N] == problem.b_end,
            # e_0, e_N fixed to √b_0, √b_N: with b_0 = 0 met only to the solver's tolerance ε, e_0 ≈ √ε would
            # otherwise buy a start speed the profile does not have (T noise ~1e-7, CCP could not converge)
            e[0] == problem.sd_start,
            e[N] == problem.sd_end,
        ]
        finite_cap = np.isfinite(problem.b_upper)
        if finite_cap.any():
            cons.append(b[finite_cap] <= problem.b_upper[finite_cap])
        if lin.size:
            A_lin = A[lin]
            cons += [A_lin @ b <= hi[lin], A_lin @ b >= lo[lin]]
        self.alpha: cp.Parameter | None = None
        self.beta: cp.Parameter | None = None
        if pos.size or neg.size:
            # exact (convex) side: a lower bound of √ at each row's point. With weights (1 − θ, θ) on
            # (b_k, b_{k+1}) it is (1 − θ)e_k + θe_{k+1} ≤ √((1 − θ)b_k + θb_{k+1}) (concavity; exact at the
            # nodes); the midpoint scheme's own rows have a hypograph ê ≤ √b̂ of their own
            E_flat = rows.E.ravel()
            own_mid = np.zeros(E_flat.shape, dtype=bool)
            if problem.scheme == "midpoint":
                own_mid = E_flat == 0.0
                e_hat = cp.Variable(N, name="e_hat")
                b_hat = 0.5 * (b[:-1] + b[1:])
                cons.append(cp.SOC(b_hat + 1.0, cp.vstack([2.0 * e_hat, b_hat - 1.0]), axis=0))
            # concave side: the tangent √ ≈ α·b(point) + β at b̄, α = 1/(2√b̄), β = √b̄/2, one pair per row
            self._tangent_rows = np.concatenate([pos, neg])
            self.alpha = cp.Parameter(self._tangent_rows.size, nonneg=True, name="alpha")
            self.beta = cp.Parameter(self._tangent_rows.size, nonneg=True, name="beta")
            offset = 0
            for idx, concave_upper in ((pos, True), (neg, False)):
                if not idx.size:
                    continue
                Hs = H[idx]
                linear = A[idx] @ b
                mid = np.flatnonzero(own_mid[idx])
                root = S[idx] @ e
                if mid.size:
                    node_rows = np.flatnonzero(~own_mid[idx])
                    keep = sp.csr_matrix((np.ones(node_rows.size), (node_rows, node_rows)), shape=(idx.size, idx.size))
                    pick = sp.csr_matrix((np.ones(mid.size), (mid, point[idx[mid]])), shape=(idx.size, N))
                    root = keep @ (S[idx] @ e) + pick @ e_hat
                exact = linear + cp.multiply(Hs, root)
                ab = slice(offset, offset + idx.size)
                offset += idx.size
                tangent = linear + cp.multiply(Hs, cp.multiply(self.alpha[ab], S[idx] @ b) + self.beta[ab])
                if concave_upper:
                    cons += [tangent <= hi[idx], exact >= lo[idx]]
                else:
                    cons += [exact <= hi[idx], tangent >= lo[idx]]
        if max_jump is not None:
            cons += self._jump_rows(b, max_jump)
        objective = cp.Minimize(2.0 * problem.delta @ d)
        t0 = time.perf_counter()
        if self.alpha is not None:
            self.set_tangent(np.ones(N + 1))
        self.cvx = cp.Problem(objective, cons)
        self.solver = solver
        self._solve = CvxpySolve(self.cvx, solver, solver_options)
        self.build_time_s = time.perf_counter() - t0
        self.b = b

    def _jump_rows(self, b: cp.Variable, max_jump: float) -> list[cp.Constraint]:
        """|m_j(s_k)(a_k − a_{k−1})| ≤ δ·τmax_j at interior grid points k = 1…N−1."""
        problem = self.problem
        N = problem.N
        m = problem.nodes.m[1:-1] / problem.robot.torque_scale  # (N-1, n)
        delta = problem.delta
        a = cp.multiply(1.0 / (2.0 * delta), b[1:] - b[:-1])
        jump = a[1:] - a[:-1]  # (N-1,)
        n = m.shape[1]
        k = np.repeat(np.arange(N - 1), n)
        M = sp.csr_matrix((m.ravel(), (np.arange((N - 1) * n), k)), shape=((N - 1) * n, N - 1))
        return [cp.abs(M @ jump) <= max_jump]

    def set_tangent(self, b_bar: np.ndarray) -> None:
        """Linearise each row's √ from above at its own point's b on the grid profile ``b_bar`` (N+1,).

        α = 1/(2√b̄), β = √b̄/2 per viscous row, with b̄ the row's √ argument b̂ + E·a on ``b_bar``.
        """
        assert self.alpha is not None and self.beta is not None
        problem = self.problem
        b_bar = np.maximum(np.asarray(b_bar, dtype=float), 0.0)
        arg = problem.rows.sqrt_arg(np.diff(b_bar) / (2.0 * problem.delta), problem.b_hat(b_bar)).ravel()
        arg = arg[self._tangent_rows]
        floor = 1e-8 * max(1.0, float(np.max(arg, initial=0.0)))
        root = np.sqrt(np.maximum(arg, floor))
        self.alpha.value = 0.5 / root
        self.beta.value = 0.5 * root

    def _solve_once(self, method: str) -> tuple[np.ndarray, object]:
        outcome = self._solve.solve()
        try:
            if outcome.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
                raise infeasible_error(self.problem, method, self.solver, outcome.raw_status)
            check_outcome(outcome, method, self.solver)
            if self.b.value is None:
                raise SolverError(method, self.solver, outcome.raw_status, detail="no primal solution returned")
        except (InfeasibleError, SolverError):
            # a caller that retries (the friction loop) still counts this solve's time and iterations
            self.failed_seconds += outcome.seconds
            self.failed_iterations += outcome.iterations
            raise
        value = self.b.value
        b = np.maximum(np.asarray(value, dtype=float), 0.0)
        b[0], b[-1] = self.problem.b_start, self.problem.b_end
        b, moved, ok = polish(self.problem, b)
        self.polish_moves.append(moved)
        if not ok:
            log.warning("%s: the solver's profile was too far from feasible to polish", method)
        return b, outcome

    def run(
        self, method: str, *, ccp_tol: float = 1e-9, ccp_max_iter: int = 50
    ) -> tuple[Profile, str, str, int, float, tuple[float, ...], tuple[str, ...]]:
        """Solve (iterating when friction requires it).

        Returns (profile, status, solver_status, iterations, solve_time_s, history, notes).
        """
        problem = self.problem
        t_solve = 0.0
        iters = 0
        inaccurate = False
        history: list[float] = []
        notes: list[str] = []
        if self.alpha is None:
            b, out = self._solve_once(method)
            return (
                Profile.from_b(problem.s, b),
                "inaccurate" if out.inaccurate else "optimal",
                out.raw_status,
                out.iterations,
                out.seconds,
                (),
                tuple(getattr(self._solve, "notes", ())),
            )
        # Start from the optimum without viscous friction, then iterate tangents.
        # (the same Problem with its √b̂ coefficients zeroed: no second pinocchio pass in a formulation)
        start = copy.copy(problem)
        object.__setattr__(start, "rows", dataclasses.replace(problem.rows, H=np.zeros_like(problem.rows.H)))
        b_bar, out0 = SocpModel(start, self.solver, solver_options=self._solve.options)._solve_once(method)
        t_solve += out0.seconds
        iters += out0.iterations
        out = out0
        best_b, best_T = b_bar, np.inf
        for _ in range(ccp_max_iter):
            self.set_tangent(b_bar)
            failed = ""
            for lowered in range(5 if not history else 1):
                try:
                    b_bar, out = self._solve_once(method)
                    break
                except (InfeasibleError, SolverError) as exc:
                    if history:
                        # later tangents contain the previous iterate, so this is a numerical failure:
                        # keep the best iterate (feasible) and say so
                        failed = f"friction iteration {len(history) + 1} failed ({exc}); the best iterate is returned"
                        break
                    # Only the first tangents can be infeasible: the Coulomb-only optimum can be so fast that
                    # its tangents (≥ √ by √b̄/2 at b = 0) leave no slow profile. Lower the linearisation
                    # point, as toppra_friction does, then give up.
                    if isinstance(exc, SolverError) or lowered == 4:
                        raise
                    b_bar = b_bar / 4.0
                    notes.append("first friction tangents infeasible; linearisation point ÷4")
                    log.info(notes[-1])
                    self.set_tangent(b_bar)
            if failed:
                notes.append(failed)
                log.warning(failed)
                inaccurate = True
                break
            t_solve += out.seconds
            iters += out.iterations
            inaccurate |= out.inaccurate
            history.append(Profile.from_b(problem.s, b_bar).duration)
            if history[-1] < best_T:
                best_b, best_T = b_bar, history[-1]
            if len(history) >= 2:
                change = history[-1] - history[-2]
                if abs(change) <= ccp_tol * history[-1]:
                    break
                if change > 0:
                    # in exact arithmetic T never rises (the previous iterate is feasible for the new
                    # tangents); a rise is the solver's accuracy floor: stop and keep the best iterate
                    notes.append(
                        f"friction iterations stopped at the solver's accuracy: T rose by {change / history[-1]:.2g}·T"
                        f" at iteration {len(history)}; the best iterate is returned"
                    )
                    log.info(notes[-1])
                    break
        else:
            notes.append(f"friction iterations hit the cap ({ccp_max_iter}) before |ΔT| ≤ {ccp_tol:g}·T")
            log.warning(notes[-1])
        return (
            Profile.from_b(problem.s, best_b),
            "inaccurate" if inaccurate else "optimal",
            out.raw_status,
            iters + self.failed_iterations,
            t_solve + self.failed_seconds,
            tuple(history),
            tuple(notes),
        )


def _run(problem: Problem, method: str, solver: str | None, max_jump: float | None, **options: object) -> Result:
    name = resolve_solver(solver, needs_soc=True)
    ccp_tol = float(options.pop("ccp_tol", 1e-9))  # type: ignore[arg-type]
    ccp_max_iter = int(options.pop("ccp_max_iter", 50))  # type: ignore[arg-type]
    model = SocpModel(problem, name, max_jump=max_jump, solver_options=dict(options))
    profile, status, raw, iters, t_solve, history, notes = model.run(method, ccp_tol=ccp_tol, ccp_max_iter=ccp_max_iter)
    moved = max(model.polish_moves, default=0.0)
    if moved == float("inf"):
        notes = (*notes, "feasibility polish impossible: the solver's profile is too far from feasible")
    elif moved > 1e-9:
        notes = (*notes, f"feasibility polish moved b by up to {moved:.2g} (relative to max b)")
    settings: dict[str, object] = {"scheme": problem.scheme, "solver_options": dict(options)}
    if max_jump is not None:
        settings["max_jump"] = max_jump
    return Result(
        problem=problem,
        profile=profile,
        method=method,
        solver=name,
        status=status,
        solver_status=raw,
        timings=Timings(coefficients_s=problem.coefficient_time_s, build_s=model.build_time_s, solve_s=t_solve),
        settings=settings,
        iterations=iters,
        history=history,
        notes=notes,
    )


@register("socp", "Verscheure's SOCP in b = ṡ² (global optimum on the grid)")
def solve_socp(problem: Problem, solver: str | None = None, **options: object) -> Result:
    """Solve the time-optimal problem as one SOCP.

    Parameters
    ----------
    problem : Problem
    solver : str, optional
        Any installed CVXPY conic solver (default ``"CLARABEL"``).
    **options
        ``ccp_tol`` (1e-9) and ``ccp_max_iter`` (50) for viscous friction; the rest go to the solver.
    """
    return _run(problem, "socp", solver, None, **options)
