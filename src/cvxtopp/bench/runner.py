"""The benchmark runner: every scenario × grid × method × smoother × solver → one row of a pandas DataFrame.

``run_bench(args)`` is what ``cvxtopp bench`` calls. It

* loads the suite (``--suite default|quick|FILE``, ``--quick`` = the quick suite);
* skips, with a one-line notice each, the scenarios whose extra is missing (example-robot-data) and the peers
  that are not importable (toppra, copp-py);
* runs the *units* (one scenario at one grid size) serially or in ``--jobs K`` processes, with a tqdm progress
  bar on stderr;
* appends every row to ``OUT/results.csv`` as soon as it exists (one ``write`` per line, flushed), so a killed run
  keeps its finished rows and :func:`load_rows` reloads them;
* turns any failure into a row with its ``status`` and ``error`` — it never aborts the suite;
* writes the report (:func:`cvxtopp.bench.report.rebuild_report`).

Inside a unit, the runs are ordered so that each row can refer to the earlier ones: the SOCP with Clarabel first
(every ``gap`` is T/T_socp − 1 against it), then the other conic solvers, toppra-lp, the smoothers on both base
methods, ``smooth-socp`` with δ = the ``torque_jump`` that improved-bezier reached on the toppra-lp base (so both
compare at equal jump), and the peers.

Peers (``external`` = True) solve the same path, grid and limits with their own code: toppra 0.6 (seidel
stage solver, collocation, Pham & Pham 2018) and copp-py (``topp2_ra`` and ``copp2_socp``; its TOPP2 rows hold
at both ends of each interval, a stricter discretisation than our collocation, so its optimum is slightly longer).
Their profiles are evaluated with our metrics. Peers are not run on scenarios with friction or acceleration
limits (their torque models differ); the report says so.
"""

from __future__ import annotations

import argparse
import csv
import io
import logging
import math
import os
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import metrics
from ..errors import CvxtoppError, InfeasibleError, InvalidInputError, SolverError
from ..feasibility import CONTINUOUS_LIMIT
from ..problem import Problem
from ..result import Profile, Result, Timings
from ..trajectory import atomic_write
from .suites import Scenario, Suite, build_path, build_robot, load_suite, missing_requirement

log = logging.getLogger(__name__)

__all__ = [
    "COLUMNS",
    "Task",
    "plan_unit",
    "run_unit",
    "peer_result",
    "run_label",
    "run_suite",
    "run_bench",
    "load_rows",
    "capabilities",
    "PEERS",
    "RESULTS_CSV",
    "PROFILE_DIR",
    "warm_up",
]

RESULTS_CSV = "results.csv"
PROFILE_DIR = "profiles"

#: the CSV / DataFrame columns, in order.
COLUMNS = (
    "scenario",
    "robot",
    "path",
    "dof",
    "N",
    "scheme",
    "limits",
    "method",
    "smoother",
    "solver",
    "external",
    "status",
    "feasibility",
    "solver_status",
    "error",
    "duration",
    "gap",
    "torque_jump",
    "torque_rate",
    "grid_violation",
    "continuous_violation",
    "coefficients_time_s",
    "build_time_s",
    "solve_time_s",
    "smoothing_time_s",
    "check_time_s",
    "total_time_s",
    "wall_time_s",
    "iterations",
    "friction_iterations",
    "exchange_rounds",
    "max_jump",
    "profile_key",
    "notes",
)

_FLOAT_COLUMNS = (
    "duration",
    "gap",
    "torque_jump",
    "torque_rate",
    "grid_violation",
    "continuous_violation",
    "coefficients_time_s",
    "build_time_s",
    "solve_time_s",
    "smoothing_time_s",
    "check_time_s",
    "total_time_s",
    "wall_time_s",
    "max_jump",
)
_INT_COLUMNS = ("dof", "N", "iterations", "friction_iterations", "exchange_rounds")

#: peer name → (importable module, description)
PEERS = {
    "toppra": ("toppra", "toppra 0.6, seidel stage solver, collocation (Pham & Pham 2018)"),
    "toppra-interp": ("toppra", "toppra 0.6, seidel stage solver, Interpolation scheme (rows at both interval ends)"),
    "copp-topp2-ra": ("copp_py", "copp-py topp2_ra (reachability analysis; rows at both interval ends)"),
    "copp-copp2-socp": ("copp_py", "copp-py copp2_socp (Clarabel SOCP; rows at both interval ends)"),
}


# ----------------------------------------------------------------------------- capabilities
@dataclass(frozen=True)
class Capabilities:
    """What is installed / registered in this process (decides which tasks are planned)."""

    smoothing: bool
    smooth_socp: bool
    exact_stage: bool
    conic_solvers: tuple[str, ...]
    peers: tuple[str, ...]


def _importable(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def capabilities(peers: bool = True) -> Capabilities:
    """Detect the optional pieces: smoothers, smooth-socp, the exact stage solver, solvers and peers."""
    from ..formulations import available_methods
    from ..formulations.base import conic_solvers
    from ..formulations.toppra_lp import STAGE_SOLVERS

    try:
        from ..smoothing import smooth  # noqa: F401

        smoothing = True
    except ImportError:
        smoothing = False
    found = tuple(name for name, (module, _) in PEERS.items() if peers and _importable(module))
    return Capabilities(
        smoothing=smoothing,
        smooth_socp="smooth-socp" in available_methods(),
        exact_stage="exact" in STAGE_SOLVERS,
        conic_solvers=tuple(conic_solvers()),
        peers=found,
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


# ----------------------------------------------------------------------------- peers
def _peer_toppra(problem: Problem, scheme: str = "collocation") -> tuple[np.ndarray, str, float, float, int]:
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    from .toppra_adapter import toppra_path, torque_constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    robot = problem.robot
    t0 = time.perf_counter()
    cons = [torque_constraint(robot, scheme=scheme)]
    vel = robot.velocity_limits
    if np.isfinite(vel).any():
        v = np.where(np.isfinite(vel), vel, 1e6)
        cons.append(constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)))
    instance = algo.TOPPRA(cons, toppra_path(problem.path), gridpoints=problem.s, solver_wrapper="seidel")
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    _, sd, _ = instance.compute_parameterization(problem.sd_start, problem.sd_end)
    solve = time.perf_counter() - t1
    code = str(getattr(instance.problem_data, "return_code", "n/a"))
    if sd is None:
        raise InfeasibleError(f"toppra: no parameterisation ({code})")
    return np.asarray(sd, dtype=float) ** 2, code, build, solve, 0


def _copp_robot(problem: Problem):  # noqa: ANN202
    import copp_py as copp
    import pinocchio as pin

    robot = problem.robot
    model, data = robot.model, robot.model.createData()

    def inv_dyn(q, dq, ddq):  # noqa: ANN001, ANN202
        return pin.rnea(model, data, np.asarray(q, float), np.asarray(dq, float), np.asarray(ddq, float))

    crobot = copp.Robot(robot.dof, inverse_dynamics=inv_dyn)
    crobot.append_s(problem.s)
    crobot.set_q(problem.nodes.q, problem.nodes.dq, problem.nodes.ddq, 0)
    crobot.add_torque_limits(robot.torque_upper, robot.torque_lower, start_idx_s=0)
    vel = robot.velocity_limits
    if np.isfinite(vel).any():
        v = np.where(np.isfinite(vel), vel, 1e6)
        crobot.add_velocity_limits(v, -v, start_idx_s=0)
    return crobot


def _peer_copp_ra(problem: Problem) -> tuple[np.ndarray, str, float, float, int]:
    import copp_py as copp

    t0 = time.perf_counter()
    crobot = _copp_robot(problem)
    prob = copp.solver.topp2_ra.Problem(
        crobot.constraints, idx_s_interval=(0, problem.N), a_boundary=(problem.b_start, problem.b_end)
    )
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    b = np.asarray(copp.solver.topp2_ra.solve(prob), dtype=float)
    return b, "solved", build, time.perf_counter() - t1, 0


def _peer_copp_socp(problem: Problem) -> tuple[np.ndarray, str, float, float, int]:
    import copp_py as copp

    t0 = time.perf_counter()
    crobot = _copp_robot(problem)
    prob = copp.solver.copp2_socp.Problem(
        crobot, [copp.objective.Time(1.0)], idx_s_interval=(0, problem.N), a_boundary=(problem.b_start, problem.b_end)
    )
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = copp.solver.copp2_socp.solve_expert(prob)
    solve = time.perf_counter() - t1
    status = str(res.solver_status).split(".")[-1]
    if res.a is None:
        raise SolverError("copp-copp2-socp", "clarabel", status, detail="no accepted profile")
    return np.asarray(res.a, dtype=float), status, build, solve, int(res.iterations)


_PEER_FUNCS: dict[str, Callable[[Problem], tuple[np.ndarray, str, float, float, int]]] = {
    "toppra": _peer_toppra,
    "toppra-interp": lambda problem: _peer_toppra(problem, scheme="interpolation"),
    "copp-topp2-ra": _peer_copp_ra,
    "copp-copp2-socp": _peer_copp_socp,
}


def peer_result(problem: Problem, name: str) -> Result:
    """Run the installed peer ``name`` (a key of :data:`PEERS`) on ``problem``; its profile as a Result."""
    b, raw, build, solve, iters = _PEER_FUNCS[name](problem)
    if b.shape != problem.s.shape or not np.isfinite(b).all():
        raise SolverError(name, "external", raw, detail=f"returned b of shape {b.shape} with non-finite values")
    b = np.maximum(b, 0.0)
    b[0], b[-1] = problem.b_start, problem.b_end
    return Result(
        problem=problem,
        profile=Profile.from_b(problem.s, b),
        method=name,
        solver="external",
        status="inaccurate" if raw.lower() in ("almostsolved", "almost_solved") else "optimal",
        solver_status=raw,
        timings=Timings(coefficients_s=0.0, build_s=build, solve_s=solve),
        iterations=iters,
    )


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


def run_label(row: pd.Series) -> str:
    """A row's kind of run for tables: method, `` + smoother``, ``[solver]`` unless Clarabel, ``(external)``."""
    text = str(row["method"])
    if row["smoother"] != "none":
        text += f" + {row['smoother']}"
    if row["solver"] not in ("CLARABEL", "external", ""):
        text += f" [{row['solver']}]"
    return text + (" (external)" if bool(row["external"]) else "")


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _base_row(scenario: Scenario, problem_or_none: Problem | None, N: int, task: Task) -> dict[str, object]:
    row: dict[str, object] = dict.fromkeys(COLUMNS, "")
    for col in _FLOAT_COLUMNS:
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
        solver_status=_one_line(result.solver_status),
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
        notes=_one_line(" | ".join(result.notes)),
    )
    if "max_jump" in result.settings:
        row["max_jump"] = float(result.settings["max_jump"])  # type: ignore[arg-type]


def _profile_file(scenario: Scenario, N: int) -> str:
    return f"{PROFILE_DIR}/{scenario.name}__N{N}.npz"


def _save_profiles(out: Path, rel: str, arrays: dict[str, np.ndarray]) -> None:
    atomic_write(out / rel, lambda tmp: np.savez_compressed(tmp, **arrays), suffix=".npz")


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
    except Exception as exc:  # noqa: BLE001 - the failure becomes rows
        for task in tasks:
            row = _base_row(scenario, None, N, task)
            row.update(status=_status_of(exc), error=_one_line(f"{type(exc).__name__}: {exc}"))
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
                    options: dict[str, object] = {}
                    if task.method == "toppra-lp":
                        options["reachable"] = False
                    if task.method == "smooth-socp":
                        delta, source = _smooth_socp_delta(results)
                        options["max_jump"] = delta
                        row["notes"] = f"δ from {source}"
                    result = solve(problem, task.method, solver=task.solver, **options)
                elif task.kind == "smooth":
                    from ..smoothing import smooth

                    base = results.get(task.base)
                    if base is None:
                        raise InvalidInputError("base", task.base, "the base run failed; nothing to smooth")
                    result = smooth(base, method=task.smoother)
                else:
                    result = peer_result(problem, task.method)
            note = row["notes"]
            _fill(row, result, dt, socp_T)
            if note:
                row["notes"] = f"{note} | {row['notes']}" if row["notes"] else note
            results[task.key] = result
            if task.key == "socp|none|CLARABEL":
                socp_T = result.duration
                row["gap"] = 0.0
            if keep:
                row["profile_key"] = f"{_profile_file(scenario, N)}#{task.key}"
                arrays[f"{task.key}::b"] = result.profile.b
                arrays[f"{task.key}::a"] = result.profile.a
                arrays[f"{task.key}::s"] = result.profile.s
        except Exception as exc:  # noqa: BLE001 - a failure is a row, never an abort
            row.update(status=_status_of(exc), error=_one_line(f"{type(exc).__name__}: {exc}"))
            log.debug("run failed: %s %s\n%s", scenario.name, task.key, traceback.format_exc())
        row["wall_time_s"] = time.perf_counter() - t0
        emit(row)

    if keep and "toppra-lp" in scenario.methods:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sets = solve(problem, "toppra-lp", reachable=True)
            arrays["sets::K"] = sets.controllable
            arrays["sets::L"] = sets.reachable
            arrays["sets::b"] = sets.profile.b
            arrays["sets::s"] = sets.profile.s
        except Exception as exc:  # noqa: BLE001 - figures only
            log.warning("%s N=%d: could not compute the reachable sets for the figure: %s", scenario.name, N, exc)
    if keep and arrays:
        arrays["s"] = problem.s
        _save_profiles(out, _profile_file(scenario, N), arrays)  # type: ignore[arg-type]
    return rows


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
    except Exception:  # noqa: BLE001 - warm-up only
        return time.perf_counter() - t0
    results: dict[str, Result] = {}
    for task in plan_unit(scn, 20, caps):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if task.kind == "solve":
                    options: dict[str, object] = {"reachable": False} if task.method == "toppra-lp" else {}
                    if task.method == "smooth-socp":
                        options["max_jump"] = 0.1
                    results[task.key] = solve(problem, task.method, solver=task.solver, **options)
                elif task.kind == "smooth" and task.base in results:
                    from ..smoothing import smooth

                    smooth(results[task.base], method=task.smoother)
                elif task.kind == "peer":
                    peer_result(problem, task.method)
        except Exception:  # noqa: BLE001, S112 - warm-up only
            continue
    return time.perf_counter() - t0


def _worker_init(caps: Capabilities, warm: bool) -> None:  # pragma: no cover - runs in a child process
    logging.getLogger("cvxtopp.formulations").setLevel(logging.ERROR)
    if warm:
        warm_up(caps)


def _unit_worker(
    scenario: Scenario, N: int, caps: Capabilities, dt: float, out: str
) -> list[dict[str, object]]:  # pragma: no cover - runs in a child process
    return run_unit(scenario, N, caps, dt=dt, out=Path(out))


# ----------------------------------------------------------------------------- CSV
class RowWriter:
    """Appends rows to a CSV, one ``write`` + flush per row, so an interrupted run keeps complete lines."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed in close()
        self._write(list(COLUMNS))

    def _write(self, values: list[object]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        self._fh.write(buf.getvalue())
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def write(self, row: dict[str, object]) -> None:
        """Append one row (missing columns are empty)."""
        self._write([_csv_value(row.get(c, "")) for c in COLUMNS])

    def close(self) -> None:
        """Close the file."""
        self._fh.close()


def _csv_value(value: object) -> object:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return _one_line(value)
    return value


def load_rows(path: str | Path) -> pd.DataFrame:
    """Reload a results CSV (also one cut short by a killed run: a trailing partial line is dropped)."""
    text = Path(path).read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    if not text.strip():
        return pd.DataFrame({c: pd.Series(dtype=object) for c in COLUMNS})
    frame = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    missing = [c for c in COLUMNS if c not in frame.columns]
    for c in missing:
        frame[c] = ""
    for c in _FLOAT_COLUMNS:
        frame[c] = pd.to_numeric(frame[c].replace("", np.nan), errors="coerce")
    for c in _INT_COLUMNS:
        frame[c] = pd.to_numeric(frame[c].replace("", np.nan), errors="coerce").fillna(-1).astype(int)
    frame["external"] = frame["external"].astype(str).str.lower().isin(("true", "1"))
    return frame


# ----------------------------------------------------------------------------- suites
def _environment_notices(suite: Suite, caps: Capabilities, peers: bool) -> tuple[list[Scenario], list[str]]:
    notices: list[str] = []
    runnable: list[Scenario] = []
    for scn in suite.scenarios:
        reason = missing_requirement(scn)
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
) -> tuple[pd.DataFrame, list[str]]:
    """Run ``suite``, appending rows to ``out/results.csv``; returns (rows, notices).

    ``warm`` runs :func:`warm_up` first (in every worker process with ``jobs`` > 1) so that runtimes exclude
    first-call costs.
    """
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    caps = capabilities(peers)
    scenarios, notices = _environment_notices(suite, caps, peers)
    for line in notices:
        log.warning(line)
    units = [(scn, N) for scn in scenarios for N in scn.grids]
    total = sum(len(plan_unit(scn, N, caps)) for scn, N in units)
    writer = RowWriter(out / RESULTS_CSV)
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
                    run_unit(scn, N, caps, dt=suite.dt, out=out, on_row=on_row)
            else:
                import multiprocessing

                # spawn, not fork: the parent runs tqdm's monitor thread, and forking a threaded process is unsafe
                ctx = multiprocessing.get_context("spawn")
                with ProcessPoolExecutor(
                    max_workers=jobs, mp_context=ctx, initializer=_worker_init, initargs=(caps, warm)
                ) as pool:
                    futures = [pool.submit(_unit_worker, scn, N, caps, suite.dt, str(out)) for scn, N in units]
                    for fut in as_completed(futures):
                        for row in fut.result():
                            on_row(row)
    finally:
        bar.close()
        writer.close()
        form_log.setLevel(old_level)
    frame = load_rows(out / RESULTS_CSV)
    return frame, notices


def run_bench(args: argparse.Namespace) -> int:
    """``cvxtopp bench``: run the suite, write ``OUT/results.csv`` and the report; returns the exit code."""
    from .report import rebuild_report, write_run_info

    spec = "quick" if getattr(args, "quick", False) else str(getattr(args, "suite", "default"))
    suite = load_suite(spec)
    out = Path(getattr(args, "out", "reports"))
    jobs = int(getattr(args, "jobs", 1) or 1)
    if jobs < 1:
        raise InvalidInputError("--jobs", jobs, "must be >= 1")
    t0 = time.perf_counter()
    frame, notices = run_suite(suite, out, peers=bool(getattr(args, "peers", True)), jobs=jobs)
    wall = time.perf_counter() - t0
    write_run_info(out, suite, notices, wall_time_s=wall, jobs=jobs)
    report = rebuild_report(out / RESULTS_CSV, out)
    failed = int((~frame["status"].isin(["optimal", "inaccurate"])).sum())
    log.info("bench %s: %d rows (%d failed) in %.1f s; report %s", suite.name, len(frame), failed, wall, report)
    from tqdm import tqdm

    # the closing line of the progress display (stderr), not library output
    tqdm.write(
        f"cvxtopp bench {suite.name}: {len(frame)} rows ({failed} failed) in {wall:.1f} s; report {report}",
        file=sys.stderr,
    )
    return 0


def iter_units(suite: Suite) -> Iterator[tuple[Scenario, int]]:
    """(scenario, N) for every unit of ``suite``."""
    for scn in suite.scenarios:
        for N in scn.grids:
            yield scn, N
