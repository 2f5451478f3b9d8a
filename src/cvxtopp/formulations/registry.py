"""The method registry: one :class:`MethodSpec` per formulation, with its options type and its capabilities.

In the spirit of qpsolvers' per-solver modules and CVXPY's solver capability attributes: the API, the CLI,
the bench and ``cvxtopp methods`` read a method's :class:`Capabilities` instead of dispatching on its name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

from ..constraints import CONSTRAINT_CAPABILITIES
from ..errors import InvalidInputError
from .options import SolverSettings, check_solver_options, parse

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    from ..problem import Problem
    from ..result import Result

__all__ = ["Capabilities", "MethodSpec", "register", "get_method", "available_methods", "methods"]

#: ``run(problem, solver, options, settings) -> Result``
Runner = Callable[["Problem", "str | None", Any, SolverSettings], "Result"]


@dataclass(frozen=True)
class Capabilities:
    """What a method can do.

    Attributes
    ----------
    schemes : tuple of str
        The Problem schemes it solves (``collocation``, ``interpolation``, ``midpoint``).
    friction : tuple of str
        The friction terms it handles (``coulomb``, ``viscous``).
    limits : tuple of str
        The limits it keeps (``torque``, ``velocity``, ``acceleration``, ``torque_jump``, and the
        ``Problem.constraints`` kinds ``cartesian_speed``, ``user_rows``; see
        :data:`cvxtopp.constraints.CONSTRAINT_CAPABILITIES`).
    objectives : tuple of str
        The objectives it minimises.
    sets : tuple of str
        The feasible sets it returns (``controllable``, ``reachable``); :attr:`optional_sets` may be skipped.
    optional_sets : tuple of str
        The sets computed only on request (an option turns them on; ``options(fastest=True)`` turns them off).
    requires : tuple of str
        Options without a default, which the caller must give.
    global_optimum : bool
        Its result is the global optimum of the discrete problem (an SOCP), not a greedy one.
    checks_itself : bool
        Its time law is not the constant-s̈ one (``jerk-scp``'s continuous s̈): it runs its own dense check, and
        :func:`cvxtopp.solve` returns its result as it is (no path rescaling, no exchange rounds, no re-check of
        the Problem's rows).
    """

    schemes: tuple[str, ...] = ("collocation", "interpolation", "midpoint")
    friction: tuple[str, ...] = ("coulomb", "viscous")
    limits: tuple[str, ...] = ("torque", "velocity", "acceleration", "cartesian_speed", "user_rows")
    objectives: tuple[str, ...] = ("time",)
    sets: tuple[str, ...] = ()
    optional_sets: tuple[str, ...] = ()
    requires: tuple[str, ...] = ()
    global_optimum: bool = False
    checks_itself: bool = False

    def summary(self) -> str:
        """One line for ``cvxtopp methods``."""
        parts = [
            f"schemes {'/'.join(self.schemes)}",
            f"friction {'+'.join(self.friction)}",
            f"limits {'+'.join(self.limits)}",
            f"objective {'+'.join(self.objectives)}",
        ]
        if self.sets:
            optional = f" ({'+'.join(self.optional_sets)} on request)" if self.optional_sets else ""
            parts.append(f"returns {'+'.join(self.sets)} sets{optional}")
        if self.requires:
            parts.append(f"requires {', '.join(self.requires)}")
        if self.checks_itself:
            parts.append("sequential convex programming, its own dense check")
        else:
            parts.append("global optimum" if self.global_optimum else "greedy passes")
        return "; ".join(parts)


@dataclass(frozen=True)
class MethodSpec:
    """A registered method.

    Attributes
    ----------
    name : str
    description : str
        One line.
    run : callable
        ``run(problem, solver, options, settings) -> Result`` with validated ``options`` and ``settings``.
    options : type
        Its frozen options dataclass.
    capabilities : Capabilities
    solvers : callable
        ``solvers() -> tuple of str``: the installed solver names it accepts, its default first.
    """

    name: str
    description: str
    run: Runner
    options: type[DataclassInstance]
    capabilities: Capabilities
    solvers: Callable[[], tuple[str, ...]]

    def option_names(self) -> tuple[str, ...]:
        """The names its options dataclass accepts."""
        return tuple(f.name for f in fields(self.options))

    def make_options(
        self, given: object = None, *, fastest: bool = False, values: Mapping[str, object] | None = None
    ) -> object:
        """The options from an instance, a mapping or None, with ``values`` by name on top; ``fastest`` turns the
        optional sets off where neither ``given`` nor ``values`` sets them."""
        what = f"option of {self.name}"
        given, values = self._check_objective(given, values)
        if not fastest and not values:
            return parse(self.options, given, what)
        if isinstance(given, self.options):
            base = {f.name: getattr(given, f.name) for f in fields(given)}
        elif given is None or isinstance(given, Mapping):
            base = dict(given or {})
        else:
            raise InvalidInputError("options", given, f"expected {self.options.__name__} or a mapping")
        off = {name: False for name in self.capabilities.optional_sets} if fastest else {}
        return parse(self.options, {**off, **base, **(values or {})}, what)

    def check_limits(self, problem: Problem) -> None:
        """Refuse a problem whose :attr:`~cvxtopp.Problem.constraints` this method cannot keep.

        Raises
        ------
        InvalidInputError
            Naming the method, the constraint kinds it lacks and the methods that have them.
        """
        needed = {CONSTRAINT_CAPABILITIES[type(c).__name__] for c in problem.constraints}
        missing = sorted(needed - set(self.capabilities.limits))
        if missing:
            able = [name for name, spec in methods().items() if needed <= set(spec.capabilities.limits)]
            raise InvalidInputError(
                "method",
                self.name,
                f"cannot keep the problem's {', '.join(missing)} constraints; methods that can: "
                f"{', '.join(able) or 'none'}",
            )

    def _check_objective(
        self, given: object, values: Mapping[str, object] | None
    ) -> tuple[object, Mapping[str, object] | None]:
        """(given, values) without an ``objective`` of time for a method that minimises time only (it needs no
        option for that); a non-time objective for such a method is refused, naming the option."""
        if "objective" in self.option_names():
            return given, values
        asked = dict(values or {}).get("objective", given.get("objective") if isinstance(given, Mapping) else None)
        if asked is None:
            return given, values
        from ..objectives import as_objective

        if as_objective(asked).time_only:
            if isinstance(given, Mapping):
                given = {k: v for k, v in given.items() if k != "objective"}
            return given, {k: v for k, v in (values or {}).items() if k != "objective"}
        able = [name for name, spec in methods().items() if len(spec.capabilities.objectives) > 1]
        raise InvalidInputError(
            "objective",
            asked if isinstance(asked, str) else as_objective(asked).label,
            f"{self.name} minimises time only; the methods with other objectives: {', '.join(able)}",
        )

    def make_settings(self, given: SolverSettings | Mapping[str, object] | None, solver: str | None) -> SolverSettings:
        """The solver settings from an instance, a mapping or None, checked against ``solver``."""
        settings = parse(SolverSettings, given, "solver setting")
        check_solver_options(settings, solver or self.solvers()[0])
        return settings


_REGISTRY: dict[str, MethodSpec] = {}


def register(spec: MethodSpec) -> MethodSpec:
    """Add ``spec`` to the registry (a formulation module does this at import)."""
    _REGISTRY[spec.name] = spec
    return spec


def get_method(name: str) -> MethodSpec:
    """The method registered as ``name``; an unknown name lists the valid ones."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise InvalidInputError("method", name, f"unknown method; valid: {', '.join(sorted(_REGISTRY))}") from None


def methods() -> dict[str, MethodSpec]:
    """Every registered method by name, sorted."""
    return dict(sorted(_REGISTRY.items()))


def available_methods() -> dict[str, str]:
    """Registered method names → one-line descriptions."""
    return {name: spec.description for name, spec in methods().items()}
