"""``smooth-socp``: the time-optimal SOCP with a bound on the torque jump at every grid point.

The convex alternative to the seed's Bezier smoothing (seed §3.3): instead of repairing the bang–bang optimum
afterwards, the jump of every joint torque across every interior grid node k is bounded in the program itself,

    |τ_j(s_k⁺) − τ_j(s_k⁻)| = |m_j(s_k)·(a_k − a_{k−1})| ≤ δ·τmax_j,        k = 1…N−1,

with a_k = (b_{k+1} − b_k)/(2Δ_k) eliminated as in Verscheure's SOCP (Verscheure et al., IEEE TAC 2009). The
rows are linear in b, so the program stays an SOCP (the friction handling of ``socp`` applies unchanged) and
its optimum is the fastest profile on the grid whose ``torque_jump`` (DESIGN §2) is ≤ δ. It needs no switch
detection and no heuristics; δ is the user's choice (dimensionless, a fraction of τmax_j).

The rows are built by :class:`~cvxtopp.formulations.socp.SocpModel` (``max_jump=δ``); this module only
validates δ and registers the method.
"""

from __future__ import annotations

import math

from ..errors import InvalidInputError
from ..problem import Problem
from ..result import Result
from .base import register
from .socp import _run

__all__ = ["solve_smooth_socp", "METHOD"]

METHOD = "smooth-socp"


def _max_jump(value: object) -> float:
    """δ as a float; InvalidInputError unless finite and > 0."""
    if value is None:
        raise InvalidInputError("max_jump", value, "smooth-socp needs max_jump=δ > 0 (a fraction of τmax, e.g. 0.05)")
    try:
        delta = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInputError("max_jump", value, "must be a number > 0") from None
    if not (math.isfinite(delta) and delta > 0):
        raise InvalidInputError("max_jump", value, "must be finite and > 0")
    return delta


@register(METHOD, "SOCP with |m_j(s_k)(a_k − a_{k−1})| ≤ δ·τmax_j at every grid point (needs max_jump=δ)")
def solve_smooth_socp(problem: Problem, solver: str | None = None, **options: object) -> Result:
    """Solve the time-optimal SOCP with the torque jump bounded by δ·τmax at every interior grid node.

    Parameters
    ----------
    problem : Problem
    solver : str, optional
        Any installed CVXPY conic solver (default ``"CLARABEL"``).
    **options
        ``max_jump`` (required): δ > 0, the largest allowed |Δτ_j|/τmax_j across a grid node
        (dimensionless). ``ccp_tol`` and ``ccp_max_iter`` as for ``socp``; the rest go to the solver.

    Returns
    -------
    Result
        ``method="smooth-socp"``, ``settings["max_jump"] = δ``.

    Raises
    ------
    InvalidInputError
        ``max_jump`` missing, not a number, or ≤ 0.
    InfeasibleError
        No profile on this grid meets the limits with jumps ≤ δ (e.g. δ too small for the boundary values).
    """
    delta = _max_jump(options.pop("max_jump", None))
    return _run(problem, METHOD, solver, delta, **options)
