"""The report's continuous-time feasibility section: how far each kind of run leaves its limits between grid
points, and what the certificate costs in duration.

Every row's ``continuous_violation`` is the dense RNEA check of :mod:`cvxtopp.feasibility` (torque with
friction, joint velocity and acceleration, on every whole interval). A scenario ``X`` in the collocation scheme
and its certified copy ``X-cert`` (:func:`cvxtopp.bench.suites.certified_copy`) share a path and a grid, so each
row's duration is compared with the certified SOCP of ``X-cert`` at the same N.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..feasibility import CONTINUOUS_LIMIT
from .figures import pyplot, save_figure
from .runner import run_label

__all__ = ["feasibility_table", "feasibility_findings", "excess_figure", "duration_figure", "CERT_SUFFIX"]

#: the name suffix of a certified copy of a scenario
CERT_SUFFIX = "-cert"
#: values of continuous_violation below this are drawn at it on the log axes
FLOOR = 1e-10
OK = ("optimal", "inaccurate")


def _with_reference(frame: pd.DataFrame) -> pd.DataFrame:
    """The solved rows with ``run``, ``base`` (scenario without the suffix) and ``T / T_cert``."""
    ok = frame[frame["status"].isin(OK)].copy()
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
    ok = _with_reference(frame)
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


def feasibility_findings(frame: pd.DataFrame) -> list[str]:
    """Sentences with their numbers: are the default-scheme rows certified, and what do the others exceed by."""
    ok = _with_reference(frame)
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


def _circle(frame: pd.DataFrame) -> pd.DataFrame:
    ok = _with_reference(frame)
    if ok.empty:
        return ok
    circ = ok[(ok["path"] == "circle") & (ok["limits"] == "torque") & (ok["smoother"] == "none")]
    circ = circ[circ["solver"].isin(["CLARABEL", "external", "exact"])]
    kind = np.where(circ["scheme"] == "interpolation", "certified", circ["scheme"])
    circ = circ.assign(curve=circ["run"] + " · " + np.where(circ["external"].astype(bool), "peer", kind))
    return circ


def _plot(frame: pd.DataFrame, column: str, path: Path, title: str, ylabel: str, log_y: bool) -> Path | None:
    circ = _circle(frame)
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
    return _plot(
        frame,
        "continuous_violation",
        path,
        "Excess between grid points against N — seed circle",
        "continuous_violation (fraction of the limit)",
        log_y=True,
    )


def duration_figure(frame: pd.DataFrame, path: Path) -> Path | None:
    """T against N on the seed's circle: collocation from below, certified from above."""
    return _plot(frame, "duration", path, "Duration against N — seed circle", "T [s]", log_y=False)
