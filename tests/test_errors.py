"""Every bad-input case of issue 7 through the Python API: the right exception class, the field named.

Each case asserts the exception class, the ``field`` attribute and that the message names the field (and,
for unknown names, lists the valid ones). Infeasibility is checked against pinocchio's own gravity torque.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import cvxtopp as ct
from cvxtopp import cli
from cvxtopp.diagnose import diagnose
from cvxtopp.formulations.base import InaccurateWarning

N_SMALL = 40


def _field(exc_info: pytest.ExceptionInfo, field: str) -> str:
    """Assert the InvalidInputError names ``field`` (attribute and message); return the message."""
    err = exc_info.value
    assert isinstance(err, ct.InvalidInputError)
    assert err.field == field
    text = str(err)
    assert text.startswith(f"{field}=")
    return text


# ---------------------------------------------------------------------------------------------- waypoints
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_waypoint(bad: float) -> None:
    q = np.zeros((4, 2))
    q[:, 0] = np.linspace(0, 1, 4)
    q[2, 1] = bad
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_waypoints(np.arange(4.0), q)
    assert "NaN or inf" in _field(info, "q[2, 1]")


def test_nonfinite_s() -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_waypoints([0.0, np.nan, 2.0], np.eye(3)[:, :2])
    _field(info, "s")


@pytest.mark.parametrize("s", [[0.0, 1.0, 1.0, 2.0], [0.0, 2.0, 1.0, 3.0]])
def test_s_not_strictly_increasing(s: list[float]) -> None:
    q = np.column_stack([np.arange(4.0), np.arange(4.0)])
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_waypoints(s, q)
    assert "strictly increasing" in _field(info, "s")


def test_waypoint_columns_differ_from_dof(two_link: ct.Robot) -> None:
    path3 = ct.JointPath.random_waypoints(3, seed=0)
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, path3, N_SMALL, scheme="collocation")
    text = _field(info, "path")
    assert "3 joints" in text and "2" in text


def test_csv_columns_differ_from_dof(tmp_path: Path) -> None:
    csv = tmp_path / "three.csv"
    csv.write_text("s,q1,q2,q3\n0,0,0,0\n1,1,1,1\n2,0,1,2\n")
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_csv(csv, dof=2)
    assert "3 joint columns" in _field(info, "waypoints")


def test_zero_length_path_in_s() -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath(lambda s, order: np.zeros((len(s), 2)), 1.0, 1.0, 2)
    assert "zero-length" in _field(info, "s")


def test_zero_length_path_in_joint_space(two_link: ct.Robot) -> None:
    """All waypoints equal: q′ = 0 everywhere, the path does not move."""
    path = ct.JointPath.from_waypoints(np.arange(4.0), np.full((4, 2), 0.3))
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, path, N_SMALL, scheme="collocation")
    assert "does not move" in _field(info, "path")


def test_single_waypoint() -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_waypoints([0.0], [[0.0, 0.0]])
    _field(info, "s")


# ---------------------------------------------------------------------------------------------- grid
@pytest.mark.parametrize("grid", [1, 0, -5, [0.0, 1.0]])
def test_grid_too_small(two_link: ct.Robot, circle: ct.JointPath, grid: object) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, circle, grid, scheme="collocation")
    assert "N >= 2" in _field(info, "grid")


def test_grid_not_increasing(two_link: ct.Robot, circle: ct.JointPath) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, circle, [0.0, 1.0, 0.5, 2.0], scheme="collocation")
    _field(info, "grid")


# ---------------------------------------------------------------------------------------------- CSV files
def test_csv_missing(tmp_path: Path) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_csv(tmp_path / "nope.csv")
    assert "not found" in _field(info, "waypoints")


def test_csv_unreadable_binary(tmp_path: Path) -> None:
    csv = tmp_path / "binary.csv"
    csv.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_csv(csv)
    assert "unreadable" in _field(info, "waypoints")


def test_csv_is_a_directory(tmp_path: Path) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_csv(tmp_path)
    _field(info, "waypoints")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "empty"),
        ("t,q1,q2\n0,0,0\n1,1,1\n", "header"),
        ("s,q1,q2\n0,0,0\n1,1\n", "columns"),
        ("s,q1,q2\n0,0,0\n1,abc,1\n", "not a number"),
        ("s,q1,q2\n0,0,0\n0,1,1\n", "strictly increasing"),
        ("s,q1,q2\n0,0,0\n1,nan,1\n2,1,2\n", "NaN or inf"),
    ],
)
def test_csv_malformed(tmp_path: Path, text: str, needle: str) -> None:
    csv = tmp_path / "bad.csv"
    csv.write_text(text)
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_csv(csv, dof=2)
    assert needle in str(info.value)
    assert info.value.field in ("waypoints", "s", "q[1, 0]")


# ---------------------------------------------------------------------------------------------- URDF files
def test_urdf_missing(tmp_path: Path) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Robot.from_urdf(tmp_path / "nope.urdf")
    assert "not found" in _field(info, "urdf")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("<robot name='x'><link name='a'></robot", "not well-formed"),
        ("<notarobot/>", "root element"),
        ("<robot name='x'><link name='a'/></robot>", "no movable joints"),
        ("this is not xml at all", "not well-formed"),
    ],
)
def test_urdf_malformed(tmp_path: Path, text: str, needle: str) -> None:
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(text)
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Robot.from_urdf(urdf)
    assert needle in _field(info, "urdf")


# ---------------------------------------------------------------------------------------------- names
def test_unknown_robot_name_lists_valid() -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        cli.build_robot("ur99")
    text = _field(info, "robot")
    assert all(name in text for name in ("two-link", "arm6", "urdf:PATH"))


def test_unknown_path_name_lists_valid(two_link: ct.Robot) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        cli.build_path("spiral", two_link)
    text = _field(info, "path")
    assert all(name in text for name in ("circle", "waypoints:CSV", "random:SEED"))


@pytest.fixture(scope="module")
def small_problem() -> ct.Problem:
    return ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), N_SMALL, scheme="collocation")


def test_unknown_method_lists_valid(small_problem: ct.Problem) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(small_problem, "simplex-magic")
    text = _field(info, "method")
    assert "socp" in text and "toppra-lp" in text


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_unknown_solver_lists_valid(small_problem: ct.Problem, method: str) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(small_problem, method, solver="NOSUCHSOLVER")
    assert "CLARABEL" in _field(info, "solver")


def test_unknown_smoother_lists_valid(small_problem: ct.Problem) -> None:
    smoothing = pytest.importorskip("cvxtopp.smoothing")
    if not hasattr(smoothing, "smooth"):
        pytest.skip("cvxtopp.smoothing.smooth does not exist yet")
    result = ct.solve(small_problem, "socp")
    with pytest.raises(ct.InvalidInputError) as info:
        smoothing.smooth(result, method="wiggly")
    assert "bezier" in str(info.value) and "wiggly" in str(info.value)


def test_unknown_scheme_and_convention(two_link: ct.Robot, circle: ct.JointPath) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, circle, N_SMALL, scheme="trapezoid")
    assert "collocation" in _field(info, "scheme")
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, circle, N_SMALL, coulomb_convention="optimistic", scheme="collocation")
    assert "conservative" in _field(info, "coulomb_convention")


# ---------------------------------------------------------------------------------------------- boundary ṡ
@pytest.mark.parametrize("field", ["sd_start", "sd_end"])
@pytest.mark.parametrize("value", [-0.1, np.nan, np.inf])
def test_bad_boundary_sd(two_link: ct.Robot, circle: ct.JointPath, field: str, value: float) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, circle, N_SMALL, **{field: value}, scheme="collocation")
    _field(info, field)


def test_boundary_sd_above_velocity_limit(circle: ct.JointPath) -> None:
    robot = ct.Robot.two_link().with_limits(velocity_limits=1.0)
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(robot, circle, N_SMALL, sd_start=100.0, scheme="collocation")
    assert "velocity limit" in _field(info, "sd_start")


# ---------------------------------------------------------------------------------------------- limits
@pytest.mark.parametrize("limits", [(-20.0, 10.0), (20.0, 0.0), (np.nan, 10.0), (np.inf, 10.0)])
def test_bad_symmetric_torque_limits(limits: tuple[float, float]) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Robot.two_link(torque_limits=limits)
    _field(info, "torque_limits")


def test_inverted_torque_limits(two_link: ct.Robot) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        two_link.with_limits(torque_limits=[[-5.0, 5.0], [3.0, -3.0]])
    assert "joint 2" in _field(info, "torque_limits")


@pytest.mark.parametrize("field", ["velocity_limits", "acceleration_limits"])
@pytest.mark.parametrize("value", [-1.0, 0.0, (1.0, -2.0), (np.nan, 1.0)])
def test_bad_velocity_acceleration_limits(two_link: ct.Robot, field: str, value: object) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        two_link.with_limits(**{field: value})
    _field(info, field)


@pytest.mark.parametrize("field", ["velocity_limits", "acceleration_limits"])
def test_inverted_velocity_acceleration_pairs_are_rejected(two_link: ct.Robot, field: str) -> None:
    """Velocity and acceleration limits are symmetric magnitudes: a [lower, upper] table is refused."""
    with pytest.raises(ct.InvalidInputError) as info:
        two_link.with_limits(**{field: [[1.0, -1.0], [2.0, -2.0]]})
    assert "length 2" in _field(info, field)


@pytest.mark.parametrize("field", ["coulomb", "viscous"])
@pytest.mark.parametrize("value", [(0.1, 0.2, 0.3), (0.1,) * 7, ()])
def test_friction_wrong_length(field: str, value: tuple[float, ...]) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Robot.two_link(**{field: value})
    assert "length 2" in _field(info, field)


@pytest.mark.parametrize("field", ["coulomb", "viscous"])
def test_friction_negative(field: str) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Robot.two_link(**{field: (0.1, -0.2)})
    _field(info, field)


def test_bad_dt(two_link: ct.Robot, small_problem: ct.Problem) -> None:
    result = ct.solve(small_problem, "socp")
    with pytest.raises(ct.InvalidInputError) as info:
        result.trajectory().sample(dt=0.0)
    _field(info, "dt")


# ---------------------------------------------------------------------------------------------- infeasible
HOLD_LIMIT = 0.5  # N·m on joint 2; the forearm's gravity torque is up to m·g·l/2 = 4.905 N·m


@pytest.fixture(scope="module")
def too_weak() -> ct.Problem:
    """Joint 2 far too weak to hold the forearm (nearly horizontal along the whole path)."""
    robot = ct.Robot.two_link(torque_limits=(200.0, HOLD_LIMIT))
    s = np.linspace(0.0, 1.0, 5)
    q = np.column_stack([np.linspace(-0.2, 0.2, 5), np.full(5, 0.1)])
    return ct.Problem(robot, ct.JointPath.from_waypoints(s, q), N_SMALL, scheme="collocation")


def _gravity_first_unholdable(problem: ct.Problem, joint: int, limit: float) -> int:
    """Independent reference: the first grid point where pinocchio's gravity torque exceeds ``limit``."""
    model = problem.robot.model
    data = model.createData()
    for k, q in enumerate(problem.path.q(problem.s)):
        if abs(pin.computeGeneralizedGravity(model, data, q)[joint]) > limit:
            return k
    return -1


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_too_weak_to_hold_gravity(too_weak: ct.Problem, method: str) -> None:
    first = _gravity_first_unholdable(too_weak, joint=1, limit=HOLD_LIMIT)
    assert first == 0  # the reference says joint 2 cannot hold the arm from the very start
    with pytest.raises(ct.InfeasibleError) as info:
        ct.solve(too_weak, method)
    err = info.value
    assert err.joint == 1
    assert err.index == first
    assert err.s == too_weak.s[err.index]
    text = str(err)
    assert "joint 2" in text and "s=0" in text and "gravity" in text


@pytest.mark.parametrize(
    ("robot_kw", "problem_kw"),
    [
        ({}, {"scheme": "midpoint"}),
        ({"coulomb": (0.1, 0.1)}, {}),
        ({"viscous": (0.1, 0.1)}, {}),
        ({"coulomb": (0.1, 0.1)}, {"scheme": "midpoint", "coulomb_convention": "toppra"}),
    ],
)
@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_too_weak_with_friction_and_schemes(robot_kw: dict, problem_kw: dict, method: str) -> None:
    robot = ct.Robot.two_link(torque_limits=(200.0, HOLD_LIMIT), **robot_kw)
    s = np.linspace(0.0, 1.0, 5)
    q = np.column_stack([np.linspace(-0.2, 0.2, 5), np.full(5, 0.1)])
    problem = ct.Problem(robot, ct.JointPath.from_waypoints(s, q), N_SMALL, **problem_kw)
    with pytest.raises(ct.InfeasibleError) as info:
        ct.solve(problem, method)
    assert (info.value.index, info.value.joint) == (0, 1)
    assert "gravity" in str(info.value) and "joint 2" in str(info.value)


def test_diagnosis_names_the_weak_joint_and_its_excess(too_weak: ct.Problem) -> None:
    diag = diagnose(too_weak)
    # from rest it cannot hold; at ṡ ≈ 5 the centrifugal term would help, so "reachability" is also right
    assert diag.kind in ("stage", "reachability") and diag.limit == "torque" and diag.joint == 1
    model = too_weak.robot.model
    g2 = abs(pin.computeGeneralizedGravity(model, model.createData(), too_weak.path.q(too_weak.s[0])[0])[1])
    assert diag.hold_excess == pytest.approx((g2 - HOLD_LIMIT) / HOLD_LIMIT, rel=1e-9)


def test_diagnosis_of_a_feasible_problem(small_problem: ct.Problem) -> None:
    assert diagnose(small_problem).feasible


def test_a_contradicted_infeasibility_claim_is_a_solver_error(small_problem: ct.Problem) -> None:
    """A solver that calls a feasible problem infeasible failed numerically: SolverError, status and stage kept."""
    from cvxtopp.diagnose import infeasible_error

    err = infeasible_error(small_problem, "toppra-lp", "CLARABEL", "PrimalInfeasible", stage=7)
    assert isinstance(err, ct.SolverError)
    assert (err.method, err.solver, err.status, err.stage) == ("toppra-lp", "CLARABEL", "PrimalInfeasible", 7)
    assert "stage 7" in str(err)


@pytest.fixture(scope="module")
def slow_arm() -> ct.Robot:
    return ct.Robot.two_link().with_limits(velocity_limits=(2.0, 2.0), acceleration_limits=1.0)


def test_start_too_fast_names_the_acceleration_limit(slow_arm: ct.Robot, circle: ct.JointPath) -> None:
    """ṡ_start at the velocity cap: q″·ṡ² alone exceeds the acceleration limit, whatever s̈ is."""
    sd0 = float(np.sqrt(ct.Problem(slow_arm, circle, N_SMALL, scheme="collocation").b_upper[0]))
    problem = ct.Problem(slow_arm, circle, N_SMALL, sd_start=sd0, scheme="collocation")
    # independent reference: the s̈ intervals allowed by |q′_j s̈ + q″_j ṡ²| ≤ 1 (closed form) do not meet
    dq, ddq = circle.dq(0.0)[0], circle.ddq(0.0)[0]
    ends = np.sort(np.stack([(1.0 - ddq * sd0**2) / dq, (-1.0 - ddq * sd0**2) / dq]), axis=0)
    assert ends[0].max() > ends[1].min()
    for method in ("socp", "toppra-lp"):
        with pytest.raises(ct.InfeasibleError) as info:
            ct.solve(problem, method)
        err = info.value
        assert (err.index, err.s, err.joint) == (0, 0.0, 0)
        assert "acceleration limit of joint 1" in str(err)


def test_end_too_fast_is_located_at_the_end(slow_arm: ct.Robot, circle: ct.JointPath) -> None:
    sd_end = float(np.sqrt(ct.Problem(slow_arm, circle, N_SMALL, scheme="collocation").b_upper[-1]))
    problem = ct.Problem(slow_arm, circle, N_SMALL, sd_end=sd_end, scheme="collocation")
    diag = diagnose(problem)
    assert (diag.kind, diag.limit) == ("end", "acceleration")
    with pytest.raises(ct.InfeasibleError) as info:
        ct.solve(problem, "socp")
    assert info.value.index == diag.index == N_SMALL - 1
    assert info.value.s == pytest.approx(problem.s[N_SMALL - 1])
    assert "ṡ_end" in str(info.value)


# ---------------------------------------------------------------------------------------------- statuses
def test_failed_status_raises_solver_error_with_raw_status(small_problem: ct.Problem) -> None:
    with pytest.raises(ct.SolverError) as info:
        ct.solve(small_problem, "socp", settings={"solver_options": {"max_iter": 2}})
    err = info.value
    assert (err.method, err.solver, err.status, err.stage) == ("socp", "CLARABEL", "MaxIterations", -1)
    assert "MaxIterations" in str(err)


def test_failed_stage_status_carries_the_stage(small_problem: ct.Problem) -> None:
    with pytest.raises(ct.SolverError) as info:
        ct.solve(small_problem, "toppra-lp", settings={"solver_options": {"max_iter": 2}})
    err = info.value
    assert err.method == "toppra-lp" and err.status == "MaxIterations"
    assert 0 <= err.stage < small_problem.N
    assert f"stage {err.stage}" in str(err)


def test_almost_solved_is_inaccurate_with_warning(small_problem: ct.Problem) -> None:
    """Tolerances no solver can meet: Clarabel ends "AlmostSolved" → status "inaccurate" and a warning."""
    hard = {"tol_feas": 1e-16, "tol_gap_abs": 1e-16, "tol_gap_rel": 1e-16, "max_iter": 60}
    with pytest.warns(InaccurateWarning):
        result = ct.solve(small_problem, "socp", settings={"solver_options": hard})
    assert result.status == "inaccurate"
    assert result.solver_status == "AlmostSolved"


# ---------------------------------------------------------------------------------------------- docs
DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_tolerance_table_mirrors_tolerances_py() -> None:
    """docs/tolerances.md has a row `NAME` | `value` for every constant of tests/tolerances.py."""
    import ast

    source = (Path(__file__).with_name("tolerances.py")).read_text()
    table = (DOCS / "tolerances.md").read_text()
    constants = [
        (node.targets[0].id, ast.get_source_segment(source, node.value))
        for node in ast.parse(source).body
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)
    ]
    assert len(constants) >= 10
    missing = [f"{name} = {value}" for name, value in constants if f"| `{name}` | `{value}` |" not in table]
    assert not missing, f"add rows to docs/tolerances.md for: {missing}"


def test_errors_table_lists_every_error_class_and_exit_code() -> None:
    text = (DOCS / "errors.md").read_text()
    for cls in (
        "CvxtoppError",
        "InvalidInputError",
        "InfeasibleError",
        "SolverError",
        "InaccurateWarning",
        "ContinuityWarning",
    ):
        assert f"`{cls}`" in text
    for code in range(4):
        assert f"| {code} |" in text
