"""Formulations, one file each, registered by name with their options and capabilities (:mod:`.registry`)."""

from . import jerk_scp, smooth_socp, socp, stage_exact, toppra_clarabel, toppra_lp  # noqa: F401  (registration side effects)
from .base import conic_solvers
from .jerk_scp import JerkResult, JerkScpError, JerkScpOptions
from .options import SmoothSocpOptions, SocpOptions, SolverSettings, ToppraOptions
from .registry import Capabilities, MethodSpec, available_methods, get_method, methods

__all__ = [
    "available_methods",
    "conic_solvers",
    "get_method",
    "methods",
    "Capabilities",
    "MethodSpec",
    "SocpOptions",
    "SmoothSocpOptions",
    "ToppraOptions",
    "SolverSettings",
    "JerkScpOptions",
    "JerkResult",
    "JerkScpError",
]
