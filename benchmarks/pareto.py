"""Time–energy Pareto fronts: writes reports/pareto.png, reports/pareto.csv and reports/pareto.md.

For the seed's two-link circle and one 6-DoF path (arm6, ``random:1``, torque limits only), ``cvxtopp.solve``
with ``objective = time + λ·thermal`` (Verscheure et al., IEEE TAC 2009; certified, the default
``interpolation`` scheme) over a sweep of the energy weight λ, and each front's time-optimal ends: the SOCP
(λ = 0) and TOPP-RA (``toppra-lp``), with their thermal energies E = Σ_k t_k Σ_j τ_kj² [N²·m²·s]
(:func:`cvxtopp.objectives.thermal_energy`). λ is given relative to T*/E* of the time-optimal profile, so that
the sweep covers the same part of the front for both robots.

Usage::

    python benchmarks/pareto.py              # N = 200 (circle) and 100 (arm6), 11 weights
    python benchmarks/pareto.py --quick      # N = 60, 5 weights
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import cvxtopp as ct
from cvxtopp.bench.figures import pyplot, save_figure
from cvxtopp.files import atomic_write_text
from cvxtopp.objectives import thermal_energy

REPO = Path(__file__).resolve().parents[1]


def cases(quick: bool) -> list[tuple[str, ct.Problem]]:
    """(label, problem) of the two cases: the seed's circle and arm6 ``random:1`` (torque limits only); also the
    smoothness head-to-head's (``benchmarks/smoothness.py``)."""
    n_circle, n_arm = (60, 60) if quick else (200, 100)
    circle = ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), n_circle)
    arm6 = ct.Robot.arm6(velocity_limits=np.inf)
    arm = ct.Problem(arm6, ct.JointPath.random_waypoints(6, n_waypoints=6, seed=1), n_arm)
    return [("two-link circle", circle), ("arm6 random:1", arm)]


def front(label: str, problem: ct.Problem, ratios: np.ndarray) -> list[dict[str, object]]:
    """One row per solve: the time-optimal ends, then time + λ·thermal for λ = ratio·T*/E*."""
    rows: list[dict[str, object]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        fastest = ct.solve(problem, "socp")
        scale = fastest.duration / thermal_energy(fastest.problem, fastest.profile)
        ends = [("socp", 0.0, fastest, time.perf_counter() - t0)]
        t0 = time.perf_counter()
        ends.append(("toppra-lp", 0.0, ct.solve(problem, "toppra-lp"), time.perf_counter() - t0))
        for ratio in ratios:
            t0 = time.perf_counter()
            result = ct.solve(problem, "socp", objective=f"time+{ratio * scale:.6g}*thermal")
            ends.append(("socp", float(ratio * scale), result, time.perf_counter() - t0))
    for method, lam, result, seconds in ends:
        rows.append(
            {
                "case": label,
                "method": method,
                "objective": result.objective.label,
                "lambda": lam,
                "lambda_rel": lam / scale,
                "duration_s": result.duration,
                "thermal_energy": thermal_energy(result.problem, result.profile),
                "feasibility": result.feasibility,
                "continuous_excess": result.continuous_excess,
                "N": problem.N,
                "grid": result.problem.N,
                "runtime_s": seconds,
            }
        )
        print(
            f"{label:16s} {method:9s} λ={lam:<10.4g} T={result.duration:.6f} s"
            f"  E={rows[-1]['thermal_energy']:.6g} N²·m²·s  {result.feasibility} ({seconds:.2f} s)"
        )
    return rows


def draw(rows: list[dict[str, object]], out: Path) -> None:
    """T against E, one panel per case: the λ sweep as a line, the time-optimal ends as markers."""
    plt = pyplot()
    labels = list(dict.fromkeys(str(r["case"]) for r in rows))
    fig, axes = plt.subplots(1, len(labels), figsize=(5.2 * len(labels), 4.0))
    for ax, label in zip(np.atleast_1d(axes), labels, strict=True):
        mine = [r for r in rows if r["case"] == label]
        sweep = [r for r in mine if r["method"] == "socp"]
        sweep.sort(key=lambda r: float(r["lambda"]))  # type: ignore[arg-type]  # floats from front()
        ax.plot([r["thermal_energy"] for r in sweep], [r["duration_s"] for r in sweep], "o-", color="tab:blue",
                label="socp, time + λ·thermal")  # fmt: skip
        for method, marker, colour in (("socp", "s", "black"), ("toppra-lp", "^", "tab:red")):
            end = next(r for r in mine if r["method"] == method and r["lambda"] == 0.0)
            name = "time-optimal SOCP (λ = 0)" if method == "socp" else "TOPP-RA (toppra-lp)"
            ax.plot(end["thermal_energy"], end["duration_s"], marker, color=colour, markersize=8, label=name)
        ax.set_xscale("log")
        ax.set_xlabel("thermal energy Σ τ² dt [N²·m²·s]")
        ax.set_ylabel("duration T [s]")
        ax.set_title(f"{label} (N = {mine[0]['N']}, certified)")
        ax.legend()
    save_figure(fig, out)


def markdown(rows: list[dict[str, object]], command: str) -> str:
    """The table of every solve, with the command that made it."""
    lines = [
        "# Time–energy Pareto fronts",
        "",
        f"Written by `{command}` ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}). Every row is one",
        "`cvxtopp.solve` in the default (certified) interpolation scheme: `objective = time + λ·thermal` for the",
        "SOCP, and the time-optimal ends (λ = 0: the SOCP, and TOPP-RA). λ_rel = λ·E*/T* with T*, E* of the",
        "time-optimal SOCP profile. E = Σ_k t_k Σ_j τ_kj² (rigid-body torque, unit weights). Figure:",
        "[pareto.png](pareto.png); the same rows in [pareto.csv](pareto.csv).",
        "",
        "N is the requested grid, grid the intervals of the returned (refined) profile.",
        "",
        "| case | method | λ | λ_rel | T [s] | E [N²·m²·s] | feasibility | excess | N | grid | runtime [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['method']} | {r['lambda']:.4g} | {r['lambda_rel']:.3g} | {r['duration_s']:.6f} |"
            f" {r['thermal_energy']:.6g} | {r['feasibility']} | {r['continuous_excess']:.2g} | {r['N']} |"
            f" {r['grid']} | {r['runtime_s']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 60 and 5 weights")
    parser.add_argument("--out", default=str(REPO / "reports"), help="output folder (default reports/)")
    args = parser.parse_args()
    ratios = np.logspace(-2, 1, 5) if args.quick else np.logspace(-3, 1.5, 11)
    rows = [row for label, problem in cases(args.quick) for row in front(label, problem, ratios)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    draw(rows, out / "pareto.png")
    import pandas as pd

    atomic_write_text(out / "pareto.csv", pd.DataFrame(rows).to_csv(index=False))
    command = "python benchmarks/pareto.py" + (" --quick" if args.quick else "")
    atomic_write_text(out / "pareto.md", markdown(rows, command))
    print(f"wrote {out / 'pareto.png'}, {out / 'pareto.csv'} and {out / 'pareto.md'}")


if __name__ == "__main__":
    main()
