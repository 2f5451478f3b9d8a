"""The certified span split of the direct SOCP: long grids solved span by span between cuts where
reachability bounds b, accepted only within a duality gap of the optimum (:func:`solve_split`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cvxpy as cp
import numpy as np

from ..result import profile_duration
from .base import SolveOutcome
from .clarabel_setup import CLARABEL_ERRORS, DIRECT_SETTINGS

if TYPE_CHECKING:
    from .socp_direct import DirectClarabelSocp

log = logging.getLogger(__name__)

__all__ = ["SplitTuning", "DEFAULT_SPLIT", "SPLIT_SETTINGS", "choose_cuts", "solve_split"]

#: Clarabel settings of the spans: the direct settings with a relative gap of 3e-8, so that the sum of the spans'
#: gaps and dual residuals stays well inside the accepted gap
SPLIT_SETTINGS: dict[str, object] = {**DIRECT_SETTINGS, "tol_gap_abs": 3e-8, "tol_gap_rel": 3e-8}


@dataclass(frozen=True)
class SplitTuning:
    """The span split's parameters.

    Attributes
    ----------
    stages : int
        Spans of at least this many stages (N // stages of them), when N allows two.
    gap : float
        A split solve is accepted when its duration exceeds the spans' dual bound by at most this, relative.
    backoff : float
        The cap at a cut is max L_c lowered by this relative amount, so that it lies inside the feasible set.
    slack : float
        A cut needs this relative slack between the controllable and the reachable bound,
        max K_c ≥ (1 + slack)·max L_c.
    active : float
        A span's optimum reaches its end cap when b_c ≥ (1 − active)·cap; below, the cut is dropped (the spans
        merge).
    """

    stages: int = 1000
    gap: float = 2e-7
    backoff: float = 1e-9
    slack: float = 1e-3
    active: float = 1e-5


DEFAULT_SPLIT = SplitTuning()


def choose_cuts(
    socp: DirectClarabelSocp, K: np.ndarray, L: np.ndarray, tuning: SplitTuning
) -> tuple[np.ndarray, np.ndarray]:
    """Cut nodes for :func:`solve_split` and the cap on b at each: (cuts, cut_value).

    A cut goes where reachability, not controllability, bounds b: max L_c < max K_c. Where the optimum rides
    the acceleration limits there, b*_c = max L_c (no profile arrives faster), and the span after the cut
    gains from every bit of its fixed start, so the start's multiplier is ≥ 0. That is typical, not certain
    (the discrete problem need not have a pointwise-largest profile); :func:`solve_split` checks it and
    merges the spans where it fails. On a velocity plateau (max K_c = max L_c = b_upper_c) a cut is as good
    when the limit rows of stages c−1 and c keep a margin at the profile of these bounds: b*_c = b_upper_c
    there, and a larger start would still pay. Near each of the ``parts − 1`` equally spaced nominal cuts
    (± a quarter span) the node with the largest slack is taken (the relative gap (max K_c − max L_c)/max K_c,
    or on a plateau the rows' margin, normalised by the limits); a nominal cut with slack below
    ``tuning.slack`` nearby is dropped. The cap is max L_c lowered by ``tuning.backoff``.
    """
    problem = socp.problem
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
    window = max(1, N // socp.parts // 4)
    cuts = [0]
    for j in range(1, socp.parts):
        nominal = round(j * N / socp.parts)
        near = np.arange(nominal - window, nominal + window + 1)
        c = int(near[np.argmax(slack[near])])
        if slack[c] >= tuning.slack and c > cuts[-1]:
            cuts.append(c)
    cuts_out = np.array([*cuts, N])
    return cuts_out, np.maximum(l_hi, 0.0) * (1.0 - tuning.backoff)


def solve_split(socp: DirectClarabelSocp) -> SolveOutcome:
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
    |T − D| ≤ ``tuning.gap``·T, which bounds its excess over the optimum (a D above T would be a wrong
    bound). A span that ends below its cap or starts with a multiplier < 0 is merged with its neighbour and
    re-solved (at most a quarter of the cuts, at least 2); otherwise (a span not "Solved", more merges, a
    failed polish or a wider gap) :meth:`DirectClarabelSocp.solve` solves the whole problem, and the spans'
    time and iterations count.

    Why it pays: Clarabel's time per iteration grows much faster than N once the KKT system leaves the L2
    cache; spans of about ``tuning.stages`` stay in it.
    """
    problem, N = socp.problem, socp.problem.N
    tuning = socp.split
    assert tuning is not None
    b = np.zeros(N + 1)
    seconds, iters = 0.0, 0
    settings = socp.settings(SPLIT_SETTINGS)
    cuts = [int(c) for c in socp.cuts]
    lows: list[float] = []  # lows[j]: the lower bound of span j
    merges_left = max(2, (len(cuts) - 1) // 4)
    j = 0
    while j < len(cuts) - 1:
        i0, i1 = cuts[j], cuts[j + 1]
        t0 = time.perf_counter()
        d = socp.assemble(i0, i1, start=float(b[i0]))
        try:
            sol = socp.clarabel_solve(d, settings)
        except CLARABEL_ERRORS as exc:
            return SolveOutcome(cp.SOLVER_ERROR, str(exc), iters, seconds + time.perf_counter() - t0)
        iters += int(sol.iterations)
        raw, z = str(sol.status), np.asarray(sol.z, dtype=float)
        if raw != "Solved":
            socp.attempts.append(f"split:{raw} in stages {i0}-{i1}")
            return SolveOutcome(cp.SOLVER_ERROR, raw, iters, seconds + time.perf_counter() - t0)
        span = np.maximum(np.asarray(sol.x, dtype=float)[d.beta_cols] * socp.sigma[i0 : i1 + 1], 0.0)
        seconds += time.perf_counter() - t0
        start_negative = i0 > 0 and z[d.cut_rows[0]] < 0.0
        below_cap = i1 < N and span[-1] < socp.cut_value[i1] * (1.0 - tuning.active)
        if (start_negative or below_cap) and merges_left == 0:
            socp.attempts.append(f"split:too many merges at {i0}-{i1}")
            return SolveOutcome(cp.SOLVER_ERROR, "split merges", iters, seconds)
        merges_left -= int(start_negative or below_cap)
        if start_negative:
            # the span would gain from a smaller start: cut i0 is not where b* = max L; merge with the span before
            del cuts[j]
            lows.pop()
            j -= 1
            socp.attempts.append(f"split:merged at {i0} (start multiplier < 0)")
            continue
        if below_cap:
            # the optimum of this span stays below the cap at i1: merge with the span after
            del cuts[j + 1]
            socp.attempts.append(f"split:merged at {i1} (cap not reached)")
            continue
        rhs = d.rhs.copy()
        rhs[d.cut_rows] = d.cut_relaxed
        x = np.asarray(sol.x, dtype=float)
        residual = float(abs((d.A.T @ z + d.q) @ x))
        lows.append((-float(rhs @ z) - residual) / d.factor)
        b[i0 + 1 : i1 + 1] = span[1:]
        j += 1
    socp.cuts = np.array(cuts)
    lower = float(sum(lows))
    t0 = time.perf_counter()
    b[0], b[-1] = problem.b_start, problem.b_end
    b, _, ok = socp.polish(problem, b)
    duration = profile_duration(problem.s, b)
    gap = (duration - lower) / duration if ok and np.isfinite(duration) else np.inf
    seconds += time.perf_counter() - t0
    socp.split_gap, socp.split_lower = gap, lower
    if not -tuning.gap <= gap <= tuning.gap:  # also NaN
        socp.attempts.append(f"split gap {gap:.2g}")
        log.info(
            "socp/CLARABEL direct: %d spans, gap %.2g > %g; solving the whole problem",
            len(cuts) - 1,
            gap,
            tuning.gap,
        )
        return SolveOutcome(cp.SOLVER_ERROR, "split gap", iters, seconds)
    socp.attempts.append(f"split:{len(cuts) - 1} spans, gap {gap:.2g}")
    socp.notes = (f"solved in {len(cuts) - 1} spans; certified within {gap:.1g}·T of the optimum",)
    socp.b.value = b
    return SolveOutcome(cp.OPTIMAL, "Solved", iters, seconds)
