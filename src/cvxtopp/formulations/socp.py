"""Verscheure's SOCP in b = ṡ² (Verscheure, Demeulenaere, Swevers, De Schutter, Diehl, IEEE TAC 2009).

Variables: b ∈ R^{N+1} (grid values of ṡ²), e ∈ R^{N+1} with e_k ≤ √b_k (rotated cone), d ∈ R^N with
d_k ≥ 1/(e_k + e_{k+1}) (hyperbolic cone). The objective Σ 2Δ_k d_k is the exact duration of the
piecewise-constant-s̈ profile. s̈ is eliminated: a_k = (b_{k+1} − b_k)/(2Δ_k), so each limit row is linear
in (b_k, b_{k+1}). Its optimum is the global optimum of the discrete problem on the grid.

Viscous friction (a row term H·√b̂) is handled by convex–concave iterations (Lipp & Boyd 2016):
the side of a row where H·√b̂ is concave is linearised by the tangent of √ at the previous iterate b̄
(clamped to b̄ ≥ ε so the tangent exists). The tangent lies above √, so each iterate satisfies the
true constraints, and because the previous iterate stays feasible the duration never increases. The
convex side is kept exact with a hypograph variable ê ≤ √b̂. The first linearisation point is the
optimum without viscous friction (Coulomb only); if its tangents admit no profile (heavy friction: the
tangent exceeds √ by √b̄/2 at b = 0), the point is lowered (b̄ ← b̄/4, at most four times). Iterations stop
when |ΔT| ≤ ``ccp_tol``·T, when T rises (in exact arithmetic it cannot, so a rise is the solver's accuracy
floor, ~1e-9·T), or after ``ccp_max_iter``; the best iterate is returned. e_0 and e_N are fixed to
ṡ_start and ṡ_end: otherwise e_0 ≤ √b_0 with b_0 = 0 met to a tolerance ε lets e_0 ≈ √ε buy ~1e-7·T.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..diagnose import infeasible_error
from ..errors import InfeasibleError, SolverError
from ..problem import Problem
from ..result import Profile, Result, Timings
from .base import CvxpySolve, check_outcome, register, resolve_solver

log = logging.getLogger(__name__)

__all__ = ["solve_socp", "SocpModel"]


def _row_matrices(problem: Problem) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray]:
    """Sparse maps from b (N+1,) to the flattened rows (N·r,).

    Returns (A, S, point) where A·b is the linear part F·a + G·b̂ with a eliminated, S·b = b̂ repeated per
    row, and ``point[i]`` is the constraint-point index of flattened row i.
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
    S = sp.csr_matrix(
        (
            np.concatenate([np.full(N * r, w0), np.full(N * r, w1)]),
            (np.concatenate([idx, idx]), np.concatenate([point, point + 1])),
        ),
        shape=(N * r, N + 1),
    )
    S.eliminate_zeros()
    return A, S, point


class SocpModel:
    """The SOCP for one Problem, built once; with viscous friction the tangents are parameters.

    Parameters
    ----------
    problem : Problem
    solver : str
        CVXPY conic solver name.
    max_jump : float or None
        When set, also bound the torque jump at every interior grid point,
        |m_j(s_k)(a_k − a_{k−1})| ≤ max_jump·τmax_j (the ``smooth-socp`` formulation).
    solver_options : dict
        Passed to the solver.
    """

    def __init__(
        self,
        problem: Problem,
        solver: str,
        *,
        max_jump: float | None = None,
        solver_options: dict[str, object] | None = None,
    ) -> None:
        self.problem = problem
        rows = problem.rows
        N, _ = rows.F.shape
        A, S, point = _row_matrices(problem)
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
        self.alpha: cp.Parameter | None = None
        self.beta: cp.Parameter | None = None
        if pos.size or neg.size:
            # hypograph ê ≤ √b̂ at the constraint points (exact, convex side)
            if problem.scheme == "collocation":
                e_hat = e[:-1]
            else:
                e_hat = cp.Variable(N, name="e_hat")
                b_hat = 0.5 * (b[:-1] + b[1:])
                cons.append(cp.SOC(b_hat + 1.0, cp.vstack([2.0 * e_hat, b_hat - 1.0]), axis=0))
            # tangent √b̂ ≈ α b̂ + β at b̄ (concave side), α = 1/(2√b̄), β = √b̄/2
            self.alpha = cp.Parameter(N, nonneg=True, name="alpha")
            self.beta = cp.Parameter(N, nonneg=True, name="beta")
            for idx, concave_upper in ((pos, True), (neg, False)):
                if not idx.size:
                    continue
                Hs = H[idx]
                E = sp.csr_matrix((np.ones(idx.size), (np.arange(idx.size), point[idx])), shape=(idx.size, N))
                linear = A[idx] @ b
                exact = linear + cp.multiply(Hs, E @ e_hat)
                tangent = linear + cp.multiply(Hs, cp.multiply(E @ self.alpha, S[idx] @ b) + E @ self.beta)
                if concave_upper:
                    cons += [tangent <= hi[idx], exact >= lo[idx]]
                else:
                    cons += [exact <= hi[idx], tangent >= lo[idx]]
        if max_jump is not None:
            cons += self._jump_rows(b, max_jump)
        objective = cp.Minimize(2.0 * problem.delta @ d)
        t0 = time.perf_counter()
        if self.alpha is not None:
            self._set_tangent(np.ones(N))
        self.cvx = cp.Problem(objective, cons)
        self.solver = solver
        self._solve = CvxpySolve(self.cvx, solver, solver_options)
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

    def _set_tangent(self, b_bar: np.ndarray) -> None:
        assert self.alpha is not None and self.beta is not None
        floor = 1e-8 * max(1.0, float(np.max(b_bar, initial=0.0)))
        root = np.sqrt(np.maximum(b_bar, floor))
        self.alpha.value = 0.5 / root
        self.beta.value = 0.5 * root

    def _solve_once(self, method: str) -> tuple[np.ndarray, object]:
        outcome = self._solve.solve()
        if outcome.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise infeasible_error(self.problem, method, self.solver, outcome.raw_status)
        check_outcome(outcome, method, self.solver)
        value = self.b.value
        if value is None:
            raise SolverError(method, self.solver, outcome.raw_status, detail="no primal solution returned")
        b = np.maximum(np.asarray(value, dtype=float), 0.0)
        b[0], b[-1] = self.problem.b_start, self.problem.b_end
        return b, outcome

    def run(
        self, method: str, *, ccp_tol: float = 1e-9, ccp_max_iter: int = 50
    ) -> tuple[Profile, str, str, int, float, tuple[float, ...], tuple[str, ...]]:
        """Solve (iterating when friction requires it).

        Returns (profile, status, solver_status, iterations, solve_time_s, history, notes).
        """
        problem = self.problem
        t_solve = 0.0
        iters = 0
        inaccurate = False
        history: list[float] = []
        notes: list[str] = []
        if self.alpha is None:
            b, out = self._solve_once(method)
            return (
                Profile.from_b(problem.s, b),
                "inaccurate" if out.inaccurate else "optimal",
                out.raw_status,
                out.iterations,
                out.seconds,
                (),
                (),
            )
        # Start from the optimum without viscous friction, then iterate tangents.
        # (the same Problem with its √b̂ coefficients zeroed: no second pinocchio pass in a formulation)
        start = copy.copy(problem)
        object.__setattr__(start, "rows", dataclasses.replace(problem.rows, H=np.zeros_like(problem.rows.H)))
        b_bar, out0 = SocpModel(start, self.solver, solver_options=self._solve.options)._solve_once(method)
        t_solve += out0.seconds
        iters += out0.iterations
        out = out0
        best_b, best_T = b_bar, np.inf
        for _ in range(ccp_max_iter):
            self._set_tangent(problem.b_hat(b_bar))
            for lowered in range(5 if not history else 1):
                try:
                    b_bar, out = self._solve_once(method)
                    break
                except InfeasibleError:
                    # Only the first tangents can be infeasible (later ones contain the previous iterate):
                    # the Coulomb-only optimum can be so fast that its tangents (≥ √ by √b̄/2 at b = 0) leave
                    # no slow profile. Lower the linearisation point, as toppra_friction does, then give up.
                    if history or lowered == 4:
                        raise
                    b_bar = b_bar / 4.0
                    notes.append("first friction tangents infeasible; linearisation point ÷4")
                    log.info(notes[-1])
                    self._set_tangent(problem.b_hat(b_bar))
            t_solve += out.seconds
            iters += out.iterations
            inaccurate |= out.inaccurate
            history.append(Profile.from_b(problem.s, b_bar).duration)
            if history[-1] < best_T:
                best_b, best_T = b_bar, history[-1]
            if len(history) >= 2:
                change = history[-1] - history[-2]
                if abs(change) <= ccp_tol * history[-1]:
                    break
                if change > 0:
                    # in exact arithmetic T never rises (the previous iterate is feasible for the new
                    # tangents); a rise is the solver's accuracy floor: stop and keep the best iterate
                    notes.append(
                        f"friction iterations stopped at the solver's accuracy: T rose by {change / history[-1]:.2g}·T"
                        f" at iteration {len(history)}; the best iterate is returned"
                    )
                    log.info(notes[-1])
                    break
        else:
            notes.append(f"friction iterations hit the cap ({ccp_max_iter}) before |ΔT| ≤ {ccp_tol:g}·T")
            log.warning(notes[-1])
        return (
            Profile.from_b(problem.s, best_b),
            "inaccurate" if inaccurate else "optimal",
            out.raw_status,
            iters,
            t_solve,
            tuple(history),
            tuple(notes),
        )


def _run(problem: Problem, method: str, solver: str | None, max_jump: float | None, **options: object) -> Result:
    name = resolve_solver(solver, needs_soc=True)
    ccp_tol = float(options.pop("ccp_tol", 1e-9))  # type: ignore[arg-type]
    ccp_max_iter = int(options.pop("ccp_max_iter", 50))  # type: ignore[arg-type]
    model = SocpModel(problem, name, max_jump=max_jump, solver_options=dict(options))
    profile, status, raw, iters, t_solve, history, notes = model.run(method, ccp_tol=ccp_tol, ccp_max_iter=ccp_max_iter)
    settings: dict[str, object] = {"scheme": problem.scheme, "solver_options": dict(options)}
    if max_jump is not None:
        settings["max_jump"] = max_jump
    return Result(
        problem=problem,
        profile=profile,
        method=method,
        solver=name,
        status=status,
        solver_status=raw,
        timings=Timings(coefficients_s=problem.coefficient_time_s, build_s=model.build_time_s, solve_s=t_solve),
        settings=settings,
        iterations=iters,
        history=history,
        notes=notes,
    )


@register("socp", "Verscheure's SOCP in b = ṡ² (global optimum on the grid)")
def solve_socp(problem: Problem, solver: str | None = None, **options: object) -> Result:
    """Solve the time-optimal problem as one SOCP.

    Parameters
    ----------
    problem : Problem
    solver : str, optional
        Any installed CVXPY conic solver (default ``"CLARABEL"``).
    **options
        ``ccp_tol`` (1e-9) and ``ccp_max_iter`` (50) for viscous friction; the rest go to the solver.
    """
    return _run(problem, "socp", solver, None, **options)
