"""The jerk section of ``benchmarks/peers.py``: ``jerk-scp`` against copp-py's ``copp3_socp``.

Cases: the seed's two-link circle (J = 50 rad/s³ per joint) and three arm6 paths ``random:0``–``random:2``
(J = 200 rad/s³ per joint, the URDF torque and velocity limits), uniform grid of N intervals, rest to rest.
Each tool runs end to end from the same Problem (dynamics coefficients excluded: the Problem is built once):

* ``jerk-scp``: ``cvxtopp.solve(problem, "jerk-scp", jerk_limits=J)`` — its CVXPY model, every linearised
  Clarabel solve, the dense check of every iterate;
* ``copp3_socp``: :func:`cvxtopp.bench.peer_copp3.copp3_jerk` — copp-py's robot (pinocchio RNEA callback,
  q‴ at the nodes), ``topp2_ra`` for the first linearisation, then ``copp3_socp`` re-linearised at its own
  profile until T changes by ≤ 1e-7.

Both laws are then checked by the same dense check (:func:`cvxtopp.jerk_law.check_law`: jerk, torque,
velocity at 33 points per interval and beside every spline knot): copp-py holds its rows at the nodes only, so
its law can exceed the limits between them; ``T(copp3, scaled)`` is its law time-scaled until it passes.

Usage: ``python benchmarks/peers.py --jerk-only`` writes ``reports/jerk.md`` (about a minute); a full
``python benchmarks/peers.py`` run appends the same section to ``reports/performance.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import cvxtopp as ct
from cvxtopp.jerk_law import JerkLaw, check_law

#: (label, robot, path spec, jerk limit per joint [rad/s³])
CASES = (
    ("two-link circle", "two-link", "circle", 50.0),
    ("arm6 random:0", "arm6", "random:0", 200.0),
    ("arm6 random:1", "arm6", "random:1", 200.0),
    ("arm6 random:2", "arm6", "random:2", 200.0),
)


@dataclass(frozen=True)
class JerkRow:
    """One case: both tools' durations [s], solves, Clarabel iterations, best wall time [s], dense-check excess."""

    label: str
    N: int
    ours_T: float
    ours_solves: int
    ours_iterations: int
    ours_s: float
    ours_excess: float
    copp_T: float
    copp_solves: int
    copp_iterations: int
    copp_s: float
    copp_excess: float
    copp_scaled_T: float


def _problem(robot_name: str, spec: str, N: int) -> ct.Problem:
    robot = ct.Robot.two_link() if robot_name == "two-link" else ct.Robot.arm6()
    return ct.Problem(robot, ct.JointPath.from_spec(spec, robot.dof), grid=N)


def measure_jerk(N: int, repeats: int) -> tuple[list[JerkRow], list[str]]:
    """Every case at N, best of ``repeats`` runs per tool; notes say what was skipped."""
    try:
        import copp_py  # noqa: F401

        from cvxtopp.bench.peer_copp3 import copp3_jerk
    except ImportError:
        return [], ["copp-py not installed (pip install 'cvxtopp[peers]'): the jerk section is skipped"]
    rows = []
    for label, robot_name, spec, jerk in CASES:
        problem = _problem(robot_name, spec, N)
        limits = np.full(problem.robot.dof, jerk)
        ours_s, copp_s = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            ours = ct.solve(problem, "jerk-scp", jerk_limits=tuple(limits))
            ours_s.append(time.perf_counter() - t0)
            peer = copp3_jerk(problem, limits)
            copp_s.append(peer.seconds)
        law = JerkLaw(problem.s, peer.b, peer.sdd)
        check = check_law(problem, law, limits)
        rows.append(
            JerkRow(
                label,
                N,
                ours.duration,
                len(ours.history),
                ours.iterations,
                min(ours_s),
                ours.check.worst,
                peer.duration,
                len(peer.history),
                peer.iterations,
                min(copp_s),
                check.worst,
                law.scaled(check.scaling()).duration if not check.passed else law.duration,
            )
        )
    return rows, []


def jerk_section(rows: list[JerkRow], notes: list[str], repeats: int) -> list[str]:
    """The Markdown lines of the section."""
    lines = [
        "## Jerk limits: jerk-scp against copp3_socp",
        "",
        "Rest to rest, uniform grid, torque (and arm6's velocity) limits and |q⃛_j| ≤ J_j (two-link J = 50, arm6"
        f" J = 200 rad/s³). Best of {repeats} runs each; solves: convex solves (jerk-scp: the jerk-free one and the"
        " linearised ones; copp3: `copp3_socp` calls, after one `topp2_ra`); iterations: Clarabel's, summed."
        " Excess: the largest relative excess of any limit by the same dense check (33 points per interval, both"
        " sides of every spline knot); `T scaled`: copp3's law slowed until it passes that check.",
        "",
    ]
    if notes:
        return lines + [f"- {n}" for n in notes]
    lines += [
        "| case | N | T jerk-scp [s] | T copp3 [s] | ΔT/T copp3 | T copp3 scaled [s] | solves (ours / copp3) |"
        " Clarabel iterations (ours / copp3) | time [ms] (ours / copp3) | excess (ours / copp3) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.label} | {r.N} | {r.ours_T:.6f} | {r.copp_T:.6f} | {(r.ours_T - r.copp_T) / r.copp_T:+.2%} |"
            f" {r.copp_scaled_T:.6f} | {r.ours_solves} / {r.copp_solves} | {r.ours_iterations} / {r.copp_iterations}"
            f" | {1e3 * r.ours_s:.0f} / {1e3 * r.copp_s:.0f} | {r.ours_excess:.1e} / {r.copp_excess:.1e} |"
        )
    return lines
