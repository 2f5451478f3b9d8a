"""The convex–concave loop for viscous friction, shared by socp, toppra-lp and the smoother's local re-solves.

A row lo ≤ L(a, b) + H·√b̂ ≤ hi is convex on one side and concave on the other. Each iterate replaces √ on
the concave side by its tangent at the previous iterate's b̄, which lies above √, so every iterate meets the
true rows, and the previous iterate is feasible for the next program: in exact arithmetic the duration never
rises (the convex–concave procedure, Lipp & Boyd, "Variations and extension of the convex–concave procedure",
Optim. Eng. 2016). :func:`convex_concave` runs the iterates and stops when

* the duration changes by at most ``tol`` (relative) against the best iterate so far, or
* it rises (the solver's accuracy floor: a rise cannot happen in exact arithmetic), or
* a later iterate fails (numerically, at near-zero speeds), or
* ``max_iter`` iterates have run,

and returns the shortest feasible iterate. When the first linearisation point admits no profile (heavy
friction: the tangent exceeds √ by √b̄/2 at b = 0), the point is lowered, b̄ ← b̄/``shrink``, at most
``lowerings`` times. The callers start from a point no higher than :func:`viscous_cap`, where the tangent leaves
standing still admissible however large the friction.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Generic, TypeVar

import numpy as np

from ..errors import InfeasibleError, SolverError

if TYPE_CHECKING:
    from ..problem import ConstraintRows

log = logging.getLogger(__name__)

__all__ = ["Iterate", "CcpOutcome", "convex_concave", "viscous_cap"]

T = TypeVar("T")


def viscous_cap(rows: ConstraintRows, N: int) -> np.ndarray:
    """The largest first linearisation point at which the tangent rows still admit standing still, per node.

    At rest (a = 0, b̂ → 0) the tangent of √ at c puts H·√c/2 into a row; with c ≤ (hi/H)² (H > 0) or
    c ≤ (lo/H)² (H < 0) that is at most half the row's room hi (or lo), which the rest of the row needs when
    the viscous friction dominates. Each interval's cap applies to both of its nodes.

    Parameters
    ----------
    rows : ConstraintRows
        The problem's rows, shape (N, r).
    N : int
        Number of intervals.

    Returns
    -------
    ndarray, shape (N+1,)
        The cap on b̄ at the grid nodes [(path units/s)²]; inf where no viscous row is admissible at rest.
    """
    H = rows.H
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.where((H > 0) & (rows.hi > 0), rows.hi / np.where(H > 0, H, 1.0), np.inf)
        root = np.minimum(root, np.where((H < 0) & (rows.lo < 0), rows.lo / np.where(H < 0, H, 1.0), np.inf))
    per_interval = (root**2).min(axis=1, initial=np.inf)
    cap = np.full(N + 1, np.inf)
    cap[:-1] = per_interval
    cap[1:] = np.minimum(cap[1:], per_interval)
    return cap


@dataclass(frozen=True)
class Iterate(Generic[T]):
    """One convex program solved around a linearisation point.

    Attributes
    ----------
    value : object
        What the caller needs back (a profile, a pass, b).
    duration : float
        Its duration T [s].
    point : ndarray
        The next linearisation point b̄ it gives, shape (N+1,).
    feasible : bool
        It meets the true rows (an iterate that does not is recorded in the history but never returned).
    """

    value: T
    duration: float
    point: np.ndarray
    feasible: bool = True


@dataclass(frozen=True)
class CcpOutcome(Generic[T]):
    """What :func:`convex_concave` ends with.

    Attributes
    ----------
    best : Iterate or None
        The shortest feasible iterate (None when none was feasible).
    history : tuple of float
        Every iterate's duration [s], in order.
    stop : str
        ``"converged"``, ``"rose"``, ``"failed"`` (a later iterate failed) or ``"cap"``.
    notes : tuple of str
        One line per lowering of the first point, discarded iterate and unusual stop.
    lowered : int
        How often the first linearisation point was lowered.
    lowered_at : tuple of int
        For each lowering, the stage the :class:`~cvxtopp.errors.InfeasibleError` named (-1: none).
    discarded : tuple of int
        The iterates (numbered from 1, as in ``history``) that violate the true rows.
    """

    best: Iterate[T] | None
    history: tuple[float, ...]
    stop: str
    notes: tuple[str, ...]
    lowered: int
    lowered_at: tuple[int, ...] = ()
    discarded: tuple[int, ...] = ()


def convex_concave(
    start: np.ndarray,
    step: Callable[[np.ndarray], Iterate[T]],
    *,
    tol: float,
    max_iter: int,
    lowerings: int = 4,
    shrink: float = 4.0,
    what: str = "friction iteration",
    warn: bool = True,
) -> CcpOutcome[T]:
    """Run convex–concave iterates from the linearisation point ``start`` (see the module docstring).

    Parameters
    ----------
    start : ndarray, shape (N+1,)
        The first linearisation point b̄ [(path units/s)²] (e.g. the optimum without viscous friction).
    step : callable
        ``step(b̄) -> Iterate``: solve the program linearised at b̄; raises
        :class:`~cvxtopp.errors.InfeasibleError` or :class:`~cvxtopp.errors.SolverError` when it fails.
    tol : float
        Stop when |T − T_best| ≤ tol·T.
    max_iter : int
        At most this many iterates.
    lowerings : int
        How often an infeasible first point may be lowered before the failure is raised.
    shrink : float
        The lowering factor, b̄ ← b̄/shrink.
    what : str
        The iterate's name in the notes ("friction iteration", "friction pass").
    warn : bool
        Log a cap, a failure or a discarded iterate as a warning (else as info).

    Returns
    -------
    CcpOutcome

    Raises
    ------
    InfeasibleError, SolverError
        When the first iterate fails even after ``lowerings`` lowerings (a SolverError at once).
    """
    notes: list[str] = []
    loud = log.warning if warn else log.info
    point = np.asarray(start, dtype=float)
    lowered = 0
    lowered_at: list[int] = []
    discarded: list[int] = []
    while True:
        try:
            current = step(point)
            break
        except InfeasibleError as exc:
            if lowered == lowerings:
                raise
            lowered += 1
            lowered_at.append(exc.index)
            point = point / shrink
            where = f" (stage {exc.index})" if exc.index >= 0 else ""
            notes.append(f"first {what}: the linearised problem is infeasible{where}; linearisation point ÷{shrink:g}")
            log.info(notes[-1])
    history: list[float] = []
    best: Iterate[T] | None = None
    stop = "cap"
    while True:
        T_now = current.duration
        history.append(T_now)
        if not current.feasible:
            discarded.append(len(history))
            notes.append(f"{what} {len(history)} violates the true rows; discarded")
            loud(notes[-1])
        previous = best.duration if best is not None else np.inf
        if current.feasible and T_now < previous:
            best = current
        if len(history) >= 2 and np.isfinite(previous):
            change = T_now - previous
            if abs(change) <= tol * T_now:
                stop = "converged"
                break
            if change > 0:
                stop = "rose"
                notes.append(
                    f"the {what} loop stopped at the solver's accuracy: T rose by {change / T_now:.2g}·T at {what}"
                    f" {len(history)}; the best iterate is returned"
                )
                log.info(notes[-1])
                break
        if len(history) >= max_iter:
            notes.append(f"the {what} loop hit the cap ({max_iter}) before |ΔT| ≤ {tol:g}·T")
            loud(notes[-1])
            break
        try:
            current = step(current.point)
        except (InfeasibleError, SolverError) as exc:
            stop = "failed"
            notes.append(f"{what} {len(history) + 1} failed ({exc}); the best iterate is returned")
            loud(notes[-1])
            break
    return CcpOutcome(
        best=best,
        history=tuple(history),
        stop=stop,
        notes=tuple(notes),
        lowered=lowered,
        lowered_at=tuple(lowered_at),
        discarded=tuple(discarded),
    )
