"""Our JointPath seen through toppra's geometric-path interface, for the peer runs and the oracle tests.

toppra (Pham & Pham 2018, https://github.com/hungpham2511/toppra) is an optional peer; import this module only
where toppra is installed.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint

from ..errors import InfeasibleError
from ..path import JointPath
from ..result import profile_duration
from ..robot import Robot

__all__ = ["toppra_path", "torque_constraint", "seidel_duration", "TOPPRA_SCHEMES"]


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


#: toppra's discretisation for each of our schemes that it has
TOPPRA_SCHEMES = {
    "collocation": toppra.constraint.DiscretizationType.Collocation,
    "interpolation": toppra.constraint.DiscretizationType.Interpolation,
}


def torque_constraint(
    robot: Robot, coulomb: np.ndarray | None = None, scheme: str = "collocation"
) -> toppra.constraint.JointTorqueConstraint:
    """toppra's torque constraint for ``robot`` (pinocchio RNEA callback) in our ``scheme``.

    ``coulomb`` is toppra's ``fs_coef`` (f_c·sign(q′), sign(0) = 0); zero by default. ``scheme`` is
    ``"collocation"`` or ``"interpolation"`` (toppra's Interpolation: rows at both ends of each interval).
    """
    model, data = robot.model, robot.model.createData()

    def inv_dyn(q, v, a):  # noqa: ANN001, ANN202 - toppra's callback
        return pin.rnea(model, data, np.asarray(q, float), np.asarray(v, float), np.asarray(a, float))

    return toppra.constraint.JointTorqueConstraint(
        inv_dyn,
        np.stack([robot.torque_lower, robot.torque_upper], axis=1),
        np.zeros(robot.dof) if coulomb is None else np.asarray(coulomb, dtype=float),
        discretization_scheme=TOPPRA_SCHEMES[scheme],
    )


def seidel_duration(
    constraints: list, path: JointPath, grid: np.ndarray, sd_start: float = 0.0, sd_end: float = 0.0
) -> float:
    """toppra (seidel) on our grid; T by our formula Σ 2Δ/(√b_k + √b_{k+1}) on toppra's ṡ [s]."""
    instance = toppra.algorithm.TOPPRA(constraints, toppra_path(path), gridpoints=grid, solver_wrapper="seidel")
    instance.compute_parameterization(sd_start, sd_end)
    sd = instance.problem_data.sd_vec
    if sd is None:
        raise InfeasibleError(f"toppra: no parameterisation ({instance.problem_data.return_code})")
    return profile_duration(np.asarray(grid, dtype=float), np.asarray(sd, dtype=float) ** 2)
