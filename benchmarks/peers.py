"""Peer benchmark: cvxtopp's socp / toppra-lp (CVXPY+Clarabel) / toppra-lp (exact) against toppra and copp-py.

One process, one robot, one path, one grid and the same torque limits for every tool; end to end (each tool
computes its own path-projected dynamics from the same q(s), then builds and solves); best of ``--repeats``
runs (default 5) per tool and grid, taken round-robin (each round runs every tool at every grid once), so a
slow phase of the machine hits every tool and grid alike (it does not remove the up-to-15 % variation of the
memory-bound N = 10⁴ runs between processes).

Usage::

    python benchmarks/peers.py                    # N ∈ {100, 1000, 10000}, writes reports/performance.md + figure
    python benchmarks/peers.py --grids 100 1000 --repeats 3 --out /tmp/perf

Robot: UR5 from example-robot-data (``pip install 'cvxtopp[robots]'``) with its URDF effort limits, else the
shipped 6-DoF ``arm6`` URDF; velocity limits off (torque only) so that every tool solves the same problem.
Path: ``JointPath.random_waypoints(6, seed=1)`` (6 waypoints, cubic spline, s ∈ [0, 1]). Peers that are not
installed (``pip install 'cvxtopp[peers]'``) are skipped with a note.

What each row times:

* ``cvxtopp socp`` — ``Problem(...)`` (pinocchio coefficients) + ``solve(problem, "socp")``: the default,
  certified between grid points (interpolation scheme, exchange rounds, dense checks, the grid refined around
  the switches); ``(collocation)`` rows: the seed's scheme, grid-feasible only;
* ``cvxtopp toppra-lp (CLARABEL)`` / ``(exact)`` — the same with ``reachable=False`` (toppra and copp compute
  the controllable sets and the greedy pass only);
* ``toppra seidel`` — ``JointTorqueConstraint`` (pinocchio RNEA callback) + ``TOPPRA(...,
  solver_wrapper="seidel").compute_parameterization``; ``(interpolation)``: the same in toppra's Interpolation
  scheme;
* ``copp topp2_ra`` / ``copp copp2_socp`` — ``Robot`` + ``set_q`` (our samples) + ``add_torque_limits``
  (pinocchio RNEA callback) + solve. copp's TOPP2 rows hold at both ends of each interval, so its durations
  differ slightly from the collocation tools'.

The exact backend's numba kernels are compiled (or loaded from cache) by a warm-up run before timing.
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, distribution, version
from pathlib import Path

import numpy as np
import pinocchio as pin

import cvxtopp as ct
from cvxtopp.trajectory import atomic_write_text

log = logging.getLogger("cvxtopp.benchmarks.peers")

REPO = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------------------------- set-up
def load_robot() -> ct.Robot:
    """UR5 (example-robot-data, URDF effort limits) when installed, else the shipped arm6; torque only."""
    try:
        dist = distribution("example-robot-data")
        for rel in ("cmeel.prefix/share/example-robot-data/robots", "share/example-robot-data/robots"):
            urdf = Path(str(dist.locate_file(rel))) / "ur_description/urdf/ur5_robot.urdf"
            if urdf.is_file():
                model = pin.buildModelFromUrdf(str(urdf))
                return ct.Robot.create(model, np.asarray(model.effortLimit, dtype=float), name="ur5")
    except PackageNotFoundError:
        pass
    return ct.Robot.arm6(velocity_limits=np.inf)


@dataclass(frozen=True)
class Run:
    """One timed end-to-end run: seconds and the duration T [s] of the profile it returned."""

    seconds: float
    duration: float
    status: str
    solve_s: float = float("nan")  # cvxtopp only: Result.timings.solve_s
    build_s: float = float("nan")  # cvxtopp only: Result.timings.build_s
    rounds: int = 0  # cvxtopp only: exchange rounds of the certified solve
    check_s: float = float("nan")  # cvxtopp only: the dense checks, Result.timings.check_s
    excess: float = float("nan")  # cvxtopp only: the excess between grid points, Result.continuous_excess


def _duration(s: np.ndarray, b: np.ndarray) -> float:
    return ct.Profile.from_b(s, np.maximum(b, 0.0)).duration


def run_ours(
    robot: ct.Robot, path: ct.JointPath, N: int, method: str, solver: str | None, scheme: str, **options: object
) -> Run:
    t0 = time.perf_counter()
    problem = ct.Problem(robot, path, N, scheme=scheme)
    if method == "toppra-lp":
        options["reachable"] = False
    result = ct.solve(problem, method, solver=solver, **options)
    seconds = time.perf_counter() - t0
    return Run(
        seconds,
        result.duration,
        result.solver_status,
        result.timings.solve_s,
        result.timings.build_s,
        result.exchange_rounds,
        result.timings.check_s,
        result.continuous_excess,
    )


def run_toppra(robot: ct.Robot, path: ct.JointPath, N: int, scheme: str = "collocation") -> Run:
    import toppra.algorithm as algo

    from cvxtopp.bench.toppra_adapter import toppra_path, torque_constraint

    t0 = time.perf_counter()
    torque = torque_constraint(robot, scheme=scheme)
    grid = np.linspace(path.s_start, path.s_end, N + 1)
    instance = algo.TOPPRA([torque], toppra_path(path), gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = instance.compute_parameterization(0.0, 0.0)
    seconds = time.perf_counter() - t0
    if sd is None:
        return Run(seconds, float("nan"), "failed")
    return Run(seconds, _duration(grid, np.asarray(sd, dtype=float) ** 2), "ok")


def _copp_robot(robot: ct.Robot, path: ct.JointPath, grid: np.ndarray):  # noqa: ANN202
    import copp_py as copp

    model, data = robot.model, robot.model.createData()
    crobot = copp.Robot(robot.dof, inverse_dynamics=lambda q, dq, ddq: pin.rnea(model, data, q, dq, ddq))
    crobot.append_s(grid)
    crobot.set_q(path.q(grid), path.dq(grid), path.ddq(grid), 0)
    crobot.add_torque_limits(robot.torque_upper, robot.torque_lower, start_idx_s=0)
    return crobot


def run_copp_ra(robot: ct.Robot, path: ct.JointPath, N: int) -> Run:
    import copp_py as copp

    t0 = time.perf_counter()
    grid = np.linspace(path.s_start, path.s_end, N + 1)
    crobot = _copp_robot(robot, path, grid)
    prob = copp.solver.topp2_ra.Problem(crobot.constraints, idx_s_interval=(0, N), a_boundary=(0.0, 0.0))
    b = np.asarray(copp.solver.topp2_ra.solve(prob), dtype=float)
    return Run(time.perf_counter() - t0, _duration(grid, b), "ok")


def run_copp_socp(robot: ct.Robot, path: ct.JointPath, N: int) -> Run:
    import copp_py as copp

    t0 = time.perf_counter()
    grid = np.linspace(path.s_start, path.s_end, N + 1)
    crobot = _copp_robot(robot, path, grid)
    prob = copp.solver.copp2_socp.Problem(
        crobot, [copp.objective.Time(1.0)], idx_s_interval=(0, N), a_boundary=(0.0, 0.0)
    )
    res = copp.solver.copp2_socp.solve_expert(prob)
    seconds = time.perf_counter() - t0
    status = str(res.solver_status).split(".")[-1]
    if res.a is None:
        return Run(seconds, float("nan"), status)
    return Run(seconds, _duration(grid, np.asarray(res.a, dtype=float)), status)


def _importable(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


Tool = Callable[[ct.Robot, ct.JointPath, int], Run]

COLLOCATION_SOCP = "cvxtopp socp (collocation)"
COLLOCATION_EXACT = "cvxtopp toppra-lp (exact, collocation)"
BEFORE_SOCP = "before: socp via the CVXPY model"
BEFORE_RA = "before: toppra-lp via CVXPY DPP re-solves"
#: default --max-n: the slow "before" rows stop at N = 1000
DEFAULT_MAX_N = {BEFORE_SOCP: 1000, BEFORE_RA: 1000}


def tools() -> tuple[dict[str, Tool], list[str]]:
    """The tools to time (name → runner) and notes on the skipped ones."""
    found: dict[str, Tool] = {
        # the default: interpolation scheme, certified between grid points (exchange rounds + dense checks)
        "cvxtopp socp": lambda r, p, n: run_ours(r, p, n, "socp", None, "interpolation"),
        "cvxtopp toppra-lp (CLARABEL)": lambda r, p, n: run_ours(r, p, n, "toppra-lp", None, "interpolation"),
        "cvxtopp toppra-lp (exact)": lambda r, p, n: run_ours(r, p, n, "toppra-lp", "exact", "interpolation"),
        # the seed's and toppra's scheme, grid-feasible only (plus the dense check that says so)
        COLLOCATION_SOCP: lambda r, p, n: run_ours(r, p, n, "socp", None, "collocation"),
        COLLOCATION_EXACT: lambda r, p, n: run_ours(r, p, n, "toppra-lp", "exact", "collocation"),
        # the paths before issue 6, for the "what it bought" ratios (N ≤ 1000 by default: --max-n)
        BEFORE_SOCP: lambda r, p, n: run_ours(r, p, n, "socp", None, "collocation", socp_backend="cvxpy"),
        BEFORE_RA: lambda r, p, n: run_ours(r, p, n, "toppra-lp", None, "collocation", direct=False),
    }
    notes = []
    if _importable("toppra"):
        found["toppra seidel"] = run_toppra
        found["toppra seidel (interpolation)"] = lambda r, p, n: run_toppra(r, p, n, "interpolation")
    else:
        notes.append("toppra is not installed (pip install 'cvxtopp[peers]'): skipped")
    if _importable("copp_py"):
        found["copp topp2_ra"] = run_copp_ra
        found["copp copp2_socp"] = run_copp_socp
    else:
        notes.append("copp-py is not installed (pip install 'cvxtopp[peers]'): skipped")
    return found, notes


# ---------------------------------------------------------------------------------------------- measuring
def measure(grids: list[int], repeats: int, skip: dict[str, int]) -> tuple[dict, list[str], str]:
    """Best-of-``repeats`` seconds and the duration per (tool, N); notes; robot name.

    The repeats are round-robin: each round runs every (N, tool) once. A slow phase of the machine (other
    jobs, memory traffic from neighbours: the N = 10⁴ runs are memory-bound) then hits every tool and every N
    alike instead of one tool's whole series, so the ratios and the exponents compare like with like.
    """
    robot = load_robot()
    path = ct.JointPath.random_waypoints(robot.dof, seed=1)
    found, notes = tools()
    run_ours(robot, path, 50, "toppra-lp", "exact", "interpolation")  # compile / load the numba kernels
    run_ours(robot, path, 50, "socp", None, "interpolation")  # ... and the SOCP's row-pruning and RNEA kernels
    cells = []
    for N in grids:
        for name in found:
            if N > skip.get(name, sys.maxsize):
                notes.append(f"{name} at N={N}: skipped (--max-n)")
            else:
                cells.append((name, N))
    best: dict[tuple[str, int], Run] = {}
    failed: set[tuple[str, int]] = set()
    seen: dict[tuple[str, int], set[tuple[float, str]]] = {}
    for _ in range(repeats):
        for name, N in cells:
            if (name, N) in failed:
                continue  # failed in an earlier round: no row
            gc.collect()
            try:
                run = found[name](robot, path, N)
            except Exception as exc:  # noqa: BLE001 - a peer failure is a row, not a crash
                notes.append(f"{name} at N={N}: {type(exc).__name__}: {exc}")
                failed.add((name, N))
                continue
            seen.setdefault((name, N), set()).add((round(run.duration, 12), run.status))
            if (name, N) not in best or run.seconds < best[(name, N)].seconds:
                best[(name, N)] = run
    table: dict[tuple[str, int], tuple[float, float, str, float, float, int, float, float]] = {}
    for name, N in cells:
        fastest = best.get((name, N))
        if fastest is not None and (name, N) not in failed:
            table[(name, N)] = (
                fastest.seconds,
                fastest.duration,
                fastest.status,
                fastest.solve_s,
                fastest.build_s,
                fastest.rounds,
                fastest.check_s,
                fastest.excess,
            )
            log.info("%-30s N=%6d  %.4f s  T=%.9f  %s", name, N, fastest.seconds, fastest.duration, fastest.status)
            if len(seen[(name, N)]) > 1:
                notes.append(f"{name} at N={N}: the runs differ in duration or status: {sorted(seen[(name, N)])}")
    return table, notes, robot.name


def exponent(table: dict, name: str, n0: int, n1: int) -> float:
    """Fitted log-log slope of time between N = n0 and N = n1 (NaN when a point is missing)."""
    if (name, n0) not in table or (name, n1) not in table:
        return float("nan")
    return float(np.log(table[(name, n1)][0] / table[(name, n0)][0]) / np.log(n1 / n0))


# ---------------------------------------------------------------------------------------------- report
#: what each lever bought, measured while building them (not re-measured by this script)
LEVERS = """
## What each lever bought (development measurements, not re-run by this script)

Measured on this 2-core machine while other developers were working (CPU time via ``time.process_time``
where wall time was too noisy), shipped arm6 URDF, ``random_waypoints(6, seed=…)``, N = 1000, collocation.

**SOCP** (``socp``, Clarabel). Before: the CVXPY model, 3002 variables, 19006 rows, 47 iterations, ≈ 0.23 s
(27 ms CVXPY compile, 165 ms Clarabel). With URDF velocity limits: 9 of 10 seeds "AlmostSolved", 1 "Solved",
32–200 iterations.

| lever | effect |
|---|---|
| assemble Clarabel data directly (no CVXPY), ``DirectClarabelSocp`` | build 27 ms → 3–5 ms |
| drop rows that provably cannot bind (box around each point's set) | 12000 torque rows → 4000–5800 |
| scale b by the max. velocity curve; drop the caps it implies | velocity caps: 10/10 "Solved" (was 1/10) |
| Clarabel ``tol_feas = 1e-7`` (rows normalised; the need is 1e-6) | torque only: 7 "AlmostSolved" → 0 |
| iterative refinement off (back on in the fallback) | 113 ms → 52 ms CPU |
| fix e_0 = ṡ_start, e_N = ṡ_end (zero-cone rows) | iterations 24–43 → 15–23; T as the model to 5e-8 |
| interleave variables and rows by stage (banded KKT; undone later) | 123 → 79 ms (N=1000), 2.9 → 1.27 s (N=10⁴) |
| scale b by an acceleration-limited estimate (slow robots) | 7-DoF chain, T = 150 s: excess 7.6e-6 → 2e-8 |
| cascade: fast → refinement → short steps → CVXPY (N ≤ 2e4) | N = 30000: "Solved" at the 2nd step |

After: 10/10 seeds "Solved" with velocity limits (14–16 iterations) and 10/10 torque-only (15–21), durations
equal to the CVXPY model to ≤ 5e-8 relative, grid_violation 0. ``socp_backend="cvxpy"`` selects the model.

**TOPP-RA stage LPs through CVXPY + Clarabel.** Before: ≈ 1.1 ms per LP (CVXPY's DPP re-solve: parameter
canonicalisation and ``solve_via_data`` per LP). After: the parameter→data map is read once from the compiled
problem (52 probes, 50–120 ms, independent of N) and each LP is Clarabel's ``update`` + ``solve`` on that data:
≈ 50 µs per LP (≈ 35 µs of it inside Clarabel, ~10 iterations with tolerances 1e-10). The forward pass's
boundary "relax" retry now needs 1e-10 (was up to 1e-7). ``direct=False`` selects the DPP path.

**Exact stage backend** (``--solver exact``): Fourier–Motzkin projection of each 2-variable LP, numba kernels
for whole passes: all three passes at N = 1000 in ≈ 0.6 ms, so its end-to-end time is the pinocchio
coefficients (≈ 5 ms). The first call in a process loads the compiled kernels from numba's cache (≈ 0.3–0.6 s;
the very first compile ≈ 2–3 s); without numba the same code runs as plain Python.

**SOCP scaling to N = 10⁴** (UR5, ``random_waypoints(6, seed=1)``, the path of the table above; Clarabel's
iteration counts are exact, times are best-of-3 wall or CPU time in one process, load ≈ 1):

| lever | N = 1000 | N = 10⁴ |
|---|---|---|
| Clarabel equilibration off (rows and b already scaled) | 17 → 14 iterations | 23 → 20 iterations |
| relative gap 1e-7 (T within 1e-7·T of the optimum; measured ≤ 3e-8) | 14 → 13 | 20 → 19 |
| exact pruning over K ∩ L: row sides kept (of 12 per stage) | 5809 → 2578 | 58119 → 26039 |
| … its iterations, time per iteration | 13 → 13, 1.90 → 1.44 ms | 19 → 17, 35 → 26 ms |
| … the same with the bounds b ∈ K ∩ L as rows (not used) | 20 iterations | 21 iterations |
| objective scaled to 10 at b = σ (duals ~10/N) | 13 → 12 | 17 → 16 |
| static regularisation off (CPU time) | −5 % | −11 % |
| end to end (peer table, before → after; 3 runs at load ≈ 0.9) | 54.9 → 34–37 ms | 1117 → 478–566 ms |
| objective scaled to 30 instead of 10 (60 problems: 849 → 820 iterations) | 12 → 12 | 16 → 15 |
| one nonnegative cone for all limit rows, assembly order (no interleaving) | Clarabel CPU −1.5 to −5 % | −3 to −7 % |
| end to end, 8 peer runs after these two (the first two not round-robin) | 31.6–35.8 ms | 436–509 ms |
| solve in spans of ≈ 1000 stages, certified (below); Clarabel iterations | 12 (one span) | 15 → 86 in 7 spans |
| … end to end (best of 3 in one process; the peer tables) | unchanged | 443 → 333 ms; 322 ms |

The exact pruning solves a relaxation (the rows that only the polygon test over K ∩ L drops are left out,
and so are the bounds b ∈ K ∩ L, which cost more iterations than the rows they save) and accepts its optimum
only with a certificate: it lies in K ∩ L and meets the dropped rows (else the full problem is solved; on 76
test problems it never was). Durations: within 4e-8 of the previous build on 76 problems (UR5, arm6 with and
without velocity limits, N = 100/1000/300-midpoint, 6 seeds). At N = 30000 with velocity caps (arm6) the first
attempt takes 35 iterations instead of 25 without equilibration (still "Solved", T within 1.2e-8).
The exponent (target ≤ 1.15) was 1.147, 1.181, 1.175 in three runs before the cone and objective levers and
1.109-1.182 (median 1.152) in eight runs after them: Clarabel's time per iteration grows 15-17× for 10× N once the
KKT system leaves the L2 cache. Solving in spans removes that: 1.005 and 1.000 in two peer runs (322 ms at N =
10⁴) before the spans' tolerance was tightened to 3e-8; the table above is a later run.

**Spans.** For N ≥ 2000 the direct SOCP is solved as N // 1000 spans. A cut goes near each nominal position (± a
quarter span) where reachability, not controllability, bounds b (max L_c < max K_c by ≥ 1e-3 relative; there the
optimum usually rides the acceleration limits, b*_c = max L_c), or on a velocity plateau (max K_c = max L_c =
b_upper_c) where the limit rows of the two stages keep a margin ≥ 1e-3 of the limits. The spans are solved in
order: each ends with the cap b_c ≤ max L_c and the next starts with b fixed to the value reached, so the joined
profile is one feasible profile (polished like the whole solve's), T ≥ T*. Relaxing the start and end rows of each
span to b_c ≤ max K_c ∩ L_c (which every feasible profile meets) makes each span's problem a relaxation of the
whole one restricted to its stages; its Clarabel dual stays feasible for that relaxation when the start's
multiplier is ≥ 0, and the duals' objectives add up to a lower bound D ≤ T* (weak duality, to first order in the
dual residual, whose term at each span's solution is subtracted). The split is accepted only when |T − D| ≤
2e-7·T. A span that ends below its cap (the optimum there is not at max L_c, which the discrete problem does not
guarantee) or starts with a negative multiplier is merged with its neighbour (at most a quarter of the cuts, at
least 2); more merges, a wider gap, a span not "Solved" or a failed polish solve the whole problem, with the
spans' time and iterations counted. A reviewer checked the bound numerically on ≈ 80 more arm6 problems (both
schemes, velocity/acceleration limits, ṡ_start > 0): it never exceeded T*. On 54 problems (UR5, UR5 with velocity
caps of 1.5 rad/s, arm6 with its URDF velocity limits; both schemes; seeds 1-3; N = 2000, 5000, 10⁴) every one was
split and certified (gap 1.3e-9 to 8e-8 with the spans' relative gap tolerance of 3e-8; 1 merged a span first),
durations within 2.8e-8 of the whole solve, and no whole solve was needed; at N = 10⁴ 238-378 ms against 341-555
ms whole (before the plateau cuts, 14 of the 18 velocity-capped UR5 problems found no cut, and arm6 at N = 10⁴
found 1-3 of 9). N = 3e4: 20 spans, 1.45 s, gap 3e-8; N = 10⁵: 57 spans, 5.1 s and 0.45 GB peak RSS (whole: 8.2 s,
1.03 GB), gap 6e-8, T within 4e-8 of the whole solve's. Spans of 300, 500, 700, 1500 stages at N = 10⁴: 310-342 ms
against 334 ms for 1000 (noise level); 1000 keeps N = 1000 one span.

**Tried and not kept** (same set of problems): Clarabel's ``max_step_fraction`` 0.995/0.999 (0 to +2
iterations); scaling β, ε or δ (Clarabel's path is invariant to column scaling: identical iteration counts);
scaling the limit rows or the cones by 0.1-3 (+2 to +20 iterations over 12 problems); σ from TOPP-RA's
greedy profile instead of the maximum velocity curve (+1 iteration at N = 10⁴ on 4 of 6 paths); other input
orders (reversed, blocked: within 3 %, since Clarabel orders the KKT itself); ``direct_solve_method="faer"``
with 1 or 2 threads (+10 to +25 % at N = 10⁴); passing the matrices as Python lists (no faster). An
active-set relaxation (keep only the rows near-active at TOPP-RA's profile, certify the optimum, fall back)
would save 11 % at N = 1000 and 19 % at N = 10⁴ if its guess were right (measured with the rows active at the
true optimum), but the optimum of the relaxation left the dropped rows on 12-32 of 48 problems (keeping the
rows that can bind within 2-30 % of the greedy profile), and each such miss costs a second solve. Replacing
ε_k ≤ √b_k by its tangent at TOPP-RA's profile (a relaxation, ε eliminated, KKT ≈ 7.6 instead of 11.6 rows a
stage, certified by the bracket T_tangent ≤ T* ≤ T) would leave a bracket of 2e-10 to 1.3e-3 of T on 16
problems (TOPP-RA's profile is up to 43× off b* at greedy traps), so it needs 2-3 solves. Stopping Clarabel
at a gap of 1e-4 and finishing by an active-set Newton step (crossover) fails to identify the active rows at
N = 10⁴ (s/z of active and inactive rows overlap; 570-1480 of 9995 active rows missed).

**TOPP-RA through Clarabel, tried and not kept.** In the forward pass, where x_k is the top of K_k and that
top is a vertex, the step's only admissible u is the one the max-x LP of the backward pass found; taking it
instead of solving the degenerate lp1 cut the solve time at N = 10⁴ from 2.57 to 1.10 s (24 iterations a
stage at every N, no widened rows), but at greedy traps (ṡ ≈ 0 at interior points) the durations then moved by
up to 1e-6 between equivalent problems (s in other units), 5× more than now.

**Left as it is.** ``dynamics.py``: three RNEA calls per point (≈ 5 µs a point) are the floor for the exact
backend; pinocchio has no batched RNEA in Python, so there is nothing to vectorise. SOCP time per Clarabel
iteration still grows faster than N between 1000 and 10000 (1.24 → 19.1 ms, 15×) and iterations grow
12 → 16 (15 now). At the optimum exactly one limit row is active per stage (995 of 1000, 9995 of 10⁴
stages) and complementarity is strict, so the extra iterations are not degeneracy of the data. This is
Clarabel on this machine, not the formulation: a synthetic banded LP with the same KKT size (13k → 131k)
takes 1.26 → 23.8 ms per iteration (19×), 16 → 20 iterations, 5 → 81 ms setup. No fill-in:
QDLDL's factor has 3.7 entries per KKT row at both sizes (measured before the exact pruning). Streaming
vector operations cost the same per element at both sizes (0.45 ns), but random gathers double
(1.8 → 3.6 ns) once the arrays leave the 2 MiB L2 cache, and the AMD-ordered factorisation, solves and KKT
updates are such gathers (a profile at N = 10⁴ spreads the time evenly over Clarabel's factorisation,
solves, cone updates and residuals: it is memory-bound everywhere). Clarabel offers no ordering option;
only a smaller KKT helps, which is what the spans give it.
"""

RATIOS = (
    ("cvxtopp socp", "copp copp2_socp", 1.0),
    ("cvxtopp toppra-lp (exact)", "toppra seidel", 1.0),
    (COLLOCATION_SOCP, "copp copp2_socp", None),
    (COLLOCATION_EXACT, "toppra seidel", None),
    ("cvxtopp toppra-lp (exact)", "toppra seidel (interpolation)", None),
    ("cvxtopp toppra-lp (exact)", "copp topp2_ra", None),
    ("cvxtopp toppra-lp (CLARABEL)", "toppra seidel", None),
    ("cvxtopp socp", BEFORE_SOCP, None),
    ("cvxtopp toppra-lp (CLARABEL)", BEFORE_RA, None),
)


def figure(table: dict, grids: list[int], out: Path, robot: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    names = sorted({name for name, _ in table})
    for name in names:
        ns = [n for n in grids if (name, n) in table]
        ax.loglog(ns, [table[(name, n)][0] for n in ns], marker="o", label=name)
    ax.set_xlabel("grid intervals N")
    ax.set_ylabel("end-to-end time, best of runs [s]")
    ax.set_title(f"{robot}, random 6-waypoint path, torque limits")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def _versions() -> str:
    out = []
    for dist_name in ("cvxtopp", "cvxpy", "clarabel", "pin", "numba", "toppra", "copp-py", "example-robot-data"):
        try:
            out.append(f"{dist_name} {version(dist_name)}")
        except PackageNotFoundError:
            out.append(f"{dist_name} (not installed)")
    return ", ".join(out)


def report(table: dict, grids: list[int], repeats: int, notes: list[str], robot: str, out_dir: Path) -> Path:
    names = list(dict.fromkeys(name for name, _ in table))
    lines = [
        "# Performance: cvxtopp against toppra and copp-py",
        "",
        f"Written by `python benchmarks/peers.py` on {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC "
        f"({platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, "
        f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())} at the end).",
        "",
        f"Robot **{robot}** (URDF effort limits, velocity limits off), path `JointPath.random_waypoints(6, seed=1)`,",
        f"uniform grid of N intervals, ṡ(0) = ṡ(T) = 0. End to end (dynamics coefficients + build + solve + the"
        f" dense checks), best of {repeats} runs, every tool in the same process, round-robin (each round runs every"
        f" tool at every N once). The `cvxtopp` rows without a scheme are the default: certified between grid"
        f" points (interpolation, exchange rounds, the grid refined around the switches of s̈, so their T is on that"
        f" refined grid); `(collocation)` rows: the seed's scheme, grid-feasible only, as the peers' own"
        f" discretisations (toppra collocation or Interpolation, copp-py rows at both interval ends) are."
        f" Versions: {_versions()}.",
        "",
        "## End-to-end time [ms] (best of runs)",
        "",
        "| tool | " + " | ".join(f"N = {n}" for n in grids) + " | exponent 1000→10000 |",
        "|---" * (len(grids) + 2) + "|",
    ]
    for name in names:
        cells = [f"{1e3 * table[(name, n)][0]:.2f}" if (name, n) in table else "—" for n in grids]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {exponent(table, name, 1000, 10000):.3f} |")
    lines += ["", "## Ratios (same run)", "", "| ratio | " + " | ".join(f"N = {n}" for n in grids) + " | target |"]
    lines.append("|---" * (len(grids) + 2) + "|")
    for ours, peer, target in RATIOS:
        cells = []
        for n in grids:
            if (ours, n) in table and (peer, n) in table:
                cells.append(f"{table[(ours, n)][0] / table[(peer, n)][0]:.3f}")
            else:
                cells.append("—")
        lines.append(f"| {ours} / {peer} | " + " | ".join(cells) + f" | {'≤ ' + str(target) if target else ''} |")
    lines += ["", "## Inside cvxtopp's best runs (Result.timings; rounds: exchange rounds of the certificate)", ""]
    lines.append(
        "| tool | N | build [ms] | solve [ms] | dense checks [ms] | rounds | excess between grid points |"
        " per LP [µs] (3 LPs a stage) |"
    )
    lines.append("|---|---|---|---|---|---|---|---|")
    for name in names:
        for n in grids:
            if (name, n) in table and name.startswith(("cvxtopp", "before")):
                _, _, _, solve_s, build_s, rounds, check_s, excess = table[(name, n)]
                per_lp = f"{1e6 * solve_s / (3 * n * (rounds + 1)):.1f}" if "toppra-lp" in name else ""
                lines.append(
                    f"| {name} | {n} | {1e3 * build_s:.2f} | {1e3 * solve_s:.2f} | {1e3 * check_s:.2f} | {rounds} |"
                    f" {excess:.2g} | {per_lp} |"
                )
    lines += ["", "## Durations T [s] of the returned profiles", ""]
    lines.append("| tool | " + " | ".join(f"N = {n}" for n in grids) + " |")
    lines.append("|---" * (len(grids) + 1) + "|")
    for name in names:
        cells = [f"{table[(name, n)][1]:.9f}" if (name, n) in table else "—" for n in grids]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "![end-to-end time vs N](performance.png)",
        "",
        "Exponents are the log-log slope of the best time between N = 1000 and N = 10000.",
    ]
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    lines += ["", LEVERS.strip()]
    out_dir.mkdir(parents=True, exist_ok=True)
    figure(table, grids, out_dir / "performance.png", robot)
    target = out_dir / "performance.md"
    atomic_write_text(target, "\n".join(lines) + "\n")
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grids", type=int, nargs="+", default=[100, 1000, 10000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=REPO / "reports")
    parser.add_argument("--max-n", action="append", default=[], metavar="TOOL=N", help="skip TOOL above N")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    warnings.simplefilter("ignore")  # solver and greedy-pass warnings would drown the table; statuses are in it
    logging.getLogger("toppra").setLevel(logging.ERROR)
    skip = {**DEFAULT_MAX_N, **{k: int(v) for k, v in (item.rsplit("=", 1) for item in args.max_n)}}
    table, notes, robot = measure(args.grids, args.repeats, skip)
    target = report(table, args.grids, args.repeats, notes, robot, args.out)
    print(target)  # noqa: T201 - a script, not the library
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
