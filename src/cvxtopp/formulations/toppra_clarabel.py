"""TOPP-RA's stage LPs handed to Clarabel directly: the data of each stage assembled once, without CVXPY.

The 2-variable LP of stage k, min c·(u, x) over the rows lo_k ≤ Au_k·u + Ax_k·x ≤ hi_k, xlo ≤ x ≤ xhi and
tlo ≤ x + 2Δ_k·u ≤ thi, is Clarabel's standard form A·(u, x) + s = b, s ≥ 0, with one row per side:

    rows of A          b
    [ Au_k,s  Ax_k,s ]  b_k,s    the kept row sides (upper sides as they are, lower sides negated)
    [   0       1    ]  xhi
    [   0      −1    ]  −xlo
    [  2Δ_k     1    ]  thi
    [ −2Δ_k    −1    ]  −tlo

The 1-variable LP (max u at a fixed x) is the same with the x column moved to b, and the two LPs of a
controllable set (min x, max x) are one solve of two copies side by side. Only the row sides that can bind are
kept: a side whose range over stage k's polygon with x ∈ [0, b_upper_k] and x + 2Δ_k·u ∈ [0, b_upper_{k+1}]
(every LP of the passes lies in it) stays inside its bound by :data:`~.feasible_sets.PRUNE_MARGIN` has slack
everywhere on that polygon, so dropping it leaves the feasible set and every optimum unchanged (the ranges are
exact, :func:`~.stage_exact.row_ranges`). LPs with widened rows (the forward pass's retries) keep every side.
Each shape (variables, rows) has one Clarabel solver whose data is updated in place.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np

from ..compiled import HAVE_NUMBA
from .base import SolveOutcome
from .clarabel_setup import CLARABEL_STATUS, clarabel_settings
from .toppra_stages import StageData, StageSolver, register_direct_solver

__all__ = ["ClarabelStageSolver", "STAGE_LP_SETTINGS", "kept_sides"]

#: Clarabel settings of the direct stage LPs: tolerances tighter than the defaults (1e-8) so the sets agree with
#: the exact backend to ~1e-10; no iterative refinement, equilibration or static regularisation (each costs time
#: on a 2-variable LP and the rows are normalised already); longer steps (fewer iterations, as accurate). An LP
#: that does not end "Solved" is solved again with Clarabel's defaults.
STAGE_LP_SETTINGS: dict[str, object] = {
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
    "iterative_refinement_enable": False,
    "equilibrate_enable": False,
    "static_regularization_enable": False,
    "max_step_fraction": 0.999,
}

#: the pair's relative gap tolerance: far below the absolute one (1e-10), so the absolute gap decides
PAIR_GAP_REL = 1e-15

_OPTIMAL = ("optimal", "optimal_inaccurate")


def kept_sides(data: StageData) -> tuple[np.ndarray, np.ndarray]:
    """The row sides that can bind at each stage: (upper, lower), both of shape (N, r) bool.

    Every side is kept without the compiled kernels (the exact ranges would cost more than they save), with a
    non-finite b_upper, and at a stage whose polygon is empty.
    """
    keep_all = np.ones(data.Au.shape, dtype=bool)
    if not HAVE_NUMBA or not np.isfinite(data.x_upper).all():
        return keep_all, keep_all.copy()
    from .feasible_sets import PRUNE_MARGIN
    from .stage_exact import row_ranges

    X = np.column_stack([np.zeros(data.N + 1), data.x_upper])
    w_min, w_max, _ = row_ranges(data, X)  # ∓inf at an empty stage: every side kept there
    with np.errstate(invalid="ignore"):
        upper = ~(w_max <= data.hi - PRUNE_MARGIN)
        lower = ~(w_min >= data.lo + PRUNE_MARGIN)
    return upper, lower


def _pattern(n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """CSC pattern of the stage LP with m rows.

    n = 1: u on every row; n = 2: u on every row but xhi/xlo, x on all; n = 4: two copies of the n = 2 block
    on the diagonal, (u, x) on the first m/2 rows and (u', x') on the others.
    """
    if n == 1:
        return np.arange(m, dtype=np.int64), np.array([0, m], dtype=np.int64)
    if n == 4:
        half, (ind, ptr) = m // 2, _pattern(2, m // 2)
        return np.r_[ind, ind + half], np.r_[ptr, ptr[1:] + ptr[-1]]
    sides = m - 4
    u_rows = np.r_[np.arange(sides), sides + 2, sides + 3]
    return np.r_[u_rows, np.arange(m)].astype(np.int64), np.array([0, u_rows.size, u_rows.size + m], dtype=np.int64)


def _a_values(
    au: np.ndarray, ax: np.ndarray, counts: np.ndarray, two_delta: np.ndarray
) -> dict[int, tuple[np.ndarray, list[int]]]:
    """The CSC values of every stage's A, stage after stage, for n = 1, 2 and 4 variables (:func:`_pattern`).

    Parameters
    ----------
    au, ax : ndarray, shape (S,)
        The kept row sides' coefficients of u and x, stage after stage (``counts[k]`` at stage k).
    counts : ndarray of int, shape (N,)
    two_delta : ndarray, shape (N,)

    Returns
    -------
    dict
        n → (values, offsets): stage k's values are ``values[offsets[k]:offsets[k + 1]]``.
    """
    N = counts.size
    start = np.concatenate([[0], np.cumsum(counts)])
    stage = np.repeat(np.arange(N), counts)  # the stage of every kept side
    within = np.arange(start[-1]) - start[stage]  # its place among its stage's sides
    out: dict[int, tuple[np.ndarray, list[int]]] = {}
    # n = 1: [au (c_k), 2Δ, −2Δ] per stage
    offsets = start + 2 * np.arange(N + 1)
    values = np.empty(offsets[-1])
    values[offsets[stage] + within] = au
    values[offsets[:-1] + counts] = two_delta
    values[offsets[:-1] + counts + 1] = -two_delta
    out[1] = (values, offsets.tolist())
    # n = 2: [au (c_k), 2Δ, −2Δ, ax (c_k), 1, −1, 1, −1]; n = 4: that block twice
    for n, copies in ((2, 1), (4, 2)):
        size = 2 * counts + 6
        offsets = np.concatenate([[0], np.cumsum(copies * size)])
        values = np.empty(offsets[-1])
        for copy in range(copies):
            o = offsets[:-1] + copy * size
            values[o[stage] + within] = au
            values[o + counts] = two_delta
            values[o + counts + 1] = -two_delta
            values[o[stage] + counts[stage] + 2 + within] = ax
            for j, one in enumerate((1.0, -1.0, 1.0, -1.0)):
                values[o + 2 * counts + 2 + j] = one
        out[n] = (values, offsets.tolist())
    return out


class ClarabelStageSolver(StageSolver):
    """The stage LPs of one :class:`StageData` solved by Clarabel on directly assembled data.

    Raw statuses are Clarabel's own; iterations are Clarabel's (both attempts when a second one runs).

    Parameters
    ----------
    data : StageData
        Rows (N, r), 2Δ (N,), b_upper (N+1,).
    options : mapping
        Clarabel settings by name, applied over :data:`STAGE_LP_SETTINGS` (and over Clarabel's defaults in
        the second attempt).
    prune : bool
        Keep only the row sides that can bind (:func:`kept_sides`); False keeps every side.
    """

    name = "CLARABEL"

    def __init__(self, data: StageData, options: Mapping[str, object] | None = None, prune: bool = True) -> None:
        import clarabel

        t0 = time.perf_counter()
        super().__init__(data)
        options = dict(options or {})
        if prune:
            upper, lower = kept_sides(data)
        else:
            upper = lower = np.ones(data.Au.shape, dtype=bool)
        bounds = np.concatenate([data.hi, -data.lo], axis=1)
        self._all_kept = bool(upper.all() and lower.all())
        keep = np.concatenate([upper, lower], axis=1) & np.isfinite(bounds)  # a side at ±inf bounds nothing
        self.kept = int(keep.sum())
        # the kept sides of every stage as rows Au·u + Ax·x ≤ b (lower sides negated), stage after stage
        self._au = np.concatenate([data.Au, -data.Au], axis=1)[keep]
        self._ax = np.concatenate([data.Ax, -data.Ax], axis=1)[keep]
        self._b = bounds[keep]
        counts = keep.sum(axis=1)
        self._start = np.concatenate([[0], np.cumsum(counts)]).tolist()
        self._A = _a_values(self._au, self._ax, counts, data.two_delta)
        self._clarabel = clarabel
        self._settings = clarabel_settings(STAGE_LP_SETTINGS, options, presolve_enable=False)
        # presolve would drop rows with infinite bounds and forbid data updates; the bounds are finite
        self._fallback = clarabel_settings({}, options, presolve_enable=False)
        # the pair's duality gap is the sum of its two LPs': relative to |max x| it would leave min x (often 0)
        # off by up to 1e-10·max x, so the pair stops on the absolute gap alone (each LP's gap ≤ 1e-10)
        self._pair_settings = clarabel_settings(
            {**STAGE_LP_SETTINGS, "tol_gap_rel": PAIR_GAP_REL}, options, presolve_enable=False
        )
        self._options = options
        self._solvers: dict[tuple[int, int], list[object]] = {}  # (variables, rows) → [solver, stage of its A]
        self._full: ClarabelStageSolver | None = None  # every row side, for the LPs with widened rows
        self.fallbacks = 0
        self.build_time_s = time.perf_counter() - t0

    def _make(self, n: int, q: np.ndarray, A: np.ndarray, b: np.ndarray, settings: object) -> object:
        """A new Clarabel solver on the data (A given as its CSC values, pattern of :func:`_pattern`)."""
        import scipy.sparse as sp  # here, not at import: a solve by another method never loads it

        m = b.size
        indices, indptr = _pattern(n, m)
        matrix = sp.csc_matrix((A, indices, indptr), shape=(m, n))
        cones = [self._clarabel.NonnegativeConeT(m)]
        return self._clarabel.DefaultSolver(sp.csc_matrix((n, n)), q, matrix, b, cones, settings)

    def _a_values(self, n: int, k: int) -> np.ndarray:
        """The CSC values of stage k's A for n variables (pattern of :func:`_pattern`), a view."""
        values, offsets = self._A[n]
        return values[offsets[k] : offsets[k + 1]]

    def _solve(
        self, n: int, k: int, q: np.ndarray, b: np.ndarray, t0: float
    ) -> tuple[list[float] | None, SolveOutcome]:
        shape = (n, b.size)
        entry = self._solvers.get(shape)
        if entry is None:
            settings = self._pair_settings if n == 4 else self._settings
            entry = self._solvers[shape] = [self._make(n, q, self._a_values(n, k), b, settings), k, q]
        elif entry[1] != k:  # A changes with the stage only
            entry[0].update(q=q, A=self._a_values(n, k), b=b)  # type: ignore[attr-defined]  # clarabel: no types
            entry[1], entry[2] = k, q
        elif entry[2] is not q:
            entry[0].update(q=q, b=b)  # type: ignore[attr-defined]
            entry[2] = q
        else:
            entry[0].update(b=b)  # type: ignore[attr-defined]
        sol = entry[0].solve()  # type: ignore[attr-defined]
        raw = str(sol.status)
        iterations = sol.iterations
        if raw == "Solved":
            return sol.x, SolveOutcome("optimal", raw, iterations, time.perf_counter() - t0)
        status = CLARABEL_STATUS.get(raw, "solver_error")
        if n == 4:  # a pair not "Solved" is returned as it is: the caller solves its two LPs apart
            return None, SolveOutcome(status, raw, int(iterations), time.perf_counter() - t0)
        if not status.startswith("infeasible"):
            self.fallbacks += 1  # a second attempt from scratch with Clarabel's default tolerances
            sol = self._make(n, q, self._a_values(n, k), b, self._fallback).solve()  # type: ignore[attr-defined]
            raw = str(sol.status)
            status = CLARABEL_STATUS.get(raw, "solver_error")
            iterations += int(sol.iterations)
        value = sol.x if status in _OPTIMAL else None
        return value, SolveOutcome(status, raw, int(iterations), time.perf_counter() - t0)

    def lp2(
        self, k: int, c: tuple[float, float], xlo: float, xhi: float, tlo: float, thi: float
    ) -> tuple[np.ndarray, SolveOutcome]:
        t0 = time.perf_counter()
        b = np.concatenate([self._b[self._start[k] : self._start[k + 1]], (xhi, -xlo, thi, -tlo)])
        z, out = self._solve(2, k, np.array(c, dtype=float), b, t0)
        return (np.array(z, dtype=float) if z is not None else np.full(2, np.nan)), out

    def lp2_pair(
        self, k: int, xlo: float, xhi: float, tlo: float, thi: float
    ) -> tuple[np.ndarray | None, SolveOutcome]:
        """min x and max x of the 2-variable LP at stage k, as one Clarabel solve of the two copies side by side.

        Both copies have the same feasible set, so the pair is infeasible exactly when each LP is. Returns
        (min x, max x) or None, and the outcome.
        """
        t0 = time.perf_counter()
        rows, box = self._b[self._start[k] : self._start[k + 1]], (xhi, -xlo, thi, -tlo)
        z, out = self._solve(4, k, _MIN_MAX_X, np.concatenate([rows, box, rows, box]), t0)
        return (None if z is None else np.array((z[1], z[3]))), out

    def lp1(self, k: int, x: float, tlo: float, thi: float, relax: float = 0.0) -> tuple[float, SolveOutcome]:
        if relax > 0.0 and not self._all_kept:  # widened rows: every side (a dropped one might bind)
            if self._full is None:
                self._full = ClarabelStageSolver(self.data, self._options, prune=False)
            return self._full.lp1(k, x, tlo, thi, relax)
        t0 = time.perf_counter()
        i0, i1 = self._start[k], self._start[k + 1]
        rows = self._b[i0:i1] - self._ax[i0:i1] * x
        if relax:
            rows += relax
        u, out = self._solve(1, k, _MAX_U, np.concatenate([rows, (thi - x, x - tlo)]), t0)
        return (u[0] if u is not None else float("nan")), out


_MAX_U = np.array([-1.0])
_MIN_MAX_X = np.array([0.0, 1.0, 0.0, -1.0])


def _factory(data: StageData, options: dict[str, object]) -> StageSolver:
    return ClarabelStageSolver(data, options)


register_direct_solver("CLARABEL", _factory)
