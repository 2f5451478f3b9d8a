"""Formulations, one file each, registered by name (see :func:`available_methods`)."""

from . import smooth_socp, socp, stage_exact, toppra_lp  # noqa: F401  (registration side effects)
from .base import available_methods, conic_solvers, get_formulation, register

__all__ = ["available_methods", "conic_solvers", "get_formulation", "register"]
