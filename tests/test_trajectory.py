"""The continuous trajectory (``Result.trajectory()``): evaluation at any t, its derivatives, and the samples."""

from __future__ import annotations

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp.trajectory import Trajectory

from . import tolerances as tol

FIELDS = ("t", "s", "sd", "sdd", "q", "dq", "ddq", "tau")


@pytest.fixture(scope="module", params=["two-link-friction", "arm6"])
def solved(request, two_link, circle, arm6, random6) -> ct.Result:
    if request.param == "arm6":
        return ct.solve(ct.Problem(arm6, random6, 80))
    robot = two_link.with_limits(coulomb=np.array([0.5, 0.3]), viscous=np.array([0.2, 0.1]))
    return ct.solve(ct.Problem(robot, circle, 100))


def reference_samples(result: ct.Result, dt: float) -> dict[str, np.ndarray]:
    """The samples as the sampled-only trajectory gave them before the continuous object: constant s̈ per
    interval integrated from the grid times, then the path and RNEA + friction."""
    profile, robot, path = result.profile, result.problem.robot, result.problem.path
    grid_t = profile.times()
    T = float(grid_t[-1])
    count = int(np.floor(T / dt + 1e-9))
    t = np.arange(count + 1) * dt
    if T - count * dt > 1e-12:
        t = np.append(t, T)
    t[-1] = T
    k = np.clip(np.searchsorted(grid_t, t, side="right") - 1, 0, profile.a.shape[0] - 1)
    since = t - grid_t[k]
    a, sd0 = profile.a[k], np.sqrt(profile.b)[k]
    sd = np.maximum(sd0 + a * since, 0.0)
    s = np.clip(profile.s[k] + sd0 * since + 0.5 * a * since**2, profile.s[0], profile.s[-1])
    s[-1] = profile.s[-1]
    q, dqs, ddqs = path.q(s), path.dq(s), path.ddq(s)
    dq = dqs * sd[:, None]
    ddq = dqs * a[:, None] + ddqs * (sd**2)[:, None]
    tau = robot.inverse_dynamics(q, dq, ddq) + robot.friction_torque(dq)
    return {"t": t, "s": s, "sd": sd, "sdd": a, "q": q, "dq": dq, "ddq": ddq, "tau": tau}


def interior_times(result: ct.Result, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``count`` times inside grid intervals (θ ∈ [0.25, 0.75]) and each one's interval duration [s]."""
    times = result.profile.times()
    rng = np.random.default_rng(seed)
    k = rng.integers(0, times.size - 1, count)
    span = np.diff(times)[k]
    return times[k] + rng.uniform(0.25, 0.75, count) * span, span


def test_result_trajectory_is_the_continuous_object(solved: ct.Result) -> None:
    traj = solved.trajectory()
    assert isinstance(traj, ct.Trajectory) and isinstance(traj.sample(0.01), ct.Samples)
    assert traj.duration == pytest.approx(solved.duration, rel=tol.FINAL_TIME_REL)
    np.testing.assert_array_equal(traj.path_interval, [0.0, traj.duration])
    assert traj.dof == solved.problem.robot.dof
    assert traj.sample(0.01).joint_names == solved.problem.robot.joint_names


@pytest.mark.parametrize("dt", [1e-3, 7.3e-3])
def test_samples_equal_the_sampled_time_law(solved: ct.Result, dt: float) -> None:
    """sample(dt) gives what the sampled-only trajectory gave, and evaluating the object at the sample times
    gives the same q, q̇, q̈, τ (same arithmetic: to rounding, 1e-12)."""
    traj = solved.trajectory()
    samples = traj.sample(dt)
    expected = reference_samples(solved, dt)
    for name in FIELDS:
        got, want = getattr(samples, name), expected[name]
        assert got.shape == want.shape, name
        np.testing.assert_allclose(got, want, rtol=tol.TRAJECTORY_VS_SAMPLES, atol=0.0, err_msg=name)
    for order, name in enumerate(("q", "dq", "ddq")):
        np.testing.assert_allclose(
            traj(samples.t, order), getattr(samples, name), rtol=tol.TRAJECTORY_VS_SAMPLES, atol=0.0, err_msg=name
        )
    np.testing.assert_allclose(traj.torque(samples.t), samples.tau, rtol=tol.TRAJECTORY_VS_SAMPLES, atol=0.0)


def test_any_time_numbers_and_arrays(solved: ct.Result) -> None:
    traj = solved.trajectory()
    t, _ = interior_times(solved, 7)
    n = traj.dof
    at = traj.at(t)
    for order, name in enumerate(("q", "dq", "ddq")):
        assert traj(t, order).shape == (7, n)
        np.testing.assert_array_equal(traj(t, order), getattr(at, name))
        np.testing.assert_array_equal(traj(float(t[3]), order), getattr(at, name)[3])
        assert traj(float(t[3]), order).shape == (n,)
    np.testing.assert_array_equal(traj.torque(t), at.tau)
    np.testing.assert_array_equal(traj.eval(t), traj(t))
    np.testing.assert_array_equal(traj.evald(t), traj(t, 1))
    np.testing.assert_array_equal(traj.evaldd(t), traj(t, 2))
    np.testing.assert_array_equal(traj.derivative(0)(t), traj(t))
    np.testing.assert_array_equal(traj.derivative()(t), traj(t, 1))
    np.testing.assert_array_equal(traj.derivative(1).derivative(1)(t), traj(t, 2))
    # the ends: the path's ends at rest (the circle and the random path are rest to rest)
    path = solved.problem.path
    np.testing.assert_allclose(traj(0.0), path.q(path.s_start)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj(traj.duration), path.q(path.s_end)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj(traj.duration, 1), 0.0, atol=1e-9)


def test_grid_times_reach_the_grid_points(solved: ct.Result) -> None:
    """The time law reaches s_k at t_k from the left too: s(t) evaluated on the previous interval, just before."""
    traj = solved.trajectory()
    times, s = solved.profile.times(), solved.profile.s
    before = traj.at(np.nextafter(times[1:-1], -np.inf))
    np.testing.assert_allclose(before.s, s[1:-1], rtol=0, atol=1e-9 * solved.problem.path.length)
    np.testing.assert_allclose(before.sd, np.sqrt(solved.profile.b[1:-1]), rtol=1e-9, atol=1e-12)


def test_derivatives_match_finite_differences(solved: ct.Result) -> None:
    """Central differences of q(t) and q̇(t) with step h = 1e-4 of the interval's duration, inside intervals (the
    time law is smooth there; s̈ jumps at the grid times): error ≈ h²|q⃛|/6 + ε|q|/h, measured ~1e-9 of the
    largest value."""
    traj = solved.trajectory()
    t, span = interior_times(solved, 200)
    h = 1e-4 * span
    for order in (0, 1):
        difference = (traj(t + h, order) - traj(t - h, order)) / (2.0 * h[:, None])
        exact = traj(t, order + 1)
        assert np.abs(difference - exact).max() <= tol.TRAJECTORY_FD_REL * np.abs(exact).max(), order
    # q̇ is continuous at the grid times (b is), q̈ may jump there (s̈ does)
    times = solved.profile.times()[1:-1]
    left, right = traj(np.nextafter(times, -np.inf), 1), traj(times, 1)
    assert np.abs(left - right).max() <= 1e-9 * np.abs(right).max()


def test_torque_is_rnea_of_the_joint_state(solved: ct.Result) -> None:
    traj = solved.trajectory()
    t, _ = interior_times(solved, 5, seed=3)
    robot = solved.problem.robot
    q, dq, ddq = traj(t), traj(t, 1), traj(t, 2)
    expected = robot.inverse_dynamics(q, dq, ddq) + robot.friction_torque(dq)
    np.testing.assert_array_equal(traj.torque(t), expected)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda tr: tr(-1e-3), "t"),
        (lambda tr: tr(tr.duration * (1 + 1e-9)), "t"),
        (lambda tr: tr(np.nan), "t"),
        (lambda tr: tr(np.zeros((2, 2))), "t"),
        (lambda tr: tr("0.1"), "t"),
        (lambda tr: tr(True), "t"),
        (lambda tr: tr(0.1, 3), "order"),
        (lambda tr: tr(0.1, 1.0), "order"),
        (lambda tr: tr.derivative(3), "k"),
        (lambda tr: tr.derivative(2).derivative(1), "k"),
        (lambda tr: tr.derivative(-1), "k"),
        (lambda tr: tr.torque([0.1, -0.1]), "t"),
        (lambda tr: tr.sample(0.0), "dt"),
    ],
)
def test_bad_evaluations_name_the_field(solved: ct.Result, call, field: str) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        call(solved.trajectory())
    assert info.value.field == field


def test_construction_is_checked(two_link, circle, arm6) -> None:
    problem = ct.Problem(two_link, circle, 20)
    profile = ct.Profile.from_b(problem.s, np.full(21, 0.5))
    assert Trajectory(two_link, circle, profile).duration == pytest.approx(circle.length / np.sqrt(0.5))
    for args, field in [
        ((circle, circle, profile), "robot"),
        ((two_link, two_link, profile), "path"),
        ((two_link, circle, problem), "profile"),
        ((arm6, circle, profile), "path"),
        ((two_link, circle, ct.Profile.from_b(problem.s * 2.0, np.full(21, 0.5))), "profile"),
        ((two_link, circle, ct.Profile.from_b(problem.s, np.r_[np.zeros(2), np.ones(19)])), "profile"),
    ]:
        with pytest.raises(ct.InvalidInputError) as info:
            Trajectory(*args)
        assert info.value.field == field
