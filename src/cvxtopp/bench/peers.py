"""The peers: toppra and copp-py solving our problems with their own code, for the bench and the oracle tests.

Peers (``external`` = True in the results) solve the same path, grid and limits as our formulations: toppra 0.6
(seidel stage solver, collocation or Interpolation; Pham & Pham 2018, https://github.com/hungpham2511/toppra) and
copp-py (``topp2_ra`` and ``copp2_socp``; its TOPP2 rows hold at both ends of each interval, a stricter
discretisation than our collocation, so its optimum is slightly longer). :func:`peer_result` returns a peer's
profile as a :class:`~cvxtopp.result.Result`, so the bench evaluates it with our metrics.

The toppra adapter (:func:`toppra_path`, :func:`torque_constraint`, :func:`seidel_duration`) shows our JointPath
and Robot through toppra's interfaces. toppra, copp-py and pinocchio are imported only inside the functions that
need them, so this module imports without the peers installed; :data:`PEERS` names the module each peer needs.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InfeasibleError, SolverError
from ..result import Profile, Result, Timings, profile_duration

if TYPE_CHECKING:
    import toppra

    from ..path import JointPath
    from ..problem import Problem
    from ..robot import Robot

__all__ = ["PEERS", "TOPPRA_SCHEMES", "peer_result", "seidel_duration", "toppra_path", "torque_constraint"]

#: peer name → (importable module, description)
PEERS = {
    "toppra": ("toppra", "toppra 0.6, seidel stage solver, collocation (Pham & Pham 2018)"),
    "toppra-interp": ("toppra", "toppra 0.6, seidel stage solver, Interpolation scheme (rows at both interval ends)"),
    "copp-topp2-ra": ("copp_py", "copp-py topp2_ra (reachability analysis; rows at both interval ends)"),
    "copp-copp2-socp": ("copp_py", "copp-py copp2_socp (Clarabel SOCP; rows at both interval ends)"),
}

#: our scheme → the name of toppra's ``DiscretizationType`` for it (the schemes toppra has)
TOPPRA_SCHEMES = {"collocation": "Collocation", "interpolation": "Interpolation"}


# ----------------------------------------------------------------------------- toppra adapter
def toppra_path(path: JointPath) -> toppra.interpolator.AbstractGeometricPath:
    """A toppra path that evaluates exactly our q(s), q′(s), q″(s) (no resampling, no re-interpolation).

    Parameters
    ----------
    path : JointPath
        Our path.

    Returns
    -------
    toppra.interpolator.AbstractGeometricPath
        A view of ``path`` (evaluations call ``path.evaluate``).
    """
    import toppra.interpolator

    class _Wrapped(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, ss, order=0):  # toppra's signature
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


def torque_constraint(
    robot: Robot, coulomb: np.ndarray | None = None, scheme: str = "collocation"
) -> toppra.constraint.JointTorqueConstraint:
    """toppra's torque constraint for ``robot`` (pinocchio RNEA callback) in our ``scheme``.

    Parameters
    ----------
    robot : Robot
        Supplies the pinocchio model and the torque limits.
    coulomb : numpy.ndarray, optional
        toppra's ``fs_coef`` (f_c·sign(q′), sign(0) = 0) per joint; zero by default.
    scheme : str
        ``"collocation"`` or ``"interpolation"`` (toppra's Interpolation: rows at both ends of each interval);
        see :data:`TOPPRA_SCHEMES`.

    Returns
    -------
    toppra.constraint.JointTorqueConstraint
    """
    import pinocchio as pin
    import toppra.constraint

    model, data = robot.model, robot.model.createData()

    def inv_dyn(q, v, a):  # toppra's callback
        return pin.rnea(model, data, np.asarray(q, float), np.asarray(v, float), np.asarray(a, float))

    return toppra.constraint.JointTorqueConstraint(
        inv_dyn,
        np.stack([robot.torque_lower, robot.torque_upper], axis=1),
        np.zeros(robot.dof) if coulomb is None else np.asarray(coulomb, dtype=float),
        discretization_scheme=getattr(toppra.constraint.DiscretizationType, TOPPRA_SCHEMES[scheme]),
    )


def seidel_duration(
    constraints: list, path: JointPath, grid: np.ndarray, sd_start: float = 0.0, sd_end: float = 0.0
) -> float:
    """toppra (seidel) on our grid; T by our formula Σ 2Δ/(√b_k + √b_{k+1}) on toppra's ṡ.

    Parameters
    ----------
    constraints : list
        toppra constraints (e.g. :func:`torque_constraint`).
    path : JointPath
        Our path (seen through :func:`toppra_path`).
    grid : numpy.ndarray
        The grid points s_0 < … < s_N.
    sd_start, sd_end : float
        ṡ at the ends [path units/s].

    Returns
    -------
    float
        The duration T [s].

    Raises
    ------
    InfeasibleError
        When toppra finds no parameterisation.
    """
    import toppra.algorithm

    instance = toppra.algorithm.TOPPRA(constraints, toppra_path(path), gridpoints=grid, solver_wrapper="seidel")
    instance.compute_parameterization(sd_start, sd_end)
    sd = instance.problem_data.sd_vec
    if sd is None:
        raise InfeasibleError(f"toppra: no parameterisation ({instance.problem_data.return_code})")
    return profile_duration(np.asarray(grid, dtype=float), np.asarray(sd, dtype=float) ** 2)


# ----------------------------------------------------------------------------- peer runs
def _peer_toppra(problem: Problem, scheme: str = "collocation") -> tuple[np.ndarray, str, float, float, int]:
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    robot = problem.robot
    t0 = time.perf_counter()
    cons = [torque_constraint(robot, scheme=scheme)]
    vel = robot.velocity_limits
    if np.isfinite(vel).any():
        v = np.where(np.isfinite(vel), vel, 1e6)
        cons.append(constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)))
    instance = algo.TOPPRA(cons, toppra_path(problem.path), gridpoints=problem.s, solver_wrapper="seidel")
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    _, sd, _ = instance.compute_parameterization(problem.sd_start, problem.sd_end)
    solve = time.perf_counter() - t1
    code = str(getattr(instance.problem_data, "return_code", "n/a"))
    if sd is None:
        raise InfeasibleError(f"toppra: no parameterisation ({code})")
    return np.asarray(sd, dtype=float) ** 2, code, build, solve, 0


def copp_robot(problem: Problem, dddq: np.ndarray | None = None):  # returns copp_py.Robot
    """copp-py's robot on ``problem``'s grid: q, q′, q″ (and q‴ when given, shape (N+1, n)) at the nodes, pinocchio
    RNEA as its inverse dynamics, our torque and finite velocity limits."""
    import copp_py as copp
    import pinocchio as pin

    robot = problem.robot
    model, data = robot.model, robot.model.createData()

    def inv_dyn(q, dq, ddq):
        return pin.rnea(model, data, np.asarray(q, float), np.asarray(dq, float), np.asarray(ddq, float))

    crobot = copp.Robot(robot.dof, inverse_dynamics=inv_dyn)
    crobot.append_s(problem.s)
    crobot.set_q(problem.nodes.q, problem.nodes.dq, problem.nodes.ddq, 0, dddq=dddq)
    crobot.add_torque_limits(robot.torque_upper, robot.torque_lower, start_idx_s=0)
    vel = robot.velocity_limits
    if np.isfinite(vel).any():
        v = np.where(np.isfinite(vel), vel, 1e6)
        crobot.add_velocity_limits(v, -v, start_idx_s=0)
    return crobot


def _peer_copp_ra(problem: Problem) -> tuple[np.ndarray, str, float, float, int]:
    import copp_py as copp

    t0 = time.perf_counter()
    crobot = copp_robot(problem)
    # unused-ignore: without copp_py installed there is nothing to ignore
    prob = copp.solver.topp2_ra.Problem(  # type: ignore[attr-defined, unused-ignore]  # stubs lack the re-export
        crobot.constraints, idx_s_interval=(0, problem.N), a_boundary=(problem.b_start, problem.b_end)
    )
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    b = np.asarray(copp.solver.topp2_ra.solve(prob), dtype=float)
    return b, "solved", build, time.perf_counter() - t1, 0


def _peer_copp_socp(problem: Problem) -> tuple[np.ndarray, str, float, float, int]:
    import copp_py as copp

    t0 = time.perf_counter()
    crobot = copp_robot(problem)
    # unused-ignore: without copp_py installed there is nothing to ignore
    prob = copp.solver.copp2_socp.Problem(  # type: ignore[attr-defined, unused-ignore]  # stubs lack the re-export
        crobot, [copp.objective.Time(1.0)], idx_s_interval=(0, problem.N), a_boundary=(problem.b_start, problem.b_end)
    )
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = copp.solver.copp2_socp.solve_expert(prob)
    solve = time.perf_counter() - t1
    status = str(res.solver_status).split(".")[-1]
    if res.a is None:
        raise SolverError("copp-copp2-socp", "clarabel", status, detail="no accepted profile")
    return np.asarray(res.a, dtype=float), status, build, solve, int(res.iterations)


#: peer name → its run: (b at the grid points, raw status, build time [s], solve time [s], iterations)
_PEER_FUNCS: dict[str, Callable[[Problem], tuple[np.ndarray, str, float, float, int]]] = {
    "toppra": _peer_toppra,
    "toppra-interp": lambda problem: _peer_toppra(problem, scheme="interpolation"),
    "copp-topp2-ra": _peer_copp_ra,
    "copp-copp2-socp": _peer_copp_socp,
}


def peer_result(problem: Problem, name: str) -> Result:
    """Run the installed peer ``name`` on ``problem``.

    Parameters
    ----------
    problem : Problem
        Our discretised problem (path, grid, limits, boundary velocities).
    name : str
        A key of :data:`PEERS`.

    Returns
    -------
    Result
        The peer's profile on ``problem``'s grid (b clipped at 0, the boundary values ours), solver
        ``"external"``, status ``inaccurate`` when the peer says "almost solved", else ``optimal``.

    Raises
    ------
    SolverError
        When the peer returns a b of the wrong shape or with non-finite values.
    InfeasibleError
        When toppra finds no parameterisation.
    """
    b, raw, build, solve, iters = _PEER_FUNCS[name](problem)
    if b.shape != problem.s.shape or not np.isfinite(b).all():
        raise SolverError(name, "external", raw, detail=f"returned b of shape {b.shape} with non-finite values")
    b = np.maximum(b, 0.0)
    b[0], b[-1] = problem.b_start, problem.b_end
    return Result(
        problem=problem,
        profile=Profile.from_b(problem.s, b),
        method=name,
        solver="external",
        status="inaccurate" if raw.lower() in ("almostsolved", "almost_solved") else "optimal",
        solver_status=raw,
        timings=Timings(coefficients_s=0.0, build_s=build, solve_s=solve),
        iterations=iters,
    )
