"""Every public entry point refuses a bad argument with a CvxtoppError naming the field (issue 16, library API).

Each case failed on the code before this change with a TypeError, ValueError, AttributeError or RuntimeError
from deep inside, or was silently accepted (the URDF cases, the complex and 2-D grids, ``dt=True``).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cvxtopp as ct
from cvxtopp.errors import CvxtoppError, InvalidInputError


@pytest.fixture(scope="module")
def robot() -> ct.Robot:
    return ct.Robot.two_link()


@pytest.fixture(scope="module")
def path() -> ct.JointPath:
    return ct.JointPath.random_waypoints(2, seed=1)


@pytest.fixture(scope="module")
def result(robot, path) -> ct.Result:
    return ct.solve(ct.Problem(robot, path, 8))


def _refused(field: str, call, *args, **kwargs) -> InvalidInputError:
    with pytest.raises(InvalidInputError) as info:
        call(*args, **kwargs)
    assert field in info.value.field, (info.value.field, str(info.value))
    return info.value


# ---------------------------------------------------------------------------------------------- Problem
@pytest.mark.parametrize("value", ["0", None, [0], True, 1j])
@pytest.mark.parametrize("name", ["sd_start", "sd_end"])
def test_problem_boundary_velocity_type(robot, path, name, value):
    _refused(name, ct.Problem, robot, path, 8, **{name: value})


@pytest.mark.parametrize("value", ["1", [1.0], True])
def test_problem_sd_max_type(robot, path, value):
    _refused("sd_max", ct.Problem, robot, path, 8, sd_max=value)


def test_problem_numpy_scalars_accepted(robot, path):
    p = ct.Problem(robot, path, np.int64(8), sd_start=np.float64(0.0), sd_max=np.float32(5.0))
    assert p.N == 8 and p.sd_max == 5.0


def test_problem_robot_and_path_swapped(robot, path):
    err = _refused("robot", ct.Problem, path, robot, 8)
    assert "Problem(robot, path, grid)" in str(err)


def test_problem_path_not_a_path(robot):
    _refused("path", ct.Problem, robot, "circle", 8)


@pytest.mark.parametrize(
    "grid",
    [np.linspace(0.0, 1.0, 5) + 0j, np.linspace(0.0, 1.0, 6).reshape(2, 3), "10", None, True, 10.5, [[0, 1], [2]]],
    ids=["complex", "2-D", "str", "None", "bool", "non-integral float", "ragged"],
)
def test_problem_bad_grid(robot, path, grid):
    _refused("grid", ct.Problem, robot, path, grid)


def test_problem_integral_float_grid_is_N(robot, path):
    """grid=100.0 (e.g. written 1e2) is N = 100 intervals; before it was read as one grid point and refused."""
    assert ct.Problem(robot, path, 10.0).N == 10
    assert ct.Problem(robot, path, 1e1).N == 10


def test_solve_not_a_problem():
    _refused("problem", ct.solve, None)
    _refused("problem", ct.solve, "problem")


def test_solve_method_not_a_string(robot, path):
    _refused("method", ct.solve, ct.Problem(robot, path, 8), ["socp"])


def test_nan_path_evaluator_names_path_and_point(robot):
    bad = ct.JointPath(
        evaluate=lambda s, order: np.full((s.size, 2), np.nan), s_start=0.0, s_end=1.0, dof=2, name="nan"
    )
    err = _refused("path", ct.Problem, robot, bad, 8)
    assert err.value == "nan" and "s=0" in str(err) and "point 0" in str(err)


def test_path_evaluator_nan_in_second_derivative_only(robot, path):
    def evaluate(s, order):
        out = path.evaluate(s, order)
        return np.where(s[:, None] > 0.5, np.nan, out) if order == 2 else out

    bad = ct.JointPath(evaluate=evaluate, s_start=0.0, s_end=1.0, dof=2, name="half")
    err = _refused("path", ct.Problem, robot, bad, 8)
    assert "q″" in str(err) and "s=0.625" in str(err)


# ---------------------------------------------------------------------------------------------- trajectory
@pytest.mark.parametrize("dt", ["0.01", None, True, [0.01], 0.0, -0.01, math.nan, math.inf, 1j])
def test_trajectory_bad_dt(result, dt):
    _refused("dt", result.trajectory().sample, dt=dt)


def test_trajectory_numpy_dt(result):
    assert result.trajectory().sample(dt=np.float64(0.05)).t[-1] == pytest.approx(result.duration)


# ---------------------------------------------------------------------------------------------- Robot
@pytest.mark.parametrize("mass", [-1.0, 0.0, math.nan, math.inf, "1", None])
def test_two_link_bad_mass(mass):
    _refused("mass", ct.Robot.two_link, mass=mass)


@pytest.mark.parametrize("length", [-1.0, math.nan, "1"])
def test_two_link_bad_length(length):
    _refused("length", ct.Robot.two_link, length=length)


@pytest.mark.parametrize("limits", ["abc", [[1, 2], [3]], [1j, 2j], None, True])
def test_two_link_bad_torque_limits(limits):
    _refused("torque_limits", ct.Robot.two_link, limits)


@pytest.mark.parametrize("value", [None, 3, ["a.urdf"]])
def test_from_urdf_not_a_path(value):
    _refused("urdf", ct.Robot.from_urdf, value)


URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0 0 0.5"/><mass value="{mass}"/>
    <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="lower"><inertial><origin xyz="0 0 0.5"/><mass value="1"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/><origin xyz="0 0 1"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
</robot>
"""


def _urdf(tmp_path, mass="1", ixx="0.1", axis="0 1 0"):
    file = tmp_path / "tiny.urdf"
    file.write_text(URDF.format(mass=mass, ixx=ixx, axis=axis))
    return file


def test_urdf_good_one_loads(tmp_path):
    assert ct.Robot.from_urdf(_urdf(tmp_path)).dof == 2


@pytest.mark.parametrize(
    ("change", "names"),
    [
        ({"mass": "nan"}, "link 'upper' mass"),
        ({"mass": "-1"}, "link 'upper' mass"),
        ({"mass": "abc"}, "link 'upper' mass"),
        ({"ixx": "-0.1"}, "link 'upper' inertia ixx"),
        ({"ixx": "inf"}, "link 'upper' inertia ixx"),
        ({"ixx": "nan"}, "link 'upper' inertia ixx"),
        ({"axis": "0 0 0"}, "joint 'shoulder' axis"),
        ({"axis": "0 1"}, "joint 'shoulder' axis"),
    ],
)
def test_urdf_bad_physics_names_link_or_joint(tmp_path, change, names):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an error, not a warning and a different robot
        err = _refused(names, ct.Robot.from_urdf, _urdf(tmp_path, **change))
    assert names in str(err)


def test_pinocchio_model_checked_however_built():
    """A model built in code gets the same checks (Robot.create / Robot(...)), naming the joint."""
    import pinocchio as pin

    good = ct.Robot.two_link()
    model = good.model.copy()
    inertia = model.inertias[2]
    inertia.mass = -1.0
    model.inertias[2] = inertia
    err = _refused("joint2", ct.Robot.create, model, (20.0, 10.0))
    assert "mass" in err.field
    model = pin.Model()
    model.addJoint(0, pin.JointModelRevoluteUnaligned(np.zeros(3)), pin.SE3.Identity(), "spin")
    _refused("joint 'spin' axis", ct.Robot.create, model, 1.0)


# ---------------------------------------------------------------------------------------------- property test
BAD = st.one_of(
    st.none(),
    st.text(max_size=4),
    st.booleans(),
    st.just(math.nan),
    st.just(math.inf),
    st.just(-math.inf),
    # bounded: an integral float is a grid N, and N = 1e38 would be built (the memory estimate for a huge N is
    # a separate item of issue 16)
    st.floats(min_value=-1e3, max_value=1e3),
    st.integers(min_value=-5, max_value=12),
    st.complex_numbers(max_magnitude=10, allow_nan=False),
    st.lists(st.one_of(st.integers(-2, 5), st.floats(-2, 5), st.none(), st.text(max_size=2)), max_size=4),
    st.lists(st.lists(st.floats(-1, 1), max_size=3), max_size=3),
)

_ROBOT = ct.Robot.two_link()
_PATH = ct.JointPath.random_waypoints(2, seed=1)


def _call(entry: str, value: object, slot: str) -> None:
    """One public entry point with ``value`` in one argument slot, everything else valid and tiny."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if entry == "Problem":
            ct.Problem(**{"robot": _ROBOT, "path": _PATH, "grid": 6, slot: value})
        elif entry == "solve":
            ct.solve(
                value if slot == "problem" else ct.Problem(_ROBOT, _PATH, 6),
                **({} if slot == "problem" else {slot: value}),
            )
        elif entry == "from_waypoints":
            args = {"s": [0.0, 0.5, 1.0], "q": [[0.0, 0.0], [0.5, 0.2], [1.0, 0.1]], slot: value}
            ct.JointPath.from_waypoints(**args)
        elif entry == "random_waypoints":
            ct.JointPath.random_waypoints(**{"dof": 2, "n_waypoints": 4, slot: value})
        elif entry == "two_link":
            ct.Robot.two_link(**{slot: value})
        elif entry == "trajectory":
            _RESULT.trajectory().sample(dt=value)


SLOTS = {
    "Problem": ["robot", "path", "grid", "sd_start", "sd_end", "sd_max", "scheme", "coulomb_convention"],
    "solve": ["problem", "method", "solver", "certify", "refine"],
    "from_waypoints": ["s", "q", "name"],
    "random_waypoints": ["dof", "n_waypoints", "seed", "amplitude", "lower", "upper"],
    "two_link": ["torque_limits", "length", "mass", "coulomb", "viscous"],
    "trajectory": ["dt"],
}
CASES = st.sampled_from([(entry, slot) for entry, slots in SLOTS.items() for slot in slots])
_RESULT = ct.solve(ct.Problem(_ROBOT, _PATH, 6))


def _only_cvxtopp_errors(case, value) -> None:
    entry, slot = case
    try:
        _call(entry, value, slot)
    except CvxtoppError:
        pass
    # anything else (TypeError, AttributeError, a bare ValueError, pinocchio's RuntimeError) fails the test


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=CASES, value=BAD)
def test_entry_points_raise_only_cvxtopp_errors(case, value):
    _only_cvxtopp_errors(case, value)


@pytest.mark.slow
@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=CASES, value=BAD)
def test_entry_points_raise_only_cvxtopp_errors_slow(case, value):
    _only_cvxtopp_errors(case, value)


def test_a_grid_that_cannot_fit_in_memory_is_refused_before_allocating() -> None:
    """--grid 10⁹ (issue 16): one error with the estimate and the limit, at once, instead of swapping for minutes."""
    import time

    from cvxtopp.memory import available_memory, memory_estimate

    t0 = time.perf_counter()
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(ct.Robot.arm6(), ct.JointPath.random_waypoints(6, seed=1), 10**9)
    assert time.perf_counter() - t0 < 1.0
    err = info.value
    assert err.field == "grid" and "GB" in err.reason and "largest N" in err.reason
    assert memory_estimate(10**9, 6) > available_memory()
    assert memory_estimate(1000, 6) < 1e9  # an ordinary grid is never refused
