"""TOPP-RA as per-stage LPs (Pham & Pham, "A new approach to time-optimal path parameterization based
on reachability analysis", IEEE T-RO 2018; seed §3.2).

State x = b = ṡ², control u = a = s̈, transition x_{k+1} = x_k + 2Δ_k u_k. At stage k the admissible
pairs satisfy the rows of the Problem: lo_k ≤ Au_k·u + Ax_k·x ≤ hi_k, where b̂ = x + 2Δ_k w1 u folds the
scheme into the coefficients (Au = F + 2Δ w1 G, Ax = G).

* controllable sets (backward): K_N = {b_N}; K_k = [min x, max x] over admissible (u, x) at k with
  0 ≤ x ≤ b_upper_k and x + 2Δ_k u ∈ K_{k+1} — two 2-variable LPs per stage;
* greedy forward pass: x_0 = b_0; u_k = max u with (u, x_k) admissible and x_k + 2Δ_k u ∈ T_{k+1}, where the
  targets T_k ⊆ K_k are K_k with the tops of "falling" stages trimmed (:meth:`_Passes.targets`: near a
  zero-inertia point the top of K_k can be a state whose only steps stop the robot, ṡ_{k+1} ≈ 0);
* reachable sets: L_0 = {b_0}; L_{k+1} = {x + 2Δ_k u : x ∈ L_k, (u, x) admissible} ∩ χ_{k+1}, with
  χ_k the states from which one admissible step into [0, b_upper_{k+1}] exists (χ_N = [0, b_upper_N]).

The greedy profile is feasible and its duration is ≥ the SOCP optimum on the same grid.

Each LP shape is built once as a DPP-parametrised CVXPY problem; with Clarabel its parameter→data map is
read once and every stage is re-solved through Clarabel's data update (:class:`CvxpyStageSolver`). Stage
solvers are chosen by name through :data:`STAGE_SOLVERS` (``"exact"``: :mod:`.stage_exact`). A solver with
whole-pass kernels (``controllable_sets``, ``greedy_forward``, ``reachable_sets``) runs each pass in one call.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..diagnose import infeasible_error
from ..errors import CvxtoppError, InvalidInputError
from ..problem import Problem
from ..result import Profile, Result, Timings
from .base import CvxpySolve, SolveOutcome, check_outcome, register

log = logging.getLogger(__name__)

__all__ = ["solve_toppra_lp", "StageData", "CvxpyStageSolver", "STAGE_SOLVERS", "register_stage_solver"]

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

        from .socp import CLARABEL_STATUS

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

    def _settings(self, options: dict[str, object], base: dict[str, object]) -> object:
        settings = self._clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in {**base, **options}.items():
            setattr(settings, key, value)
        # presolve would drop rows with infinite bounds and forbid data updates; our bounds are finite
        settings.presolve_enable = False
        return settings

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

    def __init__(self, data: StageData, solver: str = "CLARABEL", options: dict[str, object] | None = None) -> None:
        super().__init__(data)
        self.name = solver
        opts = dict(options or {})
        direct = bool(opts.pop("direct", True))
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


#: trimming of the greedy targets (:meth:`_Passes._trim`), relative to max(1, max K_{k+1}): f_k(hi) within
#: TRIM_TOL of min(hi, max K_{k+1}) keeps hi, as does a rise of f_k to the left of hi below TRIM_GAIN (far
#: above the stage LPs' ~1e-10); the largest maximiser of f_k is located to TRIM_SLACK, the crossing
#: f_k(x) = x to TRIM_TOL within TRIM_ITERATIONS chords.
TRIM_TOL = 1e-9
TRIM_GAIN = 1e-8
TRIM_SLACK = 1e-10
TRIM_ITERATIONS = 30

StageSolverFactory = Callable[[StageData, dict[str, object]], StageSolver]

#: stage-LP backends by ``--solver`` name; CVXPY LP solvers are added lazily in :func:`make_stage_solver`.
STAGE_SOLVERS: dict[str, StageSolverFactory] = {}


def register_stage_solver(name: str, factory: StageSolverFactory) -> None:
    """Register a non-CVXPY stage-LP backend (e.g. ``"exact"``)."""
    STAGE_SOLVERS[name] = factory


def make_stage_solver(name: str | None, data: StageData, options: dict[str, object]) -> StageSolver:
    """The stage solver called ``name`` (default CLARABEL through CVXPY)."""
    key = "CLARABEL" if name is None else str(name)
    if key in STAGE_SOLVERS:
        return STAGE_SOLVERS[key](data, options)
    upper = key.upper()
    lp_capable = sorted(s for s in cp.installed_solvers() if s not in ("SCIPY",))
    if upper not in lp_capable:
        valid = sorted(STAGE_SOLVERS) + lp_capable
        raise InvalidInputError("solver", name, f"unknown stage-LP solver; valid: {', '.join(valid)}")
    return CvxpyStageSolver(data, upper, options)


class _Passes:
    """The three TOPP-RA passes over one StageData, counting iterations and solver time."""

    def __init__(self, problem: Problem, stage: StageSolver, trim: bool | str = "stalls") -> None:
        self.problem = problem
        self.stage = stage
        if trim not in (True, False, "stalls"):
            raise InvalidInputError("trim", trim, 'must be True, False or "stalls"')
        self.trim: bool | str = "stalls" if isinstance(trim, str) else bool(trim)  # see :meth:`forward`
        self.iterations = 0
        self.seconds = 0.0
        self.inaccurate = False
        self.last_status = "n/a"
        self.relaxed = 0.0

    def _spend(self, out: SolveOutcome) -> None:
        """Count an LP's iterations and seconds (also those of an attempt that is retried)."""
        self.iterations += out.iterations
        self.seconds += out.seconds

    def _account(self, out: SolveOutcome, k: int) -> None:
        self._spend(out)
        self.inaccurate |= out.inaccurate
        self.last_status = out.raw_status
        if out.ok:
            check_outcome(out, METHOD, self.stage.name, stage=k)

    def _infeasible(self, out: SolveOutcome, k: int, what: str) -> CvxtoppError | None:
        if out.ok:
            return None
        self._spend(out)  # the failed LP's time counts too
        if out.status.startswith("infeasible"):
            log.info("%s: the %s became empty at stage %d; diagnosing", METHOD, what, k)
            return infeasible_error(self.problem, METHOD, self.stage.name, f"{what} empty at stage {k}", stage=k)
        check_outcome(out, METHOD, self.stage.name, stage=k)  # raises SolverError
        return None

    def _whole_pass(self, name: str, n_lps: int, *args: object) -> np.ndarray | None:
        """Run the stage solver's whole-pass kernel ``name`` when it has one (e.g. the exact backend).

        Returns its result, or None when there is no such kernel or it stopped at an empty set (the
        per-stage loop then reruns and raises the diagnosed error).
        """
        kernel = getattr(self.stage, name, None)
        if kernel is None:
            return None
        value, bad, seconds = kernel(*args)
        self.seconds += seconds
        if bad >= 0:
            return None
        self.iterations += n_lps
        self.last_status = self.stage.name
        return value

    def controllable(self) -> np.ndarray:
        """K_k for k = N…0, shape (N+1, 2)."""
        p, d = self.problem, self.stage.data
        N = d.N
        K = self._whole_pass("controllable_sets", 2 * N, p.b_end)  # None: no whole-pass kernel, or it failed
        if K is None:
            K = np.empty((N + 1, 2))
            K[N] = (p.b_end, p.b_end)
            for k in range(N - 1, -1, -1):
                K[k] = self._one_step_set(k, *K[k + 1], raise_empty=True)
        # the sets' ends come from interior-point LPs, located to ~1e-9 relative (the forward pass widens rows
        # up to 1e-7 for the same reason): b_start within 1e-7 of K_0 is inside (found by property tests)
        tol = 1e-7 * max(1.0, K[0, 1])
        if not (K[0, 0] - tol <= p.b_start <= K[0, 1] + tol):
            raise infeasible_error(
                p, METHOD, self.stage.name, f"ṡ_start outside K_0 = [{np.sqrt(K[0, 0]):.6g}, {np.sqrt(K[0, 1]):.6g}]"
            )
        return K

    def _one_step_set(self, k: int, tlo: float, thi: float, raise_empty: bool) -> tuple[float, float] | None:
        """[min x, max x] over admissible (u, x) at k with 0 ≤ x ≤ b_upper_k, x + 2Δ_k u ∈ [tlo, thi].

        None when that set is empty and not ``raise_empty`` (else the diagnosed error is raised).
        """
        d = self.stage.data
        bounds = []
        for c in ((0.0, 1.0), (0.0, -1.0)):
            z, out = self.stage.lp2(k, c, 0.0, float(d.x_upper[k]), tlo, thi)
            if not out.ok and not raise_empty:
                self._spend(out)
                return None
            err = self._infeasible(out, k, "controllable set")
            if err is not None:
                raise err
            self._account(out, k)
            bounds.append(z[1])
        lo_k, hi_k = max(bounds[0], 0.0), min(bounds[1], float(d.x_upper[k]))
        return lo_k, max(hi_k, lo_k)

    def targets(self, K: np.ndarray) -> np.ndarray:
        """The greedy pass's target sets T_k ⊆ K_k, shape (N+1, 2): K with the tops of falling stages trimmed.

        At a falling stage (:meth:`StageData.falling_stages`, a zero-inertia point) the largest next state
        f_k(x) from x falls as x rises, and the top of K_k can be a state that is controllable only by a step
        that lands at the bottom of K_{k+1}: the greedy pass, which rides the top of the sets, stops the robot
        there (ṡ ≈ 0) and starts it again. The discrete constraints do not force this (the SOCP on the same
        grid passes at full speed): the row of the zero-inertia point pins b_k ≈ h/G with a tilt F·u/G that
        only a huge deceleration u exploits. T_k keeps the states x of K_k whose best step does not fall
        below both x and the top of T_{k+1} (f_k(x) ≥ min(x, max T_{k+1}); :meth:`_trim`), and T_{k−1}, … are
        the one-step sets of the trimmed T_k. Every T_k is a subset of K_k, so the greedy profile stays
        feasible; where no top is trimmed T = K and the pass is the plain one. K itself (the Result's
        ``controllable``) is not changed. If b_start falls outside T_0, K is used.
        """
        p = self.problem
        kernel = getattr(self.stage, "greedy_targets", None)
        T: np.ndarray | None
        if kernel is not None:
            T, n_lps, seconds = kernel(K)
            self.iterations += n_lps
            self.seconds += seconds
        else:
            T = self._targets(K)
        tol = 1e-7 * max(1.0, K[0, 1])
        if T is None or not (T[0, 0] - tol <= p.b_start <= T[0, 1] + tol):
            return K
        return T

    def _targets(self, K: np.ndarray) -> np.ndarray | None:
        """:meth:`targets` by per-stage LPs; None when a trimmed set became empty."""
        d = self.stage.data
        falling = d.falling_stages()
        T = K.copy()
        for k in range(d.N - 1, -1, -1):
            tlo, thi = float(T[k + 1, 0]), float(T[k + 1, 1])
            if T[k + 1, 1] != K[k + 1, 1] or T[k + 1, 0] != K[k + 1, 0]:
                bounds = self._one_step_set(k, tlo, thi, raise_empty=False)
                if bounds is None:
                    return None
                T[k] = bounds
            if falling[k] and T[k, 1] > T[k, 0]:
                T[k, 1] = self._trim(k, float(T[k, 0]), float(T[k, 1]), tlo, thi)
        return T

    def _trim(self, k: int, lo: float, hi: float, tlo: float, thi: float) -> float:
        """The largest x in [lo, hi] with f_k(x) ≥ min(x, thi), f_k(x) the largest next state from x.

        f_k is concave (the projection of a polygon). If f_k(hi) ≥ min(hi, thi), or f_k does not rise to
        the left of hi, hi is kept. Otherwise x_a (the largest maximiser of f_k) is found by two LPs, and
        the answer is x_a if f_k(x_a) < x_a, else the crossing f_k(x) = x in [x_a, hi], by regula falsi
        (Illinois; f_k is piecewise linear, one chord is usually exact). Any value in [lo, hi] keeps the
        targets feasible; the accuracy only matters for the duration.
        """
        dd = float(self.stage.data.two_delta[k])
        scale = max(1.0, thi)

        def f(x: float) -> float | None:
            u, out = self._greedy_u(k, x, tlo, thi)
            if not out.ok:
                return None
            self._account(out, k)
            return min(max(x + dd * u, tlo), thi)

        f_hi = f(hi)
        if f_hi is None or f_hi >= min(hi, thi) - TRIM_TOL * scale:
            return hi
        z, out = self.stage.lp2(k, (-dd, -1.0), lo, hi, tlo, thi)  # max x + 2Δu over [lo, hi]
        if not out.ok:
            self._spend(out)
            return hi
        self._account(out, k)
        best = min(float(z[1] + dd * z[0]), thi)
        if best <= f_hi + TRIM_GAIN * scale:
            return hi  # f_k does not fall at hi: a genuine bound
        z, out = self.stage.lp2(k, (0.0, -1.0), lo, hi, best - TRIM_SLACK * scale, thi)  # largest maximiser
        if not out.ok:
            self._spend(out)
            return hi
        self._account(out, k)
        a = min(max(float(z[1]), lo), hi)
        f_a = f(a)
        if f_a is None:
            return hi
        ga, b, gb = f_a - a, hi, f_hi - hi
        if ga <= 0.0:
            return a
        side = 0
        for _ in range(TRIM_ITERATIONS):
            c = b - gb * (b - a) / (gb - ga)
            f_c = f(c)
            if f_c is None:
                break
            gc = f_c - c
            if abs(gc) <= TRIM_TOL * scale:
                return c
            if gc > 0.0:
                a, ga = c, gc
                if side > 0:
                    gb *= 0.5
                side = 1
            else:
                b, gb = c, gc
                if side < 0:
                    ga *= 0.5
                side = -1
        return a

    def _greedy_u(self, k: int, x: float, tlo: float, thi: float) -> tuple[float, SolveOutcome]:
        """max u with (u, x) admissible at k and x + 2Δ_k u ∈ [tlo, thi], retried with widened rows."""
        u, out = self.stage.lp1(k, x, tlo, thi)
        relax = 0.0
        while not out.ok and relax < 1e-7:
            # x_k sits on the boundary of K_k, which an interior-point solver locates to ~1e-9
            # relative: retry with the rows widened by a tolerance far below grid_violation's 1e-6.
            self._spend(out)
            relax = 1e-10 if relax == 0.0 else 10.0 * relax
            u, out = self.stage.lp1(k, x, tlo, thi, relax=relax)
        if relax > 0.0 and out.ok:
            self.relaxed = max(self.relaxed, relax)
        return u, out

    def forward(self, K: np.ndarray) -> Profile:
        """Greedy forward pass inside K, or inside the trimmed targets :meth:`targets` (``trim``).

        ``trim="stalls"`` (the default) runs the plain pass and, only when it stops the robot at an interior
        grid point (:func:`~cvxtopp.scaling.stalled_points`), runs it again inside the targets; ``True``
        always uses the targets, ``False`` never.
        """
        from ..scaling import stalled_points

        p = self.problem
        if self.trim is True:
            x = self._greedy(self.targets(K))
        else:
            x = self._greedy(K)
            if self.trim == "stalls" and stalled_points(x, K).size:
                T = self.targets(K)
                if T is not K:
                    x = self._greedy(T)
        return Profile.from_b(p.s, x)

    def _greedy(self, T: np.ndarray) -> np.ndarray:
        """The greedy states x_k inside the sets T (K or the targets), shape (N+1,)."""
        p, d = self.problem, self.stage.data
        N = d.N
        x = self._whole_pass("greedy_forward", N, T, p.b_start)  # None: no kernel, or it failed
        if x is None:
            x = np.empty(N + 1)
            x[0] = min(max(p.b_start, T[0, 0]), T[0, 1])
            for k in range(N):
                tlo, thi = T[k + 1]
                u, out = self._greedy_u(k, float(x[k]), tlo, thi)
                err = self._infeasible(out, k, "greedy step (x outside its controllable set)")
                if err is not None:
                    raise err
                self._account(out, k)
                x[k + 1] = min(max(x[k] + d.two_delta[k] * u, tlo), thi)
        x[0], x[N] = p.b_start, p.b_end
        return x

    def reachable(self) -> np.ndarray:
        """L_k for k = 0…N, shape (N+1, 2) (intersected with the one-step sets χ_k)."""
        p, d = self.problem, self.stage.data
        N = d.N
        L_fast = self._whole_pass("reachable_sets", 4 * N, p.b_start)
        if L_fast is not None:
            return L_fast
        chi = np.empty((N + 1, 2))
        chi[N] = (0.0, d.x_upper[N])
        for k in range(N):
            vals = []
            for c in ((0.0, 1.0), (0.0, -1.0)):
                z, out = self.stage.lp2(k, c, 0.0, float(d.x_upper[k]), 0.0, float(d.x_upper[k + 1]))
                if not out.ok:
                    self._spend(out)
                    vals = [np.nan, np.nan]
                    break
                self._account(out, k)
                vals.append(z[1])
            chi[k] = vals
        L = np.full((N + 1, 2), np.nan)
        L[0] = (p.b_start, p.b_start)
        for k in range(N):
            if np.isnan(L[k]).any() or np.isnan(chi[k + 1]).any():
                break
            vals = []
            for sign in (1.0, -1.0):
                c = (sign * d.two_delta[k], sign * 1.0)
                z, out = self.stage.lp2(k, c, float(L[k, 0]), float(L[k, 1]), 0.0, float(d.x_upper[k + 1]))
                if not out.ok:
                    self._spend(out)
                    vals = [np.nan, np.nan]
                    break
                self._account(out, k)
                vals.append(z[1] + d.two_delta[k] * z[0])
            lo_k, hi_k = max(vals[0], chi[k + 1, 0]), min(vals[1], chi[k + 1, 1])
            L[k + 1] = (lo_k, hi_k) if lo_k <= hi_k + 1e-9 * max(1.0, abs(hi_k)) else (np.nan, np.nan)
        return L


@register(METHOD, "TOPP-RA: per-stage LPs (controllable sets, greedy forward pass, reachable sets)")
def solve_toppra_lp(problem: Problem, solver: str | None = None, **options: object) -> Result:
    """Solve the time-optimal problem with TOPP-RA's per-stage LPs.

    Parameters
    ----------
    problem : Problem
    solver : str, optional
        Stage-LP backend: a CVXPY LP solver (default ``"CLARABEL"``) or a registered backend.
    **options
        ``reachable`` (bool, default True): also compute the reachable sets. ``trim`` (default
        ``"stalls"``): the greedy pass aims at the trimmed targets (:meth:`_Passes.targets`) when the plain
        pass stops the robot at an interior grid point; ``True``: always (closer to the SOCP optimum wherever
        the plain pass dips at a zero-inertia point); ``False``: the plain greedy pass of Pham & Pham 2018
        (that of the ``toppra`` package). The rest go to the solver.
    """
    reachable = bool(options.pop("reachable", True))
    trim = options.pop("trim", "stalls")
    if problem.rows.has_sqrt:  # viscous friction: repeated linearised passes (toppra_friction.py)
        from .toppra_friction import solve_toppra_friction

        return solve_toppra_friction(problem, solver, reachable=reachable, trim=trim, **options)
    data = StageData.linear(problem)
    t0 = time.perf_counter()
    stage = make_stage_solver(solver, data, dict(options))
    build = time.perf_counter() - t0
    passes = _Passes(problem, stage, trim=trim)
    K = passes.controllable()
    profile = passes.forward(K)
    L = passes.reachable() if reachable else np.empty((0, 2))
    notes = ()
    if passes.relaxed:
        notes = (f"forward pass widened some rows by {passes.relaxed:g} (normalised) at boundary states",)
    return Result(
        problem=problem,
        profile=profile,
        method=METHOD,
        solver=stage.name,
        status="inaccurate" if passes.inaccurate else "optimal",
        solver_status=passes.last_status,
        timings=Timings(coefficients_s=problem.coefficient_time_s, build_s=build, solve_s=passes.seconds),
        settings={"scheme": problem.scheme, "reachable": reachable, "trim": trim, "solver_options": dict(options)},
        controllable=K,
        reachable=L,
        iterations=passes.iterations,
        notes=notes,
    )
