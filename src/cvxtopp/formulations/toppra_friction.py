"""TOPP-RA with viscous friction: linearised stage LPs, repeated full passes, every pass feasible.

With viscous friction a torque row reads lo ≤ L(u, x) + H·√b̂ ≤ hi, with L = Au·u + Ax·x linear (see
:mod:`cvxtopp.formulations.toppra_lp`) and b̂ = x + 2Δ_k w1 u the scheme's b at the constraint point. One
side of the row is non-convex (the side where H·√b̂ enters as a concave function bounded above, or as a
convex function bounded below) and the other side is convex; an LP holds neither exactly. Each pass
replaces √b̂ by linear functions *around the previous full pass's b̄ = b̂(x)* so that the LP feasible set
is contained in the true one (an inner approximation):

* **concave side** (H > 0: the upper limit; H < 0: the lower limit) — the tangent of √ at c = b̄_k,
  t(b̂) = √c/2 + b̂/(2√c) ≥ √b̂ for every b̂ ≥ 0 (the convex–concave procedure of Lipp & Boyd, "Variations
  and extension of the convex–concave procedure", Optim. Eng. 2016, applied per stage);
* **convex side** (H > 0: the lower limit; H < 0: the upper limit) — the concave piecewise-linear
  interpolant PL of √ on the nodes 0 < c·ρ_1 < … < c < … < X_k, where X_k = w0·x̄_k + w1·x̄_{k+1} is the
  largest b̂ the stage LP can reach (``x_upper`` bounds x at both ends of the stage). Because √ is concave,
  PL ≤ √ on [0, X_k], and PL is the minimum of its chords, so "L + H·PL(b̂) ≥ lo" (H > 0) is exactly one
  linear row per chord, each valid on the whole domain. A single chord would not do: outside its
  interval a chord lies *above* √.

Both approximations are exact at b̂ = c, so the previous pass's profile satisfies the next pass's rows:
passes after the first are never infeasible in exact arithmetic (numerically, an empty set stops the
passes and keeps the best one), and the greedy profile of every pass is feasible for the true rows
(checked after each pass with :meth:`ConstraintRows.violation`; a pass that fails the check is discarded).
The controllable and reachable sets in the Result are those of the returned pass's linearised rows, an
inner approximation of the true sets. Passes stop when
|ΔT| ≤ ``ccp_tol``·T, when T stops decreasing (the greedy pass is not an optimiser, and below ~1e-9 the LP
tolerance dominates), or after ``ccp_max_iter`` passes; the shortest pass is returned.

Every stage row is two-sided (the stage-solver interface has no one-sided rows). The tangent row's other
side is implied by the chord rows (t ≥ √ ≥ PL), so it keeps the row's own bound. A chord row's other side
is set to a bound implied by the tangent row on b̂ ∈ [0, min(X_k, 64·c)] (ℓ_i − t is affine, so its
maximum is at an end point); beyond 64·c it can only cut states, never admit new ones, so feasibility
never depends on it.

The first pass linearises around the Coulomb-only greedy profile (the rows without H), capped by
:func:`~cvxtopp.formulations.ccp.viscous_cap` (where heavy viscous friction allows only slow motion). If that first
linearised problem has an empty controllable set, the linearisation point is lowered (b̄ ← b̄/4, at most
four times) before giving up.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ..errors import InfeasibleError
from ..problem import Problem
from ..result import Profile, Result, Timings
from .ccp import Iterate, convex_concave, viscous_cap
from .options import CHORD_RATIOS, SolverSettings, ToppraOptions
from .toppra_passes import Passes
from .toppra_stages import METHOD, StageData, StageSolver, make_stage_solver

log = logging.getLogger(__name__)

__all__ = ["linearised_stage_data", "solve_toppra_friction", "CHORD_RATIOS"]

#: the chord rows' redundant side is derived on b̂ ∈ [0, min(X, REDUNDANT_RANGE·c)].
REDUNDANT_RANGE = 64.0
#: normalised row excess a pass may have and still count as feasible (grid_violation's limit).
FEASIBILITY_TOL = 1e-6


def _sqrt_columns(problem: Problem) -> np.ndarray:
    """Row columns that carry a √b̂ term at some constraint point."""
    return np.flatnonzero((problem.rows.H != 0.0).any(axis=0))


def _linearisation(
    b_bar: np.ndarray, X: np.ndarray, ratios: tuple[float, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tangent (α, β) at c and chords (σ, γ) of √ on [0, X] around b̄, each stage's row at once.

    Parameters
    ----------
    b_bar, X : ndarray, shape (N,)
        Linearisation points and the largest value of the √ argument the stage can reach.

    Returns
    -------
    alpha, beta : ndarray, shape (N,)
        t(b) = α·b + β, the tangent at c = clip(b̄, floor, X).
    sigma, gamma : ndarray, shape (N, m)
        Chords ℓ_i(b) = σ_i·b + γ_i of the concave interpolant on 0, ratios·c, c, X.
    excess : ndarray, shape (N, m)
        max of ℓ_i − t on [0, min(X, REDUNDANT_RANGE·c)] (each chord row's implied other side).
    """
    N = b_bar.shape[0]
    b_bar = np.maximum(np.asarray(b_bar, dtype=float), 0.0)
    floor = 1e-8 * max(float(b_bar.max(initial=0.0)), 1e-4)
    c = np.minimum(np.maximum(b_bar, floor), X)
    alpha, beta = 0.5 / np.sqrt(c), 0.5 * np.sqrt(c)
    # chord nodes (N, m+1): 0, the ratios·c and c (sorted, clipped to X), X
    mult = np.sort(np.asarray(tuple(ratios) + (1.0,), dtype=float))
    nodes = np.concatenate([np.zeros((N, 1)), np.minimum(c[:, None] * mult[None, :], X[:, None]), X[:, None]], axis=1)
    p, q = nodes[:, :-1], nodes[:, 1:]
    # a chord is degenerate when its nodes coincide (clipped to X), judged at its own scale: against X a
    # chord near a tiny c would count as degenerate and be replaced by one that lies above √ at 0
    degenerate = q - p <= 1e-12 * q
    sigma = 1.0 / (np.sqrt(p) + np.sqrt(q) + np.where(degenerate, 1.0, 0.0))
    gamma = np.sqrt(p) - sigma * p
    # degenerate chords (nodes clipped to X) copy the last proper chord, which ends at X
    last = np.where(~degenerate, np.arange(p.shape[1])[None, :], -1).max(axis=1)
    sigma = np.where(degenerate, sigma[np.arange(N), last][:, None], sigma)
    gamma = np.where(degenerate, gamma[np.arange(N), last][:, None], gamma)
    x_red = np.minimum(X, REDUNDANT_RANGE * c)[:, None]
    excess = np.maximum(gamma - beta[:, None], (sigma - alpha[:, None]) * x_red + gamma - beta[:, None])  # max ℓ−t
    return alpha, beta, sigma, gamma, excess


def linearised_stage_data(problem: Problem, b_bar: np.ndarray, ratios: tuple[float, ...] = CHORD_RATIOS) -> StageData:
    """Stage rows with each √ term replaced by its tangent (concave side) and chords (convex side) around b̄.

    A row's √ argument is b at its own point, b̂ + E·u = x + (2Δ_k w1 + E)·u (E = 0 at the scheme's point).

    Parameters
    ----------
    problem : Problem
    b_bar : ndarray, shape (N+1,)
        The grid profile to linearise around [(path units/s)²] (the previous pass's b); each row is linearised
        at its own point's b on it.
    ratios : tuple of float
        Interior chord nodes as multiples of b̄ (besides 0, b̄ itself and the domain end X).

    Returns
    -------
    StageData
        Rows of shape (N, r_lin + n_sqrt·(2 + len(ratios))): the rows without √ terms unchanged, then per
        √-carrying row one tangent row and the chord rows (degenerate chords are repeated copies).
    """
    rows = problem.rows
    base = StageData.linear(problem)
    _, w1 = problem.weights
    cols = _sqrt_columns(problem)
    lin = np.setdiff1d(np.arange(rows.F.shape[1]), cols)
    x_up = base.x_upper
    b_grid = np.maximum(np.asarray(b_bar, dtype=float), 0.0)
    point_b = rows.sqrt_arg(np.diff(b_grid) / base.two_delta, problem.b_hat(b_grid))  # (N, r)

    Au, Ax, lo, hi = [base.Au[:, lin]], [base.Ax[:, lin]], [base.lo[:, lin]], [base.hi[:, lin]]
    for j in cols:
        du = base.two_delta * w1 + rows.E[:, j]  # the √ argument is x + du·u
        theta = du / base.two_delta
        X = (1.0 - theta) * x_up[:-1] + theta * x_up[1:]  # largest b the stage can reach at the row's point
        alpha, beta, sigma, gamma, excess = _linearisation(point_b[:, j], X, ratios)
        Hj = rows.H[:, j]
        au, ax, lo_j, hi_j = base.Au[:, j], base.Ax[:, j], base.lo[:, j], base.hi[:, j]
        # tangent row (two-sided: its convex side is implied by the chord rows)
        Au.append((au + Hj * alpha * du)[:, None])
        Ax.append((ax + Hj * alpha)[:, None])
        lo.append((lo_j - Hj * beta)[:, None])
        hi.append((hi_j - Hj * beta)[:, None])
        # chord rows
        H2 = Hj[:, None]
        Au.append(au[:, None] + H2 * sigma * du[:, None])
        Ax.append(ax[:, None] + H2 * sigma)
        red = H2 * excess  # tangent-side bound + H·max(ℓ − t): implied, keeps the row finite
        lo.append(lo_j[:, None] - H2 * gamma + np.where(H2 < 0, red, 0.0))
        hi.append(hi_j[:, None] - H2 * gamma + np.where(H2 > 0, red, 0.0))
    return StageData(
        Au=np.hstack(Au),
        Ax=np.hstack(Ax),
        lo=np.hstack(lo),
        hi=np.hstack(hi),
        two_delta=base.two_delta,
        x_upper=x_up,
    )


def _true_violation(problem: Problem, profile: Profile) -> float:
    return float(problem.rows.violation(profile.a, problem.b_hat(profile.b)).max(initial=0.0))


def solve_toppra_friction(
    problem: Problem, solver: str | None, options: ToppraOptions, settings: SolverSettings
) -> Result:
    """TOPP-RA with Coulomb and viscous friction by repeated linearised passes (module docstring).

    Parameters
    ----------
    problem : Problem
        Its rows carry √b̂ terms (``problem.rows.has_sqrt``).
    solver : str, optional
        Stage-LP backend name, as for ``toppra-lp``.
    options : ToppraOptions
        ``ccp_tol``: stop when |ΔT| ≤ ccp_tol·T; ``ccp_max_iter``: most linearised passes; ``reachable``:
        compute the reachable sets of the returned pass; ``trim``: the greedy pass's targets as in
        ``toppra-lp``; ``chord_ratios``: the convex side's chord nodes.
    settings : SolverSettings
        For the stage solver.

    Returns
    -------
    Result
        The shortest feasible pass; ``history`` holds every linearised pass's T (the first linearisation
        around the Coulomb-only profile is pass 1), ``controllable`` that pass's sets.

    Raises
    ------
    InfeasibleError
        When even the first pass (after lowering its linearisation point) has an empty controllable set;
        the message names the stage.
    """
    reachable, trim, ratios = options.reachable, options.trim, options.chord_ratios
    ccp_tol, ccp_max_iter = options.ccp_tol, options.ccp_max_iter
    build = 0.0
    seconds = 0.0
    lp_iterations = 0
    inaccurate = False
    last_status = "n/a"
    relaxed = 0.0
    notes: list[str] = []

    def run_pass(data: StageData) -> tuple[Profile, np.ndarray, Passes, StageSolver]:
        nonlocal build, seconds, lp_iterations, inaccurate, last_status, relaxed
        t0 = time.perf_counter()
        stage = make_stage_solver(solver, data, settings)
        build += time.perf_counter() - t0
        passes = Passes(problem, stage, trim=trim)
        try:
            K = passes.controllable()
            profile = passes.forward(K)
        finally:
            seconds += passes.seconds
            lp_iterations += passes.iterations
        inaccurate |= passes.inaccurate
        last_status = passes.last_status
        relaxed = max(relaxed, passes.relaxed)
        return profile, K, passes, stage

    # pass 0: Coulomb only (the rows without their √ terms); its profile is only a linearisation point
    start, _, _, _ = run_pass(StageData.linear(problem))

    def step(point: np.ndarray) -> Iterate[tuple[Profile, np.ndarray, StageSolver, StageData]]:
        data = linearised_stage_data(problem, point, ratios)
        profile, K, _, stage = run_pass(data)
        violation = _true_violation(problem, profile)
        log.info("friction pass: T=%.12g, violation %.3g", profile.duration, violation)
        return Iterate((profile, K, stage, data), profile.duration, profile.b, violation <= FEASIBILITY_TOL)

    try:
        first = np.minimum(start.b, viscous_cap(problem.rows, problem.N))
        ccp = convex_concave(first, step, tol=ccp_tol, max_iter=ccp_max_iter, what="friction pass")
    except InfeasibleError as exc:
        raise InfeasibleError(
            f"{METHOD} (viscous friction): the controllable set of the linearised problem became "
            f"empty even with the linearisation point lowered 4 times ({exc})",
            index=exc.index,
            s=exc.s,
            joint=exc.joint,
        ) from exc
    notes.extend(ccp.notes)
    history = ccp.history
    if ccp.best is None:
        raise InfeasibleError(f"{METHOD} (viscous friction): no pass met the true rows to {FEASIBILITY_TOL:g}")
    best = ccp.best.value
    profile, K, stage, data = best
    L = np.empty((0, 2))
    if reachable:
        passes = Passes(problem, stage)
        L = passes.reachable()
        seconds += passes.seconds
        lp_iterations += passes.iterations
    if relaxed:
        notes.append(f"forward pass widened some rows by {relaxed:g} (normalised) at boundary states")
    return Result(
        problem=problem,
        profile=profile,
        method=METHOD,
        solver=stage.name,
        status="inaccurate" if inaccurate else "optimal",
        solver_status=last_status,
        timings=Timings(coefficients_s=problem.coefficient_time_s, build_s=build, solve_s=seconds),
        settings={
            "scheme": problem.scheme,
            "reachable": reachable,
            "friction": "linearised passes (tangent + chords)",
            "ccp_tol": ccp_tol,
            "ccp_max_iter": ccp_max_iter,
            "chord_ratios": list(ratios),
            "solver_options": dict(settings.solver_options),
        },
        controllable=K,
        reachable=L,
        iterations=lp_iterations,
        history=tuple(history),
        notes=tuple(notes),
        friction_stop=ccp.stop,
        friction_lowered=ccp.lowered,
        rows_widened=relaxed,
    )
