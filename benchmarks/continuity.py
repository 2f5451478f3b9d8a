"""Continuous-time feasibility study: writes reports/continuity.md.

Three tables, every number measured in this run:

1. **Certified by default.** ``cvxtopp.solve`` with the default scheme (interpolation, exchange rounds) on arm6
   ``random:1…10``, UR5 and Panda (example-robot-data, ``random:1…2``), torque-only and with the URDF
   limits, for socp, toppra-lp (both stage solvers), smooth-socp and both smoothers on the socp base: the
   dense check's excess and an independent brute-force pinocchio RNEA evaluation (``--brute`` points per
   interval).
2. **Against copp-py's copp2_socp** on the same uniform grid (N = 1000): our certified T and excess beside copp's.
3. **The greedy stall** (arm6 ``random:5``, no velocity limits): toppra-lp against socp at N = 500, 1000, 2000,
   both in the collocation scheme where the plain greedy pass stalled and certified.
4. **The oracles of the scheme**: the interpolation scheme without exchange rounds against toppra's own
   Interpolation scheme and copp2_socp on the same grid.

Usage::

    python benchmarks/continuity.py                 # everything, N = 500 for table 1
    python benchmarks/continuity.py --quick         # arm6 random:1…3 only, N = 200
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import cvxtopp as ct
from cvxtopp.bench import suites
from cvxtopp.bench.peers import peer_result
from cvxtopp.bench.runner import capabilities
from cvxtopp.feasibility import brute_force_excess
from cvxtopp.files import atomic_write_text

REPO = Path(__file__).resolve().parents[1]


def cases(quick: bool) -> list[tuple[str, ct.Robot, ct.JointPath]]:
    """(label, robot, path) for table 1: torque-only and URDF limits on every robot and seed."""
    out = []
    robots = [("arm6", "arm6", range(1, 4) if quick else range(1, 11))]
    if not quick:
        robots += [("ur5", "erd:ur5", range(1, 3)), ("panda", "erd:panda", range(1, 3))]
    for name, spec, seeds in robots:
        for limits in ("none", "robot"):
            for seed in seeds:
                scn = suites.Scenario("x", spec, f"random:{seed}", velocity_limits=limits)
                try:
                    robot = suites.build_robot(scn)
                except ct.CvxtoppError as exc:
                    print(f"skipped {name}: {exc}")
                    break
                tag = "torque" if limits == "none" else "URDF limits"
                out.append((f"{name} random:{seed}, {tag}", robot, suites.build_path(scn, robot)))
    return out


def table_certified(quick: bool, N: int, brute: int) -> list[str]:
    runs = [("socp", None, {}), ("toppra-lp", None, {}), ("toppra-lp", "exact", {}), ("smooth-socp", None, {})]
    lines = [
        f"N = {N}. `excess`: the dense check of the returned result; `brute`: pin.rnea at {brute} + 1 points per"
        " interval, independent of cvxtopp's code. smooth-socp uses δ = 0.5 (half a bang–bang switch).",
        "",
        "| case | run | T [s] | rounds | excess | brute | feasibility | time [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    worst, count, bad = 0.0, 0, 0
    for label, robot, path in cases(quick):
        problem = ct.Problem(robot, path, N)
        base = None
        for method, solver, options in runs:
            if method == "smooth-socp":
                options = {"max_jump": 0.5}
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = ct.solve(problem, method, solver=solver, **options)
            elapsed = time.perf_counter() - t0
            if method == "socp":
                base = result
            results = [(f"{method}" + (f" [{solver}]" if solver else ""), result, elapsed)]
            if method == "socp":
                for smoother in ("bezier", "improved-bezier"):
                    t1 = time.perf_counter()
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        smoothed = ct.smooth(base, smoother)
                    results.append((f"socp + {smoother}", smoothed, time.perf_counter() - t1))
            for run, res, sec in results:
                b = brute_force_excess(problem, res.profile, brute)
                worst = max(worst, res.continuous_excess, b)
                count += 1
                bad += int(max(res.continuous_excess, b) > 1e-6)
                lines.append(
                    f"| {label} | {run} | {res.duration:.6f} | {res.exchange_rounds} | {res.continuous_excess:.2g} |"
                    f" {b:.2g} | {res.feasibility} | {sec:.2f} |"
                )
        print(label, "done", flush=True)
    lines[0:0] = [f"**{count - bad} of {count} results keep every limit to 1e-6; worst excess {worst:.2g}.**", ""]
    return lines


def table_copp(quick: bool, N: int) -> list[str]:
    if "copp-copp2-socp" not in capabilities(True).peers:
        return ["_copp-py is not installed (`pip install 'cvxtopp[peers]'`)._"]
    lines = [
        f"Uniform grid N = {N}; copp2_socp's rows hold at both ends of each interval (its own discretisation);"
        " both excesses by the same dense check.",
        "",
        "| case | our T [s] | copp T [s] | ours / copp − 1 | our excess | copp excess |",
        "|---|---|---|---|---|---|",
    ]
    longer = 0
    rows = 0
    for label, robot, path in cases(quick):
        problem = ct.Problem(robot, path, N)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ours = ct.solve(problem, "socp")
            try:
                copp = peer_result(problem, "copp-copp2-socp")
            except ct.CvxtoppError as exc:
                lines.append(f"| {label} | {ours.duration:.6f} | failed: {exc} | | {ours.continuous_excess:.2g} | |")
                continue
        copp_excess = ct.metrics.continuous_violation(problem, copp.profile)
        ratio = ours.duration / copp.duration - 1
        longer += int(ratio > 1e-9)
        rows += 1
        lines.append(
            f"| {label} | {ours.duration:.6f} | {copp.duration:.6f} | {100 * ratio:+.4f} % |"
            f" {ours.continuous_excess:.2g} | {copp_excess:.2g} |"
        )
    lines[0:0] = [f"**Ours longer than copp2_socp in {longer} of {rows} cases.**", ""]
    return lines


def table_oracles(quick: bool, N: int) -> list[str]:
    """The interpolation scheme itself (no exchange rounds) against toppra's Interpolation and copp2_socp."""
    peers = capabilities(True).peers
    if "toppra-interp" not in peers:
        return ["_toppra is not installed (`pip install 'cvxtopp[peers]'`)._"]
    lines = [
        f"Uniform grid N = {N}, `certify=False`: the rows of every interval at both of its ends, nothing between."
        " toppra-lp uses the plain greedy pass (`trim=False`, as toppra). Relative differences against toppra's"
        " Interpolation scheme (seidel).",
        "",
        "| case | toppra Interpolation T | toppra-lp [exact] − toppra | toppra-lp [CLARABEL] − toppra |"
        " socp − toppra | copp2_socp − toppra |",
        "|---|---|---|---|---|---|",
    ]
    worst_ra = 0.0
    for label, robot, path in cases(quick):
        problem = ct.Problem(robot, path, N)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = peer_result(problem, "toppra-interp").duration
            exact = ct.solve(problem, "toppra-lp", solver="exact", certify=False, trim=False, reachable=False)
            cvx = ct.solve(problem, "toppra-lp", certify=False, trim=False, reachable=False)
            socp = ct.solve(problem, "socp", certify=False)
            copp = peer_result(problem, "copp-copp2-socp").duration if "copp-copp2-socp" in peers else np.nan
        rel = [exact.duration / ref - 1, cvx.duration / ref - 1, socp.duration / ref - 1, copp / ref - 1]
        worst_ra = max(worst_ra, abs(rel[0]), abs(rel[1]))
        lines.append(f"| {label} | {ref:.9f} | " + " | ".join(f"{r:+.1e}" for r in rel) + " |")
    lines[0:0] = [f"**toppra-lp against toppra's Interpolation: worst {worst_ra:.1e} relative.**", ""]
    return lines


def table_stall() -> list[str]:
    robot = ct.Robot.arm6(velocity_limits=np.inf)
    path = ct.JointPath.from_spec("random:5", robot.dof)
    lines = [
        "arm6 `random:5`, torque only. `plain`: the greedy pass of Pham & Pham 2018 (`trim=False`), which stops the"
        " robot at zero-inertia points; default: the trimmed targets.",
        "",
        "| N | scheme | socp T | toppra-lp plain T | toppra-lp T [CLARABEL] | toppra-lp T [exact] | exact / socp − 1 |"
        " excess (toppra-lp exact) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for N in (500, 1000, 2000):
        for scheme in ("collocation", "interpolation"):
            problem = ct.Problem(robot, path, N, scheme=scheme)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                socp = ct.solve(problem, "socp")
                plain = ct.solve(problem, "toppra-lp", solver="exact", trim=False, reachable=False)
                cvx = ct.solve(problem, "toppra-lp", reachable=False)
                exact = ct.solve(problem, "toppra-lp", solver="exact", reachable=False)
            label = "certified" if scheme == "interpolation" else scheme
            lines.append(
                f"| {N} | {label} | {socp.duration:.7f} | {plain.duration:.7f} | {cvx.duration:.7f} |"
                f" {exact.duration:.7f} | {exact.duration / socp.duration - 1:+.2e} | {exact.continuous_excess:.2g} |"
            )
        print("stall N", N, "done", flush=True)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="arm6 random:1…3 only, N = 200")
    parser.add_argument("--grid", type=int, default=None, help="N of table 1 (default 500, quick 200)")
    parser.add_argument("--brute", type=int, default=40, help="brute-force points per interval")
    parser.add_argument("--out", default=str(REPO / "reports" / "continuity.md"))
    parser.add_argument("--oracles-only", action="store_true", help="table 4 alone (printed, nothing written)")
    args = parser.parse_args()
    N = args.grid or (200 if args.quick else 500)
    if args.oracles_only:
        print("\n".join(table_oracles(args.quick, 1000)))
        return
    t0 = time.perf_counter()
    text = [
        "# Continuous-time feasibility",
        "",
        "Written by `python benchmarks/continuity.py`"
        + (" --quick" if args.quick else "")
        + ". Every limit (torque with friction, joint velocity, joint acceleration) is checked on every whole"
        " interval by `cvxtopp.feasibility.dense_check` (RNEA at 16 points per interval, local maxima, the"
        " path's breakpoints) and by brute-force pinocchio RNEA.",
        "",
        "## 1. The default solve is certified",
        "",
        *table_certified(args.quick, N, args.brute),
        "",
        "## 2. Against copp-py's copp2_socp, N = 1000",
        "",
        *table_copp(args.quick, 1000),
        "",
        "## 3. The greedy stall at zero-inertia points",
        "",
        *table_stall(),
        "",
        "## 4. The interpolation scheme against toppra and copp-py, N = 1000",
        "",
        *table_oracles(args.quick, 1000),
        "",
        f"Run time {time.perf_counter() - t0:.0f} s.",
        "",
    ]
    atomic_write_text(args.out, "\n".join(text))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
