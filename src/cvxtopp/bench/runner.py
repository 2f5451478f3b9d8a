"""The benchmark runner: every scenario × grid × method × smoother × solver → one row of a pandas DataFrame.

:func:`run_suite` runs a suite (``cvxtopp bench`` calls it through :func:`cvxtopp.bench.run.run_bench`, which
then writes ``run_info.json`` and the report). It

* skips, with a one-line notice each, the scenarios whose extra is missing (example-robot-data) and the peers
  that are not importable (toppra, copp-py);
* runs the *units* (one scenario at one grid size) serially or in ``jobs`` processes, with a tqdm progress
  bar on stderr;
* appends every row to ``OUT/results.csv.partial`` as soon as it exists
  (:class:`~cvxtopp.bench.results.RowWriter`: one ``write`` per line, flushed), so a killed run keeps its
  finished rows and :func:`~cvxtopp.bench.results.load_rows` reloads them; its profiles go to
  ``OUT/run.partial/profiles``. Only a finished run moves them to ``OUT/profiles`` and replaces
  ``OUT/results.csv`` (atomically), so an interrupted re-run never touches the previous run's files;
* with ``jobs`` > 1, ends its worker processes whenever it ends: an exception (KeyboardInterrupt, or the CLI's
  SIGTERM) terminates them, and on Linux each worker asks the kernel to kill it when the parent dies
  (``PR_SET_PDEATHSIG``), so even a SIGKILL of the parent leaves none behind;
* turns any failure into a row with its ``status`` and ``error`` — it never aborts the suite.

Inside a unit, the runs are ordered so that each row can refer to the earlier ones: the SOCP with Clarabel first
(every ``gap`` is T/T_socp − 1 against it), then the other conic solvers, toppra-lp, the smoothers on both base
methods, ``smooth-socp`` with δ = the ``torque_jump`` that improved-bezier reached on the toppra-lp base (so both
compare at equal jump), and the peers (:mod:`cvxtopp.bench.peers`), whose profiles are evaluated with our
metrics. Peers are not run on scenarios with friction or acceleration limits (their torque models differ); the
report says so.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import sys
import time
import traceback
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from .. import metrics
from ..errors import CvxtoppError, InfeasibleError, InvalidInputError, SolverError
from ..feasibility import CONTINUOUS_LIMIT
from ..problem import Problem
from ..result import Result
from .peers import PEERS, peer_result
from .results import (
    COLUMNS,
    FLOAT_COLUMNS,
    PARTIAL_CSV,
    PARTIAL_DIR,
    PROFILE_DIR,
    RESULTS_CSV,
    RowWriter,
    load_rows,
    one_line,
    profile_file,
    save_profiles,
)
from .scenario import Scenario, Suite
from .suites import _erd_root, build_path, build_robot, missing_requirement

if TYPE_CHECKING:
    from ..formulations import MethodSpec

log = logging.getLogger(__name__)

__all__ = [
    "Capabilities",
    "Task",
    "capabilities",
    "plan_unit",
    "run_suite",
    "run_unit",
    "warm_up",
    # the results schema and the peers, which the runner uses, for its callers
    "COLUMNS",
    "PEERS",
    "RESULTS_CSV",
    "load_rows",
    "peer_result",
]


# ----------------------------------------------------------------------------- capabilities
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


# ----------------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class Task:
    """One planned run inside a unit.

    ``kind`` is ``solve`` (a formulation), ``smooth`` (a smoother applied to the row ``base``) or ``peer``.
    """

    kind: str
    method: str
    smoother: str = "none"
    solver: str = ""
    base: str = ""

    @property
    def key(self) -> str:
        """Identifier of the row inside its unit: ``method|smoother|solver``."""
        return f"{self.method}|{self.smoother}|{self.solver or 'default'}"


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
        tasks.append(Task("solve", "toppra-lp", solver="CLARABEL"))
        if caps.exact_stage and scenario.exact_stage_solver:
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
    if scenario.peers and not scenario.has_friction and not scenario.acceleration_limits:
        tasks += [Task("peer", name, solver="external") for name in caps.peers]
    return tasks


# ----------------------------------------------------------------------------- one unit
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
        external=task.kind == "peer",
        iterations=0,
        friction_iterations=0,
        exchange_rounds=0,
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
) -> list[dict[str, object]]:
    """Run every task of one unit; each finished row is passed to ``on_row`` and returned.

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
        for task in tasks:
            row = _base_row(scenario, None, N, task)
            row.update(status=_status_of(exc), error=one_line(f"{type(exc).__name__}: {exc}"))
            emit(row)
        return rows

    socp_T = math.nan
    for task in tasks:
        row = _base_row(scenario, problem, N, task)
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if task.kind == "solve":
                    options, note = task_options(task.method, results)
                    row["notes"] = note
                    result = solve(problem, task.method, solver=task.solver, options=options)
                elif task.kind == "smooth":
                    from ..smoothing import smooth

                    base = results.get(task.base)
                    if base is None:
                        raise InvalidInputError("base", task.base, "the base run failed; nothing to smooth")
                    result = smooth(base, method=task.smoother)
                else:
                    result = peer_result(problem, task.method)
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


def _spec(method: str) -> MethodSpec:
    from ..formulations import get_method

    return get_method(method)


def task_options(method: str, results: dict[str, Result]) -> tuple[object, str]:
    """The options the bench solves ``method`` with, and a note: the optional sets off (rows time the
    time-optimal profile only), and the required options the bench can supply (``max_jump``: the torque_jump
    that improved-bezier reached in this unit, :func:`_smooth_socp_delta`)."""
    spec = _spec(method)
    given: dict[str, object] = {}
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


def warm_up(caps: Capabilities) -> float:
    """Run every planned kind of task once on a tiny problem (circle, N = 20) and discard the results.

    The first call of a solver in a process pays for imports, compilation and caches; without this the first
    unit's runtimes would carry that cost and bend the runtime-vs-N slopes. Returns the time spent [s].
    """
    from ..api import solve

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
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if task.kind == "solve":
                    options, _ = task_options(task.method, results)
                    results[task.key] = solve(problem, task.method, solver=task.solver, options=options)
                elif task.kind == "smooth" and task.base in results:
                    from ..smoothing import smooth

                    smooth(results[task.base], method=task.smoother)
                elif task.kind == "peer":
                    peer_result(problem, task.method)
        except Exception:  # warm-up only
            continue
    return time.perf_counter() - t0


def _die_with_parent(parent_pid: int) -> None:  # pragma: no cover - runs in a child process
    """Ask the kernel to SIGKILL this process when its parent dies (Linux ``PR_SET_PDEATHSIG``; elsewhere
    nothing), and exit at once if the parent is already gone."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # no libc / no prctl: the parent's shutdown still ends the workers
        return
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)


def _worker_init(caps: Capabilities, warm: bool, parent_pid: int = 0) -> None:  # pragma: no cover - child
    if parent_pid:
        _die_with_parent(parent_pid)
    logging.getLogger("cvxtopp.formulations").setLevel(logging.ERROR)
    if warm:
        warm_up(caps)


def _unit_worker(
    scenario: Scenario, N: int, caps: Capabilities, dt: float, out: str
) -> list[dict[str, object]]:  # pragma: no cover - runs in a child process
    return run_unit(scenario, N, caps, dt=dt, out=Path(out))


# ----------------------------------------------------------------------------- suites
def _environment_notices(suite: Suite, caps: Capabilities, peers: bool) -> tuple[list[Scenario], list[str]]:
    notices: list[str] = []
    runnable: list[Scenario] = []
    for scn in suite.scenarios:
        reason = missing_requirement(scn, caps.erd_root)
        if reason:
            notices.append(f"skipped scenario {scn.name}: {reason}")
        else:
            runnable.append(scn)
    if peers:
        for name, (module, _) in PEERS.items():
            if name not in caps.peers:
                notices.append(f"skipped peer {name}: {module} is not installed (pip install 'cvxtopp[peers]')")
    else:
        notices.append("peers not run (--no-peers)")
    if not caps.smoothing:
        notices.append("skipped smoothers bezier/improved-bezier: cvxtopp.smoothing is not available")
    if not caps.smooth_socp:
        notices.append("skipped smooth-socp: the formulation is not registered")
    if not caps.exact_stage:
        notices.append("toppra-lp solver 'exact' is not registered: only the CVXPY stage solver runs")
    return runnable, notices


def run_suite(
    suite: Suite,
    out: Path,
    *,
    peers: bool = True,
    jobs: int = 1,
    progress: bool = True,
    warm: bool = True,
    caps: Capabilities | None = None,
) -> tuple[pd.DataFrame, list[str]]:
    """Run ``suite``, appending rows to ``out/results.csv.partial``, which replaces ``out/results.csv`` (atomically)
    once the suite has finished; returns (rows, notices). An interrupted run leaves ``results.csv`` untouched.

    ``warm`` runs :func:`warm_up` first (in every worker process with ``jobs`` > 1) so that runtimes exclude
    first-call costs. ``caps`` are the optional pieces to plan for (default: :func:`capabilities` detects
    them, with ``peers``); a scenario or peer they lack is skipped with a one-line notice.
    """
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    caps = capabilities(peers) if caps is None else caps
    scenarios, notices = _environment_notices(suite, caps, peers)
    for line in notices:
        log.warning(line)
    units = [(scn, N) for scn in scenarios for N in scn.grids]
    total = sum(len(plan_unit(scn, N, caps)) for scn, N in units)
    writer = RowWriter(out / PARTIAL_CSV)
    staging = out / PARTIAL_DIR  # the run's profiles, moved to out/profiles when it has finished
    shutil.rmtree(staging, ignore_errors=True)  # what an interrupted earlier run left
    rows: list[dict[str, object]] = []
    form_log = logging.getLogger("cvxtopp.formulations")
    old_level = form_log.level
    form_log.setLevel(logging.ERROR)  # inaccurate statuses are in the rows; keep the bar readable
    bar = tqdm(total=total, desc=f"cvxtopp bench {suite.name}", unit="run", file=sys.stderr, disable=not progress)

    def on_row(row: dict[str, object]) -> None:
        writer.write(row)
        rows.append(row)
        bar.set_postfix_str(f"{row['scenario']} N={row['N']} {row['method']}", refresh=False)
        bar.update(1)

    try:
        with logging_redirect_tqdm():
            if jobs <= 1:
                if warm:
                    warm_up(caps)
                for scn, N in units:
                    run_unit(scn, N, caps, dt=suite.dt, out=staging, on_row=on_row)
            else:
                import multiprocessing

                # spawn, not fork: the parent runs tqdm's monitor thread, and forking a threaded process is unsafe
                ctx = multiprocessing.get_context("spawn")
                pool = ProcessPoolExecutor(
                    max_workers=jobs, mp_context=ctx, initializer=_worker_init, initargs=(caps, warm, os.getpid())
                )
                try:
                    futures = [pool.submit(_unit_worker, scn, N, caps, suite.dt, str(staging)) for scn, N in units]
                    for fut in as_completed(futures):
                        for row in fut.result():
                            on_row(row)
                except BaseException:  # KeyboardInterrupt, SIGTERM (the CLI raises), a failed worker: end them all
                    _terminate_pool(pool)
                    raise
                pool.shutdown(wait=True)
    finally:
        bar.close()
        writer.close()
        form_log.setLevel(old_level)
    _publish(out, staging)
    frame = load_rows(out / RESULTS_CSV)
    return frame, notices


def _terminate_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the worker processes now (not after their current unit)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        try:
            proc.terminate()
        except (OSError, ValueError, AttributeError):  # already gone / closed
            pass
    deadline = time.monotonic() + 5.0
    for proc in processes:
        try:
            proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=1.0)
        except (OSError, ValueError, AttributeError):
            pass


def _publish(out: Path, staging: Path) -> None:
    """A finished run: move its profiles from ``staging/profiles`` to ``out/profiles`` (each file by a rename),
    then replace ``out/results.csv`` by ``out/results.csv.partial`` atomically (through a symbolic link), and
    remove both partial items."""
    from ..trajectory import atomic_write

    staged = staging / PROFILE_DIR
    if staged.is_dir():
        (out / PROFILE_DIR).mkdir(parents=True, exist_ok=True)
        for item in sorted(staged.iterdir()):
            os.replace(item, out / PROFILE_DIR / item.name)
    partial = out / PARTIAL_CSV
    atomic_write(out / RESULTS_CSV, lambda tmp: shutil.copyfile(partial, tmp), suffix=".csv")
    partial.unlink(missing_ok=True)
    shutil.rmtree(staging, ignore_errors=True)
