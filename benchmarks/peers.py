"""Peer benchmark: cvxtopp's socp / toppra-lp (CVXPY+Clarabel) / toppra-lp (exact) against toppra and copp-py.

One process, one robot, one path, one grid and the same torque limits for every tool; end to end (each tool
computes its own path-projected dynamics from the same q(s), then builds and solves); best of ``--repeats``
runs (default 5) per tool and grid, taken round-robin (each round runs every tool at every grid once), so a
slow phase of the machine hits every tool and grid alike (it does not remove the up-to-15 % variation of the
memory-bound N = 10⁴ runs between processes).

Usage::

    python benchmarks/peers.py                    # N ∈ {100, 1000, 10000}, writes reports/performance.md + figure
    python benchmarks/peers.py --grids 100 1000 --repeats 3 --out /tmp/perf
    python benchmarks/peers.py --jerk-only        # only jerk-scp against copp3_socp: writes reports/jerk.md

Robot: UR5 from example-robot-data (``pip install 'cvxtopp[robots]'``) with its URDF effort limits, else the
shipped 6-DoF ``arm6`` URDF; velocity limits off (torque only) so that every tool solves the same problem.
Path: ``JointPath.random_waypoints(6, seed=1)`` (6 waypoints, cubic spline, s ∈ [0, 1]). Peers that are not
installed (``pip install 'cvxtopp[peers]'``) are skipped with a note.

What each row times:

* ``cvxtopp socp`` — ``Problem(...)`` (pinocchio coefficients) + ``solve(problem, "socp")``: the default,
  certified between grid points (interpolation scheme, exchange rounds, dense checks, the grid refined around
  the switches); ``(collocation)`` rows: the seed's scheme, grid-feasible only;
* ``cvxtopp toppra-lp (CLARABEL)`` / ``(exact)`` — the same (the default options compute the controllable sets
  and the greedy pass only, as toppra and copp do; the reachable sets are on request);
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
from cvxtopp.files import atomic_write_text
from jerk_peers import jerk_section, measure_jerk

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
    robot: ct.Robot,
    path: ct.JointPath,
    N: int,
    method: str,
    solver: str | None,
    scheme: str,
    settings: dict[str, object] | None = None,
) -> Run:
    t0 = time.perf_counter()
    problem = ct.Problem(robot, path, N, scheme=scheme)
    result = ct.solve(problem, method, solver=solver, settings=settings)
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

    from cvxtopp.bench.peers import toppra_path, torque_constraint

    t0 = time.perf_counter()
    torque = torque_constraint(robot, scheme=scheme)
    grid = np.linspace(path.s_start, path.s_end, N + 1)
    instance = algo.TOPPRA([torque], toppra_path(path), gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = instance.compute_parameterization(0.0, 0.0)
    seconds = time.perf_counter() - t0
    if sd is None:
        return Run(seconds, float("nan"), "failed")
    return Run(seconds, _duration(grid, np.asarray(sd, dtype=float) ** 2), "ok")


def _copp_robot(robot: ct.Robot, path: ct.JointPath, grid: np.ndarray):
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
        BEFORE_SOCP: lambda r, p, n: run_ours(r, p, n, "socp", None, "collocation", {"socp_backend": "cvxpy"}),
        BEFORE_RA: lambda r, p, n: run_ours(r, p, n, "toppra-lp", None, "collocation", {"direct": False}),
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
            except Exception as exc:  # a peer failure is a row, not a crash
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
#: the development history of the levers (what each bought, what was tried and not kept); not re-run here
PERFORMANCE_NOTES = REPO / "docs" / "performance-notes.md"

RATIOS = (
    ("cvxtopp socp", "copp copp2_socp", 1.0),
    ("cvxtopp toppra-lp (exact)", "toppra seidel", 1.0),
    (COLLOCATION_SOCP, "copp copp2_socp", None),
    (COLLOCATION_EXACT, "toppra seidel", None),
    ("cvxtopp toppra-lp (exact)", "toppra seidel (interpolation)", None),
    ("cvxtopp toppra-lp (exact)", "copp topp2_ra", None),
    ("cvxtopp toppra-lp (CLARABEL)", "toppra seidel", 8.0),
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


#: the sections that other scripts write into the report, kept on a rewrite: ``benchmarks/cold_start.py --write``
#: and ``benchmarks/throughput.py --write``
KEPT_SECTIONS = (
    ("<!-- cold-start: written by benchmarks/cold_start.py -->", "<!-- /cold-start -->"),
    ("<!-- throughput: written by benchmarks/throughput.py -->", "<!-- /throughput -->"),
)


def _kept_sections(report_file: Path) -> list[str]:
    """The lines of the :data:`KEPT_SECTIONS` of an existing report (each with a blank line before)."""
    old = report_file.read_text(encoding="utf-8") if report_file.is_file() else ""
    lines: list[str] = []
    for begin, end in KEPT_SECTIONS:
        if begin in old and end in old:
            lines += ["", begin + old.split(begin, 1)[1].split(end, 1)[0] + end]
    return lines


def report(
    table: dict, grids: list[int], repeats: int, notes: list[str], robot: str, out_dir: Path, extra: list[str] = ()
) -> Path:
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
    lines += ["", *extra] if extra else []
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    notes_link = Path(os.path.relpath(PERFORMANCE_NOTES, out_dir.resolve())).as_posix()
    lines += [
        "",
        "What each performance lever bought when it was built, and what was tried and not kept (development"
        f" measurements, not re-run by this script): [docs/performance-notes.md]({notes_link}).",
    ]
    out_dir.mkdir(parents=True, exist_ok=True)
    figure(table, grids, out_dir / "performance.png", robot)
    target = out_dir / "performance.md"
    lines += _kept_sections(target)
    atomic_write_text(target, "\n".join(lines) + "\n")
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grids", type=int, nargs="+", default=[100, 1000, 10000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=REPO / "reports")
    parser.add_argument("--max-n", action="append", default=[], metavar="TOOL=N", help="skip TOOL above N")
    parser.add_argument("--jerk-n", type=int, default=100, help="N of the jerk section (jerk-scp against copp3)")
    parser.add_argument(
        "--jerk-only", action="store_true", help="run only the jerk section and write OUT/jerk.md (about a minute)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    warnings.simplefilter("ignore")  # solver and greedy-pass warnings would drown the table; statuses are in it
    logging.getLogger("toppra").setLevel(logging.ERROR)
    jerk_repeats = min(args.repeats, 3)
    rows, jerk_notes = measure_jerk(args.jerk_n, jerk_repeats)
    jerk_lines = jerk_section(rows, jerk_notes, jerk_repeats)
    if args.jerk_only:
        target = args.out / "jerk.md"
        args.out.mkdir(parents=True, exist_ok=True)
        head = [
            "# Jerk limits: cvxtopp jerk-scp against copp-py copp3_socp",
            "",
            f"Written by `python benchmarks/peers.py --jerk-only` on {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC"
            f" ({os.cpu_count()} logical CPUs, load average {', '.join(f'{x:.2f}' for x in os.getloadavg())} at the"
            f" end). Versions: {_versions()}.",
            "",
        ]
        atomic_write_text(target, "\n".join(head + jerk_lines[2:]) + "\n")
        print(target)  # a script, not the library
        return 0
    skip = {**DEFAULT_MAX_N, **{k: int(v) for k, v in (item.rsplit("=", 1) for item in args.max_n)}}
    table, notes, robot = measure(args.grids, args.repeats, skip)
    target = report(table, args.grids, args.repeats, notes, robot, args.out, extra=jerk_lines)
    print(target)  # a script, not the library
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
