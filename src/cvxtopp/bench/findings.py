"""The report's findings: sentences computed from the results rows, each claim with its numbers.

:func:`findings` covers the statuses, the seed reproduction, the gaps, the runtimes, the limits, the solvers, the
smoothers, the grid violations and the peers; :func:`feasibility_findings` the continuous-time feasibility (are
the default-scheme rows certified, and how far the others leave their limits between grid points). Each topic is
one ``_…_findings`` function; the report lists their sentences in this order.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..feasibility import CONTINUOUS_LIMIT
from .results import OK_STATUSES, run_label, solved_rows
from .tables import fmt, pct, with_reference

__all__ = ["feasibility_findings", "findings"]


def findings(
    frame: pd.DataFrame, repro: pd.DataFrame, runtime: pd.DataFrame, slopes: dict[str, float], trade: pd.DataFrame
) -> list[str]:
    """Sentences computed from the rows: every claim carries its number.

    Parameters
    ----------
    frame : pandas.DataFrame
        All rows (:func:`cvxtopp.bench.results.load_rows`).
    repro : pandas.DataFrame
        :func:`cvxtopp.bench.tables.repro_table`.
    runtime : pandas.DataFrame
        :func:`cvxtopp.bench.tables.runtime_table` (times by N).
    slopes : dict of str → float
        The fitted runtime slope per column of ``runtime``.
    trade : pandas.DataFrame
        :func:`cvxtopp.bench.tables.tradeoff_rows`.

    Returns
    -------
    list of str
        One sentence per item, in the report's order.
    """
    ok = solved_rows(frame)
    return (
        _status_findings(frame)
        + _seed_findings(repro)
        + _gap_findings(ok)
        + _runtime_findings(runtime, slopes)
        + _limits_findings(ok)
        + _solver_findings(frame)
        + _smoothing_findings(ok, trade)
        + _violation_findings(ok)
        + _peer_findings(ok)
    )


def _status_findings(frame: pd.DataFrame) -> list[str]:
    out: list[str] = []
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
    return out


def _seed_findings(repro: pd.DataFrame) -> list[str]:
    if repro.empty:
        return []
    out: list[str] = []
    r0 = repro.iloc[0]
    out.append(
        f"Seed reproduction (toppra-lp, circle): T = {r0['ours']:.4f} s against the seed's {r0['seed']:.4f} s"
        f" ({pct(r0['ours / seed − 1'], 2)})."
    )
    if repro["ours"].notna().all():
        order = " < ".join(repro.sort_values("ours")["curve"])
        seed_order = " < ".join(repro.sort_values("seed")["curve"])
        out.append(f"Duration order, ours: {order}; the seed's: {seed_order}.")
    for _, r in repro.iloc[1:].iterrows():
        if np.isfinite(r["ours"]):
            out.append(
                f"{r['curve']}: T = {r['ours']:.4f} s, penalty {pct(r['penalty (ours)'], 2)} over the original"
                f" (seed {pct(r['penalty (seed)'], 2)}); torque_jump {r0['torque_jump']:.3g}"
                f" → {r['torque_jump']:.3g},"
                f" grid_violation {r['grid_violation']:.2g}."
            )
    return out


def _gap_findings(ok: pd.DataFrame) -> list[str]:
    ra = ok[(ok["method"] == "toppra-lp") & (ok["smoother"] == "none") & (ok["solver"] == "CLARABEL")]
    if ra.empty or not ra["gap"].notna().any():
        return []
    out: list[str] = []
    worst = ra.loc[ra["gap"].idxmax()]
    below = int((ra["gap"] < -1e-7).sum())
    out.append(
        f"toppra-lp (CVXPY stage LPs) is at least as long as the SOCP (to 1e-7 relative) in {len(ra) - below}"
        f" of {len(ra)} units; its largest gap is {pct(worst['gap'], 4)} ({worst['scenario']}, N = {worst['N']})."
    )
    circ = ra[ra["path"] == "circle"].sort_values("N")
    circ = circ[circ["limits"] == "torque"]
    if len(circ) >= 2:
        out.append(
            f"On the circle the toppra-lp gap goes from {pct(circ['gap'].iloc[0], 4)} at N = {circ['N'].iloc[0]}"
            f" to {pct(circ['gap'].iloc[-1], 4)} at N = {circ['N'].iloc[-1]}."
        )
    return out


def _runtime_findings(runtime: pd.DataFrame, slopes: dict[str, float]) -> list[str]:
    if not slopes:
        return []
    out: list[str] = []
    parts = [f"{k}: {v:.2f}" for k, v in slopes.items() if np.isfinite(v)]
    out.append(f"Runtime slopes d log t / d log N on the circle: {', '.join(parts)}.")
    last = runtime.iloc[-1].dropna()
    if len(last) >= 2:
        fast, slow = last.idxmin(), last.idxmax()
        out.append(
            f"At N = {runtime.index[-1]} the fastest run is {fast} ({last[fast]:.3g} s) and the slowest {slow}"
            f" ({last[slow]:.3g} s), a ratio of {last[slow] / last[fast]:.1f}."
        )
    return out


def _limits_findings(ok: pd.DataFrame) -> list[str]:
    out: list[str] = []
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
                f" {r['duration']:.6f} s ({pct(r['duration'] / t0 - 1, 2)}{iters})."
            )
    return out


def _solver_findings(frame: pd.DataFrame) -> list[str]:
    out: list[str] = []
    socp = frame[(frame["method"] == "socp") & (frame["smoother"] == "none")]
    for solver in sorted(set(socp["solver"]) - {"CLARABEL"}):
        sub = socp[socp["solver"] == solver]
        okk = solved_rows(sub)
        ref = socp[socp["solver"] == "CLARABEL"].set_index(["scenario", "N"])
        joined = okk.set_index(["scenario", "N"]).join(ref[["total_time_s"]], rsuffix="_clarabel", how="inner")
        ratio = (joined["total_time_s"] / joined["total_time_s_clarabel"]).median() if not joined.empty else math.nan
        gap = okk["gap"].abs().max() if not okk.empty else math.nan
        out.append(
            f"SOCP with {solver}: {len(okk)}/{len(sub)} runs returned a solution"
            f" ({int((sub['status'] == 'inaccurate').sum())} inaccurate); |T/T_clarabel − 1| ≤ {fmt(gap, '.2g')};"
            f" median time {ratio:.1f}× Clarabel's."
        )
    return out


def _smoothing_findings(ok: pd.DataFrame, trade: pd.DataFrame) -> list[str]:
    if trade.empty:
        return []
    out: list[str] = []
    for curve in ("bezier", "improved-bezier", "smooth-socp"):
        sub = trade[trade["curve"] == curve]
        if sub.empty:
            continue
        wp = sub.loc[sub["penalty"].idxmax()]
        wj = sub.loc[sub["torque_jump"].idxmax()]
        out.append(
            f"{curve} over {len(sub)} runs: penalty median {pct(sub['penalty'].median(), 2)}, worst"
            f" {pct(wp['penalty'], 2)} ({wp['scenario']} N = {wp['N']}, {wp['base']} base); torque_jump median"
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
            f" {len(both)} units (median T ratio − 1 = {pct(diff.median(), 2)}, best {pct(diff.min(), 2)},"
            f" worst {pct(diff.max(), 2)})."
        )
    ssr = ok[(ok["method"] == "smooth-socp") & ok["max_jump"].notna()]
    if not ssr.empty:
        within = int((ssr["torque_jump"] <= ssr["max_jump"] * (1 + 1e-6) + 1e-9).sum())
        out.append(
            f"smooth-socp kept torque_jump ≤ δ (to 1e-6 relative) in {within} of {len(ssr)} runs; δ median"
            f" {ssr['max_jump'].median():.3g}, reached jump median {ssr['torque_jump'].median():.3g}."
        )
    return out


def _violation_findings(ok: pd.DataFrame) -> list[str]:
    if ok.empty:
        return []
    out: list[str] = []
    bad = ok[ok["grid_violation"] > 1e-6]
    where = "; ".join(
        f"{run_label(r)} on {r['scenario']} N = {r['N']}: {r['grid_violation']:.2g}" for _, r in bad.head(6).iterrows()
    )
    out.append(f"grid_violation > 1e-6 in {len(bad)} of {len(ok)} solved runs" + (f" ({where})." if where else "."))
    return out


def _peer_findings(ok: pd.DataFrame) -> list[str]:
    ext = ok[ok["external"]]
    if ext.empty:
        return []
    out: list[str] = []
    for method, sub in ext.groupby("method"):
        out.append(
            f"Peer {method}: {len(sub)} runs, gap vs our SOCP median {pct(sub['gap'].median(), 4)}"
            f" (range {pct(sub['gap'].min(), 4)} … {pct(sub['gap'].max(), 4)}), median runtime"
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
            f"toppra (seidel) and our toppra-lp agree to {rel:.2g} relative in duration over {len(part)} units {where}."
        )
    return out


def feasibility_findings(frame: pd.DataFrame) -> list[str]:
    """Sentences with their numbers: are the default-scheme rows certified, and what do the others exceed by."""
    ok = with_reference(frame)
    if ok.empty:
        return []
    ours = ok[~ok["external"].astype(bool)]
    default = ours[ours["scheme"] == "interpolation"]
    lines = []
    if not default.empty:
        cv = default["continuous_violation"].astype(float)
        bad = int((cv > CONTINUOUS_LIMIT).sum())
        lines.append(
            f"Continuous-time feasibility: {len(default) - bad} of {len(default)} default-scheme runs (interpolation,"
            f" certified) keep every limit between grid points to {CONTINUOUS_LIMIT:g} (worst excess {cv.max():.2g},"
            f" dense RNEA check)" + ("." if not bad else f"; {bad} do not and are marked grid-only.")
        )
    grid = ours[ours["scheme"] != "interpolation"]
    if not grid.empty:
        cv = grid["continuous_violation"].astype(float)
        ratio = grid["T / T_cert"].astype(float).dropna()
        text = (
            f"The {len(grid)} grid-only runs ({', '.join(sorted(grid['scheme'].unique()))}) exceed their limits"
            f" between grid points by {cv.median():.3g} median, {cv.max():.3g} worst"
        )
        if not ratio.empty:
            text += (
                f"; they are {100 * (1 - ratio.median()):.3f} % shorter than the certified SOCP on the same grid"
                f" (median), because the grid lets them leave the limits"
            )
        lines.append(text + ".")
    peers = ok[ok["external"].astype(bool)]
    for run, grp in peers.groupby("run", sort=False):
        cv = grp["continuous_violation"].astype(float)
        lines.append(f"{run}: excess between grid points {cv.median():.3g} median, {cv.max():.3g} worst.")
    return lines
