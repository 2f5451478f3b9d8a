"""The smoothness head-to-head: every way cvxtopp smooths a time-optimal law, at equal duration penalty.

For the seed's two-link circle and one 6-DoF path (arm6, ``random:1``), from the certified time-optimal SOCP
(duration T*), each family gives points (duration penalty T/T* − 1, torque_jump, torque_rate):

* ``bezier``, ``improved-bezier``: the seed's smoothers (one point each, on the SOCP result);
* ``smooth-socp``: the SOCP with |τ_{k+1} − τ_k| ≤ δ·τmax, over a sweep of δ;
* ``socp, time+λ·tv`` and ``socp, time+λ·thermal``: the objectives of :mod:`cvxtopp.objectives` over a sweep of
  λ (relative to T* over the term's value at the time-optimal law, so that one sweep suits both robots);
* ``jerk-scp``: joint jerk limits J_j = κ·J_ref,j over a sweep of κ, with J_ref,j the jerk that ramps joint j's
  largest |q̈| of the time-optimal law in 5 % of its duration (when the method is registered).

Every solve is certified (``cvxtopp.solve``'s default), and its metrics are those of the bench
(:func:`cvxtopp.evaluate`: torque_jump [τmax], the largest step of τ between grid points; torque_rate [τmax/s],
the largest |dτ/dt| sampled every 1 ms). "At equal penalty" interpolates each family's metrics, linearly in the
penalty, at 1 %, 3 % and 10 %; a family that does not reach a penalty has no value there.

Writes ``reports/smoothness.md`` (the table and every point), ``reports/smoothness.csv`` and
``reports/smoothness.png`` (torque_jump and torque_rate against the penalty, one row of panels per case).

Usage::

    python benchmarks/smoothness.py            # N = 200 (circle), 100 (arm6)
    python benchmarks/smoothness.py --quick    # N = 60, fewer sweep points
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import cvxtopp as ct
from cvxtopp.bench.figures import pyplot, save_figure
from cvxtopp.files import atomic_write_text
from cvxtopp.objectives import thermal_energy, torque_variation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pareto import cases  # the same two cases as the Pareto fronts (the benchmarks folder holds scripts)

REPO = Path(__file__).resolve().parents[1]
#: the duration penalties at which the families are compared
PENALTIES = (0.01, 0.03, 0.10)
#: the family of the time-optimal law itself
BASE = "socp (time-optimal)"


def _point(case: str, family: str, parameter: float, result: ct.Result, base: float, seconds: float) -> dict:
    metrics = ct.evaluate(result)
    return {
        "case": case,
        "family": family,
        "parameter": parameter,
        "status": result.status,
        "feasibility": result.feasibility,
        "duration": result.duration,
        "penalty": result.duration / base - 1.0,
        "torque_jump": metrics.torque_jump,
        "torque_rate": metrics.torque_rate,
        "continuous_violation": metrics.continuous_violation,
        "seconds": seconds,
    }


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def family_points(case: str, problem: ct.Problem, quick: bool) -> list[dict]:
    """Every family's points on one case (a solve that fails is left out, with its reason logged)."""
    points: list[dict] = []
    base, seconds = _timed(lambda: ct.solve(problem, "socp"))
    T = base.duration
    points.append(_point(case, BASE, 0.0, base, T, seconds))
    for smoother in ("bezier", "improved-bezier"):
        smoothed, seconds = _timed(lambda smoother=smoother: ct.smooth(base, smoother))
        points.append(_point(case, smoother, 0.0, smoothed, T, seconds))
    jumps = (0.5, 0.2, 0.1, 0.05) if quick else (0.5, 0.3, 0.2, 0.1, 0.05, 0.02)
    for delta in jumps:
        run = lambda delta=delta: ct.solve(problem, "smooth-socp", max_jump=delta)  # noqa: E731
        _add(points, case, "smooth-socp", delta, run, T)
    ratios = (1e-3, 1e-2, 1e-1, 1.0) if quick else (1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 3e-1, 1.0)
    for term, value in (
        ("tv", torque_variation(base.problem, base.profile)),
        ("thermal", thermal_energy(base.problem, base.profile)),
    ):
        for ratio in ratios:
            lam = ratio * T / value
            run = lambda lam=lam, term=term: ct.solve(problem, "socp", objective=f"time+{lam:.6g}*{term}")  # noqa: E731
            _add(points, case, f"socp, time+λ·{term}", ratio, run, T)
    if "jerk-scp" in ct.available_methods():
        # J_ref: the jerk that ramps each joint's largest |q̈| of the time-optimal law in 5 % of its duration
        peak = np.abs(base.trajectory().sample(1e-3).ddq).max(axis=0)
        reference = peak / (0.05 * T)
        for kappa in (16.0, 4.0, 1.0) if quick else (64.0, 16.0, 8.0, 4.0, 2.0, 1.0, 0.5, 0.25):
            run = lambda kappa=kappa: ct.solve(problem, "jerk-scp", jerk_limits=tuple(kappa * reference))  # noqa: E731
            _add(points, case, "jerk-scp", kappa, run, T)
    return points


def _add(points: list[dict], case: str, family: str, parameter: float, run, base: float) -> None:
    try:
        result, seconds = _timed(run)
    except ct.CvxtoppError as exc:
        print(f"{case}, {family} {parameter:g}: {type(exc).__name__}: {exc}")  # a script, not the library
        return
    points.append(_point(case, family, parameter, result, base, seconds))


def at_equal_penalty(points: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(sweeps, single points): each sweep family's torque_jump and torque_rate interpolated at
    :data:`PENALTIES`, starting from the time-optimal law (the λ = 0, δ = ∞ end of the objectives and smooth-socp;
    jerk-scp's sweep starts at its own largest J), NaN outside the sweep, and the families of one point (the
    time-optimal law, the Bezier smoothers) as they are."""
    rows, single = [], []
    for (case, family), group in points.groupby(["case", "family"], sort=False):
        if len(group) == 1:
            single.append(group[["case", "family", "penalty", "torque_jump", "torque_rate"]])
            continue
        if family != "jerk-scp":  # its J → ∞ end is a law with continuous s̈, not the time-optimal one
            base = points[(points["case"] == case) & (points["family"] == BASE)]
            group = pd.concat([base, group])
        group = group.sort_values("penalty")
        x = group["penalty"].to_numpy()
        row: dict[str, object] = {"case": case, "family": family, "penalties": f"{x[0]:.2%} … {x[-1]:.2%}"}
        for p in PENALTIES:
            for metric in ("torque_jump", "torque_rate"):
                y = group[metric].to_numpy()
                row[f"{metric} @{p:.0%}"] = float(np.interp(p, x, y)) if x[0] <= p <= x[-1] else np.nan
        rows.append(row)
    return pd.DataFrame(rows), pd.concat(single, ignore_index=True)


def figure(points: pd.DataFrame, path: Path) -> None:
    plt = pyplot()
    labels = list(dict.fromkeys(points["case"]))
    fig, axes = plt.subplots(len(labels), 2, figsize=(11, 4.2 * len(labels)), squeeze=False)
    for row, case in zip(axes, labels, strict=True):
        sub = points[points["case"] == case]
        for family, group in sub.groupby("family", sort=False):
            group = group.sort_values("penalty")
            style = "o" if len(group) == 1 else "o-"
            for ax, metric in zip(row, ("torque_jump", "torque_rate"), strict=True):
                ax.plot(100 * group["penalty"], group[metric], style, label=family, ms=4)
        for ax, metric, unit in zip(row, ("torque_jump", "torque_rate"), ("τmax", "τmax/s"), strict=True):
            ax.set_xlabel("duration penalty T/T* − 1 [%]")
            ax.set_ylabel(f"{metric} [{unit}]")
            ax.set_yscale("log")
            ax.set_title(f"{case}: {metric}")
            for p in PENALTIES:
                ax.axvline(100 * p, color="0.85", lw=0.8, zorder=0)
        row[0].legend(fontsize=7)
    save_figure(fig, path)


def markdown(points: pd.DataFrame, table: pd.DataFrame, single: pd.DataFrame, argv: str, seconds: float) -> str:
    lines = [
        "# Smoothness head-to-head: every smoother at equal duration penalty",
        "",
        f"Written by `python benchmarks/smoothness.py{argv}` in {seconds:.0f} s (the module docstring says what each"
        " family is). torque_jump [τmax] is the largest step of τ between grid points, torque_rate [τmax/s] the"
        " largest |dτ/dt| sampled every 1 ms; each family's values are interpolated linearly in the penalty, within the"
        " range of penalties its sweep reaches (`penalties`; jerk-scp's law, with s̈ continuous and linear in s on"
        " each interval, costs time even with the largest J on these grids).",
        "",
        "## At equal duration penalty",
        "",
        table.to_markdown(index=False, floatfmt=".4g"),
        "",
        "The families of one point (their own penalty):",
        "",
        single.to_markdown(index=False, floatfmt=".4g"),
        "",
        "![torque_jump and torque_rate against the duration penalty](smoothness.png)",
        "",
        "## Every point",
        "",
        points.drop(columns=["seconds"]).to_markdown(index=False, floatfmt=".5g"),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=REPO / "reports")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = [p for label, problem in cases(args.quick) for p in family_points(label, problem, args.quick)]
    points = pd.DataFrame(rows)
    table, single = at_equal_penalty(points)
    args.out.mkdir(parents=True, exist_ok=True)
    figure(points, args.out / "smoothness.png")
    atomic_write_text(args.out / "smoothness.csv", points.to_csv(index=False))
    text = markdown(points, table, single, " --quick" if args.quick else "", time.perf_counter() - t0)
    atomic_write_text(args.out / "smoothness.md", text)
    print(table.to_string(index=False))  # a script, not the library
    print(single.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
