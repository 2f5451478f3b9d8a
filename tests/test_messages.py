"""The unclear messages of issue 16: each case names its cause and its field, through the API and the CLI.

* Coulomb friction beyond the torque limit is named as friction, not as gravity;
* magnitudes that make the problem meaningless (viscous 1e300, torque scale 1e-300, velocity limit 1e-300,
  Coulomb 1e300) are refused before any solver runs, naming the field (the CLI: its option);
* an inaccurate result says what is exceeded, by how much, against which tolerance, and what to do.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import cli
from cvxtopp.api import inaccuracy, remedy
from cvxtopp.wellposed import MAX_DURATION, MAX_LIMIT_RATIO

N_SMALL = 40


def _circle(robot: ct.Robot, n: int = N_SMALL) -> ct.Problem:
    return ct.Problem(robot, ct.JointPath.from_spec("circle", 2), n)


def _one_error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = cli.main(["solve", "--grid", "30", *argv])
    _, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == cli.EXIT_INPUT, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("cvxtopp: error: ")
    return lines[0]


# ---------------------------------------------------------------------------------- friction, not gravity
def test_coulomb_beyond_the_limit_is_named_friction_not_gravity() -> None:
    problem = _circle(ct.Robot.two_link(coulomb=30.0))
    with pytest.raises(ct.InfeasibleError) as info:
        ct.solve(problem)
    text = str(info.value)
    diag = info.value.diagnosis  # type: ignore[attr-defined]
    assert diag.gravity_excess == 0.0 and diag.hold_excess > 0  # gravity alone holds; with f_c it does not
    assert abs(diag.gravity + diag.friction) > abs(diag.torque_limit)
    assert "Coulomb friction f_c=30 N·m of joint 1" in text
    assert "exceeds the torque limit 20 N·m" in text and "cannot move" in text
    assert "against gravity" not in text


def test_gravity_alone_is_still_named_gravity() -> None:
    robot = ct.Robot.two_link(torque_limits=(1.0, 0.5), coulomb=0.1)
    with pytest.raises(ct.InfeasibleError) as info:
        ct.solve(_circle(robot))
    assert info.value.diagnosis.gravity_excess > 0  # type: ignore[attr-defined]
    assert "too small to hold the robot against gravity" in str(info.value)
    assert "Coulomb" not in str(info.value)


def test_cli_coulomb_30_names_friction_and_the_option(capsys: pytest.CaptureFixture[str]) -> None:
    line = _one_error_line(capsys, ["--coulomb", "30"])
    assert "Coulomb friction f_c=30 N·m of joint 1" in line and "--coulomb" in line
    assert "against gravity" not in line


# ---------------------------------------------------------------------------------- meaningless magnitudes
@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"viscous": 1e300}, "viscous"),
        ({"coulomb": 1e300}, "coulomb"),
        ({"velocity_limits": 1e-300}, "velocity_limits"),
        ({"velocity_limits": 1e-160}, "velocity_limits"),  # b = ṡ² does not underflow, the duration is 3e160 s
        ({"torque_limits": [[-20e-300, 20e-300], [-10e-300, 10e-300]]}, "torque_limits"),
    ],
)
def test_meaningless_magnitudes_are_refused_naming_the_field(change: dict, field: str) -> None:
    problem = _circle(ct.Robot.two_link().with_limits(**change))
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(problem, "toppra-lp")
    assert info.value.field == field
    text = str(info.value)
    assert text.startswith(f"{field}=")
    assert f"{MAX_DURATION:.0e} s" in text or f"{MAX_LIMIT_RATIO:.0e}·τmax" in text


def test_magnitudes_below_the_bounds_still_solve() -> None:
    """A slow robot (velocity limit 1e-6 rad/s: about 3e6 s) and a weak one (f_c = 1 N·m) are solved."""
    robot = ct.Robot.two_link(coulomb=1.0).with_limits(velocity_limits=1e-6)
    result = ct.solve(_circle(robot, 20), "toppra-lp", certify=False)
    assert 1e6 < result.duration < MAX_DURATION


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--viscous", "1e300"], ("--viscous='1e300'", "(API: viscous)", "not finite")),
        (["--torque-scale", "1e-300"], ("--torque-scale=1e-300", "(API: torque_limits)", "against gravity")),
        (["--vel-limit", "1e-300"], ("--vel-limit='1e-300'", "(API: velocity_limits)", "not finite")),
        (["--vel-limit", "1e-160"], ("--vel-limit='1e-160'", "(API: velocity_limits)")),  # was an OverflowError
        (["--coulomb", "1e300"], ("--coulomb='1e300'", "(API: coulomb)", "cannot move")),
        (["--coulomb", "inf"], ("coulomb=", "finite")),  # refused by the Robot already
    ],
)
def test_cli_meaningless_magnitudes_name_the_option(
    capsys: pytest.CaptureFixture[str], argv: list[str], needles: tuple[str, ...]
) -> None:
    line = _one_error_line(capsys, argv)
    for needle in needles:
        assert needle in line, line


# ---------------------------------------------------------------------------------- inaccurate results
def test_inaccuracy_says_what_is_exceeded_by_how_much_and_the_remedy() -> None:
    result = ct.solve(_circle(ct.Robot.two_link(), 20), "toppra-lp", certify=False)
    faster = dataclasses.replace(result.profile, b=result.profile.b * 1.01)
    text = inaccuracy(dataclasses.replace(result, profile=faster, solver_status="solved"))
    assert text.startswith("the solver said 'solved', but the profile exceeds the ")
    assert "limit of joint" in text and "tolerance 1e-06" in text
    excess = float(text.split(" by ")[1].split()[0])
    assert 1e-4 < excess < 0.1
    sloppy = dataclasses.replace(result, profile=faster, solver="SCS", solver_status="solved")
    assert remedy(sloppy) == "use the solver CLARABEL or tighten SCS's tolerances (solver_options eps_abs, eps_rel)"
    assert remedy(dataclasses.replace(sloppy, solver="CLARABEL")).startswith("tighten CLARABEL's tolerances")


def test_cli_inaccurate_line_names_the_excess_and_the_settings(capsys, monkeypatch) -> None:
    """The final line of an inaccurate solve: what was exceeded, the tolerance, and the options that help."""
    import cvxtopp.api

    real = cvxtopp.api.solve

    def sloppy(problem, method="socp", solver=None, **kwargs):
        result = real(problem, method, solver, **kwargs)
        faster = dataclasses.replace(result.profile, b=result.profile.b * 1.01)
        return dataclasses.replace(result, profile=faster, status="inaccurate", solver="SCS", solver_status="solved")

    monkeypatch.setattr(cvxtopp.api, "solve", sloppy)
    code = cli.main(["solve", "--grid", "20", "--no-certify", "--method", "toppra-lp"])
    _, err = capsys.readouterr()
    assert code == cli.EXIT_INACCURATE
    line = err.strip().splitlines()[-1]
    assert line.startswith("cvxtopp: inaccurate result: the solver said 'solved', but the profile exceeds the ")
    assert "tolerance 1e-06" in line and "--solver CLARABEL" in line
    assert "--setting solver_options.eps_abs=1e-9" in line and "--accept-inaccurate" in line


def test_cli_almost_solved_does_not_suggest_tighter_tolerances(capsys) -> None:
    """Clarabel's "AlmostSolved" under tolerances it cannot meet: the line says so, and only offers to accept it."""
    hard = [f"solver_options.{name}=1e-16" for name in ("tol_feas", "tol_gap_abs", "tol_gap_rel")]
    argv = ["solve", "--grid", "20", "--no-certify"]
    for item in [*hard, "solver_options.max_iter=60"]:
        argv += ["--setting", item]
    code = cli.main(argv)
    _, err = capsys.readouterr()
    assert code == cli.EXIT_INACCURATE
    line = err.strip().splitlines()[-1]
    assert line == (
        "cvxtopp: inaccurate result: the solver said 'AlmostSolved': its solution meets only the solver's reduced"
        " ('almost solved') tolerances; pass --accept-inaccurate to accept it"
    )


def test_worst_grid_violation_of_a_solved_profile_is_within_the_tolerance() -> None:
    from cvxtopp.metrics import grid_violation, worst_grid_violation

    result = ct.solve(_circle(ct.Robot.two_link(), 20), "toppra-lp", certify=False)
    excess, _, _, _ = worst_grid_violation(result.problem, result.profile)
    assert excess == grid_violation(result.problem, result.profile) <= 1e-6
    assert np.isfinite(result.duration)


def test_an_interior_row_is_named_by_its_limit_and_joint() -> None:
    """Just above the uncertified threshold (0.604562 on this grid) the certified problem is infeasible at an
    interior point; the message names its torque limit and joint, not "the interior limit of some joint"."""
    base = ct.Robot.two_link()
    scale = 0.6045626972039428
    robot = base.with_limits(torque_limits=np.stack([base.torque_lower * scale, base.torque_upper * scale], axis=1))
    with pytest.raises(ct.InfeasibleError) as info:
        ct.solve(_circle(robot, 100))
    assert info.value.joint == 0
    assert "interior" not in str(info.value) and "joint 1" in str(info.value)


def test_a_solved_profile_beyond_the_limits_of_an_infeasible_problem_is_infeasible() -> None:
    """Past the edge of feasibility a solver may say "solved" beyond its tolerances: the exact diagnosis of the
    same rows decides, so socp raises the InfeasibleError toppra-lp raises (and stays "inaccurate" otherwise)."""
    from cvxtopp.api import _raise_if_infeasible

    result = ct.solve(_circle(ct.Robot.two_link(), 20), "toppra-lp", certify=False)
    _raise_if_infeasible(result, 1e-3)  # a feasible problem: no error, the caller marks it inaccurate
    weak = _circle(ct.Robot.two_link(torque_limits=(1.0, 0.5)), 20)
    with pytest.raises(ct.InfeasibleError) as info:
        _raise_if_infeasible(dataclasses.replace(result, problem=weak), 1e-3)
    assert "but the limits are exceeded by 0.001" in str(info.value) and "against gravity" in str(info.value)
    sticky = _circle(ct.Robot.two_link(torque_limits=(1.0, 0.5), viscous=0.1), 20)
    _raise_if_infeasible(dataclasses.replace(result, problem=sticky), 1e-3)  # viscous: not conclusive


def test_at_the_edge_of_feasibility_the_methods_agree_or_the_socp_says_inaccurate() -> None:
    """docs/tolerances.md, "At the edge of feasibility": 1e-8 of the limits on either side of t* (two-link circle,
    N = 1000, certified) both methods raise InfeasibleError below, and above toppra-lp's exact stage LPs give a
    duration that falls as the limits grow; an SOCP result that undercuts it by more than the grid tolerance is
    never called optimal (the duration there is determined only to κ·ε, a few per cent)."""
    t_star = 0.6039600387134387 / (1 - 1e-8)
    base = ct.Robot.two_link()

    def at(delta: float) -> ct.Problem:
        scale = t_star * (1 + delta)
        limits = np.stack([base.torque_lower * scale, base.torque_upper * scale], axis=1)
        return _circle(base.with_limits(torque_limits=limits), 1000)

    below = at(-1e-8)
    for method, solver in (("toppra-lp", "exact"), ("socp", None)):
        with pytest.raises(ct.InfeasibleError):
            ct.solve(below, method, solver)
    durations = [ct.solve(at(d), "toppra-lp", "exact").duration for d in (1e-8, 2e-8, 1e-7)]
    assert durations[0] > durations[1] > durations[2]
    socp = ct.solve(at(1e-8), "socp")
    assert socp.status == "inaccurate" or socp.duration >= durations[0] * (1 - 1e-6)
