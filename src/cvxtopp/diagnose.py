"""Infeasibility diagnosis: where along the path does the feasible set become empty, and which joint binds?

A formulation that finds its problem infeasible calls :func:`infeasible_error` before raising, so the
:class:`~cvxtopp.errors.InfeasibleError` carries the first grid index, its s, and the binding joint.

The diagnosis works on the Problem's normalised rows with exact LPs (scipy's HiGHS simplex), independently
of the formulation that failed. In the stage notation of TOPP-RA (Pham & Pham, IEEE T-RO 2018), with state
x = b = ṡ² and control u = a = s̈, stage k admits (u, x) when

    lo_k ≤ Au_k·u + Ax_k·x ≤ hi_k,   0 ≤ x ≤ b_upper_k,   0 ≤ x + 2Δ_k u ≤ b_upper_{k+1}

(Au = F + 2Δ w1 G, Ax = G fold the collocation/midpoint scheme in). Two checks, in order:

1. **reachability** from ṡ_start: L_0 = {b_0}, L_{k+1} = {x + 2Δ_k u : x ∈ L_k, (u, x) admissible at k}
   (two LPs per stage). The first k where L_k admits no step is reported. If even standing still
   (u = x = 0) fails there and an LP finds no admissible (u, x) with any x ∈ [0, b_upper_k], the kind is
   ``"stage"`` — the classic case is torque limits too small to hold the robot against gravity —
   otherwise ``"reachability"`` (e.g. ṡ_start too fast to brake before a slower stretch).
2. **the end**: when b_N ∉ L_N, the controllable sets K_k (backward from b_N) locate the first k with
   L_k ∩ K_k = ∅ (``kind="end"``).

At the reported stage a minimax LP — minimise t with every row widened by t (and the next-state bound by
t·b_upper) — gives the smallest normalised violation t* needed there, and the constraint with the largest
dual multiplier names the binding joint and limit kind ("torque", "acceleration" or "velocity").

Viscous friction (the H·√b̂ terms) is exact in the standing-still check (√0 = 0) but is left out of the
stage LPs, which then describe the problem without viscous friction; the diagnosis says so in its note.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .errors import CvxtoppError, InfeasibleError, SolverError

if TYPE_CHECKING:
    from .problem import Problem


def _linprog(*args, **kwargs):  # returns scipy.optimize.OptimizeResult
    """scipy's ``linprog`` (HiGHS), imported at its first use: a solve that needs no diagnosis never loads
    ``scipy.optimize``, which is most of a cold process's start-up."""
    from scipy.optimize import linprog

    return linprog(*args, **kwargs)


log = logging.getLogger(__name__)

__all__ = ["Diagnosis", "diagnose", "infeasible_error", "FEASIBILITY_TOL"]

#: a normalised row violation at or below this counts as satisfied.
FEASIBILITY_TOL = 1e-9

KINDS = ("feasible", "stage", "reachability", "end")


@dataclass(frozen=True)
class Diagnosis:
    """Where and why a Problem has no admissible time law.

    Attributes
    ----------
    kind : {"feasible", "stage", "reachability", "end"}
        ``feasible``: the checks found an admissible time law; ``stage``: no admissible (s̈, ṡ²) at a
        grid point at all; ``reachability``: the states reachable from ṡ_start cannot continue there;
        ``end``: ṡ_end cannot be reached, and from this point on no reachable state can still reach it.
    index : int
        First grid index where the feasible set is empty (-1 when feasible).
    s : float
        s at that grid index [path units] (nan when feasible).
    joint : int
        Binding joint, 0-based (-1 when unknown or feasible).
    limit : str
        Kind of the binding limit: ``"torque"``, ``"acceleration"``, ``"velocity"`` ("" when feasible).
    excess : float
        Smallest normalised violation t* of the limits needed at that stage (0 when feasible).
    hold_excess : float
        For torque: (|τ needed at rest| − limit)/τmax of the binding joint, > 0 when the joint cannot hold
        the robot still there or start to move (gravity plus the Coulomb friction of the start of motion).
    gravity_excess : float
        The part of that due to gravity alone: (|g| − limit)/τmax, > 0 when gravity alone exceeds the limit.
    gravity, friction, torque_limit : float
        For torque with hold_excess > 0: the binding joint's gravity torque g, its Coulomb friction f_c at the
        start of motion (signed, as it adds to g) and the limit g + f_c exceeds [N·m] (nan otherwise).
    sd_start, sd_end : float
        The problem's boundary ṡ [path units/s], quoted in messages.
    note : str
        Caveats (viscous friction left out of the stage LPs).
    method, solver, status : str
        Who asked: the formulation, its solver and the solver's own status ("" when called directly).
    stage : int
        The stage at which the asking formulation saw the failure (-1: whole problem or unknown).
    """

    kind: str
    index: int = -1
    s: float = float("nan")
    joint: int = -1
    limit: str = ""
    excess: float = 0.0
    hold_excess: float = 0.0
    gravity_excess: float = 0.0
    gravity: float = float("nan")
    friction: float = float("nan")
    torque_limit: float = float("nan")
    sd_start: float = 0.0
    sd_end: float = 0.0
    note: str = ""
    method: str = ""
    solver: str = ""
    status: str = ""
    stage: int = -1

    @property
    def feasible(self) -> bool:
        """True when no empty set was found."""
        return self.kind == "feasible"

    def rescaled(self, lam: float, problem: Problem) -> Diagnosis:
        """The same diagnosis in the units of ``problem``, whose path coordinate is λ times this one's."""
        s = float(problem.s[self.index]) if 0 <= self.index <= problem.N else float("nan")
        return dataclasses.replace(self, s=s, sd_start=self.sd_start * lam, sd_end=self.sd_end * lam)

    @property
    def message(self) -> str:
        """A one-line explanation (without the location, which InfeasibleError appends)."""
        who = f"{self.method}/{self.solver} ({self.status}): " if self.method else ""
        joint = f"joint {self.joint + 1}" if self.joint >= 0 else "some joint"
        if self.limit in ("ee-speed", "user"):  # a row of Problem.constraints, not of a joint
            joint = "Problem.constraints"
        limit = f"{self.limit} limit" if self.limit else "limits"
        if self.kind == "feasible":
            return f"{who}the solver reports infeasibility, but the diagnosis found an admissible time law"
        hold = self.limit == "torque" and self.hold_excess > 0
        if self.kind == "stage" and hold:
            text = f"{self._hold_text(joint)}, and no admissible (s̈, ṡ²) exists there"
        elif self.kind == "stage":
            text = f"no admissible (s̈, ṡ²) at this point: the {limit} of {joint} must be exceeded by {self.excess:.3g}"
        elif self.kind == "reachability" and hold:
            text = (
                f"{self._hold_text(joint)}, and no admissible step exists from the states reachable"
                f" from ṡ_start={self.sd_start:g} (the limit would be exceeded by {self.excess:.3g})"
            )
        elif self.kind == "reachability":
            text = (
                f"no admissible step from the states reachable from ṡ_start={self.sd_start:g}: the {limit} of {joint}"
                f" would be exceeded by {self.excess:.3g}"
            )
        else:
            text = (
                f"ṡ_end={self.sd_end:g} cannot be reached: from here no reachable state can still reach it"
                f" (binding: {limit} of {joint}, excess {self.excess:.3g})"
            )
        return who + text + (f"; {self.note}" if self.note else "")

    def _hold_text(self, joint: str) -> str:
        """Why the binding joint cannot stay at rest or start to move: gravity alone, or friction with gravity."""
        if self.gravity_excess > 0 or not abs(self.friction) > 0:  # gravity alone (or no friction data)
            excess = self.gravity_excess if self.gravity_excess > 0 else self.hold_excess
            return (
                f"torque limit of {joint} too small to hold the robot against gravity "
                f"(exceeded by {excess:.3g}·τmax at rest)"
            )
        return (
            f"Coulomb friction f_c={abs(self.friction):.3g} N·m of {joint} (with gravity {self.gravity:.3g} N·m: τ ="
            f" {self.gravity + self.friction:.3g} N·m at the start of motion) exceeds the torque limit"
            f" {abs(self.torque_limit):.3g} N·m by {self.hold_excess:.3g}·τmax: the joint cannot move (lower the"
            " Coulomb friction (--coulomb) or raise the torque limit (--torque-scale))"
        )

    def error(self) -> CvxtoppError:
        """The exception to raise: InfeasibleError (or SolverError when the diagnosis found it feasible)."""
        if self.kind == "feasible":
            detail = "infeasible per the solver, but exact LPs on the same rows found an admissible time law"
            status = self.status or "infeasible"
            return SolverError(self.method or "?", self.solver or "?", status, stage=self.stage, detail=detail)
        exc = InfeasibleError(self.message, index=self.index, s=self.s, joint=self.joint)
        exc.diagnosis = self  # type: ignore[attr-defined]  # lets callers re-express it in other units
        return exc


# ---------------------------------------------------------------------------------------------- LP helpers
class _Stages:
    """Stage data of a Problem (rows without √ terms) and the small LPs on it."""

    def __init__(self, problem: Problem) -> None:
        rows = problem.rows
        _, w1 = problem.weights
        self.problem = problem
        self.two_delta = 2.0 * problem.delta
        self.Au = rows.F + (self.two_delta * w1)[:, None] * rows.G
        self.Ax = rows.G
        self.lo, self.hi = rows.lo, rows.hi
        self.x_up = problem.b_upper
        self.kind = rows.kind
        self.joint = rows.joint

    def _constraints(self, k: int, slack: bool) -> tuple[np.ndarray, np.ndarray]:
        """A_ub, b_ub over z = (u, x[, t]) for the rows and the next-state bounds at stage k."""
        au, ax = self.Au[k], self.Ax[k]
        r = au.shape[0]
        dd = self.two_delta[k]
        x_next = float(self.x_up[k + 1])
        blocks = [
            np.column_stack([au, ax]),  # row ≤ hi (+ t)
            -np.column_stack([au, ax]),  # −row ≤ −lo (+ t)
            np.array([[dd, 1.0]]),  # x + 2Δu ≤ x_up (1 + t)
            np.array([[-dd, -1.0]]),  # x + 2Δu ≥ 0
        ]
        A = np.vstack(blocks)
        b = np.concatenate([self.hi[k], -self.lo[k], [x_next], [0.0]])
        if slack:
            t_col = np.concatenate([-np.ones(2 * r), [-x_next], [0.0]])
            A = np.column_stack([A, t_col])
        return A, b

    def extreme(self, k: int, xlo: float, xhi: float, sign: float, target: str) -> float | None:
        """min (sign=+1) or max (sign=−1) of x (target "x") or x + 2Δu ("next") at stage k, x ∈ [xlo, xhi]."""
        A, b = self._constraints(k, slack=False)
        c = np.array([0.0, 1.0]) if target == "x" else np.array([self.two_delta[k], 1.0])
        res = _linprog(sign * c, A_ub=A, b_ub=b, bounds=[(None, None), (xlo, xhi)], method="highs")
        if res.status != 0:
            return None
        return float(c @ res.x)

    def minimax(
        self, k: int, xlo: float, xhi: float, target: tuple[float, float] | None = None
    ) -> tuple[float, int, str]:
        """Smallest widening t* that makes stage k admissible with x ∈ [xlo, xhi]; binding (joint, limit).

        With ``target`` the next state must also land in [target₀, target₁] widened by t·max(1, target₁),
        and only the limit rows can be reported as binding.
        """
        A, b = self._constraints(k, slack=True)
        r = self.Au.shape[1]
        if target is not None:
            dd = self.two_delta[k]
            sc = max(1.0, float(target[1]))
            A = np.vstack([A, [[dd, 1.0, -sc]], [[-dd, -1.0, -sc]]])
            b = np.concatenate([b, [target[1], -target[0]]])
        res = _linprog(
            np.array([0.0, 0.0, 1.0]),
            A_ub=A,
            b_ub=b,
            bounds=[(None, None), (xlo, xhi), (0.0, None)],
            method="highs",
        )
        if res.status != 0:  # cannot happen for a finite box; report what we can
            return float("inf"), -1, ""
        assert res.x is not None  # status 0 comes with a solution
        # rows (2r) and the widened velocity bound; the bounds x ≥ 0 / x ∈ [xlo, xhi] are not limits
        duals = np.abs(np.asarray(res.ineqlin.marginals, dtype=float))[: 2 * r + (target is None)]
        i = int(np.argmax(duals))
        if duals[i] == 0.0:
            return float(res.x[2]), -1, ""
        if i < 2 * r:
            row = i % r
            if self.kind[row] == "interior":
                return (float(res.x[2]), *_interior_channel(self.problem, k, row - self.kind.index("interior")))
            return float(res.x[2]), int(self.joint[row]), self.kind[row]
        if i == 2 * r:  # the velocity bound at k+1
            return float(res.x[2]), _velocity_joint(self.problem, k + 1), "velocity"
        return float(res.x[2]), -1, ""


def _interior_channel(problem: Problem, k: int, column: int) -> tuple[int, str]:
    """(joint, limit kind) of the interior point in column ``column`` of stage k (:func:`cvxtopp.rows.interior_rows`
    ranks the points of a stage by channel, then θ); joint −1 for the channels of ``Problem.constraints``."""
    pts = problem.interior
    mine = np.flatnonzero(pts.stage == k)
    mine = mine[np.lexsort((pts.theta[mine], pts.channel[mine]))]
    if not 0 <= column < mine.size:
        return -1, ""
    channels = problem.channels
    c = int(pts.channel[mine[column]])
    kind, index = channels[c]
    joint_channel = c < len(channels) - len(problem.extra_columns)  # the constraints' channels come last
    return (index if joint_channel else -1), kind


def _velocity_joint(problem: Problem, index: int) -> int:
    """The joint whose velocity limit sets b_upper at grid index ``index`` (-1 when only the ṡ cap does)."""
    vel = problem.robot.velocity_limits
    dq = np.abs(problem.nodes.dq[index])
    with np.errstate(divide="ignore"):
        bound = np.where((dq > 0) & np.isfinite(vel), (vel / np.where(dq > 0, dq, 1.0)) ** 2, np.inf)
    j = int(np.argmin(bound))
    return j if bound[j] <= problem.b_upper[index] * (1 + 1e-9) else -1


class Hold(NamedTuple):
    """Why a torque row fails at rest (see :func:`hold_at_rest`); the Diagnosis fields of the same names."""

    hold_excess: float = 0.0
    gravity_excess: float = 0.0
    gravity: float = float("nan")
    friction: float = float("nan")
    torque_limit: float = float("nan")


def hold_at_rest(problem: Problem, k: int, joint: int) -> Hold:
    """Why the torque row of ``joint`` at stage k fails at rest (u = x = 0).

    ``hold_excess`` is the normalised excess of the row at rest (0: it holds), which includes the Coulomb
    friction of the start of motion; ``gravity_excess`` the excess of gravity alone.
    """
    rows = problem.rows
    sel = [i for i, (kd, j) in enumerate(zip(rows.kind, rows.joint, strict=True)) if kd == "torque" and j == joint]
    if not sel:
        return Hold()
    i = sel[0]  # the row at the stage's own constraint point, problem.points[k]
    lo, hi, scale = float(rows.lo[k, i]), float(rows.hi[k, i]), float(rows.scale[i])
    excess = max(lo, -hi, 0.0)
    if excess <= 0.0:
        return Hold()
    robot = problem.robot
    g = float(problem.points.g[k, joint])
    lower, upper = float(robot.torque_lower[joint]), float(robot.torque_upper[joint])
    # hi = (upper − g − f_up)/scale, lo = (lower − g − f_lo)/scale: the friction shift of the side that fails
    limit = upper if -hi >= lo else lower
    friction = upper - g - hi * scale if -hi >= lo else lower - g - lo * scale
    if robot.coulomb[joint] == 0.0:
        friction = 0.0  # not the rounding of (limit − g − row bound)
    return Hold(excess, max(g - upper, lower - g, 0.0) / scale, g, friction, limit)


# ---------------------------------------------------------------------------------------------- diagnosis
def diagnose(problem: Problem, method: str = "", solver: str = "", status: str = "") -> Diagnosis:
    """Locate the first grid point where the problem's feasible set is empty.

    Parameters
    ----------
    problem : Problem
    method, solver, status : str
        Who asks (quoted in the message), e.g. ``"socp"``, ``"CLARABEL"``, ``"PrimalInfeasible"``.

    Returns
    -------
    Diagnosis
        ``kind="feasible"`` when all three checks pass (see the module docstring).
    """
    stages = _Stages(problem)
    rows = problem.rows
    note = "viscous friction left out of the stage LPs" if rows.has_sqrt else ""
    diagnosis = functools.partial(
        Diagnosis,
        sd_start=problem.sd_start,
        sd_end=problem.sd_end,
        note=note,
        method=method,
        solver=solver,
        status=status,
    )
    tol = FEASIBILITY_TOL

    def located(kind: str, k: int, xlo: float, xhi: float, target: tuple[float, float] | None = None) -> Diagnosis:
        t, joint, limit = stages.minimax(k, xlo, xhi, target)
        hold = hold_at_rest(problem, k, joint) if limit == "torque" else Hold()
        return diagnosis(kind, k, float(problem.s[k]), joint, limit, t, *hold)

    # 1–2. reachable sets from b_0; where they admit no step, is there any admissible pair at all?
    N = problem.N
    L = np.empty((N + 1, 2))
    L[0] = problem.b_start
    still = np.asarray(((rows.lo <= tol) & (rows.hi >= -tol)).all(axis=1))  # standing still admissible at stage k
    for k in range(N):
        lo_k = stages.extreme(k, L[k, 0], L[k, 1], 1.0, "next")
        hi_k = stages.extreme(k, L[k, 0], L[k, 1], -1.0, "next")
        if lo_k is None or hi_k is None:
            x_up = float(stages.x_up[k])
            if not still[k] and stages.extreme(k, 0.0, x_up, 1.0, "x") is None:
                return located("stage", k, 0.0, x_up)
            return located("reachability", k, float(L[k, 0]), float(L[k, 1]))
        L[k + 1] = (max(lo_k, 0.0), max(hi_k, lo_k))

    b_end = problem.b_end
    scale = max(1.0, float(L[N, 1]))
    if L[N, 0] - tol * scale <= b_end <= L[N, 1] + tol * scale:
        return diagnosis("feasible")

    # 3. the end is not reachable: where K becomes empty (backward), else the first k with L_k ∩ K_k = ∅
    K = np.empty((N + 1, 2))
    K[N] = b_end
    empty_from = -1
    for k in range(N - 1, -1, -1):
        # x ∈ [0, x_up_k] with a step into K_{k+1}
        A_lo = _extreme_into(stages, k, K[k + 1], 1.0)
        A_hi = _extreme_into(stages, k, K[k + 1], -1.0)
        if A_lo is None or A_hi is None:
            empty_from = k
            break
        K[k] = (A_lo, A_hi)
    if empty_from >= 0:
        k = empty_from
        return located("end", k, 0.0, float(stages.x_up[k]), (float(K[k + 1, 0]), float(K[k + 1, 1])))
    first = N
    for k in range(N + 1):
        overlap = min(L[k, 1], K[k, 1]) - max(L[k, 0], K[k, 0])
        if overlap < -tol * max(1.0, float(L[k, 1])):
            first = k
            break
    k = max(first - 1, 0)  # the step into s_first is the one that cannot be made
    return located("end", k, float(L[k, 0]), float(L[k, 1]), (float(K[k + 1, 0]), float(K[k + 1, 1])))


def _extreme_into(stages: _Stages, k: int, target: np.ndarray, sign: float) -> float | None:
    """min/max x at stage k over admissible (u, x) with x + 2Δu ∈ ``target``."""
    A, b = stages._constraints(k, slack=False)
    dd = stages.two_delta[k]
    A = np.vstack([A, [[dd, 1.0]], [[-dd, -1.0]]])
    b = np.concatenate([b, [target[1]], [-target[0]]])
    res = _linprog(
        np.array([0.0, sign]), A_ub=A, b_ub=b, bounds=[(None, None), (0.0, float(stages.x_up[k]))], method="highs"
    )
    if res.status != 0:
        return None
    assert res.x is not None  # status 0 comes with a solution
    return float(res.x[1])


def infeasible_error(problem: Problem, method: str, solver: str, status: str, stage: int = -1) -> CvxtoppError:
    """The error a formulation raises when its solver reports infeasibility.

    Runs :func:`diagnose`. Returns an :class:`InfeasibleError` carrying the first empty grid index, its s
    and the binding joint; or, when the diagnosis finds an admissible time law on the same rows (a
    numerical failure of the solver), a :class:`SolverError` carrying the solver's status. With viscous
    friction a "feasible" diagnosis is not conclusive, so an InfeasibleError without location is returned.
    """
    context = f"{method}/{solver} ({status})"
    try:
        diagnosis = dataclasses.replace(diagnose(problem, method, solver, status), stage=int(stage))
    except Exception as exc:  # the diagnosis must never hide the original failure
        log.warning("infeasibility diagnosis failed: %s", exc)
        return InfeasibleError(f"{context}: no admissible time law on this grid (diagnosis failed: {exc})")
    log.info("diagnosis: %s", diagnosis)
    if diagnosis.feasible and problem.rows.has_sqrt:
        return InfeasibleError(
            f"{context}: no admissible time law on this grid (the diagnosis, which leaves viscous friction out,"
            " found none without it: viscous friction makes it infeasible)"
        )
    return diagnosis.error()
