"""cvxtopp: smooth time-optimal path parameterisation for robots, as convex programs in CVXPY + Clarabel.

Data flows one way: Robot + JointPath → Problem (coefficients once) → formulation → Result
→ [smoother → Result] → Trajectory (continuous, evaluable at any t) → Samples → metrics → report.
"""

from __future__ import annotations

import logging

from .api import available_methods, solve
from .constraints import CartesianSpeed, UserRows
from .errors import CvxtoppError, InfeasibleError, InvalidInputError, OutputError, SolverError
from .metrics import Metrics, evaluate
from .objectives import (
    Linear,
    Objective,
    ObjectiveVariables,
    ThermalEnergy,
    Time,
    TorqueVariation,
    UserObjective,
    parse_objective,
)
from .path import JointPath
from .problem import Problem
from .result import ObjectiveValue, Profile, Result, Timings
from .robot import Robot
from .ros import RosTrajectory
from .samples import Samples
from .smoothing import available_smoothers, smooth
from .trajectory import Trajectory

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "CartesianSpeed",
    "CvxtoppError",
    "InfeasibleError",
    "InvalidInputError",
    "JointPath",
    "Linear",
    "Metrics",
    "Objective",
    "ObjectiveValue",
    "ObjectiveVariables",
    "OutputError",
    "Problem",
    "Profile",
    "Result",
    "Robot",
    "RosTrajectory",
    "Samples",
    "SolverError",
    "ThermalEnergy",
    "Time",
    "Timings",
    "TorqueVariation",
    "Trajectory",
    "UserRows",
    "UserObjective",
    "__version__",
    "available_methods",
    "available_smoothers",
    "evaluate",
    "parse_objective",
    "smooth",
    "solve",
]
