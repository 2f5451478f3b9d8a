"""Issue 17, studies at scale: the Dask executor gives the rows of the local one, a real scheduler with two
workers survives a worker killed mid-run, an interrupted run resumes with only its missing units, the results
are also in Parquet, and the study suite samples paths.

The distributed tests start real processes (a ``LocalCluster``; ``dask scheduler`` and ``dask worker``) on
localhost; they skip when dask's ``distributed`` or pyarrow is not installed.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cvxtopp import cli
from cvxtopp.bench import executors, runner, suites
from cvxtopp.bench.results import COLUMNS, PARQUET_DIR, PARTIAL_CSV, load_rows

from .test_cli_errors import assert_one_line_error, run
from .test_cli_robustness import cvxtopp_cmd

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}
#: the row key of issue 17 (the scheme is the scenario's; the version is the same in one test)
KEY = ["scenario", "path", "N", "scheme", "method", "smoother", "solver", "cvxtopp_version"]
#: the columns that measure time, which differ between runs
TIMING = [c for c in COLUMNS if c.endswith("_time_s")]


def _suite_file(tmp_path: Path, grids: str, methods: str = '["socp", "toppra-lp"]') -> Path:
    path = tmp_path / "study.toml"
    path.write_text(
        f'[defaults]\nsmoothers = ["none"]\nsolvers = ["CLARABEL"]\npeers = false\nmethods = {methods}\n'
        f'[[scenario]]\nname = "circle"\nrobot = "two-link"\npath = "circle"\ngrids = {grids}\n'
        f'[[scenario]]\nname = "arm"\nrobot = "arm6"\npath = "random:3"\nvelocity_limits = "none"\ngrids = {grids}\n'
    )
    return path


def _same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    a, b = a.sort_values(KEY).reset_index(drop=True), b.sort_values(KEY).reset_index(drop=True)
    assert a[KEY].astype(str).equals(b[KEY].astype(str))
    assert not a.duplicated(KEY).any()
    np.testing.assert_allclose(a["duration"], b["duration"], rtol=1e-12)
    for col in ("status", "feasibility", "exchange_rounds", "iterations"):
        assert a[col].tolist() == b[col].tolist(), col


def test_dask_local_cluster_gives_the_rows_of_the_local_executor(tmp_path: Path) -> None:
    suite = suites.load_suite(str(_suite_file(tmp_path, "[30, 40]")))
    local, _ = runner.run_suite(suite, tmp_path / "a", peers=False, progress=False, warm=False)
    dask = executors.DaskExecutor(workers=2, warm=False)
    distributed, _ = runner.run_suite(suite, tmp_path / "b", peers=False, progress=False, executor=dask)
    _same_rows(local, distributed)
    # the Parquet store, partitioned by scenario, holds the same rows as the CSV
    parts = sorted(p.name for p in (tmp_path / "b" / PARQUET_DIR).iterdir())
    assert parts == ["scenario=arm", "scenario=circle"]
    _same_rows(load_rows(tmp_path / "b"), load_rows(tmp_path / "b" / "results.csv"))


def _numba_threads() -> tuple[int, int, str]:
    import numba

    return numba.config.NUMBA_NUM_THREADS, numba.get_num_threads(), os.environ.get("OMP_WAIT_POLICY", "")


def test_workers_run_numba_on_one_thread_from_their_start() -> None:
    """Two worker processes on two cores: each must use one. A spawned worker imports numba (which reads its
    thread count) before it runs a task, so the environment must be there before the process starts."""
    client, cluster = executors.DaskExecutor(workers=1, warm=False).connect()
    try:
        assert list(client.run(_numba_threads).values()) == [(1, 1, "PASSIVE")]
    finally:
        client.close()
        cluster.close()
    # a worker whose environment lacked it (a ``dask worker`` started by hand) is limited at its first task
    code = "from cvxtopp.bench import executors as e; e.limit_threads(); import numba; print(numba.get_num_threads())"
    env = {k: v for k, v in ENV.items() if k not in executors.WORKER_THREADS}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["1"], out.stderr


def _start(args: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(args, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **kwargs)


def _rows_so_far(out: Path) -> int:
    try:
        return max(0, len((out / PARTIAL_CSV).read_text().splitlines()) - 1)
    except OSError:
        return 0


def _wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_real_scheduler_with_two_workers_survives_a_killed_worker(tmp_path: Path) -> None:
    dask = shutil.which("dask", path=str(Path(sys.executable).parent))
    if dask is None:
        pytest.skip("the dask command is not installed beside this python")
    file = tmp_path / "scheduler.json"
    procs = [_start([dask, "scheduler", "--scheduler-file", str(file), "--no-dashboard", "--port", "0"])]
    try:
        _wait_for(file.is_file, 60, "the scheduler file")
        workers = [
            _start([dask, "worker", "--scheduler-file", str(file), "--nthreads", "1", "--no-nanny", "--no-dashboard"])
            for _ in range(2)
        ]
        procs += workers
        import json

        address = json.loads(file.read_text())["address"]
        suite = _suite_file(tmp_path, "[30, 35, 40, 45, 50, 55, 60, 65]")
        out = tmp_path / "out"
        bench = _start(
            [*cvxtopp_cmd(), "bench", "--suite", str(suite), "--executor", f"dask={address}", "--out", str(out)]
        )
        procs.append(bench)
        _wait_for(lambda: _rows_so_far(out) >= 3, 240, "the first unit")
        workers[0].send_signal(signal.SIGKILL)  # mid-run: the other units go on, those on the dead worker re-run
        code = bench.wait(timeout=600)
        assert code == 0, bench.stderr.read() if bench.stderr else ""
        rows = load_rows(out)
        planned = sum(len(runner.plan_unit(s, N, runner.capabilities(False))) for s in
                      suites.load_suite(str(suite)).scenarios for N in s.grids)  # fmt: skip
        assert len(rows) == planned and not rows.duplicated(KEY).any()
        assert set(rows["status"]) == {"optimal"}
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=30)


def test_an_interrupted_run_resumes_with_only_its_missing_units(tmp_path: Path) -> None:
    suite = _suite_file(tmp_path, "[30, 40, 50, 60, 70, 80, 90, 100]")
    reference = tmp_path / "reference"
    assert cli.main(["bench", "--suite", str(suite), "--out", str(reference)]) == 0
    out = tmp_path / "out"
    command = [*cvxtopp_cmd(), "bench", "--suite", str(suite), "--out", str(out)]
    first = _start(command)
    _wait_for(lambda: _rows_so_far(out) >= 6, 240, "some units")
    first.send_signal(signal.SIGINT)
    assert first.wait(timeout=120) == 130
    kept = _rows_so_far(out)
    total = len(load_rows(reference))
    assert 0 < kept < total
    second = subprocess.run(command, env=ENV, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr
    resumed = next(line for line in second.stderr.splitlines() if "resumed an interrupted run" in line)
    assert f"({kept} rows) kept" in resumed
    _same_rows(load_rows(out), load_rows(reference))
    final = load_rows(out / PARQUET_DIR)
    assert len(final) == total and not final.duplicated(KEY).any()


def test_resume_skips_only_complete_units_of_this_version(tmp_path: Path) -> None:
    suite = suites.load_suite(str(_suite_file(tmp_path, "[30]", methods='["socp"]')))
    out = tmp_path / "out"
    runner.run_suite(suite, out, peers=False, progress=False, warm=False)
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    header, rows = lines[0], lines[1:]
    assert len(rows) == 2
    other = rows[1].replace(rows[1].rstrip("\n").rsplit(",", 1)[1], "0.0.0-other")
    (out / PARTIAL_CSV).write_text(header + rows[0] + other)  # one unit complete, one of another version
    planned = {(s.name, N): runner._planned_keys(s, N, runner.capabilities(False)) for s in suite.scenarios
               for N in s.grids}  # fmt: skip
    assert list(runner._completed_units(out / PARTIAL_CSV, planned)) == [("circle", 30)]
    (out / PARTIAL_CSV).write_text(header + rows[0][:-20])  # a line cut short is not a row
    assert runner._completed_units(out / PARTIAL_CSV, planned) == {}


def test_without_the_extra_the_executor_names_it(capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    code, _, err = run(["bench", "--quick", "--executor", "dask", "--out", "/tmp/never-written"], capsys)
    assert_one_line_error(code, err, "--executor", "cvxtopp[study]")
    code, _, err = run(["bench", "--quick", "--executor", "spark"], capsys)
    assert_one_line_error(code, err, "--executor='spark'", "local, dask")


def test_the_study_suite_and_its_samples() -> None:
    study = suites.load_suite("study")
    paths = {(s.robot, s.path) for s in study.scenarios}
    assert len(paths) >= 1000 and study.kind == "study"
    assert {s.robot for s in study.scenarios} == set(suites.STUDY_ROBOTS)
    assert {s.scheme for s in study.scenarios} == {"interpolation", "collocation"}
    smoothed = [s for s in study.scenarios if "improved-bezier" in s.smoothers]
    assert 0 < len(smoothed) < len(paths) / 10
    sample = suites.sample_suite(study, 8)
    assert len({(s.robot, s.path) for s in sample.scenarios}) == 8
    assert {s.robot for s in sample.scenarios} == set(suites.STUDY_ROBOTS)  # spread over the robots
    with pytest.raises(Exception, match="--sample"):
        suites.sample_suite(study, 0)


def test_median_and_rate_intervals() -> None:
    from cvxtopp.bench.study_report import median_ci, rate_ci

    assert median_ci(np.full(50, 2.5)) == (2.5, 2.5, 2.5)
    m, lo, hi = median_ci(np.arange(101.0))
    assert m == 50.0 and lo < 50.0 < hi and hi - lo < 30
    assert all(np.isnan(v) for v in median_ci(np.array([np.nan])))
    p, lo, hi = rate_ci(0, 10)  # Wilson: 0 of 10 → [0, z²/(n + z²)]
    assert p == 0.0 and lo == 0.0 and hi == pytest.approx(1.959964**2 / (10 + 1.959964**2))
    p, lo, hi = rate_ci(5, 10)
    assert p == 0.5 and lo == pytest.approx(1 - hi)


def test_a_study_gets_the_distribution_report_from_parquet(tmp_path: Path) -> None:
    suite_file = tmp_path / "s.toml"
    suite_file.write_text(
        'kind = "study"\n[defaults]\nsmoothers = ["none"]\nsolvers = ["CLARABEL"]\npeers = false\n'
        'methods = ["socp", "toppra-lp"]\nvelocity_limits = "none"\n'
        '[[scenario]]\nname = "a1"\nrobot = "arm6"\npath = "random:1"\ngrids = [30]\n'
        '[[scenario]]\nname = "a1-coll"\nrobot = "arm6"\npath = "random:1"\ngrids = [30]\nscheme = "collocation"\n'
        '[[scenario]]\nname = "a2"\nrobot = "arm6"\npath = "random:2"\ngrids = [40]\n'
        '[[scenario]]\nname = "a2-coll"\nrobot = "arm6"\npath = "random:2"\ngrids = [40]\nscheme = "collocation"\n'
    )
    out = tmp_path / "run"
    assert cli.main(["bench", "--suite", str(suite_file), "--out", str(out)]) == 0
    (out / "results.csv").unlink()  # the report reads the Parquet store alone
    assert cli.main(["report", "--from", str(out), "--out", str(tmp_path / "rep")]) == 0
    text = (tmp_path / "rep" / "README.md").read_text()
    assert "# cvxtopp study report" in text and "2 paths on arm6" in text
    assert "## Headline findings" in text and "[95 % CI]" in text and "Stall rate" not in text.split("##")[1]
    assert "`cvxtopp solve --robot arm6 --path random:" in text or "_No stalls._" in text
    figures = {p.name for p in (tmp_path / "rep" / "figures").glob("*.png")}
    assert {"study_gap.png", "study_excess.png", "study_runtime.png", "study_runtime_vs_n.png"} <= figures
    assert len(load_rows(tmp_path / "rep" / "results.csv")) == 2 * 2 * 3  # 2 paths, 2 schemes, 3 runs


def test_parquet_holds_more_scenarios_than_pyarrows_default_partitions(tmp_path: Path) -> None:
    from cvxtopp.bench.results import write_parquet

    rows = pd.DataFrame({c: [""] * 1100 for c in COLUMNS})
    rows["scenario"] = [f"s{k}" for k in range(1100)]
    rows["N"], rows["method"], rows["status"], rows["duration"] = 50, "socp", "optimal", np.linspace(1, 2, 1100)
    write_parquet(load_rows_frame(rows), tmp_path / PARQUET_DIR)
    back = load_rows(tmp_path / PARQUET_DIR).sort_values("duration")
    assert len(back) == 1100 and back["scenario"].nunique() == 1100
    np.testing.assert_array_equal(back["duration"].to_numpy(), np.linspace(1, 2, 1100))


def load_rows_frame(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` typed as :func:`load_rows` types a CSV (through a CSV round trip)."""
    import io

    from cvxtopp.bench import results

    return results._typed(pd.read_csv(io.StringIO(rows.to_csv(index=False)), dtype=str, keep_default_na=False), "x")
