"""Our JointPath seen through toppra's geometric-path interface, for the peer runs and the oracle tests.

toppra (Pham & Pham 2018, https://github.com/hungpham2511/toppra) is an optional peer; import this module only
where toppra is installed.
"""

from __future__ import annotations

import numpy as np
import toppra

from ..path import JointPath

__all__ = ["toppra_path"]


def toppra_path(path: JointPath) -> toppra.interpolator.AbstractGeometricPath:
    """A toppra path that evaluates exactly our q(s), q′(s), q″(s) (no resampling, no re-interpolation)."""

    class _Wrapped(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, ss, order=0):  # noqa: ANN001, ANN204 - toppra's signature
            scalar = np.ndim(ss) == 0
            out = path.evaluate(np.atleast_1d(np.asarray(ss, dtype=float)), order)
            return out[0] if scalar else out

        @property
        def dof(self) -> int:
            return path.dof

        @property
        def path_interval(self) -> np.ndarray:
            return np.array([path.s_start, path.s_end])

        @property
        def waypoints(self) -> np.ndarray:
            return np.zeros((0, path.dof))

    return _Wrapped()
