"""The linear SOCP assembled as Clarabel data, without CVXPY: scaled, pruned and, for long grids, split.

Same optimum as the CVXPY model (:mod:`.socp_model`) for problems without √b̂ rows or jump rows; see
:class:`DirectClarabelSocp`.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import time
from collections.abc import Callable, Mapping

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..problem import Problem
from . import stage_exact
from .base import SolveOutcome
from .clarabel_setup import ATTEMPTS, CLARABEL_ERRORS, CLARABEL_STATUS, ClarabelSolution, clarabel_settings
from .feasible_sets import PRUNE_MARGIN, accel_limited, box_rows, can_prune, controllable_reachable, feasible_intervals
from .polish import polish
from .socp_model import CvxpySocp
from .socp_split import DEFAULT_SPLIT, SplitTuning, choose_cuts, solve_split
from .toppra_stages import StageData

log = logging.getLogger(__name__)

__all__ = ["DirectClarabelSocp", "SpanData", "OBJECTIVE_SCALE", "RELAXATION_CHECK", "CAP_RELAX"]

#: the objective at δ = 1 (Σ 2Δ_k ρ_k, the duration of b = σ, is scaled to this): its duals are then ~30/N
#: each rather than 1/N, closer to Clarabel's unit starting point
OBJECTIVE_SCALE = 30.0
#: the CVXPY model is the cascade's last resort only up to this N (its compile alone takes seconds beyond)
CVXPY_FALLBACK_MAX_N = 20000
#: the pruned problem's optimum certifies the full one when it lies in the intervals X up to this, relative
#: to max X (the interior-point solution meets its rows to tol_feas = 1e-7; the polish then makes it exact)
RELAXATION_CHECK = 1e-7
#: with the intervals X, a cap b_k ≤ b_upper_k is dropped when max X_k < CAP_RELAX·b_upper_k (certified like the
#: dropped rows): such caps near the path ends have rhs ~ N after scaling and slow Clarabel's start
CAP_RELAX = 0.1


@dataclasses.dataclass(frozen=True, eq=False)
class SpanData:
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


class BValue:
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
      that row is tight). The bounds are not added (they cost as many iterations as the dropped rows save);
      the problem without them is a relaxation, and its optimum is the full problem's optimum whenever it lies
      in X, which :meth:`solve` checks. It keeps far fewer rows than the box test (docs/performance-notes.md).

    * for N ≥ 2·``split.stages`` (and the sets K, L), the problem is solved in spans between cuts where
      reachability bounds b, and the joined profile is accepted only with a certificate: its duration is within
      ``split.gap`` of a lower bound from the spans' duals (:func:`.socp_split.solve_split`). Clarabel's time
      per iteration grows much faster than N once the KKT system leaves the L2 cache; the spans stay in it.

    ``solve()`` returns a :class:`SolveOutcome` with Clarabel's raw status; when the first attempt is not
    "Solved" it is repeated with other settings (see :meth:`solve`).
    """

    def __init__(
        self,
        problem: Problem,
        options: Mapping[str, object] | None = None,
        *,
        exact_prune: bool = True,
        split: SplitTuning | None = DEFAULT_SPLIT,
        attempts: tuple[Mapping[str, object], ...] = ATTEMPTS,
        relaxation_check: float = RELAXATION_CHECK,
        polish: Callable[[Problem, np.ndarray], tuple[np.ndarray, float, bool]] = polish,
    ) -> None:
        import clarabel

        self._clarabel = clarabel
        self.problem = problem
        self.options = dict(options or {})
        self.split = split
        self.attempt_settings = attempts
        self.relaxation_check = relaxation_check
        self.polish = polish
        self.b = BValue()
        rows = problem.rows
        N, r = rows.F.shape
        w0, w1 = problem.weights
        ub = problem.b_upper
        _, b_hi, keep_hi, keep_lo = box_rows(rows.F, rows.G, rows.lo, rows.hi, w0 * ub[:-1] + w1 * ub[1:])
        if problem.scheme == "collocation":
            implied = np.append(b_hi, np.inf)
        else:  # b̂_k ≤ b_hi_k and b ≥ 0 imply b_k ≤ 2·b_hi_k and b_{k+1} ≤ 2·b_hi_k
            implied = 2.0 * np.minimum(np.append(b_hi, np.inf), np.insert(b_hi, 0, np.inf))
        sig = np.minimum(ub, implied)
        sig[-1] = min(sig[-1], sig[-2])  # b_0, b_N are fixed: scale them like their neighbours
        sig[0] = min(sig[0], sig[1])
        top = float(np.max(sig[np.isfinite(sig)], initial=1.0))
        sig = np.where(np.isfinite(sig), sig, top)
        sig = np.minimum(sig, accel_limited(problem, sig, rows))
        sig[-1] = max(sig[-1], sig[-2])
        sig[0] = max(sig[0], sig[1])
        top = float(np.max(sig, initial=1.0))
        sig = np.clip(sig, 1e-6 * max(top, 1e-12), None)
        self.sigma = sig
        self.rows_box = int(keep_hi.sum() + keep_lo.sum())
        # exact pruning (a relaxation with a certificate, see the class docstring): drop the row sides that stay
        # inside their bounds over stage k's polygon (its rows, b_k ∈ X_k, b_{k+1} ∈ X_{k+1})
        data = StageData.linear(problem) if exact_prune and can_prune(problem) else None
        sets = controllable_reachable(problem, data) if data is not None else None
        X = None if sets is None else feasible_intervals(*sets)
        self.sets = sets
        if X is not None:
            assert data is not None  # X comes from data's sets
            w_min, w_max, bad = stage_exact.row_ranges(data, X)
            if bad < 0:
                self.relaxed_hi = keep_hi & (w_max <= rows.hi - PRUNE_MARGIN)
                self.relaxed_lo = keep_lo & (w_min >= rows.lo + PRUNE_MARGIN)
                keep_hi &= ~self.relaxed_hi
                keep_lo &= ~self.relaxed_lo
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
        self.relaxed_caps = np.zeros(0, dtype=int)
        if X is not None:
            # caps far above X_k cannot bind on the feasible set (see CAP_RELAX); _within_intervals certifies them
            far = X[cap, 1] < CAP_RELAX * ub[cap]
            self.relaxed_caps, cap = cap[far], cap[~far]
        self._caps = cap
        self.attempts: list[str] = []
        self.parts = N // split.stages if split is not None and X is not None else 1
        self._full: SpanData | None = None
        self.split_gap = self.split_lower = float("nan")
        self.notes: tuple[str, ...] = ()
        self.cuts = np.array([0, N])
        self.cut_value = np.zeros(N + 1)
        if self.parts >= 2:
            assert sets is not None and split is not None
            self.cuts, self.cut_value = choose_cuts(self, *sets, split)
        if len(self.cuts) < 3:
            self.parts = 1
            self._full = self.assemble(0, N)

    def assemble(self, i0: int, i1: int, start: float = 0.0) -> SpanData:
        """Clarabel data of nodes i0…i1; the whole problem is (0, N).

        A span that starts inside the grid fixes b there to ``start`` (the previous span's last value); one that
        ends inside it caps b there by :attr:`cut_value`; e is free at both (only e ≤ √b). See
        :func:`.socp_split.solve_split`. The objective is the span's share of the duration times ``factor``.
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
        if at:
            assert self.intervals is not None  # cuts inside the grid exist only with the intervals X (__init__)
            relaxed = self.intervals[at, 1] / sig[at]
        else:
            relaxed = np.zeros(0)
        return SpanData(
            A, rhs, q, cones, np.arange(ib, ib + n + 1), n_nonneg, factor, np.array(cut_rows, dtype=int), relaxed
        )

    def settings(self, base: Mapping[str, object]) -> object:
        """Clarabel settings: ``base`` with the user's options on top."""
        return clarabel_settings(base, self.options)

    def clarabel_solve(self, d: SpanData, settings: object) -> ClarabelSolution:
        """Clarabel's solution of the span data ``d`` (no quadratic term); raises :data:`CLARABEL_ERRORS`."""
        P = sp.csc_matrix((d.q.size, d.q.size))
        return self._clarabel.DefaultSolver(P, d.q, d.A, d.rhs, d.cones, settings).solve()

    def _attempt(self, base: Mapping[str, object]) -> tuple[SolveOutcome, np.ndarray | None]:
        t0 = time.perf_counter()
        if self._full is None:
            self._full = self.assemble(0, self.problem.N)
        d = self._full
        try:
            sol = self.clarabel_solve(d, self.settings(base))
        except CLARABEL_ERRORS as exc:  # bad option or data
            return SolveOutcome(cp.SOLVER_ERROR, str(exc), 0, time.perf_counter() - t0), None
        raw = str(sol.status)
        status = CLARABEL_STATUS.get(raw, cp.SOLVER_ERROR)
        self.attempts.append(f"direct:{raw}")
        x = np.asarray(sol.x, dtype=float)
        b = x[d.beta_cols] * self.sigma if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) else None
        return SolveOutcome(status, raw, int(sol.iterations), time.perf_counter() - t0), b

    def _cvxpy_attempt(self) -> tuple[SolveOutcome, np.ndarray | None]:
        """The CVXPY model of the same problem (Clarabel defaults), the cascade's last step."""
        model = CvxpySocp(self.problem, "CLARABEL", options=self.options)
        out = model.solve()
        self.attempts.append(f"cvxpy:{out.raw_status}")
        value = model.b.value if out.ok else None
        return out, (None if value is None else np.asarray(value, dtype=float))

    def solve(self) -> SolveOutcome:
        """Solve; sets ``self.b.value``; Clarabel's status is kept verbatim.

        Cascade: the settings of ``attempts`` in turn (:data:`.clarabel_setup.ATTEMPTS`: the fast settings;
        if that does not end "Solved" and is not infeasible, Clarabel with iterative refinement, then with
        shorter steps), then (N ≤ :data:`CVXPY_FALLBACK_MAX_N`) the CVXPY model. The first
        "Solved" outcome wins, else the last one with a solution; iterations and seconds add up.
        """
        seconds, iters = 0.0, 0
        if self.parts >= 2:
            split = solve_split(self)
            if split.ok:
                return split
            seconds, iters = split.seconds, split.iterations
            self.parts = 1  # a second solve() goes straight to the whole problem
        steps: list[Callable[[], tuple[SolveOutcome, np.ndarray | None]]] = [
            functools.partial(self._attempt, base) for base in self.attempt_settings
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
        if b is not None and self.intervals is not None and not self.within_intervals(b):
            # the relaxation's optimum left X: it is no certificate; solve the problem with every row
            log.info("socp/CLARABEL direct: the pruned problem's optimum leaves K ∩ L; solving with all rows")
            full = DirectClarabelSocp(
                self.problem, self.options, exact_prune=False, attempts=self.attempt_settings, polish=self.polish
            )
            out = full.solve()
            self.attempts += ["relaxation left K ∩ L", *full.attempts]
            seconds, iters = seconds + out.seconds, iters + out.iterations
            b = full.b.value
        self.b.value = b
        return SolveOutcome(out.status, out.raw_status, iters, seconds)

    def within_intervals(self, b: np.ndarray) -> bool:
        """The certificate: b (N+1,) lies in X and meets the rows only the exact pruning dropped.

        Both to the solver's accuracy, :data:`RELAXATION_CHECK` (b relative to max X; the rows are normalised).
        """
        assert self.intervals is not None
        X, problem, rows = self.intervals, self.problem, self.problem.rows
        slack = self.relaxation_check * max(1.0, float(X[:, 1].max(initial=0.0)))
        if not (np.all(b >= X[:, 0] - slack) and np.all(b <= X[:, 1] + slack)):
            return False
        caps = self.relaxed_caps
        if not np.all(b[caps] <= problem.b_upper[caps] + slack):
            return False
        value = rows.value(np.diff(b) / (2.0 * problem.delta), problem.b_hat(b))
        excess_hi = (value - rows.hi)[self.relaxed_hi]
        excess_lo = (rows.lo - value)[self.relaxed_lo]
        return bool(
            excess_hi.max(initial=0.0) <= self.relaxation_check and excess_lo.max(initial=0.0) <= self.relaxation_check
        )
