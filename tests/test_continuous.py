"""Continuous-time feasibility: the interpolation scheme, the dense check and certified results.

The brute-force reference (:func:`cvxtopp.feasibility.brute_force_excess`) calls pinocchio's own ``rnea`` point
by point and shares no code with the dense check or :mod:`cvxtopp.rnea`.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import cvxtopp as ct
from cvxtopp import metrics
from cvxtopp.certify import exchange_points
from cvxtopp.errors import InvalidInputError
from cvxtopp.feasibility import brute_force_excess, dense_check
from cvxtopp.problem import InteriorPoints
from cvxtopp.rnea import inverse_dynamics, tree_model

from . import tolerances as tol
from .models import unaligned_chain

#: samples per interval of the brute-force references
BRUTE = 120


@pytest.fixture(scope="module")
def arm6_path() -> ct.JointPath:
    return ct.JointPath.random_waypoints(6, seed=4)


def test_batch_rnea_equals_pinocchio() -> None:
    rng = np.random.default_rng(3)
    for robot in (ct.Robot.arm6(), ct.Robot.two_link()):
        model, data = robot.model, robot.model.createData()
        assert tree_model(model) is not None
        q, v, a = (rng.normal(size=(50, robot.dof)) for _ in range(3))
        ours = inverse_dynamics(model, q, v, a)
        ref = np.array([pin.rnea(model, data, q[i], v[i], a[i]) for i in range(50)])
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * max(1.0, float(np.abs(ref).max())))


@pytest.mark.parametrize("scheme", ["collocation", "interpolation"])
def test_dense_check_equals_brute_force_rnea(arm6_path, scheme: str) -> None:
    """The dense check (16 points, local maxima, breakpoints) never finds less than the brute-force samples
    (120 per interval) and agrees with them to their own resolution."""
    robot = ct.Robot.arm6()
    problem = ct.Problem(robot, arm6_path, 60, scheme=scheme)
    result = ct.solve(problem, "socp", certify=False)
    check = dense_check(problem, result.profile)
    brute = brute_force_excess(problem, result.profile)
    assert brute > 1e-4  # the grid-only profile does leave the limits between grid points
    assert check.worst >= brute - 1e-12
    assert check.worst <= brute * (1 + 1e-3)  # a maximum between two brute-force samples
    assert result.feasibility == "grid-only" and result.continuous_excess == pytest.approx(check.worst, rel=1e-12)


def test_dense_check_finds_a_kink_at_a_breakpoint() -> None:
    """A waypoint spline's q″ has kinks at its knots; a maximum on one is found exactly (no parabola can)."""
    robot = ct.Robot.arm6().with_limits(velocity_limits=None)
    path = ct.JointPath.random_waypoints(6, seed=2)
    assert path.breakpoints.size == 4
    problem = ct.Problem(robot, path, 40, scheme="collocation")
    profile = ct.solve(problem, "socp", certify=False).profile
    check = dense_check(problem, profile)
    knots = path.breakpoints
    k = np.searchsorted(problem.s, knots, side="right") - 1
    theta = (knots - problem.s[k]) / problem.delta[k]
    from cvxtopp.feasibility import excess_at

    at_knots = excess_at(problem, profile, k, theta)
    for i in range(knots.size):
        assert np.all(check.excess[k[i]] >= at_knots[i] - 1e-15)


@pytest.mark.parametrize(
    ("method", "solver"), [("socp", None), ("toppra-lp", None), ("toppra-lp", "exact"), ("smooth-socp", None)]
)
@pytest.mark.parametrize("limits", ["torque", "urdf"])
def test_default_solve_is_certified_on_arm6(arm6_path, method: str, solver: str | None, limits: str) -> None:
    robot = ct.Robot.arm6() if limits == "urdf" else ct.Robot.arm6().with_limits(velocity_limits=None)
    problem = ct.Problem(robot, arm6_path, 80)
    options = {"max_jump": 0.5} if method == "smooth-socp" else {}
    result = ct.solve(problem, method, solver=solver, **options)
    assert result.status == "optimal" and result.feasibility == "certified"
    assert result.continuous_excess <= tol.CONTINUOUS_LIMIT
    assert brute_force_excess(problem, result.profile, 60) <= tol.CONTINUOUS_LIMIT
    assert metrics.grid_violation(result.problem, result.profile) <= tol.GRID_VIOLATION
    if method != "toppra-lp":  # an optimum with more rows is never faster (the greedy pass is not an optimiser)
        plain = ct.solve(problem, method, solver=solver, certify=False, **options)
        same_grid = ct.solve(problem, method, solver=solver, refine=False, **options)
        assert same_grid.feasibility == "certified" and same_grid.problem.N == problem.N
        assert same_grid.duration >= plain.duration * (1 - 1e-9)
        # the split intervals around the switches buy back time: shorter than certified on the given grid
        assert result.problem.N > problem.N and result.duration < same_grid.duration


@pytest.mark.parametrize("smoother", ["bezier", "improved-bezier"])
def test_smoothers_keep_the_certificate_on_the_circle(smoother: str) -> None:
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 300)
    base = ct.solve(problem, "socp")
    smoothed = ct.smooth(base, smoother)
    assert smoothed.feasibility == "certified" and smoothed.continuous_excess <= tol.CONTINUOUS_LIMIT
    assert brute_force_excess(problem, smoothed.profile, 60) <= tol.CONTINUOUS_LIMIT
    assert metrics.torque_jump(smoothed.problem, smoothed.profile) < 0.5 * metrics.torque_jump(
        base.problem, base.profile
    )


def test_collocation_is_marked_grid_only_and_shorter() -> None:
    """The seed's scheme: limits at the grid points only, so the profile is faster than the certified one."""
    circle = ct.JointPath.two_link_circle()
    colloc = ct.solve(ct.Problem(ct.Robot.two_link(), circle, 300, scheme="collocation"), "socp")
    assert colloc.status == "optimal" and colloc.feasibility == "grid-only"
    assert colloc.continuous_excess > 1e-3 and colloc.exchange_rounds == 0  # checked, not exchanged
    certified = ct.solve(ct.Problem(ct.Robot.two_link(), circle, 300), "socp")
    assert certified.feasibility == "certified"
    assert colloc.duration < certified.duration


def test_certify_on_collocation_holds_too() -> None:
    """The exchange rounds certify any scheme; collocation needs the rows at the far ends too."""
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 200, scheme="collocation")
    result = ct.solve(problem, "toppra-lp", solver="exact", certify=True)
    assert result.feasibility == "certified" and result.exchange_rounds >= 1
    assert brute_force_excess(problem, result.profile, 60) <= tol.CONTINUOUS_LIMIT


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_friction_and_kinematic_limits_are_certified(method: str) -> None:
    robot = ct.Robot.two_link().with_limits(
        coulomb=(0.7, 0.2), viscous=(2.0, 1.0), velocity_limits=(3.0, 4.0), acceleration_limits=(40.0, 60.0)
    )
    problem = ct.Problem(robot, ct.JointPath.two_link_circle(), 150)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = ct.solve(problem, method, solver="exact" if method == "toppra-lp" else None)
    assert result.feasibility == "certified"
    assert brute_force_excess(problem, result.profile, 60) <= tol.CONTINUOUS_LIMIT


def test_socp_is_the_optimum_of_the_certified_problem(arm6_path) -> None:
    """On the problem toppra-lp's exchange ended with (same grid, same rows), the SOCP is no slower."""
    robot = ct.Robot.arm6().with_limits(velocity_limits=None)
    toppra = ct.solve(ct.Problem(robot, arm6_path, 100), "toppra-lp", solver="exact")
    socp = ct.solve(toppra.problem, "socp", certify=False)
    assert socp.duration <= toppra.duration * (1 + tol.ORACLE_DURATION_REL)


def test_exchange_points_spread_and_neighbours() -> None:
    """Rows at the worst point, spread over the interval by the size of the excess, on the neighbours too."""
    from cvxtopp.feasibility import ContinuousCheck

    excess = np.full((5, 2), -0.1)
    excess[2, 1] = 4e-6  # √(4e-6 / 2e-7) ≈ 4.5: the worst point and 4 spread rows
    theta = np.full((5, 2), 0.5)
    theta[2, 1] = 0.3
    pts = exchange_points(ContinuousCheck(excess, theta, (("torque", 0), ("torque", 1)), 16, 0))
    assert set(pts.stage.tolist()) == {1, 2, 3} and set(pts.channel.tolist()) == {1}
    on2 = np.sort(pts.theta[pts.stage == 2])
    np.testing.assert_allclose(on2, np.sort([0.3, 0.2, 0.4, 0.6, 0.8]))


def test_interior_points_are_validated() -> None:
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 20)
    with pytest.raises(InvalidInputError, match="interior.theta"):
        InteriorPoints(stage=[1], theta=[1.5], channel=[0])
    with pytest.raises(InvalidInputError, match="interior.stage"):
        problem.with_interior(InteriorPoints(stage=[20], theta=[0.5], channel=[0]))
    with pytest.raises(InvalidInputError, match="interior.channel"):
        problem.with_interior(InteriorPoints(stage=[3], theta=[0.5], channel=[2]))
    with pytest.raises(InvalidInputError, match="scheme"):
        ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 20, scheme="trapezoid")


def test_interior_rows_hold_where_they_are_placed() -> None:
    """A row at s_k + θΔ_k is the limit there: its value is the RNEA torque of the profile at that point."""
    robot = ct.Robot.two_link()
    problem = ct.Problem(robot, ct.JointPath.two_link_circle(), 30)
    profile = ct.solve(problem, "socp", certify=False).profile
    pts = InteriorPoints(stage=[4, 9, 9], theta=[0.25, 0.5, 0.9], channel=[0, 1, 1])
    augmented = problem.with_interior(pts)
    rows = augmented.rows
    value = rows.value(profile.a, augmented.b_hat(profile.b))
    for k, th, c in ((4, 0.25, 0), (9, 0.5, 1), (9, 0.9, 1)):
        s = problem.s[k] + th * problem.delta[k]
        b = profile.b[k] + 2 * profile.a[k] * th * problem.delta[k]
        q, dq, ddq = (problem.path.evaluate(np.array([s]), o)[0] for o in range(3))
        tau = pin.rnea(robot.model, robot.model.createData(), q, dq * np.sqrt(b), dq * profile.a[k] + ddq * b)
        norm = tau[c] / robot.torque_scale[c]
        # the row (value + g-shift) reproduces τ_j/τmax_j: some column of point k does
        shifted = value[k] - rows.hi[k] + robot.torque_upper[c] / robot.torque_scale[c]
        assert np.min(np.abs(shifted - norm)) <= 1e-10


def test_an_unfinished_certificate_is_never_optimal() -> None:
    """Without exchange rounds the interpolation profile keeps its O(Δ²) excess: inaccurate, warned, noted."""
    from cvxtopp.certify import ContinuityWarning, certified_solve

    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 100)
    with pytest.warns(ContinuityWarning, match="not certified after 0 exchange rounds"):
        result = certified_solve(problem, lambda p: ct.solve(p, "socp", certify=False), max_rounds=0, refine=False)
    assert result.status == "inaccurate" and result.feasibility == "grid-only"
    assert result.continuous_excess > tol.CONTINUOUS_LIMIT


def test_refined_grid_splits_around_switches_and_keeps_the_points() -> None:
    from cvxtopp.certify import REFINE_FACTOR, on_grid, refined_grid

    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 200, scheme="collocation")
    profile = ct.solve(problem, "socp").profile
    grid = refined_grid(problem, profile)
    assert grid is not None and grid[0] == problem.s[0] and grid[-1] == problem.s[-1]
    assert np.all(np.diff(grid) > 0) and np.isin(problem.s, grid).all()  # every old node stays
    assert problem.N < grid.size - 1 < 1.5 * problem.N
    assert np.diff(grid).min() == pytest.approx(problem.delta.min() / REFINE_FACTOR)
    pts = InteriorPoints(stage=[0, 57, 199], theta=[0.3, 0.5, 1.0], channel=[0, 1, 0])
    moved = on_grid(pts, problem.s, grid)
    s_old = problem.s[pts.stage] + pts.theta * problem.delta[pts.stage]
    s_new = grid[moved.stage] + moved.theta * np.diff(grid)[moved.stage]
    np.testing.assert_allclose(s_new, s_old, rtol=0, atol=1e-12)


def test_cli_warns_for_a_grid_only_scheme(capsys) -> None:
    from cvxtopp import cli

    code = cli.main(["solve", "--robot", "two-link", "--path", "circle", "--grid", "100", "--scheme", "collocation"])
    captured = capsys.readouterr()
    assert code == 0 and "grid-only" in captured.out
    assert captured.err.count("cvxtopp: warning: grid-feasible only") == 1


def test_batch_rnea_general_axes_and_prismatic_joints() -> None:
    """The compiled RNEA's other branches: a revolute joint about a general axis and a prismatic one."""
    model = unaligned_chain()
    tree = tree_model(model)
    assert tree is not None and tree.principal.tolist() == [-1, 2, 1, -1]
    rng = np.random.default_rng(8)
    q, v, a = (rng.normal(size=(40, model.nv)) for _ in range(3))
    data = model.createData()
    ref = np.array([pin.rnea(model, data, q[i], v[i], a[i]) for i in range(40)])
    np.testing.assert_allclose(inverse_dynamics(model, q, v, a), ref, rtol=0, atol=1e-11 * np.abs(ref).max())
