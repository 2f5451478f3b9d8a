"""Robot models that used to be refused wrongly or loaded as a different robot (issue 16).

Continuous joints (pinocchio nq = 2, nv = 1) are solved in joint angles on the equivalent bounded revolute
model; mimic, floating and planar joints are refused with one line naming the joint; a URDF without usable
effort limits names the joints and both ways to give torque limits, and ``--torque-limit`` is one of them.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import cvxtopp as ct
from cvxtopp import cli, rnea
from cvxtopp.bench import suites
from cvxtopp.bench.scenario import Scenario
from cvxtopp.errors import InvalidInputError

from .test_cli_errors import assert_one_line_error, run

GRID = ["--grid", "30", "--path", "random:1"]

_BODY = '<inertial><origin xyz="{c}"/><mass value="{m}"/><inertia ixx="{i}" ixy="0.001" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>'  # noqa: E501


def _link(name: str, mass: float = 1.0, com: str = "0.1 0.02 0.01", inertia: float = 0.01) -> str:
    return f'<link name="{name}">{_BODY.format(c=com, m=mass, i=inertia)}</link>'


def _joint(name: str, kind: str, parent: str, child: str, axis: str = "0 0 1", extra: str = "", **attrs: str) -> str:
    origin = attrs.get("origin", 'xyz="0.3 0 0" rpy="0.3 -0.2 0.1"')
    limit = attrs.get("limit", '<limit effort="30" velocity="2" lower="-2" upper="2"/>')
    axis_tag = f'<axis xyz="{axis}"/>' if kind not in ("fixed", "floating", "planar") else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f"<origin {origin}/>{axis_tag}{limit}{extra}</joint>"
    )


def _urdf(tmp_path: Path, name: str, joints: list[str], links: list[str]) -> str:
    text = f'<robot name="{name}"><link name="base"/>{"".join(links)}{"".join(joints)}</robot>'
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return str(path)


def continuous_urdf(tmp_path: Path, effort3: str = "12") -> str:
    """Continuous joints about z, a general axis and x, a bounded revolute joint about y, a fixed tool."""
    joints = [
        _joint(
            "j1",
            "continuous",
            "base",
            "l1",
            "0 0 1",
            '<dynamics friction="0.3" damping="0.1"/>',
            origin='xyz="0 0 0.1"',
            limit='<limit effort="40" velocity="2"/>',
        ),
        _joint("j2", "continuous", "l1", "l2", "0.3 -0.5 0.8", limit='<limit effort="30" velocity="2.5"/>'),
        _joint(
            "j3",
            "revolute",
            "l2",
            "l3",
            "0 1 0",
            limit=f'<limit effort="{effort3}" velocity="3" lower="-2" upper="1.5"/>',
        ),
        _joint("j4", "continuous", "l3", "l4", "1 0 0", limit='<limit effort="8" velocity="3"/>'),
        _joint("tool_joint", "fixed", "l4", "tool", limit=""),
    ]
    links = [_link("l1", 1.5), _link("l2", 1.0), _link("l3", 0.8), _link("l4", 0.4), _link("tool", 0.2)]
    return _urdf(tmp_path, "spinner", joints, links)


def _random_states(robot: ct.Robot, points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    shape = (points, robot.dof)
    return rng.uniform(-7.0, 7.0, shape), rng.normal(size=shape) * 2, rng.normal(size=shape) * 5


def assert_same_dynamics(robot: ct.Robot) -> None:
    """pinocchio's rnea on the model as given, at the mapped configuration, is Robot.inverse_dynamics."""
    source = robot.source_model
    assert source is not None and source.nq > source.nv == robot.dof
    q, dq, ddq = _random_states(robot, 40)
    mine = robot.inverse_dynamics(q, dq, ddq)
    conf = robot.pinocchio_configuration(q)
    assert conf.shape == (40, source.nq)
    data, data_rev = source.createData(), robot.model.createData()
    for k in range(q.shape[0]):
        original = pin.rnea(source, data, conf[k], dq[k], ddq[k])
        converted = pin.rnea(robot.model, data_rev, q[k], dq[k], ddq[k])
        np.testing.assert_allclose(mine[k], original, rtol=0, atol=1e-9)
        np.testing.assert_allclose(converted, original, rtol=0, atol=1e-9)
        pin.framesForwardKinematics(source, data, conf[k])
        pin.framesForwardKinematics(robot.model, data_rev, q[k])
        for f in range(source.nframes):  # every frame (name and index kept) is in the same place
            assert robot.model.frames[f].name == source.frames[f].name
            np.testing.assert_allclose(data_rev.oMf[f].homogeneous, data.oMf[f].homogeneous, atol=1e-12)


# ---------------------------------------------------------------------------------------------- continuous joints
def test_continuous_joints_load_as_the_same_robot_in_angles(tmp_path: Path) -> None:
    robot = ct.Robot.from_urdf(continuous_urdf(tmp_path))
    assert robot.dof == 4 and robot.model.nq == robot.model.nv == 4
    assert robot.source_model is not None and robot.source_model.nq == 7
    assert rnea.tree_model(robot.model) is not None  # the compiled RNEA covers the converted model
    assert_same_dynamics(robot)
    # the URDF's limits and friction, per joint
    np.testing.assert_array_equal(robot.torque_upper, [40, 30, 12, 8])
    np.testing.assert_array_equal(robot.velocity_limits, [2, 2.5, 3, 3])
    np.testing.assert_array_equal(robot.coulomb, [0.3, 0, 0, 0])
    np.testing.assert_array_equal(robot.viscous, [0.1, 0, 0, 0])
    # a continuous joint has no position limits; the bounded one keeps its own
    np.testing.assert_array_equal(robot.model.lowerPositionLimit, [-np.inf, -np.inf, -2.0, -np.inf])
    np.testing.assert_array_equal(robot.model.upperPositionLimit, [np.inf, np.inf, 1.5, np.inf])
    # (cos θ, sin θ) for the continuous joints, θ itself for the revolute one
    conf = robot.pinocchio_configuration(np.array([0.5, -1.0, 0.25, 3.0]))
    np.testing.assert_allclose(conf, [np.cos(0.5), np.sin(0.5), np.cos(-1.0), np.sin(-1.0), 0.25, np.cos(3), np.sin(3)])
    # with_limits keeps the model as given
    slower = robot.with_limits(velocity_limits=1.0)
    assert slower.source_model is robot.source_model and slower.model is robot.model
    with pytest.raises(InvalidInputError, match="one angle per joint"):
        robot.pinocchio_configuration(np.zeros((3, 7)))


def test_a_model_with_continuous_joints_built_in_code(tmp_path: Path) -> None:
    model = pin.buildModelFromUrdf(continuous_urdf(tmp_path))
    robot = ct.Robot.create(model, 50.0)
    assert robot.source_model is model and robot.dof == 4
    assert_same_dynamics(robot)


def test_cli_solves_a_robot_with_continuous_joints_certified(tmp_path: Path, capsys) -> None:
    code, out, err = run(["solve", "--robot", f"urdf:{continuous_urdf(tmp_path)}", *GRID, "--json"], capsys)
    assert code == cli.EXIT_OK, err
    payload = json.loads(out)
    assert payload["status"] == "optimal" and payload["feasibility"] == "certified", payload["notes"]
    assert payload["robot"] == "spinner" and payload["duration"] > 0


def test_api_solves_a_robot_with_continuous_joints_certified(tmp_path: Path) -> None:
    robot = ct.Robot.from_urdf(continuous_urdf(tmp_path))
    path = ct.JointPath.random_waypoints(robot.dof, seed=3)
    result = ct.solve(ct.Problem(robot, path, 30))
    assert result.status == "optimal" and result.feasibility == "certified", result.notes
    traj = result.trajectory().sample(0.01)
    # the sampled torques are pinocchio's on the model as given, plus friction
    k = traj.q.shape[0] // 2
    data = robot.source_model.createData()
    tau = pin.rnea(robot.source_model, data, robot.pinocchio_configuration(traj.q[k]), traj.dq[k], traj.ddq[k])
    np.testing.assert_allclose(traj.tau[k], tau + robot.friction_torque(traj.dq[k]), atol=1e-8)


KINOVA = "kinova_description/robots/kinova.urdf"  # three continuous joints, three revolute ones


def _kinova_urdf() -> Path:
    root = suites._erd_root()
    if root is None or not (root / KINOVA).is_file():
        pytest.skip("example-robot-data with kinova is not installed")
    return root / KINOVA


def test_kinova_from_example_robot_data() -> None:
    robot = ct.Robot.from_urdf(_kinova_urdf())
    assert robot.dof == 6 and robot.source_model.nq == 9
    assert_same_dynamics(robot)


def test_kinova_in_the_bench_suites() -> None:
    _kinova_urdf()
    scenario = Scenario("kinova-s1", "erd:kinova", "random:1", grids=(30,), velocity_limits="robot")
    assert suites.missing_requirement(scenario) == ""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no inf − inf in the position limits of the continuous joints
        robot = suites.build_robot(scenario)
        path = suites.build_path(scenario, robot)
    assert robot.source_model is not None and robot.dof == 6
    q = path.q(np.linspace(path.s_start, path.s_end, 50))
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    bounded = np.isfinite(lo)
    assert bounded.tolist() == [False, True, True, False, True, False]
    assert ((q[:, bounded] >= lo[bounded]) & (q[:, bounded] <= hi[bounded])).all()
    assert (np.abs(q[:, ~bounded]) <= 1.5).all()  # waypoints within ±1 rad of 0, the spline near them
    result = ct.solve(ct.Problem(robot, path, 30))
    assert result.status == "optimal" and result.feasibility == "certified", result.notes


# ---------------------------------------------------------------------------------------------- mimic joints
def gripper_urdf(tmp_path: Path, base: str = "revolute", mimic: bool = True) -> str:
    tag = '<mimic joint="finger1" multiplier="1" offset="0"/>' if mimic else ""
    joints = [
        _joint("j1", base, "base", "l1", origin='xyz="0 0 0.1"'),
        _joint(
            "finger1", "prismatic", "l1", "f1", "1 0 0", limit='<limit effort="5" velocity="1" lower="0" upper="0.04"/>'
        ),
        _joint(
            "finger2",
            "prismatic",
            "l1",
            "f2",
            "-1 0 0",
            tag,
            limit='<limit effort="5" velocity="1" lower="0" upper="0.04"/>',
        ),
    ]
    links = [_link("l1"), _link("f1", 0.1, inertia=0.001), _link("f2", 0.1, inertia=0.001)]
    return _urdf(tmp_path, "gripper", joints, links)


def test_a_mimic_joint_is_refused_naming_it_and_its_leader(tmp_path: Path, capsys) -> None:
    urdf = gripper_urdf(tmp_path)
    with pytest.raises(InvalidInputError) as info:
        ct.Robot.from_urdf(urdf)
    assert info.value.field == "joint 'finger2' mimic" and info.value.value == "finger1"
    code, _, err = run(["solve", "--robot", f"urdf:{urdf}", *GRID], capsys)
    assert_one_line_error(code, err, "joint 'finger2' mimic='finger1'", "remove the <mimic> tag", 'type="fixed"')
    assert ct.Robot.from_urdf(gripper_urdf(tmp_path, mimic=False)).dof == 3  # without the tag: three joints


def test_a_pinocchio_model_with_a_mimic_joint_is_refused(tmp_path: Path) -> None:
    model = pin.buildModelFromUrdf(gripper_urdf(tmp_path), True)
    with pytest.raises(InvalidInputError, match="independently actuated") as info:
        ct.Robot.create(model, 10.0)
    assert info.value.field == "joint 'finger2' mimic" and info.value.value == "finger1"


# ---------------------------------------------------------------------------------------------- floating, planar
@pytest.mark.parametrize(("kind", "nq", "nv"), [("floating", 7, 6), ("planar", 4, 3)])
def test_a_floating_or_planar_joint_is_refused_naming_it(tmp_path: Path, capsys, kind: str, nq: int, nv: int) -> None:
    urdf = gripper_urdf(tmp_path, base=kind, mimic=False)
    code, _, err = run(["solve", "--robot", f"urdf:{urdf}", *GRID], capsys)
    line = assert_one_line_error(
        code, err, f"joint 'j1' type='{kind}'", f"nq={nq}, nv={nv}", "fixed-base", 'type="fixed"'
    )
    assert "effort" not in line  # refused for what it is, not for its infinite effort limits


def test_a_root_joint_or_spherical_joint_built_in_code_is_refused(tmp_path: Path) -> None:
    model = pin.buildModelFromUrdf(gripper_urdf(tmp_path, mimic=False), pin.JointModelFreeFlyer())
    with pytest.raises(InvalidInputError, match="fix the base") as info:
        ct.Robot.create(model, 10.0)
    assert info.value.field == "joint 'root_joint' type" and info.value.value == "floating"
    ball = pin.Model()
    ball.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(InvalidInputError, match="nq=4, nv=3") as info:
        ct.Robot.create(ball, 10.0)
    assert info.value.field == "joint 'ball' type" and info.value.value == "spherical"


# ---------------------------------------------------------------------------------------------- torque limits
def test_zero_or_missing_effort_names_the_joints_and_both_ways(tmp_path: Path, capsys) -> None:
    zero = continuous_urdf(tmp_path, effort3="0")
    with pytest.raises(InvalidInputError) as info:
        ct.Robot.from_urdf(zero)
    assert "'j3'" in info.value.reason and "'j1'" not in info.value.reason
    code, _, err = run(["solve", "--robot", f"urdf:{zero}", *GRID], capsys)
    assert_one_line_error(code, err, "joint(s) 'j3'", "torque_limits= (API)", "--torque-limit (CLI)")
    # a continuous joint without a <limit> tag has effort 0 too
    missing = tmp_path / "missing.urdf"
    missing.write_text(Path(zero).read_text().replace('<limit effort="40" velocity="2"/>', ""))
    with pytest.raises(InvalidInputError, match=r"joint\(s\) 'j1', 'j3' have no usable effort limit"):
        ct.Robot.from_urdf(missing)


def test_torque_limit_flag_replaces_the_urdf_efforts(tmp_path: Path, capsys) -> None:
    zero = continuous_urdf(tmp_path, effort3="0")
    given = run(["solve", "--robot", f"urdf:{zero}", *GRID, "--json", "--torque-limit", "40,30,12,8"], capsys)
    own = run(["solve", "--robot", f"urdf:{continuous_urdf(tmp_path)}", *GRID, "--json"], capsys)
    assert given[0] == own[0] == cli.EXIT_OK, given[2] + own[2]
    assert json.loads(given[1])["duration"] == pytest.approx(json.loads(own[1])["duration"], rel=1e-6)
    robot = cli.build_robot(f"urdf:{zero}", "25")
    np.testing.assert_array_equal(robot.torque_upper, [25] * 4)
    np.testing.assert_array_equal(robot.torque_lower, [-25] * 4)


def test_torque_limit_flag_on_the_built_in_robots_and_with_torque_scale(capsys) -> None:
    np.testing.assert_array_equal(cli.build_robot("arm6", "100").torque_upper, [100] * 6)
    np.testing.assert_array_equal(cli.build_robot("two-link", "30,15").torque_upper, [30, 15])
    default = run(["solve", "--grid", "30", "--json"], capsys)
    doubled = run(["solve", "--grid", "30", "--json", "--torque-limit", "40,20", "--torque-scale", "0.5"], capsys)
    assert default[0] == doubled[0] == cli.EXIT_OK, default[2] + doubled[2]
    assert json.loads(doubled[1])["duration"] == pytest.approx(json.loads(default[1])["duration"], rel=1e-6)


@pytest.mark.parametrize(
    ("robot", "text", "needle"),
    [
        ("two-link", "1,2,3", "must have length 2 (one per joint)"),
        ("arm6", "abc", "must be a number or a comma list of numbers"),
        ("two-link", "0", "limits must be > 0"),
        ("two-link", "inf", "must be finite"),
    ],
)
def test_torque_limit_flag_refuses_bad_values(capsys, robot: str, text: str, needle: str) -> None:
    code, _, err = run(["solve", "--robot", robot, "--grid", "30", "--torque-limit", text], capsys)
    assert_one_line_error(code, err, f"--torque-limit={text!r}", needle)
