"""Objectives against copp-py's ``copp2_socp`` (optional: skipped without copp_py).

copp2_socp's rows hold at both ends of every interval, our ``interpolation`` scheme; on the same grid (certify
off, so the grid stays the given one) the feasible sets are the same. Time and a linear term coincide as
optimal values. For thermal energy and torque variation, copp-py's own evaluation of a profile
(``objective_terms``) is our value function, but the profile copp2_socp returns does not minimise it (its
internal cost differs; docs/objectives.md): those are checked here as values at copp-py's profile, and that our
optimum is at most copp-py's objective at that profile, which is feasible for our rows. Their optimal values are
cross-checked against an independent CVXPY model in ``test_objectives.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp.metrics import grid_violation
from cvxtopp.objectives import Linear, ThermalEnergy, Time, TorqueVariation, evaluate_objective

from . import tolerances as tol

copp = pytest.importorskip("copp_py")


@pytest.fixture(scope="module", params=["circle", "arm6"])
def problem(request, two_link, circle, arm6, random6) -> ct.Problem:
    if request.param == "circle":
        return ct.Problem(two_link, circle, 40)
    return ct.Problem(arm6, random6, 40)


def _copp(problem: ct.Problem, objectives: list) -> tuple[ct.Profile, object]:
    from cvxtopp.bench.peers import copp_robot

    prob = copp.solver.copp2_socp.Problem(
        copp_robot(problem), objectives, idx_s_interval=(0, problem.N), a_boundary=(problem.b_start, problem.b_end)
    )
    res = copp.solver.copp2_socp.solve_expert(prob)
    assert res.a is not None, res.solver_status
    b = np.maximum(np.asarray(res.a, dtype=float), 0.0)
    return ct.Profile.from_b(problem.s, b), res


def test_time_matches_copp(problem: ct.Problem) -> None:
    _, res = _copp(problem, [copp.objective.Time(1.0)])
    ours = ct.solve(problem, "socp", objective="time", certify=False)
    assert ours.objective.value == pytest.approx(res.objective_value, rel=tol.OBJECTIVE_ORACLE_REL)


def test_linear_matches_copp(problem: ct.Problem) -> None:
    N = problem.N
    alpha, beta = 0.02 * np.cos(np.linspace(0.0, 3.0, N + 1)), np.linspace(-0.01, 0.01, N)
    profile, res = _copp(problem, [copp.objective.Time(1.0), copp.objective.Linear(1.0, alpha, beta)])
    objective = Time() + Linear(alpha, beta)
    assert evaluate_objective(objective, problem, profile).value == pytest.approx(
        res.objective_value, rel=tol.OBJECTIVE_VALUE_REL
    )
    ours = ct.solve(problem, "socp", objective=objective, certify=False)
    assert ours.objective.value == pytest.approx(res.objective_value, rel=tol.OBJECTIVE_ORACLE_REL)


@pytest.mark.parametrize("kind", ["thermal", "tv"])
def test_thermal_and_variation_values_match_copp(problem: ct.Problem, kind: str) -> None:
    n = problem.robot.dof
    normalize = np.linspace(0.5, 1.5, n) / problem.robot.torque_scale  # copp's n_j: our w_j = n_j² (thermal), n_j (tv)
    weight = 1e-3 if kind == "thermal" else 1e-2
    if kind == "thermal":
        theirs = copp.objective.ThermalEnergy(weight, normalize)
        term = ThermalEnergy(tuple(normalize**2))
    else:
        theirs = copp.objective.TotalVariationTorque(weight, normalize)
        term = TorqueVariation(tuple(normalize))
    profile, res = _copp(problem, [copp.objective.Time(1.0), theirs])
    objective = Time() + weight * term
    value = evaluate_objective(objective, problem, profile)
    assert value.value == pytest.approx(res.objective_value, rel=tol.OBJECTIVE_VALUE_REL)
    assert value.term(kind) == pytest.approx(float(res.objective_terms[1]), rel=tol.OBJECTIVE_VALUE_REL)
    # copp-py's profile is feasible for our rows, so our optimum is at most its objective
    assert grid_violation(problem, profile) <= tol.GRID_VIOLATION
    ours = ct.solve(problem, "socp", objective=objective, certify=False)
    assert ours.objective.value <= res.objective_value * (1 + tol.OBJECTIVE_ORACLE_REL)
