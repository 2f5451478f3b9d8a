"""The report's tables: pandas DataFrames computed from the results rows, and their Markdown formatting.

Every function takes the rows of :func:`cvxtopp.bench.results.load_rows` (or a table computed from them) and
returns a DataFrame; :func:`md_table` writes one as Markdown. Nothing here solves a problem or draws a figure.

A scenario ``X`` in the collocation scheme and its certified copy ``X-cert``
(:func:`cvxtopp.bench.suites.certified_copy`) share a path and a grid, so :func:`with_reference` compares each
row's duration with the certified SOCP of ``X-cert`` at the same N.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..feasibility import CONTINUOUS_LIMIT
from .results import OK_STATUSES, run_label, solved_rows, time_rows

if TYPE_CHECKING:
    pass

__all__ = [
    "CERT_SUFFIX",
    "MAIN_COLUMNS",
    "SEED_TIMES",
    "failure_table",
    "feasibility_table",
    "fit_slope",
    "fmt",
    "gap_display",
    "gap_table",
    "main_table",
    "md_table",
    "pct",
    "repro_display",
    "repro_table",
    "runtime_display",
    "runtime_table",
    "socp_table",
    "summary_table",
    "EQUAL_JUMP_REL",
    "equal_jump_table",
    "tradeoff_rows",
    "with_reference",
]

#: the seed's Fig. 13: original (TOPP-RA), bezier, improved-bezier durations [s] on its two-link circle.
SEED_TIMES = {"none": 1.4788, "bezier": 1.5048, "improved-bezier": 1.4975}
#: the name suffix of a certified copy of a scenario
CERT_SUFFIX = "-cert"


# ----------------------------------------------------------------------------- quantities
def fit_slope(n: np.ndarray, t: np.ndarray) -> float:
    """Least-squares slope p of log t = p·log N + c.

    Parameters
    ----------
    n, t : numpy.ndarray
        Grid sizes and times; pairs that are not finite and positive are ignored.

    Returns
    -------
    float
        The slope p, NaN with fewer than 2 distinct valid N.
    """
    n = np.asarray(n, dtype=float)
    t = np.asarray(t, dtype=float)
    ok = np.isfinite(n) & np.isfinite(t) & (n > 0) & (t > 0)
    if ok.sum() < 2 or np.unique(n[ok]).size < 2:
        return math.nan
    return float(np.polyfit(np.log(n[ok]), np.log(t[ok]), 1)[0])


# ----------------------------------------------------------------------------- formatting
def fmt(value: object, spec: str = ".4g") -> str:
    """A cell: a float in ``spec`` (``–`` when not finite), anything else as ``str``."""
    if isinstance(value, (float, np.floating)):
        return "–" if not np.isfinite(value) else format(float(value), spec)
    return str(value)


def pct(value: float, digits: int = 3) -> str:
    """A signed percentage of the fraction ``value`` with ``digits`` decimals (``–`` when not finite)."""
    return "–" if not np.isfinite(value) else f"{100.0 * value:+.{digits}f} %"


def md_table(frame: pd.DataFrame) -> str:
    """The frame as a Markdown table (cells as they are), or ``_(no rows)_``; ends with a newline."""
    if frame.empty:
        return "_(no rows)_\n"
    return frame.to_markdown(index=False, disable_numparse=True) + "\n"


# ----------------------------------------------------------------------------- tables
def repro_table(frame: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """toppra-lp none/bezier/improved-bezier on the circle at N=1000 (or the largest N) beside the seed.

    Returns
    -------
    (pandas.DataFrame, str)
        One line per curve (durations ours, certified and the seed's, penalties, jump, violations) and the grid
        it is at (``"N = …"``); an empty frame and ``""`` without toppra-lp rows on the circle.
    """
    circ = solved_rows(
        frame[(frame["path"] == "circle") & (frame["method"] == "toppra-lp") & (frame["solver"] == "CLARABEL")]
    )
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


def runtime_table(frame: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, float], str]:
    """total_time_s by N for the circle (torque limits only), one column per method/solver.

    Returns
    -------
    (pandas.DataFrame, dict of str → float, str)
        The times (index N), the fitted slope per column (:func:`fit_slope`) and the scenario; empty with fewer
        than two grid sizes.
    """
    circ = solved_rows(
        frame[(frame["path"] == "circle") & (frame["limits"] == "torque") & (frame["smoother"] == "none")]
    )
    if circ.empty or circ["N"].nunique() < 2:
        return pd.DataFrame(), {}, ""
    scenario = circ["scenario"].iloc[0]
    circ = circ[circ["scenario"] == scenario]
    circ = circ.assign(label=circ.apply(run_label, axis=1))
    table = circ.pivot_table(index="N", columns="label", values="total_time_s", aggfunc="first").sort_index()
    slopes = {col: fit_slope(table.index.to_numpy(), table[col].to_numpy()) for col in table.columns}
    return table, slopes, str(scenario)


def gap_table(frame: pd.DataFrame, scenario: str) -> pd.DataFrame:
    """``gap`` by N on ``scenario`` (no smoother), one column per run other than the Clarabel SOCP."""
    circ = solved_rows(frame[(frame["scenario"] == scenario) & (frame["smoother"] == "none")])
    circ = circ[~((circ["method"] == "socp") & (circ["solver"] == "CLARABEL"))]
    if circ.empty:
        return pd.DataFrame()
    circ = circ.assign(label=circ.apply(run_label, axis=1))
    return circ.pivot_table(index="N", columns="label", values="gap", aggfunc="first").sort_index()


def tradeoff_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Penalty and jump of every smoothed row against its own base (the unsmoothed row of the same method)."""
    ok = solved_rows(frame)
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


#: the columns of the per-scenario tables
MAIN_COLUMNS = [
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


def main_table(unit: pd.DataFrame) -> pd.DataFrame:
    """The rows of one scenario, :data:`MAIN_COLUMNS` only, formatted for the report."""
    t = unit.assign(run=unit.apply(run_label, axis=1))
    t = t[MAIN_COLUMNS].copy()
    for col in ("duration",):
        t[col] = t[col].map(lambda v: fmt(v, ".6f"))
    t["gap"] = t["gap"].map(lambda v: pct(v, 4))
    for col in ("torque_jump", "torque_rate", "grid_violation", "continuous_violation"):
        t[col] = t[col].map(lambda v: fmt(v, ".3g"))
    for col in ("build_time_s", "solve_time_s", "total_time_s"):
        t[col] = t[col].map(lambda v: fmt(v, ".4f"))
    return t


def summary_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One line per run kind (method + smoother + solver) over every scenario and N."""
    if frame.empty:
        return pd.DataFrame()
    t = frame.assign(run=frame.apply(run_label, axis=1))
    out = []
    for run, grp in t.groupby("run", sort=False):
        ok = solved_rows(grp)
        out.append(
            {
                "run": run,
                "runs": len(grp),
                "optimal": int((grp["status"] == "optimal").sum()),
                "inaccurate": int((grp["status"] == "inaccurate").sum()),
                "failed": int((~grp["status"].isin(OK_STATUSES)).sum()),
                "gap median": pct(ok["gap"].median(), 4) if not ok.empty else "–",
                "gap worst": pct(ok["gap"].max(), 4) if not ok.empty else "–",
                "torque_jump median": fmt(ok["torque_jump"].median(), ".3g") if not ok.empty else "–",
                "grid_violation worst": fmt(ok["grid_violation"].max(), ".2g") if not ok.empty else "–",
                "continuous_violation median": fmt(ok["continuous_violation"].median(), ".3g") if not ok.empty else "–",
                "total_time_s median": fmt(ok["total_time_s"].median(), ".4g") if not ok.empty else "–",
            }
        )
    return pd.DataFrame(out)


def failure_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Scenario, N, run, status and error of every failed row."""
    bad = frame[~frame["status"].isin(OK_STATUSES)]
    if bad.empty:
        return bad
    bad = bad.assign(run=bad.apply(run_label, axis=1))
    return bad[["scenario", "N", "run", "status", "error"]]


# ----------------------------------------------------------------------------- continuous-time feasibility


def with_reference(frame: pd.DataFrame) -> pd.DataFrame:
    """The solved rows with ``run``, ``base`` (scenario without the suffix) and ``T / T_cert``."""
    ok = solved_rows(frame).copy()
    if ok.empty:
        return ok
    ok["run"] = ok.apply(run_label, axis=1)
    ok["base"] = ok["scenario"].astype(str).str.removesuffix(CERT_SUFFIX)
    cert = ok[
        ok["scenario"].astype(str).str.endswith(CERT_SUFFIX)
        & (ok["method"] == "socp")
        & (ok["smoother"] == "none")
        & (ok["solver"] == "CLARABEL")
    ]
    ref = cert.set_index(["base", "N"])["duration"]
    ref = ref[~ref.index.duplicated()]
    keys = list(zip(ok["base"], ok["N"], strict=True))
    ok["T / T_cert"] = [
        ok_d / ref[k] if k in ref.index else np.nan for ok_d, k in zip(ok["duration"], keys, strict=True)
    ]
    return ok


def feasibility_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One line per (run, scheme): runs, how many are certified, the excess between grid points, T / T_cert."""
    ok = with_reference(frame)
    if ok.empty:
        return pd.DataFrame()
    out = []
    for (run, scheme), grp in ok.groupby(["run", "scheme"], sort=False):
        cv = grp["continuous_violation"].astype(float)
        ratio = grp["T / T_cert"].astype(float).dropna()
        out.append(
            {
                "run": run,
                "scheme": "(peer's own)" if bool(grp["external"].iloc[0]) else scheme,
                "runs": len(grp),
                f"certified (≤ {CONTINUOUS_LIMIT:g})": int((cv <= CONTINUOUS_LIMIT).sum()),
                "excess median": f"{cv.median():.3g}",
                "excess worst": f"{cv.max():.3g}",
                "T / T_cert median": f"{ratio.median():.6f}" if not ratio.empty else "–",
                "T / T_cert range": f"{ratio.min():.6f} … {ratio.max():.6f}" if not ratio.empty else "–",
            }
        )
    table = pd.DataFrame(out)
    return table.sort_values(["scheme", "run"], kind="stable").reset_index(drop=True)


# ----------------------------------------------------------------------------- display
def repro_display(repro: pd.DataFrame) -> pd.DataFrame:
    """:func:`repro_table` with its cells formatted for the report."""
    t = repro.copy()
    t["ours"] = t["ours"].map(lambda v: fmt(v, ".6f"))
    t["ours, certified"] = t["ours, certified"].map(lambda v: fmt(v, ".6f"))
    for col in ("excess (ours)", "excess (certified)"):
        t[col] = t[col].map(lambda v: fmt(v, ".2g"))
    for col in ("seed", "ours − seed"):
        t[col] = t[col].map(lambda v: fmt(v, ".4f"))
    for col in ("ours / seed − 1", "penalty (ours)", "penalty (seed)"):
        t[col] = t[col].map(lambda v: pct(v, 2))
    t["torque_jump"] = t["torque_jump"].map(lambda v: fmt(v, ".3g"))
    t["grid_violation"] = t["grid_violation"].map(lambda v: fmt(v, ".2g"))
    return t


def runtime_display(runtime: pd.DataFrame, slopes: dict[str, float]) -> pd.DataFrame:
    """:func:`runtime_table` with N as a column and a last row ``slope``, formatted for the report."""
    t = runtime.copy()
    t.loc["slope"] = pd.Series(slopes)
    t = t.reset_index().rename(columns={"index": "N"})
    return t.map(lambda v: fmt(v, ".4g"))


def gap_display(gaps: pd.DataFrame) -> pd.DataFrame:
    """:func:`gap_table` with N as a column and the gaps as percentages."""
    return gaps.map(lambda v: pct(v, 4)).reset_index()


def socp_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Every unsmoothed SOCP row (all solvers), formatted and sorted by scenario, N and solver; empty if none."""
    socp = frame[(frame["method"] == "socp") & (frame["smoother"] == "none")]
    if socp.empty:
        return pd.DataFrame()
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
    t["duration"] = t["duration"].map(lambda v: fmt(v, ".6f"))
    t["gap"] = t["gap"].map(lambda v: pct(v, 4))
    for col in ("build_time_s", "solve_time_s", "total_time_s"):
        t[col] = t[col].map(lambda v: fmt(v, ".4f"))
    return t.sort_values(["scenario", "N", "solver"])


#: two torque jumps count as equal when they differ by less than this, relative
EQUAL_JUMP_REL = 1e-3


def equal_jump_table(trade: pd.DataFrame) -> pd.DataFrame:
    """The smoothing penalty of every curve at one torque jump per unit, from :func:`tradeoff_rows`.

    Per scenario and N, δ is the torque_jump improved-bezier reached on the toppra-lp base (the δ smooth-socp
    is given). Each ``base + curve`` column holds that run's penalty T/T_base − 1 [%] when its own jump is
    within :data:`EQUAL_JUMP_REL` of δ or below it; a run that left a larger jump shows that jump instead, so
    that no penalty stands beside another reached at a different jump. ``all at δ`` says whether every run of
    the unit reached δ.
    """
    if trade.empty:
        return pd.DataFrame()
    rows = []
    for (scn, N), unit in trade.groupby(["scenario", "N"], sort=True):
        ref = unit[(unit["curve"] == "improved-bezier") & (unit["base"] == "toppra-lp")]
        if ref.empty:
            continue
        delta = float(ref["torque_jump"].iloc[0])
        row: dict[str, object] = {"scenario": scn, "N": N, "δ [τmax]": fmt(delta, ".3g")}
        reached = True
        for _, r in unit.iterrows():
            jump = float(r["torque_jump"])
            if jump <= delta * (1 + EQUAL_JUMP_REL):
                row[f"{r['base']} + {r['curve']}"] = pct(float(r["penalty"]), 3)
            else:
                reached = False
                row[f"{r['base']} + {r['curve']}"] = f"(jump {jump:.3g})"
        row["all at δ"] = "yes" if reached else "no"
        rows.append(row)
    return pd.DataFrame(rows).fillna("–")


def objective_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Every solved row with an objective other than time, beside its unit's time-optimal socp and toppra-lp rows:
    duration, gap, thermal energy (and its change against the time-optimal SOCP), the objective's value."""
    ok = solved_rows(frame)
    if "objective" not in ok.columns:
        return pd.DataFrame()
    out = []
    for (scn, N), unit in ok.groupby(["scenario", "N"], sort=False):
        others = unit[~unit.index.isin(time_rows(unit).index)]
        if others.empty:
            continue
        timed = time_rows(unit)
        ends = timed[timed["method"].isin(("socp", "toppra-lp")) & (timed["smoother"] == "none")]
        ends = ends[ends["solver"].isin(("CLARABEL", "exact"))].drop_duplicates("method")
        reference = ends[ends["method"] == "socp"]
        e0 = float(reference["thermal_energy"].iloc[0]) if not reference.empty else math.nan
        for _, row in pd.concat([ends, others]).iterrows():
            out.append(
                {
                    "scenario": scn,
                    "N": N,
                    "run": run_label(row),
                    "feasibility": row["feasibility"],
                    "duration": fmt(row["duration"], ".6f"),
                    "gap": pct(row["gap"], 4),
                    "thermal_energy [N²·m²·s]": fmt(row["thermal_energy"], ".6g"),
                    "vs time-optimal": pct(row["thermal_energy"] / e0 - 1, 3),
                    "objective_value": fmt(row["objective_value"], ".6g"),
                }
            )
    return pd.DataFrame(out)
