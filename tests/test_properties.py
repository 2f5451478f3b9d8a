"""Property tests (hypothesis) over random serial chains and random waypoint paths (issue 7, item 7).

Each example builds a chain of 2–7 revolute joints in pinocchio (random axes, link lengths and masses),
torque limits a random multiple of the largest gravity torque along the path (so a time law exists), a
random cubic-spline path, and a random scheme and grid (N = 40…100). Properties:

* ``grid_violation`` ≤ GRID_VIOLATION for socp and toppra-lp;
* socp ≤ toppra-lp · (1 + SOCP_LE_RA_REL) (the SOCP is the global optimum on the same grid);
* the trajectory's time is strictly increasing and its final time equals the duration;
* τ re-evaluated by pinocchio RNEA at the constraint points equals the linear model m·a + c·b̂ + g
  (normalised by τmax, to RNEA_MODEL);
* smoothing never increases the grid violation (beyond GRID_VIOLATION).

The random chains run with ``-m slow`` (≈ 75 s): 25 examples, derandomised so that a run is reproducible, and
300 more drawn afresh; the default run keeps the regression case and the chain builder's check.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import cvxtopp as ct
from cvxtopp import metrics

from . import tolerances as tol

AXES = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}


@dataclass(frozen=True)
class Chain:
    """A drawn example: chain geometry, path and problem settings."""

    axes: tuple[str, ...]
    lengths: tuple[float, ...]
    masses: tuple[float, ...]
    margin: float
    n_waypoints: int
    amplitude: float
    path_seed: int
    grid: int
    scheme: str


@st.composite
def chains(draw: st.DrawFn) -> Chain:
    n = draw(st.integers(2, 7))
    floats = st.floats
    return Chain(
        axes=("Z",) + tuple(draw(st.lists(st.sampled_from("XYZ"), min_size=n - 1, max_size=n - 1))),
        lengths=tuple(draw(st.lists(floats(0.1, 1.0), min_size=n, max_size=n))),
        masses=tuple(draw(st.lists(floats(0.2, 5.0), min_size=n, max_size=n))),
        margin=draw(floats(1.5, 4.0)),
        n_waypoints=draw(st.integers(3, 6)),
        amplitude=draw(floats(0.2, 1.5)),
        path_seed=draw(st.integers(0, 2**31 - 1)),
        grid=draw(st.integers(40, 100)),
        scheme=draw(st.sampled_from(["collocation", "midpoint"])),
    )


def build_model(chain: Chain) -> pin.Model:
    """Serial chain: joint j about its axis, link j a rod of length l_j and mass m_j along x (the first up z)."""
    model = pin.Model()
    parent = 0
    placement = pin.SE3.Identity()
    for j, (axis, length, mass) in enumerate(zip(chain.axes, chain.lengths, chain.masses, strict=True)):
        parent = model.addJoint(parent, AXES[axis](), placement, f"j{j + 1}")
        lever = np.array([0.0, 0.0, length / 2]) if j == 0 else np.array([length / 2, 0.0, 0.0])
        rod = mass * length**2 / 12.0
        inertia = np.diag([rod, rod, rod]) + 1e-3 * mass * np.eye(3)  # a rod with some thickness
        model.appendBodyToJoint(parent, pin.Inertia(mass, lever, inertia), pin.SE3.Identity())
        offset = np.array([0.0, 0.0, length]) if j == 0 else np.array([length, 0.0, 0.0])
        placement = pin.SE3(np.eye(3), offset)
    return model  # gravity: pinocchio's default, 9.81 m/s² along −z


def build_problem(chain: Chain) -> ct.Problem:
    model = build_model(chain)
    n = model.nv
    path = ct.JointPath.random_waypoints(n, chain.n_waypoints, seed=chain.path_seed, amplitude=chain.amplitude)
    data = model.createData()
    gravity = np.array([pin.computeGeneralizedGravity(model, data, q) for q in path.q(np.linspace(0, 1, 101))])
    # a margin over the largest gravity torque, and a floor for joints gravity does not load
    limits = chain.margin * np.abs(gravity).max(axis=0) + 0.5 * np.asarray(chain.masses)
    robot = ct.Robot.create(model, limits, name=f"chain{n}")
    return ct.Problem(robot, path, chain.grid, scheme=chain.scheme)


def rnea_at_points(problem: ct.Problem, profile: ct.Profile) -> np.ndarray:
    """τ by pinocchio RNEA at the constraint points from (q, q′√b̂, q′a + q″b̂), normalised, shape (N, n)."""
    pts = problem.points
    b_hat = problem.b_hat(profile.b)
    sd = np.sqrt(b_hat)[:, None]
    tau = problem.robot.inverse_dynamics(pts.q, pts.dq * sd, pts.dq * profile.a[:, None] + pts.ddq * b_hat[:, None])
    return tau / problem.robot.torque_scale


def never_silently_absurd(socp: ct.Result, ra: ct.Result) -> None:
    """toppra-lp far above the SOCP optimum on the same grid must come with its stops (Result.stalls)."""
    if ra.duration > (1 + tol.GREEDY_GAP_FLAG) * socp.duration:
        assert ra.stalls, (ra.duration, socp.duration)


def check(chain: Chain, *, smooth_greedy: bool = False) -> None:
    problem = build_problem(chain)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        socp = ct.solve(problem, "socp")
        ra = ct.solve(problem, "toppra-lp", reachable=False)
    for result in (socp, ra):
        assert result.status == "optimal", (result.method, result.solver_status)
        assert metrics.grid_violation(problem, result.profile) <= tol.GRID_VIOLATION, result.method

    assert socp.duration <= ra.duration * (1 + tol.SOCP_LE_RA_REL)
    never_silently_absurd(socp, ra)

    traj = socp.trajectory().sample(socp.duration / 300)
    assert (np.diff(traj.t) > 0).all()
    assert traj.t[0] == 0.0
    assert traj.t[-1] == pytest.approx(socp.duration, rel=tol.FINAL_TIME_REL)

    for result in (socp, ra):
        model = problem.points.torque(result.profile.a, problem.b_hat(result.profile.b)) / problem.robot.torque_scale
        assert np.abs(rnea_at_points(problem, result.profile) - model).max() <= tol.RNEA_MODEL

    smoothing = pytest.importorskip("cvxtopp.smoothing")
    if hasattr(smoothing, "smooth"):
        for result in (socp, ra) if smooth_greedy else (socp,):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                smoothed = smoothing.smooth(result, method="improved-bezier")
            before = metrics.grid_violation(problem, result.profile)
            after = metrics.grid_violation(problem, smoothed.profile)
            assert after <= max(before, tol.GRID_VIOLATION), (result.method, before, after)


COMMON = {
    "deadline": None,
    "database": None,
    "phases": (Phase.explicit, Phase.generate),  # no shrinking: each example costs a solve, and the
    # failing example is printed as drawn
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
}


@pytest.mark.slow
@settings(max_examples=25, derandomize=True, **COMMON)
@given(chain=chains())
def test_random_chains(chain: Chain) -> None:
    check(chain)


@pytest.mark.slow
@settings(max_examples=300, **COMMON)
@given(chain=chains())
def test_random_chains_many(chain: Chain) -> None:
    check(chain, smooth_greedy=True)


#: drawn by an early run: TOPP-RA's greedy pass stops at s = 44/45 and its duration is 9.6e6 s (SOCP: 47.5 s)
STALLING = Chain(
    ("Z", "Z", "Y", "Z", "X", "Y"),
    (
        0.5728188902281534,
        0.3792176880030601,
        0.5372518229486102,
        0.9005390509141002,
        0.9406391643606247,
        0.42201567703816323,
    ),
    (
        2.9433431875028524,
        1.7449730771645222,
        3.0526401449585445,
        1.8219738824342395,
        2.079771202535174,
        4.473316889623003,
    ),
    2.067893983833449,
    5,
    1.0101432880918553,
    104252791,
    45,
    "collocation",
)


def test_greedy_stall_is_never_silent() -> None:
    """The regression case: the properties hold, and an absurd greedy duration carries the stops and a warning."""
    from cvxtopp.scaling import StalledProfileWarning

    check(STALLING)
    problem = build_problem(STALLING)
    ra = ct.solve(problem, "toppra-lp", reachable=False)
    socp = ct.solve(problem, "socp")
    never_silently_absurd(socp, ra)
    # the plain greedy pass (no trimmed targets) still stops there: 9.6e6 s, flagged
    with pytest.warns(StalledProfileWarning):
        plain = ct.solve(problem, "toppra-lp", reachable=False, trim=False)
    assert plain.duration > (1 + tol.GREEDY_GAP_FLAG) * socp.duration
    never_silently_absurd(socp, plain)
    assert any(s == pytest.approx(44 / 45, rel=1e-12) for s in plain.stalls)  # the stop at s = 44/45


def test_builder_matches_pinocchio_mass_matrix() -> None:
    """The chain builder itself: the path coefficient m = M(q)q′ against pinocchio's crba."""
    chain = Chain(("Z", "Y", "Y", "X"), (0.4, 0.6, 0.5, 0.2), (3.0, 2.0, 1.0, 0.5), 2.0, 4, 1.0, 7, 40, "collocation")
    problem = build_problem(chain)
    model = problem.robot.model
    data = model.createData()
    for k in (0, 17, 39):
        M = pin.crba(model, data, problem.points.q[k])
        M = np.triu(M) + np.triu(M, 1).T
        assert np.allclose(M @ problem.points.dq[k], problem.points.m[k], atol=tol.PINOCCHIO_IDENTITY)


#: drawn by the slow run: K_0's lower end came out 2.3e-9 (interior-point accuracy) above b_start = 0
K0_EDGE = Chain(
    ("Z", "X", "X"),
    (0.5862311547392113, 0.99999, 0.9),
    (0.5, 4.640785940589375, 4.108218707087834),
    1.5,
    5,
    1.0745845608741944,
    5,
    84,
    "collocation",
)


def test_start_on_the_edge_of_k0() -> None:
    check(K0_EDGE)
