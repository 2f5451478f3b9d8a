"""The benchmark runner: every scenario × grid × method × smoother × solver → one row of a pandas DataFrame.

:func:`run_suite` runs a suite (``cvxtopp bench`` calls it through :func:`cvxtopp.bench.run.run_bench`, which
then writes ``run_info.json`` and the report). It

* skips, with a one-line notice each, the scenarios whose extra is missing (example-robot-data) and the peers
  that are not importable (toppra, copp-py);
* runs the *units* (one scenario at one grid size) serially or in ``jobs`` processes, with a tqdm progress
  bar on stderr;
* appends every row to ``OUT/results.csv.partial`` as soon as it exists
  (:class:`~cvxtopp.bench.results.RowWriter`: each line whole or not at all), so a killed run keeps its
  finished rows and :func:`~cvxtopp.bench.results.load_rows` reloads them; its profiles go to
  ``OUT/run.partial/profiles``. Only a finished run moves them to ``OUT/profiles`` and replaces
  ``OUT/results.csv`` (atomically), so an interrupted re-run never touches the previous run's files;
* with ``jobs`` > 1, ends its worker processes whenever it ends: an exception (KeyboardInterrupt, or the CLI's
  SIGTERM) terminates them, and on Linux each worker asks the kernel to kill it when the parent dies
  (``PR_SET_PDEATHSIG``), so even a SIGKILL of the parent leaves none behind;
* turns any failure into a row with its ``status`` and ``error`` — it never aborts the suite.

The units and their tasks are in :mod:`cvxtopp.bench.unit` and :mod:`cvxtopp.bench.plan`.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import pandas as pd

from .capture import WarningLog, capture
from .peers import PEERS, peer_result
from .plan import Capabilities, Task, capabilities, plan_unit
from .results import COLUMNS, PARTIAL_CSV, PARTIAL_DIR, PROFILE_DIR, RESULTS_CSV, RowWriter, load_rows
from .scenario import Scenario, Suite
from .suites import missing_requirement
from .unit import run_unit, warm_up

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


# ----------------------------------------------------------------------------- processes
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
    if warm:
        with capture():  # the warm-up's warnings are not the user's
            warm_up(caps)


def _unit_worker(
    scenario: Scenario, N: int, caps: Capabilities, dt: float, out: str, repeat: int
) -> tuple[list[dict[str, object]], list[str]]:  # pragma: no cover - runs in a child process
    with capture(unit=f"{scenario.name} N={N}") as caught:
        rows = run_unit(scenario, N, caps, dt=dt, out=Path(out), repeat=repeat)
    return rows, caught.messages()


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
    repeat: int = 1,
) -> tuple[pd.DataFrame, list[str]]:
    """Run ``suite``, appending rows to ``out/results.csv.partial``, which replaces ``out/results.csv`` (atomically)
    once the suite has finished; returns (rows, notices). An interrupted run leaves ``results.csv`` untouched.

    ``warm`` runs :func:`warm_up` first (in every worker process with ``jobs`` > 1) so that runtimes exclude
    first-call costs. ``caps`` are the optional pieces to plan for (default: :func:`capabilities` detects
    them, with ``peers``); a scenario or peer they lack is skipped with a one-line notice. ``repeat`` runs each
    task that many times and keeps the fastest (:func:`run_unit`).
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
    caught = WarningLog()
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
                    with capture():  # the warm-up's warnings are not the user's
                        warm_up(caps)
                for scn, N in units:
                    with capture(caught, unit=f"{scn.name} N={N}"):  # warnings go to the report, not over the bar
                        run_unit(scn, N, caps, dt=suite.dt, out=staging, on_row=on_row, repeat=repeat)
            else:
                import multiprocessing

                # spawn, not fork: the parent runs tqdm's monitor thread, and forking a threaded process is unsafe
                ctx = multiprocessing.get_context("spawn")
                pool = ProcessPoolExecutor(
                    max_workers=jobs, mp_context=ctx, initializer=_worker_init, initargs=(caps, warm, os.getpid())
                )
                try:
                    futures = [
                        pool.submit(_unit_worker, scn, N, caps, suite.dt, str(staging), repeat) for scn, N in units
                    ]
                    for fut in as_completed(futures):
                        unit_rows, messages = fut.result()
                        for row in unit_rows:
                            on_row(row)
                        caught.add(messages)
                except BaseException:  # KeyboardInterrupt, SIGTERM (the CLI raises), a failed worker: end them all
                    _terminate_pool(pool)
                    raise
                pool.shutdown(wait=True)
    finally:
        bar.close()
        writer.close()
    _publish(out, staging)
    frame = load_rows(out / RESULTS_CSV)
    return frame, notices + [f"warning during the run: {line}" for line in caught.lines()]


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
