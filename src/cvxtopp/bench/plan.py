"""What a benchmark unit runs: the installed capabilities, the ordered tasks of a unit, and their options.

A *unit* is one scenario at one grid size N. :func:`plan_unit` orders its tasks so that each row can refer to
the earlier ones: the SOCP with Clarabel first (every ``gap`` is T/T_socp − 1 against it), then the other conic
solvers, toppra-lp, the smoothers on both base methods, ``smooth-socp`` with δ = the ``torque_jump`` that
improved-bezier reached on the toppra-lp base (so both compare at equal jump), and the peers
(:mod:`cvxtopp.bench.peers`). Peers are not run on scenarios with friction or acceleration limits (their torque
models differ); the report says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .. import metrics
from ..errors import InvalidInputError
from ..result import Result
from .peers import PEERS
from .scenario import Scenario
from .suites import _erd_root

if TYPE_CHECKING:
    from ..formulations import MethodSpec

__all__ = ["Capabilities", "Task", "capabilities", "plan_unit", "task_options"]


@dataclass(frozen=True)
class Capabilities:
    """What is installed / registered in this process (decides which tasks are planned); ``erd_root`` is the
    ``robots`` folder of example-robot-data (None: not installed)."""

    smoothing: bool
    smooth_socp: bool
    exact_stage: bool
    conic_solvers: tuple[str, ...]
    peers: tuple[str, ...]
    erd_root: Path | None = None


def _importable(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def capabilities(peers: bool = True) -> Capabilities:
    """Detect the optional pieces: smoothers, smooth-socp, the exact stage solver, solvers, peers and
    example-robot-data."""
    from ..formulations import get_method, methods
    from ..formulations.base import conic_solvers

    found = tuple(name for name, (module, _) in PEERS.items() if peers and _importable(module))
    return Capabilities(
        smoothing=True,  # cvxtopp.smoothing is part of the package
        smooth_socp="smooth-socp" in methods(),
        exact_stage="exact" in get_method("toppra-lp").solvers(),
        conic_solvers=tuple(conic_solvers()),
        peers=found,
        erd_root=_erd_root(),
    )


@dataclass(frozen=True)
class Task:
    """One planned run inside a unit.

    ``kind`` is ``solve`` (a formulation), ``smooth`` (a smoother applied to the row ``base``) or ``peer``;
    ``objective`` is what a solve minimises (:mod:`cvxtopp.objectives`).
    """

    kind: str
    method: str
    smoother: str = "none"
    solver: str = ""
    base: str = ""
    objective: str = "time"

    @property
    def key(self) -> str:
        """Identifier of the row inside its unit: ``method|smoother|solver``, and ``|objective`` unless time."""
        key = f"{self.method}|{self.smoother}|{self.solver or 'default'}"
        return key if self.objective == "time" else f"{key}|{self.objective}"


def plan_unit(scenario: Scenario, N: int, caps: Capabilities) -> list[Task]:
    """The ordered tasks of one unit (scenario at grid size N)."""
    tasks: list[Task] = []
    methods = scenario.methods
    if "socp" in methods:
        tasks.append(Task("solve", "socp", solver="CLARABEL"))
        if not scenario.solver_grids or N in scenario.solver_grids:
            wanted = caps.conic_solvers if "all" in scenario.solvers else scenario.solvers
            tasks += [Task("solve", "socp", solver=s.upper()) for s in wanted if s.upper() != "CLARABEL"]
    if "toppra-lp" in methods:
        exact = caps.exact_stage and scenario.exact_stage_solver
        if scenario.cvxpy_stages or not exact:
            tasks.append(Task("solve", "toppra-lp", solver="CLARABEL"))
        if exact:
            tasks.append(Task("solve", "toppra-lp", solver="exact"))
    if caps.smoothing:
        bases = [t for t in tasks if t.kind == "solve" and t.solver in ("CLARABEL",)]
        for smoother in scenario.smoothers:
            if smoother == "none":
                continue
            for base in bases:
                tasks.append(Task("smooth", base.method, smoother=smoother, solver=base.solver, base=base.key))
    if "smooth-socp" in methods and caps.smooth_socp:
        tasks.append(Task("solve", "smooth-socp", solver="CLARABEL"))
    for objective in scenario.objective:  # the objectives beyond time, after every time-optimal row
        on = [m for m in ("socp", "smooth-socp") if m in methods and (m != "smooth-socp" or caps.smooth_socp)]
        tasks += [Task("solve", m, solver="CLARABEL", objective=objective) for m in on]
    if scenario.peers and not scenario.has_friction and not scenario.acceleration_limits:
        tasks += [Task("peer", name, solver="external") for name in caps.peers]
    return tasks


def _spec(method: str) -> MethodSpec:
    from ..formulations import get_method

    return get_method(method)


def task_options(method: str, results: dict[str, Result], objective: str = "time") -> tuple[object, str]:
    """The options the bench solves ``method`` with, and a note: the optional sets off (rows time the
    time-optimal profile only), the required options the bench can supply (``max_jump``: the torque_jump
    that improved-bezier reached in this unit, :func:`_smooth_socp_delta`), and the ``objective`` unless time."""
    spec = _spec(method)
    given: dict[str, object] = {} if objective == "time" else {"objective": objective}
    note = ""
    for name in spec.capabilities.requires:
        if name != "max_jump":
            raise InvalidInputError("method", method, f"the bench cannot supply its required option {name!r}")
        delta, source = _smooth_socp_delta(results)
        given[name] = delta
        note = f"δ from {source}"
    return spec.make_options(given, fastest=True), note


def _smooth_socp_delta(results: dict[str, Result]) -> tuple[float, str]:
    """δ for smooth-socp: the torque_jump improved-bezier reached (toppra-lp base, else socp base)."""
    for key in ("toppra-lp|improved-bezier|CLARABEL", "socp|improved-bezier|CLARABEL"):
        if key in results:
            res = results[key]
            jump = metrics.torque_jump(res.problem, res.profile)
            return max(jump, 1e-6), f"{key.split('|')[0]}+improved-bezier (torque_jump {jump:.4g})"
    return 0.1, "the fallback 0.1 (no improved-bezier row)"
