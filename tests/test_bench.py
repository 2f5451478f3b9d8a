"""Benchmark suites, runner and report: suite files, rows vs `cvxtopp solve --json`, failures as rows,
killed runs reload, parallel = serial, peers vs our toppra-lp, the maximum velocity curve vs an LP."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import cli
from cvxtopp.bench import report, runner, suites
from cvxtopp.bench.results import PARTIAL_CSV
from cvxtopp.errors import InvalidInputError

from . import tolerances as tol

TOML_SUITE = """
name = "tiny"
description = "test suite"

[defaults]
grids = [40]
solvers = ["CLARABEL"]
smoothers = ["none"]
peers = false

[[scenario]]
name = "circle"
robot = "two-link"
path = "circle"
grids = [40, 60]
sets_at = [60]

[[scenario]]
name = "arm"
robot = "arm6"
path = "random"
seeds = [3, 4]
velocity_limits = "none"
methods = ["socp"]
"""


def _tiny(**changes) -> suites.Suite:
    base = suites.Scenario(
        "circle",
        "two-link",
        "circle",
        grids=(40,),
        methods=("socp", "toppra-lp"),
        smoothers=("none",),
        solvers=("CLARABEL",),
        peers=False,
    )
    scn = suites.replace(base, **changes) if changes else base
    return suites.Suite("tiny", (scn,))


def test_suite_file_toml_and_json_agree_and_expand_seeds(tmp_path: Path) -> None:
    import tomllib

    toml_file = tmp_path / "tiny.toml"
    toml_file.write_text(TOML_SUITE)
    json_file = tmp_path / "tiny.json"
    json_file.write_text(json.dumps(tomllib.loads(TOML_SUITE)))
    a, b = suites.load_suite(str(toml_file)), suites.load_suite(str(json_file))
    assert a.scenarios == b.scenarios
    assert [s.name for s in a.scenarios] == ["circle", "arm-s3", "arm-s4"]
    arm = a.scenarios[1]
    assert arm.path == "random:3" and arm.grids == (40,) and arm.methods == ("socp",)
    assert arm.velocity_limits == "none" and arm.peers is False
    assert a.scenarios[0].grids == (40, 60) and a.scenarios[0].sets_at == (60,)


def test_suite_file_errors_name_the_valid_keys(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[[scenario]]\nname = "x"\nrobot = "two-link"\npath = "circle"\ngridz = [3]\n')
    with pytest.raises(InvalidInputError, match="valid: .*grids"):
        suites.load_suite(str(bad))
    with pytest.raises(InvalidInputError, match="not a built-in suite"):
        suites.load_suite(str(tmp_path / "missing.toml"))
    with pytest.raises(InvalidInputError, match="valid: socp"):
        suites.Scenario("x", "two-link", "circle", methods=("nope",))


def test_default_suite_contents() -> None:
    suite = suites.builtin_suites()["default"]
    by_name = {s.name: s for s in suite.scenarios}
    assert by_name["circle"].grids == (100, 250, 500, 1000, 2000)
    fric = by_name["circle-friction"]
    assert fric.coulomb == (1.0, 0.5) and fric.viscous == (2.0, 1.0)
    randoms = [s for s in suite.scenarios if s.robot == "arm6" and s.velocity_limits == "none"]
    assert len({s.path for s in randoms}) >= 5
    assert {"erd:ur5", "erd:panda"} <= {s.robot for s in suite.scenarios}
    for scn in suite.scenarios:  # every method × smoother of the issue is planned
        assert set(scn.methods) == {"socp", "toppra-lp", "smooth-socp"}
        assert set(scn.smoothers) == {"none", "bezier", "improved-bezier"}


def test_bench_row_equals_cli_solve_json(tmp_path: Path, capsys) -> None:
    frame, _ = runner.run_suite(_tiny(), tmp_path, peers=False, progress=False, warm=False)
    for method in ("socp", "toppra-lp"):
        row = frame[(frame["method"] == method) & (frame["smoother"] == "none")].iloc[0]
        code = cli.main(
            [
                "solve",
                "--robot",
                "two-link",
                "--path",
                "circle",
                "--grid",
                "40",
                "--method",
                method,
                "--json",
                "--accept-inaccurate",
            ]
        )
        assert code == 0
        payload = json.loads(capsys.readouterr().out)
        assert row["status"] == payload["status"]
        assert row["iterations"] == payload["iterations"]  # the same LPs (no reachable sets by default)
        for key in ("duration", "torque_jump", "torque_rate", "grid_violation", "continuous_violation"):
            assert row[key] == pytest.approx(payload[key], rel=tol.BENCH_VS_CLI_REL, abs=1e-15), key


def test_failure_becomes_a_row_and_the_suite_goes_on(tmp_path: Path) -> None:
    weak = suites.Scenario(
        "weak",
        "two-link",
        "circle",
        grids=(30,),
        torque_scale=0.01,
        methods=("socp", "toppra-lp"),
        smoothers=("none",),
        solvers=("CLARABEL",),
        peers=False,
    )
    fine = suites.replace(weak, name="fine", torque_scale=1.0)
    frame, _ = runner.run_suite(suites.Suite("f", (weak, fine)), tmp_path, peers=False, progress=False, warm=False)
    bad = frame[frame["scenario"] == "weak"]
    assert len(bad) == len(runner.plan_unit(weak, 30, runner.capabilities(False))) >= 2
    assert set(bad["status"]) <= {"infeasible", "solver_error"} and bad["error"].str.len().min() > 0
    assert bad["duration"].isna().all()
    good = frame[frame["scenario"] == "fine"]
    assert set(good["status"]) == {"optimal"} and (good["duration"] > 1.0).all()


def test_killed_run_keeps_its_rows_and_they_reload(tmp_path: Path) -> None:
    suite_file = tmp_path / "slow.toml"
    suite_file.write_text(
        '[defaults]\nsmoothers = ["none"]\nsolvers = ["CLARABEL"]\npeers = false\nmethods = ["socp", "toppra-lp"]\n'
        '[[scenario]]\nname = "circle"\nrobot = "two-link"\npath = "circle"\n'
        "grids = [30, 40, 50, 60, 70, 80, 90, 100, 1000, 5000, 20000, 50000]\n"  # the tail keeps it busy
    )
    out = tmp_path / "out"
    csv_path = out / PARTIAL_CSV  # a run in progress writes here; results.csv only when it has finished
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cvxtopp.cli", "bench", "--suite", str(suite_file), "--out", str(out), "--no-peers"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if csv_path.is_file() and csv_path.read_text().count("\n") >= 5:  # header + 4 rows
                break
            time.sleep(0.2)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    # a kill in the middle of a line leaves a partial line: simulate it on top of what was written
    with open(csv_path, "a") as fh:
        fh.write("circle,two-link,circ")
    frame = runner.load_rows(csv_path)
    assert 4 <= len(frame) < 36  # 12 grids × up to 3 runs: not all of them
    assert list(frame.columns[: len(runner.COLUMNS)]) == list(runner.COLUMNS)
    assert set(frame["status"]) == {"optimal"}
    assert frame["duration"].between(1.4, 1.6).all()
    assert not (out / "README.md").exists() and not (out / runner.RESULTS_CSV).exists()
    readme = report.rebuild_report(csv_path)  # the report rebuilds from the survivors, solving nothing
    assert readme.is_file() and "## Findings" in readme.read_text()


def test_report_files_and_parallel_equals_serial(tmp_path: Path) -> None:
    suite = suites.Suite(
        "t",
        (
            suites.Scenario(
                "circle",
                "two-link",
                "circle",
                grids=(40, 80),
                sets_at=(80,),
                methods=("socp", "toppra-lp"),
                smoothers=("none",),
                solvers=("CLARABEL",),
                peers=False,
            ),
        ),
    )
    serial, _ = runner.run_suite(suite, tmp_path / "a", peers=False, progress=False, warm=False)
    parallel, _ = runner.run_suite(suite, tmp_path / "b", peers=False, jobs=2, progress=False, warm=False)
    key = ["scenario", "N", "method", "smoother", "solver"]
    a, b = serial.sort_values(key).reset_index(drop=True), parallel.sort_values(key).reset_index(drop=True)
    assert a[key].equals(b[key])
    np.testing.assert_allclose(a["duration"], b["duration"], rtol=1e-12)
    report.write_run_info(tmp_path / "a", suite, ["a notice"], wall_time_s=1.0, jobs=1)
    readme = report.rebuild_report(tmp_path / "a" / runner.RESULTS_CSV)
    text = readme.read_text()
    pngs = sorted(p.name for p in (tmp_path / "a" / "figures").glob("*.png"))
    assert {"fig06_phase_plane.png", "fig07_sdd.png", "fig08_torques.png", "runtime_vs_n.png"} <= set(pngs)
    for name in pngs:
        assert f"figures/{name}" in text
    assert "a notice" in text and "| cvxpy |" in text and "1.4788" in text
    assert runner.load_rows(tmp_path / "a" / runner.RESULTS_CSV)["duration"].tolist() == serial["duration"].tolist()
    # `cvxtopp report --from CSV --out DIR` writes the same report elsewhere, from the saved rows alone
    assert cli.main(["report", "--from", str(tmp_path / "a" / runner.RESULTS_CSV), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "README.md").read_text() == text


def test_peers_match_our_toppra_lp(tmp_path: Path) -> None:
    """toppra (seidel, collocation) solves the same discrete problem as our toppra-lp in the collocation
    scheme; the peers are grid-feasible only, and the report's rows say so."""
    caps = runner.capabilities(True)
    if "toppra" not in caps.peers:
        pytest.skip("toppra not installed")
    scn = suites.Scenario(
        "circle",
        "two-link",
        "circle",
        grids=(60,),
        scheme="collocation",
        methods=("socp", "toppra-lp"),
        smoothers=("none",),
        solvers=("CLARABEL",),
    )
    rows = {(r["method"], r["solver"]): r for r in runner.run_unit(scn, 100, caps)}
    ours, peer = rows[("toppra-lp", "CLARABEL")], rows[("toppra", "external")]
    assert peer["external"] and peer["status"] == "optimal"
    assert abs(peer["duration"] / ours["duration"] - 1) <= tol.ORACLE_DURATION_REL
    assert peer["feasibility"] == ours["feasibility"] == "grid-only"
    if ("toppra-interp", "external") in rows:  # toppra's Interpolation scheme: O(Δ²) between grid points
        interp = rows[("toppra-interp", "external")]
        assert interp["continuous_violation"] < 0.1 * peer["continuous_violation"]
    if ("copp-copp2-socp", "external") in rows:  # copp's SOCP optimum ≤ its own reachability profile
        socp, ra = rows[("copp-copp2-socp", "external")], rows[("copp-topp2-ra", "external")]
        assert socp["duration"] <= ra["duration"] * (1 + tol.SOCP_LE_RA_REL)
        assert socp["grid_violation"] <= tol.GRID_VIOLATION  # stricter rows ⇒ feasible for ours


def test_maximum_velocity_curve_matches_pointwise_lp(two_link, circle) -> None:
    from scipy.optimize import linprog

    problem = ct.Problem(two_link, circle, 20, scheme="collocation")
    mvc = report.maximum_velocity_curve(problem)
    rows = problem.rows
    for k in range(problem.N):
        F, G = rows.F[k], rows.G[k]
        A = np.vstack([np.column_stack([F, G]), -np.column_stack([F, G])])
        ub = np.concatenate([rows.hi[k], -rows.lo[k]])
        lp = linprog([0.0, -1.0], A_ub=A, b_ub=ub, bounds=[(None, None), (0.0, problem.b_upper[k])], method="highs")
        assert lp.status == 0
        assert mvc[k] == pytest.approx(lp.x[1], rel=tol.MVC_VS_LP_REL)


def test_fit_slope_recovers_a_power_law() -> None:
    n = np.array([100.0, 250.0, 500.0, 1000.0])
    assert report.fit_slope(n, 3e-4 * n**1.5) == pytest.approx(1.5, abs=1e-12)
    assert np.isnan(report.fit_slope(n[:1], n[:1]))


@pytest.mark.parametrize("name", ["default", "quick"])
def test_benchmark_files_equal_the_builtin_suites(name: str) -> None:
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.toml"
    assert suites.load_suite(str(path)).scenarios == suites.builtin_suites()[name].scenarios


def test_missing_extras_are_skipped_with_one_line_notices(tmp_path: Path, monkeypatch) -> None:
    for module in {module for module, _ in runner.PEERS.values()}:
        monkeypatch.setitem(sys.modules, module, None)  # neither toppra nor copp-py imports
    caps = dataclasses.replace(runner.capabilities(), erd_root=None)  # and no example-robot-data
    assert caps.peers == ()
    circle = _tiny().scenarios[0]
    ur5 = suites.Scenario("ur5-s1", "erd:ur5", "random:1", grids=(40,), smoothers=("none",), solvers=("CLARABEL",))
    suite = suites.Suite("x", (circle, ur5))
    frame, notices = runner.run_suite(suite, tmp_path, progress=False, warm=False, caps=caps)
    assert set(frame["scenario"]) == {"circle"} and not frame["external"].any()
    assert any(n.startswith("skipped scenario ur5-s1: example-robot-data is not installed") for n in notices)
    for peer in runner.PEERS:
        assert any(n.startswith(f"skipped peer {peer}:") for n in notices)
    assert all("\n" not in n for n in notices)


def test_report_from_a_run_killed_before_its_first_row(tmp_path: Path) -> None:
    (tmp_path / runner.RESULTS_CSV).write_text(",".join(runner.COLUMNS) + "\n")
    text = report.rebuild_report(tmp_path / runner.RESULTS_CSV).read_text()
    assert "- 0 runs: 0 optimal, 0 inaccurate" in text


def test_example_robot_data_arms_load_with_urdf_limits() -> None:
    if suites._erd_root() is None:
        pytest.skip("example-robot-data not installed")
    expected = {"ur5": (6, [150, 150, 150, 28, 28, 28]), "panda": (7, [87, 87, 87, 87, 12, 12, 12])}
    for name, (dof, effort) in expected.items():
        scn = suites.Scenario(name, f"erd:{name}", "random:1", velocity_limits="robot")
        robot = suites.build_robot(scn)
        assert robot.dof == dof
        np.testing.assert_array_equal(robot.torque_upper, effort)
        assert np.isfinite(robot.velocity_limits).all() and not robot.has_viscous
        q = suites.build_path(scn, robot).q(np.linspace(0, 1, 201))
        lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
        assert (q.min(axis=0) >= lo - 0.2).all() and (q.max(axis=0) <= hi + 0.2).all()  # spline overshoot only


def test_library_warnings_go_to_the_notices_not_the_terminal(tmp_path: Path, monkeypatch, caplog) -> None:
    import logging

    from cvxtopp.bench import executors

    real = executors.run_unit

    def noisy(scn, N, *args, **kwargs):
        for _ in range(2):
            logging.getLogger("cvxtopp.api").warning("solver said %s", "almost")
        return real(scn, N, *args, **kwargs)

    monkeypatch.setattr(executors, "run_unit", noisy)
    scn = suites.Scenario(
        "c", "two-link", "circle", grids=(30,), methods=("socp",), smoothers=("none",), solvers=("CLARABEL",)
    )
    frame, notices = runner.run_suite(suites.Suite("w", (scn,)), tmp_path, peers=False, progress=False, warm=False)
    assert set(frame["status"]) == {"optimal"}
    assert "warning during the run: c N=30: cvxtopp.api: solver said almost (2×)" in notices
    assert "solver said" not in caplog.text  # nothing reached the root logger's handlers (the terminal)
    logging.getLogger("cvxtopp.api").warning("after the run")  # the capture ends with the run
    assert "after the run" in caplog.text


def test_repeat_keeps_the_fastest_run_with_the_same_result(tmp_path: Path, monkeypatch) -> None:
    calls: list[float] = []
    from cvxtopp.bench import unit

    real = unit._best_of

    def counting(repeat, run):
        def timed():
            res = run()
            calls.append(res.timings.total_s)
            return res

        return real(repeat, timed)

    monkeypatch.setattr(unit, "_best_of", counting)
    scn = suites.Scenario(
        "c", "two-link", "circle", grids=(30,), methods=("socp",), smoothers=("none",), solvers=("CLARABEL",)
    )
    once, _ = runner.run_suite(suites.Suite("r", (scn,)), tmp_path / "a", peers=False, progress=False, warm=False)
    calls.clear()
    best, _ = runner.run_suite(
        suites.Suite("r", (scn,)), tmp_path / "b", peers=False, progress=False, warm=False, repeat=3
    )
    assert len(calls) == 3 * len(best)
    assert best["duration"].tolist() == once["duration"].tolist()
    np.testing.assert_allclose(best["total_time_s"].iloc[0], min(calls[:3]), rtol=1e-12)
    assert cli.main(["bench", "--quick", "--repeat", "0", "--out", str(tmp_path / "c")]) == 2
