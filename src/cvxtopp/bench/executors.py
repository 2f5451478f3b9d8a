"""Where the units of a benchmark run: one :class:`Executor` abstraction, two implementations.

* :class:`LocalExecutor` runs the units in this process (``jobs`` = 1) or in ``jobs`` spawned worker processes
  that end with the parent on any signal (``PR_SET_PDEATHSIG`` on Linux, and a terminate on every exception);
* :class:`DaskExecutor` submits each unit as a task to a Dask ``distributed`` cluster: a ``LocalCluster`` of
  ``workers`` processes on this machine, or a running ``dask scheduler`` at ``tcp://host:port``. A task whose
  worker dies is retried (``retries``) on another worker.

Both yield one :class:`UnitOutcome` per unit as it completes, in completion order. A unit that cannot be run at
all (its worker died more often than the retries allow, or the task raised) yields ``error`` instead of rows;
the runner turns it into one failed row per planned task, and the study goes on.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from ..errors import InvalidInputError
from .capture import capture
from .plan import Capabilities
from .scenario import Scenario
from .unit import run_unit, warm_up

log = logging.getLogger(__name__)

__all__ = ["DaskExecutor", "Executor", "LocalExecutor", "UnitJob", "UnitOutcome", "make_executor"]

#: the environment of every worker process: one thread each for numba's and BLAS's kernels, and OpenMP threads
#: that sleep rather than spin between parallel regions, so that ``workers`` processes use ``workers`` cores (one
#: task at a time each) and not more. It is set before a worker process starts (:func:`_environ`, and Dask's
#: ``pre-spawn-environ``): a spawned process imports numba, which reads it, before it runs anything of ours
WORKER_THREADS = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_WAIT_POLICY": "PASSIVE",
}
#: Dask settings for the workers of a LocalCluster: no statistical profiler (it samples every thread's stack
#: every 10 ms, holding the GIL, which slows a unit's solves) and no GIL monitor
WORKER_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.gil.enabled": False}
#: the optional packages of ``--executor dask`` (the ``study`` extra)
DASK_EXTRA = "pip install 'cvxtopp[study]'"


@dataclass(frozen=True)
class UnitJob:
    """One unit to run: ``scenario`` at grid size ``N``, with the run's settings."""

    scenario: Scenario
    N: int
    caps: Capabilities
    dt: float
    staging: str
    repeat: int = 1

    @property
    def label(self) -> str:
        """``scenario N=…``, the unit's name in messages."""
        return f"{self.scenario.name} N={self.N}"


@dataclass(frozen=True)
class UnitOutcome:
    """What a unit gave: its rows and warnings, or the error (``"Class: message"``) that stopped it."""

    job: UnitJob
    rows: list[dict[str, object]] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    error: str = ""


def run_job(job: UnitJob) -> tuple[list[dict[str, object]], list[str]]:
    """Run one unit with its warnings captured (:mod:`cvxtopp.bench.capture`): (rows, warning messages)."""
    with capture(unit=job.label) as caught:
        rows = run_unit(job.scenario, job.N, job.caps, dt=job.dt, out=Path(job.staging), repeat=job.repeat)
    return rows, caught.messages()


class Executor(Protocol):
    """Runs units and yields their outcomes as they complete."""

    def run(self, jobs: Sequence[UnitJob]) -> Iterator[UnitOutcome]:
        """Run every job; one outcome per job, in completion order."""
        ...


# ----------------------------------------------------------------------------- local processes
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


def limit_threads() -> None:
    """Run this process's numba kernels on one thread, with OpenMP threads that sleep when idle.

    For a worker whose environment did not have :data:`WORKER_THREADS` when it started (a ``dask worker`` started
    by hand): numba has read its thread count by then, so it is set at run time, before the first parallel kernel
    starts numba's OpenMP pool (which reads ``OMP_WAIT_POLICY``).
    """
    os.environ.update(WORKER_THREADS)
    import numba

    numba.set_num_threads(1)


@contextmanager
def _environ(values: dict[str, str]) -> Iterator[None]:
    """``os.environ`` updated by ``values`` while the block runs (the processes it spawns inherit them)."""
    saved = {key: os.environ.get(key) for key in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _worker_init(caps: Capabilities, warm: bool, parent_pid: int = 0) -> None:  # pragma: no cover - child
    if parent_pid:
        _die_with_parent(parent_pid)
    limit_threads()
    if warm:
        warm_up(caps)


def _terminate_pool(pool: ProcessPoolExecutor) -> None:
    """End the worker processes now (not after their current unit), then cancel what has not started.

    The workers get their SIGTERM before the pool closes its pipes: a worker still reading its start-up data from
    a closed pipe would print an EOFError traceback.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for proc in processes:
        try:
            proc.terminate()
        except (OSError, ValueError, AttributeError):  # already gone / closed
            pass
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + 5.0
    for proc in processes:
        try:
            proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=1.0)
        except (OSError, ValueError, AttributeError):
            pass


@dataclass
class LocalExecutor:
    """The units in this process (``jobs`` = 1) or in ``jobs`` spawned worker processes on this machine.

    ``warm`` runs :func:`~cvxtopp.bench.unit.warm_up` first, in every process that runs units, so that the rows'
    runtimes exclude first-call costs.
    """

    jobs: int = 1
    warm: bool = True

    def run(self, jobs: Sequence[UnitJob]) -> Iterator[UnitOutcome]:
        """Run every job; one outcome per job, in completion order (serially: in order)."""
        if not jobs:
            return
        if self.jobs <= 1:
            if self.warm:
                warm_up(jobs[0].caps)
            for job in jobs:
                rows, messages = run_job(job)
                yield UnitOutcome(job, rows, messages)
            return
        import multiprocessing

        # spawn, not fork: the parent runs tqdm's monitor thread, and forking a threaded process is unsafe
        ctx = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(
            max_workers=self.jobs,
            mp_context=ctx,
            initializer=_worker_init,
            initargs=(jobs[0].caps, self.warm, os.getpid()),
        )
        try:
            with _environ(WORKER_THREADS):  # the workers are spawned by the first submits
                futures = {pool.submit(run_job, job): job for job in jobs}
            for fut in as_completed(futures):
                rows, messages = fut.result()
                yield UnitOutcome(futures[fut], rows, messages)
        except BaseException:  # KeyboardInterrupt, SIGTERM (the CLI raises), a failed worker: end them all
            _terminate_pool(pool)
            raise
        pool.shutdown(wait=True)


# ----------------------------------------------------------------------------- dask
_warmed = False


def run_job_warm(job: UnitJob) -> tuple[list[dict[str, object]], list[str]]:  # pragma: no cover - Dask worker
    """:func:`run_job`, after warming this process up once (a worker started to replace a dead one, too)."""
    global _warmed
    if not _warmed:
        limit_threads()
        warm_up(job.caps)
        _warmed = True
    return run_job(job)


@dataclass
class DaskExecutor:
    """Each unit a task on a Dask ``distributed`` cluster.

    Parameters
    ----------
    address : str
        ``tcp://host:port`` of a running ``dask scheduler``; empty: start a ``LocalCluster`` here.
    workers : int
        Worker processes of the ``LocalCluster`` (one thread each); ignored with an address.
    retries : int
        How often a task is run again when its worker dies.
    warm : bool
        Warm every worker up first (:func:`~cvxtopp.bench.unit.warm_up`).
    """

    address: str = ""
    workers: int = 2
    retries: int = 2
    warm: bool = True

    def connect(self):  # returns (distributed.Client, distributed.LocalCluster or None)
        """A client of the cluster: the scheduler at :attr:`address`, or a new ``LocalCluster`` of :attr:`workers`
        processes whose environment has :data:`WORKER_THREADS` from their start (and the cluster, to close)."""
        distributed = _import_distributed()
        import dask

        logging.getLogger("distributed").setLevel(logging.CRITICAL)  # its progress lines would break the bar
        spawn_environ = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **WORKER_THREADS}
        # a LocalCluster passes these on to its workers; the environment is set before each worker is spawned
        dask.config.set({**WORKER_CONFIG, "distributed.nanny.pre-spawn-environ": spawn_environ})
        if self.address:
            return distributed.Client(self.address, timeout="30s"), None
        cluster = distributed.LocalCluster(
            n_workers=self.workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={"dashboard": False},
            silence_logs=logging.CRITICAL,
        )
        return distributed.Client(cluster), cluster

    def run(self, jobs: Sequence[UnitJob]) -> Iterator[UnitOutcome]:
        """Submit every job; one outcome per job as its task completes (or finally fails)."""
        if not jobs:
            return
        distributed = _import_distributed()
        client, cluster = self.connect()
        futures: dict[object, UnitJob] = {}
        work = run_job_warm if self.warm else run_job
        try:
            for k, job in enumerate(jobs):
                fut = client.submit(work, job, key=f"cvxtopp-unit-{k}-{job.label}", retries=self.retries, pure=False)
                futures[fut] = job
            for fut in distributed.as_completed(list(futures)):
                job = futures[fut]
                try:
                    rows, messages = fut.result()
                except Exception as exc:  # the worker died beyond the retries, or the task raised: failed rows
                    yield UnitOutcome(job, error=f"{type(exc).__name__}: {exc}")
                    continue
                yield UnitOutcome(job, rows, messages)
        finally:
            pending = [fut for fut in futures if not fut.done()]  # type: ignore[attr-defined]  # distributed.Future
            if pending:
                client.cancel(pending)
            client.close()
            if cluster is not None:
                cluster.close()


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise InvalidInputError(
            "--executor", "dask", f"needs dask's distributed scheduler and pyarrow: {DASK_EXTRA}"
        ) from exc
    return distributed


def make_executor(spec: str, jobs: int, *, warm: bool = True) -> Executor:
    """The executor of ``--executor SPEC``: ``local`` (``jobs`` processes on this machine), ``dask`` (a
    ``LocalCluster`` of ``jobs`` workers) or ``dask=tcp://host:port`` (a running scheduler).

    Raises
    ------
    InvalidInputError
        For another SPEC, or ``dask`` without its extra installed (the message names it).
    """
    kind, _, address = str(spec).partition("=")
    if kind == "local" and not address:
        return LocalExecutor(jobs=jobs, warm=warm)
    if kind == "dask":
        if address and not address.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise InvalidInputError("--executor", spec, "the scheduler address must look like tcp://host:port")
        _import_distributed()
        return DaskExecutor(address=address, workers=max(1, jobs), warm=warm)
    raise InvalidInputError("--executor", spec, "must be local, dask or dask=tcp://host:port")
