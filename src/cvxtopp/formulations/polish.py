"""Exact feasibility polish of a grid profile b (used after interior-point solves).

An interior-point solver meets the limit rows only to a residual relative to the problem's norms; after
a is eliminated (a_k = (b_{k+1} − b_k)/(2Δ_k)) the row coefficients grow like 1/Δ, so a relative residual of
1e-8 can be an absolute row excess of 1e-5 near the path ends, where b is small. The polish removes that
excess exactly, by one backward sweep that moves each b_k the least distance that makes row k hold given
the already-final b_{k+1} (row 0, whose b_0 is fixed, is folded into the choice of b_1):

    b_k ← clip(b_k, I_k),   I_k = {x ∈ [0, b_upper_k] : lo_k ≤ P_k x + Q_k b_{k+1} + h_k ≤ hi_k}

where P_k, Q_k are the row coefficients of b_k, b_{k+1} and h_k is the viscous term H·√b̂ frozen at the
incoming profile (a second-order effect of the tiny moves). Each I_k is an intersection of intervals, so the
sweep is exact to floating point. It returns the largest relative move, which callers report; a move
beyond what the solver's tolerance explains means the solution was not accurate.
"""

from __future__ import annotations

import numpy as np

from ..compiled import jit
from ..problem import Problem

__all__ = ["polish"]


@jit
def _interval(coef, lo, hi):  # pragma: no cover - compiled
    """{x : lo ≤ coef·x ≤ hi} over the rows with coef ≠ 0, as (lower, upper)."""
    lower = -np.inf
    upper = np.inf
    for i in range(coef.shape[0]):
        c = coef[i]
        if c > 0.0:
            lower = max(lower, lo[i] / c)
            upper = min(upper, hi[i] / c)
        elif c < 0.0:
            lower = max(lower, hi[i] / c)
            upper = min(upper, lo[i] / c)
    return lower, upper


@jit
def _clip(out, k, lower, upper, cap, slack):  # pragma: no cover - compiled
    """Move out[k] the least into [max(lower, 0), min(upper, cap_k)]; False when that is empty."""
    lower = max(lower, 0.0)
    upper = min(upper, cap[k])
    if lower > upper + slack:
        return False
    out[k] = min(max(out[k], lower), upper) if lower <= upper else 0.5 * (lower + upper)
    return True


@jit
def _sweeps(P, Q, lo, hi, cap, out, slack):  # pragma: no cover - compiled
    """The backward then forward sweep of :func:`polish` on ``out`` (N+1,) in place; False if one failed."""
    N = P.shape[0]
    for k in range(N - 1, 0, -1):  # row k, choose b_k given b_{k+1}
        lower, upper = _interval(P[k], lo[k] - Q[k] * out[k + 1], hi[k] - Q[k] * out[k + 1])
        if not _clip(out, k, lower, upper, cap, slack):
            return False
    for k in range(N - 1):  # row k, choose b_{k+1} given b_k
        lower, upper = _interval(Q[k], lo[k] - P[k] * out[k], hi[k] - P[k] * out[k])
        if k == N - 2:  # the last row also constrains b_{N-1}, with b_N fixed
            l2, u2 = _interval(P[N - 1], lo[N - 1] - Q[N - 1] * out[N], hi[N - 1] - Q[N - 1] * out[N])
            lower, upper = max(lower, l2), min(upper, u2)
        if not _clip(out, k + 1, lower, upper, cap, slack):
            return False
    return True


#: an interval of the sweeps may be empty by this much (relative to max b) before the polish gives up
EMPTY_SLACK = 1e-10


def polish(problem: Problem, b: np.ndarray) -> tuple[np.ndarray, float, bool]:
    """Make ``b`` (shape (N+1,)) satisfy every limit row exactly, moving it as little as possible.

    A backward sweep (k = N−1…1) clips b_k into row k's interval given b_{k+1}; a forward sweep
    (k = 0…N−2) then clips b_{k+1} into row k's interval given b_k (and, at the end, row N−1's interval
    given the fixed b_N), which repairs the rows next to the fixed b_0. The sweeps are compiled with numba
    when it is installed (plain Python loops over numpy rows otherwise, about a hundred times slower).
    An interval empty by at most :data:`EMPTY_SLACK`·max(b) gives its midpoint: at a pinch of the maximum
    velocity curve two rows fix b_k given b_{k+1}, and a b_{k+1} a hair too high leaves the interval empty by
    ~1e-13 (``test_polish_passes_a_pinch_of_the_maximum_velocity_curve``); the rows then hold to ~1e-11.

    Returns
    -------
    b : ndarray, shape (N+1,)
        The polished grid values (b_0 and b_N unchanged).
    moved : float
        max_k |Δb_k| / max(b), the largest relative move.
    ok : bool
        False when some interval was empty (the input was too far from feasible to polish); ``b`` is then
        returned unchanged.
    """
    rows = problem.rows
    b_in = np.maximum(np.asarray(b, dtype=float), 0.0)
    a_in = np.diff(b_in) / (2.0 * problem.delta)
    if rows.violation(a_in, problem.b_hat(b_in)).max(initial=0.0) == 0.0 and (b_in <= problem.b_upper).all():
        return b_in, 0.0, True  # already exactly feasible: nothing to move
    w0, w1 = problem.weights
    two_delta = 2.0 * problem.delta[:, None]
    P = np.ascontiguousarray(-rows.F / two_delta + w0 * rows.G)
    Q = np.ascontiguousarray(rows.F / two_delta + w1 * rows.G)
    h = rows.H * np.sqrt(rows.sqrt_arg(a_in, problem.b_hat(b_in)))  # each √ at its row's own point, held fixed
    lo, hi = np.ascontiguousarray(rows.lo - h), np.ascontiguousarray(rows.hi - h)
    out = b_in.copy()
    scale = max(float(b_in.max(initial=0.0)), 1e-300)
    if not _sweeps(P, Q, lo, hi, np.ascontiguousarray(problem.b_upper, dtype=float), out, EMPTY_SLACK * scale):
        return b_in, float("inf"), False
    return out, float(np.max(np.abs(out - b_in)) / scale), True
