"""The benchmark report: ``README.md``, ``figures/*.png`` and the raw CSV, rebuilt from a results CSV.

:func:`rebuild_report` needs only the results CSV (and, for the seed-style figures, the saved profiles under
``profiles/`` and ``run_info.json`` next to it); it never solves anything. Every file is written to a temporary
folder inside the report folder first and moved into place (one rename each) only when all are written
(:func:`cvxtopp.bench.writing.staged_folder`), so a failure such as a full disk leaves the previous report.
This module orchestrates the report; the pieces live in

* :mod:`cvxtopp.bench.results` — the CSV schema, the rows and the saved profiles;
* :mod:`cvxtopp.bench.environment` — ``run_info.json`` and the environment table;
* :mod:`cvxtopp.bench.tables` — the tables (and the quantities they need);
* :mod:`cvxtopp.bench.findings` — the findings, sentences with their numbers;
* :mod:`cvxtopp.bench.figures_report` and :mod:`cvxtopp.bench.figures` — the figures (the only modules that
  import matplotlib).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..files import atomic_write_text
from ..formulations.feasible_sets import maximum_velocity_curve
from ..problem import Problem
from . import figures_report as fr
from .environment import RUN_INFO, RunInfo, environment, known_scenarios, read_run_info, write_run_info
from .findings import feasibility_findings, findings
from .recommend import recommendations
from .results import COLUMNS, RESULTS_CSV, SavedProfiles, figure_unit, load_rows, time_rows
from .study_report import study_markdown
from .suites import build_path, build_robot
from .tables import (
    EQUAL_JUMP_REL,
    SEED_TIMES,
    equal_jump_table,
    failure_table,
    feasibility_table,
    fit_slope,
    gap_display,
    gap_table,
    main_table,
    md_table,
    objective_table,
    repro_display,
    repro_table,
    runtime_display,
    runtime_table,
    socp_table,
    summary_table,
    tradeoff_rows,
)
from .writing import check_writable, staged_folder

log = logging.getLogger(__name__)

__all__ = [
    "rebuild_report",
    # the report's helpers, defined in the modules above, for the callers of the report
    "write_run_info",
    "environment",
    "maximum_velocity_curve",
    "fit_slope",
    "SEED_TIMES",
]

FIG_DIR = "figures"


@dataclass(frozen=True)
class _Tables:
    """The tables computed from the rows that both the figures and the Markdown use."""

    repro: pd.DataFrame
    repro_n: str
    runtime: pd.DataFrame
    slopes: dict[str, float]
    rt_scenario: str
    gaps: pd.DataFrame
    trade: pd.DataFrame

    @classmethod
    def of(cls, frame: pd.DataFrame) -> _Tables:
        repro, repro_n = repro_table(frame)
        runtime, slopes, rt_scenario = runtime_table(frame)
        gaps = gap_table(frame, rt_scenario) if rt_scenario else pd.DataFrame()
        return cls(repro, repro_n, runtime, slopes, rt_scenario, gaps, tradeoff_rows(frame))


def rebuild_report(csv_path: str | Path, out: str | Path | None = None) -> Path:
    """Write ``README.md``, ``figures/*.png`` and ``results.csv`` from a results CSV.

    Parameters
    ----------
    csv_path : str or Path
        A ``results.csv`` written by :func:`cvxtopp.bench.runner.run_suite` (possibly cut short), or a run's
        folder (its ``results.parquet``, else its ``results.csv``). A study (``suite_kind`` ``study`` in the
        run's ``run_info.json``) gets the study report (:mod:`cvxtopp.bench.study_report`).
    out : str or Path, optional
        Report folder; default the CSV's folder. Saved profiles and ``run_info.json`` are read from the CSV's
        folder; the rows and ``run_info.json`` are copied to ``out`` when it is another folder (the input is
        never modified).

    Returns
    -------
    Path
        The README written.

    Raises
    ------
    InvalidInputError
        When ``csv_path`` is not a results CSV (field ``results_csv``), or ``out`` cannot be created or written
        (field ``out``), before anything is written.
    OSError
        When a file cannot be written (a full disk, a read-only place). The files are written to a temporary
        folder inside ``out`` first and moved into place only when all are written, so the previous report
        stays as it was.
    """
    csv_path = Path(csv_path)
    src = csv_path if csv_path.is_dir() else csv_path.parent
    out = Path(out) if out is not None else src
    frame = load_rows(csv_path)  # before anything is written: an input that is not a results CSV is refused
    check_writable(out, "out")  # then a folder that cannot be written, before the figures are drawn
    info = read_run_info(src)
    dt = float(info.get("dt", 1e-3))
    study = info.get("suite_kind") == "study"
    with staged_folder(out) as stage:  # every file first, then each moved into place: a failure changes nothing
        if out.resolve() != src.resolve():  # elsewhere, the rows (normalised) and the run's metadata go with it
            atomic_write_text(stage / RESULTS_CSV, frame[list(COLUMNS)].to_csv(index=False))
            if info:
                atomic_write_text(stage / RUN_INFO, json.dumps(info, indent=2, ensure_ascii=False) + "\n")
        figs = stage / FIG_DIR
        if study:  # many paths: distributions, not rows
            text, _ = study_markdown(frame, info, figs)
        else:
            timed = time_rows(frame)  # the comparisons of time-optimal runs; other objectives get their own table
            tables = _Tables.of(timed)
            written = _profile_figures(frame, info, src, figs, dt) + _row_figures(timed, tables, figs, _repeats(info))
            text = _markdown(frame, info, tables, written)
        atomic_write_text(stage / "README.md", text)
    return out / "README.md"


# ----------------------------------------------------------------------------- figures
def _figure_problem(scn_name: str, saved: SavedProfiles, info: RunInfo) -> Problem | None:
    """The figure unit's problem, rebuilt from its scenario on the saved grid (None when that fails)."""
    scenarios = known_scenarios(info)
    if scn_name not in scenarios:
        return None
    scn = scenarios[scn_name]
    try:
        robot = build_robot(scn)
        return Problem(robot, build_path(scn, robot), saved.s, scheme=scn.scheme)
    except Exception as exc:  # figures only
        log.warning("could not rebuild scenario %s for the figures: %s", scn_name, exc)
        return None


_SMOOTHING_CAPTIONS = {
    "phase": "Original, bezier and improved-bezier profiles in the phase plane, with the smoothed windows"
    " enlarged (seed Fig. 9)",
    "sdd": "Path acceleration s̈ before and after smoothing (seed Figs. 10–11)",
    "torque": "Joint torques before and after smoothing, RNEA at 1 ms samples (seed Fig. 12)",
}


def _profile_figures(frame: pd.DataFrame, info: RunInfo, src: Path, figs: Path, dt: float) -> list[tuple[str, str]]:
    """(file, caption) of the figures drawn from the saved profiles of one unit (seed Figs. 6–12)."""
    unit = figure_unit(frame, src)
    if unit is None:
        return []
    scn_name, N, saved = unit
    problem = _figure_problem(scn_name, saved, info)
    if problem is None:
        return []
    where = f"{scn_name}, N = {N}"
    written: list[tuple[str, str]] = []
    drawn: tuple[tuple[Callable[..., Path | None], str, str], ...] = (
        (
            fr.phase_plane_sets_figure,
            "fig06_phase_plane.png",
            "Phase plane (seed Fig. 6): maximum velocity curve, controllable sets (red), reachable sets (blue)"
            " and the optimum",
        ),
        (
            fr.optimum_sdd_figure,
            "fig07_sdd.png",
            "Path acceleration s̈ of the toppra-lp and socp optima, one panel each (seed Fig. 7), the three"
            " largest jumps marked Sp1–Sp3",
        ),
    )
    for fn, name, caption in drawn:
        got = fn(problem, saved, figs / name, f"{caption.split(' (')[0]} — {where}")
        if got:
            written.append((got.name, f"{caption} — {where}."))
    got = fr.optimum_torques_figure(
        problem, saved, figs / "fig08_torques.png", f"Joint torques of the toppra-lp optimum — {where}", dt
    )
    if got:
        written.append(
            (
                got.name,
                f"Joint torques of the toppra-lp optimum, RNEA at {dt * 1e3:g} ms samples, with"
                f" the limits (seed Fig. 8) — {where}.",
            )
        )
    for path in fr.saved_smoothing_figures(problem, saved, figs):
        caption = next((c for k, c in _SMOOTHING_CAPTIONS.items() if k in path.name), "Smoothing (seed Figs. 9–12)")
        written.append((path.name, f"{caption} — toppra-lp base, {where}."))
    return written


def _repeats(info: RunInfo) -> str:
    """How the runtimes were taken, for the captions."""
    k = int(info.get("repeat", 1) or 1)
    if k > 1:
        return f"best of {k} runs per task"
    return "one run per task (`cvxtopp bench --repeat K` keeps the best of K)"


def _row_figures(frame: pd.DataFrame, tables: _Tables, figs: Path, repeats: str) -> list[tuple[str, str]]:
    """(file, caption) of the figures drawn from the rows (seed Fig. 13 and the sweeps over N)."""
    drawn: list[tuple[Path | None, str]] = []
    if not tables.repro.empty:
        drawn.append(
            (
                fr.times_figure(
                    tables.repro,
                    figs / "fig13_times.png",
                    f"Time of the three curves, toppra-lp, circle {tables.repro_n}",
                ),
                f"Trajectory time of the original, bezier and improved-bezier curves, ours (collocation as the"
                f" seed, and certified) beside the seed's (seed Fig. 13), {tables.repro_n}; points, on a time axis"
                " that does not start at 0.",
            )
        )
    drawn.append(
        (
            fr.excess_figure(frame, figs / "excess_vs_n.png"),
            "Excess between grid points against N on the seed's circle (log–log): collocation (dashed) falls like"
            " O(Δ), toppra's Interpolation like O(Δ²); the certified runs stay below 1e-6 (dotted line).",
        )
    )
    drawn.append(
        (
            fr.duration_figure(frame, figs / "duration_vs_n.png"),
            "Duration against N on the seed's circle: collocation approaches the continuous optimum from below,"
            " the certified runs from above.",
        )
    )
    if not tables.runtime.empty:
        title = f"Runtime against N — {tables.rt_scenario}"
        drawn.append(
            (
                fr.runtime_figure(tables.runtime, tables.slopes, figs / "runtime_vs_n.png", title),
                f"Runtime against N (log–log) with the least-squares slope per method; {repeats}.",
            )
        )
    if not tables.gaps.empty:
        title = f"Gap to the SOCP optimum against N — {tables.rt_scenario}"
        drawn.append(
            (
                fr.gap_figure(tables.gaps, figs / "gap_vs_n.png", title),
                "T/T_socp − 1 against N (log–log; only positive gaps can be shown; overlapping lines are the same"
                " discrete problem solved by different codes).",
            )
        )
    if not tables.trade.empty:
        title = "Smoothing: duration penalty vs torque jump"
        drawn.append(
            (
                fr.tradeoff_figure(tables.trade, figs / "smoothing_tradeoff.png", title),
                "Every smoothed run: duration penalty [%] over its unsmoothed base against torque_jump, one panel"
                " per base (smooth-socp against the toppra-lp base). Penalties below 0 are runs shorter than"
                " their base: a toppra-lp greedy base that stalled short of the optimum, part of whose time the"
                " smoother's local re-solve recovers.",
            )
        )
    return [(path.name, caption) for path, caption in drawn if path is not None]


# ----------------------------------------------------------------------------- Markdown
def _markdown(frame: pd.DataFrame, info: RunInfo, tables: _Tables, figures: list[tuple[str, str]]) -> str:
    lines: list[str] = []
    suite = info.get("suite", "unknown")
    lines += [f"# cvxtopp benchmark report — suite `{suite}`", ""]
    lines += [
        "Written by `cvxtopp bench` (rebuild with `cvxtopp report --from reports/results.csv`; the suites are in"
        " `benchmarks/`). toppra-lp rows run without the reachable sets; the sets of the phase-plane figure come"
        " from one extra run that no row counts. Definitions of every metric: `docs/design.md`, section"
        ' "Metrics" (`duration` T [s]; `gap` = T/T_socp − 1 against the SOCP with Clarabel on the same grid;'
        " `torque_jump` = max |Δτ_j|/τmax_j at grid points [fraction of τmax]; `torque_rate` = max |dτ_j/dt|/τmax_j"
        " [τmax/s]; `grid_violation` [fraction of the limit] at the constraint points; `continuous_violation`"
        " [fraction of the limit] on every whole interval, τ re-evaluated by RNEA (the dense check);"
        " `feasibility` certified when that is ≤ 1e-6, grid-only otherwise). Times are wall-clock seconds on a"
        " shared machine; `total_time_s` = coefficients + build + solve (+ smoothing) + the dense checks.",
        "",
    ]
    timed = time_rows(frame)
    advice = recommendations(timed, tables.trade, tables.repro)
    if advice:
        lines += ["## What to use", "", "Derived from the rows of this run; each line quotes the rows it rests on.", ""]
        lines += [f"- {a}" for a in advice] + [""]
    wall = info.get("wall_time_s")
    if wall is not None:
        lines += [f"Run wall time: **{float(wall):.1f} s** with `--jobs {info.get('jobs', 1)}`; {len(frame)} rows.", ""]
    lines += ["## Environment", ""]
    env = info.get("environment") or environment()
    lines += ["| item | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in dict(env).items()] + [""]
    notices = list(info.get("notices", []))
    if notices:
        lines += ["Notices:", ""] + [f"- {n}" for n in notices] + [""]

    lines += ["## Findings", "", "Computed from the rows below; each sentence carries its numbers.", ""]
    sentences = findings(timed, tables.repro, tables.runtime, tables.slopes, tables.trade)
    lines += [f"- {s}" for s in sentences + feasibility_findings(timed)] + [""]

    feas = feasibility_table(timed)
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
            md_table(feas),
        ]

    lines += ["## Reproduction of the seed (Fig. 13)", ""]
    if tables.repro.empty:
        lines += ["_No toppra-lp row on the circle._", ""]
    else:
        lines += [
            f"toppra-lp on the seed's two-link circle, {tables.repro_n}. `ours`: collocation, as the seed (limits at"
            " the grid points only; `excess (ours)` is how far the torques leave them in between); `ours, certified`:"
            " the default interpolation scheme with its exchange rounds, every limit kept on every whole interval to"
            " 1e-6. The certified curve is the longer by the time the grid let the collocation profile take."
            " Seed times from its Fig. 13; the deltas compare the collocation column with them.",
            "",
            md_table(repro_display(tables.repro)),
        ]

    if figures:
        lines += ["## Figures", ""]
        for name, caption in figures:
            lines += [f"**{caption}**", "", f"![{caption}]({FIG_DIR}/{name})", ""]

    lines += ["## Runtime against N", ""]
    if tables.runtime.empty:
        lines += ["_Fewer than two grid sizes on the circle._", ""]
    else:
        lines += [
            f"`total_time_s` [s] on `{tables.rt_scenario}` ({_repeats(info)}); last row: fitted slope of log t"
            " against log N.",
            "",
            md_table(runtime_display(tables.runtime, tables.slopes)),
        ]
        if not tables.gaps.empty:
            lines += ["Gap T/T_socp − 1 on the same runs:", "", md_table(gap_display(tables.gaps))]

    lines += ["## SOCP solvers", ""]
    socp = socp_table(timed)
    if socp.empty:
        lines += ["_No SOCP rows._", ""]
    else:
        lines += ["`gap` here is against Clarabel on the same grid.", "", md_table(socp)]

    equal = equal_jump_table(tables.trade)
    if not equal.empty:
        at_delta = int((equal["all at δ"] == "yes").sum())
        lines += ["## Smoothing at equal torque jump", ""]
        lines += [
            "Penalty = T/T_base − 1 against the unsmoothed run of the same base, at one torque jump δ per unit: the"
            " torque_jump [fraction of τmax] improved-bezier reached on the toppra-lp base, which is also the δ"
            " smooth-socp is given. A run whose jump is larger than δ (by more than"
            f" {EQUAL_JUMP_REL:g} relative) shows its jump instead of a penalty; every run reached δ in {at_delta}"
            f" of {len(equal)} units. A negative penalty is a smoothed run shorter than its base: the base is a"
            " toppra-lp greedy profile that fell short of the optimum (a stall), and the smoother's local re-solve"
            " recovers part of that time.",
            "",
            md_table(equal),
        ]

    goals = objective_table(frame)
    if not goals.empty:
        lines += ["## Objectives", ""]
        lines += [
            "The scenarios' objectives beyond time (`objective` in the suite; docs/objectives.md), each beside the"
            " unit's time-optimal socp and toppra-lp rows. `gap` = T/T_socp − 1 against the time-optimal SOCP;"
            " thermal energy Σ_k t_k Σ_j τ_kj² with unit weights, and its change against the time-optimal SOCP;"
            " `objective_value` the run's own objective at its profile.",
            "",
            md_table(goals),
        ]

    lines += ["## Summary over all scenarios", ""]
    lines += [
        "Each line aggregates one kind of run over every scenario and grid size (medians and worst cases of the"
        " solved runs).",
        "",
        md_table(summary_table(frame)),
    ]
    failures = failure_table(frame)
    if not failures.empty:
        lines += ["## Failed runs", "", md_table(failures)]

    lines += ["## Results per scenario", ""]
    scn_info = {d.get("name"): d for d in info.get("scenarios", [])}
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
        lines += [md_table(main_table(unit))]
    lines += ["## Columns of results.csv", "", ", ".join(f"`{c}`" for c in COLUMNS), ""]
    return "\n".join(lines)
