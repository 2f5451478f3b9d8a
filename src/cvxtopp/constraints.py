"""Constraints beyond the joint limits: the linear speed of a frame, and rows the user writes.

Both are given to :class:`cvxtopp.Problem` as ``constraints=(...)`` and become limit channels of their own
(:attr:`cvxtopp.Problem.channels`), kept at the constraint points by every formulation and between them by the
certificate (:mod:`cvxtopp.certify`, :mod:`cvxtopp.feasibility`).

* :class:`CartesianSpeed`: the linear velocity of a pinocchio frame's origin, v = J_v(q)·q̇ = J_v(q)q′(s)·ṡ,
  limited in norm: ‖J_v q′‖·√b ≤ v_max, i.e. ‖J_v q′‖²·b ≤ v_max², linear in b = ṡ². Like the joint velocity
  limits it bounds b at the grid points (``Problem.b_upper``) and is a row F = 0, G = ‖J_v q′‖²/v_max² ≤ 1 at
  interior points. J_v is the linear part of the frame Jacobian in the ``LOCAL_WORLD_ALIGNED`` frame (the
  velocity of the frame's origin in world axes).
* :class:`UserRows`: a callable of (s, q, q′, q″) returning rows lo ≤ F·a + G·b + H·√b ≤ hi at each point (a = s̈,
  b = ṡ² there). This is toppra's ``SecondOrderConstraint`` (the second-order constraints of Pham & Pham 2018,
  "A new approach to time-optimal path parameterization based on reachability analysis", IEEE T-RO: toppra
  writes a(s)s̈ + b(s)ṡ² + c(s) = w with F_t(q)·w ≤ g(q)) in cvxtopp's terms: F ← F_t·a(s), G ← F_t·b(s),
  lo ← −∞, hi ← g − F_t·c(s), H ← 0. toppra has no √b term; cvxtopp's H carries one (e.g. viscous friction
  K_v q′·ṡ = K_v q′·√b), solved by the convex–concave iterations of viscous friction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .compiled import HAVE_NUMBA
from .errors import InvalidInputError, real
from .kinematics import frame_velocities
from .rnea import cached_tree

if TYPE_CHECKING:
    from .robot import Robot

__all__ = [
    "CartesianSpeed",
    "UserRows",
    "Constraint",
    "CONSTRAINT_CAPABILITIES",
    "check_constraints",
    "constraint_excess",
    "frame_speed",
    "user_row_values",
]

#: the Capabilities.limits name of each constraint type
CONSTRAINT_CAPABILITIES = {"CartesianSpeed": "cartesian_speed", "UserRows": "user_rows"}

RowFunction = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], Sequence[np.ndarray]]


@dataclass(frozen=True)
class CartesianSpeed:
    """‖v‖ ≤ ``limit`` for the linear velocity v of the origin of the pinocchio frame ``frame``.

    Parameters
    ----------
    frame : str
        A frame name of the robot's pinocchio model (``robot.model.frames``), e.g. ``"tool0"``.
    limit : float
        v_max > 0 [m/s].
    """

    frame: str
    limit: float

    kind = "ee-speed"

    def label(self, column: int = 0) -> str:
        """How a message names this limit."""
        return f"end-effector speed limit of frame {self.frame!r} ({self.limit:g} m/s)"


@dataclass(frozen=True)
class UserRows:
    """Rows lo ≤ F·a + G·b + H·√b ≤ hi at any path point, from a function of the path there.

    Parameters
    ----------
    function : callable
        ``function(s, q, dq, ddq)`` with s of shape (P,) and q, q′, q″ of shape (P, n) returns
        ``(F, G, lo, hi)`` or ``(F, G, H, lo, hi)``, each of shape (P, r) (r ≥ 1, the same at every call), the
        coefficients of a = s̈, b = ṡ² and √b at each point and the bounds (lo ≤ hi; one side may be ±inf,
        not both). It must be a pure function of the point: cvxtopp evaluates it at the constraint points and
        again at points inside the intervals (the certificate). An H ≠ 0 row is solved by the convex–concave
        iterations of viscous friction.
    name : str
        How messages and the channels name these rows.
    scale : float
        The rows are divided by it, so that the tolerances (a violation of 1e-6) are relative to it: the size
        of the limit, in the rows' units (e.g. τmax for a torque row).
    path_scale : float
        λ with s = λ·s̃ when the Problem's path coordinate s̃ is a rescaled one (set by
        :func:`cvxtopp.scaling.rescaled_problem`; 1 for the caller's own). The function is always called with
        the caller's s, q′, q″ and its rows are rescaled: F̃ = λF, G̃ = λ²G, H̃ = λH.
    """

    function: RowFunction
    name: str = "user"
    scale: float = 1.0
    path_scale: float = field(default=1.0, repr=False)

    kind = "user"

    def label(self, column: int = 0) -> str:
        """How a message names row ``column`` of these rows."""
        return f"user row {self.name!r}[{column}]"


Constraint = CartesianSpeed | UserRows


def check_constraints(constraints: object, robot: Robot) -> tuple[Constraint, ...]:
    """``constraints`` as a tuple, each checked against ``robot``; a bad entry is named by its index.

    Raises
    ------
    InvalidInputError
        Not a sequence of :class:`CartesianSpeed` / :class:`UserRows`; an unknown frame (the message lists the
        robot's frames); a limit or scale that is not finite and > 0; a function that is not callable.
    """
    if isinstance(constraints, (CartesianSpeed, UserRows)):
        constraints = (constraints,)
    if isinstance(constraints, (str, bytes)) or not isinstance(constraints, Sequence):
        raise InvalidInputError(
            "constraints", constraints, "must be a tuple of CartesianSpeed / UserRows (possibly empty)"
        )
    out: list[Constraint] = []
    for i, item in enumerate(constraints):
        where = f"constraints[{i}]"
        if isinstance(item, CartesianSpeed):
            names = [f.name for f in robot.model.frames]
            if not isinstance(item.frame, str) or item.frame not in names:
                raise InvalidInputError(
                    f"{where}.frame",
                    item.frame,
                    f"not a frame of robot {robot.name!r}; available: {', '.join(names)}",
                )
            real(f"{where}.limit", item.limit, positive=True)
        elif isinstance(item, UserRows):
            if not callable(item.function):
                raise InvalidInputError(
                    f"{where}.function", item.function, "must be callable as function(s, q, dq, ddq)"
                )
            if not isinstance(item.name, str) or not item.name:
                raise InvalidInputError(f"{where}.name", item.name, "must be a non-empty string")
            real(f"{where}.scale", item.scale, positive=True)
            real(f"{where}.path_scale", item.path_scale, positive=True)
        else:
            raise InvalidInputError(where, item, f"must be a CartesianSpeed or a UserRows, not {type(item).__name__}")
        out.append(item)
    return tuple(out)


def frame_speed(robot: Robot, frame: str, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """‖J_v(q)·dq‖ at each point: the linear speed of ``frame``'s origin per unit of ṡ, shape (P,).

    Parameters
    ----------
    robot : Robot
    frame : str
        A frame of ``robot.model``.
    q : ndarray, shape (P, n)
        Joint positions [rad or m].
    dq : ndarray, shape (P, n)
        A joint-space direction: q′(s) gives [m per path unit], q̇ gives [m/s].
    """
    model = robot.model
    fid = model.getFrameId(frame)
    q, dq = np.atleast_2d(q), np.atleast_2d(dq)
    tree = cached_tree(model) if HAVE_NUMBA else None
    if tree is not None:  # every joint 1-DoF revolute or prismatic: the compiled batch kinematics
        placed = model.frames[fid]
        v = frame_velocities(tree, int(placed.parentJoint), np.asarray(placed.placement.translation), q, dq)
    else:  # pinocchio, point by point
        data = model.createData()
        v = np.empty((q.shape[0], 3))
        for i in range(q.shape[0]):
            v[i] = pin.computeFrameJacobian(model, data, q[i], fid, pin.LOCAL_WORLD_ALIGNED)[:3] @ dq[i]
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def user_row_values(
    rows: UserRows, index: int, s: np.ndarray, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F, G, H, lo, hi) of ``rows`` at the points s (P,) with q, q′, q″ (P, n) of the Problem's path, divided by
    ``rows.scale`` and rescaled to the Problem's path coordinate; each of shape (P, r).

    Raises
    ------
    InvalidInputError
        Named ``constraints[index]``: the function raised, returned the wrong number or shape of arrays,
        NaN, lo > hi, or a row with both sides infinite.
    """
    lam = float(rows.path_scale)
    where = f"constraints[{index}]"
    s = np.asarray(s, dtype=float)
    try:
        raw = rows.function(lam * s, q, dq / lam, ddq / lam**2)
    except Exception as exc:  # the user's code: any failure is reported as this constraint's
        raise InvalidInputError(where, rows.name, f"the row function raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(raw, (tuple, list)) or len(raw) not in (4, 5):
        raise InvalidInputError(
            where, rows.name, "the row function must return (F, G, lo, hi) or (F, G, H, lo, hi) arrays"
        )
    names = ("F", "G", "lo", "hi") if len(raw) == 4 else ("F", "G", "H", "lo", "hi")
    P = s.shape[0]
    arrays: dict[str, np.ndarray] = {}
    for name, value in zip(names, raw, strict=True):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"{where}.{name}", rows.name, "must be an array of real numbers") from exc
        if arr.ndim == 1 and arr.shape[0] == P:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape[0] != P or arr.shape[1] < 1:
            raise InvalidInputError(
                f"{where}.{name}", rows.name, f"must have shape (P, r) = ({P}, r) for P={P} points, got {arr.shape}"
            )
        if np.isnan(arr).any() or (name not in ("lo", "hi") and not np.isfinite(arr).all()):
            k = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise InvalidInputError(
                f"{where}.{name}", rows.name, f"is NaN or inf at s={lam * s[k]:.6g} (only lo and hi may be ±inf)"
            )
        arrays[name] = arr
    shapes = {name: arr.shape for name, arr in arrays.items()}
    if len(set(shapes.values())) != 1:
        raise InvalidInputError(where, rows.name, f"F, G, (H), lo, hi must have one shape, got {shapes}")
    lo, hi = arrays["lo"], arrays["hi"]
    bad = np.argwhere((lo > hi) | (np.isinf(lo) & np.isinf(hi)))
    if bad.size:
        k, j = (int(v) for v in bad[0])
        raise InvalidInputError(
            f"{where}.lo",
            rows.name,
            f"row {j} at s={lam * s[k]:.6g}: need lo <= hi with at most one side infinite"
            f" (lo={lo[k, j]}, hi={hi[k, j]})",
        )
    H = arrays.get("H", np.zeros_like(arrays["F"]))
    scale = float(rows.scale)
    return arrays["F"] * lam / scale, arrays["G"] * lam**2 / scale, H * lam / scale, lo / scale, hi / scale


def constraint_excess(
    robot: Robot,
    constraints: Sequence[Constraint],
    s: np.ndarray,
    q: np.ndarray,
    dqs: np.ndarray,
    ddqs: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
) -> np.ndarray:
    """Relative excess of every row of ``constraints`` at M path points under a time law, shape (M, E).

    Parameters
    ----------
    robot : Robot
    constraints : sequence of CartesianSpeed / UserRows
        The Problem's; the columns are in the order of ``Problem.extra_columns``.
    s : ndarray, shape (M,)
    q, dqs, ddqs : ndarray, shape (M, n)
        q(s), q′(s), q″(s).
    a, b : ndarray, shape (M,)
        s̈ and ṡ² at the points.

    Returns
    -------
    ndarray, shape (M, E)
        ‖J_v(q)·q′√b‖/v_max − 1 for a frame speed; max(v − hi, lo − v) for a user row v = F·a + G·b + H·√b
        (divided by its scale). Negative: a margin.
    """
    root = np.sqrt(np.maximum(b, 0.0))
    out = []
    for i, item in enumerate(constraints):
        if isinstance(item, CartesianSpeed):
            out.append((frame_speed(robot, item.frame, q, dqs * root[:, None]) / item.limit - 1.0)[:, None])
            continue
        F, G, H, lo, hi = user_row_values(item, i, s, q, dqs, ddqs)
        value = F * a[:, None] + G * b[:, None] + H * root[:, None]
        out.append(np.maximum(value - hi, lo - value))
    return np.hstack(out) if out else np.zeros((s.shape[0], 0))
