"""``cvxtopp bench``: run a suite, then record the run and write the report.

This is the one place that joins the runner (:mod:`cvxtopp.bench.runner`, which solves and writes
``results.csv``) and the report (:mod:`cvxtopp.bench.report`, which only reads files): neither imports the other.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from ..errors import InvalidInputError
from .environment import write_run_info
from .executors import make_executor
from .report import rebuild_report
from .results import OK_STATUSES, PARTIAL_CSV, RESULTS_CSV
from .runner import run_suite
from .suites import load_suite, sample_suite
from .writing import check_writable, output_errors

log = logging.getLogger(__name__)

__all__ = ["run_bench"]


def run_bench(args: argparse.Namespace) -> int:
    """Run the suite of ``cvxtopp bench``, write ``OUT/results.csv``, ``OUT/run_info.json`` and the report.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options: ``suite`` (``default`` | ``quick`` | FILE), ``quick`` (the quick suite, over
        ``suite``), ``out`` (the folder, default ``reports``), ``peers`` (run the installed peers),
        ``executor`` (``local`` | ``dask`` | ``dask=tcp://host:port``), ``resume`` (resume an interrupted run in
        ``out``) and ``jobs``
        (processes, ≥ 1), ``repeat`` (runs per task, ≥ 1; each row keeps the fastest).

    Returns
    -------
    int
        The exit code: 0 (failed runs are rows of the results, not errors).

    Raises
    ------
    InvalidInputError
        When ``jobs`` or ``repeat`` < 1, the suite cannot be loaded, or ``out`` cannot be created or written
        (checked before anything is solved).
    OutputError
        When writing fails during the run (a full disk): the message names ``--out``, the file and what is
        unchanged. A row is written whole or not at all, and ``results.csv`` is replaced only by a finished run.
    """
    spec = "quick" if getattr(args, "quick", False) else str(getattr(args, "suite", "default"))
    suite = load_suite(spec)
    if getattr(args, "sample", None) is not None:
        suite = sample_suite(suite, args.sample)
    out = Path(getattr(args, "out", "reports"))
    jobs = getattr(args, "jobs", 1)
    jobs = 1 if jobs is None else jobs
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InvalidInputError("--jobs", jobs, "must be an integer >= 1 (the number of worker processes)")
    where = str(getattr(args, "executor", "local") or "local")
    executor = make_executor(where, jobs)
    check_writable(out, "--out")  # a read-only place or a full disk is refused before anything is solved
    t0 = time.perf_counter()
    repeat = getattr(args, "repeat", 1)
    repeat = 1 if repeat is None else repeat
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise InvalidInputError("--repeat", repeat, "must be an integer >= 1 (runs per task; the fastest is kept)")
    kept = f"the rows so far are in {PARTIAL_CSV}; the previous {RESULTS_CSV} and report are unchanged"
    with output_errors("--out", out, kept):
        frame, notices = run_suite(
            suite,
            out,
            peers=bool(getattr(args, "peers", True)),
            jobs=jobs,
            repeat=repeat,
            executor=executor,
            resume=bool(getattr(args, "resume", True)),
        )
    wall = time.perf_counter() - t0
    with output_errors("--out", out, f"{RESULTS_CSV} has the new rows; the previous report is unchanged"):
        write_run_info(out, suite, notices, wall_time_s=wall, jobs=jobs, repeat=repeat, executor=where)
        report = rebuild_report(out / RESULTS_CSV, out)
    failed = int((~frame["status"].isin(OK_STATUSES)).sum())
    log.info("bench %s: %d rows (%d failed) in %.1f s; report %s", suite.name, len(frame), failed, wall, report)
    from tqdm import tqdm

    # the closing line of the progress display (stderr), not library output
    warned = sum(n.startswith("warning during the run") for n in notices)
    said = [f"{warned} warning(s) of the solvers"] if warned else []
    said += [f"{len(notices) - warned} notice(s)"] if len(notices) > warned else []
    tqdm.write(
        f"cvxtopp bench {suite.name}: {len(frame)} rows ({failed} failed) in {wall:.1f} s; report {report}"
        + (f" ({' and '.join(said)}, listed in its notices)" if said else ""),
        file=sys.stderr,
    )
    return 0
