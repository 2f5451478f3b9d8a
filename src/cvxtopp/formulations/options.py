"""Typed method options and solver settings, validated by name and type.

Each method takes one frozen options dataclass (:class:`SocpOptions`, :class:`SmoothSocpOptions`,
:class:`ToppraOptions`); every method takes the same :class:`SolverSettings`, which hold what goes to the solver
and the developer switches that choose a backend. :func:`parse` builds either from a mapping: an unknown name
or a value of the wrong type raises :class:`~cvxtopp.errors.InvalidInputError` that names the field and lists
the valid ones.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, TypeVar

from ..errors import InvalidInputError
from ..objectives import Objective, ObjectiveLike, as_objective

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = [
    "SocpOptions",
    "SmoothSocpOptions",
    "ToppraOptions",
    "SolverSettings",
    "NoOptions",
    "parse",
    "check_solver_options",
    "CHORD_RATIOS",
]

#: toppra-lp with viscous friction: the chord nodes of the convex-side interpolant of √, as multiples of the
#: linearisation point c (plus 0, c and the stage's largest b̂)
CHORD_RATIOS: tuple[float, ...] = (0.25, 0.5, 0.9, 1.1, 2.0, 4.0)

OptionsT = TypeVar("OptionsT", bound="DataclassInstance")


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise InvalidInputError(name, value, "must be finite and > 0")


@dataclass(frozen=True)
class NoOptions:
    """A method without options."""


@dataclass(frozen=True)
class SocpOptions:
    """Options of ``socp``.

    Attributes
    ----------
    ccp_tol : float
        The convex–concave iterations for viscous friction stop when the duration changes by ≤ this, relative.
    ccp_max_iter : int
        At most this many convex–concave iterations.
    objective : Objective, a term or str
        What to minimise (:mod:`cvxtopp.objectives`): ``"time"`` (the default), ``"time+0.1*thermal"``,
        ``Time() + 0.5 * TorqueVariation()``, a :class:`~cvxtopp.objectives.UserObjective`; stored as an
        :class:`~cvxtopp.objectives.Objective` (:attr:`goal`).
    """

    ccp_tol: float = 1e-9
    ccp_max_iter: int = 50
    objective: ObjectiveLike = "time"

    def __post_init__(self) -> None:
        object.__setattr__(self, "objective", as_objective(self.objective))
        _positive("ccp_tol", self.ccp_tol)
        if self.ccp_max_iter < 1:
            raise InvalidInputError("ccp_max_iter", self.ccp_max_iter, "must be ≥ 1")

    @property
    def goal(self) -> Objective:
        """The objective as an :class:`~cvxtopp.objectives.Objective`."""
        return as_objective(self.objective)


@dataclass(frozen=True)
class SmoothSocpOptions(SocpOptions):
    """Options of ``smooth-socp``: those of ``socp`` and the jump bound.

    Attributes
    ----------
    max_jump : float
        δ > 0, the largest allowed |Δτ_j|/τmax_j across a grid node (dimensionless, e.g. 0.05). Required.
    """

    max_jump: float = math.nan

    def __post_init__(self) -> None:
        super().__post_init__()
        if math.isnan(self.max_jump):
            raise InvalidInputError(
                "max_jump", None, "smooth-socp needs max_jump=δ > 0 (a fraction of τmax, e.g. 0.05)"
            )
        _positive("max_jump", self.max_jump)


@dataclass(frozen=True)
class ToppraOptions:
    """Options of ``toppra-lp``.

    Attributes
    ----------
    reachable : bool
        Also compute the reachable sets (off by default: the profile does not need them; the controllable sets
        and the greedy pass are always computed).
    trim : bool or "stalls"
        ``"stalls"``: the greedy pass aims at trimmed targets where the plain pass would stop the robot at an
        interior grid point; True: always; False: the plain greedy pass of Pham & Pham 2018.
    ccp_tol, ccp_max_iter : float, int
        The linearised passes for viscous friction stop when the duration changes by ≤ ``ccp_tol`` (relative)
        or after ``ccp_max_iter`` passes.
    chord_ratios : tuple of float
        With viscous friction: the chord nodes of the convex side's interpolant of √, as positive multiples of
        the linearisation point (:data:`CHORD_RATIOS`).
    """

    reachable: bool = False
    trim: bool | Literal["stalls"] = "stalls"
    ccp_tol: float = 1e-9
    ccp_max_iter: int = 30
    chord_ratios: tuple[float, ...] = CHORD_RATIOS

    def __post_init__(self) -> None:
        _positive("ccp_tol", self.ccp_tol)
        if self.ccp_max_iter < 1:
            raise InvalidInputError("ccp_max_iter", self.ccp_max_iter, "must be ≥ 1")
        if not self.chord_ratios or not all(math.isfinite(r) and r > 0 for r in self.chord_ratios):
            raise InvalidInputError("chord_ratios", self.chord_ratios, "need one or more finite ratios > 0")


@dataclass(frozen=True)
class SolverSettings:
    """What goes to the solver, and which backend a method uses.

    Attributes
    ----------
    solver_options : mapping
        Passed to the solver: Clarabel's settings by name (``clarabel.DefaultSettings``) for the Clarabel
        paths, or keyword arguments of the CVXPY solver for the others.
    socp_backend : {"direct", "cvxpy"}
        ``socp``/``smooth-socp``: assemble the SOCP for Clarabel directly, or through a CVXPY model.
    socp_split : bool
        ``socp``: solve long grids in spans joined at certified cuts (direct backend only).
    socp_split_stages : int
        The spans' least number of stages (N // socp_split_stages spans, when that is ≥ 2).
    direct : bool
        ``toppra-lp`` with Clarabel: assemble the stage LPs' data for Clarabel directly and update it stage by
        stage; False: a parametrised CVXPY model of each LP, re-solved with new parameter values.
    """

    solver_options: Mapping[str, Any] = field(default_factory=dict)
    socp_backend: Literal["direct", "cvxpy"] = "direct"
    socp_split: bool = True
    socp_split_stages: int = 1000
    direct: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.solver_options, Mapping):
            raise InvalidInputError("solver_options", self.solver_options, "must be a mapping of name → value")
        object.__setattr__(self, "solver_options", types.MappingProxyType(dict(self.solver_options)))
        if self.socp_split_stages < 2:
            raise InvalidInputError("socp_split_stages", self.socp_split_stages, "must be ≥ 2")


def check_solver_options(settings: SolverSettings, solver: str) -> None:
    """Refuse a Clarabel setting that Clarabel does not have (the other solvers check their own)."""
    if solver.upper() not in ("CLARABEL", "EXACT") or not settings.solver_options:
        return
    if solver.upper() == "EXACT":
        raise InvalidInputError(
            "solver_options", dict(settings.solver_options), "the exact stage backend takes no solver options"
        )
    import clarabel

    known = {n for n in dir(clarabel.DefaultSettings()) if not n.startswith("_")}
    for name, value in settings.solver_options.items():
        if name not in known:
            raise InvalidInputError(
                f"solver_options[{name!r}]", value, f"not a Clarabel setting; valid: {', '.join(sorted(known))}"
            )


def _matches(value: object, hint: object) -> tuple[bool, object]:
    """(ok, converted value) for ``value`` against the type ``hint``."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        for arm in typing.get_args(hint):
            ok, out = _matches(value, arm)
            if ok:
                return True, out
        return False, value
    if origin is Literal:
        return (value in typing.get_args(hint), value)
    if hint is bool:
        return (isinstance(value, bool), value)
    if hint is int:
        if isinstance(value, bool):
            return False, value
        if isinstance(value, int):
            return True, value
        if isinstance(value, float) and value.is_integer():
            return True, int(value)
        return False, value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False, value
        return True, float(value)
    if origin is tuple:
        args = typing.get_args(hint)
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            return False, value
        items = []
        for item in value:
            ok, out = _matches(item, args[0])
            if not ok:
                return False, value
            items.append(out)
        return True, tuple(items)
    if origin is Mapping or hint is Mapping:
        return (isinstance(value, Mapping), value)
    return (isinstance(value, hint) if isinstance(hint, type) else True), value


def _describe(hint: object) -> str:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in typing.get_args(hint))
    if origin is Literal:
        return " or ".join(repr(a) for a in typing.get_args(hint))
    if origin is tuple:
        return f"a sequence of {_describe(typing.get_args(hint)[0])}"
    return getattr(hint, "__name__", str(hint))


def parse(kind: type[OptionsT], given: object, what: str) -> OptionsT:
    """An instance of the dataclass ``kind`` from ``given`` (an instance, a mapping, or None for the defaults).

    Parameters
    ----------
    kind : type
        A frozen dataclass (:class:`SocpOptions`, :class:`SolverSettings`, …).
    given : kind, mapping or None
    what : str
        The owner, for the messages (e.g. ``"option of socp"``).

    Raises
    ------
    InvalidInputError
        An unknown name (the message lists the valid ones) or a value of the wrong type (the message says which
        type), or a value the dataclass itself refuses.
    """
    if isinstance(given, kind):
        return given
    if given is None:
        given = {}
    if dataclasses.is_dataclass(given):
        raise InvalidInputError(what, type(given).__name__, f"expected {kind.__name__} or a mapping")
    if not isinstance(given, Mapping):
        raise InvalidInputError(what, given, f"expected {kind.__name__} or a mapping of name → value")
    hints = typing.get_type_hints(kind)
    names = [f.name for f in dataclasses.fields(kind)]
    values: dict[str, object] = {}
    for name, value in given.items():
        if name not in names:
            valid = ", ".join(names) if names else "none"
            raise InvalidInputError(str(name), value, f"unknown {what}; valid: {valid}")
        ok, converted = _matches(value, hints[name])
        if not ok:
            raise InvalidInputError(str(name), value, f"{what} must be {_describe(hints[name])}")
        values[name] = converted
    return kind(**values)
