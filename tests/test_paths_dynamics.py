"""Path derivatives against finite differences; path coefficients against pinocchio identities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import cvxtopp as ct
from cvxtopp.dynamics import path_coefficients

from . import tolerances as tol


def _central(f, s: np.ndarray, h: float = 1e-6) -> np.ndarray:
    return (f(s + h) - f(s - h)) / (2 * h)


@pytest.mark.parametrize("which", ["circle", "spline"])
def test_path_derivatives_match_finite_differences(which: str, circle, random6) -> None:
    path = circle if which == "circle" else random6
    s = np.linspace(path.s_start + 1e-3, path.s_end - 1e-3, 37)
    np.testing.assert_allclose(path.dq(s), _central(path.q, s), atol=tol.FINITE_DIFFERENCE * 10)
    np.testing.assert_allclose(path.ddq(s), _central(path.dq, s), atol=tol.FINITE_DIFFERENCE * 10)


def test_circle_is_the_seed_circle(circle) -> None:
    """End effector on the circle centre (0, 1), radius 0.5, from the leftmost point, counter-clockwise."""
    s = np.linspace(0.0, np.pi, 9)
    q = circle.q(s)
    x = np.cos(q[:, 0]) + np.cos(q[:, 0] + q[:, 1])
    y = np.sin(q[:, 0]) + np.sin(q[:, 0] + q[:, 1])
    np.testing.assert_allclose(np.hypot(x, y - 1.0), 0.5, atol=1e-12)
    np.testing.assert_allclose([x[0], y[0]], [-0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose([x[2], y[2]], [0.0, 0.5], atol=1e-12)  # a quarter turn ccw reaches the bottom
    assert (q[:, 1] >= 0).all()  # elbow branch
    # unit speed in Cartesian space: s is arc length
    dq = circle.dq(s)
    jac = np.stack(
        [
            -np.sin(q[:, 0]) * dq[:, 0] - np.sin(q[:, 0] + q[:, 1]) * (dq[:, 0] + dq[:, 1]),
            np.cos(q[:, 0]) * dq[:, 0] + np.cos(q[:, 0] + q[:, 1]) * (dq[:, 0] + dq[:, 1]),
        ],
        axis=1,
    )
    np.testing.assert_allclose(np.linalg.norm(jac, axis=1), 1.0, atol=1e-12)


def test_two_link_model_is_the_seed_model(two_link) -> None:
    model = two_link.model
    assert model.nv == 2
    np.testing.assert_allclose(model.gravity.linear, [0.0, -9.81, 0.0])
    for inertia in model.inertias[1:]:
        assert inertia.mass == pytest.approx(1.0)
        np.testing.assert_allclose(inertia.lever, [0.5, 0.0, 0.0])
        assert inertia.inertia[2, 2] == pytest.approx(1.0 / 12.0)
    np.testing.assert_allclose(two_link.torque_upper, [20.0, 10.0])
    np.testing.assert_allclose(two_link.torque_lower, [-20.0, -10.0])
    # gravity torque with the arm stretched horizontally: m g (l/2 + 3l/2), m g l/2
    g = pin.computeGeneralizedGravity(model, model.createData(), np.zeros(2))
    np.testing.assert_allclose(g, [9.81 * 2.0, 9.81 * 0.5], atol=1e-12)


@pytest.mark.parametrize("robot_name", ["two_link", "arm6"])
def test_coefficients_match_crba_nle_gravity(robot_name: str, request) -> None:
    robot = request.getfixturevalue(robot_name)
    rng = np.random.default_rng(7)
    n = robot.dof
    q_way = rng.uniform(-1.5, 1.5, size=(5, n))
    path = ct.JointPath.from_waypoints(np.linspace(0, 1, 5), q_way)
    s = rng.uniform(0, 1, size=8)
    coef = path_coefficients(robot, path, s)
    model, data = robot.model, robot.model.createData()
    for i in range(s.size):
        q, dq, ddq = coef.q[i], coef.dq[i], coef.ddq[i]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(model, data, q, dq)
        g = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(coef.g[i], g, atol=tol.PINOCCHIO_IDENTITY)
        np.testing.assert_allclose(coef.m[i], M @ dq, atol=tol.PINOCCHIO_IDENTITY)
        np.testing.assert_allclose(coef.c[i], M @ ddq + nle - g, atol=tol.PINOCCHIO_IDENTITY)


def test_rnea_matches_linear_model_at_constraint_points(circle, two_link) -> None:
    problem = ct.Problem(two_link, circle, 50, scheme="collocation")
    a = np.linspace(-3, 3, 50)
    b = np.linspace(0.1, 2, 50)
    p = problem.points
    tau_model = p.torque(a, b)
    tau_rnea = two_link.inverse_dynamics(p.q, p.dq * np.sqrt(b)[:, None], p.dq * a[:, None] + p.ddq * b[:, None])
    np.testing.assert_allclose(tau_model / two_link.torque_scale, tau_rnea / two_link.torque_scale, atol=tol.RNEA_MODEL)


def test_midpoint_scheme_evaluates_at_interval_centres(circle, two_link) -> None:
    problem = ct.Problem(two_link, circle, 10, scheme="midpoint")
    np.testing.assert_allclose(problem.points.s, 0.5 * (problem.s[:-1] + problem.s[1:]))
    assert problem.rows.F.shape == (10, 2)


@pytest.mark.parametrize("W", [2, 3, 4, 5, 9, 60])
def test_waypoint_spline_equals_scipys_cubic_spline(W: int) -> None:
    """The spline of :meth:`JointPath.from_waypoints` is scipy's ``CubicSpline`` (not-a-knot from four points,
    natural below) to rounding, with every derivative up to the third, inside and past the ends."""
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(W)
    for scale in (1e-3, 1.0, 1e3):
        s = np.cumsum(rng.uniform(0.05, 2.0, W)) * scale
        q = rng.normal(size=(W, 3))
        path = ct.JointPath.from_waypoints(s, q)
        reference = CubicSpline(s, q, axis=0, bc_type="not-a-knot" if W >= 4 else "natural")
        at = np.linspace(s[0] - 0.1 * (s[-1] - s[0]), s[-1] + 0.1 * (s[-1] - s[0]), 501)
        for order in range(4 if W > 2 else 2):
            ours, theirs = path.evaluate(at, order), reference(at, order)
            assert np.abs(ours - theirs).max() <= 1e-12 * np.abs(theirs).max(), (scale, order)
        q_all, dq_all, ddq_all = path.derivatives(at)
        assert np.array_equal(q_all, path.q(at)) and np.array_equal(dq_all, path.dq(at))
        assert np.array_equal(ddq_all, path.ddq(at))
    line = ct.JointPath.from_waypoints(np.array([0.0, 2.0]), np.array([[1.0], [5.0]]))
    assert np.array_equal(line.ddq(np.array([0.3, 1.7])), np.zeros((2, 1)))


def test_a_solve_loads_neither_scipy_interpolate_nor_optimize() -> None:
    """A cold ``cvxtopp solve`` imports what it uses: the spline is ours, and the diagnosis's LP solver loads only
    when a problem is diagnosed (docs/performance-notes.md, cold start)."""
    import subprocess
    import sys

    code = (
        "import sys, cvxtopp as ct\n"
        "r = ct.Robot.two_link()\n"
        "p = ct.JointPath.random_waypoints(2, seed=3)\n"
        "ct.solve(ct.Problem(r, p, grid=60), method='toppra-lp', solver='exact')\n"
        "print(sorted(m for m in ('scipy.interpolate', 'scipy.optimize', 'cvxpy') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["[]"]
