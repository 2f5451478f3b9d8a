"""The benchmark report: ``reports/README.md``, ``reports/figures/*.png`` and the raw CSV.

This module and :mod:`cvxtopp.bench.figures` are the only ones that import matplotlib (with the ``Agg`` backend).
:func:`rebuild_report` needs only the results CSV (and, for the seed-style figures, the saved profiles under
``profiles/`` and ``run_info.json`` next to it); it never solves anything. Every file is written atomically
(temporary file in the same folder, then a rename).

Figures (seed = Shen et al., the paper this project starts from):

* ``fig06_phase_plane.png`` — (s, ṡ) with the maximum velocity curve, the controllable sets (red) and the
  reachable sets (blue) of toppra-lp, and the optimum (seed Fig. 6);
* ``fig07_sdd.png`` — s̈(s) of the optimum (seed Fig. 7);
* ``fig08_torques.png`` — joint torques τ_j(t) of the optimum with their limits (seed Fig. 8);
* the smoothing figures of :mod:`cvxtopp.bench.figures` (seed Figs. 9–12), when that module is available;
* ``fig13_times.png`` — the three curves' times, ours beside the seed's (seed Fig. 13);
* ``runtime_vs_n.png`` — runtime against N, log–log, with the fitted slope per method;
* ``gap_vs_n.png`` — T/T_socp − 1 against N, log–log;
* ``smoothing_tradeoff.png`` — duration penalty against torque_jump for every smoothed row.
"""

from __future__ import annotations

import json
import logging
import math
import os
import platform
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..trajectory import atomic_write_text
from .continuity import duration_figure, excess_figure, feasibility_findings, feasibility_table
from .figures import pyplot, save_figure, smoothing_figures
from .runner import COLUMNS, RESULTS_CSV, load_rows, run_label
from .suites import Scenario, Suite, build_path, build_robot, builtin_suites

if TYPE_CHECKING:
    from ..problem import Problem
    from ..result import Profile

log = logging.getLogger(__name__)

__all__ = [
    "rebuild_report",
    "write_run_info",
    "environment",
    "maximum_velocity_curve",
    "fit_slope",
    "SEED_TIMES",
]

#: the seed's Fig. 13: original (TOPP-RA), bezier, improved-bezier durations [s] on its two-link circle.
SEED_TIMES = {"none": 1.4788, "bezier": 1.5048, "improved-bezier": 1.4975}
RUN_INFO = "run_info.json"
FIG_DIR = "figures"
OK_STATUSES = ("optimal", "inaccurate")


# ----------------------------------------------------------------------------- environment
def _version(dist: str) -> str:
    try:
        return version(dist)
    except PackageNotFoundError:
        return "not installed"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def environment() -> dict[str, str]:
    """Versions of cvxtopp and its solvers and peers, CPU, cores, Python and the UTC date."""
    env = {
        name: _version(dist)
        for name, dist in (
            ("cvxtopp", "cvxtopp"),
            ("cvxpy", "cvxpy"),
            ("clarabel", "clarabel"),
            ("pinocchio", "pin"),
            ("numpy", "numpy"),
            ("scipy", "scipy"),
            ("pandas", "pandas"),
            ("toppra (peer)", "toppra"),
            ("copp-py (peer)", "copp-py"),
            ("example-robot-data", "example-robot-data"),
        )
    }
    try:
        from ..formulations.base import conic_solvers

        env["CVXPY conic solvers"] = ", ".join(conic_solvers())
    except Exception:  # noqa: BLE001 - informational only
        pass
    env["python"] = platform.python_version()
    env["CPU"] = f"{_cpu()} ({os.cpu_count()} logical cores visible)"
    env["OS"] = platform.platform()
    env["date (UTC)"] = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M")
    return env


def _scenario_dict(scn: Scenario) -> dict[str, object]:
    from dataclasses import asdict

    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(scn).items()}


def write_run_info(out: Path, suite: Suite, notices: list[str], *, wall_time_s: float, jobs: int) -> Path:
    """Record the run's environment, suite, notices and wall time in ``out/run_info.json``."""
    info = {
        "suite": suite.name,
        "suite_description": suite.description,
        "suite_source": suite.source,
        "dt": suite.dt,
        "wall_time_s": wall_time_s,
        "jobs": jobs,
        "environment": environment(),
        "notices": list(notices),
        "scenarios": [_scenario_dict(s) for s in suite.scenarios],
    }
    path = Path(out) / RUN_INFO
    atomic_write_text(path, json.dumps(info, indent=2, ensure_ascii=False) + "\n")
    return path


def _read_run_info(folder: Path) -> dict[str, object]:
    path = folder / RUN_INFO
    if path.is_file():
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            log.warning("%s is not valid JSON; ignored", path)
    return {}


def _scenarios(info: dict[str, object]) -> dict[str, Scenario]:
    found: dict[str, Scenario] = {}
    for suite in builtin_suites().values():
        found.update({s.name: s for s in suite.scenarios})
    for entry in info.get("scenarios", []):  # type: ignore[union-attr]
        try:
            scn = Scenario(**{k: tuple(v) if isinstance(v, list) else v for k, v in dict(entry).items()})
            found[scn.name] = scn
        except Exception as exc:  # noqa: BLE001 - a stale run_info must not stop the report
            log.warning("run_info scenario ignored: %s", exc)
    return found


# ----------------------------------------------------------------------------- helpers
def fit_slope(n: np.ndarray, t: np.ndarray) -> float:
    """Least-squares slope p of log t = p·log N + c (NaN with fewer than 2 valid points)."""
    n = np.asarray(n, dtype=float)
    t = np.asarray(t, dtype=float)
    ok = np.isfinite(n) & np.isfinite(t) & (n > 0) & (t > 0)
    if ok.sum() < 2 or np.unique(n[ok]).size < 2:
        return math.nan
    return float(np.polyfit(np.log(n[ok]), np.log(t[ok]), 1)[0])


def maximum_velocity_curve(problem: Problem, iterations: int = 200) -> np.ndarray:
    """The maximum velocity curve: largest b̂_k with some s̈ satisfying every row at constraint point k.

    Bisection on b̂ ∈ [0, b_upper_k], vectorised over the points; for fixed b̂ every row is an interval on s̈, and
    the point is feasible when their intersection is non-empty. Shape (N,) [(path units/s)²].
    """
    rows = problem.rows
    F, G, H, lo, hi = rows.F, rows.G, rows.H, rows.lo, rows.hi
    cap = (
        np.minimum(problem.b_upper[:-1], problem.b_upper[1:]) if problem.scheme == "midpoint" else problem.b_upper[:-1]
    )

    def feasible(b: np.ndarray) -> np.ndarray:
        rest = G * b[:, None] + H * np.sqrt(b)[:, None]
        tiny = np.abs(F) <= 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            u1 = (lo - rest) / np.where(tiny, 1.0, F)
            u2 = (hi - rest) / np.where(tiny, 1.0, F)
        a_lo = np.where(tiny, -np.inf, np.minimum(u1, u2)).max(axis=1)
        a_hi = np.where(tiny, np.inf, np.maximum(u1, u2)).min(axis=1)
        static_ok = np.where(tiny, (rest >= lo - 1e-12) & (rest <= hi + 1e-12), True).all(axis=1)
        return static_ok & (a_lo <= a_hi)

    top = cap.copy()
    good = np.zeros_like(top)
    done = feasible(top)
    lo_b, hi_b = good.copy(), top.copy()
    for _ in range(iterations):
        mid = 0.5 * (lo_b + hi_b)
        ok = feasible(mid)
        lo_b = np.where(ok, mid, lo_b)
        hi_b = np.where(ok, hi_b, mid)
    return np.where(done, top, lo_b)


def _fmt(value: object, spec: str = ".4g") -> str:
    if isinstance(value, (float, np.floating)):
        return "–" if not np.isfinite(value) else format(float(value), spec)
    return str(value)


def _pct(value: float, digits: int = 3) -> str:
    return "–" if not np.isfinite(value) else f"{100.0 * value:+.{digits}f} %"


def _ok(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[frame["status"].isin(OK_STATUSES)]


def _md_table(frame: pd.DataFrame) -> str:
    if frame.empty:
        return "_(no rows)_\n"
    return frame.to_markdown(index=False, disable_numparse=True) + "\n"


# ----------------------------------------------------------------------------- saved profiles
class _Saved:
    """Profiles saved by the runner for one unit (``profiles/<scenario>__N<N>.npz``)."""

    def __init__(self, folder: Path, rel: str) -> None:
        self.rel = rel
        with np.load(folder / rel) as data:
            self.arrays = {k: data[k] for k in data.files}
        self.s = self.arrays["s"]

    def profile(self, key: str) -> Profile | None:
        from ..result import Profile

        b, a = self.arrays.get(f"{key}::b"), self.arrays.get(f"{key}::a")
        if b is None or a is None:
            return None
        return Profile(self.arrays.get(f"{key}::s", self.s), b, a)  # a certified run has its own (refined) grid


def _figure_unit(frame: pd.DataFrame, folder: Path) -> tuple[str, int, _Saved] | None:
    """The unit whose profiles the seed-style figures show: the circle at the largest N with saved profiles."""
    keyed = frame[frame["profile_key"].astype(str).str.len() > 0]
    if keyed.empty:
        return None
    keyed = keyed.assign(_circle=keyed["path"] == "circle")
    keyed = keyed.sort_values(["_circle", "N"], ascending=[False, False])
    for _, row in keyed.iterrows():
        rel = str(row["profile_key"]).split("#")[0]
        if (folder / rel).is_file():
            try:
                return str(row["scenario"]), int(row["N"]), _Saved(folder, rel)
            except (OSError, ValueError, KeyError) as exc:
                log.warning("could not read %s: %s", rel, exc)
    return None


# ----------------------------------------------------------------------------- figures
def _fig_phase_plane(problem: Problem, saved: _Saved, path: Path, title: str) -> str | None:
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
    return save_figure(fig, path).name


def _fig_sdd(problem: Problem, saved: _Saved, path: Path, title: str) -> str | None:
    ra = saved.profile("toppra-lp|none|CLARABEL")
    if ra is None:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.8))
    s = ra.s
    ax.step(s[:-1], ra.a, where="post", color="tab:green", lw=1.4, label="toppra-lp optimum")
    socp = saved.profile("socp|none|CLARABEL")
    if socp is not None:
        ax.step(socp.s[:-1], socp.a, where="post", color="tab:orange", lw=1.0, ls="--", label="socp optimum")
    # mark the largest s̈ jumps of the toppra-lp profile, like the seed's Sp1–Sp3 (at least 5 % of the path apart)
    jumps = np.abs(np.diff(ra.a))
    picked: list[int] = []
    for k in np.argsort(jumps)[::-1]:
        if len(picked) == 3 or jumps[k] < 0.1 * (ra.a.max() - ra.a.min()):
            break
        if all(abs(s[k + 1] - s[j + 1]) > 0.05 * (s[-1] - s[0]) for j in picked):
            picked.append(int(k))
    for i, k in enumerate(sorted(picked)):
        ax.axvline(s[k + 1], color="gray", lw=0.8, ls=":")
        ax.annotate(
            f"Sp{i + 1}",
            (s[k + 1], ax.get_ylim()[1]),
            xytext=(3, -12),
            textcoords="offset points",
            fontsize=9,
            color="dimgray",
        )
    ax.set_xlabel("path coordinate s [m]" if problem.path.name == "circle" else "path coordinate s [–]")
    ax.set_ylabel("path acceleration s̈ [m/s²]" if problem.path.name == "circle" else "path acceleration s̈ [1/s²]")
    ax.set_xlim(s[0], s[-1])
    ax.set_title(title)
    ax.legend(loc="lower right")
    return save_figure(fig, path).name


def _fig_torques(problem: Problem, saved: _Saved, path: Path, title: str, dt: float) -> str | None:
    from ..trajectory import sample

    ra = saved.profile("toppra-lp|none|CLARABEL")
    if ra is None:
        return None
    plt = pyplot()
    traj = sample(problem, ra, dt=dt)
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
    return save_figure(fig, path).name


def _fig_times(repro: pd.DataFrame, path: Path, title: str) -> str | None:
    if repro.empty:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    x = np.arange(len(repro))
    width = 0.38
    ours = ax.bar(x - width / 2, repro["ours"], width, color="tab:green", label="cvxtopp toppra-lp")
    seed = ax.bar(x + width / 2, repro["seed"], width, color="tab:gray", label="seed (Fig. 13)")
    for bars in (ours, seed):
        for bar in bars:
            h = bar.get_height()
            if np.isfinite(h):
                ax.annotate(f"{h:.4f}", (bar.get_x() + bar.get_width() / 2, h), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, repro["curve"])
    low = float(np.nanmin(np.concatenate([repro["ours"].to_numpy(float), repro["seed"].to_numpy(float)])))
    high = float(np.nanmax(np.concatenate([repro["ours"].to_numpy(float), repro["seed"].to_numpy(float)])))
    ax.set_ylim(low - 0.05 * (high - low + 0.02) - 0.02, high + 0.02)
    ax.set_ylabel("trajectory time T [s]")
    ax.set_xlabel("curve")
    ax.set_title(title)
    ax.legend(loc="upper left")
    return save_figure(fig, path).name


def _fig_runtime(runtime: pd.DataFrame, slopes: dict[str, float], path: Path, title: str) -> str | None:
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
    ax.set_xlabel("grid size N [intervals]")
    ax.set_ylabel("runtime (coefficients + build + solve) [s]")
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return save_figure(fig, path).name


def _fig_gap(gaps: pd.DataFrame, path: Path, title: str) -> str | None:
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
    ax.set_xlabel("grid size N [intervals]")
    ax.set_ylabel("gap T / T_socp − 1 [%]")
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return save_figure(fig, path).name


def _fig_tradeoff(trade: pd.DataFrame, path: Path, title: str) -> str | None:
    if trade.empty:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    styles = {
        "bezier": ("tab:blue", "v"),
        "improved-bezier": ("tab:red", "o"),
        "smooth-socp": ("tab:purple", "D"),
        "original": ("tab:gray", "x"),
    }
    sizes = {"bezier": 70, "improved-bezier": 40, "smooth-socp": 22}
    for name, group in trade.groupby("curve"):
        color, marker = styles.get(str(name), ("black", "."))
        ax.scatter(
            group["torque_jump"],
            100.0 * group["penalty"],
            facecolors="none" if name != "smooth-socp" else color,
            edgecolors=color,
            marker=marker,
            s=sizes.get(str(name), 30),
            label=f"{name} ({len(group)} runs)",
        )
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=0.1)  # linear within ±0.1 %, logarithmic beyond: outliers stay visible
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set_xlabel("torque_jump = max |Δτ_j| / τmax_j at grid points [–]")
    ax.set_ylabel("duration penalty T / T_original − 1 [%] (symlog)")
    values = 100.0 * trade["penalty"].to_numpy(dtype=float)
    values = values[np.isfinite(values)]
    if values.size:
        ax.set_ylim(min(-0.05, 1.5 * values.min()), max(0.5, 1.8 * values.max()))
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return save_figure(fig, path).name


def _smoothing_figures(problem: Problem, saved: _Saved, folder: Path) -> list[str]:
    """The smoothing figures from :mod:`cvxtopp.bench.figures` (seed Figs. 9–12), when the profiles were saved."""
    original = saved.profile("toppra-lp|none|CLARABEL")
    bez = saved.profile("toppra-lp|bezier|CLARABEL")
    imp = saved.profile("toppra-lp|improved-bezier|CLARABEL")
    if original is None or bez is None or imp is None:
        return []
    names: list[str] = []
    try:
        written = smoothing_figures(problem, original, bez, imp, folder)
    except Exception as exc:  # noqa: BLE001 - a figure must not stop the report
        log.warning("smoothing figures failed: %s", exc)
        return []
    for p in written or []:
        names.append(Path(p).name)
    return names


# ----------------------------------------------------------------------------- tables
def _repro_table(frame: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """toppra-lp none/bezier/improved-bezier on the circle at N=1000 (or the largest N) beside the seed."""
    circ = _ok(frame[(frame["path"] == "circle") & (frame["method"] == "toppra-lp") & (frame["solver"] == "CLARABEL")])
    circ = circ[circ["limits"] == "torque"]
    cert = circ[circ["scheme"] == "interpolation"]
    if (circ["scheme"] == "collocation").any():  # the seed's scheme; else the certified runs alone
        circ = circ[circ["scheme"] == "collocation"]
    if circ.empty:
        return pd.DataFrame(), ""
    N = 1000 if (circ["N"] == 1000).any() else int(circ["N"].max())
    sub = circ[circ["N"] == N]
    sub_cert = cert[cert["N"] == N]
    base = sub[sub["smoother"] == "none"]["duration"]
    t0 = float(base.iloc[0]) if not base.empty else math.nan
    rows = []
    for curve, seed_t in SEED_TIMES.items():
        hit = sub[sub["smoother"] == curve]
        ours = float(hit["duration"].iloc[0]) if not hit.empty else math.nan
        hit_cert = sub_cert[sub_cert["smoother"] == curve]
        rows.append(
            {
                "curve": "original" if curve == "none" else curve,
                "ours": ours,
                "ours, certified": float(hit_cert["duration"].iloc[0]) if not hit_cert.empty else math.nan,
                "excess (ours)": float(hit["continuous_violation"].iloc[0]) if not hit.empty else math.nan,
                "excess (certified)": float(hit_cert["continuous_violation"].iloc[0])
                if not hit_cert.empty
                else math.nan,
                "seed": seed_t,
                "ours − seed": ours - seed_t,
                "ours / seed − 1": ours / seed_t - 1,
                "penalty (ours)": ours / t0 - 1 if curve != "none" else 0.0,
                "penalty (seed)": seed_t / SEED_TIMES["none"] - 1 if curve != "none" else 0.0,
                "torque_jump": float(hit["torque_jump"].iloc[0]) if not hit.empty else math.nan,
                "grid_violation": float(hit["grid_violation"].iloc[0]) if not hit.empty else math.nan,
            }
        )
    return pd.DataFrame(rows), f"N = {N}"


def _runtime_table(frame: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, float], str]:
    """total_time_s by N for the circle (torque limits only), one column per method/solver."""
    circ = _ok(frame[(frame["path"] == "circle") & (frame["limits"] == "torque") & (frame["smoother"] == "none")])
    if circ.empty or circ["N"].nunique() < 2:
        return pd.DataFrame(), {}, ""
    scenario = circ["scenario"].iloc[0]
    circ = circ[circ["scenario"] == scenario]
    circ = circ.assign(label=circ.apply(run_label, axis=1))
    table = circ.pivot_table(index="N", columns="label", values="total_time_s", aggfunc="first").sort_index()
    slopes = {col: fit_slope(table.index.to_numpy(), table[col].to_numpy()) for col in table.columns}
    return table, slopes, str(scenario)


def _gap_table(frame: pd.DataFrame, scenario: str) -> pd.DataFrame:
    circ = _ok(frame[(frame["scenario"] == scenario) & (frame["smoother"] == "none")])
    circ = circ[~((circ["method"] == "socp") & (circ["solver"] == "CLARABEL"))]
    if circ.empty:
        return pd.DataFrame()
    circ = circ.assign(label=circ.apply(run_label, axis=1))
    return circ.pivot_table(index="N", columns="label", values="gap", aggfunc="first").sort_index()


def _tradeoff_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Penalty and jump of every smoothed row against its own base (the unsmoothed row of the same method)."""
    ok = _ok(frame)
    out = []
    for (scn, N), unit in ok.groupby(["scenario", "N"]):
        for method in ("socp", "toppra-lp"):
            base = unit[(unit["method"] == method) & (unit["smoother"] == "none") & (unit["solver"] == "CLARABEL")]
            if base.empty:
                continue
            t0 = float(base["duration"].iloc[0])
            for _, row in unit[(unit["method"] == method) & (unit["smoother"] != "none")].iterrows():
                out.append(
                    {
                        "scenario": scn,
                        "N": N,
                        "base": method,
                        "curve": row["smoother"],
                        "penalty": row["duration"] / t0 - 1,
                        "torque_jump": row["torque_jump"],
                        "grid_violation": row["grid_violation"],
                    }
                )
        ss = unit[unit["method"] == "smooth-socp"]
        base = unit[(unit["method"] == "toppra-lp") & (unit["smoother"] == "none") & (unit["solver"] == "CLARABEL")]
        if base.empty:
            base = unit[(unit["method"] == "socp") & (unit["smoother"] == "none") & (unit["solver"] == "CLARABEL")]
        if not ss.empty and not base.empty:
            t0 = float(base["duration"].iloc[0])
            row = ss.iloc[0]
            out.append(
                {
                    "scenario": scn,
                    "N": N,
                    "base": str(base["method"].iloc[0]),
                    "curve": "smooth-socp",
                    "penalty": row["duration"] / t0 - 1,
                    "torque_jump": row["torque_jump"],
                    "grid_violation": row["grid_violation"],
                }
            )
    return pd.DataFrame(out)


_MAIN_COLS = [
    "N",
    "run",
    "status",
    "feasibility",
    "duration",
    "gap",
    "torque_jump",
    "torque_rate",
    "grid_violation",
    "continuous_violation",
    "build_time_s",
    "solve_time_s",
    "total_time_s",
    "iterations",
]


def _main_table(unit: pd.DataFrame) -> pd.DataFrame:
    t = unit.assign(run=unit.apply(run_label, axis=1))
    t = t[_MAIN_COLS].copy()
    for col in ("duration",):
        t[col] = t[col].map(lambda v: _fmt(v, ".6f"))
    t["gap"] = t["gap"].map(lambda v: _pct(v, 4))
    for col in ("torque_jump", "torque_rate", "grid_violation", "continuous_violation"):
        t[col] = t[col].map(lambda v: _fmt(v, ".3g"))
    for col in ("build_time_s", "solve_time_s", "total_time_s"):
        t[col] = t[col].map(lambda v: _fmt(v, ".4f"))
    return t


def _summary_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One line per run kind (method + smoother + solver) over every scenario and N."""
    if frame.empty:
        return pd.DataFrame()
    t = frame.assign(run=frame.apply(run_label, axis=1))
    out = []
    for run, grp in t.groupby("run", sort=False):
        ok = _ok(grp)
        out.append(
            {
                "run": run,
                "runs": len(grp),
                "optimal": int((grp["status"] == "optimal").sum()),
                "inaccurate": int((grp["status"] == "inaccurate").sum()),
                "failed": int((~grp["status"].isin(OK_STATUSES)).sum()),
                "gap median": _pct(ok["gap"].median(), 4) if not ok.empty else "–",
                "gap worst": _pct(ok["gap"].max(), 4) if not ok.empty else "–",
                "torque_jump median": _fmt(ok["torque_jump"].median(), ".3g") if not ok.empty else "–",
                "grid_violation worst": _fmt(ok["grid_violation"].max(), ".2g") if not ok.empty else "–",
                "continuous_violation median": _fmt(ok["continuous_violation"].median(), ".3g")
                if not ok.empty
                else "–",
                "total_time_s median": _fmt(ok["total_time_s"].median(), ".4g") if not ok.empty else "–",
            }
        )
    return pd.DataFrame(out)


def _failure_table(frame: pd.DataFrame) -> pd.DataFrame:
    bad = frame[~frame["status"].isin(OK_STATUSES)]
    if bad.empty:
        return bad
    bad = bad.assign(run=bad.apply(run_label, axis=1))
    return bad[["scenario", "N", "run", "status", "error"]]


# ----------------------------------------------------------------------------- findings
def _findings(
    frame: pd.DataFrame, repro: pd.DataFrame, runtime: pd.DataFrame, slopes: dict[str, float], trade: pd.DataFrame
) -> list[str]:
    """Sentences computed from the rows: every claim carries its number."""
    out: list[str] = []
    ok = _ok(frame)
    n_fail = int((~frame["status"].isin(OK_STATUSES)).sum())
    n_inacc = int((frame["status"] == "inaccurate").sum())
    out.append(
        f"{len(frame)} runs: {len(frame) - n_fail - n_inacc} optimal, {n_inacc} inaccurate (the solver said"
        " 'almost solved', or the limits are exceeded by more than 1e-6),"
        f" {n_fail} failed."
    )
    if n_fail:
        top = (
            frame[~frame["status"].isin(OK_STATUSES)].groupby(["method", "status"]).size().sort_values(ascending=False)
        )
        parts = [f"{m} {s}: {c}" for (m, s), c in top.head(4).items()]
        first = frame[~frame["status"].isin(OK_STATUSES)]["error"].iloc[0]
        out.append(f"Failures by method and status: {'; '.join(parts)}. First error: `{first[:140]}`.")
    if n_inacc:
        inacc = frame[frame["status"] == "inaccurate"]
        parts = [f"{s}: {c}" for s, c in inacc.groupby("scenario").size().items()]
        out.append(f"Inaccurate runs by scenario: {', '.join(parts[:8])}.")
    if not repro.empty:
        r0 = repro.iloc[0]
        out.append(
            f"Seed reproduction (toppra-lp, circle): T = {r0['ours']:.4f} s against the seed's {r0['seed']:.4f} s"
            f" ({_pct(r0['ours / seed − 1'], 2)})."
        )
        if repro["ours"].notna().all():
            order = " < ".join(repro.sort_values("ours")["curve"])
            seed_order = " < ".join(repro.sort_values("seed")["curve"])
            out.append(f"Duration order, ours: {order}; the seed's: {seed_order}.")
        for _, r in repro.iloc[1:].iterrows():
            if np.isfinite(r["ours"]):
                out.append(
                    f"{r['curve']}: T = {r['ours']:.4f} s, penalty {_pct(r['penalty (ours)'], 2)} over the original"
                    f" (seed {_pct(r['penalty (seed)'], 2)}); torque_jump {r0['torque_jump']:.3g}"
                    f" → {r['torque_jump']:.3g},"
                    f" grid_violation {r['grid_violation']:.2g}."
                )
    ra = ok[(ok["method"] == "toppra-lp") & (ok["smoother"] == "none") & (ok["solver"] == "CLARABEL")]
    if not ra.empty and ra["gap"].notna().any():
        worst = ra.loc[ra["gap"].idxmax()]
        below = int((ra["gap"] < -1e-7).sum())
        out.append(
            f"toppra-lp (CVXPY stage LPs) is at least as long as the SOCP (to 1e-7 relative) in {len(ra) - below}"
            f" of {len(ra)} units; its largest gap is {_pct(worst['gap'], 4)} ({worst['scenario']}, N = {worst['N']})."
        )
        circ = ra[ra["path"] == "circle"].sort_values("N")
        circ = circ[circ["limits"] == "torque"]
        if len(circ) >= 2:
            out.append(
                f"On the circle the toppra-lp gap goes from {_pct(circ['gap'].iloc[0], 4)} at N = {circ['N'].iloc[0]}"
                f" to {_pct(circ['gap'].iloc[-1], 4)} at N = {circ['N'].iloc[-1]}."
            )
    if slopes:
        parts = [f"{k}: {v:.2f}" for k, v in slopes.items() if np.isfinite(v)]
        out.append(f"Runtime slopes d log t / d log N on the circle: {', '.join(parts)}.")
        last = runtime.iloc[-1].dropna()
        if len(last) >= 2:
            fast, slow = last.idxmin(), last.idxmax()
            out.append(
                f"At N = {runtime.index[-1]} the fastest run is {fast} ({last[fast]:.3g} s) and the slowest {slow}"
                f" ({last[slow]:.3g} s), a ratio of {last[slow] / last[fast]:.1f}."
            )
    base_socp = ok[(ok["method"] == "socp") & (ok["smoother"] == "none") & (ok["solver"] == "CLARABEL")]
    for (robot, path, n), grp in base_socp.groupby(["robot", "path", "N"]):
        plain = grp[grp["limits"] == "torque"]
        if plain.empty:
            continue
        t0 = float(plain["duration"].iloc[0])
        for _, r in grp[grp["limits"] != "torque"].iterrows():
            iters = f", {r['friction_iterations']} convex–concave iterations" if r["friction_iterations"] > 0 else ""
            out.append(
                f"Limits on {robot}/{path}, N = {n} (SOCP): torque only {t0:.6f} s → {r['limits']}"
                f" {r['duration']:.6f} s ({_pct(r['duration'] / t0 - 1, 2)}{iters})."
            )
    socp = frame[(frame["method"] == "socp") & (frame["smoother"] == "none")]
    for solver in sorted(set(socp["solver"]) - {"CLARABEL"}):
        sub = socp[socp["solver"] == solver]
        okk = _ok(sub)
        ref = socp[socp["solver"] == "CLARABEL"].set_index(["scenario", "N"])
        joined = okk.set_index(["scenario", "N"]).join(ref[["total_time_s"]], rsuffix="_clarabel", how="inner")
        ratio = (joined["total_time_s"] / joined["total_time_s_clarabel"]).median() if not joined.empty else math.nan
        gap = okk["gap"].abs().max() if not okk.empty else math.nan
        out.append(
            f"SOCP with {solver}: {len(okk)}/{len(sub)} runs returned a solution"
            f" ({int((sub['status'] == 'inaccurate').sum())} inaccurate); |T/T_clarabel − 1| ≤ {_fmt(gap, '.2g')};"
            f" median time {ratio:.1f}× Clarabel's."
        )
    if not trade.empty:
        for curve in ("bezier", "improved-bezier", "smooth-socp"):
            sub = trade[trade["curve"] == curve]
            if sub.empty:
                continue
            wp = sub.loc[sub["penalty"].idxmax()]
            wj = sub.loc[sub["torque_jump"].idxmax()]
            out.append(
                f"{curve} over {len(sub)} runs: penalty median {_pct(sub['penalty'].median(), 2)}, worst"
                f" {_pct(wp['penalty'], 2)} ({wp['scenario']} N = {wp['N']}, {wp['base']} base); torque_jump median"
                f" {sub['torque_jump'].median():.3g}, worst {wj['torque_jump']:.3g} ({wj['scenario']} N = {wj['N']},"
                f" {wj['base']} base); grid_violation worst {sub['grid_violation'].max():.2g}."
            )
        imp = trade[(trade["curve"] == "improved-bezier") & (trade["base"] == "toppra-lp")].set_index(["scenario", "N"])
        ss = trade[trade["curve"] == "smooth-socp"].set_index(["scenario", "N"])
        both = imp.join(ss, lsuffix="_bez", rsuffix="_ss", how="inner")
        if not both.empty:
            diff = (1 + both["penalty_ss"]) / (1 + both["penalty_bez"]) - 1
            wins = int((diff < 0).sum())
            out.append(
                f"At δ = improved-bezier's jump, smooth-socp is shorter than toppra-lp + improved-bezier in {wins} of"
                f" {len(both)} units (median T ratio − 1 = {_pct(diff.median(), 2)}, best {_pct(diff.min(), 2)},"
                f" worst {_pct(diff.max(), 2)})."
            )
        ssr = ok[(ok["method"] == "smooth-socp") & ok["max_jump"].notna()]
        if not ssr.empty:
            within = int((ssr["torque_jump"] <= ssr["max_jump"] * (1 + 1e-6) + 1e-9).sum())
            out.append(
                f"smooth-socp kept torque_jump ≤ δ (to 1e-6 relative) in {within} of {len(ssr)} runs; δ median"
                f" {ssr['max_jump'].median():.3g}, reached jump median {ssr['torque_jump'].median():.3g}."
            )
    if not ok.empty:
        bad = ok[ok["grid_violation"] > 1e-6]
        where = "; ".join(
            f"{run_label(r)} on {r['scenario']} N = {r['N']}: {r['grid_violation']:.2g}"
            for _, r in bad.head(6).iterrows()
        )
        out.append(f"grid_violation > 1e-6 in {len(bad)} of {len(ok)} solved runs" + (f" ({where})." if where else "."))
    ext = ok[ok["external"]]
    if not ext.empty:
        for method, sub in ext.groupby("method"):
            out.append(
                f"Peer {method}: {len(sub)} runs, gap vs our SOCP median {_pct(sub['gap'].median(), 4)}"
                f" (range {_pct(sub['gap'].min(), 4)} … {_pct(sub['gap'].max(), 4)}), median runtime"
                f" {sub['total_time_s'].median():.3g} s, continuous_violation median"
                f" {sub['continuous_violation'].median():.3g} (worst {sub['continuous_violation'].max():.3g})."
            )
        ours = ok[(ok["method"] == "toppra-lp") & (ok["smoother"] == "none") & (ok["solver"] == "CLARABEL")]
        tp = ext[ext["method"] == "toppra"].set_index(["scenario", "N"])
        joined = tp.join(ours.set_index(["scenario", "N"])[["duration"]], rsuffix="_ours", how="inner")
        for limits_kind, part in joined.groupby(joined["limits"].str.contains("velocity")):
            rel = (part["duration"] / part["duration_ours"] - 1).abs().max()
            where = "with velocity limits" if limits_kind else "with torque limits only"
            out.append(
                f"toppra (seidel) and our toppra-lp agree to {rel:.2g} relative in duration over {len(part)} units"
                f" {where}."
            )
    return out


# ----------------------------------------------------------------------------- the report
def rebuild_report(csv_path: str | Path, out: str | Path | None = None) -> Path:
    """Write ``README.md``, ``figures/*.png`` and ``results.csv`` from a results CSV; returns the README path.

    Parameters
    ----------
    csv_path : path
        A ``results.csv`` written by :func:`cvxtopp.bench.runner.run_suite` (possibly cut short).
    out : path, optional
        Report folder; default the CSV's folder. Saved profiles and ``run_info.json`` are read from the CSV's
        folder.
    """
    csv_path = Path(csv_path)
    src = csv_path.parent
    out = Path(out) if out is not None else src
    out.mkdir(parents=True, exist_ok=True)
    frame = load_rows(csv_path)
    info = _read_run_info(src)
    figs = out / FIG_DIR
    dt = float(info.get("dt", 1e-3))  # type: ignore[arg-type]

    # raw CSV (normalised, atomic); the run's metadata travels with it
    atomic_write_text(out / RESULTS_CSV, frame[list(COLUMNS)].to_csv(index=False))
    if info and out.resolve() != src.resolve():
        atomic_write_text(out / RUN_INFO, json.dumps(info, indent=2, ensure_ascii=False) + "\n")

    repro, repro_n = _repro_table(frame)
    runtime, slopes, rt_scenario = _runtime_table(frame)
    gaps = _gap_table(frame, rt_scenario) if rt_scenario else pd.DataFrame()
    trade = _tradeoff_rows(frame)

    written: list[tuple[str, str]] = []  # (file, caption)
    unit = _figure_unit(frame, src)
    if unit is not None:
        scn_name, N, saved = unit
        scenarios = _scenarios(info)
        problem = None
        if scn_name in scenarios:
            from ..problem import Problem

            scn = scenarios[scn_name]
            try:
                robot = build_robot(scn)
                problem = Problem(robot, build_path(scn, robot), saved.s, scheme=scn.scheme)
            except Exception as exc:  # noqa: BLE001 - figures only
                log.warning("could not rebuild scenario %s for the figures: %s", scn_name, exc)
        if problem is not None:
            where = f"{scn_name}, N = {N}"
            for fn, name, caption in (
                (
                    _fig_phase_plane,
                    "fig06_phase_plane.png",
                    "Phase plane (seed Fig. 6): maximum velocity curve, controllable sets (red), reachable sets (blue)"
                    " and the optimum",
                ),
                (
                    _fig_sdd,
                    "fig07_sdd.png",
                    "Path acceleration s̈ of the optimum (seed Fig. 7), its three largest jumps marked Sp1–Sp3",
                ),
            ):
                got = fn(problem, saved, figs / name, f"{caption.split(' (')[0]} — {where}")
                if got:
                    written.append((got, f"{caption} — {where}."))
            got = _fig_torques(
                problem, saved, figs / "fig08_torques.png", f"Joint torques of the toppra-lp optimum — {where}", dt
            )
            if got:
                written.append(
                    (
                        got,
                        f"Joint torques of the toppra-lp optimum, RNEA at {dt * 1e3:g} ms samples, with"
                        f" the limits (seed Fig. 8) — {where}.",
                    )
                )
            captions = {
                "phase": "Original, bezier and improved-bezier profiles in the phase plane, with the smoothed windows"
                " enlarged (seed Fig. 9)",
                "sdd": "Path acceleration s̈ before and after smoothing (seed Figs. 10–11)",
                "torque": "Joint torques before and after smoothing, RNEA at 1 ms samples (seed Fig. 12)",
            }
            for name in _smoothing_figures(problem, saved, figs):
                caption = next((c for k, c in captions.items() if k in name), "Smoothing (seed Figs. 9–12)")
                written.append((name, f"{caption} — toppra-lp base, {where}."))
    if not repro.empty:
        got = _fig_times(repro, figs / "fig13_times.png", f"Time of the three curves, toppra-lp, circle {repro_n}")
        if got:
            written.append(
                (
                    got,
                    f"Trajectory time of the original, bezier and improved-bezier curves, ours beside"
                    f" the seed's (seed Fig. 13), {repro_n}; the time axis does not start at 0.",
                )
            )
    for fn, name, caption in (
        (
            excess_figure,
            "excess_vs_n.png",
            "Excess between grid points against N on the seed's circle (log–log): collocation (dashed) falls like"
            " O(Δ), toppra's Interpolation like O(Δ²); the certified runs stay below 1e-6 (dotted line).",
        ),
        (
            duration_figure,
            "duration_vs_n.png",
            "Duration against N on the seed's circle: collocation approaches the continuous optimum from below,"
            " the certified runs from above.",
        ),
    ):
        got_path = fn(frame, figs / name)
        if got_path is not None:
            written.append((got_path.name, caption))
    if not runtime.empty:
        got = _fig_runtime(runtime, slopes, figs / "runtime_vs_n.png", f"Runtime against N — {rt_scenario}")
        if got:
            written.append((got, "Runtime against N (log–log) with the least-squares slope per method."))
    if not gaps.empty:
        got = _fig_gap(gaps, figs / "gap_vs_n.png", f"Gap to the SOCP optimum against N — {rt_scenario}")
        if got:
            written.append(
                (
                    got,
                    "T/T_socp − 1 against N (log–log; only positive gaps can be shown; overlapping lines are the same"
                    " discrete problem solved by different codes).",
                )
            )
    if not trade.empty:
        got = _fig_tradeoff(trade, figs / "smoothing_tradeoff.png", "Smoothing: duration penalty vs torque jump")
        if got:
            written.append(
                (
                    got,
                    "Every smoothed run: duration penalty over its unsmoothed base against torque_jump"
                    " (smooth-socp against the toppra-lp base).",
                )
            )

    text = _markdown(frame, info, repro, repro_n, runtime, slopes, rt_scenario, gaps, trade, written)
    readme = out / "README.md"
    atomic_write_text(readme, text)
    return readme


def _markdown(
    frame: pd.DataFrame,
    info: dict[str, object],
    repro: pd.DataFrame,
    repro_n: str,
    runtime: pd.DataFrame,
    slopes: dict[str, float],
    rt_scenario: str,
    gaps: pd.DataFrame,
    trade: pd.DataFrame,
    figures: list[tuple[str, str]],
) -> str:
    lines: list[str] = []
    suite = info.get("suite", "unknown")
    lines += [f"# cvxtopp benchmark report — suite `{suite}`", ""]
    lines += [
        "Written by `cvxtopp bench` (rebuild with `cvxtopp report --from reports/results.csv`; the suites are in"
        " `benchmarks/`). toppra-lp rows run without the reachable sets; the sets of the phase-plane figure come"
        " from one extra run that no row counts. Definitions of every"
        " metric: DESIGN §2 (`duration` T [s]; `gap` = T/T_socp − 1 against the SOCP with Clarabel on the same grid;"
        " `torque_jump` = max |Δτ_j|/τmax_j at grid points; `torque_rate` [1/s]; `grid_violation` at the constraint"
        " points; `continuous_violation` on every whole interval, τ re-evaluated by RNEA (the dense check);"
        " `feasibility` certified when that is ≤ 1e-6, grid-only otherwise). Times are wall-clock seconds on a"
        " shared machine; `total_time_s` = coefficients + build + solve (+ smoothing) + the dense checks.",
        "",
    ]
    wall = info.get("wall_time_s")
    if wall is not None:
        lines += [f"Run wall time: **{float(wall):.1f} s** with `--jobs {info.get('jobs', 1)}`; {len(frame)} rows.", ""]
    lines += ["## Environment", ""]
    env = info.get("environment") or environment()
    lines += ["| item | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in dict(env).items()] + [""]  # type: ignore[arg-type]
    notices = list(info.get("notices", []))  # type: ignore[call-overload]
    if notices:
        lines += ["Notices:", ""] + [f"- {n}" for n in notices] + [""]

    lines += ["## Findings", "", "Computed from the rows below; each sentence carries its numbers.", ""]
    lines += [f"- {s}" for s in _findings(frame, repro, runtime, slopes, trade) + feasibility_findings(frame)] + [""]

    feas = feasibility_table(frame)
    if not feas.empty:
        lines += ["## Continuous-time feasibility", ""]
        lines += [
            "`excess` = `continuous_violation`: the largest relative excess of any limit (torque with friction, joint"
            " velocity, joint acceleration) anywhere on the path, τ re-evaluated by RNEA on every whole interval (16"
            " points per interval, local maxima, the path's breakpoints). `T / T_cert` = the run's duration over"
            " the certified SOCP (`socp`, interpolation, exchange rounds) of the same path and grid. Peers run their"
            " own discretisation: toppra collocation, toppra Interpolation (`toppra-interp`), copp-py's rows at both"
            " interval ends.",
            "",
            _md_table(feas),
        ]

    lines += ["## Reproduction of the seed (Fig. 13)", ""]
    if repro.empty:
        lines += ["_No toppra-lp row on the circle._", ""]
    else:
        t = repro.copy()
        t["ours"] = t["ours"].map(lambda v: _fmt(v, ".6f"))
        t["ours, certified"] = t["ours, certified"].map(lambda v: _fmt(v, ".6f"))
        for col in ("excess (ours)", "excess (certified)"):
            t[col] = t[col].map(lambda v: _fmt(v, ".2g"))
        for col in ("seed", "ours − seed"):
            t[col] = t[col].map(lambda v: _fmt(v, ".4f"))
        for col in ("ours / seed − 1", "penalty (ours)", "penalty (seed)"):
            t[col] = t[col].map(lambda v: _pct(v, 2))
        t["torque_jump"] = t["torque_jump"].map(lambda v: _fmt(v, ".3g"))
        t["grid_violation"] = t["grid_violation"].map(lambda v: _fmt(v, ".2g"))
        lines += [
            f"toppra-lp on the seed's two-link circle, {repro_n}. `ours`: collocation, as the seed (limits at the grid"
            " points only; `excess (ours)` is how far the torques leave them in between); `ours, certified`: the"
            " default interpolation scheme with its exchange rounds, every limit kept on every whole interval to"
            " 1e-6. The certified curve is the longer by the time the grid let the collocation profile take."
            " Seed times from its Fig. 13; the deltas compare the collocation column with them.",
            "",
        ]
        lines += [_md_table(t)]

    if figures:
        lines += ["## Figures", ""]
        for name, caption in figures:
            lines += [f"**{caption}**", "", f"![{caption}]({FIG_DIR}/{name})", ""]

    lines += ["## Runtime against N", ""]
    if runtime.empty:
        lines += ["_Fewer than two grid sizes on the circle._", ""]
    else:
        t = runtime.copy()
        t.loc["slope"] = pd.Series(slopes)
        t = t.reset_index().rename(columns={"index": "N"})
        t = t.map(lambda v: _fmt(v, ".4g"))
        lines += [f"`total_time_s` [s] on `{rt_scenario}`; last row: fitted slope of log t against log N.", ""]
        lines += [_md_table(t)]
        if not gaps.empty:
            g = gaps.map(lambda v: _pct(v, 4)).reset_index()
            lines += ["Gap T/T_socp − 1 on the same runs:", "", _md_table(g)]

    lines += ["## SOCP solvers", ""]
    socp = frame[(frame["method"] == "socp") & (frame["smoother"] == "none")]
    if socp.empty:
        lines += ["_No SOCP rows._", ""]
    else:
        t = socp[
            [
                "scenario",
                "N",
                "solver",
                "status",
                "solver_status",
                "duration",
                "gap",
                "iterations",
                "build_time_s",
                "solve_time_s",
                "total_time_s",
            ]
        ].copy()
        t["duration"] = t["duration"].map(lambda v: _fmt(v, ".6f"))
        t["gap"] = t["gap"].map(lambda v: _pct(v, 4))
        for col in ("build_time_s", "solve_time_s", "total_time_s"):
            t[col] = t[col].map(lambda v: _fmt(v, ".4f"))
        lines += [
            "`gap` here is against Clarabel on the same grid.",
            "",
            _md_table(t.sort_values(["scenario", "N", "solver"])),
        ]

    if not trade.empty:
        lines += ["## Smoothing at equal torque jump", ""]
        t = trade.copy()
        t["penalty"] = t["penalty"].map(lambda v: _pct(v, 3))
        t["torque_jump"] = t["torque_jump"].map(lambda v: _fmt(v, ".3g"))
        t["grid_violation"] = t["grid_violation"].map(lambda v: _fmt(v, ".2g"))
        lines += [
            "Penalty = T/T_base − 1 against the unsmoothed run of the same base; smooth-socp uses δ = the"
            " torque_jump improved-bezier reached on the toppra-lp base.",
            "",
            _md_table(t),
        ]

    lines += ["## Summary over all scenarios", ""]
    lines += [
        "Each line aggregates one kind of run over every scenario and grid size (medians and worst cases of the"
        " solved runs).",
        "",
        _md_table(_summary_table(frame)),
    ]
    failures = _failure_table(frame)
    if not failures.empty:
        lines += ["## Failed runs", "", _md_table(failures)]

    lines += ["## Results per scenario", ""]
    scn_info = {d.get("name"): d for d in info.get("scenarios", [])}  # type: ignore[union-attr]
    for scn, unit in frame.groupby("scenario", sort=False):
        first = unit.iloc[0]
        desc = scn_info.get(scn, {}).get("description", "")
        lines += [
            f"### {scn}",
            "",
            f"robot `{first['robot']}`, path `{first['path']}`, dof {first['dof']},"
            f" scheme {first['scheme']}, limits: {first['limits']}. {desc}",
            "",
        ]
        lines += [_md_table(_main_table(unit))]
    lines += ["## Columns of results.csv", "", ", ".join(f"`{c}`" for c in COLUMNS), ""]
    return "\n".join(lines)
