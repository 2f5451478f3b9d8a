"""The benchmark runner: every scenario × grid × method × smoother × solver → one row of a pandas DataFrame.

:func:`run_suite` runs a suite (``cvxtopp bench`` calls it through :func:`cvxtopp.bench.run.run_bench`, which
then writes ``run_info.json`` and the report). It

* skips, with a one-line notice each, the scenarios whose extra is missing (example-robot-data) and the peers
  that are not importable (toppra, copp-py);
* runs the *units* (one scenario at one grid size) through an executor (:mod:`cvxtopp.bench.executors`: this
  process, ``jobs`` local processes, or a Dask cluster), with a tqdm progress bar on stderr;
* appends each unit's rows to ``OUT/results.csv.partial`` as soon as the unit has finished
  (:class:`~cvxtopp.bench.results.RowWriter`: the unit whole or not at all), so a killed run keeps its
  finished units and the next run of the suite into ``OUT`` resumes it, running only the units it lacks; the
  profiles go to ``OUT/run.partial/profiles``. Only a finished run moves them to ``OUT/profiles`` and replaces
  ``OUT/results.csv`` (atomically), so an interrupted re-run never touches the previous run's files; with
  pyarrow, the finished rows also go to ``OUT/results.parquet``, partitioned by scenario;
* turns any failure into a row with its ``status`` and ``error`` — it never aborts the suite.

The units and their tasks are in :mod:`cvxtopp.bench.unit` and :mod:`cvxtopp.bench.plan`.
"""

from __future__ import annotations

import csv
import logging
import os
import shutil
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd

from .capture import WarningLog
from .environment import package_version
from .executors import Executor, LocalExecutor, UnitJob
from .peers import PEERS, peer_result
from .plan import Capabilities, Task, capabilities, plan_unit
from .results import (
    COLUMNS,
    PARQUET_DIR,
    PARTIAL_CSV,
    PARTIAL_DIR,
    PROFILE_DIR,
    RESULTS_CSV,
    RowWriter,
    load_rows,
    write_parquet,
)
from .scenario import Scenario, Suite
from .suites import missing_requirement
from .unit import failed_rows, run_unit, warm_up

log = logging.getLogger(__name__)

__all__ = [
    "run_suite",
    # the planning, the units, the results schema and the peers, which the runner uses, for its callers
    "COLUMNS",
    "PEERS",
    "RESULTS_CSV",
    "Capabilities",
    "Task",
    "capabilities",
    "load_rows",
    "peer_result",
    "plan_unit",
    "run_unit",
    "warm_up",
]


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


def _planned_keys(scn: Scenario, N: int, caps: Capabilities) -> list[tuple[str, str]]:
    return sorted((task.method, task.smoother) for task in plan_unit(scn, N, caps))


def _completed_units(
    partial: Path, planned: dict[tuple[str, int], list[tuple[str, str]]]
) -> dict[tuple[str, int], list[str]]:
    """The units of an interrupted run that finished: (scenario, N) → their CSV lines, as written.

    A unit counts when its rows in ``partial`` are exactly its planned (method, smoother) pairs, all written by
    this cvxtopp version; a unit cut short, from another version or not in this suite is run again.
    """
    try:
        text = partial.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return {}
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a trailing partial line is not a row
    if not lines:
        return {}
    header = next(csv.reader([lines[0]]))
    try:
        col = {name: header.index(name) for name in ("scenario", "N", "method", "smoother", "cvxtopp_version")}
    except ValueError:  # written by another schema
        return {}
    mine = package_version("cvxtopp")
    found: dict[tuple[str, int], list[tuple[tuple[str, str], str]]] = {}
    for line in lines[1:]:
        values = next(csv.reader([line]), [])
        if len(values) != len(header) or values[col["cvxtopp_version"]] != mine:
            continue
        try:
            unit = (values[col["scenario"]], int(values[col["N"]]))
        except ValueError:
            continue
        found.setdefault(unit, []).append(((values[col["method"]], values[col["smoother"]]), line))
    return {
        unit: [line for _, line in got]
        for unit, got in found.items()
        if unit in planned and sorted(key for key, _ in got) == planned[unit]
    }


def run_suite(
    suite: Suite,
    out: Path,
    *,
    peers: bool = True,
    jobs: int = 1,
    progress: bool = True,
    warm: bool = True,
    caps: Capabilities | None = None,
    repeat: int = 1,
    executor: Executor | None = None,
    resume: bool = True,
) -> tuple[pd.DataFrame, list[str]]:
    """Run ``suite``, appending each unit's rows to ``out/results.csv.partial``, which replaces
    ``out/results.csv`` (atomically) once the suite has finished; returns (rows, notices).

    An interrupted run leaves ``results.csv`` untouched, and the next run of the suite into ``out`` resumes it:
    with ``resume``, the units that the ``.partial`` file holds in full are kept and only the others run.
    ``executor`` runs the units (default: :class:`~cvxtopp.bench.executors.LocalExecutor` with ``jobs``
    processes, each warmed up first when ``warm``, so that runtimes exclude first-call costs). ``caps`` are the
    optional pieces to plan for (default: :func:`capabilities` detects them, with ``peers``); a scenario or peer
    they lack is skipped with a one-line notice. ``repeat`` runs each task that many times and keeps the fastest
    (:func:`~cvxtopp.bench.unit.run_unit`). With pyarrow installed, the rows are also written to
    ``out/results.parquet``, partitioned by scenario.
    """
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    caps = capabilities(peers) if caps is None else caps
    scenarios, notices = _environment_notices(suite, caps, peers)
    if not any(scn.peers for scn in suite.scenarios):  # no peer runs: none is planned, imported or warmed up
        caps = replace(caps, peers=())
    for line in notices:  # what was left out and why: in the report's notices, and on stderr with -v
        log.info(line)
    planned = {(scn.name, N): _planned_keys(scn, N, caps) for scn in scenarios for N in scn.grids}
    partial = out / PARTIAL_CSV
    staging = out / PARTIAL_DIR  # the run's profiles, moved to out/profiles when it has finished
    kept = _completed_units(partial, planned) if resume else {}
    if not kept:
        shutil.rmtree(staging, ignore_errors=True)  # what an interrupted earlier run left
    todo = [
        UnitJob(scn, N, caps, suite.dt, str(staging), repeat)
        for scn in scenarios
        for N in scn.grids
        if (scn.name, N) not in kept
    ]
    done = sum(len(lines) for lines in kept.values())
    if kept:
        notices.append(
            f"resumed an interrupted run: {len(kept)} of {len(planned)} units ({done} rows) kept from"
            f" {PARTIAL_CSV}, {len(todo)} run now"
        )
        log.warning(notices[-1])
    writer = RowWriter(partial)
    caught = WarningLog()
    total = sum(len(keys) for keys in planned.values())
    desc = f"cvxtopp bench {suite.name}"
    bar = tqdm(total=total, initial=done, desc=desc, unit="run", file=sys.stderr, disable=not progress)
    try:
        writer.write_text("".join(line for lines in kept.values() for line in lines))
        with logging_redirect_tqdm():
            for outcome in (executor or LocalExecutor(jobs=jobs, warm=warm)).run(todo):
                job = outcome.job
                rows = outcome.rows or failed_rows(job.scenario, job.N, caps, outcome.error or "no rows")
                writer.write_rows(rows)  # the unit whole, or none of it
                caught.add(outcome.messages)
                bar.set_postfix_str(job.label, refresh=False)
                bar.update(len(rows))
    finally:
        bar.close()
        writer.close()
    _publish(out, staging)
    frame = load_rows(out / RESULTS_CSV)
    _write_parquet(frame, out)
    return frame, notices + [f"warning during the run: {line}" for line in caught.lines()]


def _write_parquet(frame: pd.DataFrame, out: Path) -> None:
    """``out/results.parquet`` from the finished rows, when pyarrow is installed."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return
    write_parquet(frame, out / PARQUET_DIR)


def _publish(out: Path, staging: Path) -> None:
    """A finished run: move its profiles from ``staging/profiles`` to ``out/profiles`` (each file by a rename),
    then replace ``out/results.csv`` by ``out/results.csv.partial`` atomically (through a symbolic link), and
    remove both partial items."""
    from ..files import atomic_write

    staged = staging / PROFILE_DIR
    if staged.is_dir():
        (out / PROFILE_DIR).mkdir(parents=True, exist_ok=True)
        for item in sorted(staged.iterdir()):
            os.replace(item, out / PROFILE_DIR / item.name)
    partial = out / PARTIAL_CSV
    atomic_write(out / RESULTS_CSV, lambda tmp: shutil.copyfile(partial, tmp), suffix=".csv")
    partial.unlink(missing_ok=True)
    shutil.rmtree(staging, ignore_errors=True)
