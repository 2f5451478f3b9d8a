"""Cubic interpolating splines through waypoints, and their evaluation with derivatives.

The spline through (x_k, y_k), k = 0…m, is written piecewise in the Hermite form of de Boor (2001, *A Practical
Guide to Splines*, ch. IV): on [x_k, x_{k+1}] with d = s − x_k, Δ_k = x_{k+1} − x_k and slope
δ_k = (y_{k+1} − y_k)/Δ_k,

    y(s) = c3 + c2·d + c1·d² + c0·d³,   c3 = y_k,  c2 = σ_k,  c1 = (3δ_k − 2σ_k − σ_{k+1})/Δ_k,
                                         c0 = (σ_k + σ_{k+1} − 2δ_k)/Δ_k²,

where the knot slopes σ solve the tridiagonal system of C² continuity,
Δ_k σ_{k−1} + 2(Δ_{k−1} + Δ_k) σ_k + Δ_{k−1} σ_{k+1} = 3(Δ_k δ_{k−1} + Δ_{k−1} δ_k), closed by one of

* ``not-a-knot`` (four or more points): the third derivative is continuous at x_1 and x_{m−1};
* ``natural`` (two or three points): y″ = 0 at both ends.

The not-a-knot end rows are used to eliminate, as in de Boor's CUBSPL, so the system is solved by forward
elimination and back substitution without pivoting, O(m) for every column at once. The spline equals scipy's
``CubicSpline(x, y, bc_type=…)`` to rounding (a test compares them); it is written here so that loading a path
needs neither ``scipy.interpolate`` nor the modules it imports.
"""

from __future__ import annotations

import numpy as np

from .compiled import jit

__all__ = ["SplineEvaluator", "cubic_coefficients"]


def _slopes(x: np.ndarray, y: np.ndarray, bc: str) -> np.ndarray:
    """Knot slopes σ, shape (m + 1, n), of the cubic spline through (x, y) with ends ``bc``."""
    h = np.diff(x)[:, None]
    delta = np.diff(y, axis=0) / h
    W = x.shape[0]  # three or more
    # rows k = 0…m of the tridiagonal system: lower[k]·σ_{k−1} + diag[k]·σ_k + upper[k]·σ_{k+1} = rhs[k]
    n = y.shape[1]
    lower, diag, upper = np.zeros((W, 1)), np.zeros((W, 1)), np.zeros((W, 1))
    rhs = np.zeros((W, n))
    lower[1:-1], diag[1:-1], upper[1:-1] = h[1:], 2.0 * (h[:-1] + h[1:]), h[:-1]
    rhs[1:-1] = 3.0 * (h[1:] * delta[:-1] + h[:-1] * delta[1:])
    if bc == "natural":
        diag[0], upper[0], rhs[0] = 2.0, 1.0, 3.0 * delta[0]
        lower[-1], diag[-1], rhs[-1] = 1.0, 2.0, 3.0 * delta[-1]
    else:  # not-a-knot, in the form that keeps the elimination free of pivoting (de Boor's CUBSPL)
        h0, h1 = h[0], h[1]
        diag[0], upper[0] = h1, h0 + h1
        rhs[0] = ((h0 + 2.0 * (h0 + h1)) * h1 * delta[0] + h0**2 * delta[1]) / (h0 + h1)
        hl, hp = h[-1], h[-2]
        lower[-1], diag[-1] = hl + hp, hp
        rhs[-1] = (hl**2 * delta[-2] + (2.0 * (hp + hl) + hl) * hp * delta[-1]) / (hp + hl)
    # forward elimination, then back substitution
    diag, rhs = diag.copy(), rhs.copy()
    for k in range(1, W):
        factor = lower[k] / diag[k - 1]
        diag[k] = diag[k] - factor * upper[k - 1]
        rhs[k] = rhs[k] - factor * rhs[k - 1]
    sigma = np.empty((W, n))
    sigma[-1] = rhs[-1] / diag[-1]
    for k in range(W - 2, -1, -1):
        sigma[k] = (rhs[k] - upper[k] * sigma[k + 1]) / diag[k]
    return sigma


def cubic_coefficients(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The coefficients of the cubic spline through (x, y): not-a-knot ends for four or more points, natural
    ends for two or three (a straight line through two).

    Parameters
    ----------
    x : ndarray, shape (W,)
        Strictly increasing knots [path units].
    y : ndarray, shape (W, n)
        Values at the knots.

    Returns
    -------
    ndarray, shape (4, W − 1, n)
        ``c[i, k]`` multiplies (s − x_k)^(3 − i) on piece k (scipy's ``PPoly`` layout); non-finite where the
        data overflow double precision (the caller checks).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    with np.errstate(all="ignore"):
        h = np.diff(x)[:, None]
        delta = np.diff(y, axis=0) / h
        # two points: the straight line, exactly
        sigma = (
            np.vstack([delta, delta])
            if x.shape[0] == 2
            else _slopes(x, y, "not-a-knot" if x.shape[0] >= 4 else "natural")
        )
        t = (sigma[:-1] + sigma[1:] - 2.0 * delta) / h
        c = np.empty((4, x.shape[0] - 1, y.shape[1]))
        c[0] = t / h
        c[1] = (delta - sigma[:-1]) / h - t
        c[2] = sigma[:-1]
        c[3] = y[:-1]
    return c


class SplineEvaluator:
    """``evaluate(s, order)`` (order 0…3) of a piecewise cubic, extrapolating its end pieces, with :meth:`all`
    giving q, q′ and q″ from one interval search and one pass per point.

    Parameters
    ----------
    x : ndarray, shape (W,)
        Knots.
    c : ndarray, shape (4, W − 1, n)
        Coefficients, as :func:`cubic_coefficients` returns them.
    """

    def __init__(self, x: np.ndarray, c: np.ndarray) -> None:
        self._x = np.ascontiguousarray(x, dtype=float)
        self._c = np.ascontiguousarray(c, dtype=float)

    def _piece(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self._x, s, side="right") - 1, 0, self._x.shape[0] - 2)

    def __call__(self, s: np.ndarray, order: int) -> np.ndarray:
        """The ``order``-th derivative at ``s`` (P,), shape (P, n); the same sums as :meth:`all`."""
        s = np.asarray(s, dtype=float).reshape(-1)
        k = self._piece(s)
        d = (s - self._x[k])[:, None]
        c0, c1, c2, c3 = (self._c[i, k] for i in range(4))
        if order == 0:
            return c3 + c2 * d + c1 * (d * d) + c0 * (d * d * d)
        if order == 1:
            return c2 + (2.0 * c1) * d + (3.0 * c0) * (d * d)
        if order == 2:
            return 2.0 * c1 + (6.0 * c0) * d
        if order == 3:
            return 6.0 * c0
        raise ValueError(f"order must be 0, 1, 2 or 3, not {order}")

    def all(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q′, q″) at ``s`` (P,), each (P, n)."""
        k = self._piece(s)
        n = self._c.shape[2]
        q, dq, ddq = (np.empty((s.shape[0], n)) for _ in range(3))
        _cubic_all(self._x, self._c, s, k, q, dq, ddq)
        return q, dq, ddq


@jit
def _cubic_all(x, c, s, piece, q, dq, ddq):
    """A cubic piecewise polynomial and its first two derivatives, summed by ascending powers of (s − x_k), as
    :meth:`SplineEvaluator.__call__` sums them (the derivatives' coefficients 3c₀, 2c₁, c₂ and 6c₀, 2c₁)."""
    for p in range(s.shape[0]):
        k = piece[p]
        d = s[p] - x[k]
        d2 = d * d
        d3 = d2 * d
        for j in range(c.shape[2]):
            c0, c1, c2, c3 = c[0, k, j], c[1, k, j], c[2, k, j], c[3, k, j]
            q[p, j] = c3 + c2 * d + c1 * d2 + c0 * d3
            dq[p, j] = c2 + (2.0 * c1) * d + (3.0 * c0) * d2
            ddq[p, j] = 2.0 * c1 + (6.0 * c0) * d
