"""Switch detection: where the pseudo-acceleration s̈ of a profile jumps (the seed's Sp1–Sp3).

A time-optimal profile is bang–bang: it switches from maximum to minimum s̈ at the peaks of ṡ(s)
(seed §3.3, Figs. 2 and 7). On the grid, a = s̈ is constant on each interval, so a switch shows up as a
large difference Δa_k = a_k − a_{k−1} at an interior grid node k.

Rule (documented, scale free):

1. **Relative size.** Node k is a candidate when |Δa_k| ≥ ``threshold`` · (max a − min a), i.e. relative to
   the profile's *own* s̈ range, so the same threshold works for any robot, path length and unit. When the
   torque gain max_j |m_j(s_k)|/τmax_j is supplied (the smoothers do), a node also qualifies when its torque
   jump is ≥ ``torque_threshold``·τmax — near the path ends, where ṡ is small, a switch that is small in
   s̈ against a large s̈ range elsewhere can still be a large torque jump.
2. **Local isolation.** A candidate must also stand out from its neighbourhood: |Δa_k| ≥ ``isolation`` ·
   median |Δa_j| over |j − k| ≤ ``neighbourhood``. Grid-level noise (e.g. chattering of a greedy pass along
   the maximum velocity curve) has |Δa| of the same size at every neighbouring node, so its ratio to the
   local median is ≈ 1 and it never counts.
3. **Clusters.** Candidates at most ``merge_gap`` nodes apart form one switch (a spike or a short chatter
   at a switch is one discontinuity in the sense of the seed: one window smooths it).
4. **Discontinuity, not a kink.** A cluster counts when its candidates jump both ways (a spike), or else
   when its largest |Δa_k| is ≥ ``edge_ratio`` times the larger of |Δa_{k−2}| and |Δa_{k+2}|, two nodes
   either side of it. A true switch changes s̈ within one
   interval (or two, when the switch falls inside an interval and that interval's s̈ is in between), so two
   nodes away the differences are small again. Where s̈ is continuous but steep — a *kink*, where the binding
   joint changes and ds̈/ds jumps — the differences decay over many nodes, |Δa_k| ≤ Lip(a)·Δ_k is O(Δ) and
   halves when N doubles: it is not a switch. (A kink between two maximum-acceleration arcs cannot be
   smoothed from below anyway: no admissible curve that leaves a maximum-acceleration arc can rejoin it.)

A switch is ``"max-to-min"`` when s̈ falls across it (a peak of ṡ: the seed's case), ``"min-to-max"`` when
it rises (a notch of ṡ), and ``"spike"`` when its cluster holds candidate jumps of both signs (a short
up-and-down of s̈, e.g. a greedy pass touching the maximum velocity curve and braking at once).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInputError

if TYPE_CHECKING:
    from ..result import Profile

__all__ = ["Switch", "SwitchRule", "detect_switches", "acceleration_jumps"]


@dataclass(frozen=True)
class SwitchRule:
    """Parameters of the detection rule (see the module docstring).

    Attributes
    ----------
    threshold : float
        Minimum |Δa_k| as a fraction of the profile's s̈ range (dimensionless), in (0, 1].
    isolation : float
        Minimum ratio |Δa_k| / median of |Δa| in the neighbourhood (dimensionless), ≥ 1.
    neighbourhood : int
        Half-width of that neighbourhood [grid nodes].
    merge_gap : int
        Candidates at most this many nodes apart are merged into one switch [grid nodes].
    torque_threshold : float
        Alternative to ``threshold`` when the torque gain is known: minimum torque jump [τmax].
    edge_ratio : float
        Minimum ratio of a cluster's largest |Δa| to the |Δa| two nodes either side of it (dimensionless), ≥ 1.
    """

    threshold: float = 0.03
    isolation: float = 2.0
    neighbourhood: int = 10
    merge_gap: int = 3
    edge_ratio: float = 3.0
    torque_threshold: float = 0.1

    def __post_init__(self) -> None:
        if not (0.0 < self.threshold <= 1.0):
            raise InvalidInputError("threshold", self.threshold, "must be in (0, 1]")
        if not (self.isolation >= 1.0):
            raise InvalidInputError("isolation", self.isolation, "must be >= 1")
        if self.neighbourhood < 1:
            raise InvalidInputError("neighbourhood", self.neighbourhood, "must be >= 1 node")
        if not (self.edge_ratio >= 1.0):
            raise InvalidInputError("edge_ratio", self.edge_ratio, "must be >= 1")
        if self.merge_gap < 1:
            raise InvalidInputError("merge_gap", self.merge_gap, "must be >= 1 node")


@dataclass(frozen=True)
class Switch:
    """One discontinuity of s̈ (possibly a short cluster of jumps).

    Attributes
    ----------
    first, last : int
        First and last grid node of the cluster: s̈ jumps at the nodes first…last (a_{k−1} → a_k);
        ``first == last`` for an isolated switch.
    s : float
        Path coordinate of the switch, (s_first + s_last)/2 [path units].
    a_before, a_after : float
        s̈ on the interval before node ``first`` and on the interval from node ``last`` [path units/s²].
    jump : float
        Largest |Δa_k| in the cluster [path units/s²].
    relative : float
        ``jump`` divided by the profile's s̈ range (dimensionless).
    kind : {"max-to-min", "min-to-max", "spike", "kink"}
        Whether s̈ falls (a peak of ṡ) or rises (a notch of ṡ) across the switch, or both within it.
        ``detect_switches`` never returns ``"kink"``: the smoothers use it for a node whose torque jump was
        still above their bar after the switches (:mod:`.bezier`, step 6).
    """

    first: int
    last: int
    s: float
    a_before: float
    a_after: float
    jump: float
    relative: float
    kind: str


def acceleration_jumps(profile: Profile) -> np.ndarray:
    """Δa_k = a_k − a_{k−1} at the interior grid nodes k = 1…N−1, shape (N−1,) [path units/s²]."""
    return np.diff(profile.a)


def detect_switches(
    profile: Profile, rule: SwitchRule | None = None, gain: np.ndarray | None = None
) -> tuple[Switch, ...]:
    """The switches of ``profile`` by the rule of the module docstring, ordered by s.

    Parameters
    ----------
    profile : Profile
    gain : ndarray, shape (N+1,), optional
        max_j |m_j(s_k)|/τmax_j at the grid nodes [s²/path unit²]; when given, rule 1 also accepts nodes whose
        torque jump gain_k·|Δa_k| is ≥ ``torque_threshold`` (in τmax, equally scale free).
    rule : SwitchRule, optional
        Detection parameters (defaults: threshold 3 % of the s̈ range, isolation 2 over ±10 nodes, merge
        gap 3 nodes, edge ratio 3).

    Returns
    -------
    tuple of Switch
        Empty when s̈ has no jump (e.g. a constant or smooth profile).
    """
    rule = rule or SwitchRule()
    a = profile.a
    if a.shape[0] < 3:
        return ()
    span = float(np.ptp(a))
    da = np.abs(acceleration_jumps(profile))  # node k = index + 1
    scale = max(span, float(np.abs(a).max()), 1e-300)
    if span <= 1e-12 * scale:
        return ()
    big = da >= rule.threshold * span
    if gain is not None:  # torque-relative size: where ṡ is small, a jump small in s̈ can be large in τ
        big |= np.asarray(gain)[1:-1] * da >= rule.torque_threshold
    if not big.any():
        return ()
    w = rule.neighbourhood
    padded = np.pad(da, w, constant_values=np.nan)  # the neighbourhood is clipped at the path ends
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * w + 1)
    local = np.nanmedian(windows, axis=1)
    candidates = np.flatnonzero(big & (da >= rule.isolation * local)) + 1  # grid nodes
    if candidates.size == 0:
        return ()
    groups: list[list[int]] = [[int(candidates[0])]]
    for k in candidates[1:]:
        if k - groups[-1][-1] <= rule.merge_gap:
            groups[-1].append(int(k))
        else:
            groups.append([int(k)])
    s = profile.s
    signed = acceleration_jumps(profile)
    out = []
    for g in groups:
        first, last = g[0], g[-1]
        a_before, a_after = float(a[first - 1]), float(a[last])
        jump = float(da[first - 1 : last].max())
        peak = first - 1 + int(np.argmax(da[first - 1 : last]))  # index into da
        around = [da[i] for i in (peak - 2, peak + 2) if 0 <= i < da.shape[0]]
        both_signs = bool((signed[np.asarray(g) - 1] > 0).any() and (signed[np.asarray(g) - 1] < 0).any())
        if not both_signs and jump < rule.edge_ratio * max(around, default=0.0):
            continue
        signs = np.sign(signed[np.asarray(g) - 1])
        if (signs > 0).any() and (signs < 0).any():
            kind = "spike"
        else:
            kind = "max-to-min" if a_after < a_before else "min-to-max"
        out.append(
            Switch(
                first=first,
                last=last,
                s=float(0.5 * (s[first] + s[last])),
                a_before=a_before,
                a_after=a_after,
                jump=jump,
                relative=jump / span,
                kind=kind,
            )
        )
    return tuple(out)
