"""The greedy forward pass at zero-inertia points: no interior stop where the SOCP passes at speed.

arm6 on random:5 without velocity limits, N = 500: the plain greedy pass (Pham & Pham 2018; toppra's too)
stops the robot (ṡ ≈ 0) at s = 0.13, 0.422 and 0.882, where one joint's m_j(s) = (M q′)_j crosses zero:
that torque row is almost a bound on b alone, b_k ≤ (h − F·u)/G, and the top of K_k is reachable only by
the step that brakes to x_{k+1} = 0 (F·u with u ≈ −72 buys b_k 4 % above h/G). The SOCP on the same grid
passes these points at full speed; toppra-lp re-runs its greedy pass inside the trimmed targets.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import metrics
from cvxtopp.scaling import StalledProfileWarning, stalled_points

from . import tolerances as tol


@pytest.fixture(scope="module")
def stalling() -> ct.Problem:
    robot = ct.Robot.arm6()
    robot = robot.with_limits(velocity_limits=np.full(robot.dof, np.inf))  # --vel-limit inf
    return ct.Problem(robot, ct.JointPath.from_spec("random:5", robot.dof), 500, scheme="collocation")


@pytest.fixture(scope="module")
def socp(stalling: ct.Problem) -> ct.Result:
    return ct.solve(stalling, "socp")


def test_the_plain_greedy_pass_stalls_there(stalling: ct.Problem, socp: ct.Result) -> None:
    """The case is real: the plain pass stops at three interior points and is 0.8 % slower than the SOCP."""
    with pytest.warns(StalledProfileWarning):
        plain = ct.solve(stalling, "toppra-lp", solver="exact", trim=False)
    stops = stalled_points(plain.profile.b, plain.controllable)
    assert np.allclose(stalling.s[stops], [0.13, 0.422, 0.882])
    assert plain.stalls == tuple(stalling.s[stops])  # the stops are recorded
    assert plain.duration > socp.duration * (1 + 5e-3)


@pytest.mark.parametrize("solver", [None, "exact"])
def test_toppra_lp_does_not_stall_and_matches_socp(stalling: ct.Problem, socp: ct.Result, solver: str | None) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", StalledProfileWarning)
        result = ct.solve(stalling, "toppra-lp", solver=solver)
    assert result.status == "optimal"
    b = result.profile.b
    assert not stalled_points(b, result.controllable).size
    where = np.searchsorted(stalling.s, [0.13, 0.422, 0.882])  # the plain pass's stops: now within 2 % of the SOCP's b
    assert (b[where] >= 0.97 * socp.profile.b[where]).all()
    assert result.stalls == ()
    assert metrics.grid_violation(stalling, result.profile) <= tol.GRID_VIOLATION
    assert socp.duration <= result.duration * (1 + tol.SOCP_LE_RA_REL)
    assert result.duration <= socp.duration * (1 + tol.STALL_SOCP_REL)
    # the controllable sets reported are still the true ones (the targets are subsets of them)
    with pytest.warns(StalledProfileWarning):  # the plain pass stops (the test above)
        plain = ct.solve(stalling, "toppra-lp", solver=solver, trim=False, reachable=False)
    assert np.array_equal(result.controllable, plain.controllable)


def test_trim_true_equals_stalls_here_and_bad_values_are_rejected(stalling: ct.Problem) -> None:
    auto = ct.solve(stalling, "toppra-lp", solver="exact", reachable=False)
    always = ct.solve(stalling, "toppra-lp", solver="exact", reachable=False, trim=True)
    assert np.array_equal(auto.profile.b, always.profile.b)
    with pytest.raises(ct.errors.InvalidInputError):
        ct.solve(stalling, "toppra-lp", solver="exact", trim="sometimes")
