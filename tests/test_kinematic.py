"""Joint velocity and acceleration limits, non-zero boundary velocities, infeasible ends (issue 5).

Oracle: toppra 0.6.10 with ``JointVelocityConstraint`` + ``JointAccelerationConstraint`` using toppra's
**Collocation** discretisation (``DiscretizationType.Collocation``: the acceleration rows hold at s_k on
(u_k, x_k)), which is our ``scheme="collocation"``; toppra's default for the acceleration constraint is
Interpolation, which is a different discrete problem. The velocity limit is a bound on x at the grid points
in both tools. Durations are compared with the same formula T = Σ 2Δ/(√b_k + √b_{k+1}).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import cli
from cvxtopp.errors import InfeasibleError, InvalidInputError

from . import tolerances as tol
from .test_friction import recheck_torques, toppra_duration

ACC = 4.0  # joint acceleration limit for arm6 [rad/s²]
N = 100


def solve(problem: ct.Problem, method: str) -> ct.Result:
    return ct.solve(problem, method, **({"reachable": False} if method == "toppra-lp" else {}))


@pytest.fixture(scope="module")
def kinematic_robot() -> ct.Robot:
    """arm6 with its URDF velocity limits, |q̈| ≤ 4 rad/s² and torque limits too large to matter."""
    return ct.Robot.arm6(torque_limits=1e6, acceleration_limits=ACC)


def kinematic_excess(problem: ct.Problem, s: np.ndarray, sd: np.ndarray) -> tuple[float, float]:
    """(velocity, acceleration) worst relative excess from (s, ṡ) alone: |q′ṡ|/v − 1 at the grid points and
    |q′a + q″b̂|/α − 1 at the constraint points (collocation)."""
    robot, path = problem.robot, problem.path
    b = sd**2
    a = np.diff(b) / (2.0 * np.diff(s))
    vel = np.abs(path.dq(s) * sd[:, None]) / robot.velocity_limits - 1.0
    acc = np.abs(path.dq(s[:-1]) * a[:, None] + path.ddq(s[:-1]) * b[:-1, None]) / robot.acceleration_limits - 1.0
    return float(vel.max()), float(acc.max())


@pytest.mark.parametrize("boundary", [(0.0, 0.0), (0.1, 0.05)])
def test_velocity_and_acceleration_limits_match_toppra(kinematic_robot, random6, boundary) -> None:
    pytest.importorskip("toppra")
    import toppra.constraint as constraint

    problem = ct.Problem(kinematic_robot, random6, N, sd_start=boundary[0], sd_end=boundary[1], scheme="collocation")
    limits = [
        constraint.JointVelocityConstraint(kinematic_robot.velocity_limits),
        constraint.JointAccelerationConstraint(
            kinematic_robot.acceleration_limits, discretization_scheme=constraint.DiscretizationType.Collocation
        ),
    ]
    reference = toppra_duration(problem, limits, *boundary)
    ra = solve(problem, "toppra-lp")
    socp = solve(problem, "socp")
    assert ra.duration == pytest.approx(reference, rel=tol.ORACLE_DURATION_REL)
    assert socp.duration <= ra.duration * (1 + tol.SOCP_LE_RA_REL)
    for result in (ra, socp):
        assert result.sd[0] == pytest.approx(boundary[0], abs=1e-12)
        assert result.sd[-1] == pytest.approx(boundary[1], abs=1e-12)
        vel, acc = kinematic_excess(problem, result.s, result.sd)
        assert vel <= tol.GRID_VIOLATION and acc <= tol.GRID_VIOLATION
        assert max(vel, acc) >= -1e-4  # a kinematic limit binds, so the check above could fail


def test_velocity_cap_is_b_upper(kinematic_robot, random6) -> None:
    """b ≤ (v_j/|q′_j|)² at every grid point, computed here from the path."""
    problem = ct.Problem(kinematic_robot, random6, 50, scheme="collocation")
    expected = np.min((kinematic_robot.velocity_limits / np.abs(random6.dq(problem.s))) ** 2, axis=1)
    np.testing.assert_allclose(problem.b_upper, np.minimum(expected, problem.b_upper.max()), rtol=1e-12)


def test_boundary_velocities_two_link(two_link, circle) -> None:
    rest = ct.Problem(two_link, circle, N, scheme="collocation")
    moving = ct.Problem(two_link, circle, N, sd_start=3.0, sd_end=2.0, scheme="collocation")
    for method in ("socp", "toppra-lp"):
        result = solve(moving, method)
        assert result.sd[0] == pytest.approx(3.0, abs=1e-12) and result.sd[-1] == pytest.approx(2.0, abs=1e-12)
        assert recheck_torques(moving, result.s, result.sd) <= tol.FRICTION_RECHECK_REL
        # starting and ending in motion is faster than from rest to rest
        assert result.duration < solve(rest, method).duration
    assert solve(moving, "socp").duration <= solve(moving, "toppra-lp").duration * (1 + tol.SOCP_LE_RA_REL)


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_unreachable_end_velocity_raises_where(two_link, circle, method: str) -> None:
    """ṡ_end = 20 (the circle's profile peaks near 4): K_{N−1} is already empty."""
    problem = ct.Problem(two_link, circle, N, sd_end=20.0, scheme="collocation")
    with pytest.raises(InfeasibleError) as info:
        solve(problem, method)
    err = info.value
    assert 0 <= err.index <= N
    assert "ṡ_end" in str(err) or "controllable" in str(err)
    if method == "toppra-lp":  # the backward pass names the stage where K became empty
        assert re.search(rf"\b{N - 1}\b", str(err)), str(err)


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_unbrakeable_start_velocity_raises_at_the_start(two_link, circle, method: str) -> None:
    problem = ct.Problem(two_link, circle, N, sd_start=20.0, scheme="collocation")
    with pytest.raises(InfeasibleError) as info:
        solve(problem, method)
    assert info.value.index == 0


def test_boundary_velocity_above_the_velocity_limit_is_invalid(kinematic_robot, random6) -> None:
    cap = float(np.sqrt(ct.Problem(kinematic_robot, random6, 20, scheme="collocation").b_upper[0]))
    with pytest.raises(InvalidInputError, match="sd_start"):
        ct.Problem(kinematic_robot, random6, 20, sd_start=1.01 * cap, scheme="collocation")


# ---------------------------------------------------------------------------------------------------- CLI
def test_cli_limit_syntax() -> None:
    urdf = ct.Robot.arm6()
    np.testing.assert_allclose(
        cli.parse_limits("--vel-limit", "x0.5", urdf.velocity_limits), 0.5 * urdf.velocity_limits
    )
    np.testing.assert_allclose(cli.parse_limits("--acc-limit", "2", urdf.acceleration_limits), np.full(6, 2.0))
    listed = cli.parse_limits("--vel-limit", "1,2,3,4,5,inf", urdf.velocity_limits)
    np.testing.assert_array_equal(listed, [1, 2, 3, 4, 5, np.inf])
    assert cli.parse_limits("--vel-limit", None, urdf.velocity_limits) is None
    with pytest.raises(InvalidInputError, match="no finite limits"):
        cli.parse_limits("--acc-limit", "x2", urdf.acceleration_limits)  # the URDF has none
    for bad in ("x0", "x-1", "xabc", "1,2"):
        with pytest.raises(InvalidInputError):
            cli.parse_limits("--vel-limit", bad, urdf.velocity_limits)


def test_cli_applies_limits_and_reports_friction_iterations(capsys) -> None:
    args = cli.make_parser().parse_args(
        ["solve", "--robot", "arm6", "--vel-limit", "x0.5", "--acc-limit", "3", "--coulomb", "1", "--viscous", "0.5"]
    )
    robot = cli.apply_limit_options(ct.Robot.arm6(), args)
    np.testing.assert_allclose(robot.velocity_limits, 0.5 * ct.Robot.arm6().velocity_limits)
    np.testing.assert_allclose(robot.acceleration_limits, np.full(6, 3.0))
    np.testing.assert_allclose(robot.coulomb, np.ones(6))
    np.testing.assert_allclose(robot.viscous, np.full(6, 0.5))

    import json

    code = cli.main(["solve", "--grid", "40", "--coulomb", "1,0.5", "--viscous", "2,1", "--json"])
    assert code == cli.EXIT_OK
    payload = json.loads(capsys.readouterr().out)
    assert payload["friction_iterations"] >= 2
    assert payload["grid_violation"] <= tol.GRID_VIOLATION


def test_friction_with_kinematic_limits_and_moving_ends(random6) -> None:
    """arm6 with its URDF velocity limits, |q̈| ≤ 4 rad/s², small Coulomb + viscous friction and ṡ ≠ 0 at both
    ends: every limit holds when recomputed from (s, ṡ), and SOCP ≤ RA."""
    arm = ct.Robot.arm6(acceleration_limits=ACC)
    robot = arm.with_limits(coulomb=0.01 * arm.torque_scale, viscous=0.02 * arm.torque_scale)
    problem = ct.Problem(robot, random6, 60, sd_start=0.05, sd_end=0.02, scheme="collocation")
    results = {
        m: ct.solve(problem, m, **({"reachable": False} if m == "toppra-lp" else {})) for m in ("socp", "toppra-lp")
    }
    for method, result in results.items():
        assert result.friction_iterations >= 2, method
        assert result.sd[0] == pytest.approx(0.05, abs=1e-12) and result.sd[-1] == pytest.approx(0.02, abs=1e-12)
        assert recheck_torques(problem, result.s, result.sd) <= tol.FRICTION_RECHECK_REL, method
        vel, acc = kinematic_excess(problem, result.s, result.sd)
        assert vel <= tol.GRID_VIOLATION and acc <= tol.GRID_VIOLATION, method
    assert results["socp"].duration <= results["toppra-lp"].duration * (1 + tol.SOCP_LE_RA_REL)
