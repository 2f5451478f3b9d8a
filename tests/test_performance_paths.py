"""The fast paths give the same numbers as the slow ones (no timings here: speed lives in benchmarks/peers.py).

* the exact stage backend (Fourier–Motzkin, numba or plain Python) against scipy's HiGHS on random stage LPs,
  against the CVXPY path (sets and profile), and its whole-pass kernels against its own per-LP interface;
* the CVXPY stage path through Clarabel's data update against CVXPY's ordinary DPP re-solve;
* the direct (scaled, pruned) Clarabel SOCP against the CVXPY model, its row pruning (box test, and the exact
  polygon test over K ∩ L with its certificate) and maximum velocity curve against independent LPs.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

import cvxtopp as ct
from cvxtopp import metrics
from cvxtopp.formulations import SolverSettings, socp_direct, stage_exact
from cvxtopp.formulations.clarabel_setup import ATTEMPTS
from cvxtopp.formulations.feasible_sets import point_bounds
from cvxtopp.formulations.socp import SocpModel
from cvxtopp.formulations.socp_direct import DirectClarabelSocp
from cvxtopp.formulations.socp_split import SplitTuning
from cvxtopp.formulations.toppra_stages import STAGE_SOLVERS, StageData, register_stage_solver

from . import tolerances as tol


def _set_scale(*arrays: np.ndarray) -> float:
    return max(1.0, *(float(np.nanmax(np.abs(a))) for a in arrays))


@pytest.fixture(scope="module")
def circle100(two_link, circle) -> ct.Problem:
    return ct.Problem(two_link, circle, 100, scheme="collocation")


@pytest.fixture(scope="module")
def arm6_vel_midpoint() -> ct.Problem:
    """URDF velocity limits on: most of the profile rides the velocity cap."""
    return ct.Problem(ct.Robot.arm6(), ct.JointPath.random_waypoints(6, seed=2), 80, scheme="midpoint")


@pytest.fixture(scope="module")
def arm6_torque(arm6, random6) -> ct.Problem:
    return ct.Problem(arm6, random6, 120, scheme="collocation")


# ---------------------------------------------------------------------------------------------- exact backend
def _linprog_stage(data: StageData, k: int, c, xlo, xhi, tlo, thi) -> tuple[float, bool]:
    """The same stage LP by HiGHS: rows as two-sided inequalities in (u, x)."""
    A = np.column_stack([data.Au[k], data.Ax[k]])
    A_ub = np.vstack([A, -A, [data.two_delta[k], 1.0], [-data.two_delta[k], -1.0]])
    b_ub = np.concatenate([data.hi[k], -data.lo[k], [thi, -tlo]])
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None), (xlo, xhi)], method="highs")
    return (float(res.fun) if res.status == 0 else np.nan), res.status == 0


def test_exact_stage_lp_matches_highs(arm6_torque) -> None:
    data = StageData.linear(arm6_torque)
    solver = stage_exact.ExactStageSolver(data, {})
    rng = np.random.default_rng(7)
    checked = infeasible = 0
    for _ in range(60):
        k = int(rng.integers(data.N))
        xhi = float(rng.uniform(0.0, 3.0))
        xlo = float(rng.uniform(0.0, xhi))
        tlo = float(rng.uniform(0.0, 3.0))
        thi = tlo + float(rng.uniform(0.0, 2.0))
        angle = rng.uniform(0, 2 * np.pi)
        c = (float(np.cos(angle)), float(np.sin(angle)))
        z, out = solver.lp2(k, c, xlo, xhi, tlo, thi)
        ref, feasible = _linprog_stage(data, k, c, xlo, xhi, tlo, thi)
        assert out.ok == feasible
        if feasible:
            checked += 1
            assert c[0] * z[0] + c[1] * z[1] == pytest.approx(ref, abs=tol.EXACT_VS_HIGHS)
            # the returned point is feasible
            rows = data.Au[k] * z[0] + data.Ax[k] * z[1]
            assert np.all(rows <= data.hi[k] + tol.EXACT_VS_HIGHS) and np.all(rows >= data.lo[k] - tol.EXACT_VS_HIGHS)
        else:
            infeasible += 1
    assert checked >= 10 and infeasible >= 1  # both branches exercised


def test_exact_lp1_matches_highs(arm6_torque) -> None:
    data = StageData.linear(arm6_torque)
    solver = stage_exact.ExactStageSolver(data, {})
    K = ct.solve(arm6_torque, "toppra-lp", solver="exact", reachable=False).controllable
    for k in (0, 17, 60, data.N - 1):
        x = 0.5 * (K[k, 0] + K[k, 1])
        tlo, thi = K[k + 1]
        u, out = solver.lp1(k, x, tlo, thi)
        A_ub = np.concatenate([data.Au[k], -data.Au[k], [data.two_delta[k], -data.two_delta[k]]])[:, None]
        b_ub = np.concatenate([data.hi[k] - data.Ax[k] * x, data.Ax[k] * x - data.lo[k], [thi - x, x - tlo]])
        res = linprog([-1.0], A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)], method="highs")
        assert out.ok and res.status == 0
        assert u == pytest.approx(-res.fun, abs=tol.EXACT_VS_HIGHS)


@pytest.mark.parametrize("case", ["circle100", "arm6_vel_midpoint", "arm6_torque"])
def test_exact_matches_cvxpy_sets_and_profile(case: str, request) -> None:
    problem = request.getfixturevalue(case)
    exact = ct.solve(problem, "toppra-lp", solver="exact", reachable=True)
    cvx = ct.solve(problem, "toppra-lp", reachable=True)
    assert exact.status == cvx.status == "optimal" and exact.solver == "exact"
    scale = _set_scale(cvx.controllable)
    assert np.max(np.abs(exact.controllable - cvx.controllable)) <= tol.EXACT_VS_CVXPY_SETS * scale
    assert np.array_equal(np.isnan(exact.reachable), np.isnan(cvx.reachable))
    assert np.nanmax(np.abs(exact.reachable - cvx.reachable)) <= tol.EXACT_VS_CVXPY_SETS * scale
    assert np.max(np.abs(exact.profile.b - cvx.profile.b)) <= tol.EXACT_VS_CVXPY_SETS * scale
    assert exact.duration == pytest.approx(cvx.duration, rel=tol.FAST_PATH_DURATION_REL)
    assert metrics.grid_violation(problem, exact.profile) <= tol.GRID_VIOLATION


class _PerLpExact(stage_exact.ExactStageSolver):
    """The exact backend without its whole-pass kernels: Passes drives lp2/lp1 stage by stage."""

    controllable_sets = None
    greedy_forward = None
    reachable_sets = None


def test_exact_whole_pass_kernels_equal_per_lp_interface(arm6_vel_midpoint) -> None:
    register_stage_solver("exact-per-lp", lambda data, options: _PerLpExact(data, options))
    try:
        fast = ct.solve(arm6_vel_midpoint, "toppra-lp", solver="exact", reachable=True)
        slow = ct.solve(arm6_vel_midpoint, "toppra-lp", solver="exact-per-lp", reachable=True)
    finally:
        STAGE_SOLVERS.pop("exact-per-lp")
    scale = _set_scale(slow.controllable)
    assert np.max(np.abs(fast.controllable - slow.controllable)) <= tol.EXACT_KERNELS * scale
    assert np.nanmax(np.abs(fast.reachable - slow.reachable)) <= tol.EXACT_KERNELS * scale
    assert np.max(np.abs(fast.profile.b - slow.profile.b)) <= tol.EXACT_KERNELS * scale
    assert fast.iterations == slow.iterations


@pytest.mark.skipif(not stage_exact.HAVE_NUMBA, reason="numba not installed: the plain-Python kernels run anyway")
def test_exact_plain_python_fallback_equals_compiled(circle100) -> None:
    data = StageData.linear(circle100)
    args = (data.Au, data.Ax, data.lo, data.hi, data.two_delta, data.x_upper, circle100.b_end)
    K_jit, K_py = np.empty((data.N + 1, 2)), np.empty((data.N + 1, 2))
    assert stage_exact._controllable(*args, K_jit) == -1
    # py_func is the uncompiled Python function; its callees stay compiled, so also check one directly
    assert stage_exact._controllable.py_func(*args, K_py) == -1
    np.testing.assert_array_equal(K_jit, K_py)
    a, b, c = np.empty(12), np.empty(12), np.empty(12)
    m = stage_exact._fill(data.Au[3], data.Ax[3], data.lo[3], data.hi[3], data.two_delta[3], 0.0, 2.0, 0.1, 0.9,
                          0.0, 1.0, a, b, c)  # fmt: skip
    assert stage_exact._project(a, b, c, m) == stage_exact._project.py_func(a, b, c, m)


def test_exact_backend_rejects_options(circle100) -> None:
    with pytest.raises(ct.InvalidInputError):
        ct.solve(circle100, "toppra-lp", solver="exact", settings={"solver_options": {"tol_feas": 1e-9}})


def test_exact_reports_infeasible_like_cvxpy(two_link, circle) -> None:
    weak = two_link.with_limits(torque_limits=np.array([1.0, 1.0]))  # cannot even hold the arm up
    problem = ct.Problem(weak, circle, 40, scheme="collocation")
    with pytest.raises(ct.CvxtoppError) as exact_err:
        ct.solve(problem, "toppra-lp", solver="exact")
    with pytest.raises(ct.CvxtoppError) as cvx_err:
        ct.solve(problem, "toppra-lp")
    assert type(exact_err.value) is type(cvx_err.value)


# ---------------------------------------------------------------------------------------------- CVXPY stage LPs
def test_cvxpy_data_update_path_equals_dpp_resolve(circle100) -> None:
    direct = ct.solve(circle100, "toppra-lp")
    dpp = ct.solve(circle100, "toppra-lp", settings={"direct": False})
    assert direct.solver_status == "Solved" and dpp.solver_status == "Solved"  # Clarabel's own status
    assert direct.duration == pytest.approx(dpp.duration, rel=tol.FAST_PATH_DURATION_REL)
    scale = _set_scale(dpp.controllable)
    assert np.max(np.abs(direct.controllable - dpp.controllable)) <= tol.IPM_SETS * scale


# ---------------------------------------------------------------------------------------------- SOCP
@pytest.mark.parametrize("case", ["circle100", "arm6_vel_midpoint", "arm6_torque"])
def test_direct_socp_equals_cvxpy_model(case: str, request) -> None:
    problem = request.getfixturevalue(case)
    direct = ct.solve(problem, "socp")
    model = ct.solve(problem, "socp", settings={"socp_backend": "cvxpy"})
    assert direct.status == "optimal" and direct.solver_status == "Solved"
    assert direct.duration == pytest.approx(model.duration, rel=tol.FAST_PATH_DURATION_REL)
    assert metrics.grid_violation(problem, direct.profile) <= tol.GRID_VIOLATION
    # the global optimum is never slower than the greedy TOPP-RA profile
    ra = ct.solve(problem, "toppra-lp", solver="exact", reachable=False)
    assert direct.duration <= ra.duration * (1 + tol.SOCP_LE_RA_REL)


def test_direct_socp_on_velocity_capped_arm6_is_solved() -> None:
    """The case that ended "AlmostSolved" on most seeds before the scaled, pruned direct build."""
    problem = ct.Problem(ct.Robot.arm6(), ct.JointPath.random_waypoints(6, seed=2), 300, scheme="collocation")
    result = ct.solve(problem, "socp")
    assert result.solver_status == "Solved" and result.status == "optimal"
    assert metrics.grid_violation(problem, result.profile) <= tol.GRID_VIOLATION
    on_cap = np.mean(result.profile.b[1:-1] >= problem.b_upper[1:-1] * (1 - 1e-6))
    assert on_cap > 0.5  # the scenario really is dominated by the velocity cap


def test_point_bounds_match_highs(arm6_vel_midpoint) -> None:
    problem = arm6_vel_midpoint
    rows = problem.rows
    cap = 0.5 * (problem.b_upper[:-1] + problem.b_upper[1:])
    b_lo, b_hi, a_lo, a_hi = point_bounds(rows.F, rows.G, rows.lo, rows.hi, cap)
    for k in (0, 11, 40, problem.N - 1):
        A = np.column_stack([rows.F[k], rows.G[k]])
        A_ub, b_ub = np.vstack([A, -A]), np.concatenate([rows.hi[k], -rows.lo[k]])
        bounds = [(None, None), (0.0, cap[k])]
        for sign, ref in ((-1.0, b_hi[k]), (1.0, b_lo[k])):  # max b̂, min b̂
            res = linprog([0.0, sign], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
            assert res.status == 0 and sign * res.fun == pytest.approx(ref, abs=tol.EXACT_VS_HIGHS)
        for sign, box in ((1.0, a_lo[k]), (-1.0, a_hi[k])):  # the a-box contains the true a-range
            res = linprog([sign, 0.0], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
            assert res.status == 0 and sign * res.fun >= sign * box - tol.EXACT_VS_HIGHS


def test_pruned_rows_never_bind(arm6_torque) -> None:
    """A dropped row side stays inside its bound at the optimum of the full CVXPY model."""
    problem = arm6_torque
    direct = DirectClarabelSocp(problem)
    assert direct.rows_kept < direct.rows_total  # something was dropped
    model = SocpModel(problem, "CLARABEL", settings=SolverSettings(socp_backend="cvxpy"))
    b, _ = model.solve_once("socp")
    a = np.diff(b) / (2.0 * problem.delta)
    values = problem.rows.value(a, problem.b_hat(b))
    rows = problem.rows
    w0, w1 = problem.weights
    cap = w0 * problem.b_upper[:-1] + w1 * problem.b_upper[1:]
    b_lo, b_hi, a_lo, a_hi = point_bounds(rows.F, rows.G, rows.lo, rows.hi, cap)
    F, G = rows.F, rows.G
    vmax = np.maximum(F * a_lo[:, None], F * a_hi[:, None]) + np.maximum(G * b_lo[:, None], G * b_hi[:, None])
    dropped = vmax <= rows.hi - 1e-9
    assert dropped.any()
    assert np.all(values[dropped] <= rows.hi[dropped] + tol.GRID_VIOLATION)
    assert np.all(values[dropped] <= vmax[dropped] + tol.GRID_VIOLATION)  # the box really bounds the row


def _cvxpy_optimum(problem: ct.Problem) -> np.ndarray:
    model = SocpModel(problem, "CLARABEL", settings=SolverSettings(socp_backend="cvxpy"))
    b, _ = model.solve_once("socp")
    return b


def _assert_certified_optimum(direct: DirectClarabelSocp, problem: ct.Problem, b: np.ndarray) -> None:
    """The pruned direct solve passes its certificate and has the duration of the reference optimum ``b``."""
    out = direct.solve()
    assert out.raw_status == "Solved" and not any("relaxation" in a for a in direct.attempts)
    assert direct.within_intervals(direct.b.value)
    T = ct.Profile.from_b(problem.s, b).duration
    assert ct.Profile.from_b(problem.s, np.maximum(direct.b.value, 0.0)).duration == pytest.approx(
        T, rel=tol.FAST_PATH_DURATION_REL
    )


@pytest.mark.skipif(not stage_exact.HAVE_NUMBA, reason="exact pruning needs the numba kernels")
@pytest.mark.parametrize("name", ["arm6_torque", "arm6_vel_midpoint"])
def test_exact_pruning_is_a_certified_relaxation(request, name: str) -> None:
    """K ∩ L holds the optimum; the rows only the polygon test drops are slack there; same optimum, fewer rows."""
    problem = request.getfixturevalue(name)
    direct = DirectClarabelSocp(problem)
    assert direct.intervals is not None
    assert direct.rows_kept < direct.rows_box  # the polygon test drops more than the box test
    b = _cvxpy_optimum(problem)
    X = direct.intervals
    assert np.all(b >= X[:, 0] - tol.GRID_VIOLATION) and np.all(b <= X[:, 1] + tol.GRID_VIOLATION)
    values = problem.rows.value(np.diff(b) / (2.0 * problem.delta), problem.b_hat(b))
    assert np.all(values[direct.relaxed_hi] <= problem.rows.hi[direct.relaxed_hi] + tol.GRID_VIOLATION)
    assert np.all(values[direct.relaxed_lo] >= problem.rows.lo[direct.relaxed_lo] - tol.GRID_VIOLATION)
    _assert_certified_optimum(direct, problem, b)


@pytest.mark.skipif(not stage_exact.HAVE_NUMBA, reason="exact pruning needs the numba kernels")
def test_caps_far_above_the_feasible_intervals_are_a_certified_relaxation() -> None:
    """Velocity caps that K ∩ L keeps b far below (near the path ends) are dropped; same optimum, certified."""
    problem = ct.Problem(ct.Robot.arm6(), ct.JointPath.random_waypoints(6, seed=2), 2000, scheme="collocation")
    direct = DirectClarabelSocp(problem)
    caps = direct.relaxed_caps
    assert direct.intervals is not None and caps.size > 0
    assert np.all(direct.intervals[caps, 1] < socp_direct.CAP_RELAX * problem.b_upper[caps])
    full = DirectClarabelSocp(problem, exact_prune=False)  # every row and cap
    assert full.relaxed_caps.size == 0 and full.solve().raw_status == "Solved"
    b = full.b.value
    assert np.all(b[caps] <= problem.b_upper[caps])
    _assert_certified_optimum(direct, problem, b)
    broken = direct.b.value.copy()
    broken[caps[0]] = problem.b_upper[caps[0]] * 1.01  # a relaxed cap violated: no certificate
    assert not direct.within_intervals(broken)


@pytest.mark.skipif(not stage_exact.HAVE_NUMBA, reason="exact pruning needs the numba kernels")
def test_failed_relaxation_certificate_solves_with_all_rows(arm6_torque) -> None:
    reference = ct.solve(arm6_torque, "socp").duration
    direct = DirectClarabelSocp(arm6_torque, relaxation_check=-1.0)  # no optimum passes
    out = direct.solve()
    assert "relaxation left K ∩ L" in direct.attempts and out.raw_status == "Solved"
    assert ct.Profile.from_b(arm6_torque.s, direct.b.value).duration == pytest.approx(
        reference, rel=tol.FAST_PATH_DURATION_REL
    )


def test_row_ranges_match_highs(arm6_vel_midpoint) -> None:
    """Each row's range over its stage polygon (rows, x ∈ X_k, x + 2Δu ∈ X_{k+1}) against HiGHS."""
    data = StageData.linear(arm6_vel_midpoint)
    rng = np.random.default_rng(3)
    hi = rng.uniform(0.5, 2.0, data.N + 1)
    X = np.column_stack([rng.uniform(0.0, 0.3, data.N + 1) * hi, hi])
    w_min, w_max, bad = stage_exact.row_ranges(data, X)
    checked = 0
    for k in range(0, data.N, 7):
        A = np.column_stack([data.Au[k], data.Ax[k]])
        A_ub = np.vstack([A, -A, [data.two_delta[k], 1.0], [-data.two_delta[k], -1.0]])
        b_ub = np.concatenate([data.hi[k], -data.lo[k], [X[k + 1, 1], -X[k + 1, 0]]])
        bounds = [(None, None), (X[k, 0], X[k, 1])]
        for i in range(data.Au.shape[1]):
            res = linprog(A[i], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
            if res.status == 2:  # empty polygon
                assert np.isinf(w_min[k, i]) and bad >= 0
                continue
            checked += 1
            assert res.status == 0 and res.fun == pytest.approx(w_min[k, i], abs=tol.EXACT_VS_HIGHS)
            res = linprog(-A[i], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
            assert -res.fun == pytest.approx(w_max[k, i], abs=tol.EXACT_VS_HIGHS)
    assert checked >= 20


def test_direct_socp_cascade_falls_back_and_keeps_raw_status(circle100) -> None:
    """A first attempt that stops early (MaxIterations) is retried; the winning status is Clarabel's own."""
    reference = ct.solve(circle100, "socp").duration
    stopped = [{**settings, "max_iter": 3} for settings in ATTEMPTS]
    model = DirectClarabelSocp(circle100, attempts=(stopped[0], *ATTEMPTS[1:]))
    out = model.solve()
    assert model.attempts[0] == "direct:MaxIterations" and len(model.attempts) == 2
    assert out.raw_status == "Solved" and out.iterations > 3
    assert ct.Profile.from_b(circle100.s, model.b.value).duration == pytest.approx(
        reference, rel=tol.FAST_PATH_DURATION_REL
    )
    # every direct attempt stopped early: the CVXPY model is the last resort
    model = DirectClarabelSocp(circle100, attempts=tuple(stopped))
    out = model.solve()
    assert model.attempts[-1] == "cvxpy:Solved" and len(model.attempts) == 4
    result = ct.solve(circle100, "socp")
    assert result.status == "optimal" and result.duration == pytest.approx(reference, rel=tol.FAST_PATH_DURATION_REL)


def test_retried_forward_steps_count_in_iterations_and_time(monkeypatch, circle100) -> None:
    """A forward-pass LP that fails and is retried with widened rows counts: iterations and seconds add up."""
    from cvxtopp.formulations import toppra_clarabel
    from cvxtopp.formulations.base import SolveOutcome

    reference = ct.solve(circle100, "toppra-lp", reachable=False)
    original = toppra_clarabel.ClarabelStageSolver.lp1
    failed = SolveOutcome("infeasible", "PrimalInfeasible", 1000, 5.0)

    def lp1(self, k, x, tlo, thi, relax=0.0):  # the stage-solver signature
        if k == 40 and relax == 0.0:
            return float("nan"), failed  # one failed first attempt, retried with relax = 1e-10
        return original(self, k, x, tlo, thi, relax)

    monkeypatch.setattr(toppra_clarabel.ClarabelStageSolver, "lp1", lp1)  # the default stage backend
    result = ct.solve(circle100, "toppra-lp", reachable=False)
    assert result.duration == pytest.approx(reference.duration, rel=tol.FAST_PATH_DURATION_REL)
    assert result.iterations >= reference.iterations - 20 + failed.iterations  # retry: ~ as many as the original
    assert result.timings.solve_s >= failed.seconds
    assert result.rows_widened > 0.0 and reference.rows_widened == 0.0


def test_exact_backend_under_friction_passes(two_link, circle) -> None:
    """The linearised friction passes (toppra_friction) run on any stage backend: exact equals CVXPY."""
    robot = two_link.with_limits(coulomb=np.array([1.0, 0.5]), viscous=np.array([0.8, 0.4]))
    problem = ct.Problem(robot, circle, 40, scheme="collocation")
    exact = ct.solve(problem, "toppra-lp", solver="exact")
    cvx = ct.solve(problem, "toppra-lp")
    assert exact.status == cvx.status == "optimal"
    assert exact.duration == pytest.approx(cvx.duration, rel=tol.FAST_PATH_DURATION_REL)
    assert metrics.grid_violation(problem, exact.profile) <= tol.GRID_VIOLATION


@pytest.mark.skipif(not stage_exact.HAVE_NUMBA, reason="compares the numba sweeps with their Python source")
def test_compiled_polish_equals_python_sweeps(arm6_torque) -> None:
    """The polish's numba sweeps give the plain-Python answer bit for bit, and a feasible profile."""
    from cvxtopp.formulations import polish as polish_module

    problem = arm6_torque
    b = ct.solve(problem, "socp").profile.b
    rng = np.random.default_rng(5)
    noisy = b * (1 + 1e-6 * rng.standard_normal(b.size))
    noisy[0], noisy[-1] = problem.b_start, problem.b_end
    out, moved, ok = polish_module.polish(problem, noisy)
    assert ok and moved > 0.0
    assert metrics.grid_violation(problem, ct.Profile.from_b(problem.s, out)) <= tol.GRID_VIOLATION
    rows, w0, w1 = problem.rows, *problem.weights
    two_delta = 2.0 * problem.delta[:, None]
    P, Q = -rows.F / two_delta + w0 * rows.G, rows.F / two_delta + w1 * rows.G
    plain = np.maximum(noisy, 0.0)
    slack = polish_module.EMPTY_SLACK * plain.max()
    assert polish_module._sweeps.py_func(P, Q, rows.lo, rows.hi, problem.b_upper, plain, slack)
    np.testing.assert_array_equal(plain, out)


# ---------------------------------------------------------------------------------------------- split solve
@pytest.fixture(scope="module")
def arm6_split() -> ct.Problem:
    """Torque limits only, N = 400: with 100-stage spans it has reachability-limited cuts, some not binding."""
    robot = ct.Robot.arm6(velocity_limits=np.inf)
    return ct.Problem(robot, ct.JointPath.random_waypoints(6, n_waypoints=6, seed=3), 400, scheme="collocation")


needs_split = pytest.mark.skipif(not stage_exact.HAVE_NUMBA, reason="the split solve needs the exact sets (numba)")


@pytest.fixture(scope="module")
def arm6_split_T(arm6_split) -> float:
    """The duration of arm6_split's optimum by the CVXPY model, an independent reference."""
    return _duration(arm6_split, _cvxpy_optimum(arm6_split))


#: spans of 100 stages, so that N = 400 splits
SPANS = SplitTuning(stages=100)


def _duration(problem: ct.Problem, b: np.ndarray) -> float:
    return ct.Profile.from_b(problem.s, np.maximum(b, 0.0)).duration


@needs_split
def test_split_solve_is_certified_against_the_cvxpy_optimum(arm6_split, arm6_split_T) -> None:
    """Spans joined into one feasible profile; the dual bound lies below the independent optimum; same duration."""
    problem = arm6_split
    T_ref = arm6_split_T
    split = DirectClarabelSocp(problem, split=SPANS)
    out = split.solve()
    assert out.raw_status == "Solved" and split.attempts[-1].startswith("split:")
    assert len(split.cuts) >= 3 and "merged" in " ".join(split.attempts)  # one cut binds, another is dropped
    assert split.split_lower <= T_ref * (1 + 1e-8)  # a lower bound indeed (to the solvers' tolerance)
    T = _duration(problem, split.b.value)
    assert T - split.split_lower <= SPANS.gap * T
    assert T == pytest.approx(T_ref, rel=tol.FAST_PATH_DURATION_REL)
    assert metrics.grid_violation(problem, ct.Profile.from_b(problem.s, split.b.value)) <= 1e-12  # polished
    assert np.all(split.b.value <= problem.b_upper)
    whole = DirectClarabelSocp(problem, split=None)
    assert whole.solve().raw_status == "Solved" and whole.attempts == ["direct:Solved"]
    assert out.iterations > whole.solve().iterations  # the spans' iterations add up
    result = ct.solve(problem, "socp", settings={"socp_split_stages": SPANS.stages})
    assert result.split_spans >= 2 and abs(result.split_gap) <= SPANS.gap  # solved in spans, certified
    off = ct.solve(problem, "socp", settings={"socp_split": False})
    assert off.split_spans == 0 and np.isnan(off.split_gap)
    assert off.duration == pytest.approx(result.duration, rel=tol.FAST_PATH_DURATION_REL)


@needs_split
def test_split_without_certificate_solves_the_whole_problem(arm6_split) -> None:
    """A gap above the accepted one, or a polish that fails, is no certificate: the whole problem is solved."""
    whole = DirectClarabelSocp(arm6_split, split=None)
    reference = whole.solve()
    accepted = DirectClarabelSocp(arm6_split, split=SPANS)
    accepted.solve()
    gap = accepted.split_gap
    assert 0.0 < gap <= SPANS.gap
    failed = {"polish": lambda problem, b: (b, float("inf"), False)}
    for threshold, polish_ok in ((0.5 * gap, True), (2.0 * gap, False)):
        tuning = SplitTuning(stages=SPANS.stages, gap=threshold)
        direct = DirectClarabelSocp(arm6_split, split=tuning, **({} if polish_ok else failed))
        out = direct.solve()
        assert direct.attempts[-2].startswith("split gap") and direct.attempts[-1] == "direct:Solved"
        assert polish_ok or np.isinf(direct.split_gap)
        np.testing.assert_array_equal(direct.b.value, whole.b.value)  # the same whole problem, assembled lazily
        assert out.iterations > reference.iterations and out.seconds > 0.0
    direct = DirectClarabelSocp(arm6_split, split=SplitTuning(stages=SPANS.stages, gap=2.0 * gap))
    direct.solve()
    assert direct.attempts[-1].startswith("split:") and direct.split_gap == gap  # deterministic


@needs_split
def test_split_merges_a_bounded_number_of_times(arm6_split, arm6_split_T) -> None:
    """No span reaches its cap (forced): two merges, then the whole problem; the bound stays a lower bound."""
    direct = DirectClarabelSocp(arm6_split, split=SplitTuning(stages=SPANS.stages, active=-1.0))
    assert len(direct.cuts) == 5  # three nominal cuts with slack
    out = direct.solve()
    merged = [a for a in direct.attempts if "merged" in a]
    assert len(merged) == 2 and direct.attempts[-2].startswith("split:too many merges")
    assert direct.attempts[-1] == "direct:Solved" and out.raw_status == "Solved" and direct.parts == 1
    T_ref = arm6_split_T
    assert _duration(arm6_split, direct.b.value) == pytest.approx(T_ref, rel=tol.FAST_PATH_DURATION_REL)
    before = len(direct.attempts)
    direct.solve()  # a second call does not split again
    assert direct.attempts[before:] == ["direct:Solved"]


@needs_split
def test_split_with_a_cap_below_the_optimum_is_refused(arm6_split, arm6_split_T) -> None:
    """A cap 0.1 % under b*_c makes the joined profile slower than optimal: the dual bound exposes it."""
    problem = arm6_split
    T_ref = arm6_split_T
    good = DirectClarabelSocp(problem, split=SPANS)
    good.solve()
    c = int(good.cuts[1])  # a cut the accepted split used: b*_c = max L_c
    direct = DirectClarabelSocp(problem, split=SPANS)
    direct.cuts = np.array([0, c, problem.N])
    direct.cut_value = direct.cut_value.copy()
    direct.cut_value[c] *= 0.999
    direct.solve()
    assert direct.split_gap > 1e-6 and direct.split_lower <= T_ref * (1 + 1e-8)
    assert direct.attempts[-2].startswith("split gap") and direct.attempts[-1] == "direct:Solved"
    assert _duration(problem, direct.b.value) == pytest.approx(T_ref, rel=tol.FAST_PATH_DURATION_REL)


@needs_split
def test_split_span_data_fix_the_start_and_cap_the_end(arm6_split) -> None:
    """An inner span's rows on b at its cuts: one +1 each on its first/last β, and their relaxed bounds."""
    direct = DirectClarabelSocp(arm6_split, split=SPANS)
    i0, i1 = int(direct.cuts[1]), int(direct.cuts[2])
    d = direct.assemble(i0, i1, start=0.5)
    assert d.cut_rows.size == 2
    rows = d.A.tocsr()[d.cut_rows].toarray()
    n = i1 - i0
    np.testing.assert_array_equal(np.flatnonzero(rows[0]), [d.beta_cols[0]])
    np.testing.assert_array_equal(np.flatnonzero(rows[1]), [d.beta_cols[n]])
    assert rows[0, d.beta_cols[0]] == rows[1, d.beta_cols[n]] == 1.0
    sig = direct.sigma
    np.testing.assert_allclose(d.rhs[d.cut_rows], [0.5 / sig[i0], direct.cut_value[i1] / sig[i1]], rtol=1e-15)
    np.testing.assert_allclose(d.cut_relaxed, direct.intervals[[i0, i1], 1] / sig[[i0, i1]], rtol=1e-15)
    zero = 1  # the start row is the span's only zero-cone row; the end cap is the nonnegative cone's last row
    assert d.cut_rows[0] == zero - 1 and d.cut_rows[1] == zero + d.n_nonneg - 1
    inner = direct.cuts[1:-1]
    assert np.all(direct.cut_value[inner] <= direct.intervals[inner, 1])  # reachability binds at the cuts


@needs_split
def test_split_cut_on_a_deceleration_arc_is_not_trusted(arm6_split, arm6_split_T) -> None:
    """A cut where controllability binds (max K_c < max L_c) breaks the spans' assumptions; the answer stands."""
    problem = arm6_split
    direct = DirectClarabelSocp(problem, split=SPANS)
    K, L = direct.sets
    c = int(np.argmax(np.where(K[:, 1] > 0, (L[:, 1] - K[:, 1]) / np.maximum(L[:, 1], 1e-300), -np.inf)))
    assert K[c, 1] < 0.99 * L[c, 1]
    T_ref = arm6_split_T
    # capped at max L_c, the first span ends above max K_c: the second has no feasible point, the whole is solved
    # capped just below max K_c, the second span starts where it must brake at once and would gain from a slower
    # start (its multiplier is < 0, so its dual bounds no relaxation): the two spans merge
    for cap, first in ((None, "split:PrimalInfeasible"), (K[c, 1] * (1 - 1e-5), f"split:merged at {c} (start")):
        direct = DirectClarabelSocp(problem, split=SPANS)
        direct.cuts = np.array([0, c, problem.N])
        if cap is not None:
            direct.cut_value = direct.cut_value.copy()
            direct.cut_value[c] = cap
        out = direct.solve()
        assert out.raw_status == "Solved" and direct.attempts[0].startswith(first)
        assert not direct.attempts[-1].startswith("split:2 spans")
        assert np.isnan(direct.split_lower) or direct.split_lower <= T_ref * (1 + 1e-8)
        assert _duration(problem, direct.b.value) == pytest.approx(T_ref, rel=tol.FAST_PATH_DURATION_REL)


@needs_split
def test_split_cuts_on_velocity_plateaus_and_needs_slack() -> None:
    """Slow velocity caps bind on the whole middle: the cuts sit on the plateau, certified; with no node slack
    enough (forced), there is no cut and the problem is solved whole."""
    robot = ct.Robot.arm6(velocity_limits=np.full(6, 0.05))
    problem = ct.Problem(robot, ct.JointPath.random_waypoints(6, n_waypoints=6, seed=3), 400, scheme="collocation")
    direct = DirectClarabelSocp(problem, split=SPANS)
    inner = direct.cuts[1:-1]
    assert inner.size >= 2
    K, L = direct.sets
    np.testing.assert_allclose(direct.cut_value[inner], problem.b_upper[inner], rtol=1e-8)  # on the plateau
    assert np.all(K[inner, 1] >= problem.b_upper[inner] * (1 - 1e-9))
    direct.solve()
    assert direct.attempts[-1].startswith("split:") and "spans" in direct.attempts[-1]
    # T ≈ 140 s: the CVXPY model (no acceleration-limited scaling of b) is 6.5e-5 off here; the whole direct solve
    # and the exact TOPP-RA agree to 1e-8 and are the references
    whole = DirectClarabelSocp(problem, split=None)
    whole.solve()
    T_ref = _duration(problem, whole.b.value)
    assert ct.solve(problem, "toppra-lp", solver="exact").duration == pytest.approx(T_ref, rel=1e-7)
    assert direct.split_lower <= T_ref * (1 + 1e-8)
    assert _duration(problem, direct.b.value) == pytest.approx(T_ref, rel=tol.FAST_PATH_DURATION_REL)
    direct = DirectClarabelSocp(problem, split=SplitTuning(stages=SPANS.stages, slack=10.0))
    assert direct.parts == 1 and list(direct.cuts) == [0, problem.N]
    assert direct.solve().raw_status == "Solved" and direct.attempts == ["direct:Solved"]


@needs_split
def test_polish_passes_a_pinch_of_the_maximum_velocity_curve() -> None:
    """Acceleration limits pinch the MVC at stage 160: two rows fix b_160 given b_161, and the joined spans' b_161
    leaves that interval empty by 2.2e-13. The polish takes the midpoint, so the split is certified."""
    robot = ct.Robot.arm6(velocity_limits=np.inf, acceleration_limits=3.0)
    problem = ct.Problem(robot, ct.JointPath.random_waypoints(6, n_waypoints=6, seed=3), 400, scheme="collocation")
    direct = DirectClarabelSocp(problem, split=SPANS)
    direct.solve()
    assert direct.attempts[-1].startswith("split:") and "spans" in direct.attempts[-1]
    assert metrics.grid_violation(problem, ct.Profile.from_b(problem.s, direct.b.value)) <= 1e-10
    whole = DirectClarabelSocp(problem, split=None)
    whole.solve()
    T = _duration(problem, whole.b.value)
    assert _duration(problem, direct.b.value) == pytest.approx(T, rel=tol.FAST_PATH_DURATION_REL)
