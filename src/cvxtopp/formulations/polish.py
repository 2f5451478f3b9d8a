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

from ..problem import Problem

__all__ = ["polish"]


def _interval(coef: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """{x : lo ≤ coef·x ≤ hi} for rows with coef ≠ 0, as (lower, upper)."""
    pos, neg = coef > 0, coef < 0
    lower, upper = -np.inf, np.inf
    if pos.any():
        lower = max(lower, float(np.max(lo[pos] / coef[pos])))
        upper = min(upper, float(np.min(hi[pos] / coef[pos])))
    if neg.any():
        lower = max(lower, float(np.max(hi[neg] / coef[neg])))
        upper = min(upper, float(np.min(lo[neg] / coef[neg])))
    return lower, upper


def polish(problem: Problem, b: np.ndarray) -> tuple[np.ndarray, float, bool]:
    """Make ``b`` (shape (N+1,)) satisfy every limit row exactly, moving it as little as possible.

    A backward sweep (k = N−1…1) clips b_k into row k's interval given b_{k+1}; a forward sweep
    (k = 0…N−2) then clips b_{k+1} into row k's interval given b_k (and, at the end, row N−1's interval
    given the fixed b_N), which repairs the rows next to the fixed b_0.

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
    N = problem.N
    b_in = np.maximum(np.asarray(b, dtype=float), 0.0)
    a_in = np.diff(b_in) / (2.0 * problem.delta)
    if rows.violation(a_in, problem.b_hat(b_in)).max(initial=0.0) == 0.0 and (b_in <= problem.b_upper).all():
        return b_in, 0.0, True  # already exactly feasible: nothing to move
    w0, w1 = problem.weights
    two_delta = 2.0 * problem.delta[:, None]
    P = -rows.F / two_delta + w0 * rows.G
    Q = rows.F / two_delta + w1 * rows.G
    h = rows.H * np.sqrt(np.maximum(problem.b_hat(b_in), 0.0))[:, None]
    lo, hi = rows.lo - h, rows.hi - h
    cap = problem.b_upper
    out = b_in.copy()
    scale = max(float(b_in.max(initial=0.0)), 1e-300)
    slack = 1e-12 * scale

    def clip(k: int, lower: float, upper: float) -> bool:
        lower, upper = max(lower, 0.0), min(upper, float(cap[k]))
        if lower > upper + slack:
            return False
        out[k] = min(max(out[k], lower), upper) if lower <= upper else 0.5 * (lower + upper)
        return True

    for k in range(N - 1, 0, -1):  # row k, choose b_k given b_{k+1}
        if not clip(k, *_interval(P[k], lo[k] - Q[k] * out[k + 1], hi[k] - Q[k] * out[k + 1])):
            return b_in, float("inf"), False
    for k in range(N - 1):  # row k, choose b_{k+1} given b_k
        lower, upper = _interval(Q[k], lo[k] - P[k] * out[k], hi[k] - P[k] * out[k])
        if k == N - 2:  # the last row also constrains b_{N-1}, with b_N fixed
            l2, u2 = _interval(P[N - 1], lo[N - 1] - Q[N - 1] * out[N], hi[N - 1] - Q[N - 1] * out[N])
            lower, upper = max(lower, l2), min(upper, u2)
        if not clip(k + 1, lower, upper):
            return b_in, float("inf"), False
    return out, float(np.max(np.abs(out - b_in)) / scale), True
