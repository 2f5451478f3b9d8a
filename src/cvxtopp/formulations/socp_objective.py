"""An :class:`~cvxtopp.objectives.Objective` as a CVXPY expression on the SOCP's variables (b, e, d).

With a_k = (b_{k+1} − b_k)/(2Δ_k) eliminated, the interval torque τ_k = m(s_k)a_k + c(s_k)b_k + g(s_k) is an
affine map of b (a sparse matrix of shape (N·n, N+1) and an offset). The terms (definitions in
:mod:`cvxtopp.objectives`):

* time: Σ 2Δ_k d_k with d_k(e_k + e_{k+1}) ≥ 1 (the SOCP's own cone, Verscheure et al., IEEE TAC 2009);
* thermal energy: Σ 2Δ_k h_k with h_k ≥ ‖√w ⊙ τ_k‖²/(e_k + e_{k+1}), one rotated cone per interval,
  ‖(2√w ⊙ τ_k, h_k − y_k)‖ ≤ h_k + y_k with y_k = e_k + e_{k+1} (Verscheure et al. 2009, §IV-B: τ² over a
  lower bound of ṡ is jointly convex, and e_k ≤ √b_k is the rotated cone of the SOCP);
* torque variation: Σ w_j |τ_{k+1,j} − τ_{k,j}| (CVXPY's epigraph of abs);
* linear: α·b + β·a;
* a user term: the callable's expression, checked to be a convex scalar and DCP.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..errors import InvalidInputError
from ..objectives import (
    Linear,
    Objective,
    ObjectiveVariables,
    ThermalEnergy,
    Time,
    TorqueVariation,
    UserObjective,
    evaluate_objective,
)
from ..problem import Problem
from ..result import ObjectiveValue, Profile

__all__ = ["ObjectiveModel", "torque_map"]


def torque_map(problem: Problem) -> tuple[sp.csr_matrix, np.ndarray]:
    """(A, g) with A·b + g = τ_k flattened row by row (k major, joint minor), shape (N·n,) [N·m]."""
    nodes = problem.nodes
    N, n = problem.N, problem.robot.dof
    inv = 1.0 / (2.0 * problem.delta)  # a_k = inv_k (b_{k+1} − b_k)
    m, c = nodes.m[:-1], nodes.c[:-1]  # (N, n)
    row = np.arange(N * n)
    k = np.repeat(np.arange(N), n)
    on_k = (c - m * inv[:, None]).ravel()  # coefficient of b_k
    on_next = (m * inv[:, None]).ravel()  # coefficient of b_{k+1}
    A = sp.csr_matrix(
        (np.concatenate([on_k, on_next]), (np.concatenate([row, row]), np.concatenate([k, k + 1]))),
        shape=(N * n, N + 1),
    )
    return A, nodes.g[:-1].ravel()


@dataclass(frozen=True, eq=False)
class ObjectiveModel:
    """An objective built on one SOCP's variables.

    Attributes
    ----------
    objective : Objective
    expression : cvxpy.Expression
        The weighted sum to minimise.
    constraints : tuple of cvxpy.Constraint
        The epigraph cones of its terms.
    user : dict
        A user term's name → its expression.
    variables : ObjectiveVariables
    """

    objective: Objective
    expression: cp.Expression
    constraints: tuple[cp.Constraint, ...]
    user: dict[str, cp.Expression]
    variables: ObjectiveVariables

    @classmethod
    def build(
        cls, objective: Objective, problem: Problem, b: cp.Variable, e: cp.Variable, d: cp.Variable
    ) -> ObjectiveModel:
        """The objective on the variables b (N+1,), e ≤ √b (N+1,) and d ≥ 1/(e + e′) (N,) of ``problem``'s SOCP.

        Raises
        ------
        InvalidInputError
            (field ``objective``) a user term that is not a convex scalar DCP CVXPY expression, a linear term on
            another grid, joint weights of the wrong length.
        """
        N, n = problem.N, problem.robot.dof
        A, g = torque_map(problem)
        tau_flat = A @ b + g
        duration = 2.0 * problem.delta @ d
        variables = ObjectiveVariables(
            b=b,
            a=cp.multiply(1.0 / (2.0 * problem.delta), b[1:] - b[:-1]),
            tau=cp.reshape(tau_flat, (N, n), order="C"),
            e=e,
            d=d,
            duration=duration,
            s=problem.s,
            delta=problem.delta,
            problem=problem,
        )
        parts: list[cp.Expression] = []
        cons: list[cp.Constraint] = []
        user: dict[str, cp.Expression] = {}
        for weight, term in objective.terms:
            if weight == 0.0:
                continue
            expr: cp.Expression
            if isinstance(term, Time):
                expr = duration
            elif isinstance(term, ThermalEnergy):
                # h_k ≥ ‖√w ⊙ τ_k‖²/(σ·y_k), with σ = max_j w_j τmax_j² so that h = O(1) for the solver
                w = term.joint_weights(n)
                sigma = max(float(np.max(w * problem.robot.torque_scale**2)), 1e-300)
                scaled = cp.multiply(np.tile(np.sqrt(w / sigma), N), tau_flat)
                h = cp.Variable(N, name="thermal", nonneg=True)
                y = e[:-1] + e[1:]
                stacked = cp.vstack([2.0 * cp.reshape(scaled, (n, N), order="F"), cp.reshape(h - y, (1, N), order="F")])
                cons.append(cp.SOC(h + y, stacked, axis=0))
                expr = (2.0 * sigma) * problem.delta @ h
            elif isinstance(term, TorqueVariation):
                w = term.joint_weights(n)
                diff = tau_flat[n:] - tau_flat[:-n]
                expr = cp.sum(cp.multiply(np.tile(w, N - 1), cp.abs(diff))) if N > 1 else cp.Constant(0.0)
            elif isinstance(term, Linear):
                term.check_grid(problem)
                expr = term.on_b @ b + term.on_a @ variables.a
            else:
                expr = _user_expression(term, variables)
                user[term.name] = expr
            parts.append(weight * expr)
        return cls(objective, cp.sum(cp.hstack(parts)) if len(parts) > 1 else parts[0], tuple(cons), user, variables)

    def value(self, problem: Problem, profile: Profile) -> ObjectiveValue:
        """The objective at ``profile`` (a user term: its expression with b, e = √b and d = 1/(e + e′) set)."""
        if self.user:
            v = self.variables
            v.b.value = profile.b
            v.e.value = profile.sd
            with np.errstate(divide="ignore"):
                v.d.value = 1.0 / (profile.sd[:-1] + profile.sd[1:])

        def user_value(term: UserObjective) -> float:
            value = self.user[term.name].value
            return float(np.asarray(value).reshape(())) if value is not None else float("nan")

        return evaluate_objective(self.objective, problem, profile, user_value)


def _user_expression(term: UserObjective, variables: ObjectiveVariables) -> cp.Expression:
    """The user's expression, checked: a CVXPY expression, scalar, convex and DCP."""
    try:
        expr = term.function(variables)
    except Exception as exc:  # the user's code: its failure is a bad input, named
        raise InvalidInputError(
            "objective", term.name, f"the user objective raised {type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(expr, cp.Expression):
        raise InvalidInputError(
            "objective", term.name, f"the user objective must return a CVXPY expression, not {type(expr).__name__}"
        )
    if not expr.is_scalar():
        raise InvalidInputError(
            "objective", term.name, f"the user objective must be a scalar, not of shape {expr.shape}"
        )
    if not expr.is_dcp():
        raise InvalidInputError(
            "objective", term.name, f"the user objective is not DCP (curvature {expr.curvature}): {expr}"[:400]
        )
    if not expr.is_convex():
        raise InvalidInputError(
            "objective", term.name, f"the user objective must be convex to be minimised (curvature {expr.curvature})"
        )
    return expr
