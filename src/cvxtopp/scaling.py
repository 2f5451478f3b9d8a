"""Path-coordinate normalisation: solve on s̃ = s/λ so that ṡ̃² is O(1), then map the answer back.

The duration of a time law does not depend on how the path coordinate is scaled: with s = λ s̃,

    q̃(s̃) = q(λ s̃),  q̃′ = λ q′,  q̃″ = λ² q″,  ṡ = λ ṡ̃,  b = λ² b̃,  a = λ ã,

the rows F·a + G·b̂ + H·√b̂ are unchanged (m̃ = λm, c̃ = λ²c, K_v q̃′√b̃ = K_v q′√b) and so is
T = Σ 2Δ_k/(√b_k + √b_{k+1}). The discrete problems on the grids s_k and s_k/λ are therefore the same
problem, but their numbers are not equally pleasant for an interior-point solver: a path given in
millimetres of arc (s ∈ [0, 1e3]) has b ≈ 1e5, a micro-motion (q = q0 + ε p(s)) has b ≈ 1/ε, and
Clarabel then ends "AlmostSolved" or "InsufficientProgress", or returns "Solved" far from the optimum
(docs/performance-notes.md has the measurement).

The reference b_ref is the median, over the constraint points, of the a = 0 maximum velocity curve of the
rows (min over rows of hi/G for G > 0 and lo/G for G < 0, of (hi/H)² for H > 0 and (lo/H)² for H < 0, the
bounds the viscous term K_v q′√b alone sets, and the joint velocity bounds; the global ṡ cap is left out).
λ = √b_ref makes b̃ ≈ 1 there; when no row bounds b (b_ref undefined) λ falls back to 1/max_k‖q′(s_k)‖∞,
which makes ṡ̃ a joint speed.

:func:`solve_normalised` is what :func:`cvxtopp.solve` calls. It solves the problem as given when b_ref is
already within :data:`RESCALE_BAND` (so the usual problems — the seed circle, the shipped arm — are solved
exactly as constructed), and otherwise solves the rescaled problem and returns a Result on the caller's
Problem (profile, sets and infeasibility locations in the caller's units).
"""

from __future__ import annotations

import dataclasses
import logging
import warnings
from collections.abc import Callable

import numpy as np

from .constraints import UserRows
from .errors import InfeasibleError
from .path import JointPath
from .problem import Problem
from .result import Profile, Result, Timings

log = logging.getLogger(__name__)

__all__ = [
    "StalledProfileWarning",
    "flag_stalls",
    "RESCALE_BAND",
    "path_speed_scale",
    "reference_b",
    "normalising_factor",
    "rescaled_problem",
    "solve_normalised",
]

#: solve the problem as given when b_ref lies in this band [(path units/s)²]; rescale otherwise.
RESCALE_BAND = (1e-2, 1e2)


def path_speed_scale(problem: Problem) -> float:
    """max over grid points k and joints j of |q′_j(s_k)| [rad per path unit] (> 0 for a valid Problem)."""
    return float(np.abs(problem.nodes.dq).max())


def reference_b(problem: Problem) -> float:
    """Median over the constraint points of the a = 0 maximum velocity curve [(path units/s)²]; nan if unbounded.

    Rows lo ≤ G·b + H·√b ≤ hi bound b by hi/G (G > 0) and lo/G (G < 0), and their viscous terms alone by
    (hi/H)² (H > 0) and (lo/H)² (H < 0), which is what bounds b where the viscous friction is large; the joint
    velocity limits bound it by (v_j/|q′_j|)². Points where standing still is inadmissible give no bound and are
    skipped.
    """
    rows = problem.rows
    G, H = rows.G, rows.H
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(G > 0, rows.hi / np.where(G > 0, G, 1.0), np.inf)
        bound = np.minimum(bound, np.where(G < 0, rows.lo / np.where(G < 0, G, 1.0), np.inf))
        root = np.where(H > 0, rows.hi / np.where(H > 0, H, 1.0), np.inf)
        root = np.minimum(root, np.where(H < 0, rows.lo / np.where(H < 0, H, 1.0), np.inf))
        bound = np.minimum(bound, np.where(root > 0, root**2, root))  # a negative root: standing still fails
    mvc = bound.min(axis=1, initial=np.inf)
    vel = problem.robot.velocity_limits
    if np.isfinite(vel).any():
        dq = np.abs(problem.points.dq)
        with np.errstate(divide="ignore"):
            vb = np.where((dq > 0) & np.isfinite(vel), (vel / np.where(dq > 0, dq, 1.0)) ** 2, np.inf)
        mvc = np.minimum(mvc, vb.min(axis=1))
    ok = np.isfinite(mvc) & (mvc > 0)
    return float(np.median(mvc[ok])) if ok.any() else float("nan")


def normalising_factor(problem: Problem) -> float:
    """λ with s = λ s̃: √b_ref, or 1/max‖q′‖∞ when no row bounds b; 1.0 when b_ref is inside the band."""
    b_ref = reference_b(problem)
    if np.isfinite(b_ref):
        return 1.0 if RESCALE_BAND[0] <= b_ref <= RESCALE_BAND[1] else float(np.sqrt(b_ref))
    scale = path_speed_scale(problem)
    return 1.0 if 0.1 <= scale <= 10.0 else 1.0 / scale


def rescaled_problem(problem: Problem, lam: float) -> Problem:
    """The same problem on the path coordinate s̃ = s/``lam`` (grid s_k/λ, boundary ṡ/λ, cap ṡ/λ).

    Parameters
    ----------
    problem : Problem
    lam : float
        λ > 0 [path units per rescaled unit].

    Returns
    -------
    Problem
        A new Problem whose coefficients are those of ``problem`` scaled as in the module docstring; its
        :class:`~cvxtopp.constraints.UserRows` carry λ in ``path_scale`` (their functions still see the caller's
        s, q′, q″), a frame speed limit is the same limit in any path coordinate.
    """
    path = problem.path
    lam = float(lam)

    def evaluate(x: np.ndarray, order: int) -> np.ndarray:
        return lam**order * np.asarray(path.evaluate(lam * np.asarray(x, dtype=float), order), dtype=float)

    scaled_path = JointPath(
        evaluate, path.s_start / lam, path.s_end / lam, path.dof, path.name, breakpoints=path.breakpoints / lam
    )
    return Problem(
        problem.robot,
        scaled_path,
        problem.s / lam,
        scheme=problem.scheme,
        sd_start=problem.sd_start / lam,
        sd_end=problem.sd_end / lam,
        sd_max=problem.sd_cap / lam,
        coulomb_convention=problem.coulomb_convention,
        interior=problem.interior,
        constraints=tuple(
            dataclasses.replace(c, path_scale=c.path_scale * lam) if isinstance(c, UserRows) else c
            for c in problem.constraints
        ),
    )


def _scale_sets(sets: np.ndarray, factor: float) -> np.ndarray:
    sets = np.asarray(sets, dtype=float)
    return sets * factor if sets.size else sets


def solve_normalised(problem: Problem, run: Callable[[Problem], Result], rescale: bool = True) -> Result:
    """Run ``run`` on ``problem``, on a normalised path coordinate when that is better conditioned.

    Parameters
    ----------
    problem : Problem
        The caller's problem; the returned Result refers to it.
    run : callable
        ``run(problem) -> Result`` (a registered method with its options).
    rescale : bool
        False: solve ``problem`` as given (an objective written in the caller's s, :mod:`cvxtopp.objectives`).

    Returns
    -------
    Result
        On ``problem``'s grid; when rescaled, ``settings["path_rescale"]`` holds λ and a note says so.

    Raises
    ------
    InfeasibleError
        With the grid index and joint of the rescaled solve and s in the caller's units.
    """
    lam = normalising_factor(problem) if rescale else 1.0
    if lam == 1.0:
        return flag_stalls(run(problem))
    scaled = rescaled_problem(problem, lam)
    log.info("solving on s/λ with λ=%.6g", lam)
    try:
        inner = run(scaled)
    except InfeasibleError as exc:
        diagnosis = getattr(exc, "diagnosis", None)
        if diagnosis is not None:
            raise diagnosis.rescaled(lam, problem).error() from exc
        index = exc.index
        s = float(problem.s[index]) if 0 <= index <= problem.N else float("nan")
        raise InfeasibleError(f"{exc} [solved on s/{lam:.6g}]", index=index, s=s, joint=exc.joint) from exc
    profile = Profile.from_b(problem.s, inner.profile.b * lam**2)
    t = inner.timings
    result = dataclasses.replace(
        inner,
        problem=problem,
        profile=profile,
        controllable=_scale_sets(inner.controllable, lam**2),
        reachable=_scale_sets(inner.reachable, lam**2),
        timings=Timings(
            coefficients_s=problem.coefficient_time_s + scaled.coefficient_time_s,
            build_s=t.build_s,
            solve_s=t.solve_s,
            smoothing_s=t.smoothing_s,
        ),
        settings={**dict(inner.settings), "path_rescale": lam},
        notes=(*inner.notes, f"solved on s/λ with λ={lam:.6g} for conditioning (b ≈ 1 there)"),
    )
    return flag_stalls(result)


class StalledProfileWarning(UserWarning):
    """A profile stops (ṡ ≈ 0) at an interior grid point although its controllable set allows moving on."""


#: b_k ≤ STALL_REL·max(b) counts as a stop (greedy stops land at ~1e-12 relative); the controllable
#: set allows moving on when its top is ≥ 1e6× that (1e-3·max b).
STALL_REL = 1e-9


def stalled_points(b: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Interior grid points where ``b`` stops (≤ STALL_REL·max b) although K_k allows moving on (≥ 1e-3·max b)."""
    if K.shape != (b.shape[0], 2) or b.shape[0] < 3:
        return np.empty(0, dtype=int)
    tiny = STALL_REL * max(float(b.max()), 1e-300)
    interior = np.arange(1, b.shape[0] - 1)
    return interior[(b[1:-1] <= tiny) & (K[1:-1, 1] > 1e6 * tiny)]


def flag_stalls(result: Result) -> Result:
    """Warn and add a note when ``result`` stops at an interior grid point it did not have to stop at.

    TOPP-RA's greedy forward pass (Pham & Pham 2018) takes the top of each controllable set K_k. On a
    grid the top of K_k can be reachable only with a control that lands on x_{k+1} = 0; the pass then stops
    the robot mid-path, which can make the duration much longer than the SOCP's on the same grid, even absurd
    (examples in docs/performance-notes.md). Such a profile satisfies every limit, so it is returned — but never
    silently: a :class:`StalledProfileWarning` and a note name the grid points, and ``Result.stalls`` holds them.
    Results without controllable sets (the SOCP) are returned unchanged: a stop there is part of the optimum.
    """
    stalled = stalled_points(result.profile.b, np.asarray(result.controllable))
    if not stalled.size:
        return result
    s = result.problem.s
    where = ", ".join(f"s={s[k]:.6g}" for k in stalled[:5]) + (" …" if stalled.size > 5 else "")
    note = (
        f"{result.method}: the profile stops (ṡ ≈ 0) at {stalled.size} interior grid point(s) ({where}) although"
        f" the controllable sets allow moving on: the greedy pass's trap on this grid, which inflates the duration"
        f" ({result.duration:.6g} s; try socp or a finer grid)"
    )
    log.warning(note)
    warnings.warn(note, StalledProfileWarning, stacklevel=3)
    return dataclasses.replace(result, notes=(*result.notes, note), stalls=tuple(float(s[k]) for k in stalled))
