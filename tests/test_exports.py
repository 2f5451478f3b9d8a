"""The trajectory exports: the ROS JointTrajectory JSON (write, read back, the message's shape) and the CSV,
through the API and through ``cvxtopp solve --trajectory-json``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import cli
from cvxtopp.ros import NANOSECONDS

from .test_cli_errors import GRID, assert_one_line_error, run

POINT_KEYS = {"positions", "velocities", "accelerations", "effort", "time_from_start"}


@pytest.fixture(scope="module")
def samples(arm6, random6) -> ct.Samples:
    return ct.solve(ct.Problem(arm6, random6, 60)).trajectory().sample(7e-3)


def test_ros_json_round_trips(samples: ct.Samples, tmp_path: Path) -> None:
    """Write, read: the same message; every number but the times is the same double, the times are the samples'
    to the nearest nanosecond."""
    file = tmp_path / "traj.json"
    samples.to_ros_json(file)
    back = ct.RosTrajectory.from_json(file)
    sent = samples.to_ros()
    assert back.joint_names == sent.joint_names == ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2",
                                                    "wrist_3")  # fmt: skip
    np.testing.assert_array_equal(back.time_from_start_ns, sent.time_from_start_ns)
    for name in ("positions", "velocities", "accelerations", "effort"):
        np.testing.assert_array_equal(getattr(back, name), getattr(sent, name), err_msg=name)
    np.testing.assert_array_equal(back.positions, samples.q)
    np.testing.assert_array_equal(back.velocities, samples.dq)
    np.testing.assert_array_equal(back.accelerations, samples.ddq)
    np.testing.assert_array_equal(back.effort, samples.tau)
    assert np.abs(back.t - samples.t).max() <= 0.5 / NANOSECONDS + 4 * np.finfo(float).eps * samples.duration
    assert [p.name for p in tmp_path.iterdir()] == ["traj.json"]  # written atomically, no temporary left


def test_ros_json_has_the_message_shape(samples: ct.Samples, tmp_path: Path) -> None:
    file = tmp_path / "traj.json"
    samples.to_ros_json(file, joint_names=[f"j{k}" for k in range(6)], effort=False)
    message = json.loads(file.read_text())
    assert set(message) == {"header", "joint_names", "points"}
    assert message["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert message["joint_names"] == [f"j{k}" for k in range(6)]
    assert len(message["points"]) == samples.t.size
    for point in message["points"]:
        assert set(point) == POINT_KEYS and point["effort"] == []
        assert len(point["positions"]) == len(point["velocities"]) == len(point["accelerations"]) == 6
        assert set(point["time_from_start"]) == {"sec", "nanosec"}
        assert 0 <= point["time_from_start"]["nanosec"] < NANOSECONDS
    last = message["points"][-1]["time_from_start"]
    assert last["sec"] + last["nanosec"] / NANOSECONDS == pytest.approx(samples.duration, abs=1e-9)
    assert ct.RosTrajectory.from_json(file).effort.shape == (samples.t.size, 0)


def test_samples_closer_than_a_nanosecond_keep_the_later(samples: ct.Samples) -> None:
    t = np.array([0.0, 0.5, 1.0 - 2e-10, 1.0])
    q = np.arange(8.0).reshape(4, 2)
    close = ct.Samples(t=t, s=t, sd=t, sdd=t, q=q, dq=q, ddq=q, tau=q)
    message = close.to_ros()
    np.testing.assert_array_equal(message.time_from_start_ns, [0, NANOSECONDS // 2, NANOSECONDS])
    np.testing.assert_array_equal(message.positions, q[[0, 1, 3]])
    assert message.joint_names == ("joint1", "joint2")


def test_ros_one_durations_are_read(tmp_path: Path) -> None:
    message = {
        "joint_names": ["a"],
        "points": [{"positions": [0.0], "time_from_start": {"secs": 0, "nsecs": 0}},
                   {"positions": [1.0], "time_from_start": {"secs": 1, "nsecs": 5}}],
    }  # fmt: skip
    back = ct.RosTrajectory.from_dict(message)
    np.testing.assert_array_equal(back.time_from_start_ns, [0, NANOSECONDS + 5])
    assert back.velocities.shape == (2, 0)


def good_message() -> dict:
    point = {"positions": [0.0, 1.0], "velocities": [0.0, 0.0], "time_from_start": {"sec": 0, "nanosec": 0}}
    later = {**point, "time_from_start": {"sec": 0, "nanosec": 10}}
    return {"joint_names": ["a", "b"], "points": [point, later]}


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda m: m.pop("points"), "'points'"),
        (lambda m: m.update(points=[]), "'points'"),
        (lambda m: m.update(joint_names="ab"), "'joint_names'"),
        (lambda m: m["points"][1].update(positions=[1.0]), "points[1].positions"),
        (lambda m: m["points"][1].update(positions=[1.0, "x"]), "points[1].positions"),
        (lambda m: m["points"][1].update(velocities=[]), "velocities"),
        (lambda m: m["points"][1].update(time_from_start={"sec": 0, "nanosec": 2e9}), "points[1].time_from_start"),
        (lambda m: m["points"][1].update(time_from_start={"sec": 0.5, "nanosec": 0}), "points[1].time_from_start"),
        (lambda m: m["points"][1].update(time_from_start={"sec": 0, "nanosec": 0}), "strictly increasing"),
        (lambda m: m.update(joint_names=["a", "a"]), "distinct"),
    ],
)
def test_bad_messages_name_the_place(change, needle: str) -> None:
    message = good_message()
    ct.RosTrajectory.from_dict(message)
    change(message)
    with pytest.raises(ct.InvalidInputError) as info:
        ct.RosTrajectory.from_dict(message, source="m.json")
    assert info.value.field == "trajectory_json" and needle in str(info.value)


def test_unreadable_files_are_input_errors(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text("{not json")
    for file, needle in ((tmp_path / "bad.json", "not JSON"), (tmp_path / "missing.json", "unreadable")):
        with pytest.raises(ct.InvalidInputError, match=needle) as info:
            ct.RosTrajectory.from_json(file)
        assert info.value.field == "trajectory_json"


def test_joint_names_must_match_the_joints(samples: ct.Samples, tmp_path: Path) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        samples.to_ros(joint_names=("a", "b"))
    assert info.value.field == "joint_names"
    with pytest.raises(ct.InvalidInputError) as info:
        samples.to_ros_json(tmp_path)  # a folder
    assert info.value.field == "trajectory_json" and "cannot be written" in str(info.value)


# ---------------------------------------------------------------------------------------------- the CLI
def test_cli_writes_both_exports(tmp_path: Path, capsys) -> None:
    csv, js = tmp_path / "traj.csv", tmp_path / "out" / "traj.json"
    code, stdout, err = run(
        ["solve", *GRID, "--json", "--dt", "0.005", "--trajectory-csv", str(csv), "--trajectory-json", str(js)], capsys
    )
    assert code == cli.EXIT_OK, err
    duration = json.loads(stdout)["duration"]
    message = ct.RosTrajectory.from_json(js)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert message.joint_names == ("joint1", "joint2")
    assert message.t[-1] == pytest.approx(duration, abs=1e-9)
    np.testing.assert_allclose(message.t, table[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(message.positions, table[:, 4:6], rtol=1e-11, atol=1e-12)  # the CSV has 12 digits
    np.testing.assert_allclose(message.effort, table[:, 10:12], rtol=1e-11, atol=1e-12)
    assert [p.name for p in js.parent.iterdir()] == ["traj.json"]


def test_unwritable_trajectory_json_is_one_line_naming_the_flag(tmp_path: Path, capsys) -> None:
    code, _, err = run(["solve", *GRID, "--trajectory-json", str(tmp_path)], capsys)  # a directory
    assert_one_line_error(code, err, "--trajectory-json=", str(tmp_path), "cannot be written")


def test_bad_ros_numbers_and_joint_names_are_named(tmp_path) -> None:
    """Numbers too large for a float or an int64, and joint names given as one string, name their field."""
    from cvxtopp.ros import RosTrajectory

    good = {"joint_names": ["a"], "points": [{"positions": [0.0], "time_from_start": {"sec": 0, "nanosec": 0}}]}
    for bad in (
        {**good, "points": [{"positions": [10**400], "time_from_start": {"sec": 0, "nanosec": 0}}]},
        {**good, "points": [{"positions": [0.0], "time_from_start": {"sec": 10**12, "nanosec": 0}}]},
    ):
        path = tmp_path / "t.json"
        path.write_text(json.dumps(bad))
        with pytest.raises(ct.InvalidInputError, match="trajectory_json"):
            RosTrajectory.from_json(path)
    trajectory = ct.solve(ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 30)).trajectory()
    with pytest.raises(ct.InvalidInputError, match="joint_names"):
        trajectory.sample(0.01).to_ros(joint_names="ab")
    with pytest.raises(ct.InvalidInputError, match="dt"):  # T/dt is inf in floating point
        trajectory.sample(5e-324)
