"""The problem options of ``cvxtopp solve``: the robot, the path, the limits and the constraints, from their flags.

Every bad value raises an :class:`~cvxtopp.errors.InvalidInputError` that names the flag (``--torque-limit``,
``--vel-limit``, ``--ee-speed``, …) with the value as typed.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .errors import InvalidInputError

if TYPE_CHECKING:
    from .constraints import CartesianSpeed
    from .path import JointPath
    from .robot import Robot

__all__ = [
    "ROBOTS",
    "add_problem_options",
    "apply_limit_options",
    "build_path",
    "build_robot",
    "parse_ee_speeds",
    "parse_limits",
    "parse_vector",
]

ROBOTS = ("two-link", "arm6", "urdf:PATH", "erd:NAME")


def parse_vector(field: str, text: str | None, n: int) -> np.ndarray | None:
    """Parse a comma list of n numbers (or one number broadcast to n) for option ``field``."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InvalidInputError(field, text, "must be a number or a comma list of numbers") from None
    if len(values) == 1:
        values = values * n
    if len(values) != n:
        raise InvalidInputError(field, text, f"needs {n} values (one per joint), got {len(values)}")
    return np.asarray(values)


def parse_limits(field: str, text: str | None, current: np.ndarray) -> np.ndarray | None:
    """Parse ``--vel-limit`` / ``--acc-limit``: a comma list (or one value for all joints), or a scale.

    ``V1,V2,…`` sets the limits [rad/s or rad/s²] (``inf`` removes a joint's limit); ``xF`` (e.g. ``x0.5``)
    multiplies the robot's current limits — the URDF's, for a URDF robot — by F > 0. Joints without a limit
    stay unlimited under a scale; a scale of a robot with no finite limit is an error.
    """
    if text is None:
        return None
    spec = text.strip()
    if spec[:1] in ("x", "X", "*"):
        try:
            factor = float(spec[1:])
        except ValueError:
            raise InvalidInputError(field, text, "a scale is written xF, e.g. x0.5") from None
        if not (np.isfinite(factor) and factor > 0):
            raise InvalidInputError(field, text, "the scale F in xF must be finite and > 0")
        if not np.isfinite(current).any():
            raise InvalidInputError(field, text, "the robot has no finite limits to scale; give V1,V2,… instead")
        return np.asarray(current, dtype=float) * factor
    return parse_vector(field, text, current.shape[0])


def build_robot(spec: str, torque_limit: str | None = None) -> Robot:
    """Robot from a ``--robot`` spec: ``two-link``, ``arm6`` or ``urdf:PATH``.

    ``torque_limit`` is the text of ``--torque-limit``: ``T1,T2,…`` [N·m] (or one value for all joints), the
    symmetric limits ±T_j that replace the robot's own (a URDF's ``<limit effort>``); None keeps them.
    """
    from .robot import Robot

    limits: object = None
    if torque_limit is not None:
        try:
            values = [float(v) for v in torque_limit.split(",")]
        except ValueError:
            raise InvalidInputError(
                "--torque-limit", torque_limit, "must be a number or a comma list of numbers"
            ) from None
        limits = values[0] if len(values) == 1 else values
    try:
        if spec == "two-link":
            return Robot.two_link() if limits is None else Robot.two_link(limits)
        if spec == "arm6":
            return Robot.arm6() if limits is None else Robot.arm6(torque_limits=limits)
        if spec.startswith("urdf:"):
            return Robot.from_urdf(spec[5:], limits)
        if spec.startswith("erd:"):
            from .bench.suites import _erd_robot

            robot = _erd_robot(spec[4:])
            return robot if limits is None else robot.with_limits(torque_limits=limits)
    except InvalidInputError as exc:
        if limits is None or exc.field != "torque_limits":
            raise
        raise InvalidInputError("--torque-limit", torque_limit, exc.reason) from None
    raise InvalidInputError("robot", spec, f"unknown robot; valid: {', '.join(ROBOTS)}")


def build_path(spec: str, robot: Robot, robot_spec: str = "") -> JointPath:
    """JointPath from a ``--path`` spec: ``circle``, ``waypoints:CSV`` or ``random:SEED``; on an ``erd:`` robot,
    ``random:SEED`` is the benchmark's path (inside the model's position limits), so a row can be re-run."""
    from .path import JointPath

    if robot_spec.startswith("erd:"):
        from .bench.scenario import Scenario
        from .bench.suites import build_path as scenario_path

        return scenario_path(Scenario("cli", robot_spec, spec), robot)
    return JointPath.from_spec(spec, robot.dof)


def parse_ee_speeds(items: Sequence[str], robot: Robot) -> tuple[CartesianSpeed, ...]:
    """The ``--ee-speed FRAME=V`` options as :class:`~cvxtopp.constraints.CartesianSpeed` limits of ``robot``.

    Raises
    ------
    InvalidInputError
        Named ``--ee-speed`` with the value as typed: not FRAME=V, V not a number > 0, or a frame the robot does
        not have (the message lists its frames).
    """
    from .constraints import CartesianSpeed, check_constraints

    out = []
    for item in items:
        frame, sep, text = item.rpartition("=")
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not sep or not frame:
            raise InvalidInputError("--ee-speed", item, "expected FRAME=V: a frame name and a speed [m/s]")
        limit = CartesianSpeed(frame, value)
        try:
            check_constraints((limit,), robot)
        except InvalidInputError as exc:
            raise InvalidInputError("--ee-speed", item, exc.reason) from None
        out.append(limit)
    return tuple(out)


def apply_limit_options(robot: Robot, args: argparse.Namespace) -> Robot:
    """Apply --torque-scale / --coulomb / --viscous / --vel-limit / --acc-limit to ``robot``."""
    n = robot.dof
    if not (np.isfinite(args.torque_scale) and args.torque_scale > 0):
        raise InvalidInputError("--torque-scale", args.torque_scale, "must be finite and > 0")
    changes: dict[str, object] = {}
    if args.torque_scale != 1.0:
        changes["torque_limits"] = np.stack(
            [robot.torque_lower * args.torque_scale, robot.torque_upper * args.torque_scale], axis=1
        )
    for option, key in (("coulomb", "coulomb"), ("viscous", "viscous")):
        value = parse_vector(f"--{option}", getattr(args, option), n)
        if value is not None:
            changes[key] = value
    for option, key in (("vel_limit", "velocity_limits"), ("acc_limit", "acceleration_limits")):
        value = parse_limits(f"--{option.replace('_', '-')}", getattr(args, option), getattr(robot, key))
        if value is not None:
            changes[key] = value
    return robot.with_limits(**changes) if changes else robot


def add_problem_options(p: argparse.ArgumentParser) -> None:
    """The options that build the Problem: robot, path, grid, scheme, boundary speeds, limits, constraints."""
    p.add_argument(
        "--robot",
        default="two-link",
        help="two-link | arm6 | urdf:PATH | erd:NAME (example-robot-data: ur5, panda, xarm7, kinova)",
    )
    p.add_argument("--path", default="circle", help="circle | waypoints:CSV | random:SEED (default circle)")
    p.add_argument("--grid", type=int, default=1000, help="number of uniform intervals N (default 1000)")
    p.add_argument(
        "--scheme",
        default="interpolation",
        help="interpolation (default: certified between grid points) | collocation | midpoint (grid-feasible only)",
    )
    p.add_argument(
        "--no-certify",
        dest="certify",
        action="store_false",
        default=None,
        help="with interpolation: no exchange rounds (the limits hold at both ends of each interval only)",
    )
    p.add_argument("--sd-start", type=float, default=0.0, help="ṡ at the start [path units/s]")
    p.add_argument("--sd-end", type=float, default=0.0, help="ṡ at the end [path units/s]")
    p.add_argument(
        "--torque-limit",
        help="torque limits ±T1,T2,… [N·m] (or one value for all joints), replacing the robot's (URDF effort) limits",
    )
    p.add_argument("--torque-scale", type=float, default=1.0, help="multiply the torque limits by F")
    p.add_argument("--coulomb", help="Coulomb friction F1,F2,… [N·m] (or one value for all joints)")
    p.add_argument("--viscous", help="viscous friction K1,K2,… [N·m·s/rad]")
    p.add_argument(
        "--vel-limit",
        help="joint velocity limits V1,V2,… [rad/s] (inf: none), or xF to scale the robot's (URDF) limits",
    )
    p.add_argument("--acc-limit", help="joint acceleration limits A1,A2,… [rad/s²] (inf: none), or xF to scale them")
    p.add_argument(
        "--ee-speed",
        action="append",
        default=[],
        metavar="FRAME=V",
        help="limit the linear speed of the pinocchio frame FRAME's origin to V [m/s] (repeatable)",
    )
