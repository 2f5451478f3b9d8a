"""``smooth-socp``: the time-optimal SOCP with a bound on the torque jump at every grid point.

The convex alternative to the seed's Bezier smoothing (seed §3.3): instead of repairing the bang–bang optimum
afterwards, the jump of every joint torque across every interior grid node k is bounded in the program itself,

    |τ_j(s_k⁺) − τ_j(s_k⁻)| = |m_j(s_k)·(a_k − a_{k−1})| ≤ δ·τmax_j,        k = 1…N−1,

with a_k = (b_{k+1} − b_k)/(2Δ_k) eliminated as in Verscheure's SOCP (Verscheure et al., IEEE TAC 2009). The
rows are linear in b, so the program stays an SOCP (the friction handling of ``socp`` applies unchanged) and
its optimum is the fastest profile on the grid whose ``torque_jump`` (docs/design.md, Metrics) is ≤ δ. It
needs no switch detection and no heuristics; δ is the user's choice (dimensionless, a fraction of τmax_j).

The rows are built by :class:`~cvxtopp.formulations.socp.SocpModel` (``max_jump=δ``); this module only
validates δ and registers the method.
"""

from __future__ import annotations

from ..problem import Problem
from ..result import Result
from .base import conic_solvers
from .options import SmoothSocpOptions, SolverSettings
from .registry import Capabilities, MethodSpec, register
from .socp import OBJECTIVES, run_socp

__all__ = ["solve_smooth_socp", "METHOD", "SPEC"]

METHOD = "smooth-socp"


def solve_smooth_socp(
    problem: Problem, solver: str | None, options: SmoothSocpOptions, settings: SolverSettings
) -> Result:
    """Solve the time-optimal SOCP with the torque jump bounded by δ·τmax at every interior grid node.

    Parameters
    ----------
    problem : Problem
    solver : str, optional
        Any installed CVXPY conic solver (default ``"CLARABEL"``).
    options : SmoothSocpOptions
        ``max_jump`` (required): δ > 0, the largest allowed |Δτ_j|/τmax_j across a grid node
        (dimensionless); the convex–concave iterations as for ``socp``.
    settings : SolverSettings

    Returns
    -------
    Result
        ``method="smooth-socp"``, ``settings["max_jump"] = δ``.

    Raises
    ------
    InfeasibleError
        No profile on this grid meets the limits with jumps ≤ δ (e.g. δ too small for the boundary values).
    """
    return run_socp(problem, METHOD, solver, options, settings, max_jump=options.max_jump)


SPEC = register(
    MethodSpec(
        name=METHOD,
        description="SOCP with |m_j(s_k)(a_k − a_{k−1})| ≤ δ·τmax_j at every grid point (needs max_jump=δ)",
        run=solve_smooth_socp,
        options=SmoothSocpOptions,
        capabilities=Capabilities(
            limits=("torque", "velocity", "acceleration", "torque_jump", "cartesian_speed", "user_rows"),
            objectives=OBJECTIVES,
            requires=("max_jump",),
            global_optimum=True,
        ),
        solvers=lambda: tuple(conic_solvers()),
    )
)
