"""copp-py's ``copp3_socp`` (jerk-limited time-optimal parameterisation) on our problems: the oracle of ``jerk-scp``.

copp-py's third-order solvers use the same time law as :mod:`cvxtopp.jerk_law` (ṡ² and s̈ at the nodes, s̈
linear in s, constant-s⃛ end blocks, ``num_stationary_max=1``; copp-py calls ṡ² ``a`` and s̈ ``b``). Their jerk
rows hold at the nodes, on both sides, linearised around a given ṡ² profile; torque rows hold at the nodes.
One ``copp3_socp`` solve is one linearisation, so :func:`copp3_jerk` iterates it as copp-py's documentation
recommends: the first linearisation at ``topp2_ra``'s profile, then at the previous third-order profile with
``b_linearization`` (adaptive), until the duration (copp-py's own ``s_to_t_topp3``) changes by ≤ ``tol``.
copp-py is imported inside the function, so this module imports without it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolverError
from .peers import copp_robot

if TYPE_CHECKING:
    from ..problem import Problem

__all__ = ["Copp3Run", "copp3_jerk"]


@dataclass(frozen=True)
class Copp3Run:
    """One iterated ``copp3_socp`` run.

    Attributes
    ----------
    duration : float
        copp-py's duration of its last profile [s].
    history : tuple of float
        The duration after each ``copp3_socp`` solve [s].
    iterations : int
        Clarabel iterations summed over the solves.
    seconds : float
        Wall time of the whole run (robot, ``topp2_ra``, every solve) [s].
    b, sdd : ndarray, shape (N+1,)
        The last profile: ṡ² and s̈ at the nodes.
    """

    duration: float
    history: tuple[float, ...]
    iterations: int
    seconds: float
    b: np.ndarray
    sdd: np.ndarray


def copp3_jerk(problem: Problem, jerk_limits: np.ndarray, tol: float = 1e-7, max_solves: int = 30) -> Copp3Run:
    """Iterate copp-py's ``copp3_socp`` (time objective) on ``problem``'s grid, torque and jerk limits.

    Parameters
    ----------
    problem : Problem
        Rest to rest; its robot's torque (and finite velocity) limits and its path's q′, q″, q‴ at the grid.
    jerk_limits : ndarray, shape (n,)
        [rad/s³].
    tol : float
        Stop when the duration changes by ≤ this, relative.
    max_solves : int
        At most this many ``copp3_socp`` solves.

    Raises
    ------
    SolverError
        When a solve ends without an accepted profile.
    """
    import copp_py as copp

    t0 = time.perf_counter()
    s = problem.s
    crobot = copp_robot(problem, dddq=problem.path.dddq(s))
    lim = np.asarray(jerk_limits, dtype=float)
    crobot.add_jerk_limits(lim, -lim, start_idx_s=0)
    # unused-ignore: without copp_py installed there is nothing to ignore
    first = copp.solver.topp2_ra.Problem(  # type: ignore[attr-defined, unused-ignore]  # stubs lack the re-export
        crobot.constraints, idx_s_interval=(0, problem.N), a_boundary=(0.0, 0.0)
    )
    a_lin, b_lin = np.asarray(copp.solver.topp2_ra.solve(first), dtype=float), None
    history: list[float] = []
    iterations = 0
    profile = None
    for _ in range(max_solves):
        prob = copp.solver.copp3_socp.Problem(  # type: ignore[attr-defined, unused-ignore]  # stubs lack the re-export
            crobot,
            [copp.objective.Time(1.0)],
            a_lin,
            idx_s_start=0,
            a_boundary=(0.0, 0.0),
            b_boundary=(0.0, 0.0),
            num_stationary_max=1,
            b_linearization=b_lin,
        )
        res = copp.solver.copp3_socp.solve_expert(prob)  # type: ignore[attr-defined, unused-ignore]
        iterations += int(res.iterations)
        if res.profile is None:
            raise SolverError("copp-copp3-socp", "clarabel", str(res.solver_status), detail="no accepted profile")
        profile = res.profile
        history.append(float(copp.interpolation.s_to_t_topp3(s, profile)[0]))
        a_lin, b_lin = np.asarray(profile.a, dtype=float), np.asarray(profile.b, dtype=float)
        if len(history) > 1 and abs(history[-1] - history[-2]) <= tol * history[-2]:
            break
    return Copp3Run(
        duration=history[-1],
        history=tuple(history),
        iterations=iterations,
        seconds=time.perf_counter() - t0,
        b=a_lin,
        sdd=np.asarray(b_lin, dtype=float),
    )
