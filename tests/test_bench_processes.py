"""Issue 16, hardening of ``cvxtopp bench``: every signal that ends the parent ends its worker processes, an
interrupted re-run never destroys the previous run's results, and ``--jobs`` below 1 is refused.

Linux-only where it reads ``/proc`` (the worker processes of the parent).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cvxtopp import cli
from cvxtopp.bench import runner
from cvxtopp.bench.results import PARTIAL_CSV, PARTIAL_DIR

from .test_cli_errors import assert_one_line_error, run
from .test_cli_robustness import cvxtopp_cmd

linux_only = pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads /proc (Linux)")

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}
TINY = (
    '[defaults]\nsmoothers = ["none"]\nsolvers = ["CLARABEL"]\npeers = false\nmethods = ["socp"]\n'
    '[[scenario]]\nname = "circle"\nrobot = "two-link"\npath = "circle"\ngrids = [30, 40]\n'
    "sets_at = [30]\n"
)
SLOW = (  # a few quick rows, then a tail that keeps it busy long enough to be killed
    '[defaults]\nsmoothers = ["none"]\nsolvers = ["CLARABEL"]\npeers = false\nmethods = ["socp", "toppra-lp"]\n'
    '[[scenario]]\nname = "circle"\nrobot = "two-link"\npath = "circle"\n'
    "grids = [30, 40, 50, 60, 70, 80, 90, 100, 1000, 5000, 20000, 50000]\nsets_at = [30]\n"
)


# ---------------------------------------------------------------------------------------------- /proc helpers
def _stat(pid: int) -> tuple[str, int] | None:
    """(state, start time) of ``pid`` from /proc, or None when there is no such process."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rfind(")") + 2 :].split()  # after "pid (comm) "
    return fields[0], int(fields[19])  # state; starttime (field 22 of stat)


def _children(pid: int) -> list[int]:
    kids: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids += [int(k) for k in (task / "children").read_text().split()]
        except OSError:
            continue
    return kids


def _is_worker(pid: int) -> bool:
    try:
        return b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def _alive(pid: int, started: int) -> bool:
    """The same process (same start time) still exists and is not a zombie waiting to be reaped."""
    stat = _stat(pid)
    return stat is not None and stat[1] == started and stat[0] not in ("Z", "X")


def _start_bench_and_wait_for_workers(out: Path) -> tuple[subprocess.Popen[bytes], dict[int, int]]:
    """Start ``cvxtopp bench --quick --no-peers --jobs 2`` and return it with its two workers (pid → start)."""
    proc = subprocess.Popen(
        cvxtopp_cmd("bench", "--quick", "--no-peers", "--jobs", "2", "--out", str(out)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=ENV,
    )
    workers: dict[int, int] = {}
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and proc.poll() is None:
        for kid in _children(proc.pid):
            stat = _stat(kid)
            if stat is not None and _is_worker(kid):
                workers.setdefault(kid, stat[1])
        if len(workers) >= 2:
            break
        time.sleep(0.1)
    if len(workers) < 2:
        proc.kill()
        proc.wait(timeout=10)
        pytest.fail(f"the bench did not start 2 workers (found {sorted(workers)}); exit {proc.returncode}")
    return proc, workers


def _assert_gone(workers: dict[int, int], within: float = 5.0) -> None:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        left = [pid for pid, started in workers.items() if _alive(pid, started)]
        if not left:
            return
        time.sleep(0.1)
    for pid in left:  # never leave them behind, even when the test fails
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    pytest.fail(f"worker processes {left} survived the parent")


# ---------------------------------------------------------------------------------------------- signals
@linux_only
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_to_the_bench_ends_its_workers(tmp_path: Path, sig: signal.Signals) -> None:
    proc, workers = _start_bench_and_wait_for_workers(tmp_path / "out")
    try:
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    _assert_gone(workers)
    text = err.decode(errors="replace")
    if sig == signal.SIGTERM:
        assert proc.returncode == cli.EXIT_TERMINATED, text
        assert "cvxtopp: terminated" in text
    else:
        assert proc.returncode == cli.EXIT_INTERRUPTED, text
        assert "cvxtopp: interrupted" in text
    assert "Traceback" not in text
    assert not (tmp_path / "out" / runner.RESULTS_CSV).exists()  # an interrupted run publishes nothing


@linux_only
def test_sigkill_of_the_bench_still_ends_its_workers(tmp_path: Path) -> None:
    """The parent cannot clean up after SIGKILL: each worker asked the kernel to kill it (PR_SET_PDEATHSIG)."""
    proc, workers = _start_bench_and_wait_for_workers(tmp_path / "out")
    proc.kill()
    proc.communicate(timeout=20)
    _assert_gone(workers)


# ---------------------------------------------------------------------------------------------- re-runs
#: ``cvxtopp`` without the warm-up (about 8 s of solver first calls), which only affects the runtimes
NO_WARM_CLI = (
    "import sys; from cvxtopp.bench import runner; runner.warm_up = lambda caps: 0.0; "
    "from cvxtopp import cli; sys.exit(cli.main(sys.argv[1:]))"
)


def test_interrupted_rerun_keeps_the_previous_results_and_readme(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(runner, "warm_up", lambda caps: 0.0)
    tiny, slow = tmp_path / "tiny.toml", tmp_path / "slow.toml"
    tiny.write_text(TINY)
    slow.write_text(SLOW)
    out = tmp_path / "out"
    code, _, err = run(["bench", "--suite", str(tiny), "--out", str(out), "--no-peers"], capsys)
    assert code == cli.EXIT_OK, err
    results, readme, partial = out / runner.RESULTS_CSV, out / "README.md", out / PARTIAL_CSV
    profile = out / "profiles" / "circle__N30.npz"
    first_rows, first_readme, first_profile = results.read_bytes(), readme.read_bytes(), profile.read_bytes()
    assert len(runner.load_rows(results)) == 2  # a finished run leaves no partial files
    assert not partial.exists() and not (out / PARTIAL_DIR).exists()
    assert "- 2 runs:" in first_readme.decode()

    proc = subprocess.Popen(
        [sys.executable, "-c", NO_WARM_CLI, "bench", "--suite", str(slow), "--out", str(out), "--no-peers"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=ENV,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            staged = out / PARTIAL_DIR / "profiles" / "circle__N30.npz"  # saved after the rows of N = 30
            if staged.is_file() and partial.is_file() and partial.read_text().count("\n") >= 4:  # header + 3 rows
                break
            time.sleep(0.1)
        assert proc.poll() is None, "the re-run finished before it could be interrupted"
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == cli.EXIT_TERMINATED
    assert results.read_bytes() == first_rows  # every row of the first run, untouched
    assert readme.read_bytes() == first_readme  # and the README still describes them
    assert profile.read_bytes() == first_profile  # and the figures' profiles are still the first run's
    assert (out / PARTIAL_DIR / "profiles" / "circle__N30.npz").is_file()  # the re-run's, staged
    kept = runner.load_rows(partial)  # the interrupted run's rows stay for inspection
    assert 3 <= len(kept) < 24 and set(kept["status"]) == {"optimal"}


# ---------------------------------------------------------------------------------------------- --jobs
@pytest.mark.parametrize("jobs", ["0", "-1"])
def test_jobs_below_one_is_refused(tmp_path: Path, capsys, jobs: str) -> None:
    code, _, err = run(["bench", "--quick", "--no-peers", "--jobs", jobs, "--out", str(tmp_path / "o")], capsys)
    assert_one_line_error(code, err, "--jobs", jobs)
    assert not (tmp_path / "o").exists()
