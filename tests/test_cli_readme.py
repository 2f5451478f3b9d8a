"""The CLI contract of `cvxtopp solve` and the README example, run verbatim."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp.cli import main

from . import tolerances as tol

ROOT = Path(__file__).resolve().parents[1]
ARM6_URDF = ROOT / "src" / "cvxtopp" / "data" / "arm6.urdf"
JSON_KEYS = {
    "method", "scheme", "grid", "solver", "status", "duration", "s", "sd", "torque_jump", "grid_violation",
    "continuous_violation", "build_time_s", "solve_time_s", "total_time_s",
}  # fmt: skip


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def waypoint_csv(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("wp") / "path6.csv"
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, size=(5, 6))
    s = np.linspace(0.0, 1.0, 5)
    lines = ["s," + ",".join(f"q{j + 1}" for j in range(6))]
    lines += [",".join(f"{v:.10g}" for v in [s[i], *q[i]]) for i in range(5)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_json_contract_two_link_circle(method: str, capsys, tmp_path: Path) -> None:
    csv = tmp_path / "traj.csv"
    code, out, _ = run_cli(
        ["solve", "--robot", "two-link", "--path", "circle", "--method", method, "--grid", "200", "--json",
         "--trajectory-csv", str(csv)],
        capsys,
    )  # fmt: skip
    assert code == 0
    payload = json.loads(out)
    assert JSON_KEYS <= set(payload)
    assert payload["method"] == method and payload["grid_requested"] == 200 and payload["scheme"] == "interpolation"
    assert payload["grid"] >= 200  # refined around the switches of s̈: `s` is the grid of the returned profile
    assert payload["feasibility"] == "certified" and payload["continuous_violation"] <= tol.CONTINUOUS_LIMIT
    assert len(payload["s"]) == len(payload["sd"]) == payload["grid"] + 1
    assert payload["grid_violation"] <= tol.GRID_VIOLATION
    # the JSON duration is the Python API's duration
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 200)
    assert payload["duration"] == pytest.approx(ct.solve(problem, method).duration, rel=1e-9)
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "s", "sd", "sdd"] and "tau2" in header
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table[-1, 0] == pytest.approx(payload["duration"], rel=1e-9)


def test_urdf_robot_waypoint_path_and_options(capsys, waypoint_csv: Path) -> None:
    code, out, _ = run_cli(
        ["solve", "--robot", f"urdf:{ARM6_URDF}", "--path", f"waypoints:{waypoint_csv}", "--method", "toppra-lp",
         "--grid", "100", "--scheme", "midpoint", "--torque-scale", "0.8", "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0
    payload = json.loads(out)
    assert payload["scheme"] == "midpoint" and payload["grid"] == 100
    assert payload["grid_violation"] <= tol.GRID_VIOLATION
    # --torque-scale really scales: a weaker robot is slower
    code, out2, _ = run_cli(
        ["solve", "--robot", f"urdf:{ARM6_URDF}", "--path", f"waypoints:{waypoint_csv}", "--method", "toppra-lp",
         "--grid", "100", "--scheme", "midpoint", "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0
    assert json.loads(out2)["duration"] < payload["duration"]


def test_boundary_velocities_and_human_summary(capsys) -> None:
    code, out, _ = run_cli(
        ["solve", "--robot", "two-link", "--path", "circle", "--grid", "100", "--sd-start", "0.5", "--sd-end", "0.2"],
        capsys,
    )
    assert code == 0
    assert "duration" in out and "continuous_violation" in out


def test_readme_example_runs_verbatim(tmp_path: Path, monkeypatch, capsys) -> None:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "socp" in out and "toppra-lp" in out
    assert (tmp_path / "circle_trajectory.csv").is_file()


def test_readme_starts_with_the_two_commands() -> None:
    text = (ROOT / "README.md").read_text()
    commands = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    assert commands[0].strip() == "pip install -e . && cvxtopp bench"
    assert commands[1].strip() == 'pip install -e ".[test]" && pytest'


def test_readme_command_line_example_runs_verbatim_from_any_folder(tmp_path: Path) -> None:
    import shutil
    import subprocess
    import sys

    text = (ROOT / "README.md").read_text()
    block = next(b for b in re.findall(r"```bash\n(.*?)```", text, flags=re.S) if "cvxtopp solve" in b)
    exe = shutil.which("cvxtopp")
    if exe is None:
        pytest.skip("the cvxtopp console script is not on PATH")
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", "HOME": str(tmp_path)}
    done = subprocess.run(["bash", "-e", "-c", block], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count(": optimal") == 2 and "improved-bezier on arm6/my_path" in done.stdout
    header = (tmp_path / "my_traj.csv").read_text().splitlines()[0]
    assert header.startswith("t,s,")


def readme_section(heading: str) -> str:
    """The README's text under ``## heading``, up to the next ``## `` heading."""
    text = (ROOT / "README.md").read_text()
    match = re.search(rf"^## {re.escape(heading)}[ \t]*\n(.*?)(?=^## |\Z)", text, flags=re.M | re.S)
    assert match, f"README has no section {heading!r}"
    return match.group(1)


def test_readme_using_the_result_runs_verbatim(tmp_path: Path, monkeypatch, capsys) -> None:
    blocks = re.findall(r"```python\n(.*?)```", readme_section("Using the result"), flags=re.S)
    assert len(blocks) == 2, "the section has the trajectory example and the paths example"
    trajectory_block, paths_block = blocks
    monkeypatch.chdir(tmp_path)
    exec(compile(trajectory_block, "README.md", "exec"), {})
    assert "('joint1', 'joint2')" in capsys.readouterr().out
    message = ct.RosTrajectory.from_json(tmp_path / "traj.json")
    table = np.loadtxt(tmp_path / "traj.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(message.t, table[:, 0], rtol=0, atol=1e-9)
    pytest.importorskip("toppra")  # the paths example wraps a toppra spline
    exec(compile(paths_block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "arc: T = " in out and "spline: T = " in out and out.count("certified") == 2
