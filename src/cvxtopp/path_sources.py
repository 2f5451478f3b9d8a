"""Paths from anywhere: q(s), q′(s), q″(s) given as vectorised callables, or as a toppra geometric path.

:class:`CheckedEvaluator` turns three callables into the ``evaluate(s, order)`` of a
:class:`~cvxtopp.path.JointPath` and checks every output: shape (P, n) for s of shape (P,), finite values,
each error naming the callable and the s. :func:`toppra_source` reads an object with toppra's path protocol
(``path(s, order)``, ``path_interval``, optionally ``dof`` and ``waypoints``; Pham & Pham 2018,
https://github.com/hungpham2511/toppra), so that a toppra user's path goes in unchanged; a toppra
``SplineInterpolator``'s interior waypoints become the path's breakpoints (where q″ has kinks).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError

__all__ = [
    "CheckedEvaluator",
    "ToppraSource",
    "checked_breakpoints",
    "checked_evaluator",
    "path_range",
    "toppra_source",
]

PathFunction = Callable[[np.ndarray], object]
#: the names of the three derivatives in errors, by order
LABELS = ("q", "dq", "ddq")


class CheckedEvaluator:
    """``evaluate(s, order)`` from three vectorised callables, every output checked.

    Parameters
    ----------
    functions : tuple of 3 callables
        q, q′, q″: each maps s of shape (P,) [path units] to an array of shape (P, n) [rad, rad per path unit,
        rad per path unit²].
    dof : int
        n.
    source : str
        How the callables are called, for errors (``"q(s)"`` style: ``"{label}(s)"`` with the label q, dq, ddq).
    flat_single : bool
        Accept shape (P,) when n = 1 (toppra's one-joint splines return it).
    """

    def __init__(self, functions: tuple[PathFunction, PathFunction, PathFunction], dof: int, source: str,
                 flat_single: bool = False) -> None:  # fmt: skip
        self.functions = functions
        self.dof = dof
        self.source = source
        self.flat_single = flat_single

    def __call__(self, s: np.ndarray, order: int) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(s, dtype=float))
        return checked_output(self.functions[order], arr, order, self.dof, self.source, self.flat_single)


def checked_output(
    function: PathFunction, s: np.ndarray, order: int, dof: int | None, source: str, flat_single: bool
) -> np.ndarray:
    """``function(s)`` as a float array of shape (P, n), or an :class:`InvalidInputError` naming the callable.

    ``dof`` None accepts any n ≥ 1 (the first evaluation, which finds n).
    """
    label = LABELS[order]
    call = source.format(label=label, order=order)
    try:
        out = np.asarray(function(s), dtype=float)
    except Exception as exc:  # a user's function: whatever it raises is a bad input, named by its field
        raise InvalidInputError(
            label, call, f"raised {type(exc).__name__} for s of shape {s.shape} (must be vectorised): {exc}"
        ) from exc
    if flat_single and out.shape == s.shape and dof in (None, 1):
        out = out.reshape(-1, 1)
    if out.ndim != 2 or out.shape[0] != s.shape[0] or out.shape[1] < 1 or (dof is not None and out.shape[1] != dof):
        want = f"({s.shape[0]}, {'n' if dof is None else dof})"
        raise InvalidInputError(
            label, out.shape, f"{call} must return shape (P, n) for s of shape (P,): need {want}, got {out.shape}"
        )
    bad = np.argwhere(~np.isfinite(out))
    if bad.size:
        p, j = (int(v) for v in bad[0])
        raise InvalidInputError(label, float(out[p, j]), f"{call} is not finite at s={s[p]:.9g} (joint {j + 1})")
    return out


def path_range(value: object, field: str) -> tuple[float, float]:
    """(s_start, s_end) from a pair of finite real numbers with s_end > s_start."""
    try:
        pair = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError(field, value, "must be a pair (s_start, s_end) of numbers") from None
    if pair.shape != (2,) or isinstance(value, (str, bytes)):
        raise InvalidInputError(field, value, "must be a pair (s_start, s_end) of numbers")
    if not np.isfinite(pair).all() or not pair[1] > pair[0]:
        raise InvalidInputError(field, pair.tolist(), "must be finite with s_end > s_start")
    return float(pair[0]), float(pair[1])


def checked_breakpoints(value: object, s_start: float, s_end: float) -> np.ndarray:
    """Sorted distinct breakpoints strictly inside (s_start, s_end), shape (B,); the ends are dropped."""
    try:
        points = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError("breakpoints", value, "must be a sequence of path coordinates") from None
    if not np.isfinite(points).all():
        raise InvalidInputError("breakpoints", points.tolist(), "must be finite")
    outside = points[(points < s_start) | (points > s_end)]
    if outside.size:
        raise InvalidInputError("breakpoints", float(outside[0]), f"outside the path range [{s_start}, {s_end}]")
    return np.unique(points[(points > s_start) & (points < s_end)])


@dataclass(frozen=True, eq=False)
class ToppraSource:
    """What a toppra-protocol path gives a JointPath.

    Attributes
    ----------
    evaluate : CheckedEvaluator
        ``path(s, order)`` for order 0, 1, 2, checked.
    s_start, s_end : float
        ``path.path_interval``.
    dof : int
        ``path.dof`` when the object has it, else the width of ``path(s, 0)``.
    breakpoints : ndarray, shape (B,)
        The interior path positions of ``path.waypoints`` when that is toppra's (positions, values) pair; empty
        otherwise.
    """

    evaluate: CheckedEvaluator
    s_start: float
    s_end: float
    dof: int
    breakpoints: np.ndarray


def toppra_source(path: object) -> ToppraSource:
    """Read an object with toppra's path protocol (see the module docstring)."""
    if not callable(path):
        raise InvalidInputError("path", type(path).__name__, "must be callable as path(s, order) (toppra's protocol)")
    try:
        interval = path.path_interval  # type: ignore[attr-defined]  # the protocol's attribute, checked here
    except (AttributeError, NotImplementedError):
        raise InvalidInputError(
            "path", type(path).__name__, "has no path_interval: not a toppra path (need path(s, order), path_interval)"
        ) from None
    s_start, s_end = path_range(interval, "path_interval")
    declared = _declared_dof(path)

    def order_k(k: int) -> PathFunction:
        return lambda s: path(s, k)

    functions = (order_k(0), order_k(1), order_k(2))
    source = f"{type(path).__name__}(s, order={{order}})"
    evaluate = checked_evaluator(functions, s_start, s_end, source, flat_single=True, dof=declared)
    return ToppraSource(evaluate, s_start, s_end, evaluate.dof, _waypoint_positions(path, s_start, s_end))


def checked_evaluator(
    functions: tuple[PathFunction, PathFunction, PathFunction],
    s_start: float,
    s_end: float,
    source: str,
    flat_single: bool = False,
    dof: int | None = None,
) -> CheckedEvaluator:
    """The :class:`CheckedEvaluator` of ``functions``, with n found (or ``dof`` checked) and all three orders
    tried at s_start, the middle and s_end, so that a wrong callable fails here rather than inside a solve."""
    for label, function in zip(LABELS, functions, strict=True):
        if not callable(function):
            raise InvalidInputError(label, function, "must be a callable of s (shape (P,)) returning shape (P, n)")
    probe = np.linspace(s_start, s_end, 3)
    n = checked_output(functions[0], probe, 0, dof, source, flat_single).shape[1]
    evaluate = CheckedEvaluator(functions, n, source, flat_single)
    for order in (1, 2):
        evaluate(probe, order)
    return evaluate


def _declared_dof(path: object) -> int | None:
    """``path.dof`` as an int ≥ 1, or None when the object does not say (toppra's base class raises)."""
    try:
        dof = path.dof  # type: ignore[attr-defined]  # optional in the protocol
    except (AttributeError, NotImplementedError):
        return None
    if isinstance(dof, (bool, np.bool_)) or not isinstance(dof, numbers.Integral) or dof < 1:
        raise InvalidInputError("dof", dof, "the path's dof must be an integer >= 1")
    return int(dof)


def _waypoint_positions(path: object, s_start: float, s_end: float) -> np.ndarray:
    """Interior positions of toppra's ``waypoints`` = (positions (W,), values (W, n)), else empty."""
    try:
        waypoints = path.waypoints  # type: ignore[attr-defined]  # optional in the protocol
    except (AttributeError, NotImplementedError):
        return np.zeros(0)
    if not isinstance(waypoints, Sequence) or isinstance(waypoints, str) or len(waypoints) != 2:
        return np.zeros(0)
    positions = np.asarray(waypoints[0], dtype=float)
    if positions.ndim != 1 or not np.isfinite(positions).all():
        return np.zeros(0)
    return checked_breakpoints(positions, s_start, s_end)
