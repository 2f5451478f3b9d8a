"""The environment of a benchmark run and ``run_info.json``, the run's metadata next to its ``results.csv``.

:func:`write_run_info` records the suite, its scenarios, the notices, the wall time and :func:`environment`
(versions, CPU, Python, date); :func:`read_run_info` and :func:`known_scenarios` read them back for the report.
"""

from __future__ import annotations

import json
import logging
import os
import platform
from dataclasses import asdict
from datetime import datetime, timezone
from functools import cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TypedDict

from ..files import atomic_write_text
from .scenario import Scenario, Suite
from .suites import builtin_suites

log = logging.getLogger(__name__)

__all__ = [
    "RUN_INFO",
    "RunInfo",
    "environment",
    "known_scenarios",
    "package_version",
    "read_run_info",
    "write_run_info",
]

RUN_INFO = "run_info.json"


class RunInfo(TypedDict, total=False):
    """The content of ``run_info.json`` as :func:`write_run_info` writes it (a file of an older run may lack keys)."""

    suite: str
    suite_description: str
    suite_kind: str
    suite_source: str
    dt: float
    wall_time_s: float
    jobs: int
    executor: str
    repeat: int
    environment: dict[str, str]
    notices: list[str]
    scenarios: list[dict[str, object]]


@cache
def package_version(dist: str) -> str:
    """The installed version of the distribution ``dist``, or ``"not installed"`` (looked up once per process:
    every bench row carries cvxtopp's)."""
    try:
        return version(dist)
    except PackageNotFoundError:
        return "not installed"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def environment() -> dict[str, str]:
    """The environment of this process, for the report.

    Returns
    -------
    dict of str → str
        Versions of cvxtopp, its solvers and peers, the CVXPY conic solvers, Python, CPU and logical cores, the
        OS and the UTC date, in the report's order.
    """
    env = {
        name: package_version(dist)
        for name, dist in (
            ("cvxtopp", "cvxtopp"),
            ("cvxpy", "cvxpy"),
            ("clarabel", "clarabel"),
            ("pinocchio", "pin"),
            ("numpy", "numpy"),
            ("scipy", "scipy"),
            ("pandas", "pandas"),
            ("toppra (peer)", "toppra"),
            ("copp-py (peer)", "copp-py"),
            ("example-robot-data", "example-robot-data"),
        )
    }
    try:
        from ..formulations.base import conic_solvers

        env["CVXPY conic solvers"] = ", ".join(conic_solvers())
    except Exception:  # informational only
        pass
    env["python"] = platform.python_version()
    env["CPU"] = f"{_cpu()} ({os.cpu_count()} logical cores visible)"
    env["OS"] = platform.platform()
    env["date (UTC)"] = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M")
    return env


def _scenario_dict(scn: Scenario) -> dict[str, object]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(scn).items()}


def write_run_info(
    out: Path,
    suite: Suite,
    notices: list[str],
    *,
    wall_time_s: float,
    jobs: int,
    repeat: int = 1,
    executor: str = "local",
) -> Path:
    """Record a run's environment, suite, notices and wall time in ``out/run_info.json``.

    Parameters
    ----------
    out : Path
        The run's output folder.
    suite : Suite
        The suite that ran (its scenarios are written in full, so the report can rebuild their problems).
    notices : list of str
        The one-line notices of the run (skipped scenarios and peers).
    wall_time_s : float
        Wall time of the whole run [s].
    jobs : int
        Number of processes.
    repeat : int
        How often each task ran (its row keeps the fastest run).
    executor : str
        Where the units ran (``--executor``: ``local``, ``dask`` or ``dask=ADDRESS``).

    Returns
    -------
    Path
        The file written (atomically).
    """
    info: RunInfo = {
        "suite": suite.name,
        "suite_description": suite.description,
        "suite_kind": suite.kind,
        "suite_source": suite.source,
        "dt": suite.dt,
        "wall_time_s": wall_time_s,
        "jobs": jobs,
        "repeat": repeat,
        "executor": executor,
        "environment": environment(),
        "notices": list(notices),
        "scenarios": [_scenario_dict(s) for s in suite.scenarios],
    }
    path = Path(out) / RUN_INFO
    atomic_write_text(path, json.dumps(info, indent=2, ensure_ascii=False) + "\n")
    return path


def read_run_info(folder: Path) -> RunInfo:
    """The content of ``folder/run_info.json``; empty when the file is missing or not valid JSON (logged)."""
    path = folder / RUN_INFO
    if path.is_file():
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            log.warning("%s is not valid JSON; ignored", path)
    return {}


def known_scenarios(info: RunInfo) -> dict[str, Scenario]:
    """Scenario by name: those of the built-in suites, overridden by the ones recorded in ``info``.

    Parameters
    ----------
    info : dict
        The content of ``run_info.json`` (:func:`read_run_info`); a scenario entry that no longer matches
        :class:`Scenario` is skipped with a warning.
    """
    found: dict[str, Scenario] = {}
    for suite in builtin_suites().values():
        found.update({s.name: s for s in suite.scenarios})
    for entry in info.get("scenarios", []):
        try:
            fields = {k: tuple(v) if isinstance(v, list) else v for k, v in dict(entry).items()}
            scn = Scenario(**fields)  # type: ignore[arg-type]  # a recorded Scenario; Scenario checks the values
            found[scn.name] = scn
        except Exception as exc:  # a stale run_info must not stop the report
            log.warning("run_info scenario ignored: %s", exc)
    return found
