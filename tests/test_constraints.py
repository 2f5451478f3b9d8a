"""Constraints beyond the joint limits (issue 15): the end-effector speed of a frame and user rows.

The end-effector speed is checked independently of cvxtopp: pinocchio's ``getFrameVelocity`` from the q, q̇ of
the sampled trajectory (cvxtopp's rows and dense check use ``computeFrameJacobian``).
"""

from __future__ import annotations

import dataclasses
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import cvxtopp as ct
from cvxtopp.bench import suites
from cvxtopp.bench.scenario import Scenario
from cvxtopp.cli import EXIT_INPUT, main
from cvxtopp.feasibility import dense_check
from cvxtopp.formulations import registry
from cvxtopp.metrics import ee_speed_ratios

from . import tolerances as tol
from .models import unaligned_chain

BINDS = tol.EE_SPEED_BINDS
SAME_ROWS_REL = tol.USER_ROW_SAME_REL


def _ur5() -> tuple[ct.Robot, ct.JointPath]:
    if suites._erd_root() is None:
        pytest.skip("example-robot-data not installed")
    robot = suites._erd_robot("ur5")
    return robot, suites.build_path(Scenario("ee", "erd:ur5", "random:1"), robot)


def _arm6() -> tuple[ct.Robot, ct.JointPath]:
    return ct.Robot.arm6(), ct.JointPath.random_waypoints(6, seed=1)


def sampled_ee_speed(result: ct.Result, frame: str, dt: float = 1e-3) -> np.ndarray:
    """‖v‖ of ``frame``'s origin at the trajectory's samples, by pinocchio's forward kinematics [m/s]."""
    traj = result.trajectory().sample(dt)
    model = result.problem.robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    out = np.empty(traj.t.shape[0])
    for i in range(out.size):
        pin.forwardKinematics(model, data, traj.q[i], traj.dq[i])
        pin.updateFramePlacements(model, data)
        out[i] = np.linalg.norm(pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear)
    return out


@pytest.mark.parametrize("robot_path, frame, limit", [(_ur5, "tool0", 0.5), (_arm6, "wrist_3_link", 0.5)])
@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_ee_speed_holds_in_continuous_time_and_binds(robot_path, frame: str, limit: float, method: str) -> None:
    robot, path = robot_path()
    free = ct.solve(ct.Problem(robot, path, 150), method)
    problem = ct.Problem(robot, path, 150, constraints=(ct.CartesianSpeed(frame, limit),))
    result = ct.solve(problem, method)
    assert result.feasibility == "certified" and result.continuous_excess <= tol.CONTINUOUS_LIMIT
    check = dense_check(result.problem, result.profile)
    assert check.worst_of("ee-speed") <= tol.CONTINUOUS_LIMIT
    speed = sampled_ee_speed(result, frame)
    assert speed.max() <= limit * (1 + tol.CONTINUOUS_LIMIT)
    assert speed.max() >= limit * (1 - BINDS)  # the limit binds somewhere
    assert result.duration > free.duration * (1 + 1e-3)  # and costs time
    (ratio,) = ee_speed_ratios(result.problem, result.profile)
    assert speed.max() / limit == pytest.approx(ratio, abs=tol.CONTINUOUS_LIMIT)  # both find the same peak


def _torque_row(robot: ct.Robot, joint: int, limit: float, viscous: float = 0.0):
    """The torque limit |τ_joint + K_v q̇_joint| ≤ limit as user rows, from cvxtopp's own RNEA."""

    def rows(s, q, dq, ddq):
        zero = np.zeros_like(q)
        g = robot.inverse_dynamics(q, zero, zero)[:, joint]
        m = robot.inverse_dynamics(q, zero, dq)[:, joint] - g
        c = robot.inverse_dynamics(q, dq, ddq)[:, joint] - g
        return m, c, viscous * dq[:, joint], -limit - g, limit - g

    return rows


@pytest.mark.parametrize(
    "method, solver, settings",
    [("socp", None, {}), ("socp", None, {"socp_backend": "cvxpy"}), ("toppra-lp", None, {}),
     ("toppra-lp", "exact", {}), ("toppra-lp", None, {"direct": False})],
)  # fmt: skip
def test_a_user_row_equals_the_builtin_limit_it_restates(method: str, solver, settings) -> None:
    robot, path = _arm6()
    limit = 0.6 * robot.torque_upper[0]
    tight = robot.with_limits(torque_limits=np.r_[limit, robot.torque_upper[1:]])
    row = ct.UserRows(_torque_row(robot, 0, limit), "tau1", scale=limit)
    user = ct.solve(ct.Problem(robot, path, 200, constraints=(row,)), method, solver, settings=settings, certify=False)
    builtin = ct.solve(ct.Problem(tight, path, 200), method, solver, settings=settings, certify=False)
    assert user.duration == pytest.approx(builtin.duration, rel=SAME_ROWS_REL)
    assert user.duration > ct.solve(ct.Problem(robot, path, 200), method, solver, certify=False).duration


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_user_rows_are_certified_between_grid_points(method: str) -> None:
    robot, path = _arm6()
    limit = 0.6 * robot.torque_upper[0]
    row = ct.UserRows(_torque_row(robot, 0, limit), "tau1", scale=limit)
    problem = ct.Problem(robot, path, 150, constraints=(row,))
    result = ct.solve(problem, method)
    assert result.feasibility == "certified"
    check = dense_check(result.problem, result.profile)
    assert check.worst_of("user") <= tol.CONTINUOUS_LIMIT
    assert check.excess[:, [c for c, (kind, _) in enumerate(check.channels) if kind == "user"]].max() > -1e-4
    assert len(result.problem.interior)  # the certificate needed interior rows
    # the torque recomputed by pinocchio on the samples keeps the tighter limit
    traj = result.trajectory().sample(1e-3)
    assert np.abs(traj.tau[:, 0]).max() <= limit * (1 + tol.CONTINUOUS_LIMIT)
    # the certified user row and the certified built-in limit agree: the same switches refine the grid (a user
    # row's jump counts against its scale), the same exchange rounds follow
    tight = robot.with_limits(torque_limits=np.r_[limit, robot.torque_upper[1:]])
    builtin = ct.solve(ct.Problem(tight, path, 150), method)
    assert builtin.feasibility == "certified" and np.array_equal(result.s, builtin.s)
    assert result.duration == pytest.approx(builtin.duration, rel=SAME_ROWS_REL)


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_a_user_row_with_a_root_term_equals_the_builtin_viscous_torque_row(method: str) -> None:
    """H·√b = K_v q′·ṡ: the convex–concave iterations (socp) and linearised passes (toppra-lp) of viscous
    friction solve the user row exactly as the robot's own torque row with that friction."""
    robot, path = _arm6()
    limit, kv = 0.6 * robot.torque_upper[0], 2.0
    row = ct.UserRows(_torque_row(robot, 0, limit, viscous=kv), "tau1", scale=limit)
    tight = robot.with_limits(torque_limits=np.r_[limit, robot.torque_upper[1:]], viscous=np.r_[kv, np.zeros(5)])
    user = ct.solve(ct.Problem(robot, path, 100, constraints=(row,)), method, certify=False)
    builtin = ct.solve(ct.Problem(tight, path, 100), method, certify=False)
    assert user.friction_iterations >= 2  # the iterations ran
    assert user.duration == pytest.approx(builtin.duration, rel=SAME_ROWS_REL)
    assert ct.evaluate(user).grid_violation <= tol.GRID_VIOLATION


def test_user_rows_follow_the_path_coordinate_normalisation() -> None:
    """A row b ≤ c written for s ∈ [0, 1], and the same row for s' = 1000·s (b' = 1e6·b), solved on s/λ."""
    robot = ct.Robot.two_link()
    q = np.array([[0.0, 0.2], [0.4, 0.5], [0.9, 0.3], [1.2, 0.9]])
    cap = 0.3

    def bound(scale: float):
        def rows(s, q, dq, ddq):
            one = np.ones((s.shape[0], 1))
            return 0 * one, one, -np.inf * one, (cap * scale) ** 2 * one

        return rows

    durations = []
    for scale in (1.0, 1e3):
        path = ct.JointPath.from_waypoints(np.linspace(0.0, scale, 4), q)
        problem = ct.Problem(robot, path, 100, constraints=(ct.UserRows(bound(scale), "sd", scale=scale**2),))
        result = ct.solve(problem, "toppra-lp", "exact", certify=False)
        durations.append(result.duration)
        if scale != 1.0:
            assert "path_rescale" in result.settings
        assert result.sd.max() <= cap * scale * (1 + 1e-9)
    assert durations[1] == pytest.approx(durations[0], rel=1e-9)


def test_smoothers_and_smooth_socp_keep_the_ee_speed_and_user_rows() -> None:
    robot, path = _arm6()
    limit, torque = 0.5, 0.6 * robot.torque_upper[0]
    row = ct.UserRows(_torque_row(robot, 0, torque), "tau1", scale=torque)
    problem = ct.Problem(robot, path, 100, constraints=(ct.CartesianSpeed("wrist_3_link", limit), row))
    base = ct.solve(problem, "toppra-lp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        smoothed = ct.smooth(base, "improved-bezier")
    jumpy = ct.solve(problem, "smooth-socp", max_jump=0.5)
    for result in (smoothed, jumpy):
        assert result.feasibility == "certified"
        assert sampled_ee_speed(result, "wrist_3_link").max() <= limit * (1 + tol.CONTINUOUS_LIMIT)
        tau = result.trajectory().sample(1e-3).tau[:, 0]
        assert np.abs(tau).max() <= torque * (1 + tol.CONTINUOUS_LIMIT)


def test_a_method_without_the_capability_refuses(monkeypatch) -> None:
    robot, path = _arm6()
    spec = registry.get_method("toppra-lp")
    lacking = dataclasses.replace(
        spec, name="joints-only", capabilities=dataclasses.replace(spec.capabilities, limits=("torque",))
    )
    monkeypatch.setitem(registry._REGISTRY, "joints-only", lacking)
    problem = ct.Problem(robot, path, 20, constraints=(ct.CartesianSpeed("wrist_3_link", 0.5),))
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(problem, "joints-only")
    assert info.value.field == "method" and "cartesian_speed" in info.value.reason and "socp" in info.value.reason
    ct.solve(ct.Problem(robot, path, 20), "joints-only")  # a problem without them is solved


def _rows_returning(*arrays):
    return ct.UserRows(lambda s, q, dq, ddq: tuple(np.broadcast_to(a, (s.shape[0], 1)) for a in arrays), "bad")


@pytest.mark.parametrize(
    "constraints, field, words",
    [
        ((ct.CartesianSpeed("nosuch", 1.0),), "constraints[0].frame", "available: universe, base_link"),
        ((ct.CartesianSpeed("wrist_3_link", -1.0),), "constraints[0].limit", "> 0"),
        ((ct.CartesianSpeed("wrist_3_link", float("nan")),), "constraints[0].limit", "finite"),
        ("tool0", "constraints", "tuple of CartesianSpeed / UserRows"),
        ((3,), "constraints[0]", "not int"),
        ((ct.UserRows("f"),), "constraints[0].function", "callable"),
        ((ct.UserRows(lambda *a: None, ""),), "constraints[0].name", "non-empty"),
        ((ct.UserRows(lambda *a: None, scale=0.0),), "constraints[0].scale", "> 0"),
        ((ct.UserRows(lambda *a: None),), "constraints[0]", "(F, G, lo, hi) or (F, G, H, lo, hi)"),
        ((ct.UserRows(lambda *a: 1 / 0),), "constraints[0]", "raised ZeroDivisionError"),
        ((_rows_returning(np.nan, 1.0, -1.0, 1.0),), "constraints[0].F", "NaN or inf"),
        ((_rows_returning(0.0, 1.0, 1.0, -1.0),), "constraints[0].lo", "lo <= hi"),
        ((_rows_returning(0.0, 1.0, -np.inf, np.inf),), "constraints[0].lo", "at most one side infinite"),
        ((ct.UserRows(lambda s, q, dq, ddq: (q, q, q, q[:, :1])),), "constraints[0]", "one shape"),
        ((ct.UserRows(lambda s, q, dq, ddq: (q[0], q[0], q[0], q[0])),), "constraints[0].F", "shape (P, r)"),
    ],
)
def test_bad_constraints_are_refused_naming_the_field(constraints, field: str, words: str) -> None:
    robot, path = _arm6()
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(robot, path, 20, constraints=constraints)
    assert info.value.field == field and words in str(info.value)


def test_a_row_function_whose_row_count_changes_is_refused() -> None:
    robot, path = _arm6()

    def rows(s, q, dq, ddq):
        r = 1 if s.shape[0] == 2 else 2  # one row at the first call (two points), two later
        one = np.ones((s.shape[0], r))
        return 0 * one, one, -one, one

    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(robot, path, 20, constraints=(ct.UserRows(rows, "moody"),))
    assert info.value.field == "constraints[0]" and "returned 2 rows here and 1 before" in info.value.reason


def test_constraint_channels_name_themselves() -> None:
    robot, path = _arm6()
    row = ct.UserRows(_torque_row(robot, 0, 0.6 * robot.torque_upper[0]), "tau1")
    problem = ct.Problem(robot, path, 20, constraints=(ct.CartesianSpeed("wrist_3_link", 0.5), row))
    assert problem.channels[-2:] == (("ee-speed", 0), ("user", 1))
    assert problem.channel_label(problem.channels[-2]) == "end-effector speed limit of frame 'wrist_3_link' (0.5 m/s)"
    assert problem.channel_label(problem.channels[-1]) == "user row 'tau1'[0]"
    assert problem.channel_label(("torque", 1)) == "torque limit of joint 2"
    assert problem.rows.kind.count("user") == 2  # interpolation: both ends of every interval; no ee-speed rows
    assert "ee-speed" not in problem.rows.kind


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_an_infeasible_user_row_is_diagnosed_as_such(method: str) -> None:
    robot, path = _arm6()

    def at_least(s, q, dq, ddq):  # ṡ² ≥ 1 beyond s = 0.5: more than the torque limits allow there
        one = np.ones((s.shape[0], 1))
        return 0 * one, one, (s[:, None] > 0.5) * one, 2 * one

    problem = ct.Problem(robot, path, 50, constraints=(ct.UserRows(at_least, "fast"),))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ct.InfeasibleError) as info:
            ct.solve(problem, method)
    assert "the user limit of Problem.constraints" in str(info.value) and info.value.joint == -1


def test_cli_ee_speed_reports_the_peak_ratio(capsys) -> None:
    argv = ["solve", "--robot", "arm6", "--path", "random:1", "--grid", "100", "--ee-speed", "wrist_3_link=0.5"]
    assert main([*argv, "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    (entry,) = payload["ee_speed"]
    assert entry["frame"] == "wrist_3_link" and entry["limit"] == 0.5
    assert 1 - BINDS <= entry["max_ratio"] <= 1 + tol.CONTINUOUS_LIMIT
    assert payload["feasibility"] == "certified" and "ee_speed" in payload["units"]
    assert main(argv) == 0
    assert "ee_speed            max |v| of wrist_3_link = 1.0000" in capsys.readouterr().out
    assert main(argv[:-2] + ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ee_speed"] == []


@pytest.mark.parametrize(
    "value, words",
    [
        ("nosuch=1", "--ee-speed='nosuch=1': not a frame of robot 'arm6'; available: universe, base_link"),
        ("wrist_3_link", "--ee-speed='wrist_3_link': expected FRAME=V"),
        ("wrist_3_link=fast", "--ee-speed='wrist_3_link=fast': must be finite"),
        ("wrist_3_link=-1", "--ee-speed='wrist_3_link=-1': must be > 0"),
        ("wrist_3_link=1e-300", "--ee-speed='wrist_3_link=1e-300': the speed limit of frame 'wrist_3_link' caps"),
    ],
)
def test_cli_ee_speed_errors_name_the_flag(capsys, value: str, words: str) -> None:
    code = main(["solve", "--robot", "arm6", "--path", "random:1", "--grid", "20", "--ee-speed", value])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT and len(err.strip().splitlines()) == 1 and words in err


def test_readme_user_row_example_runs_verbatim(tmp_path: Path, monkeypatch, capsys) -> None:
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    (block,) = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "ct.UserRows(" in b]
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "certified" in out
    ratios = [float(v) for v in re.findall(r"= (\d\.\d+)$", out, flags=re.M)]
    assert len(ratios) == 2 and all(abs(r - 1) <= BINDS for r in ratios)  # both limits bind (printed to 4 places)
    for line in out.splitlines():  # the README quotes the output
        assert f"`{line}`" in text, line


def test_an_ee_speed_limit_that_makes_the_duration_infinite_is_refused_before_solving() -> None:
    robot, path = _arm6()
    problem = ct.Problem(robot, path, 20, constraints=(ct.CartesianSpeed("wrist_3_link", 1e-300),))
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(problem)
    assert info.value.field == "constraints[0].limit" and "more than 1e+100 s" in info.value.reason


def _toppra_as_user_rows(robot: ct.Robot, F_t: np.ndarray, g_t: np.ndarray) -> ct.UserRows:
    """toppra's SecondOrderConstraint (inverse dynamics w, F_t·w ≤ g_t) as cvxtopp rows, by the documented map:
    F ← F_t·a(s), G ← F_t·b(s), lo ← −inf, hi ← g_t − F_t·c(s), with toppra's a, b, c from inverse dynamics."""

    def rows(s, q, dq, ddq):
        zero = np.zeros_like(q)
        c = robot.inverse_dynamics(q, zero, zero)
        a = robot.inverse_dynamics(q, zero, dq) - c
        b = robot.inverse_dynamics(q, dq, ddq) - c
        hi = g_t[None, :] - c @ F_t.T
        return a @ F_t.T, b @ F_t.T, np.full_like(hi, -np.inf), hi

    return ct.UserRows(rows, "toppra", scale=float(np.abs(g_t).max()))


@pytest.mark.parametrize("scheme", ["collocation", "interpolation"])
def test_user_rows_match_toppras_second_order_constraint(scheme: str) -> None:
    """Optional oracle: the same constraint given to toppra as a SecondOrderConstraint and to cvxtopp as user
    rows (joint 1's torque within ±60 % of its limit, besides the torque limits) gives the same duration. On a
    path where neither greedy pass stalls (random:4; where they stall, the stopping point is sensitive to the
    stage solver: 2–5e-6 on random:1 and random:3 in collocation), measured 7e-8 in both schemes."""
    toppra = pytest.importorskip("toppra")
    from cvxtopp.bench.peers import TOPPRA_SCHEMES, seidel_duration, torque_constraint

    toppra.setup_logging("WARNING")
    robot, path = ct.Robot.arm6().with_limits(velocity_limits=None), ct.JointPath.random_waypoints(6, seed=4)
    limit = 0.6 * robot.torque_upper[0]
    F_t = np.zeros((2, robot.dof))
    F_t[0, 0], F_t[1, 0] = 1.0, -1.0
    g_t = np.array([limit, limit])
    model, data = robot.model, robot.model.createData()
    second_order = toppra.constraint.SecondOrderConstraint(
        lambda q, v, a: pin.rnea(model, data, np.asarray(q, float), np.asarray(v, float), np.asarray(a, float)),
        lambda q: F_t,
        lambda q: g_t,
        robot.dof,
        discretization_scheme=getattr(toppra.constraint.DiscretizationType, TOPPRA_SCHEMES[scheme]),
    )
    problem = ct.Problem(robot, path, 300, scheme=scheme, constraints=(_toppra_as_user_rows(robot, F_t, g_t),))
    reference = seidel_duration([torque_constraint(robot, scheme=scheme), second_order], path, problem.s)
    ours = ct.solve(problem, "toppra-lp", certify=False, reachable=False, trim=False)
    assert abs(ours.duration / reference - 1) <= tol.ORACLE_DURATION_REL
    unconstrained = seidel_duration([torque_constraint(robot, scheme=scheme)], path, problem.s)
    assert reference > unconstrained * (1 + 1e-3)  # the second-order constraint binds


def test_frame_speed_equals_pinocchio_on_general_axes_and_prismatic_joints() -> None:
    """The compiled batch kinematics (cvxtopp.kinematics) against pinocchio's frame Jacobian, every frame of a
    chain with an unaligned revolute, a PZ, an RY and an unaligned prismatic joint, and of the shipped arm6."""
    import pinocchio as pin

    from cvxtopp.constraints import frame_speed
    from cvxtopp.kinematics import frame_velocities
    from cvxtopp.rnea import tree_model

    model = unaligned_chain(frames=True)
    rng = np.random.default_rng(3)
    for m in (model, ct.Robot.arm6().model):
        tree, data = tree_model(m), m.createData()
        assert tree is not None
        q, dq = rng.uniform(-3, 3, (30, m.nq)), rng.normal(size=(30, m.nv))
        for fid, frame in enumerate(m.frames):
            ours = frame_velocities(tree, int(frame.parentJoint), np.asarray(frame.placement.translation), q, dq)
            ref = np.array(
                [pin.computeFrameJacobian(m, data, q[i], fid, pin.LOCAL_WORLD_ALIGNED)[:3] @ dq[i] for i in range(30)]
            )
            np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
    arm = ct.Robot.arm6()
    frame = arm.model.frames[-1].name
    q, dq = rng.uniform(-3, 3, (10, 6)), rng.normal(size=(10, 6))
    data = arm.model.createData()
    fid = arm.model.getFrameId(frame)
    ref = [
        np.linalg.norm(pin.computeFrameJacobian(arm.model, data, q[i], fid, pin.LOCAL_WORLD_ALIGNED)[:3] @ dq[i])
        for i in range(10)
    ]
    np.testing.assert_allclose(frame_speed(arm, frame, q, dq), ref, rtol=1e-12)
