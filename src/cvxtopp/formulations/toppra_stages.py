"""The stage LPs of TOPP-RA: the stage data and the stage-solver backends (CVXPY with Clarabel's data update,
any CVXPY LP solver, and the registered ones such as ``"exact"``), chosen by name.

See :mod:`.toppra_lp` for the method. Each LP shape is built once as a DPP-parametrised CVXPY problem; with
Clarabel its parameter→data map is read once and every stage is re-solved through Clarabel's data update
(:class:`CvxpyStageSolver`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..errors import InvalidInputError
from ..problem import Problem
from .base import CvxpySolve, SolveOutcome
from .clarabel_setup import CLARABEL_STATUS, clarabel_settings
from .options import SolverSettings

log = logging.getLogger(__name__)

__all__ = [
    "METHOD",
    "StageData",
    "StageSolver",
    "CvxpyStageSolver",
    "STAGE_SOLVERS",
    "register_stage_solver",
    "make_stage_solver",
]

METHOD = "toppra-lp"


@dataclass(frozen=True, eq=False)
class StageData:
    """Stage-LP data: rows lo ≤ Au·u + Ax·x ≤ hi, all of shape (N, r); ``two_delta`` = 2Δ_k, shape (N,)."""

    Au: np.ndarray
    Ax: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    two_delta: np.ndarray
    x_upper: np.ndarray  # (N+1,) b_upper

    @classmethod
    def linear(cls, problem: Problem) -> StageData:
        """The rows of a Problem without √b̂ terms."""
        rows = problem.rows
        _, w1 = problem.weights
        two_delta = 2.0 * problem.delta
        return cls(
            Au=rows.F + (two_delta * w1)[:, None] * rows.G,
            Ax=rows.G.copy(),
            lo=rows.lo.copy(),
            hi=rows.hi.copy(),
            two_delta=two_delta,
            x_upper=problem.b_upper.copy(),
        )

    @property
    def N(self) -> int:
        """Number of stages."""
        return int(self.Au.shape[0])

    def falling_stages(self) -> np.ndarray:
        """Stages whose largest next state can fall as the state rises, shape (N,) bool.

        Where row i bounds u, the next state is x + 2Δ·(h_i − Ax_i·x)/Au_i, of slope 1 − 2Δ·Ax_i/Au_i in x:
        negative when |Au_i| < 2Δ·|Ax_i| with the same sign, i.e. near a zero-inertia point (m_i(s) = Au_i
        crosses zero and the row is almost a bound on b alone). Elsewhere the largest next state is
        nondecreasing in x_k and the plain greedy pass is optimal step by step.
        """
        t = self.two_delta[:, None] * self.Ax
        bounded = np.isfinite(self.lo) | np.isfinite(self.hi)
        falls = ((self.Au > 0.0) & (t > self.Au)) | ((self.Au < 0.0) & (t < self.Au))
        return np.asarray((falls & bounded).any(axis=1))


class StageSolver:
    """Interface of a stage-LP backend. Each call returns (solution, SolveOutcome)."""

    name = "abstract"

    def __init__(self, data: StageData) -> None:
        self.data = data
        self.build_time_s = 0.0

    def lp2(
        self, k: int, c: tuple[float, float], xlo: float, xhi: float, tlo: float, thi: float
    ) -> tuple[np.ndarray, SolveOutcome]:
        """min c·(u, x) s.t. rows_k, xlo ≤ x ≤ xhi, tlo ≤ x + 2Δ_k u ≤ thi; returns (u, x)."""
        raise NotImplementedError

    def lp1(self, k: int, x: float, tlo: float, thi: float, relax: float = 0.0) -> tuple[float, SolveOutcome]:
        """max u s.t. rows_k at this fixed x (widened by ``relax``), tlo ≤ x + 2Δ_k u ≤ thi."""
        raise NotImplementedError


class _DirectClarabelLP:
    """One compiled CVXPY LP re-solved by calling Clarabel directly with updated data.

    The Clarabel data (q, the values of A on a fixed sparsity pattern, b) of a DPP problem is affine in the
    flattened parameter vector θ. The map D(θ) = D₀ + M·θ is read off the compiled problem once, at build,
    by ``get_problem_data`` at a base point and at each unit step (and checked at a third point). A stage
    update is then one small mat-vec and ``DefaultSolver.update`` + ``solve``: no CVXPY on the hot path.
    ``available`` is False when the structure is not affine on a fixed pattern (the caller then uses the
    ordinary CVXPY re-solve).
    """

    def __init__(
        self,
        problem: cp.Problem,
        params: list[cp.Parameter],
        variable: cp.Variable,
        options: dict[str, object],
        rng: np.random.Generator,
    ) -> None:
        import clarabel
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        self._status_map = CLARABEL_STATUS
        self.problem, self.params = problem, params
        self.available = False
        sizes = [int(np.prod(p.shape)) if p.shape else 1 for p in params]
        self._splits = np.cumsum(sizes)[:-1]
        n = int(sum(sizes))
        theta0 = rng.uniform(0.5, 1.5, n)
        base = self._data(theta0)
        q0, A0, b0, dims, col = base
        if col < 0:  # more than one CVXPY variable: the solution map is not a plain slice
            return
        self._pattern = (A0.indices.copy(), A0.indptr.copy(), A0.shape)
        d0 = np.concatenate([q0, A0.data, b0])
        M = np.empty((d0.size, n))
        for i in range(n):
            theta = theta0.copy()
            theta[i] += 1.0
            q, A, b, _, _ = self._data(theta)
            if not self._same_pattern(A):
                return
            M[:, i] = np.concatenate([q, A.data, b]) - d0
        self._M, self._d0 = M, d0 - M @ theta0
        theta1 = rng.uniform(0.5, 1.5, n)
        q1, A1, b1, _, _ = self._data(theta1)
        if not self._same_pattern(A1):
            return
        check = np.concatenate([q1, A1.data, b1])
        if not np.allclose(self._d0 + M @ theta1, check, rtol=1e-12, atol=1e-12):
            return
        self._nq, self._nA = q0.size, A0.data.size
        self._col = slice(col, col + variable.size)
        self._clarabel, self._cones = clarabel, dims_to_solver_cones(dims)
        self._fallback_settings = self._settings(options, {})
        self._P = sp.csc_matrix((q0.size, q0.size))
        A = sp.csc_matrix((A0.data.copy(), *self._pattern[:2]), shape=A0.shape)
        settings = self._settings(options, STAGE_LP_SETTINGS)
        self._solver = clarabel.DefaultSolver(self._P, q0, A, b0, self._cones, settings)
        self.available = bool(self._solver.is_data_update_allowed())
        self.fallbacks = 0

    def _settings(self, options: Mapping[str, object], base: Mapping[str, object]) -> object:
        # presolve would drop rows with infinite bounds and forbid data updates; our bounds are finite
        return clarabel_settings(base, options, presolve_enable=False)

    def _same_pattern(self, A: sp.csc_matrix) -> bool:
        ind, ptr, shape = self._pattern
        return A.shape == shape and np.array_equal(A.indices, ind) and np.array_equal(A.indptr, ptr)

    def _data(self, theta: np.ndarray) -> tuple[np.ndarray, sp.csc_matrix, np.ndarray, object, int]:
        for p, v in zip(self.params, np.split(theta, self._splits), strict=True):
            p.value = v.reshape(p.shape) if p.shape else float(v[0])
        data, _, _ = self.problem.get_problem_data("CLARABEL")
        A = sp.csc_matrix(data["A"])
        A.sort_indices()
        col = data[cp.settings.PARAM_PROB].var_id_to_col
        var_col = min(col.values()) if len(col) == 1 else -1
        return np.asarray(data["c"], dtype=float), A, np.asarray(data["b"], dtype=float), data["dims"], var_col

    def solve(self, theta: np.ndarray) -> tuple[np.ndarray | None, SolveOutcome]:
        """Solve at the parameter vector θ; returns (variable value or None, outcome)."""
        t0 = time.perf_counter()
        d = self._d0 + self._M @ theta
        nq, nA = self._nq, self._nA
        q, A_values, b = d[:nq], d[nq : nq + nA], d[nq + nA :]
        self._solver.update(q=q, A=A_values, b=b)
        sol = self._solver.solve()
        raw = str(sol.status)
        status = self._status_map.get(raw, cp.SOLVER_ERROR)
        iterations = int(sol.iterations)
        if status != cp.OPTIMAL and not status.startswith("infeasible"):
            # second attempt from scratch with Clarabel's default tolerances
            self.fallbacks += 1
            A = sp.csc_matrix((A_values, *self._pattern[:2]), shape=self._pattern[2])
            sol = self._clarabel.DefaultSolver(self._P, q, A, b, self._cones, self._fallback_settings).solve()
            raw = str(sol.status)
            status = self._status_map.get(raw, cp.SOLVER_ERROR)
            iterations += int(sol.iterations)
        value = None
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            value = np.asarray(sol.x, dtype=float)[self._col]
        return value, SolveOutcome(status, raw, iterations, time.perf_counter() - t0)


#: Clarabel settings of the direct stage-LP path: tighter than the defaults (1e-8) so the sets agree with the
#: exact backend to ~1e-10; a 2-variable LP costs one or two more iterations for it.
STAGE_LP_SETTINGS: dict[str, object] = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}


class CvxpyStageSolver(StageSolver):
    """Stage LPs as two parametrised CVXPY problems (2-variable and 1-variable), compiled once.

    With Clarabel (the default) each problem's parameter→data map is taken once from the compiled problem
    and every stage is re-solved by Clarabel's data update (:class:`_DirectClarabelLP`), keeping Clarabel's
    raw status. Other solvers, or ``direct=False`` in the options, use CVXPY's DPP re-solve.
    """

    name = "CLARABEL"

    def __init__(
        self,
        data: StageData,
        solver: str = "CLARABEL",
        options: Mapping[str, object] | None = None,
        direct: bool = True,
    ) -> None:
        super().__init__(data)
        self.name = solver
        opts = dict(options or {})
        r = data.Au.shape[1]
        t0 = time.perf_counter()
        # 2-variable LP in (u, x)
        z = cp.Variable(2, name="ux")
        self._au, self._ax = cp.Parameter(r, name="Au"), cp.Parameter(r, name="Ax")
        self._lo, self._hi = cp.Parameter(r, name="lo"), cp.Parameter(r, name="hi")
        self._xlo, self._xhi = cp.Parameter(name="xlo"), cp.Parameter(name="xhi")
        self._tlo, self._thi = cp.Parameter(name="tlo"), cp.Parameter(name="thi")
        self._dd, self._c = cp.Parameter(nonneg=True, name="two_delta"), cp.Parameter(2, name="c")
        row = cp.multiply(self._au, z[0]) + cp.multiply(self._ax, z[1])
        nxt = z[1] + self._dd * z[0]
        self._z = z
        prob2 = cp.Problem(
            cp.Minimize(self._c @ z),
            [
                row >= self._lo,
                row <= self._hi,
                z[1] >= self._xlo,
                z[1] <= self._xhi,
                nxt >= self._tlo,
                nxt <= self._thi,
            ],
        )
        # 1-variable LP in u at fixed x (bounds shifted on our side: products of parameters are not DPP)
        u = cp.Variable(name="u")
        self._au1 = cp.Parameter(r, name="Au1")
        self._rlo, self._rhi = cp.Parameter(r, name="rlo"), cp.Parameter(r, name="rhi")
        self._dd1 = cp.Parameter(nonneg=True, name="two_delta1")
        self._ulo, self._uhi = cp.Parameter(name="ulo"), cp.Parameter(name="uhi")
        self._u = u
        row1 = cp.multiply(self._au1, u)
        prob1 = cp.Problem(
            cp.Maximize(u),
            [row1 >= self._rlo, row1 <= self._rhi, self._dd1 * u >= self._ulo, self._dd1 * u <= self._uhi],
        )
        self._set2(0, (0.0, 1.0), 0.0, 1.0, 0.0, 1.0)
        self._set1(0, 0.0, 0.0, 1.0)
        self._p2 = CvxpySolve(prob2, solver, opts)
        self._p1 = CvxpySolve(prob1, solver, opts)
        self._d2: _DirectClarabelLP | None = None
        self._d1: _DirectClarabelLP | None = None
        if direct and solver == "CLARABEL":
            rng = np.random.default_rng(0)
            p2 = [self._au, self._ax, self._lo, self._hi, self._xlo, self._xhi, self._tlo, self._thi, self._dd, self._c]
            d2 = _DirectClarabelLP(prob2, p2, z, opts, rng)
            p1 = [self._au1, self._rlo, self._rhi, self._dd1, self._ulo, self._uhi]
            d1 = _DirectClarabelLP(prob1, p1, u, opts, rng)
            if d2.available and d1.available:
                self._d2, self._d1 = d2, d1
            else:
                log.info("toppra-lp: Clarabel data-update path unavailable; using CVXPY re-solves")
        self.build_time_s = time.perf_counter() - t0

    def _set2(self, k: int, c: tuple[float, float], xlo: float, xhi: float, tlo: float, thi: float) -> None:
        d = self.data
        self._au.value, self._ax.value = d.Au[k], d.Ax[k]
        self._lo.value, self._hi.value = d.lo[k], d.hi[k]
        self._xlo.value, self._xhi.value = xlo, xhi
        self._tlo.value, self._thi.value = tlo, thi
        self._dd.value = d.two_delta[k]
        self._c.value = np.asarray(c, dtype=float)

    def _set1(self, k: int, x: float, tlo: float, thi: float, relax: float = 0.0) -> None:
        d = self.data
        self._au1.value = d.Au[k]
        self._rlo.value = d.lo[k] - d.Ax[k] * x - relax
        self._rhi.value = d.hi[k] - d.Ax[k] * x + relax
        self._dd1.value = d.two_delta[k]
        self._ulo.value, self._uhi.value = tlo - x, thi - x

    def lp2(
        self, k: int, c: tuple[float, float], xlo: float, xhi: float, tlo: float, thi: float
    ) -> tuple[np.ndarray, SolveOutcome]:
        if self._d2 is not None:
            d = self.data
            theta = np.concatenate(
                [d.Au[k], d.Ax[k], d.lo[k], d.hi[k], (xlo, xhi, tlo, thi, d.two_delta[k], c[0], c[1])]
            )
            value, out = self._d2.solve(theta)
            return (value if value is not None else np.full(2, np.nan)), out
        self._set2(k, c, xlo, xhi, tlo, thi)
        out = self._p2.solve()
        value = self._z.value if out.ok else None
        return (np.asarray(value, dtype=float) if value is not None else np.full(2, np.nan)), out

    def lp1(self, k: int, x: float, tlo: float, thi: float, relax: float = 0.0) -> tuple[float, SolveOutcome]:
        if self._d1 is not None:
            d = self.data
            shift = d.Ax[k] * x
            theta = np.concatenate(
                [d.Au[k], d.lo[k] - shift - relax, d.hi[k] - shift + relax, (d.two_delta[k], tlo - x, thi - x)]
            )
            value, out = self._d1.solve(theta)
            return (float(value[0]) if value is not None else float("nan")), out
        self._set1(k, x, tlo, thi, relax)
        out = self._p1.solve()
        value = self._u.value if out.ok else None
        return (float(value) if value is not None else float("nan")), out


StageSolverFactory = Callable[[StageData, dict[str, object]], StageSolver]

#: stage-LP backends by ``--solver`` name; CVXPY LP solvers are added lazily in :func:`make_stage_solver`.
STAGE_SOLVERS: dict[str, StageSolverFactory] = {}


def register_stage_solver(name: str, factory: StageSolverFactory) -> None:
    """Register a non-CVXPY stage-LP backend (e.g. ``"exact"``)."""
    STAGE_SOLVERS[name] = factory


def make_stage_solver(name: str | None, data: StageData, settings: SolverSettings) -> StageSolver:
    """The stage solver called ``name`` (default CLARABEL through CVXPY) with ``settings``."""
    key = "CLARABEL" if name is None else str(name)
    if key in STAGE_SOLVERS:
        return STAGE_SOLVERS[key](data, dict(settings.solver_options))
    upper = key.upper()
    lp_capable = sorted(s for s in cp.installed_solvers() if s not in ("SCIPY",))
    if upper not in lp_capable:
        valid = sorted(STAGE_SOLVERS) + lp_capable
        raise InvalidInputError("solver", name, f"unknown stage-LP solver; valid: {', '.join(valid)}")
    return CvxpyStageSolver(data, upper, settings.solver_options, direct=settings.direct)
