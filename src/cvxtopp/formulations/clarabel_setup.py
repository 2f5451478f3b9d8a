"""Clarabel helpers shared by the direct SOCP and the direct stage LPs: the status map and the settings.

The settings of the direct SOCP are matched to the accuracy the results need (grid_violation ≤ 1e-6,
durations to 1e-6) on data that is already scaled (rows by τmax, b by σ); the measurements behind each choice
are in docs/performance-notes.md.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

__all__ = [
    "CLARABEL_STATUS",
    "CLARABEL_ERRORS",
    "DIRECT_SETTINGS",
    "FALLBACK_SETTINGS",
    "SHORT_STEP_SETTINGS",
    "ATTEMPTS",
    "ClarabelSolution",
    "clarabel_settings",
]

#: Clarabel's own statuses → cvxpy's status names (as in cvxpy's Clarabel interface; the names as strings, so
#: that this module does not import CVXPY)
CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
}

#: what building or solving Clarabel data raises on a bad option or bad data
CLARABEL_ERRORS = (ValueError, RuntimeError, TypeError, AttributeError)

#: the direct SOCP's first attempt: feasibility and gaps of 1e-7 (ten times inside the promised 1e-6), no
#: iterative refinement, equilibration or static regularisation (the data is scaled already; each costs time)
DIRECT_SETTINGS: dict[str, object] = {
    "tol_feas": 1e-7,
    "tol_gap_abs": 1e-7,
    "tol_gap_rel": 1e-7,
    "iterative_refinement_enable": False,
    "equilibrate_enable": False,
    "static_regularization_enable": False,
}
#: the second attempt when the first does not end "Solved": Clarabel's defaults with tol_feas 1e-7
FALLBACK_SETTINGS: dict[str, object] = {"tol_feas": 1e-7}
#: the third: shorter steps
SHORT_STEP_SETTINGS: dict[str, object] = {"tol_feas": 1e-7, "max_step_fraction": 0.9}
#: the direct SOCP's cascade of settings, tried in turn until one ends "Solved"
ATTEMPTS: tuple[Mapping[str, object], ...] = (DIRECT_SETTINGS, FALLBACK_SETTINGS, SHORT_STEP_SETTINGS)


class ClarabelSolution(Protocol):
    """What this package reads of a ``clarabel.DefaultSolution`` (clarabel ships no type information)."""

    status: object  # a ``clarabel.SolverStatus``; its str() is the status name
    x: Sequence[float]
    z: Sequence[float]
    iterations: int


def clarabel_settings(base: Mapping[str, object], options: Mapping[str, object], **fixed: object) -> object:
    """A ``clarabel.DefaultSettings`` with ``base``, then the user's ``options``, then ``fixed`` applied; quiet."""
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for key, value in {**base, **options, **fixed}.items():
        setattr(settings, key, value)
    return settings
