"""Coulomb and viscous friction in both formulations (issue 5).

References: torques recomputed by pinocchio RNEA plus the friction model from the returned (s, ṡ) alone;
toppra 0.6.10's ``JointTorqueConstraint(fs_coef=…)`` (Collocation) for Coulomb friction in toppra's
convention; the √ inequalities themselves for the linearised TOPP-RA rows.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import cvxtopp as ct
from cvxtopp.formulations.toppra_friction import linearised_stage_data

from . import tolerances as tol

FC = (1.0, 0.5)  # two-link Coulomb friction [N·m] (issue 5)
KV = (2.0, 1.0)  # two-link viscous friction [N·m·s/rad]
N_TWO_LINK = 100
N_ARM6 = 60
CCP_CAP = 30  # the cap the tests pass explicitly to both formulations
METHODS = ("socp", "toppra-lp")


# ---------------------------------------------------------------------------------------------------- helpers
def solve(problem: ct.Problem, method: str) -> ct.Result:
    options: dict[str, object] = {"ccp_max_iter": CCP_CAP} if problem.rows.has_sqrt else {}
    if method == "toppra-lp":
        options["reachable"] = False
    return ct.solve(problem, method, **options)


def recheck_torques(problem: ct.Problem, s: np.ndarray, sd: np.ndarray) -> float:
    """Worst normalised torque excess at the constraint points, from (s, ṡ) alone.

    a_k = (b_{k+1} − b_k)/(2Δ_k); q, q̇ = q′√b̂, q̈ = q′a + q″b̂ from the path; τ = pinocchio RNEA + K_v q̇
    + f_c sign(q̇). Where q′_j is ~0 at the point or changes sign on the interval, both signs are checked.
    """
    robot, path = problem.robot, problem.path
    b = sd**2
    a = np.diff(b) / (2.0 * np.diff(s))
    if problem.scheme == "collocation":
        sp, bh = s[:-1], b[:-1]
    else:
        sp, bh = 0.5 * (s[:-1] + s[1:]), 0.5 * (b[:-1] + b[1:])
    q, dq, ddq = path.q(sp), path.dq(sp), path.ddq(sp)
    qd = dq * np.sqrt(bh)[:, None]
    qdd = dq * a[:, None] + ddq * bh[:, None]
    data = robot.model.createData()
    tau = np.array([pin.rnea(robot.model, data, q[i], qd[i], qdd[i]) for i in range(sp.shape[0])])
    tau += robot.viscous * qd
    nodes = np.sign(path.dq(s))
    sign = np.sign(dq)
    ambiguous = (nodes[:-1] != nodes[1:]) | (nodes[:-1] != sign) | (np.abs(dq) < 1e-12)
    worst = -np.inf
    for trial in (1.0, -1.0):
        t = tau + robot.coulomb * np.where(ambiguous, trial, sign)
        excess = np.maximum(t - robot.torque_upper, robot.torque_lower - t) / robot.torque_scale
        worst = max(worst, float(excess.max()))
    return worst


def toppra_duration(problem: ct.Problem, constraints: list, sd_start: float = 0.0, sd_end: float = 0.0) -> float:
    """toppra (seidel) on our grid; T by the same formula Σ 2Δ/(√b_k + √b_{k+1}) on toppra's ṡ."""
    from cvxtopp.bench.peers import seidel_duration

    return seidel_duration(constraints, problem.path, problem.s, sd_start, sd_end)


# ---------------------------------------------------------------------------------------------------- cases
@pytest.fixture(scope="module")
def two_link_cases(two_link, circle) -> dict:
    """(scheme, friction) → (problem, {method: result}) on the seed's circle, solved lazily."""
    cache: dict = {}

    def get(scheme: str, friction: str) -> tuple[ct.Problem, dict[str, ct.Result]]:
        key = (scheme, friction)
        if key not in cache:
            robot = two_link.with_limits(
                coulomb=FC if friction != "none" else 0.0, viscous=KV if friction == "viscous" else 0.0
            )
            problem = ct.Problem(robot, circle, N_TWO_LINK, scheme=scheme)
            cache[key] = (problem, {m: solve(problem, m) for m in METHODS})
        return cache[key]

    return get


@pytest.fixture(scope="module")
def arm6_cases(arm6) -> dict:
    """seed → {friction: (problem, {method: result})}: arm6, small friction (1 %/2 % of τmax)."""
    cache: dict = {}

    def get(seed: int) -> dict:
        if seed not in cache:
            path = ct.JointPath.random_waypoints(6, n_waypoints=6, seed=seed)
            out = {}
            for friction in ("none", "coulomb", "viscous"):
                robot = arm6.with_limits(
                    coulomb=0.01 * arm6.torque_scale if friction != "none" else 0.0,
                    viscous=0.02 * arm6.torque_scale if friction == "viscous" else 0.0,
                )
                problem = ct.Problem(robot, path, N_ARM6, scheme="collocation")
                out[friction] = (problem, {m: solve(problem, m) for m in METHODS})
            cache[seed] = out
        return cache[seed]

    return get


# ---------------------------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("scheme", ["collocation", "midpoint"])
@pytest.mark.parametrize("method", METHODS)
def test_torques_recomputed_by_rnea_are_within_limits(two_link_cases, scheme: str, method: str) -> None:
    problem, results = two_link_cases(scheme, "viscous")
    result = results[method]
    assert result.status == "optimal"
    worst = recheck_torques(problem, result.s, result.sd)
    assert worst <= tol.FRICTION_RECHECK_REL
    # the limits do bind (the check could fail): some joint is within 1e-4 of its limit
    assert worst >= -1e-4


def test_recheck_detects_an_infeasible_profile(two_link_cases) -> None:
    """The independent check fails on the frictionless optimum once friction is added."""
    problem, _ = two_link_cases("collocation", "viscous")
    _, frictionless = two_link_cases("collocation", "none")
    fast = frictionless["socp"]
    assert recheck_torques(problem, fast.s, fast.sd) > 1e-2


@pytest.mark.parametrize("method", METHODS)
def test_two_link_durations_are_monotone_in_friction(two_link_cases, method: str) -> None:
    durations = [two_link_cases("collocation", f)[1][method].duration for f in ("none", "coulomb", "viscous")]
    assert durations[0] <= durations[1] * (1 + tol.FRICTION_ORDER_REL)
    assert durations[1] <= durations[2] * (1 + tol.FRICTION_ORDER_REL)
    assert durations[2] > durations[0] * 1.01  # friction of this size costs > 1 %


@pytest.mark.parametrize("seed", [1, 2])
def test_arm6_durations_monotone_and_feasible(arm6_cases, seed: int) -> None:
    cases = arm6_cases(seed)
    for method in METHODS:
        durations = [cases[f][1][method].duration for f in ("none", "coulomb", "viscous")]
        assert durations[0] <= durations[1] * (1 + tol.FRICTION_ORDER_REL), method
        assert durations[1] <= durations[2] * (1 + tol.FRICTION_ORDER_REL), method
    problem, results = cases["viscous"]
    for method in METHODS:
        assert recheck_torques(problem, results[method].s, results[method].sd) <= tol.FRICTION_RECHECK_REL


def _all_cases(two_link_cases, arm6_cases):
    for scheme in ("collocation", "midpoint"):
        yield f"two-link/{scheme}", two_link_cases(scheme, "viscous")
    for friction in ("none", "coulomb"):
        yield f"two-link/{friction}", two_link_cases("collocation", friction)
    for seed in (1, 2):
        for friction, case in arm6_cases(seed).items():
            yield f"arm6/seed{seed}/{friction}", case


def test_socp_never_exceeds_toppra_lp(two_link_cases, arm6_cases) -> None:
    for name, (_, results) in _all_cases(two_link_cases, arm6_cases):
        socp, ra = results["socp"].duration, results["toppra-lp"].duration
        assert socp <= ra * (1 + tol.SOCP_LE_RA_REL), name


def test_friction_iterations_converge_monotonically(two_link_cases, arm6_cases) -> None:
    for name, (problem, results) in _all_cases(two_link_cases, arm6_cases):
        if not problem.rows.has_sqrt:
            assert all(r.friction_iterations == 0 for r in results.values()), name
            continue
        for method, result in results.items():
            history = np.asarray(result.history)
            assert 2 <= history.size <= CCP_CAP, (name, method)
            assert result.friction_stop in ("converged", "rose"), (name, method, result.notes)
            # SOCP: T never rises beyond the solver's accuracy (each iterate is feasible for the next
            # tangents). TOPP-RA: the same up to the last pass, which may stop the passes by rising a little,
            # because the greedy pass is not an optimiser. The returned iterate is the best one.
            rise = np.diff(history) / history[1:]
            if method == "socp":
                assert np.all(rise <= tol.CCP_MONOTONE_REL), (name, method, history)
            else:
                assert np.all(rise[:-1] <= tol.CCP_MONOTONE_REL), (name, method, history)
                assert rise[-1] <= tol.RA_PASS_RISE_REL, (name, method, history)
            assert result.duration == pytest.approx(history.min(), rel=1e-12)
            # converged: the last change is within the CCP tolerance, or a rise (accuracy floor / greedy)
            assert rise[-1] > 0 or abs(rise[-1]) <= 1e-9, (name, method, history)


def test_coulomb_toppra_convention_matches_toppra(two_link, circle) -> None:
    pytest.importorskip("toppra")
    from cvxtopp.bench.peers import torque_constraint

    robot = two_link.with_limits(coulomb=FC)
    problem = ct.Problem(robot, circle, N_TWO_LINK, coulomb_convention="toppra", scheme="collocation")
    reference = toppra_duration(problem, [torque_constraint(robot, coulomb=robot.coulomb)])
    ours = solve(problem, "toppra-lp").duration
    assert ours == pytest.approx(reference, rel=tol.ORACLE_DURATION_REL)
    socp = solve(problem, "socp").duration
    assert socp <= ours * (1 + tol.SOCP_LE_RA_REL)
    # the conservative convention only shrinks bands, so its (global) SOCP optimum is never faster. Not
    # asserted for TOPP-RA: its greedy profile is not monotone in the limits (here it is 0.4 % *faster*).
    conservative = ct.Problem(robot, circle, N_TWO_LINK, scheme="collocation")
    assert np.any(conservative.rows.hi < problem.rows.hi - 1e-3)  # the conventions differ on this grid
    assert solve(conservative, "socp").duration >= socp * (1 - tol.FRICTION_ORDER_REL)


@pytest.mark.parametrize("scheme", ["collocation", "midpoint", "interpolation"])
def test_linearised_rows_are_an_inner_approximation(two_link, circle, scheme: str) -> None:
    """Random (u, x): wherever the linearised stage rows hold, the true rows with √ terms hold too (with the
    interpolation scheme half of the √ terms are taken at the interval's far end, b_k + 2Δ_k·u)."""
    problem = ct.Problem(two_link.with_limits(coulomb=FC, viscous=KV), circle, 20, scheme=scheme)
    rows = problem.rows
    rng = np.random.default_rng(5)
    b_grid = rng.uniform(0.5, 12.0, problem.N + 1)
    b_bar = problem.b_hat(b_grid)
    data = linearised_stage_data(problem, b_grid)
    _, w1 = problem.weights
    du = 2.0 * problem.delta * w1
    accepted = 0
    for k in range(problem.N):
        x = rng.uniform(0.0, 4.0 * b_bar[k], 4000)
        u = rng.uniform(-30.0, 30.0, 4000)
        lin = data.Au[k][None, :] * u[:, None] + data.Ax[k][None, :] * x[:, None]
        ok = np.all((lin >= data.lo[k]) & (lin <= data.hi[k]), axis=1)
        bh = x + du[k] * u
        ok &= (bh[:, None] + rows.E[k][None, :] * u[:, None] >= 0.0).all(axis=1)
        true = rows.value(u, bh, slice(k, k + 1))
        excess = np.maximum(true - rows.hi[k], rows.lo[k] - true)
        assert excess[ok].max(initial=-np.inf) <= tol.LINEARISATION_SOUND
        accepted += int(ok.sum())
    assert accepted > 1000  # the test sampled the linearised feasible sets, not only their outside

    # exactness on the grid profile b̄ (u = a_k, x = b_k): the tangent row and the smallest chord reproduce the
    # row's linear part + H·√(its own point's b); the constant part of each √ model sits in the bound shift
    u0, x0 = np.diff(b_grid) / (2.0 * problem.delta), b_grid[:-1]
    arg = rows.sqrt_arg(u0, problem.b_hat(b_grid))
    lin_part = rows.F * u0[:, None] + rows.G * problem.b_hat(b_grid)[:, None]
    cols = np.flatnonzero((rows.H != 0).any(axis=0))
    n_lin = rows.F.shape[1] - cols.size
    per_row = (data.Au.shape[1] - n_lin) // cols.size
    for i, j in enumerate(cols):
        H = rows.H[:, j]
        first = n_lin + i * per_row
        model = data.Au[:, first:] * u0[:, None] + data.Ax[:, first:] * x0[:, None]
        tangent = model[:, 0] + (rows.hi[:, j] - data.hi[:, first])
        truth = lin_part[:, j] + H * np.sqrt(arg[:, j])
        np.testing.assert_allclose(tangent, truth, rtol=0, atol=1e-12)
        chords = slice(first + 1, first + per_row)
        shift = np.where((H > 0)[:, None], rows.lo[:, [j]] - data.lo[:, chords], rows.hi[:, [j]] - data.hi[:, chords])
        value = model[:, 1:per_row] + shift  # linear part + H·ℓ_i(b̄)
        nonzero = np.abs(H) > 1e-6  # where q′_j ≈ 0, H·ℓ is lost in rounding against G·b̄
        ell = (value[nonzero] - lin_part[nonzero, j][:, None]) / H[nonzero, None]
        np.testing.assert_allclose(ell.min(axis=1), np.sqrt(arg[nonzero, j]), rtol=1e-12)


def test_robot_from_urdf_reads_friction_tags() -> None:
    from pathlib import Path

    urdf = Path(__file__).parent / "data" / "two_link_friction.urdf"
    robot = ct.Robot.from_urdf(urdf)
    np.testing.assert_array_equal(robot.coulomb, [0.7, 0.2])
    np.testing.assert_array_equal(robot.viscous, [0.3, 0.05])
    np.testing.assert_array_equal(robot.velocity_limits, [5.0, 6.0])
    np.testing.assert_array_equal(robot.torque_upper, [20.0, 10.0])
    # friction_torque is f_c sign(q̇) + K_v q̇
    np.testing.assert_allclose(robot.friction_torque(np.array([2.0, -1.0])), [0.7 + 0.6, -0.2 - 0.05])
    override = ct.Robot.from_urdf(urdf, coulomb=0.0, viscous=[1.0, 2.0])
    np.testing.assert_array_equal(override.coulomb, [0.0, 0.0])
    np.testing.assert_array_equal(override.viscous, [1.0, 2.0])


def test_heavy_viscous_friction_first_tangents_start_below_the_cap(two_link, circle, two_link_cases) -> None:
    """K_v = (10, 5): the tangents at the Coulomb-only optimum would leave no admissible profile; both methods
    start below :func:`~cvxtopp.formulations.ccp.viscous_cap`, so no lowering is needed, and return a feasible,
    converged profile (SOCP ≤ RA)."""
    problem = ct.Problem(
        two_link.with_limits(coulomb=FC, viscous=(10.0, 5.0)), circle, N_TWO_LINK, scheme="collocation"
    )
    results = {m: solve(problem, m) for m in METHODS}
    for method, result in results.items():
        assert result.friction_lowered == 0, (method, result.notes)
        assert result.friction_stop in ("converged", "rose"), (method, result.notes)
        assert recheck_torques(problem, result.s, result.sd) <= tol.FRICTION_RECHECK_REL
    assert results["socp"].duration <= results["toppra-lp"].duration * (1 + tol.SOCP_LE_RA_REL)
    # heavier friction is slower than the case
    assert results["socp"].duration > two_link_cases("collocation", "viscous")[1]["socp"].duration


def test_socp_friction_iterations_count_every_solve(monkeypatch, two_link, circle) -> None:
    """Result.iterations and solve_s add up every solve, the failed first tangents (÷4 retries) included (the
    first point uncapped here, so that it fails)."""
    from cvxtopp.formulations import base, socp, socp_direct

    monkeypatch.setattr(socp, "viscous_cap", lambda rows, N: np.full(N + 1, np.inf))

    outcomes = []
    for cls in (base.CvxpySolve, socp_direct.DirectClarabelSocp):
        original = cls.solve

        def recording(self, _original=original):
            out = _original(self)
            outcomes.append(out)
            return out

        monkeypatch.setattr(cls, "solve", recording)
    problem = ct.Problem(
        two_link.with_limits(coulomb=FC, viscous=(10.0, 5.0)), circle, N_TWO_LINK, scheme="collocation"
    )
    result = ct.solve(problem, "socp")
    assert result.friction_lowered >= 1
    assert any(not out.ok for out in outcomes)  # the case has failed solves
    assert result.iterations == sum(out.iterations for out in outcomes)
    assert result.timings.solve_s == pytest.approx(sum(out.seconds for out in outcomes), rel=1e-9)


def test_friction_passes_agree_across_stage_backends(two_link_cases) -> None:
    """The friction passes depend only on the stage-solver interface: the ``exact`` backend, when it is
    registered, gives the same profile as CVXPY/Clarabel."""
    from cvxtopp.formulations.toppra_stages import STAGE_SOLVERS

    if "exact" not in STAGE_SOLVERS:
        pytest.skip("no 'exact' stage backend registered")
    problem, results = two_link_cases("collocation", "viscous")
    exact = ct.solve(problem, "toppra-lp", solver="exact", reachable=False, ccp_max_iter=CCP_CAP)
    assert exact.duration == pytest.approx(results["toppra-lp"].duration, rel=tol.ORACLE_DURATION_REL)
    assert recheck_torques(problem, exact.s, exact.sd) <= tol.FRICTION_RECHECK_REL


def test_socp_keeps_the_best_iterate_when_a_later_solve_fails(two_link, circle, monkeypatch) -> None:
    """A solver failure after the first tangent solve returns the best (feasible) iterate, flagged inaccurate."""
    from cvxtopp.errors import SolverError
    from cvxtopp.formulations import socp as socp_module

    problem = ct.Problem(two_link.with_limits(coulomb=FC, viscous=KV), circle, 40, scheme="collocation")
    calls = {"n": 0}
    original = socp_module.SocpModel.solve_once

    def flaky(self, method):
        if self.alpha is not None:  # the tangent model (not the Coulomb-only start)
            calls["n"] += 1
            if calls["n"] == 3:
                raise SolverError(method, self.solver, "NumericalError", detail="injected by the test")
        return original(self, method)

    monkeypatch.setattr(socp_module.SocpModel, "solve_once", flaky)
    result = ct.solve(problem, "socp")
    assert result.status == "inaccurate"
    assert result.friction_iterations == 2
    assert result.friction_stop == "failed"
    assert result.duration == pytest.approx(min(result.history), rel=1e-12)
    assert recheck_torques(problem, result.s, result.sd) <= tol.FRICTION_RECHECK_REL


def test_viscous_friction_far_beyond_the_torque_band_is_slow_not_infeasible(two_link, circle) -> None:
    """Any viscous friction is feasible (move slowly enough): with K_v = 1e3 and 1e6 N·m·s/rad the motion takes
    about K_v times as long, it is not reported infeasible. The first tangent point is capped where the viscous
    term alone fills half the torque band (``viscous_cap``), and the rows' scale includes that bound."""
    durations = {}
    for kv in (1e2, 1e3, 1e6):
        problem = ct.Problem(two_link.with_limits(viscous=(kv, kv)), circle, N_TWO_LINK)
        result = ct.solve(problem, "toppra-lp", "exact")
        assert result.feasibility == "certified", result.notes
        durations[kv] = result.duration
    assert durations[1e3] / durations[1e2] == pytest.approx(10.0, rel=0.02)
    assert durations[1e6] / durations[1e3] == pytest.approx(1e3, rel=0.02)
    # the SOCP's friction iterations do not converge this far out; the error says which method does
    heavy = ct.Problem(two_link.with_limits(viscous=(1e6, 1e6)), circle, N_TWO_LINK)
    with pytest.raises(ct.SolverError, match="viscous friction; toppra-lp's stage LPs"):
        ct.solve(heavy, "socp")


def test_cli_samples_a_very_long_motion_coarser_by_default(capsys) -> None:
    """A 2.7e5 s motion (K_v = 1e6) would need 2.7e8 samples at the default 1 ms: without --dt the CLI samples it
    every T/1e6 and says so; an explicit --dt is kept (and refused when it asks for too many samples)."""
    from cvxtopp import cli

    argv = ["solve", "--viscous", "1e6", "--method", "toppra-lp", "--solver", "exact", "--grid", "60"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "note: sampled every 0.27" in out and "1/1e+06 of the motion" in out
    assert cli.main([*argv, "--dt", "1e-3"]) == 2
    assert "--dt=0.001: would give" in capsys.readouterr().err
