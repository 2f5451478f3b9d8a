"""The convex subproblem of ``jerk-scp``: a CVXPY model in (b, s̈) at the nodes, built once, its jerk rows
linearised through parameters.

Variables (see :mod:`cvxtopp.jerk_law` for the time law): b_k = ṡ² and a_k = s̈ at the nodes k = 0…N, with
b_0 = b_N = a_0 = a_N = 0, the end blocks b_1 = 1.5Δ_0 a_1 and b_{N−1} = −1.5Δ_{N−1} a_{N−1}, and
b_{k+1} = b_k + Δ_k(a_k + a_{k+1}) on the regular intervals. At the row points (both ends and the interior
points :data:`THETAS` of every regular interval, both sides of every path breakpoint in one; :data:`BLOCK_POINTS`
points of each end block) b(s), s̈(s) and c_k = ds̈/ds are linear in (b, a), and so are:

* torque τ = m·s̈ + c·b + g + f_c·sign(q′) within [τ_lower, τ_upper] (over τmax), joint velocity q′²b ≤ v²,
  joint acceleration |q′s̈ + q″b| ≤ α, and b ≥ 0;
* in an end block the jerk is C(6q′ ± 54xq″ + 27x²q‴) with C = b_1^{3/2}/(27Δ²): |q⃛_j| ≤ J_j is the exact bound
  b_1 ≤ min_x (27Δ²J_j/|6q′ ± 54xq″ + 27x²q‴|)^{2/3} over :data:`BLOCK_JERK_POINTS` points;
* on a regular interval q⃛_j = √b·L_j with L_j = q′_j c + 3q″_j s̈ + q‴_j b linear. |L_j| ≤ J_j/√b is not convex;
  the model holds |L_j|/J_j ≤ 3/(2√b̄) − b/(2b̄^{3/2}), the tangent of the convex 1/√b at the parameter b̄ (the
  previous iterate's b at the point), which lies below 1/√b: every solution keeps the true jerk row (an inner
  approximation), and the point it was linearised at is feasible for it (Lipp & Boyd, "Variations and extension
  of the convex–concave procedure", Optim. Eng. 17, 2016). It also bounds b ≤ 3b̄ where L_j = 0: a trust region.

The objective is the duration with b replaced on each half of a regular interval by its chord
(2h/(√b + √b′) per half, Verscheure et al. 2009), plus 3Δ/√b of the two end blocks: a convex approximation
of T, exact as Δ → 0. The jerk rows' parameters (α, β) = (3/(2√b̄), 1/(2b̄^{3/2})) are set with
:meth:`JerkModel.linearise`; ``α`` = :data:`FREE_ALPHA`, ``β`` = 0 leaves only the loose bound |L_j|/J_j ≤ α
(the first solve, whose law need only keep the other limits: the loop time-scales it within the jerk limits).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..dynamics import path_coefficients
from ..jerk_law import JerkLaw, knot_points, law_state
from ..problem import Problem
from .base import CvxpySolve, SolveOutcome

__all__ = ["JerkModel", "THETAS", "BLOCK_POINTS", "FREE_ALPHA", "B_FLOOR_REL"]

#: the row points of a regular interval, as fractions θ of Δ_k (both ends: the jerk differs on either side of a node)
THETAS = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
#: the torque / velocity / acceleration row points of an end block (θ > 0; at θ = 0 the robot is at rest)
BLOCK_POINTS = 8
#: the points of an end block where its exact jerk bound on b_1 is evaluated (θ = 0 included)
BLOCK_JERK_POINTS = 65
#: the jerk rows' α in the first solve (|L_j|/J_j ≤ this): loose, and small enough to keep the problem well
#: conditioned
FREE_ALPHA = 1e3
#: b̄ is floored at this times max b̄ before the tangent is taken
B_FLOOR_REL = 1e-10
#: CVXPY's notice that it canonicalises this model with its SciPy backend (the model's element-wise rows): not
#: a user's concern
CANON_NOTICE = "The problem includes expressions that don't support CPP backend"


@dataclass(frozen=True)
class _Points:
    """Row points on the regular intervals: interval k, offset x [path units], θ = x/Δ_k; shape (P,)."""

    k: np.ndarray
    x: np.ndarray
    theta: np.ndarray


def _regular_points(s: np.ndarray, breakpoints: np.ndarray) -> _Points:
    """THETAS on every regular interval, and both sides of the path breakpoints that fall in one."""
    h = np.diff(s)
    n = h.shape[0]
    k = np.repeat(np.arange(1, n - 1), len(THETAS))
    x = np.tile(np.asarray(THETAS), n - 2) * h[k]
    kb, xb = knot_points(s, breakpoints)
    regular = (kb >= 1) & (kb <= n - 2)
    k, x = np.concatenate([k, kb[regular]]), np.concatenate([x, xb[regular]])
    return _Points(k=k, x=x, theta=x / h[k])


def _maps(s: np.ndarray, pts: _Points) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
    """Sparse maps (P, N+1) at the points: b(s) = Bb·b + Ba·a, s̈(s) = A·a, c = C·a."""
    h = np.diff(s)[pts.k]
    npts, size = pts.k.shape[0], s.shape[0]
    rows = np.arange(npts)
    x = pts.x

    def two(left: np.ndarray, right: np.ndarray) -> sp.csr_matrix:
        data = np.concatenate([left, right])
        cols = np.concatenate([pts.k, pts.k + 1])
        return sp.csr_matrix((data, (np.concatenate([rows, rows]), cols)), shape=(npts, size))

    bb = sp.csr_matrix((np.ones(npts), (rows, pts.k)), shape=(npts, size))
    ba = two(2.0 * x - x * x / h, x * x / h)
    aa = two(1.0 - pts.theta, pts.theta)
    cc = two(-1.0 / h, 1.0 / h)
    return bb, ba, aa, cc


def _per_joint(weights: np.ndarray, m: sp.csr_matrix) -> sp.csr_matrix:
    """Rows p·n + j = weights[p, j]·m[p]: shape (P·n, N+1)."""
    npts, n = weights.shape
    rep = sp.csr_matrix(
        (np.ones(npts * n), (np.arange(npts * n), np.repeat(np.arange(npts), n))), shape=(npts * n, npts)
    )
    return sp.diags(weights.reshape(-1)) @ rep @ m


class JerkModel:
    """The parametrised subproblem for one Problem and one set of jerk limits, compiled once.

    Parameters
    ----------
    problem : Problem
        Its grid s (N ≥ 4), robot and path (q′, q″, q‴); the interior points' dynamics coefficients are
        evaluated here (:func:`cvxtopp.dynamics.path_coefficients`), since the Problem's rows belong to the
        constant-s̈ law.
    jerk_limits : ndarray, shape (n,)
        J_j > 0 [rad/s³].
    solver : str
        A CVXPY conic solver name.
    solver_options : dict
        What goes to the solver.
    """

    def __init__(
        self, problem: Problem, jerk_limits: np.ndarray, solver: str, solver_options: dict[str, object]
    ) -> None:
        import cvxpy as cp

        robot, path = problem.robot, problem.path
        s = problem.s
        h = np.diff(s)
        n_int, n = h.shape[0], robot.dof
        size = n_int + 1
        self.problem, self.jerk_limits = problem, np.asarray(jerk_limits, dtype=float)
        self.points = pts = _regular_points(s, path.breakpoints)
        bb, ba, aa, cc = _maps(s, pts)
        self._bb, self._ba = bb, ba
        coef = path_coefficients(robot, path, s[pts.k] + pts.x)
        dddq = path.dddq(coef.s)
        jl = self.jerk_limits[None, :]

        b = cp.Variable(size, name="b")
        a = cp.Variable(size, name="sdd")
        self.b, self.a = b, a
        bp = bb @ b + ba @ a
        cons = [b[0] == 0, b[-1] == 0, a[0] == 0, a[-1] == 0, bp >= 0]
        cons += [b[1] == 1.5 * h[0] * a[1], b[n_int - 1] == -1.5 * h[-1] * a[n_int - 1]]
        k = np.arange(1, n_int - 1)
        cons.append(b[k + 1] == b[k] + cp.multiply(h[k], a[k] + a[k + 1]))
        cons.append(b[1:-1] <= problem.b_upper[1:-1])
        # jerk rows, linearised: |L|/J ≤ α − β·b(s)
        lin = _per_joint(coef.dq / jl, cc) + _per_joint(3.0 * coef.ddq / jl, aa) + _per_joint(dddq / jl, ba)
        lb = _per_joint(dddq / jl, bb)
        # one (α, β) per point, repeated for its joints (CVXPY's parametrised data grows with the parameter count)
        npts = pts.k.shape[0]
        repeat = sp.csr_matrix((np.ones(npts * n), (np.arange(npts * n), np.repeat(np.arange(npts), n))))
        self.alpha = cp.Parameter(npts, name="alpha")
        self.beta = cp.Parameter(npts, nonneg=True, name="beta")
        jerk = lin @ a + lb @ b
        room = repeat @ (self.alpha - cp.multiply(self.beta, bp))
        cons += [jerk <= room, -jerk <= room]
        # torque, velocity and acceleration are continuous: a node's rows once (θ = 1 is the next interval's θ = 0)
        once = pts.theta < 1.0
        maps = (bb[once], ba[once], aa[once])
        cons += self._limit_rows(coef.dq[once], coef.ddq[once], coef.m[once], coef.c[once], coef.g[once], maps, b, a)
        cons += self._block_rows(b, a)
        # the approximate duration
        e = cp.Variable(size, name="e")
        em = cp.Variable(n_int, name="e_mid")
        bmid = b[:-1] + cp.multiply(h / 4.0, 3.0 * a[:-1] + a[1:])
        cons += [e[1:-1] <= cp.sqrt(b[1:-1]), em[k] <= cp.sqrt(bmid[k]), e >= 0, em >= 0]
        halves = cp.sum(cp.multiply(h[k], cp.inv_pos(e[k] + em[k]) + cp.inv_pos(em[k] + e[k + 1])))
        ends = 3.0 * h[0] * cp.inv_pos(e[1]) + 3.0 * h[-1] * cp.inv_pos(e[n_int - 1])
        self.cvx = cp.Problem(cp.Minimize(halves + ends), cons)
        self.linearise(None)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=CANON_NOTICE)
            self.solver = CvxpySolve(self.cvx, solver, solver_options)

    def _limit_rows(
        self,
        dq: np.ndarray,
        ddq: np.ndarray,
        m: np.ndarray,
        c: np.ndarray,
        g: np.ndarray,
        maps: tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix],
        b: Any,
        a: Any,
    ) -> list[Any]:
        """Torque, velocity and acceleration rows at the regular points."""
        robot = self.problem.robot
        bb, ba, aa = maps
        scale = robot.torque_scale[None, :]
        fc = robot.coulomb[None, :] * np.sign(dq)
        t_a = _per_joint(m / scale, aa) + _per_joint(c / scale, ba)
        t_b = _per_joint(c / scale, bb)
        lo = ((robot.torque_lower[None, :] - g - fc) / scale).reshape(-1)
        hi = ((robot.torque_upper[None, :] - g - fc) / scale).reshape(-1)
        tau = t_a @ a + t_b @ b
        rows = [tau >= lo, tau <= hi]
        vel = np.isfinite(robot.velocity_limits)
        if vel.any():
            w = (dq[:, vel] / robot.velocity_limits[None, vel]) ** 2
            rows.append(_per_joint(w, bb) @ b + _per_joint(w, ba) @ a <= 1.0)
        acc = np.isfinite(robot.acceleration_limits)
        if acc.any():
            lim = robot.acceleration_limits[None, acc]
            e_a = _per_joint(dq[:, acc] / lim, aa) + _per_joint(ddq[:, acc] / lim, ba)
            e_b = _per_joint(ddq[:, acc] / lim, bb)
            rows += [e_a @ a + e_b @ b <= 1.0, e_a @ a + e_b @ b >= -1.0]
        return rows

    def _block_rows(self, b: Any, a: Any) -> list[Any]:
        """The end blocks: torque, velocity, acceleration at BLOCK_POINTS, and the exact jerk bound on b_1."""
        problem = self.problem
        robot, path, s = problem.robot, problem.path, problem.s
        h = np.diff(s)
        n_int = h.shape[0]
        scale, fc0 = robot.torque_scale, robot.coulomb
        rows = []
        theta = np.linspace(0.0, 1.0, BLOCK_POINTS + 1)[1:]
        jt = np.linspace(0.0, 1.0, BLOCK_JERK_POINTS)
        for node, hb, sign in ((1, h[0], 1.0), (n_int - 1, h[-1], -1.0)):
            origin = s[0] if sign > 0 else s[-1]
            coef = path_coefficients(robot, path, origin + sign * hb * theta)
            ra, rb = np.cbrt(theta)[:, None], (theta ** (4.0 / 3.0))[:, None]
            fc = fc0[None, :] * np.sign(coef.dq)  # ṡ > 0 in both blocks: sign(q̇) = sign(q′)
            # a(x) = a_node·θ^{1/3} (a_node < 0 at the end), b(x) = b_node·θ^{4/3}
            tau = coef.m * ra * a[node] / scale + coef.c * rb * b[node] / scale  # (P, n) expressions
            rows += [
                tau >= (robot.torque_lower - coef.g - fc) / scale,
                tau <= (robot.torque_upper - coef.g - fc) / scale,
            ]
            vel = np.isfinite(robot.velocity_limits)
            if vel.any():
                rows.append((coef.dq[:, vel] ** 2 * rb / robot.velocity_limits[vel] ** 2) * b[node] <= 1.0)
            acc = np.isfinite(robot.acceleration_limits)
            if acc.any():
                e = (coef.dq[:, acc] * ra * a[node] + coef.ddq[:, acc] * rb * b[node]) / robot.acceleration_limits[acc]
                rows += [e <= 1.0, e >= -1.0]
            xs = hb * jt
            sj = origin + sign * xs
            poly = (
                6.0 * path.dq(sj) + sign * 54.0 * xs[:, None] * path.ddq(sj) + 27.0 * xs[:, None] ** 2 * path.dddq(sj)
            )
            worst = np.max(np.abs(poly) / self.jerk_limits[None, :])
            if worst > 0:
                rows.append(b[node] <= (27.0 * hb**2 / worst) ** (2.0 / 3.0))
        return rows

    def linearise(self, law: JerkLaw | None) -> None:
        """Set the jerk rows' tangents at ``law``'s b at the row points (None: the loose first-solve bound)."""
        size = self.points.k.shape[0]
        if law is None:
            self.alpha.value = np.full(size, FREE_ALPHA)
            self.beta.value = np.zeros(size)
            return
        pts = self.points
        sd = law_state(law, law.s[pts.k] + pts.x)[0]
        # the left end of interval k is a node the state evaluates on interval k's side already
        bbar = sd**2
        bbar = np.maximum(bbar, B_FLOOR_REL * max(float(bbar.max()), 1e-300))
        self.alpha.value = 1.5 / np.sqrt(bbar)
        self.beta.value = 0.5 / bbar**1.5

    def solve(self) -> SolveOutcome:
        """Solve with the current tangents."""
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=CANON_NOTICE)
            return self.solver.solve()

    def law(self) -> JerkLaw:
        """The law of the last solution, with b recomputed from s̈ (:meth:`JerkLaw.consistent`)."""
        return JerkLaw.consistent(self.problem.s, np.asarray(self.a.value, dtype=float))
