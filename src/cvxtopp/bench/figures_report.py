"""The report's figures from the results rows and the saved profiles, PNG via matplotlib's Agg backend.

Seed = Shen et al., the paper this project starts from. Each function writes one PNG and returns its path, or
returns None (writing nothing) when its data are missing:

* :func:`phase_plane_sets_figure` — ``fig06_phase_plane.png``: (s, ṡ) with the maximum velocity curve, the
  controllable sets (red) and the reachable sets (blue) of toppra-lp, and the optimum (seed Fig. 6);
* :func:`optimum_sdd_figure` — ``fig07_sdd.png``: s̈(s) of the optimum (seed Fig. 7);
* :func:`optimum_torques_figure` — ``fig08_torques.png``: joint torques τ_j(t) of the optimum with their limits
  (seed Fig. 8);
* :func:`saved_smoothing_figures` — the smoothing figures of :mod:`cvxtopp.bench.figures` (seed Figs. 9–12);
* :func:`times_figure` — ``fig13_times.png``: the three curves' times, ours beside the seed's (seed Fig. 13);
* :func:`excess_figure` / :func:`duration_figure` — ``excess_vs_n.png`` / ``duration_vs_n.png``: the excess
  between grid points and the duration against N on the seed's circle, per run and scheme;
* :func:`runtime_figure` — ``runtime_vs_n.png``: runtime against N, log–log, with the fitted slope per method;
* :func:`gap_figure` — ``gap_vs_n.png``: T/T_socp − 1 against N, log–log;
* :func:`tradeoff_figure` — ``smoothing_tradeoff.png``: duration penalty against torque_jump for every smoothed
  row.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..feasibility import CONTINUOUS_LIMIT
from ..formulations.feasible_sets import maximum_velocity_curve
from .figures import pyplot, save_figure, smoothing_figures
from .tables import with_reference

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..problem import Problem
    from .results import SavedProfiles

log = logging.getLogger(__name__)

__all__ = [
    "duration_figure",
    "excess_figure",
    "gap_figure",
    "optimum_sdd_figure",
    "optimum_torques_figure",
    "phase_plane_sets_figure",
    "runtime_figure",
    "saved_smoothing_figures",
    "times_figure",
    "tradeoff_figure",
]

#: values of continuous_violation below this are drawn at it on the log axes
FLOOR = 1e-10


# ----------------------------------------------------------------------------- from the saved profiles
def phase_plane_sets_figure(problem: Problem, saved: SavedProfiles, path: Path, title: str) -> Path | None:
    """Seed Fig. 6: the phase plane with the MVC, toppra-lp's controllable and reachable sets and the optima.

    Parameters
    ----------
    problem : Problem
        The unit's problem, rebuilt from its scenario on the saved grid (for the maximum velocity curve).
    saved : SavedProfiles
        The unit's saved profiles; the figure needs the sets (``sets::K``) and the toppra-lp optimum.
    path : Path
        PNG to write.
    title : str
        Axes title.

    Returns
    -------
    Path or None
        ``path``, or None without the sets or the toppra-lp profile.
    """
    K, L = saved.arrays.get("sets::K"), saved.arrays.get("sets::L")
    ra = saved.profile("toppra-lp|none|CLARABEL")
    if K is None or ra is None:
        return None
    plt = pyplot()
    s = saved.arrays.get("sets::s", saved.s)  # the grid of the sets' run
    mvc = maximum_velocity_curve(problem)
    points = problem.points.s
    fig, ax = plt.subplots(figsize=(8, 4.6))
    cap = getattr(problem, "sd_cap", None) or problem.sd_max or np.inf  # sd_cap: the resolved ṡ cap
    finite = np.isfinite(mvc) & (mvc < 0.99 * float(cap) ** 2)
    ax.plot(points[finite], np.sqrt(mvc[finite]), color="black", lw=1.4, label="maximum velocity curve (MVC)")
    ax.fill_between(s, np.sqrt(np.maximum(K[:, 0], 0)), np.sqrt(np.maximum(K[:, 1], 0)), color="tab:red", alpha=0.15)
    ax.plot(s, np.sqrt(np.maximum(K[:, 1], 0)), color="tab:red", lw=1.0, label="controllable sets K_k (upper/lower)")
    ax.plot(s, np.sqrt(np.maximum(K[:, 0], 0)), color="tab:red", lw=0.8, ls=":")
    if L is not None and L.size:
        ok = np.isfinite(L).all(axis=1)
        ax.fill_between(
            s[ok], np.sqrt(np.maximum(L[ok, 0], 0)), np.sqrt(np.maximum(L[ok, 1], 0)), color="tab:blue", alpha=0.15
        )
        ax.plot(
            s[ok], np.sqrt(np.maximum(L[ok, 1], 0)), color="tab:blue", lw=1.0, label="reachable sets L_k (upper/lower)"
        )
        ax.plot(s[ok], np.sqrt(np.maximum(L[ok, 0], 0)), color="tab:blue", lw=0.8, ls=":")
    ax.plot(ra.s, ra.sd, color="tab:green", lw=2.0, label=f"toppra-lp optimum, T = {ra.duration:.4f} s")
    socp = saved.profile("socp|none|CLARABEL")
    if socp is not None:
        ax.plot(socp.s, socp.sd, color="tab:orange", lw=1.2, ls="--", label=f"socp optimum, T = {socp.duration:.4f} s")
    top = float(np.nanmax(np.sqrt(mvc[finite]))) if finite.any() else float(ra.sd.max())
    ax.set_ylim(0, 1.08 * max(top, float(ra.sd.max())))
    ax.set_xlim(s[0], s[-1])
    ax.set_xlabel("path coordinate s [m]" if problem.path.name == "circle" else "path coordinate s [–]")
    ax.set_ylabel("path velocity ṡ [m/s]" if problem.path.name == "circle" else "path velocity ṡ [1/s]")
    ax.set_title(title)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    return save_figure(fig, path)


def optimum_sdd_figure(problem: Problem, saved: SavedProfiles, path: Path, title: str) -> Path | None:
    """Seed Fig. 7: s̈(s) of the toppra-lp optimum and, in a second panel on the same axes, of the socp optimum
    (the two coincide almost everywhere, so one panel would hide one of them); the three largest jumps of the
    toppra-lp profile are marked Sp1–Sp3 in both."""
    ra = saved.profile("toppra-lp|none|CLARABEL")
    if ra is None:
        return None
    socp = saved.profile("socp|none|CLARABEL")
    curves = [("toppra-lp optimum", ra, "tab:green")] + ([("socp optimum", socp, "tab:orange")] if socp else [])
    plt = pyplot()
    fig, axes = plt.subplots(len(curves), 1, figsize=(8, 1.4 + 2.6 * len(curves)), sharex=True, sharey=True)
    axes = np.atleast_1d(axes)
    s = ra.s
    # the largest s̈ jumps of the toppra-lp profile, like the seed's Sp1–Sp3 (at least 5 % of the path apart)
    jumps = np.abs(np.diff(ra.a))
    picked: list[int] = []
    for k in np.argsort(jumps)[::-1]:
        if len(picked) == 3 or jumps[k] < 0.1 * (ra.a.max() - ra.a.min()):
            break
        if all(abs(s[k + 1] - s[j + 1]) > 0.05 * (s[-1] - s[0]) for j in picked):
            picked.append(int(k))
    circle = problem.path.name == "circle"
    for ax, (label, prof, color) in zip(axes, curves, strict=True):
        ax.step(prof.s[:-1], prof.a, where="post", color=color, lw=1.2, label=f"{label}, T = {prof.duration:.4f} s")
        for i, k in enumerate(sorted(picked)):
            ax.axvline(s[k + 1], color="gray", lw=0.8, ls=":")
            ax.annotate(
                f"Sp{i + 1}",
                (s[k + 1], 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, -12),
                textcoords="offset points",
                fontsize=9,
                color="dimgray",
            )
        ax.set_ylabel("s̈ [m/s²]" if circle else "s̈ [1/s²]")
        ax.legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("path coordinate s [m]" if circle else "path coordinate s [–]")
    axes[-1].set_xlim(s[0], s[-1])
    axes[0].set_title(title)
    return save_figure(fig, path)


def optimum_torques_figure(problem: Problem, saved: SavedProfiles, path: Path, title: str, dt: float) -> Path | None:
    """Seed Fig. 8: joint torques τ_j(t) of the toppra-lp optimum (RNEA on samples every ``dt`` s) and limits."""
    from ..trajectory import Trajectory

    ra = saved.profile("toppra-lp|none|CLARABEL")
    if ra is None:
        return None
    plt = pyplot()
    traj = Trajectory(problem.robot, problem.path, ra).sample(dt)
    robot = problem.robot
    n = robot.dof
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 + 1.6 * n), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(traj.t, traj.tau[:, j], color=f"C{j}", lw=1.3, label=f"τ{j + 1} (RNEA + friction)")
        ax.axhline(robot.torque_upper[j], color="black", ls="--", lw=0.9, label="limits ±τmax")
        ax.axhline(robot.torque_lower[j], color="black", ls="--", lw=0.9)
        ax.set_ylabel(f"τ{j + 1} [N·m]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    axes[-1, 0].set_xlabel("time t [s]")
    axes[0, 0].set_title(title)
    return save_figure(fig, path)


def saved_smoothing_figures(problem: Problem, saved: SavedProfiles, folder: Path) -> list[Path]:
    """The smoothing figures from :mod:`cvxtopp.bench.figures` (seed Figs. 9–12), when the profiles were saved."""
    original = saved.profile("toppra-lp|none|CLARABEL")
    bez = saved.profile("toppra-lp|bezier|CLARABEL")
    imp = saved.profile("toppra-lp|improved-bezier|CLARABEL")
    if original is None or bez is None or imp is None:
        return []
    try:
        written = smoothing_figures(problem, original, bez, imp, folder)
    except OSError:  # a file that cannot be written (a full disk) stops the report; the previous one stays
        raise
    except Exception as exc:  # a figure that cannot be drawn must not stop the report
        log.warning("smoothing figures failed: %s", exc)
        return []
    return [Path(p) for p in written or []]


# ----------------------------------------------------------------------------- from the rows
def times_figure(repro: pd.DataFrame, path: Path, title: str) -> Path | None:
    """Seed Fig. 13 as points: the times of the original, bezier and improved-bezier curves, ours (collocation, as
    the seed, and certified) beside the seed's."""
    if repro.empty:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    x = np.arange(len(repro))
    series = [("ours", "cvxtopp toppra-lp, collocation", "tab:green", "o", -0.12)]
    if repro["ours, certified"].notna().any():
        series.append(("ours, certified", "cvxtopp toppra-lp, certified", "tab:blue", "s", 0.0))
    series.append(("seed", "seed (Fig. 13)", "tab:gray", "D", 0.12))
    for column, label, color, marker, shift in series:
        y = repro[column].to_numpy(float)
        ax.plot(x + shift, y, ls="none", marker=marker, ms=7, color=color, label=label)
        for xi, yi in zip(x + shift, y, strict=True):
            if np.isfinite(yi):
                ax.annotate(f"{yi:.4f}", (xi, yi), xytext=(0, 6), textcoords="offset points", ha="center", fontsize=7)
    ax.set_xticks(x, repro["curve"])
    ax.set_xlim(-0.5, len(repro) - 0.5)
    low, high = ax.get_ylim()
    ax.set_ylim(low, high + 0.12 * (high - low))  # room for the labels above the points
    ax.set_ylabel("trajectory time T [s]")
    ax.set_xlabel("curve")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    return save_figure(fig, path)


def _finish(fig: Figure, ax: Axes, path: Path, title: str, xlabel: str, ylabel: str) -> Path:
    """Axis labels, title and a legend outside the axes on the right, then the figure saved to ``path``."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return save_figure(fig, path)


def runtime_figure(runtime: pd.DataFrame, slopes: dict[str, float], path: Path, title: str) -> Path | None:
    """Runtime against N (log–log), one line per column of ``runtime``, labelled with its fitted slope."""
    if runtime.empty:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for i, col in enumerate(runtime.columns):
        series = runtime[col].dropna()
        if series.empty:
            continue
        marker = "s" if "external" in col else "o"
        ax.loglog(
            series.index,
            series.to_numpy(),
            marker=marker,
            color=f"C{i}",
            lw=1.3,
            label=f"{col} (slope {slopes[col]:.2f})" if np.isfinite(slopes.get(col, math.nan)) else f"{col} (1 N)",
        )
    return _finish(
        fig, ax, path, title, "grid size N [intervals]", "total_time_s (coefficients + build + solve + checks) [s]"
    )


def gap_figure(gaps: pd.DataFrame, path: Path, title: str) -> Path | None:
    """T/T_socp − 1 against N (log–log; only the positive gaps, without the other SOCP solvers)."""
    data = gaps.where(gaps > 0)
    if data.dropna(how="all").empty:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    data = data[[c for c in data.columns if not c.startswith("socp [")]]  # solver precision: see the solver table
    markers = ("o", "s", "^", "D", "v", "x", "+")
    styles = ("-", "--", ":", "-.")
    for i, col in enumerate(data.columns):
        series = data[col].dropna()
        if series.empty:
            continue
        ax.loglog(
            series.index,
            100.0 * series.to_numpy(),
            marker=markers[i % len(markers)],
            ls=styles[i % len(styles)],
            ms=9 - i,
            mfc="none",
            color=f"C{i}",
            lw=1.3,
            label=col,
        )
    return _finish(fig, ax, path, title, "grid size N [intervals]", "gap T / T_socp − 1 [%]")


def tradeoff_figure(trade: pd.DataFrame, path: Path, title: str) -> Path | None:
    """Duration penalty [%, linear] against torque_jump for every smoothed row
    (:func:`~cvxtopp.bench.tables.tradeoff_rows`), one panel per base (the unsmoothed method it smooths)."""
    if trade.empty:
        return None
    plt = pyplot()
    bases = sorted(str(b) for b in trade["base"].unique())
    fig, axes = plt.subplots(1, len(bases), figsize=(4.6 * len(bases) + 1.8, 4.2), sharey=True, squeeze=False)
    styles = {
        "bezier": ("tab:blue", "v", 70),
        "improved-bezier": ("tab:red", "o", 40),
        "smooth-socp": ("tab:purple", "D", 22),
    }
    for ax, base in zip(axes[0], bases, strict=True):
        for name, group in trade[trade["base"] == base].groupby("curve"):
            color, marker, size = styles.get(str(name), ("black", ".", 30))
            ax.scatter(
                group["torque_jump"],
                100.0 * group["penalty"],
                facecolors="none" if name != "smooth-socp" else color,
                edgecolors=color,
                marker=marker,
                s=size,
                label=f"{name} ({len(group)} runs)",
            )
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_title(f"{base} base", fontsize=10)
        ax.set_xlabel("torque_jump = max |Δτ_j| / τmax_j [–]")
        ax.legend(loc="upper right", fontsize=8)
    axes[0, 0].set_ylabel("duration penalty T / T_base − 1 [%]")
    fig.suptitle(title)
    return save_figure(fig, path)


def _circle_sweep(frame: pd.DataFrame) -> pd.DataFrame:
    """The unsmoothed solved rows on the seed's circle (torque limits only), each with its ``curve`` label."""
    ok = with_reference(frame)
    if ok.empty:
        return ok
    circ = ok[(ok["path"] == "circle") & (ok["limits"] == "torque") & (ok["smoother"] == "none")]
    circ = circ[circ["solver"].isin(["CLARABEL", "external", "exact"])]
    kind = np.where(circ["scheme"] == "interpolation", "certified", circ["scheme"])
    circ = circ.assign(curve=circ["run"] + " · " + np.where(circ["external"].astype(bool), "peer", kind))
    return circ


def _sweep_figure(frame: pd.DataFrame, column: str, path: Path, title: str, ylabel: str, log_y: bool) -> Path | None:
    """``column`` against N (log x) on the seed's circle, one line per run and scheme; None with < 2 grid sizes."""
    circ = _circle_sweep(frame)
    if circ.empty or circ["N"].nunique() < 2:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.4))
    for curve, grp in circ.groupby("curve", sort=True):
        grp = grp.sort_values("N")
        y = grp[column].astype(float).to_numpy()
        if log_y:
            y = np.maximum(y, FLOOR)
        dashed = "collocation" in curve or "midpoint" in curve
        ax.plot(grp["N"], y, marker="o", ms=3, lw=1.2, ls="--" if dashed else "-", label=curve)
    ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
        ax.axhline(CONTINUOUS_LIMIT, color="k", lw=0.8, ls=":", label=f"certificate {CONTINUOUS_LIMIT:g}")
    ax.set_xlabel("grid intervals N")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7)
    return save_figure(fig, path)


def excess_figure(frame: pd.DataFrame, path: Path) -> Path | None:
    """Log–log: the excess between grid points against N on the seed's circle, per run and scheme."""
    return _sweep_figure(
        frame,
        "continuous_violation",
        path,
        "Excess between grid points against N — seed circle",
        "continuous_violation (fraction of the limit)",
        log_y=True,
    )


def duration_figure(frame: pd.DataFrame, path: Path) -> Path | None:
    """T against N on the seed's circle: collocation from below, certified from above."""
    return _sweep_figure(frame, "duration", path, "Duration against N — seed circle", "T [s]", log_y=False)
