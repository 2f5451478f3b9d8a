"""The seed's Bezier smoothers, ``"bezier"`` and ``"improved-bezier"`` (seed §3.3, eq. 21–23).

Around each switch of s̈ (:mod:`cvxtopp.smoothing.switches`) the profile is replaced, in the (s, ṡ) phase
plane, by a quadratic Bezier curve p0 → p1 → p2:

1. **Side lines.** On each side of the switch a least-squares line ṡ ≈ k·s + c is fitted to the grid points
   nearest the switch (the switch node itself included). The number of points follows the MSE criterion of
   eq. 23, with this rule: *grow the side one point at a time, away from the switch, while the root mean
   square residual of the fitted line stays ≤ ``mse_tolerance`` · (max ṡ − min ṡ)*, starting from
   ``min_points`` and never crossing half the gap to the neighbouring switch or the path end. Because the
   threshold is relative to the profile's own ṡ range and the line fits a piece of the curve, the window
   has the same extent in s for any grid size N.
2. **Shift.** Each line is moved down by its most negative residual, so it passes through its lowest point
   and lies under every fitted point of the profile.
3. **Control points.** p1 is the intersection of the two lines. When they do not cross strictly inside the
   fitted span (near-parallel sides, as at a short spike or notch), p1 is put at the switch abscissa on the
   lower of the two lines. p0 and p2 are profile points (the window ends), chosen on the fitted sides:
   every pair from up to ``END_CANDIDATES`` nodes per side is resampled and checked (step 5 and the safety
   check), and the admissible pair with the smallest largest torque jump on the window — the two junctions
   included — wins; jumps ≤ ``jump_target`` count as equal and then the pair losing the least time wins.
   On a convex side this finds the point where a line through p1 touches the profile (s̈ continuous at the
   junction); on a concave side no line from a point under the profile can touch it, and the junction keeps
   a jump of order curvature × side length, which the choice minimises.
4. **Curve.** ``"bezier"`` is the plain quadratic curve (eq. 21, n = 2). ``"improved-bezier"`` is the
   rational quadratic curve with the seed's factor K = max(|k1|, |k2|)/√(k1² + k2²) ∈ [1/√2, 1] (eq. 22) in
   the basis function of p1 and weight 1 on p0, p2. *Where K goes is a reading of the text*: the seed says
   the factor makes the curve "closer to the original velocity trajectory" (§3.3, Fig. 5; Fig. 9) and faster
   than the plain curve (Fig. 13, 1.4975 s against 1.5048 s). With p1 under a peak of the profile, a rational
   quadratic moves towards p1 — towards the profile, and up in ṡ at every s — exactly when p1's weight w
   exceeds 1; w = K ≤ 1 would move it towards the chord p0–p2, lower and slower than the plain curve on the
   same window. So by default K divides the basis function of p1, w = 1/K ∈ [1, √2] (``weight_rule="1/K"``),
   the simplest placement with every property the seed states; ``weight_rule="K"`` is the literal w = K,
   kept for comparison. K = 1 (one side flat) gives the plain curve either way. x(t) is monotone when
   p0.x < p1.x < p2.x.
5. **Resampling.** For each grid node s_k strictly inside the window, x(t) = s_k is solved for t (one root
   of a quadratic in [0, 1]); ṡ_k = y(t), b_k = ṡ_k², and a follows from b_{k+1} = b_k + 2 a_k Δ_k.

**Safety (repair rule).** For every candidate window the limit rows at its constraint points and the velocity
cap at its grid points are evaluated (:class:`~cvxtopp.rows.ConstraintRows`, ``problem.b_upper``). A
candidate is admissible when its worst normalised violation is ≤ max(``violation_tol``, the input profile's
own worst violation on that window) and it costs at most ``window_penalty_max`` of the profile's duration.
When no candidate is admissible, these repairs are tried in order until one is:

a. p1 lowered by 0.5, 1 and 2 times its depth below the profile (the ends are chosen again);
b. the window shrunk (each side's point count halved, lines refitted) with a. again, while each side keeps
   ≥ ``min_points`` points;
c. (``local_resolve``; also tried when the best curve still leaves a torque jump above
   ``jump_accept``, and then kept only if smoother) the window re-solved by the smooth-SOCP with torque-jump bound
   δ = 0.9, 2, 5 × ``jump_accept`` (0.09, 0.2, 0.5) on the window (viscous friction: convex–concave
   iterations), with b and the
   neighbouring s̈ fixed at both ends, for the window grown
   ×1, ×2, ×4 about its centre and last from the previous window's start to the path end (a window never
   starts inside an earlier one; it takes that one in). This is needed at notches (min-to-max switches):
   there the profile touches the maximum velocity curve between a decelerating arc that is the boundary of
   the controllable set and the fastest arc leaving the notch, so no curve under the profile is admissible.
   Switches inside a re-solved window are not smoothed again;
d. the input profile on that window (the switch is left as it was).

**Kinks (step 6).** After the switches, a node whose torque jump still exceeds ``jump_accept`` — in practice a
kink of s̈ where the binding joint changes on an acceleration arc, continuous in the limit but O(Δ)·Lip(s̈)
on the grid — is re-solved locally like repair c, over the
span from just before it to the next smoothed window (see :func:`_smooth_kinks`). The Bezier curves stay
where they are unless that span takes them in. Without ``local_resolve`` this step is skipped.

Every repair is recorded in the Result's ``notes``. The smoothed profile is checked once more as a whole;
a violation there raises :class:`~cvxtopp.errors.InfeasibleError` — a violating profile is never returned.

References: the seed paper, "Smooth and Time-optimal Improved-Bezier Trajectory Planning Based on Dynamics
for Industrial Robots" (§3.3, eq. 21–23); G. Farin, *Curves and Surfaces for CAGD*, ch. on rational
quadratic conics (weights, end tangents).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..problem import Problem
from ..result import Profile, profile_duration
from .curves import (
    RationalQuadraticBezier,
    SideFit,
    apply_curve,
    fit_side,
    intersection,
    p1_weight,
    refit,
)
from .local import LOCAL_GROWTH, local_trial, smooth_kinks
from .switches import Switch, detect_switches
from .windows import (
    BezierOptions,
    Window,
    node_jumps,
    torque_gain,
    window_excess,
    window_jump,
    window_loss,
    window_violation,
)

log = logging.getLogger(__name__)

__all__ = ["smooth_profile"]


#: Multiples of p1's depth below the profile by which a violating window's p1 is lowered (repair a).
LOWER_STEPS = (0.5, 1.0, 2.0)
#: Candidate window ends tried per side, spread evenly over the fitted side.
END_CANDIDATES = 16


def _spread(nodes: np.ndarray, count: int) -> np.ndarray:
    """At most ``count`` nodes spread evenly over ``nodes`` (both ends kept)."""
    if nodes.size <= count:
        return nodes
    return np.unique(nodes[np.round(np.linspace(0, nodes.size - 1, count)).astype(int)])


@dataclass(frozen=True)
class _Candidate:
    i0: int
    i2: int
    curve: RationalQuadraticBezier
    violation: float
    jump: float
    resolved: np.ndarray | None = None


def _best_window(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    p1: tuple[float, float],
    weight: float,
    left: SideFit,
    right: SideFit,
    opts: BezierOptions,
) -> _Candidate | None:
    """The admissible window (i0, i2) on the fitted sides with the smallest largest torque jump.

    Candidates: up to ``END_CANDIDATES`` nodes per side, spread over the fitted side (left: s_i < p1.x,
    right: s_i > p1.x). Among the admissible ones, the smallest largest torque jump wins, except that every
    jump ≤ ``opts.jump_target`` counts as equal; ties go to the smallest time lost on the window. Candidates
    that lose more than ``opts.window_penalty_max`` of the profile's duration are not admissible.
    """
    s = problem.s
    sd = np.sqrt(b)
    x1 = p1[0]
    li = np.arange(left.nodes[0], left.nodes[1] + 1)
    li = li[s[li] < x1]
    ri = np.arange(right.nodes[0], right.nodes[1] + 1)
    ri = ri[s[ri] > x1]
    budget = opts.window_penalty_max * profile_duration(s, b)
    rows_before, caps_before = window_excess(problem, b, 0, s.shape[0] - 1)  # the input's own excess, once
    best: _Candidate | None = None
    best_key: tuple[float, float] | None = None
    for i0 in _spread(li, END_CANDIDATES):
        for i2 in _spread(ri, END_CANDIDATES):
            i0_, i2_ = int(i0), int(i2)
            curve = RationalQuadraticBezier((s[i0_], sd[i0_]), p1, (s[i2_], sd[i2_]), weight)
            trial = apply_curve(s, b, curve, i0_, i2_)
            allowed = max(
                opts.violation_tol, rows_before[i0_:i2_].max(initial=0.0), caps_before[i0_ : i2_ + 1].max(initial=0.0)
            )
            viol = window_violation(problem, trial, i0_, i2_)
            if viol > allowed:
                continue
            jump = window_jump(gain, s, trial, i0_, i2_)
            loss = window_loss(s, b, trial, i0_, i2_)
            if loss > budget:
                continue
            key = (max(round(jump, 3), opts.jump_target), loss)
            if best_key is None or key < best_key:
                best, best_key = _Candidate(i0_, i2_, curve, viol, jump), key
    return best


def smooth_profile(
    problem: Problem, profile: Profile, *, improved: bool, options: BezierOptions | None = None
) -> tuple[Profile, tuple[Window, ...], tuple[str, ...], int]:
    """Smooth every switch of ``profile`` (module docstring) and return (profile, windows, notes, found).

    Parameters
    ----------
    problem : Problem
        The problem the profile solves (its rows are the safety check).
    profile : Profile
    improved : bool
        True: the weight of eq. 22's factor K on p1 (``"improved-bezier"``, ``options.weight_rule``); False:
        weight 1 (``"bezier"``).
    options : BezierOptions, optional

    Returns
    -------
    profile : Profile
        The smoothed profile (the input itself when no switch was found).
    windows : tuple of Window
        In order of s: one per switch that is not inside a later re-solved window, plus the spans re-solved in
        step 6.
    notes : tuple of str
        What was done where it was not the plain construction (repairs, kept windows, no switch).
    found : int
        The number of switches detected (those inside a re-solved window included).
    """
    opts = options or BezierOptions()
    s = profile.s
    b = profile.b.copy()
    name = "improved-bezier" if improved else "bezier"
    gain = torque_gain(problem)
    switches = detect_switches(profile, opts.rule, gain=gain)
    if not switches:
        largest = float(node_jumps(gain, s, b).max(initial=0.0))
        note = f"{name}: no switch of s̈ found; profile unchanged (largest torque jump {largest:.3g} τmax)"
        return profile, (), (note,), 0
    tolerance = opts.mse_tolerance * max(float(np.ptp(np.sqrt(b))), 1e-300)
    notes: list[str] = []
    windows: list[Window] = []
    N = s.shape[0] - 1
    for j, sw in enumerate(switches):
        lo_lim = 0 if j == 0 else (switches[j - 1].last + sw.first + 1) // 2
        hi_lim = N if j == len(switches) - 1 else (sw.last + switches[j + 1].first) // 2
        inside = [w for w in windows if w.resolved is not None and w.nodes[0] < sw.first and sw.last < w.nodes[1]]
        if inside:
            notes.append(
                f"{name}: switch at s={sw.s:.4g} ({sw.kind}): inside the re-solved window of s={inside[0].switch.s:.4g}"
            )
            continue
        sd = np.sqrt(b)
        left = fit_side(s, sd, sw.first, -1, lo_lim, tolerance=tolerance, min_points=opts.min_points)
        right = fit_side(s, sd, sw.last, +1, hi_lim, tolerance=tolerance, min_points=opts.min_points)
        where = f"switch at s={sw.s:.4g} ({sw.kind})"
        if left is None or right is None:
            notes.append(f"{name}: {where}: fewer than 2 points on one side; original kept there")
            windows.append(Window(sw, (sw.first, sw.last), left, right, None, "kept: no side points", 0.0, np.nan))
            continue
        window = _smooth_one(problem, gain, b, sw, left, right, improved, opts, windows)
        if window.resolved is not None:  # earlier windows it took in are gone (counted as inside it)
            windows = [w for w in windows if not (window.nodes[0] <= w.nodes[0] and w.nodes[1] <= window.nodes[1])]
        windows.append(window)
        if window.curve is not None:
            b = apply_curve(s, b, window.curve, *window.nodes)
        elif window.resolved is not None:
            b[window.nodes[0] : window.nodes[1] + 1] = window.resolved
        if window.repair:
            notes.append(f"{name}: {where}: {window.repair}")
            log.info(notes[-1])
    if opts.local_resolve:
        b, windows, kink_notes = smooth_kinks(problem, gain, b, windows, opts, name)
        notes += kink_notes
    own = [w for w in windows if w.switch.kind != "kink"]
    counts = {
        "smoothed by the curve": sum(1 for w in own if w.curve is not None),
        "re-solved locally": sum(1 for w in own if w.resolved is not None),
        "inside a re-solved window": len(switches) - len(own),
        "kept as they were": sum(1 for w in own if w.curve is None and w.resolved is None),
    }
    summary = f"{name}: {len(switches)} switch(es) found: " + ", ".join(f"{v} {k}" for k, v in counts.items() if v)
    if len(windows) > len(own):
        summary += f"; {len(windows) - len(own)} span(s) re-solved for jumps left after the switches (step 6)"
    return Profile.from_b(s, b), tuple(windows), (summary, *notes), len(switches)


def _smooth_one(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    sw: Switch,
    left: SideFit,
    right: SideFit,
    improved: bool,
    opts: BezierOptions,
    previous: Sequence[Window] = (),
) -> Window:
    """Try the candidates of the repair rule in order (curve, repairs a–b, then c when needed)."""
    curve = _bezier_window(problem, gain, b, sw, left, right, improved, opts)
    if curve is not None and (curve.jump <= opts.jump_accept or not opts.local_resolve):
        return curve
    rough = curve is not None
    local = _resolved_window(problem, gain, b, sw, left, right, opts, previous, rough) if opts.local_resolve else None
    if local is not None and (curve is None or local.jump < curve.jump):
        return local
    if curve is not None:
        return curve
    base = window_violation(problem, b, left.nodes[0], right.nodes[1])
    return Window(
        sw,
        (sw.first, sw.last),
        left,
        right,
        None,
        f"every candidate window violated the limits or cost more than {opts.window_penalty_max:g} of the "
        f"duration (worst violation before smoothing {base:.2g}); original kept there",
        0.0,
        np.nan,
    )


def _bezier_window(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    sw: Switch,
    left: SideFit,
    right: SideFit,
    improved: bool,
    opts: BezierOptions,
) -> Window | None:
    """The curve on the MSE window, with repairs a (lower p1) and b (shrink); None when nothing is admissible."""
    s = problem.s
    sd = np.sqrt(b)
    shrunk = False
    while True:
        p1, crossed = intersection(sw, left, right, s)
        depth = max(float(np.interp(p1[0], s, sd)) - p1[1], 0.0)
        weight = p1_weight(left.slope, right.slope, opts.weight_rule) if improved else 1.0
        for frac in (0.0, *LOWER_STEPS):
            q1 = (p1[0], p1[1] - frac * depth)
            found = _best_window(problem, gain, b, q1, weight, left, right, opts)
            if found is None:
                continue
            parts = []
            if not crossed:
                parts.append("side lines do not cross inside the window; p1 on the lower line at the switch")
            if shrunk:
                parts.append(f"window shrunk to {left.points}+{right.points} side points")
            if frac:
                parts.append(f"p1 lowered by {frac:g}x its depth below the profile")
            return Window(
                sw, (found.i0, found.i2), left, right, found.curve, "; ".join(parts), found.violation, found.jump
            )
        n_left, n_right = left.points // 2, right.points // 2
        if min(n_left, n_right) < opts.min_points:
            return None
        shrunk = True
        left = refit(s, sd, n_left, sw.first, -1)
        right = refit(s, sd, n_right, sw.last, +1)


def _resolved_window(
    problem: Problem,
    gain: np.ndarray,
    b: np.ndarray,
    sw: Switch,
    left: SideFit,
    right: SideFit,
    opts: BezierOptions,
    previous: Sequence[Window],
    rough: bool,
) -> Window | None:
    """Repair c: the window re-solved by the smooth-SOCP (first admissible span and δ); None if none is.

    ``rough``: a curve was admissible but left a jump above ``jump_accept``; then only the window grown ×1, ×2,
    ×4 is tried (not the last-resort span to the path end).
    """
    s = problem.s
    N = s.shape[0] - 1
    full = (left.nodes[0], right.nodes[1])
    centre, half = 0.5 * (full[0] + full[1]), 0.5 * (full[1] - full[0])
    spans = [
        (int(max(0, np.floor(centre - g * half))), int(min(N, np.ceil(centre + g * half))), f"window x{g:g}")
        for g in LOCAL_GROWTH
    ]
    if not rough:
        # last resort: from the previous window's start (or the path start) to the path end. A notch
        # (min-to-max switch) of a time-optimal profile sits on the maximum velocity curve between a decelerating
        # arc that ends there (the boundary of the controllable set) and the fastest arc that starts there; both
        # are forced, so a jump-free profile must leave the original before the previous peak and may rejoin it
        # only after the next one — in practice the rest of the path.
        spans.append((previous[-1].nodes[0] if previous else 0, N, "from the previous window to the path end"))
    budget = opts.window_penalty_max * profile_duration(s, b)
    why = "the best curve left a torque jump above the acceptance bar" if rough else "no Bezier window met the limits"
    for i0, i2, how in spans:
        absorbed = [w for w in previous if w.nodes[1] > i0]
        if absorbed:  # never start inside an earlier window: take it in whole
            i0 = min(i0, *(w.nodes[0] for w in absorbed))
        found = local_trial(problem, gain, b, i0, i2, opts, budget)
        if found is None:
            continue
        delta, trial, viol = found
        return Window(
            sw,
            (i0, i2),
            left,
            right,
            None,
            f"{why}; nodes {i0}-{i2} ({how}"
            + (f", taking in the window at s={absorbed[0].switch.s:.4g}" if absorbed else "")
            + f") re-solved locally by smooth-SOCP with δ={delta:g}",
            viol,
            window_jump(gain, s, trial, i0, i2),
            trial[i0 : i2 + 1].copy(),
        )
    return None
