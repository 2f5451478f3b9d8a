"""Issue 16, hardening: ``--trajectory-csv`` never damages what it points at; a broken or full standard output,
Ctrl-C and the bad inputs that used to end in a traceback give one line and a defined exit code.

Exit codes as in docs/errors.md: 2 bad input (also an output that cannot be written), 130 interrupted.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import cli

from .test_cli_errors import assert_one_line_error, csv, run

GRID = ["--grid", "30"]  # at 20 and 50 the circle also logs a polishing warning; 30 keeps stderr to the error
HEADER = "t,s,sd,sdd,q1,q2,"


def cvxtopp_cmd(*argv: str) -> list[str]:
    exe = Path(sys.executable).with_name("cvxtopp")
    return [str(exe), *argv] if exe.exists() else [sys.executable, "-m", "cvxtopp.cli", *argv]


def assert_stdout_error(res: subprocess.CompletedProcess[str], needle: str) -> None:
    assert res.returncode == cli.EXIT_INPUT, res.stderr
    assert "Traceback" not in res.stderr and "Exception ignored" not in res.stderr, res.stderr
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("cvxtopp: error: ")]
    assert len(errors) == 1, res.stderr
    assert "standard output" in errors[0] and needle in errors[0], errors[0]


# ---------------------------------------------------------------------------------------------- --trajectory-csv
def test_trajectory_csv_writes_through_a_symlink(tmp_path: Path, capsys) -> None:
    target = tmp_path / "data" / "traj.csv"
    target.parent.mkdir()
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    code, _, err = run(["solve", *GRID, "--trajectory-csv", str(link)], capsys)
    assert code == cli.EXIT_OK, err
    assert link.is_symlink() and Path(os.readlink(link)) == target
    assert target.read_text().startswith(HEADER)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "link.csv"]
    assert [p.name for p in target.parent.iterdir()] == ["traj.csv"]  # no temporary left next to the target


def test_trajectory_csv_through_a_dangling_symlink_creates_the_target(tmp_path: Path, capsys) -> None:
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "new.csv")
    code, _, err = run(["solve", *GRID, "--trajectory-csv", str(link)], capsys)
    assert code == cli.EXIT_OK, err
    assert link.is_symlink()
    assert (tmp_path / "new.csv").read_text().startswith(HEADER)


def test_trajectory_csv_to_a_named_pipe_writes_into_the_pipe(tmp_path: Path, capsys) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[bytes] = []

    def reader() -> None:
        with open(fifo, "rb") as fh:  # blocks until the CLI opens the pipe for writing
            received.append(fh.read())

    thread = threading.Thread(target=reader, daemon=True)  # daemon: never hangs the session if the pipe is lost
    thread.start()
    code, _, err = run(["solve", *GRID, "--trajectory-csv", str(fifo)], capsys)
    thread.join(timeout=10)
    assert code == cli.EXIT_OK, err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode), "the named pipe was replaced by a regular file"
    assert received and received[0].decode().startswith(HEADER)
    assert [p.name for p in tmp_path.iterdir()] == ["pipe"]


@pytest.mark.skipif(not Path("/dev/null").is_char_device(), reason="needs /dev/null")
def test_trajectory_csv_to_dev_null_leaves_the_device(capsys) -> None:
    before = set(os.listdir("/dev"))
    code, _, err = run(["solve", *GRID, "--trajectory-csv", "/dev/null"], capsys)
    assert code == cli.EXIT_OK, err
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)
    assert not [n for n in set(os.listdir("/dev")) - before if n.startswith(".null.")]  # no temporary in /dev


# ---------------------------------------------------------------------------------------------- standard output
@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("json_flag", [["--json"], []], ids=["json", "text"])
def test_stdout_on_a_full_disk_is_one_line(json_flag: list[str]) -> None:
    with open("/dev/full", "w") as full:
        res = subprocess.run(
            cvxtopp_cmd("solve", "--robot", "two-link", "--path", "circle", *GRID, *json_flag),
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            check=False,
        )
    assert_stdout_error(res, "No space left")


def test_stdout_a_closed_pipe_is_one_line() -> None:
    """``cvxtopp solve ... | head -1`` where head has already exited: the reading end is closed."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        res = subprocess.run(
            cvxtopp_cmd("solve", *GRID, "--json"),
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            check=False,
        )
    finally:
        os.close(write_end)
    assert_stdout_error(res, "broken pipe")


# ---------------------------------------------------------------------------------------------- Ctrl-C
def test_keyboard_interrupt_is_one_line_exit_130(capsys, monkeypatch) -> None:
    import cvxtopp.api

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cvxtopp.api, "solve", interrupted)
    code, _, err = run(["solve", *GRID], capsys)
    assert code == cli.EXIT_INTERRUPTED == 130
    assert err.strip() == "cvxtopp: interrupted"


def test_sigint_to_the_bench_exits_130_without_traceback(tmp_path: Path) -> None:
    """A real SIGINT, sent once the bench is running (its progress bar is on stderr); --jobs 1: no workers."""
    proc = subprocess.Popen(
        cvxtopp_cmd("bench", "--quick", "--no-peers", "--jobs", "1", "--out", str(tmp_path / "out")),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    assert proc.stderr is not None
    seen = b""
    deadline = time.monotonic() + 60
    try:
        while b"cvxtopp bench quick" not in seen and time.monotonic() < deadline:
            chunk = os.read(proc.stderr.fileno(), 4096)
            if not chunk:
                break
            seen += chunk
        time.sleep(0.3)  # inside a run, not at its first line
        proc.send_signal(signal.SIGINT)
        rest = proc.stderr.read()
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    err = (seen + rest).decode(errors="replace")
    assert code == cli.EXIT_INTERRUPTED, err
    assert "Traceback" not in err, err
    assert err.rstrip().endswith("cvxtopp: interrupted"), err


# ---------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--viscous", "inf"], ("--viscous='inf'", "finite")),
        (["--coulomb", "inf"], ("--coulomb='inf'", "finite")),
        (["--path", "random:-1"], ("path=", ">= 0")),
        (["--method", "socp", "--max-jump", "0.1"], ("--max-jump=0.1", "unknown option of socp")),
        (["--method", "toppra-lp", "--max-jump", "0.1"], ("--max-jump=0.1", "unknown option of toppra-lp")),
    ],
    ids=["viscous inf", "coulomb inf", "random:-1", "socp max-jump", "toppra-lp max-jump"],
)
def test_bad_solve_options(capsys, argv: list[str], needles: tuple[str, ...]) -> None:
    code, _, err = run(["solve", *argv, *GRID], capsys)
    assert_one_line_error(code, err, *needles)


@pytest.mark.parametrize("top", ["1e300", "1e110", "1e-300"])
def test_waypoint_s_over_too_many_orders_of_magnitude(tmp_path: Path, capsys, top: str) -> None:
    e = float(top)
    rows = f"s,q1,q2\n0,0,0\n{e / 3!r},1,1\n{2 * e / 3!r},0,1\n{e!r},2,2\n"
    code, _, err = run(["solve", "--path", f"waypoints:{csv(tmp_path, rows)}", *GRID], capsys)
    assert_one_line_error(code, err, "s=", "rescale s")


def test_library_refuses_a_negative_seed_and_infinite_friction() -> None:
    with pytest.raises(ct.InvalidInputError, match="seed"):
        ct.JointPath.random_waypoints(2, seed=-1)
    with pytest.raises(ct.InvalidInputError, match="viscous"):
        ct.Robot.two_link().with_limits(viscous=np.inf)


def test_bench_out_an_existing_file(tmp_path: Path, capsys) -> None:
    f = tmp_path / "afile"
    f.write_text("keep\n")
    code, _, err = run(["bench", "--quick", "--no-peers", "--out", str(f)], capsys)
    assert_one_line_error(code, err, "--out=", "not a folder")
    assert f.read_text() == "keep\n"


def _report_input(tmp_path: Path, kind: str) -> Path:
    f = tmp_path / "results.csv"
    if kind == "missing":
        return f
    if kind == "folder":
        return tmp_path
    if kind == "garbage":
        f.write_text('hello world\nthis is "garbage\n')
    elif kind == "foreign csv":
        f.write_text("a,b\n1,2\n")
    elif kind == "binary":
        f.write_bytes(bytes(range(256)) * 4)
    return f


@pytest.mark.parametrize(
    ("kind", "needle"),
    [
        ("missing", "not found"),
        ("folder", "folder"),
        ("garbage", "not a results CSV"),
        ("foreign csv", "not a results CSV"),
        ("binary", "unreadable"),
    ],
)
def test_report_from_something_that_is_not_results(tmp_path: Path, capsys, kind: str, needle: str) -> None:
    src = _report_input(tmp_path, kind)
    before = src.read_bytes() if src.is_file() else None
    code, _, err = run(["report", "--from", str(src)], capsys)  # no --out: the report would go next to it
    assert_one_line_error(code, err, "--from=", needle)
    if before is not None:
        assert src.read_bytes() == before  # never rewritten
    assert not (tmp_path / "README.md").exists()


def test_report_from_rows_with_non_finite_integers(tmp_path: Path, capsys) -> None:
    src = tmp_path / "in" / "results.csv"
    src.parent.mkdir()
    src.write_text("scenario,N,method,status,dof\nx,inf,socp,failed,1e400\n")
    code, _, err = run(["report", "--from", str(src), "--out", str(tmp_path / "out")], capsys)
    assert code == cli.EXIT_OK, err


SUITE_HEAD = "name = 't'\n[[scenario]]\nname = 'c'\nrobot = 'two-link'\npath = 'circle'\n"


@pytest.mark.parametrize(
    ("line", "field"),
    [
        ('grids = ["abc"]', "grids="),
        ("grids = 50", "grids="),
        ("grids = [2.5]", "grids="),
        ('coulomb = "abc"', "coulomb="),
        ('coulomb = ["abc"]', "coulomb="),
        ("velocity_limits = [true]", "velocity_limits="),
        ('seeds = ["a"]', "seeds="),
        ('methods = "socp"', "methods="),
    ],
)
def test_bad_suite_file_values(tmp_path: Path, capsys, line: str, field: str) -> None:
    suite = tmp_path / "suite.toml"
    suite.write_text(SUITE_HEAD + line + "\n")
    code, _, err = run(["bench", "--suite", str(suite), "--no-peers", "--out", str(tmp_path / "out")], capsys)
    assert_one_line_error(code, err, field)


@pytest.mark.parametrize(("text", "field"), [("dt = 'x'\n", "suite.dt="), ("defaults = 5\n", "suite.defaults=")])
def test_bad_suite_top_level_values(tmp_path: Path, capsys, text: str, field: str) -> None:
    suite = tmp_path / "suite.toml"
    suite.write_text(text + SUITE_HEAD)
    code, _, err = run(["bench", "--suite", str(suite), "--no-peers", "--out", str(tmp_path / "out")], capsys)
    assert_one_line_error(code, err, field)


def test_binary_suite_file(tmp_path: Path, capsys) -> None:
    suite = tmp_path / "suite.toml"
    suite.write_bytes(b"\xff\xfe\x00\x81")
    code, _, err = run(["bench", "--suite", str(suite), "--out", str(tmp_path / "out")], capsys)
    assert_one_line_error(code, err, "suite=", "unreadable")


def test_help_shows_defaults_and_the_exact_solver(capsys) -> None:
    """Help names each option's default (once) and --solver lists exact (issue: first use)."""
    with pytest.raises(SystemExit) as info:
        cli.main(["solve", "--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 0.0)" in text and "(default: 1.0)" in text  # --sd-start, --torque-scale
    options = text.split("options:", 1)[1]
    assert "exact" in options.split("--solver SOLVER", 1)[1].split("--smooth", 1)[0]
    assert "(default: None)" not in text and "(default: False)" not in text and "default 1000) (default" not in text


def test_cli_refuses_a_grid_that_cannot_fit_in_memory(capsys) -> None:
    code = cli.main(["solve", "--robot", "arm6", "--path", "random:1", "--grid", "1000000000"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "grid=1000000000" in err and "GB" in err


def test_a_spreadsheet_csv_with_a_byte_order_mark_is_read(tmp_path: Path, capsys) -> None:
    """Issue 16: a UTF-8 BOM (as spreadsheets save) was refused with the header shown as '\\ufeffs'."""
    rows = "s,q1,q2\n0,0.1,0.2\n1,0.4,0.6\n2,0.9,0.7\n3,1.2,1.1\n"
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text(rows, encoding="utf-8")
    bom.write_text(rows, encoding="utf-8-sig")
    assert bom.read_bytes().startswith(b"\xef\xbb\xbf")
    a = ct.JointPath.from_csv(plain)
    b = ct.JointPath.from_csv(bom)
    s = np.linspace(0.0, 3.0, 7)
    np.testing.assert_array_equal(a.q(s), b.q(s))
    code = cli.main(["solve", "--path", f"waypoints:{bom}", *GRID, "--json"])
    assert code == 0, capsys.readouterr().err


def test_a_folder_given_as_the_csv_is_named_a_folder(tmp_path: Path, capsys) -> None:
    code, _, err = run(["solve", "--path", f"waypoints:{tmp_path}", *GRID], capsys)
    assert_one_line_error(code, err, "is a folder")


def test_a_tiny_dt_gives_a_short_message(capsys) -> None:
    """Issue 16: --dt 1e-300 printed a 300-digit sample count."""
    code, _, err = run(["solve", *GRID, "--dt", "1e-300"], capsys)
    line = assert_one_line_error(code, err, "dt=1e-300", "samples")
    assert len(line) < 160


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--method", "smooth-socp"], "--max-jump: smooth-socp needs --max-jump δ > 0"),
        (["--dt", "0"], "--dt=0.0:"),
        (["--grid", "1"], "--grid=1:"),
        (["--smooth", "wiggly"], "--smooth='wiggly':"),
    ],
)
def test_cli_errors_name_the_flag_not_the_api_field(capsys, argv: list[str], needle: str) -> None:
    code, _, err = run(["solve", *argv, *(GRID if "--grid" not in argv else [])], capsys)
    line = assert_one_line_error(code, err, needle)
    for api in ("max_jump=", "dt=0", "grid=1", "smoother="):
        assert f" {api}" not in line and f"error: {api}" not in line


def test_a_solver_that_caught_sigint_itself_ends_the_program() -> None:
    """SCS installs its own SIGINT handler during a solve and returns 'interrupted': that is the user's Ctrl-C."""
    from cvxtopp.formulations.base import SolveOutcome, check_outcome

    with pytest.raises(KeyboardInterrupt, match="interrupted"):
        check_outcome(SolveOutcome("solver_error", "interrupted", 10, 0.1), "socp", "SCS")
    with pytest.raises(ct.SolverError):
        check_outcome(SolveOutcome("solver_error", "failure", 10, 0.1), "socp", "SCS")
