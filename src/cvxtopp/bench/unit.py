"""One benchmark unit (a scenario at one grid size N): its tasks run in order, each becoming one row.

:func:`run_unit` solves, smooths or runs a peer for every task of :func:`~cvxtopp.bench.plan.plan_unit`, fills
the row with :mod:`cvxtopp.metrics` (a failure becomes a row with its ``status`` and ``error``, never an abort),
and saves the profiles the figures need. :func:`warm_up` runs the same tasks once on a tiny problem so that the
rows' runtimes exclude first-call costs.
"""

from __future__ import annotations

import logging
import math
import time
import traceback
import warnings
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from .. import metrics
from ..errors import CvxtoppError, InfeasibleError, InvalidInputError, SolverError
from ..feasibility import CONTINUOUS_LIMIT
from ..objectives import thermal_energy
from ..problem import Problem
from ..result import Result
from .capture import capture
from .environment import package_version
from .peers import peer_result
from .plan import Capabilities, Task, _spec, plan_unit, task_options
from .results import COLUMNS, FLOAT_COLUMNS, one_line, profile_file, save_profiles
from .scenario import Scenario
from .suites import build_path, build_robot

log = logging.getLogger(__name__)

__all__ = ["failed_rows", "run_task", "run_unit", "warm_up"]


def _status_of(exc: BaseException) -> str:
    if isinstance(exc, InfeasibleError):
        return "infeasible"
    if isinstance(exc, SolverError):
        return "solver_error"
    if isinstance(exc, InvalidInputError):
        return "invalid_input"
    if isinstance(exc, CvxtoppError):
        return "cvxtopp_error"
    return "error"


def _base_row(scenario: Scenario, problem_or_none: Problem | None, N: int, task: Task) -> dict[str, object]:
    row: dict[str, object] = dict.fromkeys(COLUMNS, "")
    for col in FLOAT_COLUMNS:
        row[col] = math.nan
    row.update(
        scenario=scenario.name,
        robot=scenario.robot,
        path=scenario.path,
        dof=problem_or_none.robot.dof if problem_or_none is not None else -1,
        N=N,
        scheme=scenario.scheme,
        limits=scenario.limits_text(problem_or_none.robot if problem_or_none is not None else None),
        method=task.method,
        smoother=task.smoother,
        solver=task.solver,
        objective=task.objective,
        external=task.kind == "peer",
        iterations=0,
        friction_iterations=0,
        exchange_rounds=0,
        cvxtopp_version=package_version("cvxtopp"),
    )
    return row


def _fill(row: dict[str, object], result: Result, dt: float, socp_T: float) -> None:
    m = metrics.evaluate(result, dt=dt)
    timings = result.timings
    row.update(
        solver=result.solver,
        status=result.status,
        solver_status=one_line(result.solver_status),
        duration=m.duration,
        gap=metrics.gap(m.duration, socp_T) if np.isfinite(socp_T) else math.nan,
        torque_jump=m.torque_jump,
        torque_rate=m.torque_rate,
        grid_violation=m.grid_violation,
        continuous_violation=m.continuous_violation,
        coefficients_time_s=timings.coefficients_s,
        build_time_s=timings.build_s,
        solve_time_s=timings.solve_s,
        smoothing_time_s=timings.smoothing_s,
        check_time_s=timings.check_s,
        total_time_s=timings.total_s,
        iterations=int(result.iterations),
        friction_iterations=int(result.friction_iterations),
        exchange_rounds=int(result.exchange_rounds),
        feasibility="certified" if m.continuous_violation <= CONTINUOUS_LIMIT else "grid-only",
        objective_value=result.objective.value,
        thermal_energy=thermal_energy(result.problem, result.profile),
        notes=one_line(" | ".join(result.notes)),
    )
    if "max_jump" in result.settings:
        row["max_jump"] = float(result.settings["max_jump"])  # type: ignore[arg-type]  # smooth-socp's float option


def run_unit(
    scenario: Scenario,
    N: int,
    caps: Capabilities,
    dt: float = 1e-3,
    out: Path | None = None,
    on_row: Callable[[dict[str, object]], None] | None = None,
    repeat: int = 1,
) -> list[dict[str, object]]:
    """Run every task of one unit; each finished row is passed to ``on_row`` and returned.

    Each task runs ``repeat`` times and its row keeps the run with the smallest ``total_time_s`` (best of k:
    the runtime without the machine's noise; the results of the repeats are the same).

    When ``N`` is in ``scenario.sets_at`` and ``out`` is given, the profiles (and toppra-lp's controllable and
    reachable sets, from an extra run not counted in any row) are saved to ``out/profiles/<scenario>__N<N>.npz``
    for the figures.
    """
    from ..api import solve

    rows: list[dict[str, object]] = []
    results: dict[str, Result] = {}
    keep = out is not None and N in scenario.sets_at
    arrays: dict[str, np.ndarray] = {}
    tasks = plan_unit(scenario, N, caps)

    def emit(row: dict[str, object]) -> None:
        rows.append(row)
        if on_row is not None:
            on_row(row)

    try:
        robot = build_robot(scenario)
        path = build_path(scenario, robot)
        problem = Problem(robot, path, N, scheme=scenario.scheme)
    except Exception as exc:  # the failure becomes rows
        for row in failed_rows(scenario, N, caps, f"{type(exc).__name__}: {exc}", _status_of(exc)):
            emit(row)
        return rows

    socp_T = math.nan
    for task in tasks:
        row = _base_row(scenario, problem, N, task)
        t0 = time.perf_counter()
        try:
            result, row["notes"] = run_task(task, problem, results, repeat)
            before = row["notes"]
            _fill(row, result, dt, socp_T)
            if before:
                row["notes"] = f"{before} | {row['notes']}" if row["notes"] else before
            results[task.key] = result
            if task.key == "socp|none|CLARABEL":
                socp_T = result.duration
                row["gap"] = 0.0
            if keep:
                row["profile_key"] = f"{profile_file(scenario, N)}#{task.key}"
                arrays[f"{task.key}::b"] = result.profile.b
                arrays[f"{task.key}::a"] = result.profile.a
                arrays[f"{task.key}::s"] = result.profile.s
        except Exception as exc:  # a failure is a row, never an abort
            row.update(status=_status_of(exc), error=one_line(f"{type(exc).__name__}: {exc}"))
            log.debug("run failed: %s %s\n%s", scenario.name, task.key, traceback.format_exc())
        row["wall_time_s"] = time.perf_counter() - t0
        emit(row)

    with_sets = [m for m in scenario.methods if "reachable" in _spec(m).capabilities.sets]
    if keep and with_sets:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sets = solve(problem, with_sets[0], reachable=True)  # the reachable sets are computed on request
            arrays["sets::K"] = sets.controllable
            arrays["sets::L"] = sets.reachable
            arrays["sets::b"] = sets.profile.b
            arrays["sets::s"] = sets.profile.s
        except Exception as exc:  # figures only
            log.warning("%s N=%d: could not compute the reachable sets for the figure: %s", scenario.name, N, exc)
    if keep and arrays:
        assert out is not None  # keep implies it
        arrays["s"] = problem.s
        save_profiles(out, profile_file(scenario, N), arrays)
    return rows


def failed_rows(
    scenario: Scenario, N: int, caps: Capabilities, error: str, status: str = "error"
) -> list[dict[str, object]]:
    """One row per planned task of the unit, each with ``status`` and ``error``: a unit that could not run."""
    rows = []
    for task in plan_unit(scenario, N, caps):
        row = _base_row(scenario, None, N, task)
        row.update(status=status, error=one_line(error))
        rows.append(row)
    return rows


def run_task(task: Task, problem: Problem, results: dict[str, Result], repeat: int = 1) -> tuple[Result, str]:
    """Run one task (solve, smooth the earlier row ``task.base`` of ``results``, or a peer) ``repeat`` times;
    the fastest result (:func:`_best_of`) and the row's note (where smooth-socp's δ came from)."""
    from ..api import solve

    note = ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if task.kind == "solve":
            options, note = task_options(task.method, results, task.objective)
            run = partial(solve, problem, task.method, solver=task.solver, options=options)
        elif task.kind == "smooth":
            from ..smoothing import smooth

            base = results.get(task.base)
            if base is None:
                raise InvalidInputError("base", task.base, "the base run failed; nothing to smooth")
            run = partial(smooth, base, method=task.smoother)
        else:
            run = partial(peer_result, problem, task.method)
        return _best_of(repeat, run), note


def _best_of(repeat: int, run: Callable[[], Result]) -> Result:
    """``run()`` ``repeat`` times; the result whose ``timings.total_s`` is the smallest."""
    best = run()
    for _ in range(repeat - 1):
        again = run()
        if again.timings.total_s < best.timings.total_s:
            best = again
    return best


def warm_up(caps: Capabilities) -> float:
    """Run every planned kind of task once on a tiny problem (circle, N = 20) and discard the results.

    The first call of a solver in a process pays for imports, compilation and caches; without this the first
    unit's runtimes would carry that cost and bend the runtime-vs-N slopes. Its warnings are not the user's: they
    are captured and dropped (:func:`~cvxtopp.bench.capture.capture`). Returns the time spent [s].
    """
    with capture():
        return _warm_up(caps)


def _warm_up(caps: Capabilities) -> float:
    t0 = time.perf_counter()
    scn = Scenario("warm-up", "two-link", "circle", grids=(20,), solvers=("all",))
    try:
        robot = build_robot(scn)
        problem = Problem(robot, build_path(scn, robot), 20)
    except Exception:  # warm-up only
        return time.perf_counter() - t0
    results: dict[str, Result] = {}
    for task in plan_unit(scn, 20, caps):
        try:
            results[task.key], _ = run_task(task, problem, results)
        except Exception:  # warm-up only
            continue
    return time.perf_counter() - t0
