"""The common figure helpers of the bench and the smoothing figures in the seed's style (seed Figs. 9–12).

matplotlib is imported only in this module and :mod:`cvxtopp.bench.figures_report`, and only when a figure is
drawn: :func:`pyplot` returns ``matplotlib.pyplot`` on the Agg backend with the report's style, and
:func:`save_figure` writes a PNG atomically and closes the figure.

* :func:`phase_plane_figure` — ṡ(s) of the original, bezier and improved-bezier profiles, with zoomed panels on
  the smoothed windows (Fig. 9);
* :func:`sdd_figure` — s̈(s) before and after (Figs. 10–11);
* :func:`torque_figure` — joint torques τ(t) before and after, τ by pinocchio RNEA on 1 ms samples, with the
  limits (Fig. 12);
* :func:`smoothing_figures` — all three from profiles, as the report draws them
  (:func:`cvxtopp.bench.figures_report.saved_smoothing_figures`).

Each figure function takes :class:`~cvxtopp.result.Result` objects (``*_figure``) or a Problem with labelled
profiles (``plot_*``) and an output path, writes one PNG with labelled axes, units and a legend, and returns the
path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..dynamics import path_coefficients
from ..files import atomic_write

if TYPE_CHECKING:
    from ..problem import Problem
    from ..result import Profile, Result

__all__ = [
    "phase_plane_figure",
    "sdd_figure",
    "torque_figure",
    "plot_phase_plane",
    "plot_sdd",
    "plot_torques",
    "smoothing_figures",
    "save_figure",
    "pyplot",
    "STYLE",
]

#: Line style per curve label: (colour, line style, width). Seed: original solid, bezier dashed blue,
#: improved-bezier red.
STYLE: dict[str, tuple[str, str, float]] = {
    "original": ("0.25", "-", 1.4),
    "none": ("0.25", "-", 1.4),
    "bezier": ("tab:blue", "--", 1.4),
    "improved-bezier": ("tab:red", "-", 1.2),
    "smooth-socp": ("tab:purple", "-.", 1.2),
}


def pyplot():
    """matplotlib.pyplot on the Agg backend with the report's style."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 9})
    return plt


def _style(label: str) -> dict[str, object]:
    colour, ls, lw = STYLE.get(label, ("tab:green", ":", 1.2))
    return {"color": colour, "linestyle": ls, "linewidth": lw}


def save_figure(fig, path: str | Path) -> Path:
    """Write the figure atomically (temporary file + rename) and close it."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, bbox_inches="tight"), suffix=".png")
    finally:
        plt.close(fig)


def _label(result: Result) -> str:
    return "original" if result.smoother == "none" else result.smoother


def _curves(results: Sequence[Result]) -> tuple[Problem, dict[str, Profile]]:
    if not results:
        raise ValueError("need at least one Result")
    problem = results[0].problem
    return problem, {_label(r): r.profile for r in results}


def _changed_regions(curves: Mapping[str, Profile], max_regions: int = 3) -> list[tuple[int, int]]:
    """Grid-node ranges where any curve differs from the first one (merged, widened, largest first)."""
    profiles = list(curves.values())
    if len(profiles) < 2:
        return []
    ref = profiles[0].sd
    diff = np.zeros_like(ref, dtype=bool)
    for p in profiles[1:]:
        diff |= np.abs(p.sd - ref) > 2e-3 * max(1e-12, float(ref.max()))
    idx = np.flatnonzero(diff)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 5)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    n = ref.shape[0]
    regions = []
    for a, b in zip(starts, ends, strict=True):
        pad = max(3, (b - a) // 3)
        regions.append((int(max(a - pad, 0)), int(min(b + pad, n - 1))))
    regions.sort(key=lambda r: r[1] - r[0], reverse=True)
    return sorted(regions[:max_regions])


def plot_phase_plane(problem: Problem, curves: Mapping[str, Profile], path: str | Path, title: str = "") -> Path:
    """Seed Fig. 9: ṡ(s) of each labelled profile, plus a zoom on each window where they differ.

    Parameters
    ----------
    problem : Problem
        Supplies the velocity cap (drawn where finite and below the plot's range).
    curves : mapping of label → Profile
        First entry is the reference (``"original"``); labels pick the style (:data:`STYLE`).
    path : str or Path
        PNG to write.
    """
    plt = pyplot()
    regions = _changed_regions(curves)
    ncols = max(len(regions), 1)
    fig = plt.figure(figsize=(4.0 * ncols, 6.8), constrained_layout=True)
    grid = fig.add_gridspec(2, ncols, height_ratios=[1.25, 1.0])
    top = fig.add_subplot(grid[0, :])
    for label, prof in curves.items():
        top.plot(prof.s, prof.sd, label=f"{label} (T = {prof.duration:.4f} s)", **_style(label))
    cap = np.sqrt(problem.b_upper)
    top_max = max(float(p.sd.max()) for p in curves.values())
    if np.isfinite(cap).any() and float(np.nanmin(cap)) < 1.5 * top_max:
        top.plot(problem.s, np.minimum(cap, 1.5 * top_max), color="0.6", linewidth=0.8, label="velocity cap")
    grid_s = next(iter(curves.values())).s  # the curves share their grid (a smoother keeps its base's)
    for a, b in regions:
        top.axvspan(grid_s[a], grid_s[b], color="0.85", alpha=0.5, linewidth=0)
    top.set_xlabel("s [path units]")
    top.set_ylabel("ṡ [path units/s]")
    top.set_title(title or "Phase plane: original and smoothed profiles (seed Fig. 9)")
    top.legend(loc="best")
    for i, (a, b) in enumerate(regions):
        ax = fig.add_subplot(grid[1, i])
        for label, prof in curves.items():
            ax.plot(prof.s[a : b + 1], prof.sd[a : b + 1], label=label, **_style(label))
        ax.set_xlabel("s [path units]")
        ax.set_ylabel("ṡ [path units/s]")
        ax.set_title(f"window s ∈ [{grid_s[a]:.3f}, {grid_s[b]:.3f}]", fontsize=9)
        if i == 0:
            ax.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def _step(ax, prof: Profile, label: str) -> None:
    s = prof.s
    ax.step(s[:-1], prof.a, where="post", label=label, **_style(label))


def plot_sdd(problem: Problem, curves: Mapping[str, Profile], path: str | Path, title: str = "") -> Path:
    """Seed Figs. 10–11: s̈(s) of each labelled profile (piecewise constant), before and after.

    The top panel overlays all curves; the bottom panel shows the torque jump at each grid node,
    max_j |m_j(s_k)(a_k − a_{k−1})|/τmax_j (``docs/design.md``, section "Metrics"), on a log scale, so the
    removed discontinuities show.
    """
    plt = pyplot()
    fig, (ax, jx) = plt.subplots(
        2, 1, figsize=(9.0, 6.4), sharex=True, constrained_layout=True, gridspec_kw={"height_ratios": [1.5, 1.0]}
    )
    for label, prof in curves.items():
        _step(ax, prof, label)
        # m = M q′ at the curve's own nodes (a certified curve may be on a refined grid)
        m = (
            problem.nodes.m
            if prof.s.shape == problem.s.shape and np.array_equal(prof.s, problem.s)
            else path_coefficients(problem.robot, problem.path, prof.s).m
        )
        gain = np.abs(m[1:-1]) / problem.robot.torque_scale
        jump = (gain * np.abs(np.diff(prof.a))[:, None]).max(axis=1)
        jx.semilogy(
            prof.s[1:-1], np.maximum(jump, 1e-6), label=f"{label} (max {jump.max(initial=0):.3f})", **_style(label)
        )
    ax.set_ylabel("s̈ [path units/s²]")
    ax.set_title(title or "Pseudo-acceleration before and after smoothing (seed Figs. 10–11)")
    ax.legend(loc="best")
    jx.set_xlabel("s [path units]")
    jx.set_ylabel("torque jump [τmax]")
    jx.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def plot_torques(
    problem: Problem, curves: Mapping[str, Profile], path: str | Path, title: str = "", dt: float = 1e-3
) -> Path:
    """Seed Fig. 12: joint torques τ_j(t) [N·m] of each labelled profile, with the torque limits.

    τ is re-evaluated by pinocchio RNEA (plus friction) on samples every ``dt`` seconds
    (:meth:`cvxtopp.Trajectory.sample`), independently of the formulations' linear model.
    """
    from ..trajectory import Trajectory

    plt = pyplot()
    n = problem.robot.dof
    ncols = 2 if n > 3 else 1
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(9.0 if ncols == 2 else 8.0, 2.4 * nrows + 0.6), sharex=True, constrained_layout=True
    )
    axes = np.atleast_1d(axes).ravel()
    for label, prof in curves.items():
        traj = Trajectory(problem.robot, problem.path, prof).sample(dt)
        for j in range(n):
            axes[j].plot(traj.t, traj.tau[:, j], label=label, **_style(label))
    for j in range(n):
        ax = axes[j]
        ax.axhline(problem.robot.torque_upper[j], color="0.5", linewidth=0.8, linestyle=":")
        ax.axhline(problem.robot.torque_lower[j], color="0.5", linewidth=0.8, linestyle=":")
        ax.set_ylabel(f"τ{j + 1} [N·m]")
        if j >= n - ncols:
            ax.set_xlabel("t [s]")
    for ax in axes[n:]:
        ax.set_visible(False)
    axes[0].legend(loc="best", fontsize=8, title="dotted: limits", title_fontsize=8)
    fig.suptitle(title or "Joint torques before and after smoothing (seed Fig. 12; RNEA, 1 ms samples)")
    return save_figure(fig, path)


def phase_plane_figure(results: Sequence[Result], path: str | Path, title: str = "") -> Path:
    """Seed Fig. 9 from Results (the original first, then the smoothed ones); see :func:`plot_phase_plane`."""
    problem, curves = _curves(results)
    return plot_phase_plane(problem, curves, path, title)


def sdd_figure(results: Sequence[Result], path: str | Path, title: str = "") -> Path:
    """Seed Figs. 10–11 from Results; see :func:`plot_sdd`."""
    problem, curves = _curves(results)
    return plot_sdd(problem, curves, path, title)


def torque_figure(results: Sequence[Result], path: str | Path, title: str = "", dt: float = 1e-3) -> Path:
    """Seed Fig. 12 from Results; see :func:`plot_torques`."""
    problem, curves = _curves(results)
    return plot_torques(problem, curves, path, title, dt=dt)


def smoothing_figures(
    problem: Problem, original: Profile, bezier: Profile, improved: Profile, folder: str | Path
) -> list[Path]:
    """The three smoothing figures for one problem, as the report draws them.

    Writes ``smoothing_phase_plane.png`` (Fig. 9), ``smoothing_sdd.png`` (Figs. 10–11) and
    ``smoothing_torques.png`` (Fig. 12, original vs improved-bezier) into ``folder``; returns their paths.
    """
    folder = Path(folder)
    three = {"original": original, "bezier": bezier, "improved-bezier": improved}
    return [
        plot_phase_plane(problem, three, folder / "smoothing_phase_plane.png"),
        plot_sdd(problem, three, folder / "smoothing_sdd.png"),
        plot_torques(problem, {"original": original, "improved-bezier": improved}, folder / "smoothing_torques.png"),
    ]
