"""Degenerate paths (issue 7, item 5): each gives a finite, verified result or a clear error — never NaN.

* joints standing still (q′_j = 0) on a stretch, with and without Coulomb friction;
* q′ ≈ 0 everywhere (tiny motions): with acceleration limits only, time scales exactly with √ε
  (q = q0 + ε p(s) ⇒ s̈, ṡ² scale with 1/ε), so T_ε = √ε · T_1 is an exact reference;
* path lengths 1e-3 … 1e3 in s units: the duration is invariant under s ↦ λs (exact reference: λ = 1);
* a cusp (q′ = 0 for all joints at one point, the path reverses): checked against toppra (seidel);
* the ṡ cap: where nothing else bounds ṡ, ṡ_start = ṡ_end = sd_max gives T = L/sd_max exactly.

"Verified" means: grid_violation ≤ GRID_VIOLATION, every array finite, time strictly increasing.
"""

from __future__ import annotations

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import metrics
from cvxtopp.scaling import StalledProfileWarning, stalled_points

from . import tolerances as tol

N = 60
METHODS = ["socp", "toppra-lp"]
OPTIONS = {"socp": {}, "toppra-lp": {"reachable": False}}


def solve(problem: ct.Problem, method: str) -> ct.Result:
    return ct.solve(problem, method, **OPTIONS[method])


def has_exact_stage_solver() -> bool:
    from cvxtopp.formulations.toppra_stages import STAGE_SOLVERS

    return "exact" in STAGE_SOLVERS


def verified(problem: ct.Problem, result: ct.Result, *, allow_inaccurate: bool = False) -> ct.Result:
    """Assert the result is finite and within the limits; return it.

    ``allow_inaccurate``: an "inaccurate" status is acceptable when flagged (raw solver status kept) — it
    must still satisfy the limits on the grid.
    """
    if allow_inaccurate and result.status == "inaccurate":
        assert result.solver_status == "AlmostSolved"
    else:
        assert result.status == "optimal"
    assert np.isfinite(result.duration) and result.duration > 0
    assert np.isfinite(result.profile.b).all() and np.isfinite(result.profile.a).all()
    assert metrics.grid_violation(problem, result.profile) <= tol.GRID_VIOLATION
    traj = result.trajectory().sample(result.duration / 400)
    for name in ("t", "s", "sd", "sdd", "q", "dq", "ddq", "tau"):
        assert np.isfinite(getattr(traj, name)).all(), name
    assert (np.diff(traj.t) > 0).all()
    assert np.isfinite(metrics.continuous_violation(problem, result.profile))
    return result


def explicit_path(fn, s_end: float = 1.0, name: str = "explicit") -> ct.JointPath:
    """A JointPath from ``fn(s) -> (q, q′, q″)`` each of shape (P, n)."""

    def evaluate(s: np.ndarray, order: int) -> np.ndarray:
        return fn(np.asarray(s, dtype=float))[order]

    dof = fn(np.zeros(1))[0].shape[1]
    return ct.JointPath(evaluate, 0.0, s_end, dof, name)


def toppra_reference(robot: ct.Robot, path: ct.JointPath, grid: np.ndarray) -> float:
    """toppra 0.6 (seidel, collocation, torque limits only) on the same grid, as an independent oracle."""
    toppra = pytest.importorskip("toppra")
    from cvxtopp.bench.peers import seidel_duration, torque_constraint

    toppra.setup_logging("WARNING")
    return seidel_duration([torque_constraint(robot)], path, grid)


# ---------------------------------------------------------------------------------------------- still joints
def still_joint2(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q1 sweeps; q2 stands still for s < ½ and then moves as 4(s − ½)³ (C² at s = ½)."""
    u = np.maximum(s - 0.5, 0.0)
    q = np.column_stack([-0.6 + 1.2 * s, 0.4 + 4.0 * u**3])
    dq = np.column_stack([np.full_like(s, 1.2), 12.0 * u**2])
    ddq = np.column_stack([np.zeros_like(s), 24.0 * u])
    return q, dq, ddq


@pytest.fixture(scope="module")
def still_problem() -> ct.Problem:
    return ct.Problem(ct.Robot.two_link(), explicit_path(still_joint2), N, scheme="collocation")


@pytest.mark.parametrize("method", METHODS)
def test_joint_standing_still_matches_toppra(still_problem: ct.Problem, method: str) -> None:
    assert (still_problem.nodes.dq[: N // 2, 1] == 0).all()  # the stretch is really still
    result = verified(still_problem, solve(still_problem, method))
    reference = toppra_reference(still_problem.robot, still_problem.path, still_problem.s)
    if method == "toppra-lp":
        assert result.duration == pytest.approx(reference, rel=tol.ORACLE_DURATION_REL)
    else:
        assert result.duration <= reference * (1 + tol.SOCP_LE_RA_REL)


@pytest.mark.parametrize("convention", ["conservative", "toppra"])
def test_joint_standing_still_with_coulomb(convention: str) -> None:
    robot = ct.Robot.two_link(coulomb=(0.5, 0.5))
    problem = ct.Problem(robot, explicit_path(still_joint2), N, coulomb_convention=convention, scheme="collocation")
    frictionless = ct.solve(
        ct.Problem(ct.Robot.two_link(), explicit_path(still_joint2), N, scheme="collocation"), "socp"
    )
    result = verified(problem, ct.solve(problem, "socp"))
    assert result.duration >= frictionless.duration * (1 - tol.SOCP_LE_RA_REL)  # friction never helps here


def test_all_joints_still_on_a_stretch_costs_no_time() -> None:
    """q′ = 0 for every joint on s ∈ [0.4, 0.6]: ṡ runs up to the cap there, so the stretch takes ≈ 0 s."""

    def fn(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b = np.maximum(0.4 - s, 0.0), np.maximum(s - 0.6, 0.0)
        w = -(a**3) + b**3  # C² and flat on [0.4, 0.6]
        dw = 3 * a**2 + 3 * b**2
        ddw = -6 * a + 6 * b
        q = np.column_stack([0.2 + 2.0 * w, -0.3 + 3.0 * w])
        return q, np.column_stack([2.0 * dw, 3.0 * dw]), np.column_stack([2.0 * ddw, 3.0 * ddw])

    problem = ct.Problem(ct.Robot.two_link(), explicit_path(fn), 100, scheme="collocation")
    for method in METHODS:
        # b spans ~1 … 5e5 (the cap on the flat stretch): Clarabel ends "AlmostSolved" on the SOCP
        result = verified(problem, solve(problem, method), allow_inaccurate=True)
        times = np.diff(result.profile.times())
        flat = (problem.s[:-1] >= 0.4 + 1e-12) & (problem.s[1:] <= 0.6 - 1e-12)
        assert flat.sum() >= 15
        assert times[flat].sum() <= 1e-3 * result.duration


# ---------------------------------------------------------------------------------------------- tiny motions
def tiny_motion(eps: float) -> ct.JointPath:
    base = ct.JointPath.random_waypoints(2, n_waypoints=5, seed=4)
    q0 = np.array([0.3, -0.5])

    def evaluate(s: np.ndarray, order: int) -> np.ndarray:
        return (q0 if order == 0 else 0.0) + eps * base.evaluate(s, order)

    return ct.JointPath(evaluate, 0.0, 1.0, 2, f"eps{eps:g}")


@pytest.fixture(scope="module")
def acc_robot() -> ct.Robot:
    """Acceleration limits bind; torque limits so large that they never do (so T scales exactly with √ε)."""
    return ct.Robot.two_link(torque_limits=(1e4, 1e4)).with_limits(acceleration_limits=(1.0, 2.0))


TINY_OK = {"socp": [1e-3, 1e-6], "exact": [1e-3, 1e-6, 1e-9, 1e-12]}


def tiny_solve(problem: ct.Problem, how: str) -> ct.Result:
    if how == "exact":
        return ct.solve(problem, "toppra-lp", solver="exact", reachable=False)
    return solve(problem, how)


@pytest.fixture(scope="module")
def unit_motion(acc_robot: ct.Robot) -> dict[str, float]:
    problem = ct.Problem(acc_robot, tiny_motion(1.0), N, scheme="collocation")
    hows = ["socp", "toppra-lp"] + (["exact"] if has_exact_stage_solver() else [])
    return {how: verified(problem, tiny_solve(problem, how)).duration for how in hows}


@pytest.mark.parametrize(("how", "eps"), [(h, e) for h, eps in TINY_OK.items() for e in eps])
def test_tiny_motion_time_scales_with_sqrt_eps(
    acc_robot: ct.Robot, unit_motion: dict[str, float], how: str, eps: float
) -> None:
    """socp: measured within 2.4e-7 of the √ε law down to ε = 1e-6 (3.8e-6 at 1e-9, 3.2e-4 at 1e-12: the
    SOCP objective is then ~1e-6 s in absolute terms, below Clarabel's absolute gap tolerance)."""
    if how == "exact" and not has_exact_stage_solver():
        pytest.skip("the exact stage-LP backend is not registered")
    problem = ct.Problem(acc_robot, tiny_motion(eps), N, scheme="collocation")
    result = verified(problem, tiny_solve(problem, how))
    assert result.duration == pytest.approx(np.sqrt(eps) * unit_motion[how], rel=tol.DEGENERATE_SCALING_REL)
    assert result.sd.max() < 1e-2 * problem.sd_cap  # the scale-aware cap is nowhere near binding


@pytest.mark.parametrize("eps", [1e-3, 1e-9])
def test_tiny_motion_default_toppra_lp_is_right_or_says_why(
    acc_robot: ct.Robot, unit_motion: dict[str, float], eps: float
) -> None:
    """TOPP-RA through CVXPY/Clarabel has s̈ ~ 1/√ε in its stage LPs: it may fail, but never silently."""
    problem = ct.Problem(acc_robot, tiny_motion(eps), N, scheme="collocation")
    try:
        result = solve(problem, "toppra-lp")
    except ct.SolverError as exc:
        assert exc.method == "toppra-lp" and exc.status and exc.stage >= 0
        return
    verified(problem, result)
    assert result.duration == pytest.approx(np.sqrt(eps) * unit_motion["toppra-lp"], rel=tol.DEGENERATE_SCALING_REL)


# ---------------------------------------------------------------------------------------------- s units
@pytest.fixture(scope="module")
def waypoints() -> tuple[np.ndarray, np.ndarray]:
    base = ct.JointPath.random_waypoints(2, n_waypoints=6, seed=3)
    s = np.linspace(0.0, 1.0, 6)
    return s, base.q(s)


@pytest.fixture(scope="module")
def unit_length(waypoints: tuple[np.ndarray, np.ndarray]) -> dict[str, float]:
    s, q = waypoints
    problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.from_waypoints(s, q), N, scheme="collocation")
    return {m: verified(problem, solve(problem, m)).duration for m in METHODS}


@pytest.mark.parametrize(("length", "offset"), [(1e-3, 0.0), (1e-1, 0.0), (1e1, 0.0), (1e3, 0.0), (1e3, -1e3)])
@pytest.mark.parametrize("method", METHODS)
def test_duration_does_not_depend_on_the_units_of_s(
    waypoints: tuple[np.ndarray, np.ndarray], unit_length: dict[str, float], length: float, offset: float, method: str
) -> None:
    s, q = waypoints
    problem = ct.Problem(
        ct.Robot.two_link(), ct.JointPath.from_waypoints(offset + length * s, q), N, scheme="collocation"
    )
    result = verified(problem, solve(problem, method))
    rel = tol.SOCP_ACCURACY_REL if method == "socp" else tol.DEGENERATE_SCALING_REL
    assert result.duration == pytest.approx(unit_length[method], rel=rel)
    assert result.problem is problem and result.s[-1] == problem.s[-1]


# ---------------------------------------------------------------------------------------------- cusp
def cusp(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q = q0 + d (s − ½)²: every joint reverses at s = ½ (q′ = 0 for all joints there)."""
    d = np.array([1.5, -1.0])
    u = (s - 0.5)[:, None]
    return np.array([0.2, 0.6]) + d * u**2, 2.0 * d * u, np.broadcast_to(2.0 * d, (s.shape[0], 2)).copy()


@pytest.mark.parametrize("grid", [N, N + 1])  # with and without a grid point exactly on the cusp
@pytest.mark.parametrize("method", METHODS)
def test_cusp_matches_toppra(grid: int, method: str) -> None:
    problem = ct.Problem(ct.Robot.two_link(), explicit_path(cusp), grid, scheme="collocation")
    if grid % 2 == 0:
        assert (problem.nodes.dq[grid // 2] == 0).all()
    result = verified(problem, solve(problem, method))
    reference = toppra_reference(problem.robot, problem.path, problem.s)
    if method == "toppra-lp":
        # the plain greedy pass (toppra's too) stops the robot at the cusp, where every m_j = M q′ is 0; the
        # default re-runs it inside the trimmed targets and passes the cusp at speed, as the SOCP does
        with pytest.warns(StalledProfileWarning):
            plain = verified(problem, ct.solve(problem, method, reachable=False, trim=False))
        assert plain.duration == pytest.approx(reference, rel=tol.CUSP_ORACLE_REL)
        assert not stalled_points(result.profile.b, result.controllable).size
        assert result.duration < plain.duration
        socp = ct.solve(problem, "socp")
        assert result.duration == pytest.approx(socp.duration, rel=tol.CUSP_SOCP_REL)
        if has_exact_stage_solver():
            exact = ct.solve(problem, "toppra-lp", solver="exact", reachable=False)
            assert result.duration == pytest.approx(exact.duration, rel=tol.ORACLE_DURATION_REL)
    else:
        assert result.duration <= reference * (1 + tol.SOCP_LE_RA_REL)


def test_cusp_with_coulomb_and_velocity_limits() -> None:
    robot = ct.Robot.two_link(coulomb=(0.3, 0.3)).with_limits(velocity_limits=(3.0, 3.0))
    problem = ct.Problem(robot, explicit_path(cusp), N, scheme="collocation")
    verified(problem, ct.solve(problem, "socp"))


# ---------------------------------------------------------------------------------------------- the ṡ cap
def test_explicit_sd_max_gives_the_closed_form_duration() -> None:
    """Huge limits, ṡ_start = ṡ_end = sd_max: the optimum cruises at the cap, T = L / sd_max."""
    robot = ct.Robot.two_link(torque_limits=(1e6, 1e6))
    path = ct.JointPath.random_waypoints(2, seed=5)
    sd_max = 0.7
    problem = ct.Problem(robot, path, N, sd_start=sd_max, sd_end=sd_max, sd_max=sd_max, scheme="collocation")
    for method in METHODS:
        result = verified(problem, solve(problem, method))
        assert result.duration == pytest.approx(path.length / sd_max, rel=tol.DEGENERATE_SCALING_REL)


def test_default_cap_is_scale_aware(waypoints: tuple[np.ndarray, np.ndarray]) -> None:
    """The default cap is a joint speed: ṡ·max‖q′‖∞ ≤ SD_CAP_JOINT_SPEED, whatever the units of s."""
    from cvxtopp.problem import SD_CAP_JOINT_SPEED

    s, q = waypoints
    caps = []
    for length in (1e-3, 1.0, 1e3):
        problem = ct.Problem(ct.Robot.two_link(), ct.JointPath.from_waypoints(length * s, q), N, scheme="collocation")
        speed = problem.sd_cap * np.abs(problem.nodes.dq).max()
        assert speed == pytest.approx(SD_CAP_JOINT_SPEED, rel=1e-12)
        caps.append(problem.sd_cap / length)
    assert np.ptp(caps) <= 1e-9 * max(caps)
