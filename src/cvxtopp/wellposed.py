"""Magnitude checks before a solve: a limit that makes the problem numerically meaningless is refused by name.

:func:`cvxtopp.solve` calls :func:`check_magnitudes` before any solver runs. Two things are checked, both
from the physics of the problem rather than from the solver's numbers:

* **the torque rows at rest**: gravity g (and the Coulomb friction f_c of the start of motion) against the
  torque limit τmax of each joint at each constraint point. When they exceed it by more than
  :data:`MAX_LIMIT_RATIO`·τmax, the robot cannot be held (gravity) or the joint cannot move (friction), and
  the normalised rows, of size g/τmax, are beyond what any solver resolves: the field that does it
  (``torque_limits`` or ``coulomb``) is named. Smaller excesses are left to the solver and the
  infeasibility diagnosis (:mod:`cvxtopp.diagnose`), which locates them.
* **the path speed**: the velocity limits (and the ṡ cap) bound ṡ at every grid point, so the duration is at
  least Σ Δ_k / max(ṡ_max,k, ṡ_max,k+1). Viscous friction bounds it about as much: K_v·|q′|·ṡ must fit in
  the torque band τ_upper − τ_lower (an estimate: inertial terms can offset it only briefly). When either
  lower bound exceeds :data:`MAX_DURATION`, or b = ṡ² underflows to 0 on an interval, the duration is not a
  finite number any solver can reach: ``velocity_limits`` (or ``sd_max``) or ``viscous`` is named. An
  end-effector speed limit of ``Problem.constraints`` bounds ṡ the same way and is named
  ``constraints[i].limit``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .constraints import CartesianSpeed, frame_speed
from .diagnose import hold_at_rest
from .errors import InvalidInputError

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["check_magnitudes", "MAX_LIMIT_RATIO", "MAX_DURATION"]

#: gravity or Coulomb friction exceeding a joint's torque limit by more than this many τmax is refused:
#: the normalised torque rows would reach 1e12 while the solvers resolve about 1e-8 of them.
MAX_LIMIT_RATIO = 1e12

#: a problem whose duration is bounded below by more than this [s] is refused (b = ṡ² is then below about
#: 1e-200 (path units/s)², next to float underflow); the same bound as the span of the path coordinate.
MAX_DURATION = 1e100


def check_magnitudes(problem: Problem) -> None:
    """Raise :class:`~cvxtopp.errors.InvalidInputError` naming the field that makes ``problem`` meaningless."""
    _check_rest(problem)
    _check_speed(problem)


def _check_rest(problem: Problem) -> None:
    rows, robot = problem.rows, problem.robot
    n = robot.dof
    # the first n rows are the torque rows at the constraint points (problem.points)
    excess = np.maximum(rows.lo[:, :n], -rows.hi[:, :n])
    k, j = (int(v) for v in np.unravel_index(int(np.argmax(excess)), excess.shape))
    if not excess[k, j] > MAX_LIMIT_RATIO:
        return
    hold = hold_at_rest(problem, k, j)
    limit, g, fc = hold.torque_limit, hold.gravity, hold.friction
    where = f"joint {j + 1} at s={problem.points.s[k]:.3g}"
    meaningless = f"more than {MAX_LIMIT_RATIO:.0e}·τmax: the problem is numerically meaningless"
    if hold.gravity_excess > MAX_LIMIT_RATIO:
        value = (float(robot.torque_lower[j]), float(robot.torque_upper[j]))
        raise InvalidInputError(
            "torque_limits",
            value,
            f"{where}: the gravity torque {g:.3g} N·m exceeds the torque limit {abs(limit):.3g} N·m by"
            f" {hold.gravity_excess:.3g}·τmax: the robot cannot be held against gravity ({meaningless})",
        )
    raise InvalidInputError(
        "coulomb",
        float(robot.coulomb[j]),
        f"{where}: the Coulomb friction f_c={abs(fc):.3g} N·m (with gravity {g:.3g} N·m) exceeds the torque limit"
        f" {abs(limit):.3g} N·m by {hold.hold_excess:.3g}·τmax: the joint cannot move ({meaningless})",
    )


def _duration_bound(delta: np.ndarray, sd_max: np.ndarray) -> float:
    """Σ Δ_k / max(ṡ_max,k, ṡ_max,k+1): the shortest duration with ṡ ≤ ṡ_max at the grid points (b linear)."""
    top = np.maximum(sd_max[:-1], sd_max[1:])
    with np.errstate(divide="ignore"):
        return float(np.sum(np.where(top > 0, delta / np.where(top > 0, top, 1.0), np.inf)))


def _check_frame_speed(problem: Problem, delta: np.ndarray) -> None:
    """The same bound for the end-effector speed limits of ``problem.constraints``, naming the limit."""
    for i, item in enumerate(problem.constraints):
        if not isinstance(item, CartesianSpeed):
            continue
        speed = frame_speed(problem.robot, item.frame, problem.nodes.q, problem.nodes.dq)
        with np.errstate(divide="ignore", over="ignore", under="ignore"):
            sd = np.minimum(np.where(speed > 0, item.limit / np.where(speed > 0, speed, 1.0), np.inf), problem.sd_cap)
            underflow = bool(np.any((sd[:-1] ** 2 == 0.0) & (sd[1:] ** 2 == 0.0)))
        t = _duration_bound(delta, sd)
        if t > MAX_DURATION or underflow:
            k = int(np.argmin(sd))
            raise InvalidInputError(
                f"constraints[{i}].limit",
                item.limit,
                f"the speed limit of frame {item.frame!r} caps the path speed at ṡ ≤ {sd[k]:.3g} (path units/s) at"
                f" s={problem.s[k]:.3g}: the motion would take at least {t:.3g} s, more than {MAX_DURATION:.0e} s"
                " (the duration is not finite)",
            )


def _check_speed(problem: Problem) -> None:
    robot, dq = problem.robot, np.abs(problem.nodes.dq)
    delta = np.diff(problem.s)
    moving = dq > 0
    with np.errstate(divide="ignore", over="ignore"):
        vel = np.where(moving, robot.velocity_limits / np.where(moving, dq, 1.0), np.inf)
    sd_vel = np.minimum(vel.min(axis=1), problem.sd_cap)
    t_vel = _duration_bound(delta, sd_vel)
    with np.errstate(under="ignore"):
        b_vel = sd_vel**2
    underflow = bool(np.any((b_vel[:-1] == 0.0) & (b_vel[1:] == 0.0)))
    if t_vel > MAX_DURATION or underflow:
        k = int(np.argmin(sd_vel))
        j = int(np.argmin(vel[k]))
        by_limit = bool(vel[k, j] <= problem.sd_cap)
        field = "velocity_limits" if by_limit else "sd_max"
        value = float(robot.velocity_limits[j]) if by_limit else problem.sd_max
        cause = f"joint {j + 1}: |q′|·ṡ ≤ {value:.3g} rad/s" if by_limit else "the ṡ cap"
        raise InvalidInputError(
            field,
            value,
            f"the path speed is capped at ṡ ≤ {sd_vel[k]:.3g} (path units/s) at s={problem.s[k]:.3g} ({cause}):"
            f" the motion would take at least {t_vel:.3g} s, more than {MAX_DURATION:.0e} s"
            + (" (ṡ² underflows to 0: the duration is not finite)" if underflow else " (the duration is not finite)"),
        )
    _check_frame_speed(problem, delta)
    kv = robot.viscous
    if not np.any(kv > 0):
        return
    band = robot.torque_upper - robot.torque_lower
    drag = kv * dq
    with np.errstate(divide="ignore", over="ignore"):
        visc = np.where(drag > 0, band / np.where(drag > 0, drag, 1.0), np.inf)
    sd_visc = visc.min(axis=1)
    t_visc = _duration_bound(delta, sd_visc)
    if t_visc > MAX_DURATION:
        k = int(np.argmin(sd_visc))
        j = int(np.argmin(visc[k]))
        raise InvalidInputError(
            "viscous",
            float(kv[j]),
            f"joint {j + 1}: the viscous torque K_v·|q′|·ṡ must stay within the torque band {band[j]:.3g} N·m, which"
            f" caps the path speed at about ṡ ≤ {sd_visc[k]:.3g} (path units/s) at s={problem.s[k]:.3g}: the motion"
            f" would take about {t_visc:.3g} s, more than {MAX_DURATION:.0e} s (the duration is not finite)",
        )
