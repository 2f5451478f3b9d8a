"""The stage LPs of TOPP-RA: the stage data and the stage-solver backends (Clarabel on directly assembled
data, any CVXPY LP solver through a parametrised CVXPY problem, and the registered ones such as ``"exact"``),
chosen by name.

See :mod:`.toppra_lp` for the method. With Clarabel (the default) every stage LP is an update + solve of data
assembled once for Clarabel (:mod:`.toppra_clarabel`); ``direct=False`` or another solver builds each LP shape
once as a DPP-parametrised CVXPY problem and re-solves it with new parameter values (:class:`CvxpyStageSolver`).
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ..problem import Problem
from .base import CvxpySolve, SolveOutcome
from .options import SolverSettings

log = logging.getLogger(__name__)

__all__ = [
    "METHOD",
    "StageData",
    "StageSolver",
    "CvxpyStageSolver",
    "STAGE_SOLVERS",
    "DIRECT_SOLVERS",
    "register_direct_solver",
    "register_stage_solver",
    "make_stage_solver",
    "lp_solvers",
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


class CvxpyStageSolver(StageSolver):
    """Stage LPs as two parametrised CVXPY problems (2-variable and 1-variable), compiled once and re-solved
    with new parameter values (CVXPY's DPP fast path) for any CVXPY LP solver.

    Clarabel with ``direct`` (the default settings) uses the directly assembled data of
    :class:`.toppra_clarabel.ClarabelStageSolver` instead (:data:`DIRECT_SOLVERS`).
    """

    name = "CLARABEL"

    def __init__(
        self,
        data: StageData,
        solver: str = "CLARABEL",
        options: Mapping[str, object] | None = None,
    ) -> None:
        super().__init__(data)
        self.name = solver
        t0 = time.perf_counter()
        self._build_cvxpy(data.Au.shape[1], solver, dict(options or {}))
        self.build_time_s = time.perf_counter() - t0

    def _build_cvxpy(self, r: int, solver: str, opts: dict[str, object]) -> None:
        """The two parametrised CVXPY problems, compiled once for ``solver``."""
        import cvxpy as cp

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
        self._set2(k, c, xlo, xhi, tlo, thi)
        out = self._p2.solve()
        value = self._z.value if out.ok else None
        return (np.asarray(value, dtype=float) if value is not None else np.full(2, np.nan)), out

    def lp1(self, k: int, x: float, tlo: float, thi: float, relax: float = 0.0) -> tuple[float, SolveOutcome]:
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


#: CVXPY solver name → a backend that calls that solver on directly assembled data, used unless the settings
#: say ``direct=False`` (:mod:`.toppra_clarabel` registers ``"CLARABEL"``)
DIRECT_SOLVERS: dict[str, StageSolverFactory] = {}


def register_direct_solver(name: str, factory: StageSolverFactory) -> None:
    """Register the direct backend of the CVXPY solver ``name`` (upper case)."""
    DIRECT_SOLVERS[name] = factory


@functools.cache
def lp_solvers() -> tuple[str, ...]:
    """The installed CVXPY solvers that take a stage LP (all but SCIPY), sorted; looked up once a process."""
    import cvxpy as cp

    return tuple(sorted(s for s in cp.installed_solvers() if s != "SCIPY"))


def make_stage_solver(name: str | None, data: StageData, settings: SolverSettings) -> StageSolver:
    """The stage solver called ``name`` (default CLARABEL, on directly assembled data) with ``settings``."""
    key = "CLARABEL" if name is None else str(name)
    if key in STAGE_SOLVERS:
        return STAGE_SOLVERS[key](data, dict(settings.solver_options))
    upper = key.upper()
    lp_capable = list(lp_solvers())
    if upper not in lp_capable:
        valid = sorted(STAGE_SOLVERS) + lp_capable
        raise InvalidInputError("solver", name, f"unknown stage-LP solver; valid: {', '.join(valid)}")
    if settings.direct and upper in DIRECT_SOLVERS:
        return DIRECT_SOLVERS[upper](data, dict(settings.solver_options))
    return CvxpyStageSolver(data, upper, settings.solver_options)
