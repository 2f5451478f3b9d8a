"""Optional numba compilation (``pip install cvxtopp[fast]``): :func:`jit` compiles where numba is installed.

Without numba the decorated functions run as plain Python, with the same results.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["HAVE_NUMBA", "jit"]

try:  # optional compiled kernels
    from numba import njit as _njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False


def jit(fn: Callable) -> Callable:
    """``fn`` compiled by numba (cached, no GIL) when numba is installed, else ``fn`` itself."""
    if HAVE_NUMBA:
        return _njit(cache=True, nogil=True)(fn)
    return fn  # pragma: no cover
