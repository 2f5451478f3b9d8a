"""Exact 2-variable stage LPs for TOPP-RA (``--solver exact``), without CVXPY.

Every TOPP-RA stage LP (Pham & Pham, IEEE T-RO 2018, §IV) has two variables (u, x) and a handful of
half-planes (two per limit row, two state bounds, two bounds on the next state x + 2Δ·u). Its optimum over
a linear objective w = c·(u, x) is found exactly by a change of variables (v, w) followed by Fourier–Motzkin
elimination of v (Fourier 1827; Motzkin 1936): for half-planes a_i·v + b_i·w ≤ c_i, every pair (i, j) with
a_i > 0 > a_j gives (a_i·b_j − a_j·b_i)·w ≤ a_i·c_j − a_j·c_i, the rows with a_i = 0 bound w directly, and
the intersection of these intervals is the exact projection [w_min, w_max] of the feasible polygon. With m
half-planes this costs O(m²) flops, about 100 for the 6-DoF torque rows, and no iterations; it is the same
answer a simplex or Seidel's algorithm (Seidel 1991) would give, to floating-point rounding.

The passes (controllable sets, the greedy pass's targets, greedy forward pass, reachable sets) only need
such projections, so the backend offers them as whole-pass kernels (``controllable_sets``,
``greedy_targets``, ``greedy_forward``, ``reachable_sets``) that
:class:`~cvxtopp.formulations.toppra_passes.Passes` calls when present; ``lp2`` and ``lp1`` implement the
per-stage :class:`~cvxtopp.formulations.toppra_stages.StageSolver` interface with the same kernels. The kernels
are compiled with numba (a core dependency) and run as plain Python without it (same numbers, slower).

Infeasibility tolerance: a projection whose bounds cross by at most ``1e-12·max(1, |w|)`` (rounding on a
set that is a single point, e.g. K_N = {b_N}) is taken as that point; the forward step accepts a u-range
crossed by at most ``1e-9·max(1, |u|)`` (x_k on the boundary of K_k), far below grid_violation's 1e-6.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ..compiled import HAVE_NUMBA, jit
from .base import SolveOutcome
from .toppra_passes import TRIM_GAIN, TRIM_ITERATIONS, TRIM_SLACK, TRIM_TOL
from .toppra_stages import StageData, StageSolver, register_stage_solver

log = logging.getLogger(__name__)

__all__ = ["ExactStageSolver", "HAVE_NUMBA", "row_ranges"]

_SET_TOL = 1e-12
_STEP_TOL = 1e-9


@jit
def _project(a, b, c, m):  # pragma: no cover - compiled
    """Range [w_lo, w_hi] of w over {(v, w) : a_i·v + b_i·w ≤ c_i, i < m}; ok = 0 when empty."""
    w_lo = -np.inf
    w_hi = np.inf
    ok = 1
    for i in range(m):
        if a[i] == 0.0:
            if b[i] > 0.0:
                w_hi = min(w_hi, c[i] / b[i])
            elif b[i] < 0.0:
                w_lo = max(w_lo, c[i] / b[i])
            elif c[i] < -_SET_TOL * (1.0 + abs(c[i])):
                ok = 0
    for i in range(m):
        if a[i] > 0.0:
            for j in range(m):
                if a[j] < 0.0:
                    coef = a[i] * b[j] - a[j] * b[i]
                    rhs = a[i] * c[j] - a[j] * c[i]
                    if coef > 0.0:
                        w_hi = min(w_hi, rhs / coef)
                    elif coef < 0.0:
                        w_lo = max(w_lo, rhs / coef)
                    elif rhs < -_SET_TOL * (abs(a[i] * c[j]) + abs(a[j] * c[i]) + 1e-300):
                        ok = 0
    if w_lo > w_hi:
        scale = max(1.0, abs(w_lo), abs(w_hi))
        if w_lo - w_hi <= _SET_TOL * scale:
            mid = 0.5 * (w_lo + w_hi)
            w_lo = mid
            w_hi = mid
        else:
            ok = 0
    return w_lo, w_hi, ok


@jit
def _fill(au, ax, lo, hi, dd, xlo, xhi, tlo, thi, cu, cx, a, b, c):  # pragma: no cover - compiled
    """Half-planes of one stage LP in (v, w) with w = cu·u + cx·x; returns their number."""
    r = au.shape[0]
    m = 0
    # generic half-plane p·u + q·x ≤ h, written in (v, w)
    for s in range(2 * r + 4):
        if s < 2 * r:
            i = s // 2
            if s % 2 == 0:
                p, q, h = au[i], ax[i], hi[i]
            else:
                p, q, h = -au[i], -ax[i], -lo[i]
            if not np.isfinite(h):
                continue
        elif s == 2 * r:
            p, q, h = 0.0, 1.0, xhi
        elif s == 2 * r + 1:
            p, q, h = 0.0, -1.0, -xlo
        elif s == 2 * r + 2:
            p, q, h = dd, 1.0, thi
        else:
            p, q, h = -dd, -1.0, -tlo
        if cu != 0.0:  # v = x, u = (w − cx·x)/cu
            a[m] = q - p * cx / cu
            b[m] = p / cu
        else:  # v = u, x = w/cx
            a[m] = p
            b[m] = q / cx
        c[m] = h
        m += 1
    return m


@jit
def _lp2(au, ax, lo, hi, dd, xlo, xhi, tlo, thi, cu, cx, a, b, c):  # pragma: no cover - compiled
    """min cu·u + cx·x over one stage; returns (u, x, ok)."""
    m = _fill(au, ax, lo, hi, dd, xlo, xhi, tlo, thi, cu, cx, a, b, c)
    w_lo, w_hi, ok = _project(a, b, c, m)
    if ok == 0:
        return np.nan, np.nan, 0
    w = w_lo
    # the other coordinate v at w: the midpoint of its interval (the optimal face's centre)
    v_lo = -np.inf
    v_hi = np.inf
    for i in range(m):
        rhs = c[i] - b[i] * w
        if a[i] > 0.0:
            v_hi = min(v_hi, rhs / a[i])
        elif a[i] < 0.0:
            v_lo = max(v_lo, rhs / a[i])
    if not np.isfinite(v_lo):
        v_lo = v_hi
    if not np.isfinite(v_hi):
        v_hi = v_lo
    v = 0.5 * (v_lo + v_hi)
    if cu != 0.0:
        x = v
        u = (w - cx * x) / cu
    else:
        u = v
        x = w / cx
    return u, x, 1


@jit
def _u_max(au, ax, lo, hi, dd, x, tlo, thi, relax):  # pragma: no cover - compiled
    """max u with rows at fixed x (widened by relax) and tlo ≤ x + dd·u ≤ thi; returns (u, ok)."""
    r = au.shape[0]
    u_lo = (tlo - x) / dd
    u_hi = (thi - x) / dd
    ok = 1
    for i in range(r):
        rl = lo[i] - ax[i] * x - relax
        rh = hi[i] - ax[i] * x + relax
        if au[i] > 0.0:
            u_hi = min(u_hi, rh / au[i])
            u_lo = max(u_lo, rl / au[i])
        elif au[i] < 0.0:
            u_hi = min(u_hi, rl / au[i])
            u_lo = max(u_lo, rh / au[i])
        elif rl > _STEP_TOL * (1.0 + abs(rl)) or rh < -_STEP_TOL * (1.0 + abs(rh)):
            ok = 0
    if u_lo > u_hi and u_lo - u_hi > _STEP_TOL * max(1.0, abs(u_lo), abs(u_hi)):
        ok = 0
    return u_hi, ok


@jit
def _controllable(Au, Ax, lo, hi, dd, x_upper, b_end, K):  # pragma: no cover - compiled
    """K_k for k = N…0 into K (N+1, 2); returns the first empty stage or −1."""
    N, r = Au.shape
    m_max = 2 * r + 4
    a = np.empty(m_max)
    b = np.empty(m_max)
    c = np.empty(m_max)
    K[N, 0] = b_end
    K[N, 1] = b_end
    for k in range(N - 1, -1, -1):
        m = _fill(Au[k], Ax[k], lo[k], hi[k], dd[k], 0.0, x_upper[k], K[k + 1, 0], K[k + 1, 1], 0.0, 1.0, a, b, c)
        x_lo, x_hi, ok = _project(a, b, c, m)
        if ok == 0:
            return k
        x_lo = max(x_lo, 0.0)
        x_hi = min(x_hi, x_upper[k])
        K[k, 0] = x_lo
        K[k, 1] = max(x_hi, x_lo)
    return -1


@jit
def _forward(Au, Ax, lo, hi, dd, K, x0, x):  # pragma: no cover - compiled
    """Greedy forward pass into x (N+1,); returns the first failing stage or −1."""
    N = Au.shape[0]
    x[0] = min(max(x0, K[0, 0]), K[0, 1])
    for k in range(N):
        tlo = K[k + 1, 0]
        thi = K[k + 1, 1]
        u, ok = _u_max(Au[k], Ax[k], lo[k], hi[k], dd[k], x[k], tlo, thi, 0.0)
        if ok == 0:
            return k
        x[k + 1] = min(max(x[k] + dd[k] * u, tlo), thi)
    return -1


@jit
def _falls(au, ax, lo, hi, dd):  # pragma: no cover - compiled
    """True when the stage's largest next state can fall as x rises (StageData.falling_stages)."""
    for i in range(au.shape[0]):
        if not (np.isfinite(lo[i]) or np.isfinite(hi[i])):
            continue
        t = dd * ax[i]
        if (au[i] > 0.0 and t > au[i]) or (au[i] < 0.0 and t < au[i]):
            return True
    return False


@jit
def _next_max(au, ax, lo, hi, dd, x, tlo, thi):  # pragma: no cover - compiled
    """f(x): the largest next state x + dd·u from x (clipped to [tlo, thi]); ok = 0 when x has no step."""
    u, ok = _u_max(au, ax, lo, hi, dd, x, tlo, thi, 0.0)
    return min(max(x + dd * u, tlo), thi), ok


@jit
def _trim(au, ax, lo, hi, dd, x_lo, x_hi, tlo, thi, a, b, c, tol, gain, slack, iterations):  # pragma: no cover
    """``Passes._trim`` with exact projections: (trimmed top, number of LPs)."""
    scale = max(1.0, thi)
    n = 1
    f_hi, ok = _next_max(au, ax, lo, hi, dd, x_hi, tlo, thi)
    if ok == 0 or f_hi >= min(x_hi, thi) - tol * scale:
        return x_hi, n
    n += 1
    m = _fill(au, ax, lo, hi, dd, x_lo, x_hi, tlo, thi, -dd, -1.0, a, b, c)  # w = −(x + dd·u)
    w_lo, _, ok = _project(a, b, c, m)
    if ok == 0:
        return x_hi, n
    best = min(-w_lo, thi)
    if best <= f_hi + gain * scale:
        return x_hi, n
    n += 1
    m = _fill(au, ax, lo, hi, dd, x_lo, x_hi, best - slack * scale, thi, 0.0, -1.0, a, b, c)  # w = −x
    w_lo, _, ok = _project(a, b, c, m)
    if ok == 0:
        return x_hi, n
    xa = min(max(-w_lo, x_lo), x_hi)
    n += 1
    f_a, ok = _next_max(au, ax, lo, hi, dd, xa, tlo, thi)
    if ok == 0:
        return x_hi, n
    ga = f_a - xa
    xb = x_hi
    gb = f_hi - x_hi
    if ga <= 0.0:
        return xa, n
    side = 0
    for _ in range(iterations):
        xc = xb - gb * (xb - xa) / (gb - ga)
        n += 1
        f_c, ok = _next_max(au, ax, lo, hi, dd, xc, tlo, thi)
        if ok == 0:
            break
        gc = f_c - xc
        if abs(gc) <= tol * scale:
            return xc, n
        if gc > 0.0:
            xa = xc
            ga = gc
            if side > 0:
                gb *= 0.5
            side = 1
        else:
            xb = xc
            gb = gc
            if side < 0:
                ga *= 0.5
            side = -1
    return xa, n


@jit
def _targets(Au, Ax, lo, hi, dd, x_upper, K, T, tol, gain, slack, iterations):  # pragma: no cover - compiled
    """``Passes._targets`` into T (N+1, 2); returns (number of LPs, ok) with ok = 0 when a set became empty."""
    N, r = Au.shape
    m_max = 2 * r + 4
    a = np.empty(m_max)
    b = np.empty(m_max)
    c = np.empty(m_max)
    T[:, :] = K
    n_lps = 0
    for k in range(N - 1, -1, -1):
        tlo = T[k + 1, 0]
        thi = T[k + 1, 1]
        if T[k + 1, 0] != K[k + 1, 0] or T[k + 1, 1] != K[k + 1, 1]:
            n_lps += 2
            m = _fill(Au[k], Ax[k], lo[k], hi[k], dd[k], 0.0, x_upper[k], tlo, thi, 0.0, 1.0, a, b, c)
            x_lo, x_hi, ok = _project(a, b, c, m)
            if ok == 0:
                return n_lps, 0
            x_lo = max(x_lo, 0.0)
            x_hi = min(x_hi, x_upper[k])
            T[k, 0] = x_lo
            T[k, 1] = max(x_hi, x_lo)
        if T[k, 1] > T[k, 0] and _falls(Au[k], Ax[k], lo[k], hi[k], dd[k]):
            top, n = _trim(
                Au[k], Ax[k], lo[k], hi[k], dd[k], T[k, 0], T[k, 1], tlo, thi, a, b, c, tol, gain, slack, iterations
            )
            T[k, 1] = top
            n_lps += n
    return n_lps, 1


@jit
def _reachable(Au, Ax, lo, hi, dd, x_upper, b_start, chi, L):  # pragma: no cover - compiled
    """One-step sets χ_k and reachable sets L_k (both (N+1, 2), NaN past an empty set)."""
    N, r = Au.shape
    m_max = 2 * r + 4
    a = np.empty(m_max)
    b = np.empty(m_max)
    c = np.empty(m_max)
    chi[N, 0] = 0.0
    chi[N, 1] = x_upper[N]
    for k in range(N):
        m = _fill(Au[k], Ax[k], lo[k], hi[k], dd[k], 0.0, x_upper[k], 0.0, x_upper[k + 1], 0.0, 1.0, a, b, c)
        w_lo, w_hi, ok = _project(a, b, c, m)
        if ok == 0:
            w_lo = np.nan
            w_hi = np.nan
        chi[k, 0] = w_lo
        chi[k, 1] = w_hi
    L[:, :] = np.nan
    L[0, 0] = b_start
    L[0, 1] = b_start
    for k in range(N):
        if np.isnan(L[k, 0]) or np.isnan(L[k, 1]) or np.isnan(chi[k + 1, 0]) or np.isnan(chi[k + 1, 1]):
            break
        # w = x + dd·u (the next state): cu = dd, cx = 1
        m = _fill(Au[k], Ax[k], lo[k], hi[k], dd[k], L[k, 0], L[k, 1], 0.0, x_upper[k + 1], dd[k], 1.0, a, b, c)
        w_lo, w_hi, ok = _project(a, b, c, m)
        if ok == 0:
            continue  # L[k+1] stays NaN and the loop stops at the next stage
        y_lo = max(w_lo, chi[k + 1, 0])
        y_hi = min(w_hi, chi[k + 1, 1])
        if y_lo <= y_hi + 1e-9 * max(1.0, abs(y_hi)):
            L[k + 1, 0] = y_lo
            L[k + 1, 1] = y_hi
    return 0


@jit
def _row_ranges(Au, Ax, lo, hi, dd, X, w_min, w_max):  # pragma: no cover - compiled
    """Range of every row over its stage's polygon, into w_min, w_max (N, r); returns the first empty stage or −1.

    The polygon of stage k is {(u, x) : lo_k ≤ Au_k·u + Ax_k·x ≤ hi_k, X_k0 ≤ x ≤ X_k1,
    X_{k+1,0} ≤ x + dd_k·u ≤ X_{k+1,1}}; row i's range over it is the projection onto w = Au_ki·u + Ax_ki·x.
    """
    N, r = Au.shape
    m_max = 2 * r + 4
    a = np.empty(m_max)
    b = np.empty(m_max)
    c = np.empty(m_max)
    bad = -1
    for k in range(N):
        for i in range(r):
            cu = Au[k, i]
            cx = Ax[k, i]
            if cu == 0.0 and cx == 0.0:
                w_min[k, i] = 0.0
                w_max[k, i] = 0.0
                continue
            m = _fill(Au[k], Ax[k], lo[k], hi[k], dd[k], X[k, 0], X[k, 1], X[k + 1, 0], X[k + 1, 1], cu, cx, a, b, c)
            w_lo, w_hi, ok = _project(a, b, c, m)
            if ok == 0:
                w_lo = -np.inf
                w_hi = np.inf
                if bad < 0:
                    bad = k
            w_min[k, i] = w_lo
            w_max[k, i] = w_hi
    return bad


def row_ranges(data: StageData, sets: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Exact range of each row over its stage's feasible polygon, given bounds on the states.

    Parameters
    ----------
    data : StageData
        Rows lo ≤ Au·u + Ax·x ≤ hi, shape (N, r).
    sets : ndarray, shape (N+1, 2)
        An interval [X_k0, X_k1] for every state x_k = b_k (for instance K_k ∩ L_k, which holds every
        feasible b_k of the whole problem).

    Returns
    -------
    w_min, w_max : ndarray, shape (N, r)
        min and max of Au_ki·u + Ax_ki·x over stage k's polygon (rows, X_k ∋ x, X_{k+1} ∋ x + 2Δ_k·u);
        ∓inf at stages whose polygon is empty.
    bad : int
        The first stage with an empty polygon, −1 if none.
    """
    Au = np.ascontiguousarray(data.Au, dtype=float)
    w_min, w_max = np.empty_like(Au), np.empty_like(Au)
    X = np.ascontiguousarray(sets, dtype=float)
    bad = _row_ranges(
        Au, np.ascontiguousarray(data.Ax, dtype=float), np.ascontiguousarray(data.lo, dtype=float),
        np.ascontiguousarray(data.hi, dtype=float), np.ascontiguousarray(data.two_delta, dtype=float), X, w_min,
        w_max,
    )  # fmt: skip
    return w_min, w_max, int(bad)


class ExactStageSolver(StageSolver):
    """Stage LPs solved exactly by Fourier–Motzkin projection (see the module docstring).

    Parameters
    ----------
    data : StageData
        Rows lo ≤ Au·u + Ax·x ≤ hi (N, r), 2Δ (N,), b_upper (N+1,).
    options : dict
        No options are accepted (an exact method has no tolerances to tune).

    Raw statuses are ``"exact"`` (solved) and ``"infeasible"``; iterations count LPs (one each).
    """

    name = "exact"

    def __init__(self, data: StageData, options: dict[str, object] | None = None) -> None:
        from ..errors import InvalidInputError

        if options:
            raise InvalidInputError("solver_options", dict(options), "the exact stage backend takes no options")
        t0 = time.perf_counter()
        super().__init__(data)
        self._Au = np.ascontiguousarray(data.Au, dtype=float)
        self._Ax = np.ascontiguousarray(data.Ax, dtype=float)
        self._lo = np.ascontiguousarray(data.lo, dtype=float)
        self._hi = np.ascontiguousarray(data.hi, dtype=float)
        self._dd = np.ascontiguousarray(data.two_delta, dtype=float)
        self._xu = np.ascontiguousarray(data.x_upper, dtype=float)
        m = 2 * self._Au.shape[1] + 4
        self._a, self._b, self._c = np.empty(m), np.empty(m), np.empty(m)
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ per-stage interface
    def lp2(
        self, k: int, c: tuple[float, float], xlo: float, xhi: float, tlo: float, thi: float
    ) -> tuple[np.ndarray, SolveOutcome]:
        t0 = time.perf_counter()
        u, x, ok = _lp2(
            self._Au[k], self._Ax[k], self._lo[k], self._hi[k], float(self._dd[k]), float(xlo), float(xhi),
            float(tlo), float(thi), float(c[0]), float(c[1]), self._a, self._b, self._c,
        )  # fmt: skip
        status = ("optimal", "exact") if ok else ("infeasible", "infeasible")
        return np.array([u, x]), SolveOutcome(status[0], status[1], 1, time.perf_counter() - t0)

    def lp1(self, k: int, x: float, tlo: float, thi: float, relax: float = 0.0) -> tuple[float, SolveOutcome]:
        t0 = time.perf_counter()
        u, ok = _u_max(
            self._Au[k], self._Ax[k], self._lo[k], self._hi[k], float(self._dd[k]), float(x), float(tlo),
            float(thi), float(relax),
        )  # fmt: skip
        status = ("optimal", "exact") if ok else ("infeasible", "infeasible")
        return (float(u) if ok else float("nan")), SolveOutcome(status[0], status[1], 1, time.perf_counter() - t0)

    # ------------------------------------------------------------------ whole-pass kernels
    def controllable_sets(self, b_end: float) -> tuple[np.ndarray, int, float]:
        """K_k, shape (N+1, 2); the first empty stage (−1 if none); seconds."""
        t0 = time.perf_counter()
        K = np.empty((self.data.N + 1, 2))
        bad = _controllable(self._Au, self._Ax, self._lo, self._hi, self._dd, self._xu, float(b_end), K)
        return K, int(bad), time.perf_counter() - t0

    def greedy_forward(self, K: np.ndarray, x0: float) -> tuple[np.ndarray, int, float]:
        """Greedy states x_k, shape (N+1,); the first failing stage (−1 if none); seconds."""
        t0 = time.perf_counter()
        x = np.empty(self.data.N + 1)
        bad = _forward(self._Au, self._Ax, self._lo, self._hi, self._dd, np.ascontiguousarray(K), float(x0), x)
        return x, int(bad), time.perf_counter() - t0

    def greedy_targets(self, K: np.ndarray) -> tuple[np.ndarray | None, int, float]:
        """The greedy pass's targets (``Passes.targets``), None if a set became empty; LPs; seconds."""

        t0 = time.perf_counter()
        T = np.empty((self.data.N + 1, 2))
        n_lps, ok = _targets(
            self._Au, self._Ax, self._lo, self._hi, self._dd, self._xu, np.ascontiguousarray(K, dtype=float), T,
            TRIM_TOL, TRIM_GAIN, TRIM_SLACK, TRIM_ITERATIONS,
        )  # fmt: skip
        return (T if ok else None), int(n_lps), time.perf_counter() - t0

    def reachable_sets(self, b_start: float) -> tuple[np.ndarray, int, float]:
        """Reachable sets L_k ∩ χ_k, shape (N+1, 2), NaN rows past an empty set; −1; seconds."""
        t0 = time.perf_counter()
        n1 = self.data.N + 1
        self.one_step_sets, L = np.empty((n1, 2)), np.empty((n1, 2))
        _reachable(self._Au, self._Ax, self._lo, self._hi, self._dd, self._xu, float(b_start), self.one_step_sets, L)
        return L, -1, time.perf_counter() - t0


def _factory(data: StageData, options: dict[str, object]) -> StageSolver:
    return ExactStageSolver(data, options)


register_stage_solver("exact", _factory)
