"""The description of a benchmark run: :class:`Scenario` (robot × path × grid sizes × limits × friction × the
methods to run) and :class:`Suite` (a named list of scenarios), validated on construction.

The built-in suites, suite files and the construction of robots and paths from a scenario are in
:mod:`cvxtopp.bench.suites`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidInputError
from ..objectives import parse_objective
from ..robot import Robot

__all__ = ["ALL_METHODS", "ALL_SMOOTHERS", "BASE_METHODS", "Scenario", "Suite"]

BASE_METHODS = ("socp", "toppra-lp")
ALL_METHODS = ("socp", "toppra-lp", "smooth-socp")
ALL_SMOOTHERS = ("none", "bezier", "improved-bezier")


def _numbers(scenario: str, name: str, value: object, kind: type[int] | type[float]) -> tuple:
    """``value`` as a tuple of ``kind`` (int: whole numbers only), or an error naming ``scenario.<name>``."""
    what = "integers" if kind is int else "numbers"
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)):
        raise InvalidInputError(f"scenario.{name}", value, f"{scenario}: must be a list of {what}")
    out = []
    for v in value:
        ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
        if ok and kind is int:
            ok = bool(np.isfinite(v)) and float(v) == int(v)
        if not ok:
            raise InvalidInputError(f"scenario.{name}", value, f"{scenario}: must be a list of {what}, not {v!r}")
        out.append(kind(v))
    return tuple(out)


@dataclass(frozen=True)
class Scenario:
    """One benchmark scenario.

    Attributes
    ----------
    name : str
        Unique label used in tables and file names.
    robot : str
        ``two-link`` (seed eq. 24), ``arm6`` (shipped URDF), ``urdf:PATH`` or ``erd:NAME`` (example-robot-data:
        ``ur5``, ``panda``, ``xarm7``, ``kinova``; URDF effort and velocity limits, URDF friction ignored).
    path : str
        ``circle`` (the seed's circle, two-link only), ``random:SEED`` (seeded random waypoints, joint
        amplitude ±1 rad, kept inside the model's position limits) or ``waypoints:CSV``.
    grids : tuple of int
        Grid sizes N (uniform intervals).
    scheme : str
        ``interpolation`` (the default: rows at both ends of each interval, certified between grid points by
        :func:`cvxtopp.solve`), ``collocation`` (the seed's and toppra's default) or ``midpoint``; the last two
        are grid-feasible only.
    coulomb, viscous : tuple of float
        Friction per joint, f_c [N·m] and K_v [N·m·s/rad]; empty = none.
    velocity_limits : str or tuple of float
        ``"robot"`` keeps the model's own limits, ``"none"`` removes them, or values [rad/s].
    acceleration_limits : tuple of float
        Joint acceleration limits [rad/s²]; empty = none.
    torque_scale : float
        Multiplies the torque limits.
    methods : tuple of str
        Formulations: any of ``socp``, ``toppra-lp``, ``smooth-socp`` (δ = the torque_jump that improved-bezier
        reached on the toppra-lp base, so the two compare at equal jump).
    smoothers : tuple of str
        ``none``, ``bezier``, ``improved-bezier``; applied to the base methods socp and toppra-lp.
    solvers : tuple of str
        CVXPY conic solvers for the SOCP; ``"all"`` = every installed one (:func:`conic_solvers`).
    solver_grids : tuple of int
        Grid sizes at which the solvers other than Clarabel run (empty = every grid).
    exact_stage_solver : bool
        Also run toppra-lp with ``solver="exact"`` when that stage solver is registered.
    cvxpy_stages : bool
        Run toppra-lp with its CVXPY stage LPs (Clarabel); False leaves only the exact stage solver (when it is
        registered and ``exact_stage_solver``), for studies that take the CVXPY stages on a subset of paths.
    peers : bool
        Run the external peers (toppra seidel, copp-py) when installed and when the scenario has no friction.
    sets_at : tuple of int
        Grid sizes at which toppra-lp also computes the reachable sets and the run's profiles are saved for
        the figures.
    objective : str or tuple of str
        Objectives beyond time (:func:`cvxtopp.objectives.parse_objective`, e.g. ``"time+0.1*thermal"``): socp and
        smooth-socp run once more with each, beside their time-optimal rows (which stay the ``gap`` reference);
        stored as a tuple of labels. Empty (the default): time only.
    description : str
        One line for the report.
    """

    name: str
    robot: str
    path: str
    grids: tuple[int, ...] = (250,)
    scheme: str = "interpolation"
    coulomb: tuple[float, ...] = ()
    viscous: tuple[float, ...] = ()
    velocity_limits: str | tuple[float, ...] = "robot"
    acceleration_limits: tuple[float, ...] = ()
    torque_scale: float = 1.0
    methods: tuple[str, ...] = ALL_METHODS
    smoothers: tuple[str, ...] = ALL_SMOOTHERS
    solvers: tuple[str, ...] = ("all",)
    solver_grids: tuple[int, ...] = ()
    exact_stage_solver: bool = True
    cvxpy_stages: bool = True
    peers: bool = True
    sets_at: tuple[int, ...] = ()
    objective: str | tuple[str, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise InvalidInputError("scenario.name", self.name, "must be a non-empty name without '/'")
        for name in ("robot", "path", "scheme", "description"):
            if not isinstance(getattr(self, name), str):
                raise InvalidInputError(f"scenario.{name}", getattr(self, name), f"{self.name}: must be a string")
        grids = _numbers(self.name, "grids", self.grids, int)
        if not grids or min(grids) < 2:
            raise InvalidInputError("scenario.grids", self.grids, f"{self.name}: need grid sizes N >= 2")
        object.__setattr__(self, "grids", grids)
        for name in ("coulomb", "viscous", "acceleration_limits"):
            object.__setattr__(self, name, _numbers(self.name, name, getattr(self, name), float))
        for name in ("methods", "smoothers", "solvers"):
            value = getattr(self, name)
            if isinstance(value, str) or not isinstance(value, (tuple, list)):
                raise InvalidInputError(f"scenario.{name}", value, f"{self.name}: must be a list of names")
            object.__setattr__(self, name, tuple(str(v) for v in value))
        object.__setattr__(self, "solver_grids", _numbers(self.name, "solver_grids", self.solver_grids, int))
        object.__setattr__(self, "sets_at", _numbers(self.name, "sets_at", self.sets_at, int))
        wanted = (self.objective,) if isinstance(self.objective, str) else self.objective
        if not isinstance(wanted, (tuple, list)) or not all(isinstance(o, str) for o in wanted):
            raise InvalidInputError(
                "scenario.objective", self.objective, f"{self.name}: must be a string or a list of strings"
            )
        labels = tuple(parse_objective(o, "scenario.objective").label for o in wanted)
        object.__setattr__(self, "objective", tuple(label for label in labels if label != "time"))
        vel = self.velocity_limits
        if not isinstance(vel, str):
            object.__setattr__(self, "velocity_limits", _numbers(self.name, "velocity_limits", vel, float))
        elif vel not in ("robot", "none"):
            raise InvalidInputError("scenario.velocity_limits", vel, "use 'robot', 'none' or a list of numbers")
        if isinstance(self.torque_scale, bool) or not isinstance(self.torque_scale, (int, float)):
            raise InvalidInputError("scenario.torque_scale", self.torque_scale, f"{self.name}: must be a number")
        bad = [m for m in self.methods if m not in ALL_METHODS]
        if bad:
            raise InvalidInputError("scenario.methods", bad, f"valid: {', '.join(ALL_METHODS)}")
        bad = [m for m in self.smoothers if m not in ALL_SMOOTHERS]
        if bad:
            raise InvalidInputError("scenario.smoothers", bad, f"valid: {', '.join(ALL_SMOOTHERS)}")
        if not (np.isfinite(self.torque_scale) and self.torque_scale > 0):
            raise InvalidInputError("scenario.torque_scale", self.torque_scale, "must be finite and > 0")

    @property
    def has_friction(self) -> bool:
        """True when any friction coefficient is non-zero."""
        return any(v != 0 for v in self.coulomb + self.viscous)

    def limits_text(self, robot: Robot | None = None) -> str:
        """A short human description of the limits and friction (for the report).

        With the built ``robot``, "velocity" appears only when some joint velocity limit is finite.
        """
        parts = ["torque" if self.torque_scale == 1.0 else f"torque×{self.torque_scale:g}"]
        if robot is not None:
            vel = robot.velocity_limits[np.isfinite(robot.velocity_limits)]
            if vel.size:
                parts.append(f"velocity ≤ {vel.min():g}…{vel.max():g} rad/s")
        elif self.velocity_limits == "robot":
            parts.append("velocity (model)")
        elif self.velocity_limits != "none":
            parts.append("velocity")
        if self.acceleration_limits:
            parts.append("acceleration")
        if any(self.coulomb):
            parts.append("Coulomb f_c=(" + ", ".join(f"{v:g}" for v in self.coulomb) + ") N·m")
        if any(self.viscous):
            parts.append("viscous K_v=(" + ", ".join(f"{v:g}" for v in self.viscous) + ") N·m·s/rad")
        return ", ".join(parts)


@dataclass(frozen=True)
class Suite:
    """A named list of scenarios. ``kind`` is ``bench`` (the report shows every row) or ``study`` (many paths: the
    report shows distributions, :mod:`cvxtopp.bench.study_report`)."""

    name: str
    scenarios: tuple[Scenario, ...]
    description: str = ""
    dt: float = 1e-3
    source: str = field(default="builtin", compare=False)
    kind: str = "bench"

    def __post_init__(self) -> None:
        names = [s.name for s in self.scenarios]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InvalidInputError("suite.scenario", dup, "scenario names must be unique")
        if not self.scenarios:
            raise InvalidInputError("suite", self.name, "has no scenarios")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise InvalidInputError("suite.dt", self.dt, "must be finite and > 0")
        if self.kind not in ("bench", "study"):
            raise InvalidInputError("suite.kind", self.kind, "must be 'bench' or 'study'")
