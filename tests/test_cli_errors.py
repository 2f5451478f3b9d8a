"""The bad-input cases of issue 7 through ``cvxtopp solve``: exit 2, ONE line on stderr, no traceback, and
the message names the field. Plus the other exit codes: 1 (a bug, with traceback), 3 (inaccurate).

Most cases call ``cli.main([...])`` in-process; a few run the real console script in a subprocess, where
output written by C++ code (urdfdom) to file descriptor 2 would also show.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cvxtopp import cli

GRID = ["--grid", "30"]


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *needles: str) -> str:
    """Exit 2, exactly one non-empty stderr line, no traceback, the line contains every needle."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == cli.EXIT_INPUT, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    line = lines[0]
    assert line.startswith("cvxtopp: error: ")
    for needle in needles:
        assert needle in line, line
    return line


def csv(tmp_path: Path, text: str, name: str = "path.csv") -> str:
    f = tmp_path / name
    f.write_text(text)
    return str(f)


GOOD_ROWS = "s,q1,q2\n0,0.1,0.2\n1,0.4,0.6\n2,0.9,0.7\n3,1.2,1.1\n"

# (case id, file contents or None, extra argv builder, field the message must name)
CSV_CASES = [
    ("nan", "s,q1,q2\n0,0,0\n1,nan,1\n2,1,2\n3,2,2\n", "q[1, 0]"),
    ("inf", "s,q1,q2\n0,0,0\n1,1,inf\n2,1,2\n3,2,2\n", "q[1, 1]"),
    ("not increasing", "s,q1,q2\n0,0,0\n2,1,1\n1,1,2\n3,2,2\n", "s="),
    ("columns != dof", "s,q1,q2,q3\n0,0,0,0\n1,1,1,1\n2,0,1,2\n", "waypoints="),
    ("does not move", "s,q1,q2\n0,0.3,0.3\n1,0.3,0.3\n2,0.3,0.3\n3,0.3,0.3\n", "path="),
    ("empty", "", "waypoints="),
    ("bad header", "t,q1,q2\n0,0,0\n1,1,1\n", "waypoints="),
    ("ragged", "s,q1,q2\n0,0,0\n1,1\n", "waypoints="),
    ("not a number", "s,q1,q2\n0,0,0\n1,abc,1\n", "waypoints="),
]


@pytest.mark.parametrize(("text", "field"), [c[1:] for c in CSV_CASES], ids=[c[0] for c in CSV_CASES])
def test_bad_waypoint_csv(tmp_path: Path, capsys, text: str, field: str) -> None:
    code, _, err = run(["solve", "--path", f"waypoints:{csv(tmp_path, text)}", *GRID], capsys)
    assert_one_line_error(code, err, field)


def test_csv_missing(tmp_path: Path, capsys) -> None:
    code, _, err = run(["solve", "--path", f"waypoints:{tmp_path / 'nope.csv'}", *GRID], capsys)
    assert_one_line_error(code, err, "waypoints=", "not found")


def test_csv_unreadable(tmp_path: Path, capsys) -> None:
    f = tmp_path / "binary.csv"
    f.write_bytes(b"\xff\xfe\x00\x81garbage")
    code, _, err = run(["solve", "--path", f"waypoints:{f}", *GRID], capsys)
    assert_one_line_error(code, err, "waypoints=", "unreadable")


def test_good_csv_is_accepted(tmp_path: Path, capsys) -> None:
    """The control case: the same command with a valid file exits 0."""
    code, out, err = run(["solve", "--path", f"waypoints:{csv(tmp_path, GOOD_ROWS)}", *GRID, "--json"], capsys)
    assert code == cli.EXIT_OK, err
    assert json.loads(out)["status"] == "optimal"


@pytest.mark.parametrize("grid", ["1", "0", "-3"])
def test_grid_too_small(capsys, grid: str) -> None:
    code, _, err = run(["solve", "--grid", grid], capsys)
    assert_one_line_error(code, err, "grid=", "N >= 2")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (None, "not found"),
        ("<robot name='x'><link name='a'></robot", "not well-formed"),
        ("<robot name='x'><link name='a'/></robot>", "no movable joints"),
    ],
)
def test_bad_urdf(tmp_path: Path, capsys, text: str | None, needle: str) -> None:
    f = tmp_path / "robot.urdf"
    if text is not None:
        f.write_text(text)
    code, _, err = run(["solve", "--robot", f"urdf:{f}", "--path", "random:1", *GRID], capsys)
    assert_one_line_error(code, err, "urdf=", needle)


@pytest.mark.parametrize(
    ("argv", "field", "valid"),
    [
        (["--robot", "ur99"], "robot=", "two-link"),
        (["--path", "spiral"], "path=", "circle"),
        (["--path", "random:abc"], "path=", "SEED"),
        (["--method", "magic"], "--method=", "socp"),
        (["--solver", "NOSUCH"], "--solver=", "CLARABEL"),
        (["--method", "toppra-lp", "--solver", "NOSUCH"], "--solver=", "CLARABEL"),
        (["--scheme", "trapezoid"], "--scheme=", "collocation"),
    ],
)
def test_unknown_names_list_the_valid_ones(capsys, argv: list[str], field: str, valid: str) -> None:
    code, _, err = run(["solve", *argv, *GRID], capsys)
    assert_one_line_error(code, err, field, valid)


def test_unknown_smoother(capsys) -> None:
    smoothing = pytest.importorskip("cvxtopp.smoothing")
    if not hasattr(smoothing, "smooth"):
        pytest.skip("cvxtopp.smoothing.smooth does not exist yet")
    code, _, err = run(["solve", "--smooth", "wiggly", *GRID], capsys)
    assert_one_line_error(code, err, "wiggly", "bezier")


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--sd-start", "-1"], "--sd-start="),
        (["--sd-end", "-0.5"], "--sd-end="),
        (["--sd-start", "nan"], "--sd-start="),
        (["--torque-scale", "-1"], "--torque-scale="),
        (["--torque-scale", "0"], "--torque-scale="),
        (["--vel-limit", "-1"], "--vel-limit='-1'"),
        (["--vel-limit", "1,-2"], "--vel-limit='1,-2'"),
        (["--acc-limit", "-1"], "--acc-limit="),
        (["--acc-limit", "0,3"], "--acc-limit="),
        (["--vel-limit", "1,2,3"], "--vel-limit="),
        (["--coulomb", "0.1,0.2,0.3"], "--coulomb="),
        (["--viscous", "0.1,0.2,0.3"], "--viscous="),
        (["--coulomb", "-0.1"], "--coulomb='-0.1'"),
        (["--coulomb", "a,b"], "--coulomb="),
    ],
)
def test_bad_numbers(capsys, argv: list[str], field: str) -> None:
    code, _, err = run(["solve", *argv, *GRID], capsys)
    assert_one_line_error(code, err, field)


def test_negative_urdf_effort(tmp_path: Path, capsys) -> None:
    """A URDF whose effort limits are negative (inverted) is refused, naming the file."""
    text = Path(cli.__file__).with_name("data").joinpath("arm6.urdf").read_text()
    bad = text.replace('effort="', 'effort="-', 1)
    assert bad != text
    code, _, err = run(["solve", "--robot", f"urdf:{csv(tmp_path, bad, 'neg.urdf')}", "--path", "random:1"], capsys)
    assert_one_line_error(code, err, "urdf=", "effort")


def test_too_weak_for_gravity_names_s_and_joint(capsys) -> None:
    code, _, err = run(["solve", "--torque-scale", "0.05", *GRID], capsys)
    line = assert_one_line_error(code, err, "gravity", "s=", "joint ")
    assert "grid index" in line


def test_debug_shows_the_traceback(capsys) -> None:
    code, _, err = run(["--debug", "solve", "--grid", "1"], capsys)
    assert code == cli.EXIT_INPUT
    assert "Traceback" in err and "InvalidInputError" in err


def test_a_bug_exits_1_with_traceback(capsys, monkeypatch) -> None:
    import cvxtopp.api

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cvxtopp.api, "solve", broken)
    code, _, err = run(["solve", *GRID], capsys)
    assert code == cli.EXIT_BUG
    assert "Traceback" in err and "ZeroDivisionError" in err


def test_inaccurate_exits_3_unless_accepted_and_json_keeps_the_raw_status(capsys, monkeypatch) -> None:
    """Tolerances no solver can meet make Clarabel end "AlmostSolved" for real (not a mock of the status)."""
    import cvxtopp.api

    real = cvxtopp.api.solve

    def strict(problem, method="socp", solver=None, **options):
        hard = {"tol_feas": 1e-16, "tol_gap_abs": 1e-16, "tol_gap_rel": 1e-16, "max_iter": 60}
        return real(problem, method, solver, settings={"solver_options": hard})

    monkeypatch.setattr(cvxtopp.api, "solve", strict)
    code, out, err = run(["solve", *GRID, "--json"], capsys)
    assert code == cli.EXIT_INACCURATE
    payload = json.loads(out)
    assert (payload["status"], payload["solver_status"]) == ("inaccurate", "AlmostSolved")
    assert "--accept-inaccurate" in err
    code, out, _ = run(["solve", *GRID, "--json", "--accept-inaccurate"], capsys)
    assert code == cli.EXIT_OK
    assert json.loads(out)["solver_status"] == "AlmostSolved"


# ---------------------------------------------------------------------------------------------- subprocess
def console(*argv: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("cvxtopp")
    cmd = [str(exe), *argv] if exe.exists() else [sys.executable, "-m", "cvxtopp.cli", *argv]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)


def test_console_script_bad_csv_and_gravity(tmp_path: Path) -> None:
    path = csv(tmp_path, "s,q1,q2\n0,0,0\n0,1,1\n")
    bad = console("solve", "--path", f"waypoints:{path}", *GRID)
    assert_one_line_error(bad.returncode, bad.stderr, "s=", "strictly increasing")
    weak = console("solve", "--torque-scale", "0.05", *GRID)
    assert_one_line_error(weak.returncode, weak.stderr, "gravity", "s=", "joint ")


def test_console_script_malformed_urdf_prints_one_line(tmp_path: Path) -> None:
    """urdfdom writes parse errors to fd 2 from C++; the console must still show exactly one line."""
    text = "<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/></joint></robot>"
    res = console("solve", "--robot", f"urdf:{csv(tmp_path, text, 'half.urdf')}", "--path", "random:1", *GRID)
    assert_one_line_error(res.returncode, res.stderr, "urdf=")


# ---------------------------------------------------------------------------------------------- atomic outputs
def test_trajectory_csv_is_complete(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sub" / "traj.csv"
    code, stdout, err = run(["solve", *GRID, "--json", "--trajectory-csv", str(out)], capsys)
    assert code == cli.EXIT_OK, err
    duration = json.loads(stdout)["duration"]
    lines = out.read_text().splitlines()
    assert lines[0].startswith("t,s,sd,sdd,q1,q2,")
    assert float(lines[-1].split(",")[0]) == pytest.approx(duration, rel=1e-11)  # written with 12 digits
    assert [p.name for p in out.parent.iterdir()] == ["traj.csv"]  # no temporary file left behind


def test_a_crash_while_writing_leaves_the_old_file_and_no_temporary(tmp_path: Path, capsys, monkeypatch) -> None:
    import cvxtopp.files

    out = tmp_path / "traj.csv"
    out.write_text("previous complete contents\n")

    def crash(src, dst):
        raise KeyboardInterrupt  # the process dies between writing the temporary file and the rename

    monkeypatch.setattr(cvxtopp.files.os, "replace", crash)
    code = cli.main(["solve", *GRID, "--trajectory-csv", str(out)])  # Ctrl-C: one line, exit 130
    assert code == cli.EXIT_INTERRUPTED
    assert capsys.readouterr().err.strip() == "cvxtopp: interrupted"
    assert out.read_text() == "previous complete contents\n"
    assert [p.name for p in tmp_path.iterdir()] == ["traj.csv"]


def test_unwritable_trajectory_csv_is_an_input_error(tmp_path: Path, capsys) -> None:
    code, _, err = run(["solve", *GRID, "--trajectory-csv", str(tmp_path)], capsys)  # a directory
    assert_one_line_error(code, err, "--trajectory-csv=", "cannot be written")


# ---------------------------------------------------------------------------------------------- argparse
@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["solve", "--grid", "abc"], "--grid"),
        (["solve", "--sd-start", "fast"], "--sd-start"),
        (["solve", "--frobnicate"], "--frobnicate"),
        (["frobnicate"], "frobnicate"),
    ],
)
def test_option_syntax_errors_are_one_line_exit_2(capsys, argv: list[str], needle: str) -> None:
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    _, err = capsys.readouterr()
    assert_one_line_error(info.value.code, err, needle, "--help")
