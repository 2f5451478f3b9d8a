"""Both formulations against each other, a closed form, toppra (optional oracle) and the seed."""

from __future__ import annotations

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import metrics
from cvxtopp.result import profile_duration

from . import tolerances as tol
from .models import line, unit_mass

SEED_ORIGINAL = 1.4788  # seed §4, Fig. 13


@pytest.fixture(scope="module")
def circle_results(two_link, circle):
    problem = ct.Problem(two_link, circle, 1000, scheme="collocation")
    return problem, ct.solve(problem, "socp"), ct.solve(problem, "toppra-lp", reachable=True)


@pytest.fixture(scope="module")
def arm6_results(arm6, random6):
    problem = ct.Problem(arm6, random6, 1000, scheme="collocation")
    return problem, ct.solve(problem, "socp"), ct.solve(problem, "toppra-lp", reachable=False)


@pytest.mark.parametrize("case", ["circle_results", "arm6_results"])
def test_socp_never_exceeds_toppra_lp_and_is_close(case: str, request) -> None:
    problem, socp, ra = request.getfixturevalue(case)
    assert socp.status == ra.status == "optimal"
    assert socp.duration <= ra.duration * (1 + tol.SOCP_LE_RA_REL)
    assert ra.duration / socp.duration - 1 <= tol.SOCP_RA_CLOSE_REL
    for result in (socp, ra):
        assert metrics.grid_violation(problem, result.profile) <= tol.GRID_VIOLATION
        cont = metrics.continuous_violation(problem, result.profile)
        assert np.isfinite(cont) and cont == pytest.approx(result.continuous_excess)  # O(Δ), never hidden


def test_seed_scenario_duration(circle_results) -> None:
    _, socp, ra = circle_results
    assert abs(ra.duration / SEED_ORIGINAL - 1) <= tol.SEED_DURATION_REL
    assert ra.duration == pytest.approx(1.467044, abs=2e-6)  # the README quotes this number


def test_toppra_lp_exposes_sets(circle_results) -> None:
    problem, _, ra = circle_results
    K, L = ra.controllable, ra.reachable
    assert K.shape == L.shape == (problem.N + 1, 2)
    b = ra.profile.b
    slack = 1e-7 * max(1.0, b.max())
    assert (K[:, 0] - slack <= b).all() and (b <= K[:, 1] + slack).all()
    assert (L[:, 0] - slack <= b).all() and (b <= L[:, 1] + slack).all()
    # the greedy profile touches the controllable upper bound somewhere on each decelerating stretch
    assert np.isclose(b, K[:, 1], atol=1e-7 * b.max()).sum() > problem.N // 10


def test_gap_shrinks_with_grid(two_link, circle) -> None:
    gaps = []
    for n in (50, 200, 800):
        problem = ct.Problem(two_link, circle, n, scheme="collocation")
        socp = ct.solve(problem, "socp")
        ra = ct.solve(problem, "toppra-lp", reachable=False)
        gaps.append(metrics.gap(ra.duration, socp.duration))
    assert all(g >= -tol.SOCP_LE_RA_REL for g in gaps)
    assert gaps[0] > gaps[1] > gaps[2]


@pytest.mark.parametrize("scheme", ["collocation", "midpoint"])
def test_both_schemes_are_feasible_and_ordered(two_link, circle, scheme: str) -> None:
    problem = ct.Problem(two_link, circle, 150, scheme=scheme)
    socp = ct.solve(problem, "socp")
    ra = ct.solve(problem, "toppra-lp", reachable=False)
    assert socp.duration <= ra.duration * (1 + tol.SOCP_LE_RA_REL)
    for result in (socp, ra):
        assert metrics.grid_violation(problem, result.profile) <= tol.GRID_VIOLATION


@pytest.mark.parametrize("n", [100, 400, 1600])
@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_closed_form_unit_mass(method: str, n: int) -> None:
    """Rest to rest over L with |τ| ≤ F: T* = 2√(L/F)."""
    length, force = 2.0, 3.0
    exact = 2.0 * np.sqrt(length / force)
    problem = ct.Problem(unit_mass(force), line(length), n, scheme="collocation")
    result = ct.solve(problem, method, **({"reachable": False} if method == "toppra-lp" else {}))
    assert abs(result.duration / exact - 1) <= 1e-6
    assert metrics.grid_violation(problem, result.profile) <= tol.GRID_VIOLATION


def test_closed_form_converges_on_uneven_grids() -> None:
    """On odd N the switch falls inside an interval: the error is O(1/N²) and shrinks with N."""
    length, force = 2.0, 3.0
    exact = 2.0 * np.sqrt(length / force)
    errors = []
    for n in (101, 401, 1601):
        problem = ct.Problem(unit_mass(force), line(length), n, scheme="collocation")
        errors.append(ct.solve(problem, "socp").duration / exact - 1)
    assert all(e >= -1e-9 for e in errors)
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-5


def test_trajectory_time_and_torques(circle_results, two_link) -> None:
    problem, socp, _ = circle_results
    traj = socp.trajectory().sample(1e-3)
    assert (np.diff(traj.t) > 0).all()
    assert traj.t[-1] == pytest.approx(socp.duration, rel=1e-12)
    np.testing.assert_allclose(traj.q[-1], problem.path.q(problem.s[-1])[0], atol=1e-9)
    np.testing.assert_allclose(traj.q[0], problem.path.q(problem.s[0])[0], atol=1e-12)
    # the sampled s(t) reaches each grid point at that grid point's time
    times = socp.profile.times()
    k = 500
    sub = ct.Result.trajectory(socp).sample(dt=times[k] / 50)
    idx = np.argmin(np.abs(sub.t - times[k]))
    assert sub.s[idx] == pytest.approx(problem.s[k], abs=1e-6)


def test_torque_jump_of_bang_bang_is_about_two(circle_results) -> None:
    _, _, ra = circle_results
    assert 1.5 < metrics.torque_jump(ra.problem, ra.profile) < 2.2


def test_unknown_method_and_solver_list_valid_names(two_link, circle) -> None:
    problem = ct.Problem(two_link, circle, 20, scheme="collocation")
    with pytest.raises(ct.InvalidInputError, match="valid: .*socp.*toppra-lp"):
        ct.solve(problem, "nope")
    with pytest.raises(ct.InvalidInputError, match="valid: .*CLARABEL"):
        ct.solve(problem, "socp", solver="NOPE")
    assert {"socp", "toppra-lp"} <= set(ct.available_methods())


def test_other_conic_solver_gives_same_optimum(two_link, circle) -> None:
    from cvxtopp.formulations import conic_solvers

    others = [s for s in conic_solvers() if s != "CLARABEL"]
    if not others:
        pytest.skip("no second conic solver installed")
    problem = ct.Problem(two_link, circle, 200, scheme="collocation")
    ref = ct.solve(problem, "socp").duration
    other = ct.solve(problem, "socp", solver=others[0])
    assert other.solver == others[0]
    assert other.duration == pytest.approx(ref, rel=1e-4)  # first-order solvers are less precise


# ----------------------------------------------------------------------------- toppra oracle
def toppra_duration(robot: ct.Robot, path: ct.JointPath, n: int, scheme: str = "collocation") -> float:
    ta = pytest.importorskip("toppra")
    from cvxtopp.bench.peers import seidel_duration, torque_constraint

    ta.setup_logging("WARNING")
    grid = np.linspace(path.s_start, path.s_end, n + 1)
    return seidel_duration([torque_constraint(robot, scheme=scheme)], path, grid)


@pytest.mark.parametrize("case", ["circle_results", "arm6_results"])
def test_toppra_lp_matches_toppra(case: str, request) -> None:
    problem, _, ra = request.getfixturevalue(case)
    reference = toppra_duration(problem.robot, problem.path, problem.N)
    assert abs(ra.duration / reference - 1) <= tol.ORACLE_DURATION_REL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_interpolation_scheme_matches_toppra_interpolation(two_link, circle, seed: int) -> None:
    """toppra-lp (both stage solvers) in our interpolation scheme equals toppra's Interpolation (seidel) on the
    same grid; the SOCP, the optimum of the same discrete problem, is no slower."""
    if seed == 0:
        robot, path, n = two_link, circle, 1000
    else:
        robot, path, n = (
            ct.Robot.arm6().with_limits(velocity_limits=None),
            ct.JointPath.random_waypoints(6, seed=seed),
            500,
        )
    problem = ct.Problem(robot, path, n, scheme="interpolation")
    reference = toppra_duration(robot, path, n, scheme="interpolation")
    for solver in (None, "exact"):
        ra = ct.solve(problem, "toppra-lp", solver=solver, certify=False, reachable=False, trim=False)
        assert abs(ra.duration / reference - 1) <= tol.ORACLE_DURATION_REL
    socp = ct.solve(problem, "socp", certify=False)
    assert socp.duration <= ra.duration * (1 + tol.SOCP_LE_RA_REL)


def test_polish_removes_small_row_excess_exactly(circle_results) -> None:
    from cvxtopp.formulations.polish import polish

    problem, socp, _ = circle_results
    b = socp.profile.b.copy()
    b[1:4] *= 1 + 1e-6  # the interior-point failure mode: small b near a fixed end, slightly too high
    b[-4:-1] *= 1 + 1e-6
    assert metrics.grid_violation(problem, ct.Profile.from_b(problem.s, b)) > 1e-10  # really perturbed
    fixed, moved, ok = polish(problem, b)
    assert ok and 0 < moved < 1e-6
    assert metrics.grid_violation(problem, ct.Profile.from_b(problem.s, fixed)) <= 1e-12
    assert profile_duration(problem.s, fixed) == pytest.approx(profile_duration(problem.s, b), rel=1e-6)


def test_a_limit_breaking_solver_result_is_never_optimal(two_link, circle) -> None:
    from cvxtopp.formulations import conic_solvers

    if "SCS" not in conic_solvers():
        pytest.skip("SCS not installed")
    problem = ct.Problem(two_link, circle, 100, scheme="collocation")
    with pytest.warns(UserWarning):
        result = ct.solve(problem, "socp", solver="SCS")
    violation = metrics.grid_violation(problem, result.profile)
    assert result.grid_violation == violation  # the re-check is recorded
    assert result.status == "inaccurate" or violation <= tol.GRID_VIOLATION
