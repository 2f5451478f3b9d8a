"""Verscheure's SOCP in b = ṡ² as a CVXPY model (Verscheure, Demeulenaere, Swevers, De Schutter, Diehl, IEEE
TAC 2009): every scheme, viscous friction (tangent parameters, see :mod:`.socp`), the torque-jump rows of
smooth-socp, and any installed conic solver.

Variables: b ∈ R^{N+1} (grid values of ṡ²), e ∈ R^{N+1} with e_k ≤ √b_k (rotated cone), d ∈ R^N with
d_k ≥ 1/(e_k + e_{k+1}) (hyperbolic cone). The objective Σ 2Δ_k d_k is the exact duration of the
piecewise-constant-s̈ profile. s̈ is eliminated: a_k = (b_{k+1} − b_k)/(2Δ_k), so each limit row is linear
in (b_k, b_{k+1}).
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..objectives import Objective
from ..problem import Problem
from .base import CvxpySolve, SolveOutcome
from .socp_objective import ObjectiveModel

__all__ = ["CvxpySocp", "row_matrices"]


def row_matrices(problem: Problem) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray]:
    """Sparse maps from b (N+1,) to the flattened rows (N·r,).

    Returns (A, S, point) where A·b is the linear part F·a + G·b̂ with a eliminated, S·b is each row's √
    argument b̂ + E·a (weights 1 − θ, θ on b_k, b_{k+1}), and ``point[i]`` is the constraint-point index of
    flattened row i.
    """
    rows = problem.rows
    N, r = rows.F.shape
    w0, w1 = problem.weights
    two_delta = 2.0 * problem.delta[:, None]
    P = -rows.F / two_delta + w0 * rows.G  # coefficient of b_k
    Q = rows.F / two_delta + w1 * rows.G  # coefficient of b_{k+1}
    point = np.repeat(np.arange(N), r)
    idx = np.arange(N * r)
    A = sp.csr_matrix(
        (np.concatenate([P.ravel(), Q.ravel()]), (np.concatenate([idx, idx]), np.concatenate([point, point + 1]))),
        shape=(N * r, N + 1),
    )
    shift = (rows.E / two_delta).ravel()  # E·a = E/(2Δ)·(b_{k+1} − b_k)
    S = sp.csr_matrix(
        (
            np.concatenate([w0 - shift, w1 + shift]),
            (np.concatenate([idx, idx]), np.concatenate([point, point + 1])),
        ),
        shape=(N * r, N + 1),
    )
    S.eliminate_zeros()
    return A, S, point


class CvxpySocp:
    """The SOCP for one Problem as a CVXPY model, built once; with viscous friction the tangents are parameters.

    Parameters
    ----------
    problem : Problem
    solver : str
        CVXPY conic solver name.
    max_jump : float or None
        When set, also bound the torque jump at every interior grid point,
        |m_j(s_k)(a_k − a_{k−1})| ≤ max_jump·τmax_j (the ``smooth-socp`` formulation).
    options : mapping
        Passed to the solver.
    fixed : mapping of int to float, optional
        b fixed at these grid nodes (a window re-solved between fixed ends, as the smoother does).
    objective : Objective, optional
        What to minimise (:mod:`cvxtopp.objectives`, built by :class:`~.socp_objective.ObjectiveModel`); default
        the duration Σ 2Δ_k d_k.

    Attributes
    ----------
    b : cvxpy.Variable
        Its ``value`` after :meth:`solve`.
    alpha, beta : cvxpy.Parameter or None
        The tangents of the viscous rows (:meth:`set_tangent`); None without viscous friction.
    goal : ObjectiveModel
        The objective on the model's variables (its value at a profile: :meth:`ObjectiveModel.value`).
    """

    notes: tuple[str, ...] = ()

    def __init__(
        self,
        problem: Problem,
        solver: str,
        *,
        max_jump: float | None = None,
        options: Mapping[str, object] | None = None,
        fixed: Mapping[int, float] | None = None,
        objective: Objective | None = None,
    ) -> None:
        self.problem = problem
        self.solver = solver
        self.options = dict(options or {})
        self.alpha: cp.Parameter | None = None
        self.beta: cp.Parameter | None = None
        rows = problem.rows
        N, _ = rows.F.shape
        A, S, point = row_matrices(problem)
        lo, hi, H = rows.lo.ravel(), rows.hi.ravel(), rows.H.ravel()
        pos, neg, lin = np.flatnonzero(H > 0), np.flatnonzero(H < 0), np.flatnonzero(H == 0)

        b = cp.Variable(N + 1, name="b")
        e = cp.Variable(N + 1, name="e")
        d = cp.Variable(N, name="d")
        cons: list[cp.Constraint] = [
            cp.SOC(b + 1.0, cp.vstack([2.0 * e, b - 1.0]), axis=0),  # e_k² ≤ b_k
            cp.SOC(d + e[:-1] + e[1:], cp.vstack([2.0 * np.ones(N), d - e[:-1] - e[1:]]), axis=0),  # d(e+e') ≥ 1
            b[0] == problem.b_start,
            b[N] == problem.b_end,
            # e_0, e_N fixed to √b_0, √b_N: with b_0 = 0 met only to the solver's tolerance ε, e_0 ≈ √ε would
            # otherwise buy a start speed the profile does not have (T noise ~1e-7, CCP could not converge)
            e[0] == problem.sd_start,
            e[N] == problem.sd_end,
        ]
        finite_cap = np.isfinite(problem.b_upper)
        if finite_cap.any():
            cons.append(b[finite_cap] <= problem.b_upper[finite_cap])
        if lin.size:
            A_lin = A[lin]
            cons += [A_lin @ b <= hi[lin], A_lin @ b >= lo[lin]]
        if pos.size or neg.size:
            # exact (convex) side: a lower bound of √ at each row's point. With weights (1 − θ, θ) on
            # (b_k, b_{k+1}) it is (1 − θ)e_k + θe_{k+1} ≤ √((1 − θ)b_k + θb_{k+1}) (concavity; exact at the
            # nodes); the midpoint scheme's own rows have a hypograph ê ≤ √b̂ of their own
            E_flat = rows.E.ravel()
            own_mid = np.zeros(E_flat.shape, dtype=bool)
            if problem.scheme == "midpoint":
                own_mid = E_flat == 0.0
                e_hat = cp.Variable(N, name="e_hat")
                b_hat = 0.5 * (b[:-1] + b[1:])
                cons.append(cp.SOC(b_hat + 1.0, cp.vstack([2.0 * e_hat, b_hat - 1.0]), axis=0))
            # concave side: the tangent √ ≈ α·b(point) + β at b̄, α = 1/(2√b̄), β = √b̄/2, one pair per row
            self._tangent_rows = np.concatenate([pos, neg])
            self.alpha = cp.Parameter(self._tangent_rows.size, nonneg=True, name="alpha")
            self.beta = cp.Parameter(self._tangent_rows.size, nonneg=True, name="beta")
            offset = 0
            for idx, concave_upper in ((pos, True), (neg, False)):
                if not idx.size:
                    continue
                Hs = H[idx]
                linear = A[idx] @ b
                mid = np.flatnonzero(own_mid[idx])
                root = S[idx] @ e
                if mid.size:
                    node_rows = np.flatnonzero(~own_mid[idx])
                    keep = sp.csr_matrix((np.ones(node_rows.size), (node_rows, node_rows)), shape=(idx.size, idx.size))
                    pick = sp.csr_matrix((np.ones(mid.size), (mid, point[idx[mid]])), shape=(idx.size, N))
                    root = keep @ (S[idx] @ e) + pick @ e_hat
                exact = linear + cp.multiply(Hs, root)
                ab = slice(offset, offset + idx.size)
                offset += idx.size
                tangent = linear + cp.multiply(Hs, cp.multiply(self.alpha[ab], S[idx] @ b) + self.beta[ab])
                if concave_upper:
                    cons += [tangent <= hi[idx], exact >= lo[idx]]
                else:
                    cons += [exact <= hi[idx], tangent >= lo[idx]]
        if max_jump is not None:
            cons += self._jump_rows(b, max_jump)
        cons += [b[int(node)] == float(value) for node, value in (fixed or {}).items()]
        self.goal = ObjectiveModel.build(objective if objective is not None else Objective(), problem, b, e, d)
        cons += self.goal.constraints
        t0 = time.perf_counter()
        if self.alpha is not None:
            self.set_tangent(np.ones(N + 1))
        self.cvx = cp.Problem(cp.Minimize(self.goal.expression), cons)
        self._solve = CvxpySolve(self.cvx, solver, self.options)
        self.build_time_s = time.perf_counter() - t0
        self.b = b

    def _jump_rows(self, b: cp.Variable, max_jump: float) -> list[cp.Constraint]:
        """|m_j(s_k)(a_k − a_{k−1})| ≤ δ·τmax_j at interior grid points k = 1…N−1."""
        problem = self.problem
        N = problem.N
        m = problem.nodes.m[1:-1] / problem.robot.torque_scale  # (N-1, n)
        delta = problem.delta
        a = cp.multiply(1.0 / (2.0 * delta), b[1:] - b[:-1])
        jump = a[1:] - a[:-1]  # (N-1,)
        n = m.shape[1]
        k = np.repeat(np.arange(N - 1), n)
        M = sp.csr_matrix((m.ravel(), (np.arange((N - 1) * n), k)), shape=((N - 1) * n, N - 1))
        return [cp.abs(M @ jump) <= max_jump]

    def set_tangent(self, b_bar: np.ndarray) -> None:
        """Linearise each row's √ from above at its own point's b on the grid profile ``b_bar`` (N+1,).

        α = 1/(2√b̄), β = √b̄/2 per viscous row, with b̄ the row's √ argument b̂ + E·a on ``b_bar``.
        """
        assert self.alpha is not None and self.beta is not None
        problem = self.problem
        b_bar = np.maximum(np.asarray(b_bar, dtype=float), 0.0)
        arg = problem.rows.sqrt_arg(np.diff(b_bar) / (2.0 * problem.delta), problem.b_hat(b_bar)).ravel()
        arg = arg[self._tangent_rows]
        floor = 1e-8 * max(1.0, float(np.max(arg, initial=0.0)))
        root = np.sqrt(np.maximum(arg, floor))
        self.alpha.value = 0.5 / root
        self.beta.value = 0.5 * root

    def solve(self) -> SolveOutcome:
        """Solve with the current tangents; sets ``b.value``."""
        return self._solve.solve()
