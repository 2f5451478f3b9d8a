"""Profiles and results.

Glossary (used throughout cvxtopp):

* ``s``  path coordinate [path units]; grid s_0 < … < s_N.
* ``sd`` ṡ = ds/dt [path units/s]; ``b`` = ṡ² (state x of TOPP-RA); ``a`` = ``sdd`` = s̈ (control u).
* a is constant on each interval, so b_{k+1} = b_k + 2·a_k·Δ_k and the duration is exact:
  T = Σ_k 2Δ_k / (√b_k + √b_{k+1}).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from .errors import InvalidInputError

if TYPE_CHECKING:
    from .problem import Problem
    from .trajectory import Trajectory

__all__ = [
    "Profile",
    "Timings",
    "Result",
    "ObjectiveValue",
    "TermValue",
    "interval_times",
    "profile_duration",
    "STATUSES",
    "FEASIBILITY",
]

#: ``optimal``: solved to the solver's tolerance; ``inaccurate``: the solver said "almost solved" /
#: "optimal inaccurate" — usable with care, flagged everywhere.
STATUSES = ("optimal", "inaccurate")
#: ``certified``: the dense check (:mod:`cvxtopp.feasibility`) finds no limit exceeded by more than 1e-6 on any
#: whole interval; ``grid-only``: the limits hold at the constraint points but not everywhere between them;
#: ``unchecked``: no dense check was run (a formulation's own result, before :func:`cvxtopp.solve` checks it).
FEASIBILITY = ("certified", "grid-only", "unchecked")

_EMPTY_SETS = np.empty((0, 2))


def interval_times(s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact time of each interval under constant s̈: 2Δ_k/(√b_k + √b_{k+1}), shape (N,) [s]."""
    sd = np.sqrt(np.maximum(b, 0.0))
    den = sd[:-1] + sd[1:]
    with np.errstate(divide="ignore"):
        return np.where(den > 0, 2.0 * np.diff(s) / np.where(den > 0, den, 1.0), np.inf)


def profile_duration(s: np.ndarray, b: np.ndarray) -> float:
    """T = Σ 2Δ_k/(√b_k + √b_{k+1}) [s]."""
    return float(interval_times(s, b).sum())


@dataclass(frozen=True, eq=False)
class Profile:
    """A time law on the grid.

    Attributes
    ----------
    s : ndarray, shape (N+1,)
        Grid [path units].
    b : ndarray, shape (N+1,)
        ṡ² at the grid points [(path units/s)²], ≥ 0.
    a : ndarray, shape (N,)
        s̈ on each interval [path units/s²]; b_{k+1} = b_k + 2 a_k Δ_k.
    """

    s: np.ndarray
    b: np.ndarray
    a: np.ndarray

    def __post_init__(self) -> None:
        s = np.asarray(self.s, dtype=float)
        b = np.asarray(self.b, dtype=float)
        a = np.asarray(self.a, dtype=float)
        if b.shape != s.shape or a.shape != (s.shape[0] - 1,):
            raise InvalidInputError("profile", (s.shape, b.shape, a.shape), "need s, b of (N+1,) and a of (N,)")
        if not (np.isfinite(b).all() and np.isfinite(a).all()):
            raise InvalidInputError("profile", "b/a", "contains NaN or inf")
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "b", np.maximum(b, 0.0))
        object.__setattr__(self, "a", a)

    @classmethod
    def from_b(cls, s: np.ndarray, b: np.ndarray) -> Profile:
        """The profile whose a follows from b by b_{k+1} = b_k + 2 a_k Δ_k."""
        b = np.maximum(np.asarray(b, dtype=float), 0.0)
        return cls(s=s, b=b, a=np.diff(b) / (2.0 * np.diff(s)))

    @property
    def sd(self) -> np.ndarray:
        """ṡ = √b at the grid points, shape (N+1,)."""
        return np.sqrt(self.b)

    @property
    def duration(self) -> float:
        """Exact duration T [s]."""
        return profile_duration(self.s, self.b)

    def times(self) -> np.ndarray:
        """Time at each grid point, shape (N+1,) [s]; t_0 = 0."""
        return np.concatenate([[0.0], np.cumsum(interval_times(self.s, self.b))])


@dataclass(frozen=True)
class Timings:
    """Wall-clock timings [s].

    ``coefficients_s``: pinocchio coefficients (the Problem); ``build_s``: building the convex program(s);
    ``solve_s``: solver calls; ``smoothing_s``: smoothing, if any; ``check_s``: the dense continuous-time
    checks. ``total_s`` is their sum.
    """

    coefficients_s: float = 0.0
    build_s: float = 0.0
    solve_s: float = 0.0
    smoothing_s: float = 0.0
    check_s: float = 0.0

    @property
    def total_s(self) -> float:
        """Sum of all stages [s]."""
        return self.coefficients_s + self.build_s + self.solve_s + self.smoothing_s + self.check_s


@dataclass(frozen=True)
class TermValue:
    """One term of an objective at a profile.

    Attributes
    ----------
    name : str
        The term (``"time"``, ``"thermal"``, ``"tv"``, ``"linear"``, a user term's name).
    weight : float
        Its weight in the objective.
    value : float
        Its unweighted value, in ``unit``.
    unit : str
        ``"s"`` for time, ``"N²·m²·s"`` for thermal energy, ``"N·m"`` for torque variation.
    """

    name: str
    weight: float
    value: float
    unit: str


@dataclass(frozen=True)
class ObjectiveValue:
    """The objective a result minimised, and its value at the result's profile (:mod:`cvxtopp.objectives`).

    Attributes
    ----------
    label : str
        The objective as a string (``"time"``, ``"time+0.1*thermal"``).
    value : float
        Σ weight·term value; NaN when not evaluated (a smoothed profile, a peer's result).
    terms : tuple of TermValue
        Each term's unweighted value.
    """

    label: str = "time"
    value: float = float("nan")
    terms: tuple[TermValue, ...] = ()

    def term(self, name: str) -> float:
        """The unweighted value of the term ``name``; NaN when the objective has no such term."""
        return next((t.value for t in self.terms if t.name == name), float("nan"))


@dataclass(frozen=True, eq=False)
class Result:
    """What a formulation (or a smoother) returns.

    Attributes
    ----------
    problem : Problem
    profile : Profile
    method : str
        Formulation name (``"socp"``, ``"toppra-lp"``, …).
    solver : str
        Solver name (``"CLARABEL"``, ``"exact"``, …).
    status : {"optimal", "inaccurate"}
    solver_status : str
        The solver's own last status string (e.g. Clarabel's ``"Solved"``).
    timings : Timings
    settings : Mapping
        Formulation settings, plain values.
    controllable, reachable : ndarray, shape (N+1, 2)
        TOPP-RA sets [min b, max b] per grid point; shape (0, 2) for methods that do not compute them.
    iterations : int
        Solver iterations (summed over stages / friction iterations).
    history : tuple of float
        Durations of successive convex–concave (friction) iterates; empty when not iterated.
    smoother : str
        ``"none"`` or the smoother's name.
    notes : tuple of str
        Human-readable facts about how the result was produced (repairs, caps hit, …).
    feasibility : {"certified", "grid-only", "unchecked"}
        What the dense continuous-time check found (see :data:`FEASIBILITY`).
    continuous_excess : float
        Its worst relative excess of any limit anywhere on the path (NaN when unchecked).
    exchange_rounds : int
        Exchange rounds of a certified solve (:mod:`cvxtopp.certify`); 0 otherwise.
    friction_stop : {"none", "converged", "rose", "failed", "cap"}
        How the convex–concave loop for viscous friction ended (:mod:`cvxtopp.formulations.ccp`); ``"none"``
        when it did not run.
    friction_lowered : int
        How often its first linearisation point was lowered.
    grid_violation : float
        The largest relative excess of a limit at the constraint points, as :func:`cvxtopp.solve` re-checks
        every result (one above :data:`cvxtopp.api.GRID_VIOLATION_LIMIT` is marked ``"inaccurate"``) and a
        smoother its profile; NaN when not re-checked (a formulation's own result).
    stalls : tuple of float
        Path coordinates s of the interior grid points where the profile stops (ṡ ≈ 0) although its
        controllable sets allow moving on (:func:`cvxtopp.scaling.flag_stalls`, which also warns); empty when
        it does not.
    rows_widened : float
        The largest widening (normalised) of the rows that toppra-lp's forward pass needed at boundary states;
        0 when none.
    split_spans : int
        The number of spans the direct Clarabel SOCP was solved in (:mod:`cvxtopp.formulations.socp_split`);
        0 when it was solved as one problem.
    split_gap : float
        The split solve's certificate: (T − its dual lower bound)/T; NaN when not split.
    switches : int
        Switches of s̈ the smoother found (0 when not smoothed).
    switches_curved : int
        Of them, how many were smoothed by the Bezier curve.
    switches_resolved : int
        Of them, how many were re-solved locally by the smooth-SOCP (repair c).
    jumps_resolved : int
        Spans the smoother re-solved locally after the switches (step 6) for torque jumps left there, e.g. at a
        kink of s̈.
    objective : ObjectiveValue
        The objective minimised and its value (and each term's) at the profile; :func:`cvxtopp.solve` evaluates
        it for every method (time for the time-only ones), a smoothed profile's is not evaluated (NaN).
    """

    problem: Problem
    profile: Profile
    method: str
    solver: str
    status: str
    solver_status: str
    timings: Timings
    settings: Mapping[str, object] = field(default_factory=dict)
    controllable: np.ndarray = field(default_factory=lambda: _EMPTY_SETS)
    reachable: np.ndarray = field(default_factory=lambda: _EMPTY_SETS)
    iterations: int = 0
    history: tuple[float, ...] = ()
    smoother: str = "none"
    notes: tuple[str, ...] = ()
    feasibility: str = "unchecked"
    continuous_excess: float = float("nan")
    exchange_rounds: int = 0
    friction_stop: str = "none"
    friction_lowered: int = 0
    grid_violation: float = float("nan")
    stalls: tuple[float, ...] = ()
    rows_widened: float = 0.0
    split_spans: int = 0
    split_gap: float = float("nan")
    switches: int = 0
    switches_curved: int = 0
    switches_resolved: int = 0
    jumps_resolved: int = 0
    objective: ObjectiveValue = field(default_factory=ObjectiveValue)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise InvalidInputError("status", self.status, f"valid: {STATUSES}")
        if self.feasibility not in FEASIBILITY:
            raise InvalidInputError("feasibility", self.feasibility, f"valid: {FEASIBILITY}")
        object.__setattr__(self, "settings", MappingProxyType(dict(self.settings)))

    # ------------------------------------------------------------------ views
    @property
    def duration(self) -> float:
        """Trajectory duration T [s]."""
        return self.profile.duration

    @property
    def s(self) -> np.ndarray:
        """Grid, shape (N+1,)."""
        return self.profile.s

    @property
    def sd(self) -> np.ndarray:
        """ṡ at the grid points, shape (N+1,)."""
        return self.profile.sd

    @property
    def friction_iterations(self) -> int:
        """Number of convex–concave iterations (0 when no viscous friction was handled)."""
        return len(self.history)

    def with_profile(self, profile: Profile, **changes: object) -> Result:
        """A copy with a new profile (used by smoothers); its dense check is the caller's to record, so the
        copy is ``unchecked`` (and its ``grid_violation`` NaN) unless ``changes`` say otherwise (the old profile's
        certificate is not its)."""
        unchecked = {
            "feasibility": "unchecked",
            "continuous_excess": float("nan"),
            "exchange_rounds": 0,
            "grid_violation": float("nan"),
            "objective": ObjectiveValue(label=self.objective.label),
        }
        return replace(self, profile=profile, **{**unchecked, **changes})  # type: ignore[arg-type]  # fields by name

    def trajectory(self) -> Trajectory:
        """The continuous trajectory of the time law: q, q̇, q̈ and τ (pinocchio RNEA + friction) at any t,
        and :meth:`~cvxtopp.trajectory.Trajectory.sample` for time samples (see :mod:`cvxtopp.trajectory`)."""
        from .trajectory import Trajectory

        return Trajectory(self.problem.robot, self.problem.path, self.profile)
