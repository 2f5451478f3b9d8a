"""The report of a study (a suite of ``kind = "study"``: many paths): distributions, not rows.

For every kind of run (method, stage solver, scheme, smoother) over the whole population:

* the duration gap against the best certified result of the same path and N (``gap_best``), the smoothing penalty
  against the run's own unsmoothed base, torque_jump, the continuous-time excess and the runtime, as ECDFs;
* their medians with bootstrap 95 % confidence intervals (:func:`median_ci`);
* the failure and stall rates with Wilson 95 % intervals (:func:`rate_ci`), and examples of each with the command
  that reproduces it;
* the runtime against N over the population.

Everything is computed from the rows (:func:`cvxtopp.bench.results.load_rows`, Parquet or CSV); nothing is
solved.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..feasibility import CONTINUOUS_LIMIT
from .environment import RunInfo
from .figures import pyplot, save_figure
from .results import OK_STATUSES, run_label
from .tables import fmt, md_table, pct, tradeoff_rows

__all__ = ["STALL_GAP", "median_ci", "rate_ci", "study_markdown", "study_rows"]

#: an unsmoothed toppra-lp row in the collocation scheme whose duration exceeds the SOCP's on the same grid by more
#: than this (relative) stalled: its greedy forward pass fell short of the optimum of that grid (certified rows are
#: not compared so: each refines its own grid)
STALL_GAP = 1e-6
#: bootstrap resamples of a median, and the generator's seed (the report is reproducible)
BOOTSTRAP = 2000
_SEED = 17


def median_ci(values: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """The median of the finite ``values`` and its bootstrap (percentile) ``level`` confidence interval."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(_SEED)
    medians = np.median(x[rng.integers(0, x.size, size=(BOOTSTRAP, x.size))], axis=1)
    lo, hi = np.quantile(medians, [(1 - level) / 2, (1 + level) / 2])
    return float(np.median(x)), float(lo), float(hi)


def rate_ci(hits: int, n: int, z: float = 1.959964) -> tuple[float, float, float]:
    """The rate ``hits / n`` and its Wilson score interval (95 % for the default ``z``)."""
    if n <= 0:
        return math.nan, math.nan, math.nan
    p = hits / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, max(0.0, centre - half), min(1.0, centre + half)


def study_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows with ``kind`` (run label and scheme), ``seed``, ``ok``, ``gap_best`` and ``stalled``.

    ``gap_best`` = T / T_best − 1, T_best the shortest certified unsmoothed duration of the same robot, path and
    N over every method and scheme (NaN where the unit has none); ``stalled`` marks the unsmoothed collocation
    toppra-lp rows whose ``gap`` to the SOCP on the same grid exceeds :data:`STALL_GAP`.
    """
    rows = frame.copy()
    scheme = np.where(rows["scheme"] == "interpolation", "certified", rows["scheme"].astype(str))
    rows["kind"] = [f"{run_label(r)} · {s}" for (_, r), s in zip(rows.iterrows(), scheme, strict=True)]
    rows["seed"] = rows["path"].astype(str).str.extract(r"random:(\d+)", expand=False)
    rows["ok"] = rows["status"].isin(OK_STATUSES)
    best = rows[rows["ok"] & (rows["feasibility"] == "certified") & (rows["smoother"] == "none")]
    t_best = best.groupby(["robot", "path", "N"])["duration"].min().rename("t_best")
    rows = rows.join(t_best, on=["robot", "path", "N"])
    rows["gap_best"] = rows["duration"] / rows["t_best"] - 1
    rows["stalled"] = _stall_candidates(rows) & (rows["gap"] > STALL_GAP)
    return rows


def _stall_candidates(rows: pd.DataFrame) -> pd.Series:
    """The rows a stall is judged on: unsmoothed toppra-lp in the collocation scheme (the SOCP's grid)."""
    return (
        rows["ok"] & (rows["method"] == "toppra-lp") & (rows["smoother"] == "none") & (rows["scheme"] == "collocation")
    )


def _command(row: pd.Series) -> str:
    parts = ["cvxtopp solve", f"--robot {row['robot']}", f"--path {row['path']}", f"--grid {row['N']}"]
    parts.append(f"--method {row['method']}")
    if row["solver"] == "exact":
        parts.append("--solver exact")
    if row["scheme"] != "interpolation":
        parts.append(f"--scheme {row['scheme']}")
    if row["smoother"] != "none":
        parts.append(f"--smooth {row['smoother']}")
    if row["method"] == "smooth-socp" and np.isfinite(row.get("max_jump", math.nan)):
        parts.append(f"--max-jump {row['max_jump']:.6g}")
    return " ".join(parts)


def _ci_text(m: tuple[float, float, float], as_pct: bool = False, spec: str = ".3g") -> str:
    if not np.isfinite(m[0]):
        return "–"
    if as_pct:
        return f"{pct(m[0], 4)} [{pct(m[1], 4)}, {pct(m[2], 4)}]"
    return f"{fmt(m[0], spec)} [{fmt(m[1], spec)}, {fmt(m[2], spec)}]"


def _summary(rows: pd.DataFrame) -> pd.DataFrame:
    out = []
    for kind, grp in rows.groupby("kind", sort=True):
        ok = grp[grp["ok"]]
        fail = rate_ci(int((~grp["ok"]).sum()), len(grp))
        cert = rate_ci(int((ok["continuous_violation"] <= CONTINUOUS_LIMIT).sum()), len(ok))
        out.append(
            {
                "run": kind,
                "rows": len(grp),
                "failed [95 % CI]": _rate_text(fail),
                "certified [95 % CI]": _rate_text(cert),
                "gap to best, median [95 % CI]": _ci_text(median_ci(ok["gap_best"].to_numpy()), as_pct=True),
                "excess, median [95 % CI]": _ci_text(median_ci(ok["continuous_violation"].to_numpy())),
                "torque_jump [τmax], median": fmt(float(ok["torque_jump"].median()), ".3g"),
                "total_time_s, median [95 % CI]": _ci_text(median_ci(ok["total_time_s"].to_numpy())),
            }
        )
    return pd.DataFrame(out)


def _rate_text(r: tuple[float, float, float]) -> str:
    return "–" if not np.isfinite(r[0]) else f"{100 * r[0]:.1f} % [{100 * r[1]:.1f}, {100 * r[2]:.1f}]"


def _ecdf(ax, values: np.ndarray, label: str) -> None:
    x = np.sort(np.asarray(values, dtype=float)[np.isfinite(values)])
    if x.size:
        ax.step(x, np.arange(1, x.size + 1) / x.size, where="post", label=f"{label} ({x.size})", lw=1.2)


def _ecdf_figure(rows: pd.DataFrame, column: str, path: Path, title: str, xlabel: str, log: bool) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.6))
    for kind, grp in rows.groupby("kind", sort=True):
        values = grp.loc[grp["ok"], column].to_numpy(dtype=float)
        _ecdf(ax, np.maximum(values, 1e-12) if log else values, str(kind))
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of runs ≤ x")
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    return save_figure(fig, path)


def _penalty_figure(trade: pd.DataFrame, path: Path) -> Path | None:
    if trade.empty:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for (base, curve), grp in trade.groupby(["base", "curve"], sort=True):
        _ecdf(ax, 100.0 * grp["penalty"].to_numpy(dtype=float), f"{base} + {curve}")
    ax.set_xlabel("smoothing penalty T / T_base − 1 [%]")
    ax.set_ylabel("fraction of runs ≤ x")
    ax.set_title("Smoothing penalty over the population")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return save_figure(fig, path)


def _runtime_figure(rows: pd.DataFrame, path: Path) -> Path | None:
    ok = rows[rows["ok"] & (rows["smoother"] == "none")]
    if ok["N"].nunique() < 2:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.6))
    for i, (kind, grp) in enumerate(ok.groupby("kind", sort=True)):
        q = grp.groupby("N")["total_time_s"].quantile([0.25, 0.5, 0.75]).unstack()
        ax.plot(q.index, q[0.5], marker="o", ms=3, color=f"C{i % 10}", label=str(kind))
        ax.fill_between(q.index, q[0.25], q[0.75], color=f"C{i % 10}", alpha=0.15)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("grid intervals N")
    ax.set_ylabel("total_time_s [s]: median and quartiles")
    ax.set_title("Runtime against N over the population")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    return save_figure(fig, path)


def _examples(rows: pd.DataFrame, mask: pd.Series, what: str, limit: int = 8) -> list[str]:
    hits = rows[mask]
    if hits.empty:
        return [f"_No {what}._", ""]
    table = pd.DataFrame(
        {
            "scenario": hits["scenario"],
            "run": hits["kind"],
            "seed": hits["seed"],
            "N": hits["N"],
            "what": [
                str(r["error"])[:90] if not r["ok"] else f"gap to SOCP {pct(float(r['gap']), 4)}"
                for _, r in hits.iterrows()
            ],
            "reproduce": [f"`{_command(r)}`" for _, r in hits.iterrows()],
        }
    ).head(limit)
    return [md_table(table)]


def study_markdown(frame: pd.DataFrame, info: RunInfo, figs: Path) -> tuple[str, list[Path]]:
    """The study report's Markdown and the figures it drew into ``figs``."""
    rows = study_rows(frame)
    trade = tradeoff_rows(frame)
    figs.mkdir(parents=True, exist_ok=True)
    drawn = [
        _ecdf_figure(rows, "gap_best", figs / "study_gap.png", "Duration against the best certified result",
                     "T / T_best − 1 (same robot, path and N)", log=False),
        _ecdf_figure(rows, "continuous_violation", figs / "study_excess.png", "Excess between grid points",
                     "continuous_violation [fraction of the limit] (floored at 1e-12)", log=True),
        _ecdf_figure(rows, "torque_jump", figs / "study_jump.png", "Torque jump", "torque_jump [τmax]", log=True),
        _ecdf_figure(rows, "total_time_s", figs / "study_runtime.png", "Runtime", "total_time_s [s]", log=True),
        _penalty_figure(trade, figs / "study_penalty.png"),
        _runtime_figure(rows, figs / "study_runtime_vs_n.png"),
    ]  # fmt: skip
    written = [p for p in drawn if p is not None]
    paths = rows.groupby(["robot", "path"]).ngroups
    lines = [f"# cvxtopp study report — suite `{info.get('suite', 'study')}`", ""]
    lines += [
        f"{paths} paths on {', '.join(sorted(rows['robot'].unique()))}; {len(rows)} rows. Medians carry bootstrap"
        f" 95 % confidence intervals ({BOOTSTRAP} resamples), rates Wilson 95 % intervals. `gap to best` ="
        " T / T_best − 1 against the shortest certified result of the same path and N (a negative gap is a"
        " grid-only run that leaves the limits between grid points); `excess` = continuous_violation [fraction of"
        " the limit]; `certified`: excess ≤ 1e-6.",
        "",
    ]
    wall = info.get("wall_time_s")
    if wall is not None:
        where = str(info.get("executor", "local"))
        flags = f"--jobs {info.get('jobs', 1)}" + ("" if where == "local" else f" --executor {where}")
        lines += [f"Run wall time: **{float(wall):.1f} s** with `{flags}` (start-up and warm-up included).", ""]
    lines += ["## Headline findings", ""] + [f"- {s}" for s in _headlines(rows, trade)] + [""]
    lines += ["## Per kind of run", "", md_table(_summary(rows))]
    lines += ["## Failures", ""] + _examples(rows, ~rows["ok"], "failed runs")
    stalled = rows["stalled"]
    lines += ["## Stalls (toppra-lp short of the SOCP on the same grid)", ""]
    lines += [_stall_text(rows), ""] + _examples(rows, stalled, "stalls")
    lines += ["## Figures", ""]
    for path in written:
        lines += [f"![{path.stem}](figures/{path.name})", ""]
    return "\n".join(lines), written


def _stall_text(rows: pd.DataFrame) -> str:
    parts = []
    for kind, grp in rows[_stall_candidates(rows)].groupby("kind", sort=True):
        r = rate_ci(int(grp["stalled"].sum()), len(grp))
        parts.append(f"{kind}: {_rate_text(r)} of {len(grp)}")
    return (
        f"Unsmoothed toppra-lp in the collocation scheme, more than {STALL_GAP:g} longer than the SOCP on the same"
        " grid, rate [95 % CI]: " + ("; ".join(parts) if parts else "no such rows") + "."
    )


def _headlines(rows: pd.DataFrame, trade: pd.DataFrame) -> list[str]:
    out: list[str] = []
    ok = rows[rows["ok"]]
    fail = rate_ci(int((~rows["ok"]).sum()), len(rows))
    out.append(f"{len(rows)} runs, {int((~rows['ok']).sum())} failed ({_rate_text(fail)}).")
    cert = ok[ok["scheme"] == "interpolation"]
    if not cert.empty:
        held = rate_ci(int((cert["continuous_violation"] <= CONTINUOUS_LIMIT).sum()), len(cert))
        out.append(
            f"Default scheme (certified): {_rate_text(held)} of {len(cert)} runs keep every limit between grid points"
            f" to 1e-6; excess median {_ci_text(median_ci(cert['continuous_violation'].to_numpy()))}."
        )
    coll = ok[ok["scheme"] == "collocation"]
    if not coll.empty:
        out.append(
            f"Collocation (the seed's and toppra's scheme) leaves the limits between grid points by a median"
            f" {_ci_text(median_ci(coll['continuous_violation'].to_numpy()))} [fraction of the limit], and is"
            f" {_ci_text(median_ci(coll['gap_best'].to_numpy()), as_pct=True)} against the best certified duration."
        )
    tl = cert[(cert["method"] == "toppra-lp") & (cert["smoother"] == "none")]
    if not tl.empty:
        out.append(
            "Certified toppra-lp against the certified SOCP of the same path and N (each on its own refined grid):"
            f" gap median {_ci_text(median_ci(tl['gap'].to_numpy()), as_pct=True)}."
        )
    stall = rows[_stall_candidates(rows)]
    if not stall.empty:
        out.append(
            f"toppra-lp's greedy pass stalls (more than {STALL_GAP:g} longer than the SOCP on the same collocation"
            f" grid) in {_rate_text(rate_ci(int(stall['stalled'].sum()), len(stall)))} of {len(stall)} runs."
        )
    for (base, curve), grp in trade.groupby(["base", "curve"], sort=True) if not trade.empty else []:
        out.append(
            f"{base} + {curve}: smoothing penalty median {_ci_text(median_ci(grp['penalty'].to_numpy()), True)}"
            f" over {len(grp)} runs; torque_jump median {fmt(float(grp['torque_jump'].median()), '.3g')} τmax."
        )
    for label, grp in ok[ok["smoother"] == "none"].groupby("kind", sort=True):
        if "certified" in str(label):
            out.append(f"{label}: total_time_s median {_ci_text(median_ci(grp['total_time_s'].to_numpy()))} s.")
    return out
