"""numba compilation (a core dependency): :func:`jit` compiles where numba is installed.

Without numba the decorated functions run as plain Python, with the same results.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["HAVE_NUMBA", "THREADS", "jit", "jit_parallel", "prange"]

try:  # optional compiled kernels
    from numba import config as _config
    from numba import njit as _njit
    from numba import prange

    HAVE_NUMBA = True
    #: threads a parallel kernel uses (numba's, i.e. the cores unless NUMBA_NUM_THREADS says otherwise)
    THREADS = int(_config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]  # numba.config sets NUMBA_* at import
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False
    THREADS = 1
    prange = range  # type: ignore[misc]  # range stands in for numba's prange class


def jit(fn: Callable) -> Callable:
    """``fn`` compiled by numba (cached, no GIL) when numba is installed, else ``fn`` itself."""
    if HAVE_NUMBA:
        return _njit(cache=True, nogil=True)(fn)
    return fn  # pragma: no cover


def jit_parallel(fn: Callable) -> Callable:
    """:func:`jit` with numba's ``parallel=True`` (``prange`` loops run on every core)."""
    if HAVE_NUMBA:
        return _njit(cache=True, nogil=True, parallel=True)(fn)
    return fn  # pragma: no cover
