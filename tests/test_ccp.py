"""The one convex–concave loop (:func:`cvxtopp.formulations.ccp.convex_concave`) and its three users."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp.errors import InfeasibleError, SolverError
from cvxtopp.formulations.ccp import Iterate, convex_concave

from .test_import_contract import graph


def _sqrt_program(point: np.ndarray) -> Iterate[float]:
    """The fastest x (duration 1/x) with x + √x ≤ 2, √ replaced by its tangent at c = point[0], which lies above
    √: x + √c/2 + x/(2√c) ≤ 2. The true optimum is x* = 1; every iterate meets the true row (the tangent is
    an inner approximation) and the durations fall monotonically towards 1."""
    c = float(point[0])
    x = (2.0 - math.sqrt(c) / 2.0) / (1.0 + 0.5 / math.sqrt(c))
    assert x + math.sqrt(x) <= 2.0 + 1e-12
    return Iterate(x, 1.0 / x, np.array([x]))


def test_the_iterates_fall_to_the_true_optimum() -> None:
    out = convex_concave(np.array([4.0]), _sqrt_program, tol=1e-12, max_iter=100)
    assert out.stop == "converged" and out.lowered == 0
    assert out.best is not None and out.best.value == pytest.approx(1.0, abs=1e-6)
    assert all(b <= a for a, b in zip(out.history, out.history[1:], strict=False))
    assert out.best.duration == min(out.history)


def test_the_cap_is_reported() -> None:
    out = convex_concave(np.array([4.0]), _sqrt_program, tol=1e-15, max_iter=3)
    assert out.stop == "cap" and len(out.history) == 3 and out.best is not None


def test_an_infeasible_first_point_is_lowered_then_refused() -> None:
    calls: list[float] = []

    def step(point: np.ndarray) -> Iterate[float]:
        calls.append(float(point[0]))
        if point[0] > 1.0:
            raise InfeasibleError("tangents too high", index=3)
        return _sqrt_program(point)

    out = convex_concave(np.array([64.0]), step, tol=1e-12, max_iter=50)
    assert out.lowered == 3 and calls[:4] == [64.0, 16.0, 4.0, 1.0]  # ÷4 each time
    assert out.stop == "converged" and out.lowered_at == (3, 3, 3)  # the stage each InfeasibleError named
    with pytest.raises(InfeasibleError):
        convex_concave(np.array([64.0]), step, tol=1e-12, max_iter=50, lowerings=2)
    with pytest.raises(SolverError):  # a solver failure of the first iterate is not lowered

        def broken(point: np.ndarray) -> Iterate[float]:
            raise SolverError("socp", "CLARABEL", "NumericalError")

        convex_concave(np.array([4.0]), broken, tol=1e-12, max_iter=50)


def test_a_later_failure_keeps_the_best_iterate() -> None:
    seen = []

    def step(point: np.ndarray) -> Iterate[float]:
        seen.append(point)
        if len(seen) == 3:
            raise SolverError("socp", "CLARABEL", "NumericalError")
        return _sqrt_program(point)

    out = convex_concave(np.array([4.0]), step, tol=1e-12, max_iter=50)
    assert out.stop == "failed" and len(out.history) == 2
    assert out.best is not None and out.best.duration == min(out.history)


def test_a_rise_stops_and_infeasible_iterates_are_never_returned() -> None:
    durations = iter([3.0, 2.0, 1.5, 1.7])
    feasible = iter([True, False, True, True])

    def step(point: np.ndarray) -> Iterate[float]:
        T = next(durations)
        return Iterate(T, T, point, next(feasible))

    out = convex_concave(np.array([1.0]), step, tol=1e-9, max_iter=50)
    assert out.history == (3.0, 2.0, 1.5, 1.7) and out.stop == "rose"
    assert out.best is not None and out.best.duration == 1.5
    assert out.discarded == (2,)  # the infeasible iterate is recorded as discarded


def test_socp_toppra_and_the_smoother_use_the_one_loop() -> None:
    deps = graph()
    for user in ("cvxtopp.formulations.socp", "cvxtopp.formulations.toppra_friction", "cvxtopp.smoothing.local"):
        assert "cvxtopp.formulations.ccp" in deps[user], user
    robot = ct.Robot.two_link().with_limits(coulomb=(1.0, 0.5), viscous=(1.0, 0.5))
    problem = ct.Problem(robot, ct.JointPath.two_link_circle(), 60, scheme="collocation")
    for method in ("socp", "toppra-lp"):
        result = ct.solve(problem, method)
        assert result.friction_stop in ("converged", "rose") and result.friction_iterations >= 2
        assert result.duration == pytest.approx(min(result.history), rel=1e-12)
