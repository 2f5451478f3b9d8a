"""Objectives of the SOCP: time, thermal energy, torque variation, a linear term, a user's own, and their sums.

Every term is a function of the grid profile (b at the nodes, a = (b_{k+1} − b_k)/(2Δ_k) on the intervals) and
of the path-projected torque τ = m·a + c·b + g (``Problem.nodes``; rigid-body torque, friction excluded). The
torque of interval k is taken at its left node with its own s̈,

    τ_k = m(s_k)·a_k + c(s_k)·b_k + g(s_k),  k = 0…N−1,  shape (N, n) [N·m],

and interval k lasts t_k = 2Δ_k/(√b_k + √b_{k+1}) [s] (exact for constant s̈). The terms:

* :class:`Time`: T = Σ_k t_k [s].
* :class:`ThermalEnergy`: E = Σ_k t_k Σ_j w_j τ_kj² [N²·m²·s], the discretised ∫ Σ_j w_j τ_j² dt of Verscheure,
  Demeulenaere, Swevers, De Schutter and Diehl, "Time-optimal path tracking for robots: a convex optimization
  approach", IEEE TAC 54(10), 2009, §IV-B (their "thermal energy" objective). It is convex in b: with e_k ≤ √b_k
  (the SOCP's own hypograph variable) t_k·‖√w ⊙ τ_k‖² = 2Δ_k·‖√w ⊙ τ_k‖²/(e_k + e_{k+1}), a quadratic over a
  linear function, decreasing in e, so the minimum is attained at e = √b.
* :class:`TorqueVariation`: V = Σ_{k=0}^{N−2} Σ_j w_j |τ_{k+1,j} − τ_{k,j}| [N·m], the total variation of the
  torque along the grid (convex: a sum of absolute values of affine functions of b).
* :class:`Linear`: L = Σ_k α_k b_k + Σ_k β_k a_k with α of shape (N+1,) and β of shape (N,), on the Problem's grid.
* :class:`UserObjective`: a callable that receives the CVXPY variables (:class:`ObjectiveVariables`) and returns
  a convex scalar CVXPY expression; it is checked for DCP when the model is built.

An :class:`Objective` is a weighted sum of terms, written ``Time() + 0.1 * ThermalEnergy()`` or parsed from a
string such as ``"time+0.1*thermal"`` (:func:`parse_objective`; the names are :data:`TERMS`). These definitions
coincide with copp-py's ``Time``, ``ThermalEnergy`` (its ``normalize`` n_j is √w_j), ``TotalVariationTorque``
(n_j = w_j) and ``Linear`` (α on its node state ṡ², β on its interval control s̈) for ``copp2_socp``;
docs/objectives.md has the correspondence and how the tests check it.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .errors import InvalidInputError
from .result import ObjectiveValue, Profile, TermValue, interval_times

if TYPE_CHECKING:
    import cvxpy as cp

    from .problem import Problem

__all__ = [
    "Time",
    "ThermalEnergy",
    "TorqueVariation",
    "Linear",
    "UserObjective",
    "ObjectiveVariables",
    "Objective",
    "Term",
    "ObjectiveLike",
    "TERMS",
    "as_objective",
    "parse_objective",
    "interval_torques",
    "thermal_energy",
    "torque_variation",
    "evaluate_objective",
]


def _joint_weights(field_name: str, weights: object) -> tuple[float, ...]:
    """Validated per-joint weights: finite and ≥ 0 (an empty tuple means 1 for every joint)."""
    try:
        values = tuple(float(w) for w in np.atleast_1d(np.asarray(weights, dtype=float)))
    except (TypeError, ValueError):
        raise InvalidInputError(field_name, weights, "weights must be a sequence of numbers") from None
    if not all(math.isfinite(w) and w >= 0 for w in values):
        raise InvalidInputError(field_name, weights, "weights must be finite and ≥ 0")
    return values


class _Composable:
    """Terms and objectives add and scale: ``Time() + 0.1 * ThermalEnergy()``."""

    def _objective(self) -> Objective:
        return Objective(((1.0, self),))  # type: ignore[arg-type]  # every subclass but Objective is a Term

    def __add__(self, other: object) -> Objective:
        if not isinstance(other, _Composable):
            return NotImplemented
        return Objective(self._objective().terms + other._objective().terms)

    def __radd__(self, other: object) -> Objective:
        if other == 0:  # sum([...]) starts from 0
            return self._objective()
        return NotImplemented

    def __mul__(self, weight: object) -> Objective:
        if isinstance(weight, bool) or not isinstance(weight, (int, float)):
            return NotImplemented
        return Objective(tuple((float(weight) * w, t) for w, t in self._objective().terms))

    __rmul__ = __mul__


@dataclass(frozen=True)
class Time(_Composable):
    """The duration T = Σ_k 2Δ_k/(√b_k + √b_{k+1}) [s]."""

    name: ClassVar[str] = "time"
    unit: ClassVar[str] = "s"

    def value(self, problem: Problem, profile: Profile) -> float:
        """T [s]."""
        return profile.duration


@dataclass(frozen=True)
class _TorqueTerm(_Composable):
    """A term of the torques with a weight w_j ≥ 0 per joint (empty: 1 for every joint)."""

    weights: tuple[float, ...] = ()
    name: ClassVar[str] = "torque"

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", _joint_weights(f"{self.name}.weights", self.weights))

    def joint_weights(self, dof: int) -> np.ndarray:
        """The weights as an array of shape (dof,): ones when none were given."""
        if not self.weights:
            return np.ones(dof)
        if len(self.weights) != dof:
            raise InvalidInputError(f"{self.name}.weights", self.weights, f"need one weight per joint ({dof})")
        return np.asarray(self.weights, dtype=float)


@dataclass(frozen=True)
class ThermalEnergy(_TorqueTerm):
    """Thermal energy Σ_k t_k Σ_j w_j τ_kj² [N²·m²·s] (Verscheure et al. 2009, §IV-B).

    Attributes
    ----------
    weights : tuple of float
        w_j ≥ 0 per joint (dimensionless); empty: 1 for every joint.
    """

    name: ClassVar[str] = "thermal"
    unit: ClassVar[str] = "N²·m²·s"

    def value(self, problem: Problem, profile: Profile) -> float:
        """E [N²·m²·s]."""
        return thermal_energy(problem, profile, self.joint_weights(problem.robot.dof))


@dataclass(frozen=True)
class TorqueVariation(_TorqueTerm):
    """Total variation of the torque Σ_k Σ_j w_j |τ_{k+1,j} − τ_{k,j}| [N·m].

    Attributes
    ----------
    weights : tuple of float
        w_j ≥ 0 per joint (dimensionless); empty: 1 for every joint.
    """

    name: ClassVar[str] = "tv"
    unit: ClassVar[str] = "N·m"

    def value(self, problem: Problem, profile: Profile) -> float:
        """V [N·m]."""
        return torque_variation(problem, profile, self.joint_weights(problem.robot.dof))


@dataclass(frozen=True, eq=False)
class Linear(_Composable):
    """A linear term Σ_k α_k b_k + Σ_k β_k a_k on the Problem's grid.

    Attributes
    ----------
    on_b : ndarray, shape (N+1,)
        α, the coefficients of b = ṡ² at the grid points [per (path units/s)²].
    on_a : ndarray, shape (N,)
        β, the coefficients of a = s̈ on the intervals [per path units/s²].

    Its coefficients belong to one grid, so a certified solve with it needs ``refine=False`` (the refined grid
    has other nodes), and it is solved on the path coordinate as given (no rescaling of s).
    """

    on_b: np.ndarray
    on_a: np.ndarray
    name: ClassVar[str] = "linear"
    unit: ClassVar[str] = "(objective units)"

    def __post_init__(self) -> None:
        for name in ("on_b", "on_a"):
            try:
                value = np.array(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                raise InvalidInputError(f"linear.{name}", getattr(self, name), "must be an array of numbers") from None
            if value.ndim != 1 or not np.isfinite(value).all():
                raise InvalidInputError(f"linear.{name}", getattr(self, name), "must be a finite 1-D array")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if self.on_b.shape[0] != self.on_a.shape[0] + 1:
            raise InvalidInputError(
                "linear.on_a", self.on_a.shape, f"need N = {self.on_b.shape[0] - 1} entries (on_b has N+1)"
            )

    def check_grid(self, problem: Problem) -> None:
        """Refuse a grid of another size than the coefficients'."""
        if self.on_b.shape[0] != problem.N + 1:
            raise InvalidInputError(
                "objective",
                "linear",
                f"its on_b has {self.on_b.shape[0]} entries but the grid has N+1 = {problem.N + 1} points (a"
                " certified solve refines the grid around the switches: pass refine=False)",
            )

    def value(self, problem: Problem, profile: Profile) -> float:
        """α·b + β·a."""
        self.check_grid(problem)
        return float(self.on_b @ profile.b + self.on_a @ profile.a)


@dataclass(frozen=True)
class ObjectiveVariables:
    """What a :class:`UserObjective` receives: the CVXPY variables and expressions of the SOCP.

    Attributes
    ----------
    b : cvxpy.Variable, shape (N+1,)
        ṡ² at the grid points [(path units/s)²].
    a : cvxpy.Expression, shape (N,)
        s̈ on the intervals, (b_{k+1} − b_k)/(2Δ_k) [path units/s²].
    tau : cvxpy.Expression, shape (N, n)
        τ_k = m(s_k)·a_k + c(s_k)·b_k + g(s_k), the rigid-body torque of interval k at its left node [N·m].
    e : cvxpy.Variable, shape (N+1,)
        e_k ≤ √b_k (rotated cone); = ṡ_k at the optimum wherever the objective rewards speed.
    d : cvxpy.Variable, shape (N,)
        d_k ≥ 1/(e_k + e_{k+1}), so 2Δ_k·d_k ≥ t_k (the interval's duration) [s per path unit].
    duration : cvxpy.Expression
        Σ_k 2Δ_k d_k, an upper bound of T that is exact when minimised [s].
    s : ndarray, shape (N+1,)
        The grid [path units].
    delta : ndarray, shape (N,)
        Δ_k = s_{k+1} − s_k [path units].
    problem : Problem
        The Problem being solved (``problem.nodes`` holds q, q′, q″, m, c, g at the nodes).
    """

    b: Any
    a: Any
    tau: Any
    e: Any
    d: Any
    duration: Any
    s: np.ndarray
    delta: np.ndarray
    problem: Any


@dataclass(frozen=True, eq=False)
class UserObjective(_Composable):
    """A user's objective: ``function(variables)`` → a convex scalar CVXPY expression.

    Attributes
    ----------
    function : callable
        ``function(ObjectiveVariables) -> cvxpy.Expression``; non-DCP, non-convex, non-scalar or a value that is
        not a CVXPY expression raises :class:`~cvxtopp.errors.InvalidInputError` (field ``objective``) when the
        model is built.
    name : str
        How the term is named in labels and :class:`~cvxtopp.result.ObjectiveValue` (default ``"user"``).

    The variables are on the path coordinate as given (such an objective is never solved on a rescaled s).
    """

    function: Callable[[ObjectiveVariables], cp.Expression]
    name: str = "user"
    unit: ClassVar[str] = "(user units)"

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise InvalidInputError("objective", self.function, "a user objective must be a callable")
        if not isinstance(self.name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_-]*", self.name):
            raise InvalidInputError("objective.name", self.name, "must be a word (letters, digits, _ or -)")


Term = Time | ThermalEnergy | TorqueVariation | Linear | UserObjective

#: the terms a string may name (:func:`parse_objective`), with their default parameters
TERMS: Mapping[str, Callable[[], Term]] = {
    "time": Time,
    "thermal": ThermalEnergy,
    "tv": TorqueVariation,
}


@dataclass(frozen=True)
class Objective(_Composable):
    """A weighted sum of terms, minimised by ``socp`` and ``smooth-socp``.

    Attributes
    ----------
    terms : tuple of (float, Term)
        (weight ≥ 0, term) pairs; at least one weight > 0.
    """

    terms: tuple[tuple[float, Term], ...] = field(default_factory=lambda: ((1.0, Time()),))

    def __post_init__(self) -> None:
        given = self.terms
        pairs = isinstance(given, (tuple, list)) and all(isinstance(p, (tuple, list)) and len(p) == 2 for p in given)
        if not pairs or not all(
            isinstance(w, numbers.Real) and not isinstance(w, bool) and isinstance(t, Term) for w, t in given
        ):
            raise InvalidInputError(
                "objective", repr(given)[:80], "must be (weight, term) pairs of a real number and a term"
            )
        terms = tuple((float(w), t) for w, t in given)
        if not terms:
            raise InvalidInputError("objective", self.terms, "needs at least one term")
        for w, t in terms:
            if not (math.isfinite(w) and w >= 0):
                raise InvalidInputError(
                    "objective", self.label_of(terms), f"weight {w} of {t.name} must be finite, ≥ 0"
                )
        if not any(w > 0 for w, _ in terms):
            raise InvalidInputError("objective", self.label_of(terms), "needs a term with a weight > 0")
        names = [t.name for _, t in terms]
        if len(set(names)) != len(names):
            raise InvalidInputError("objective", self.label_of(terms), "names a term twice")
        object.__setattr__(self, "terms", terms)

    def _objective(self) -> Objective:
        return self

    @staticmethod
    def label_of(terms: tuple[tuple[float, Term], ...]) -> str:
        """``"time+0.1*thermal"``: the terms as :func:`parse_objective` reads them."""
        return "+".join(t.name if w == 1.0 else f"{w:g}*{t.name}" for w, t in terms)

    @property
    def label(self) -> str:
        """The objective as a string (:meth:`label_of`)."""
        return self.label_of(self.terms)

    @property
    def names(self) -> tuple[str, ...]:
        """The terms' names, in order."""
        return tuple(t.name for _, t in self.terms)

    @property
    def time_only(self) -> bool:
        """Only the duration is weighted (its minimiser is the time-optimal profile)."""
        return all(isinstance(t, Time) or w == 0.0 for w, t in self.terms)

    @property
    def scale_free(self) -> bool:
        """Its value does not depend on the unit of s (time, thermal energy and torque variation do not; a
        linear or user term is written in the caller's s)."""
        return all(isinstance(t, (Time, ThermalEnergy, TorqueVariation)) for _, t in self.terms)

    @property
    def grid_bound(self) -> bool:
        """It has a :class:`Linear` term, whose coefficients belong to one grid."""
        return any(isinstance(t, Linear) for _, t in self.terms)


#: what an ``objective`` option accepts: an objective, one term, or a string for :func:`parse_objective`
ObjectiveLike = Objective | Time | ThermalEnergy | TorqueVariation | Linear | UserObjective | str


def as_objective(given: object, field_name: str = "objective") -> Objective:
    """An :class:`Objective` from an objective, a single term or a string (:func:`parse_objective`)."""
    if isinstance(given, _Composable):
        return given._objective()
    if isinstance(given, str):
        return parse_objective(given, field_name)
    raise InvalidInputError(
        field_name,
        given,
        "must be an Objective, a term (Time(), ThermalEnergy(), …) or a string like 'time+0.1*thermal'",
    )


_TERM = re.compile(r"\s*(?:(?P<w>[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*\*\s*)?(?P<name>[A-Za-z_]+)\s*")


def parse_objective(text: str, field_name: str = "objective") -> Objective:
    """The objective written as ``"time+0.1*thermal"``: terms ``[weight*]name`` joined by ``+``.

    Parameters
    ----------
    text : str
        Term names from :data:`TERMS` (``time``, ``thermal``, ``tv``) with their default (unit) joint weights;
        weights ≥ 0 as decimal numbers.
    field_name : str
        The field named in errors.

    Raises
    ------
    InvalidInputError
        An unknown term, a malformed weight or an empty string, naming ``field_name``.
    """
    if not isinstance(text, str) or not text.strip():
        raise InvalidInputError(field_name, text, "expected terms like 'time+0.1*thermal'")
    terms: list[tuple[float, Term]] = []
    for part in text.split("+"):
        match = _TERM.fullmatch(part)
        if match is None:
            raise InvalidInputError(field_name, text, f"cannot read the term {part.strip()!r}; write [weight*]name")
        name = match["name"].lower()
        if name not in TERMS:
            hint = " (a linear term needs its coefficients: use cvxtopp.objectives.Linear)" if name == "linear" else ""
            raise InvalidInputError(field_name, text, f"unknown term {name!r}; valid: {', '.join(TERMS)}{hint}")
        terms.append((float(match["w"]) if match["w"] else 1.0, TERMS[name]()))
    return Objective(tuple(terms))


def interval_torques(problem: Problem, profile: Profile) -> np.ndarray:
    """τ_k = m(s_k)·a_k + c(s_k)·b_k + g(s_k) for k = 0…N−1, shape (N, n) [N·m] (rigid-body, at left nodes)."""
    nodes = problem.nodes
    a, b = profile.a[:, None], profile.b[:-1, None]
    return nodes.m[:-1] * a + nodes.c[:-1] * b + nodes.g[:-1]


def thermal_energy(problem: Problem, profile: Profile, weights: np.ndarray | None = None) -> float:
    """Σ_k t_k Σ_j w_j τ_kj² [N²·m²·s] for any profile on ``problem``'s grid (inf when it stops on an interval).

    Parameters
    ----------
    problem : Problem
    profile : Profile
        On ``problem``'s grid.
    weights : ndarray, shape (n,), optional
        w_j (default 1 for every joint).
    """
    w = np.ones(problem.robot.dof) if weights is None else np.asarray(weights, dtype=float)
    tau = interval_torques(problem, profile)
    per_interval = (tau**2) @ w
    t = interval_times(profile.s, profile.b)
    used = per_interval > 0
    return float(np.sum(per_interval[used] * t[used]))


def torque_variation(problem: Problem, profile: Profile, weights: np.ndarray | None = None) -> float:
    """Σ_{k=0}^{N−2} Σ_j w_j |τ_{k+1,j} − τ_{k,j}| [N·m] for any profile on ``problem``'s grid."""
    w = np.ones(problem.robot.dof) if weights is None else np.asarray(weights, dtype=float)
    tau = interval_torques(problem, profile)
    return float(np.abs(np.diff(tau, axis=0)).sum(axis=0) @ w)


def evaluate_objective(
    objective: Objective,
    problem: Problem,
    profile: Profile,
    user_value: Callable[[UserObjective], float] | None = None,
) -> ObjectiveValue:
    """The value of ``objective`` (and of each term) at ``profile``.

    Parameters
    ----------
    objective : Objective
    problem : Problem
    profile : Profile
        On ``problem``'s grid.
    user_value : callable, optional
        The value of a :class:`UserObjective` term (its CVXPY expression at the profile); NaN without it.

    Returns
    -------
    ObjectiveValue
        ``value`` = Σ weight·term value, ``terms`` the unweighted values with their units.
    """
    values = []
    for weight, term in objective.terms:
        if isinstance(term, UserObjective):
            value = user_value(term) if user_value is not None else float("nan")
        else:
            value = term.value(problem, profile)
        values.append(TermValue(name=term.name, weight=weight, value=float(value), unit=term.unit))
    total = float(sum(t.weight * t.value for t in values if t.weight != 0.0))
    return ObjectiveValue(label=objective.label, value=total, terms=tuple(values))
