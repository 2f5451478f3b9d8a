"""What to use, by goal: recommendations derived from the measured rows, each quoting the rows it rests on.

:func:`recommendations` answers three questions from a results frame (:func:`cvxtopp.bench.results.load_rows`):

* **fastest certified**: among the unsmoothed runs whose every limit holds between grid points (``certified``),
  the method and solver with the smallest median runtime relative to the certified SOCP of the same unit;
* **smoothest at a given penalty**: among the smoothers on certified bases, the one with the smallest median
  duration penalty at one torque jump per unit (:func:`cvxtopp.bench.tables.equal_jump_table`'s δ);
* **seed reproduction**: the command that reproduces the seed's Fig. 13, with its durations beside the seed's.

The report prints them at its top; the README quotes them from the committed report.
"""

from __future__ import annotations

import pandas as pd

from .results import run_label, solved_rows
from .tables import EQUAL_JUMP_REL, SEED_TIMES, fmt, pct

__all__ = ["recommendations"]

#: the reference run of every unit: the certified SOCP with Clarabel
_REFERENCE = ("socp", "none", "CLARABEL")
#: how a run label is given on the command line
_FLAGS = {
    "socp": "--method socp",
    "toppra-lp": "--method toppra-lp",
    "toppra-lp [exact]": "--method toppra-lp --solver exact",
    "smooth-socp": "--method smooth-socp --max-jump δ",
}


def _certified_units(frame: pd.DataFrame) -> pd.DataFrame:
    ok = solved_rows(frame)
    ok = ok[~ok["external"].astype(bool) & (ok["scheme"] == "interpolation")]
    return ok.assign(label=ok.apply(run_label, axis=1))


def _fastest(cert: pd.DataFrame) -> list[str]:
    plain = cert[(cert["smoother"] == "none") & (cert["feasibility"] == "certified")]
    ref = plain[(plain["method"] == _REFERENCE[0]) & (plain["solver"] == _REFERENCE[2])]
    ref = ref[["scenario", "N", "duration", "total_time_s"]]
    if ref.empty:
        return []
    joined = plain.merge(ref, on=["scenario", "N"], suffixes=("", "_ref"), how="inner")
    joined = joined.assign(
        ratio=joined["total_time_s"] / joined["total_time_s_ref"],
        excess=joined["duration"] / joined["duration_ref"] - 1,
    )
    stats = joined.groupby("label").agg(
        units=("ratio", "size"), ratio=("ratio", "median"), excess=("excess", "median"), worst=("excess", "max")
    )
    stats = stats[stats["units"] >= max(1, int(0.8 * len(ref)))]  # run on (nearly) every certified unit
    if stats.empty:
        return []
    best = str(stats["ratio"].idxmin())
    row = stats.loc[best]
    example = joined[joined["label"] == best].sort_values("N").iloc[-1]
    flags = _FLAGS.get(best, f"--method {best}")
    out = [
        f"**Fastest certified**: `{flags}` — median {row['ratio']:.2f}× the certified SOCP's total_time_s over"
        f" {int(row['units'])} certified units, every limit kept between grid points; duration median"
        f" {pct(row['excess'], 4)} against the SOCP (worst {pct(row['worst'], 4)}). Example: {example['scenario']}"
        f" N = {example['N']}: {fmt(example['total_time_s'], '.3g')} s against"
        f" {fmt(example['total_time_s_ref'], '.3g')} s, T = {example['duration']:.6f} s against"
        f" {example['duration_ref']:.6f} s."
    ]
    if best != "socp":
        out.append(
            "**Shortest certified**: `--method socp` (the default) — the optimum on the refined grid; every other"
            " certified run is compared with it above."
        )
    return out


def _smoothest(cert: pd.DataFrame, trade: pd.DataFrame) -> list[str]:
    if trade.empty:
        return []
    units = set(zip(cert["scenario"], cert["N"], strict=True))
    t = trade[[(s, n) in units for s, n in zip(trade["scenario"], trade["N"], strict=True)]]
    ref = t[(t["curve"] == "improved-bezier") & (t["base"] == "toppra-lp")].set_index(["scenario", "N"])["torque_jump"]
    if ref.empty:
        return []
    t = t.join(ref.rename("delta"), on=["scenario", "N"], how="inner")
    t = t.assign(kind=t["base"] + " + " + t["curve"], at_delta=t["torque_jump"] <= t["delta"] * (1 + EQUAL_JUMP_REL))
    stats = t.groupby("kind").agg(
        units=("penalty", "size"), reached=("at_delta", "sum"), penalty=("penalty", "median"), worst=("penalty", "max")
    )
    reliable = stats[stats["reached"] >= stats["reached"].max()]
    best = str(reliable["penalty"].idxmin())
    row = stats.loc[best]
    base, curve = best.split(" + ")
    flags = f"--method {base} --smooth {curve}" if curve != "smooth-socp" else "--method smooth-socp --max-jump δ"
    others = "; ".join(
        f"{k} {pct(r['penalty'], 3)} ({int(r['reached'])}/{int(r['units'])})" for k, r in stats.iterrows() if k != best
    )
    raw = cert[(cert["method"] == "toppra-lp") & (cert["smoother"] == "none") & (cert["solver"] == "CLARABEL")]
    return [
        f"**Smoothest at a given penalty**: `{flags}` — at the torque jump δ improved-bezier reaches (median"
        f" {ref.median():.3g} τmax, against {raw['torque_jump'].median():.3g} τmax unsmoothed), its duration"
        " penalty is median"
        f" {pct(row['penalty'], 3)} (worst {pct(row['worst'], 3)}) and it reaches δ in {int(row['reached'])} of"
        f" {int(row['units'])} certified units (δ is toppra-lp + improved-bezier's own jump, and smooth-socp is"
        f" given δ, so both reach it by construction). The others (median penalty, units at δ): {others}."
    ]


def _seed(repro: pd.DataFrame) -> list[str]:
    if repro.empty or "curve" not in repro:
        return []
    got = dict(zip(repro["curve"], repro["ours"], strict=True))
    seed = {"original" if k == "none" else k: v for k, v in SEED_TIMES.items()}
    text = ", ".join(f"{c} {got[c]:.4f} s (seed {seed[c]:.4f} s)" for c in seed if c in got)
    return [
        "**Seed reproduction**: `cvxtopp solve --robot two-link --path circle --method toppra-lp --scheme collocation"
        f" --grid 1000 --smooth improved-bezier` (or `--smooth bezier`, or none) — {text}. Collocation keeps the"
        " limits at the grid points only, as the seed; drop `--scheme collocation` for the certified profile."
    ]


def recommendations(frame: pd.DataFrame, trade: pd.DataFrame, repro: pd.DataFrame) -> list[str]:
    """What to use for each goal, from the rows (Markdown sentences; none where the rows do not say).

    Parameters
    ----------
    frame : pandas.DataFrame
        All rows (:func:`cvxtopp.bench.results.load_rows`).
    trade : pandas.DataFrame
        :func:`cvxtopp.bench.tables.tradeoff_rows`.
    repro : pandas.DataFrame
        :func:`cvxtopp.bench.tables.repro_table`.

    Returns
    -------
    list of str
        Fastest certified (and shortest certified), smoothest at a given penalty, seed reproduction.
    """
    cert = _certified_units(frame)
    return _fastest(cert) + _smoothest(cert, trade) + _seed(repro)
