"""The smoothers' local re-solves (repair c and step 6 of :mod:`.bezier`): a window re-solved by the
smooth-SOCP between fixed ends, and the kinks of s̈ left after the switches.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Sequence

import numpy as np

from ..errors import InfeasibleError, SolverError
from ..formulations.ccp import Iterate, convex_concave
from ..problem import InteriorPoints, Problem
from ..result import profile_duration
from .switches import Switch
from .windows import BezierOptions, Window, node_jumps, window_jump, window_loss, window_violation

log = logging.getLogger(__name__)

__all__ = [
    "local_jumps",
    "local_trial",
    "local_resolve",
    "smooth_kinks",
    "LOCAL_JUMP_FACTORS",
    "LOCAL_GROWTH",
    "KINK_LEAD",
    "KINK_PASSES",
    "LOCAL_CCP_ITERATIONS",
]


def smooth_kinks(
    problem: Problem, gain: np.ndarray, b: np.ndarray, windows: Sequence[Window], opts: BezierOptions, name: str
) -> tuple[np.ndarray, list[Window], list[str]]:
    """Step 6: re-solve what is left above ``jump_accept`` after the switches; returns (b, windows, notes).

    A kink of s̈ (the binding joint changes, s̈ continuous but ds̈/ds not) is no switch (see
    :mod:`.switches`), but on a coarse grid its torque jump gain·Lip(s̈)·Δ can exceed the bar. It sits on a
    maximum- or minimum-acceleration arc, which a curve from below cannot rejoin, so no Bezier window applies;
    the only admissible change runs from just before the kink to where the profile next leaves that arc — the
    next smoothed window after it, else the path end. That span (taking in every window it overlaps) is
    re-solved by the smooth-SOCP (:func:`local_resolve`) with the bounds of :func:`local_jumps` below the
    node's jump, starting ``KINK_LEAD`` × N nodes before it (then ×4); the first admissible trial (limits, time
    budget, and a smaller largest jump on the span) is kept. Nodes are taken largest jump first; one that no
    trial helps is noted and passed over. At most ``KINK_PASSES`` nodes are tried.
    """
    s = problem.s
    N = s.shape[0] - 1
    budget = opts.window_penalty_max * profile_duration(s, b)
    done: list[Window] = []
    notes: list[str] = []
    skipped: set[int] = set()
    for _ in range(KINK_PASSES):
        jumps = node_jumps(gain, s, b)
        jumps[list(skipped)] = 0.0
        k = int(np.argmax(jumps))
        if jumps[k] <= opts.jump_accept:
            break
        after = [w.nodes[1] for w in (*windows, *done) if w.nodes[0] > k]
        ends = ([min(after)] if after else []) + [N]
        lead = max(opts.min_points, int(round(KINK_LEAD * N)))
        found = None
        for i2 in dict.fromkeys(ends):
            for back in (lead, 4 * lead):
                i0 = max(k - back, 0)
                for w in (*windows, *done):  # never cut through a window: take it in whole
                    if w.nodes[0] < i2 and w.nodes[1] > i0:
                        i0, i2 = min(i0, w.nodes[0]), max(i2, w.nodes[1])
                worst = float(jumps[max(i0, 1) : i2 + 1].max(initial=0.0))
                attempt = local_trial(problem, gain, b, i0, i2, opts, budget, below=worst)
                found = None if attempt is None else (i0, i2, *attempt)
                if found is not None:
                    break
            if found is not None:
                break
        what = _why([*windows, *done], k)
        if found is None:
            notes.append(
                f"{name}: torque jump {jumps[k]:.3g} left at s={s[k]:.4g} ({what}): no local re-solve met the limits"
                " and the time budget; left as it was"
            )
            log.info(notes[-1])
            skipped.add(k)
            continue
        i0, i2, delta, trial, viol = found
        a = np.diff(b) / (2.0 * np.diff(s))
        da = float(abs(a[k] - a[k - 1]))
        sw = Switch(k, k, float(s[k]), float(a[k - 1]), float(a[k]), da, da / max(float(np.ptp(a)), 1e-300), "kink")
        jump = window_jump(gain, s, trial, i0, i2)
        done.append(Window(sw, (i0, i2), None, None, None, "", viol, jump, trial[i0 : i2 + 1].copy()))
        notes.append(
            f"{name}: torque jump {jumps[k]:.3g} left at s={s[k]:.4g} ({what}): nodes {i0}-{i2} re-solved locally"
            f" by smooth-SOCP with δ={delta:g}, largest jump there now {jump:.3g}"
        )
        log.info(notes[-1])
        b = trial
    kept = []
    for w in windows:
        if any(d.nodes[0] <= w.nodes[0] and w.nodes[1] <= d.nodes[1] for d in done):
            notes.append(f"{name}: the window of the switch at s={w.switch.s:.4g} was taken into a later re-solve")
        else:
            kept.append(w)
    return b, sorted([*kept, *done], key=lambda w: w.nodes[0]), notes


def _why(windows: Sequence[Window], k: int) -> str:
    """What a jump left at node k after the switches is, for the notes."""
    if any(w.nodes[0] <= k <= w.nodes[1] and (w.curve is not None or w.resolved is not None) for w in windows):
        return "inside an earlier window, left by its curve or re-solve"
    return "no switch: a kink of s̈"


def local_jumps(opts: BezierOptions) -> tuple[float, ...]:
    """Torque-jump bounds δ tried, in order, by the local re-solves (repair c, step 6) [τmax]."""
    return tuple(f * opts.jump_accept for f in LOCAL_JUMP_FACTORS)


def local_trial(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    i0: int,
    i2: int,
    opts: BezierOptions,
    budget: float,
    below: float = math.inf,
) -> tuple[float, np.ndarray, float] | None:
    """The first admissible local re-solve of nodes i0…i2 over :func:`local_jumps`: (δ, b, violation) or None.

    Admissible: no worse than the input on the window's limits (or ``violation_tol``), at most ``budget`` [s]
    slower there, and — with ``below`` (step 6: the largest jump on the span) — δ and the largest jump on the
    span both under ``below``. Used by repair c and step 6.
    """
    allowed = max(opts.violation_tol, window_violation(problem, b, i0, i2))
    for delta in (d for d in local_jumps(opts) if d < below):
        trial = local_resolve(problem, b, i0, i2, delta, allowed)
        if trial is None or window_loss(problem.s, b, trial, i0, i2) > budget:
            continue
        if window_jump(gain, problem.s, trial, i0, i2) >= below:
            continue
        return delta, trial, window_violation(problem, trial, i0, i2)
    return None


#: Torque-jump bounds δ tried, in order, by the local re-solves, as multiples of ``jump_accept``.
LOCAL_JUMP_FACTORS = (0.9, 2.0, 5.0)
#: Growth factors of the window (about its centre) tried by the local re-solve repair.
LOCAL_GROWTH = (1.0, 2.0, 4.0)
#: A kink's re-solved span starts this fraction of N nodes before it (then 4x as many), step 6.
KINK_LEAD = 0.01
#: At most this many kinks are re-solved per profile, step 6.
KINK_PASSES = 4
#: Convex–concave iterations of a local re-solve with viscous friction.
LOCAL_CCP_ITERATIONS = 8


def _window_interior(points: InteriorPoints, lo: int, hi: int) -> InteriorPoints:
    """The interior points of intervals lo…hi−1, renumbered from 0 (the window's sub-problem keeps them)."""
    inside = (points.stage >= lo) & (points.stage < hi)
    return InteriorPoints(stage=points.stage[inside] - lo, theta=points.theta[inside], channel=points.channel[inside])


def local_resolve(problem: Problem, b: np.ndarray, i0: int, i2: int, delta: float, allowed: float) -> np.ndarray | None:
    """b with nodes i0+1…i2−1 re-solved by the smooth-SOCP on the window, or None if no admissible solution.

    Admissible: the worst normalised excess of the window's rows (:func:`window_violation`) is ≤ ``allowed``.

    The sub-problem spans nodes i0−1…i2+1 (clipped to the grid); b is fixed at i0−1, i0, i2, i2+1, so s̈ outside
    the window and on its first/last interval's neighbours is unchanged, and the jump rows of
    :class:`~cvxtopp.formulations.socp_model.CvxpySocp` (``max_jump=δ``) bound the torque jump at every node
    i0…i2, the two junctions included. It minimises the window's duration. With viscous friction the √b̂ rows
    are linearised from above at the current window (convex–concave iterations, as the SOCP does; each iterate
    is feasible for the exact rows), at most :data:`LOCAL_CCP_ITERATIONS` times, stopping when the window's
    time changes by less than 1e-9 relative; the fastest admissible iterate is returned.
    """
    from ..formulations.socp_model import CvxpySocp

    N = problem.N
    lo, hi = max(i0 - 1, 0), min(i2 + 1, N)
    if hi - lo < 3:
        return None
    sd = np.sqrt(b)
    sub = Problem(
        problem.robot,
        problem.path,
        problem.s[lo : hi + 1],
        scheme=problem.scheme,
        sd_start=float(sd[lo]),
        sd_end=float(sd[hi]),
        sd_max=problem.sd_max,
        coulomb_convention=problem.coulomb_convention,
        interior=_window_interior(problem.interior, lo, hi),
        constraints=problem.constraints,
    )
    fixed = {i0 - lo: float(b[i0])} if lo < i0 else {}
    if hi > i2:
        fixed[i2 - lo] = float(b[i2])
    model = CvxpySocp(sub, "CLARABEL", max_jump=delta, fixed=fixed)

    def step(point: np.ndarray) -> Iterate[np.ndarray]:
        if model.alpha is not None:
            model.set_tangent(point)
        with warnings.catch_warnings():  # an inaccurate solve is judged by the window check, not trusted
            warnings.simplefilter("ignore")
            out = model.solve()
        if not out.ok or model.b.value is None:
            raise SolverError("smooth-socp", "CLARABEL", out.raw_status, detail=f"local re-solve of nodes {i0}-{i2}")
        b_bar = np.maximum(np.asarray(model.b.value, dtype=float), 0.0)
        trial = b.copy()
        trial[i0 + 1 : i2] = b_bar[i0 + 1 - lo : i2 - lo]
        admissible = window_violation(problem, trial, i0, i2) <= allowed
        return Iterate(trial, profile_duration(sub.s, b_bar), b_bar, admissible)

    rounds = LOCAL_CCP_ITERATIONS if model.alpha is not None else 1
    try:
        ccp = convex_concave(
            b[lo : hi + 1], step, tol=1e-9, max_iter=rounds, lowerings=0, what="local friction iteration", warn=False
        )
    except (InfeasibleError, SolverError):
        return None
    return None if ccp.best is None else ccp.best.value
