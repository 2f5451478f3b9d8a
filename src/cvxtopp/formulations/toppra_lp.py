"""TOPP-RA as per-stage LPs (Pham & Pham, "A new approach to time-optimal path parameterization based
on reachability analysis", IEEE T-RO 2018; seed §3.2).

State x = b = ṡ², control u = a = s̈, transition x_{k+1} = x_k + 2Δ_k u_k. At stage k the admissible
pairs satisfy the rows of the Problem: lo_k ≤ Au_k·u + Ax_k·x ≤ hi_k, where b̂ = x + 2Δ_k w1 u folds the
scheme into the coefficients (Au = F + 2Δ w1 G, Ax = G).

* controllable sets (backward): K_N = {b_N}; K_k = [min x, max x] over admissible (u, x) at k with
  0 ≤ x ≤ b_upper_k and x + 2Δ_k u ∈ K_{k+1} — two 2-variable LPs per stage;
* greedy forward pass: x_0 = b_0; u_k = max u with (u, x_k) admissible and x_k + 2Δ_k u ∈ T_{k+1}, where the
  targets T_k ⊆ K_k are K_k with the tops of "falling" stages trimmed (:meth:`.toppra_passes.Passes.targets`: near a
  zero-inertia point the top of K_k can be a state whose only steps stop the robot, ṡ_{k+1} ≈ 0);
* reachable sets: L_0 = {b_0}; L_{k+1} = {x + 2Δ_k u : x ∈ L_k, (u, x) admissible} ∩ χ_{k+1}, with
  χ_k the states from which one admissible step into [0, b_upper_{k+1}] exists (χ_N = [0, b_upper_N]).

The greedy profile is feasible and its duration is ≥ the SOCP optimum on the same grid.

With Clarabel (the default) each stage LP is an update + solve of data assembled once for Clarabel, with only
the row sides that can bind (:mod:`.toppra_clarabel`); ``direct=False`` or another CVXPY solver builds each LP
shape once as a DPP-parametrised CVXPY problem and re-solves it (:class:`.toppra_stages.CvxpyStageSolver`).
The reachable sets are computed on request (``reachable=True``). Stage solvers are chosen by name through
:data:`.toppra_stages.STAGE_SOLVERS` (``"exact"``: :mod:`.stage_exact`). A solver with whole-pass kernels
(``controllable_sets``, ``greedy_forward``, ``reachable_sets``) runs each pass in one call.
"""

from __future__ import annotations

import time

import numpy as np

from ..problem import Problem
from ..result import Result, Timings
from .options import SolverSettings, ToppraOptions
from .registry import Capabilities, MethodSpec, register
from .toppra_friction import solve_toppra_friction
from .toppra_passes import Passes
from .toppra_stages import METHOD, STAGE_SOLVERS, StageData, lp_solvers, make_stage_solver

__all__ = ["solve_toppra_lp", "stage_solvers", "SPEC", "METHOD"]


def solve_toppra_lp(problem: Problem, solver: str | None, options: ToppraOptions, settings: SolverSettings) -> Result:
    """Solve the time-optimal problem with TOPP-RA's per-stage LPs.

    Parameters
    ----------
    problem : Problem
    solver : str, optional
        Stage-LP backend: a CVXPY LP solver (default ``"CLARABEL"``) or a registered backend (``"exact"``).
    options : ToppraOptions
        ``reachable``: also compute the reachable sets (off by default); ``trim``: the greedy pass's targets
        (:meth:`.toppra_passes.Passes.targets`); the friction passes' ``ccp_*`` and ``chord_ratios``.
    settings : SolverSettings
        For the stage solver.
    """
    if problem.rows.has_sqrt:  # viscous friction: repeated linearised passes (toppra_friction.py)
        return solve_toppra_friction(problem, solver, options, settings)
    data = StageData.linear(problem)
    t0 = time.perf_counter()
    stage = make_stage_solver(solver, data, settings)
    build = time.perf_counter() - t0
    passes = Passes(problem, stage, trim=options.trim)
    K = passes.controllable()
    profile = passes.forward(K)
    L = passes.reachable() if options.reachable else np.empty((0, 2))
    notes: tuple[str, ...] = ()
    if passes.relaxed:
        notes = (f"forward pass widened some rows by {passes.relaxed:g} (normalised) at boundary states",)
    return Result(
        problem=problem,
        profile=profile,
        method=METHOD,
        solver=stage.name,
        status="inaccurate" if passes.inaccurate else "optimal",
        solver_status=passes.last_status,
        timings=Timings(coefficients_s=problem.coefficient_time_s, build_s=build, solve_s=passes.seconds),
        settings={
            "scheme": problem.scheme,
            "reachable": options.reachable,
            "trim": options.trim,
            "solver_options": dict(settings.solver_options),
        },
        controllable=K,
        reachable=L,
        iterations=passes.iterations,
        notes=notes,
        rows_widened=passes.relaxed,
    )


def stage_solvers() -> tuple[str, ...]:
    """The stage-LP solver names toppra-lp accepts: CLARABEL first, the registered backends, the other LP solvers."""
    lp = [s for s in lp_solvers() if s != "CLARABEL"]
    return ("CLARABEL", *sorted(STAGE_SOLVERS), *lp)


SPEC = register(
    MethodSpec(
        name=METHOD,
        description="TOPP-RA: per-stage LPs (controllable sets, greedy forward pass; reachable sets on request)",
        run=solve_toppra_lp,
        options=ToppraOptions,
        capabilities=Capabilities(sets=("controllable", "reachable"), optional_sets=("reachable",)),
        solvers=stage_solvers,
    )
)
