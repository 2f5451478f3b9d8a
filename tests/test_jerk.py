"""jerk-scp: joint jerk limits by sequential convex programming on a continuous-s̈ time law.

The returned law is checked here by the test's own evaluation of q⃛ = q′s⃛ + 3q″ṡs̈ + q‴ṡ³ (written from the
law's node arrays, not with cvxtopp.jerk_law), against a closed-form minimum time, against finite differences of
the sampled trajectory, and against copp-py's copp3_socp where copp-py is installed.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import cvxtopp as ct
from cvxtopp.errors import InvalidInputError, SolverError
from cvxtopp.formulations.jerk_scp import JerkResult, JerkScpError
from cvxtopp.jerk_law import JerkLaw

from .tolerances import FINITE_DIFFERENCE, JERK_CLOSED_FORM_REL, JERK_COPP3_REL, JERK_DENSE_REL, JERK_FD_REL

CIRCLE_J = (50.0, 50.0)
ARM6_J = (200.0,) * 6


def _state(law: JerkLaw, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ṡ, s̈, s⃛) at path points s, from the law's arrays: constant s⃛ in the two end blocks, s̈ linear in s on
    the regular intervals (a point on a node is taken on the interval after it)."""
    n = law.s.shape[0] - 1
    k = np.clip(np.searchsorted(law.s, s, side="right") - 1, 0, n - 1)
    h = np.diff(law.s)[k]
    x = s - law.s[k]
    a0, a1 = law.sdd[k], law.sdd[np.minimum(k + 1, n)]
    slope = (a1 - a0) / h
    b = np.maximum(law.b[k] + 2 * a0 * x + slope * x**2, 0.0)
    sd, sdd, sddd = np.sqrt(b), a0 + slope * x, np.sqrt(b) * slope
    for block, node, r in ((k == 0, 1, x / h), (k == n - 1, n - 1, (h - x) / h)):
        hb = h[block]
        sd[block] = np.sqrt(law.b[node]) * r[block] ** (2 / 3)
        sdd[block] = law.sdd[node] * r[block] ** (1 / 3)
        sddd[block] = 6 * law.b[node] ** 1.5 / (27 * hb**2)
    return sd, sdd, sddd


def _dense_points(law: JerkLaw, path: ct.JointPath, per_interval: int = 400) -> np.ndarray:
    s = np.concatenate(
        [np.linspace(a, b, per_interval, endpoint=False) for a, b in zip(law.s[:-1], law.s[1:], strict=True)]
    )
    knots = path.breakpoints
    return np.sort(np.concatenate([s, [law.s[-1]], knots - 1e-10, knots + 1e-10]))


def _dense_excess(problem: ct.Problem, result: JerkResult) -> tuple[float, float]:
    """Largest |q⃛_j|/J_j − 1 and torque excess over τmax, at 400 points per interval and beside every knot."""
    law, path, robot = result.law, problem.path, problem.robot
    s = _dense_points(law, path)
    sd, sdd, sddd = _state(law, s)
    jerk = path.dq(s) * sddd[:, None] + 3 * path.ddq(s) * (sd * sdd)[:, None] + path.dddq(s) * (sd**3)[:, None]
    q, dq, ddq = path.q(s), path.dq(s) * sd[:, None], path.dq(s) * sdd[:, None] + path.ddq(s) * (sd**2)[:, None]
    tau = robot.inverse_dynamics(q, dq, ddq) + robot.friction_torque(dq)
    jerk_excess = float((np.abs(jerk) / result.jerk_limits - 1).max())
    torque_excess = float((np.maximum(tau - robot.torque_upper, robot.torque_lower - tau) / robot.torque_scale).max())
    return jerk_excess, torque_excess


@pytest.fixture(scope="module")
def circle() -> tuple[ct.Problem, JerkResult]:
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), grid=60)
    result = ct.solve(problem, "jerk-scp", jerk_limits=CIRCLE_J)
    assert isinstance(result, JerkResult)
    return problem, result


def test_third_derivative_matches_finite_differences() -> None:
    h = 1e-6
    for path in (ct.JointPath.two_link_circle(), ct.JointPath.random_waypoints(6, seed=3)):
        s = np.linspace(path.s_start + 0.01, path.s_end - 0.01, 23)
        s = s[np.min(np.abs(s[:, None] - path.breakpoints[None, :]), axis=1, initial=1.0) > 10 * h]
        fd = (path.ddq(s + h) - path.ddq(s - h)) / (2 * h)
        scale = max(1.0, float(np.abs(path.dddq(s)).max()))
        assert np.abs(fd - path.dddq(s)).max() <= FINITE_DIFFERENCE * scale


def test_law_duration_is_the_integral_of_one_over_sd(circle: tuple[ct.Problem, JerkResult]) -> None:
    _, result = circle
    law = result.law
    total = 0.0
    for k in range(law.s.shape[0] - 1):
        part, _ = quad(lambda s: 1.0 / _state(law, np.array([s]))[0][0], law.s[k], law.s[k + 1], limit=200)
        total += part
    assert result.duration == pytest.approx(total, rel=1e-9)
    # the node equalities of the representation hold exactly
    h = np.diff(law.s)
    assert np.allclose(law.b[2:-1] - law.b[1:-2], h[1:-1] * (law.sdd[1:-2] + law.sdd[2:-1]), rtol=1e-12, atol=1e-14)
    assert law.b[1] == pytest.approx(1.5 * h[0] * law.sdd[1], rel=1e-12)


def test_circle_keeps_jerk_and_torque_on_a_dense_check(circle: tuple[ct.Problem, JerkResult]) -> None:
    problem, result = circle
    jerk_excess, torque_excess = _dense_excess(problem, result)
    assert jerk_excess <= JERK_DENSE_REL
    assert torque_excess <= JERK_DENSE_REL
    assert jerk_excess > -1e-3  # the jerk limit binds somewhere
    assert result.feasibility == "certified" and result.scp_stop in ("converged", "rose")
    assert result.duration > ct.solve(problem, "socp").duration  # the jerk limit costs time


def test_trajectory_jerk_matches_finite_differences(circle: tuple[ct.Problem, JerkResult]) -> None:
    problem, result = circle
    dt = 1e-4
    traj = result.trajectory().sample(dt)
    assert traj.t[-1] == pytest.approx(result.duration, rel=1e-12)
    nodes = result.law.times()  # s(t) at the node times gives the nodes back
    assert np.abs(result.law.at_times(nodes) - problem.s).max() <= 1e-9 * problem.s[-1]
    assert traj.s[0] == problem.s[0] and traj.s[-1] == problem.s[-1]
    fd = (traj.ddq[2:] - traj.ddq[:-2]) / (2 * dt)
    s = traj.s[1:-1]
    sd, sdd, sddd = _state(result.law, s)
    path = problem.path
    jerk = path.dq(s) * sddd[:, None] + 3 * path.ddq(s) * (sd * sdd)[:, None] + path.dddq(s) * (sd**3)[:, None]
    # away from the nodes, where q⃛ jumps, and away from the samples before the final time
    gap = np.min(np.abs(traj.s[:, None] - result.law.s[None, :]), axis=1)
    smooth = (gap[:-2] > 0) & (gap[1:-1] > 0) & (gap[2:] > 0)
    spread = np.abs(np.diff(traj.s))
    smooth &= np.minimum.reduce([gap[:-2], gap[1:-1], gap[2:]]) > 2 * np.maximum(spread[:-1], spread[1:])
    smooth[-1] = False
    assert np.abs(fd - jerk)[smooth].max() <= JERK_FD_REL * max(CIRCLE_J)


def test_closed_form_single_joint_rest_to_rest() -> None:
    """Only joint 1 moves, D rad on a straight line, under |q⃛| ≤ J and loose torque limits: the minimum time is
    that of bang-bang jerk (+J, −J, −J, +J for T/4 each), T* = 4(D/(2J))^{1/3}."""
    distance, limit = 1.0, 10.0
    robot = ct.Robot.two_link(torque_limits=(1e3, 1e3))
    path = ct.JointPath.from_waypoints(np.array([0.0, 1.0]), np.array([[0.0, 0.5], [distance, 0.5]]))
    problem = ct.Problem(robot, path, grid=120)
    result = ct.solve(problem, "jerk-scp", jerk_limits=(limit, limit))
    best = 4 * (distance / (2 * limit)) ** (1 / 3)
    assert best * (1 - JERK_DENSE_REL) <= result.duration <= best * (1 + JERK_CLOSED_FORM_REL)
    assert _dense_excess(problem, result)[0] <= JERK_DENSE_REL


def test_arm6_keeps_every_limit_densely() -> None:
    problem = ct.Problem(ct.Robot.arm6(), ct.JointPath.random_waypoints(6, seed=1), grid=60)
    result = ct.solve(problem, "jerk-scp", jerk_limits=ARM6_J)
    jerk_excess, torque_excess = _dense_excess(problem, result)
    assert jerk_excess <= JERK_DENSE_REL and torque_excess <= JERK_DENSE_REL
    metrics = ct.evaluate(result)  # the Result goes through the project's metrics
    assert metrics.duration == result.duration and metrics.continuous_violation <= JERK_DENSE_REL


COPP3_CASES = [("two-link", "circle", CIRCLE_J)] + [("arm6", f"random:{seed}", ARM6_J) for seed in (0, 1, 2)]


@pytest.mark.parametrize(("robot_name", "path_spec", "limits"), COPP3_CASES)
def test_duration_against_copp3_socp(robot_name: str, path_spec: str, limits: tuple[float, ...]) -> None:
    pytest.importorskip("copp_py")
    from cvxtopp.bench.peer_copp3 import copp3_jerk

    robot = ct.Robot.two_link() if robot_name == "two-link" else ct.Robot.arm6()
    path = ct.JointPath.from_spec(path_spec, robot.dof)
    problem = ct.Problem(robot, path, grid=100)
    result = ct.solve(problem, "jerk-scp", jerk_limits=limits)
    peer = copp3_jerk(problem, np.asarray(limits))
    assert result.duration <= peer.duration * (1 + JERK_COPP3_REL)
    assert _dense_excess(problem, result)[0] <= JERK_DENSE_REL


def test_bad_inputs_name_their_field() -> None:
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), grid=20)
    cases = [
        ({}, "jerk_limits"),
        ({"jerk_limits": (1.0, 2.0, 3.0)}, "jerk_limits"),
        ({"jerk_limits": (-1.0, 2.0)}, "jerk_limits"),
        ({"jerk_limits": CIRCLE_J, "max_iter": 0}, "max_iter"),
    ]
    for options, field in cases:
        with pytest.raises(InvalidInputError) as info:
            ct.solve(problem, "jerk-scp", **options)
        assert info.value.field == field
    moving = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), grid=20, sd_start=0.5)
    with pytest.raises(InvalidInputError) as info:
        ct.solve(moving, "jerk-scp", jerk_limits=CIRCLE_J)
    assert info.value.field == "sd_start"
    viscous = ct.Problem(ct.Robot.two_link(viscous=(0.1, 0.1)), ct.JointPath.two_link_circle(), grid=20)
    with pytest.raises(InvalidInputError) as info:
        ct.solve(viscous, "jerk-scp", jerk_limits=CIRCLE_J)
    assert info.value.field == "viscous"
    circle = ct.JointPath.two_link_circle()

    def up_to_second(s: np.ndarray, order: int) -> np.ndarray:
        if order > 2:
            raise NotImplementedError(f"order {order}")
        return circle.evaluate(s, order)

    second_order = ct.JointPath(up_to_second, 0.0, np.pi, 2)
    with pytest.raises(InvalidInputError) as info:
        ct.solve(ct.Problem(ct.Robot.two_link(), second_order, grid=20), "jerk-scp", jerk_limits=CIRCLE_J)
    assert info.value.field == "path"


def test_no_convergence_raises_with_the_best_iterate() -> None:
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), grid=20)
    with pytest.raises(JerkScpError) as info:
        ct.solve(problem, "jerk-scp", jerk_limits=CIRCLE_J, max_iter=1)
    assert isinstance(info.value, SolverError)
    best = info.value.best
    assert best.check.passed and np.isfinite(best.duration)


def test_readme_jerk_example_runs_verbatim(capsys: pytest.CaptureFixture[str]) -> None:
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "jerk-scp" in b)
    exec(compile(block, "README.md", "exec"), {})
    duration, stop, excess = capsys.readouterr().out.split()
    assert float(duration) > 0 and stop in ("converged", "rose") and float(excess) <= JERK_DENSE_REL


def test_cli_jerk_limit(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from cvxtopp.cli import main

    args = ["solve", "--robot", "two-link", "--path", "circle", "--method", "jerk-scp", "--grid", "30"]
    assert main([*args, "--jerk-limit", "50", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["method"] == "jerk-scp" and payload["feasibility"] == "certified"
    assert payload["continuous_violation"] <= JERK_DENSE_REL and payload["torque_jump"] == 0.0
    assert main([*args, "--jerk-limit", "50,50,50"]) == 2
    assert "--jerk-limit" in capsys.readouterr().err


def test_time_scaling_scales_the_jerk_by_its_cube(circle: tuple[ct.Problem, JerkResult]) -> None:
    """ṡ → λṡ: b and s̈ by λ², s⃛ by λ³ (in the blocks and on the regular intervals), T by 1/λ."""
    from cvxtopp.jerk_law import check_law, joint_jerk

    problem, result = circle
    law, lam = result.law, 0.8
    slow = law.scaled(lam)
    k = np.arange(law.s.shape[0] - 1)
    x = 0.37 * np.diff(law.s)
    assert np.allclose(joint_jerk(problem, slow, k, x), lam**3 * joint_jerk(problem, law, k, x), rtol=1e-12, atol=0)
    assert slow.duration == pytest.approx(law.duration / lam, rel=1e-12)
    # the fast law's maxima near the limit are refined, the slow law's (far from it) only sampled
    fast, slowed = check_law(problem, law, result.jerk_limits), check_law(problem, slow, result.jerk_limits)
    assert (
        lam**3 * fast.ratio_jerk * (1 - JERK_DENSE_REL) <= slowed.ratio_jerk <= lam**3 * fast.ratio_jerk * (1 + 1e-12)
    )


def test_the_smoothers_refuse_a_jerk_law(circle: tuple[ct.Problem, JerkResult]) -> None:
    _, result = circle
    with pytest.raises(InvalidInputError) as info:
        ct.smooth(result, "bezier")
    assert info.value.field == "smoother"
    assert ct.smooth(result, "none") is result


def test_coulomb_friction_is_signed_by_the_motion_in_both_end_blocks() -> None:
    """ṡ > 0 in the last interval too, so its friction is f_c·sign(q′) as everywhere else. With the sign flipped
    there the rows were wrong by 2·f_c, the dense check slowed the whole law down, and T was 2.1359 s on this
    case instead of 1.8441 s (two-link circle, f_c = 4 N·m, N = 40, J = 2000 rad/s³)."""
    robot = ct.Robot.two_link(coulomb=(4.0, 4.0))
    problem = ct.Problem(robot, ct.JointPath.two_link_circle(), 40)
    result = ct.solve(problem, "jerk-scp", jerk_limits=(2000.0, 2000.0))
    assert result.check.passed
    assert _dense_excess(problem, result)[1] <= JERK_DENSE_REL
    assert result.duration < 1.9


def test_metrics_and_objective_of_a_jerk_law_are_the_laws(circle: tuple[ct.Problem, JerkResult]) -> None:
    """evaluate() reads the law, not its constant-s̈ stand-in: no torque step, the law's own check as the grid
    violation; solve() gives the objective (time) its value, and --json prints no NaN."""
    _, result = circle
    metrics = ct.evaluate(result)
    assert metrics.torque_jump == 0.0 and metrics.grid_violation <= JERK_DENSE_REL
    assert result.objective.value == result.duration and result.grid_violation == metrics.grid_violation
