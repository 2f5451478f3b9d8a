"""Cold start: one ``cvxtopp solve`` process against a cold toppra script that does the same work.

Each run is a fresh Python process (imports, robot, path, dynamics, solve, output), timed wall-clock from the
parent; the two commands alternate (round-robin) and the best of ``--repeats`` runs of each is kept, so a slow
phase of the machine hits both alike.

Usage::

    python benchmarks/cold_start.py                      # arm6, random:1, N = 1000, toppra-lp --solver exact
    python benchmarks/cold_start.py --repeats 7 --grid 1000
    # the same against an older cvxtopp in the same run, the result written into reports/performance.md:
    git archive e851cbf src | tar -x -C /tmp/before
    python benchmarks/cold_start.py --compare /tmp/before/src --write

``--compare SRC`` also times the CLI with ``PYTHONPATH=SRC`` (its numba cache is filled by one untimed run
first, as this tree's is); ``--write`` replaces the cold-start section of ``reports/performance.md``, which
``benchmarks/peers.py`` keeps when it rewrites the report.

What each command does:

* ``cvxtopp solve --robot arm6 --path random:1 --grid 1000 --method toppra-lp --solver exact``: the shipped
  arm6 URDF (its effort and velocity limits), ``JointPath.random_waypoints(6, seed=1)``, the default certified
  solve (interpolation, exchange rounds, dense checks), the summary printed;
* the toppra script (:data:`TOPPRA_SCRIPT`): the same URDF, the same waypoints and cubic spline (scipy,
  not-a-knot), ``JointTorqueConstraint`` (pinocchio RNEA) and ``JointVelocityConstraint`` from the URDF's limits,
  ``TOPPRA(..., solver_wrapper="seidel")`` on the same uniform grid, ``compute_parameterization(0, 0)``, the
  duration printed.
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
URDF = REPO / "src" / "cvxtopp" / "data" / "arm6.urdf"
REPORT = REPO / "reports" / "performance.md"
#: the cold-start section of the report lies between these two lines
BEGIN, END = "<!-- cold-start: written by benchmarks/cold_start.py -->", "<!-- /cold-start -->"

#: toppra alone, as a user would write it (no cvxtopp import); argv: URDF, N
TOPPRA_SCRIPT = """
import sys
import numpy as np
import pinocchio as pin
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

urdf, N = sys.argv[1], int(sys.argv[2])
model = pin.buildModelFromUrdf(urdf)
data = model.createData()
rng = np.random.default_rng(1)
q = rng.uniform(-np.ones(model.nv), np.ones(model.nv), size=(6, model.nv))
chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
path = ta.SplineInterpolator(chord / chord[-1], q, bc_type="not-a-knot")
tau = np.asarray(model.effortLimit, dtype=float)
vel = np.asarray(model.velocityLimit, dtype=float)
torque = constraint.JointTorqueConstraint(
    lambda q, qd, qdd: pin.rnea(model, data, q, qd, qdd), np.column_stack([-tau, tau]), np.zeros(model.nv),
    discretization_scheme=constraint.DiscretizationType.Interpolation,
)
velocity = constraint.JointVelocityConstraint(np.column_stack([-vel, vel]))
grid = np.linspace(0.0, 1.0, N + 1)
instance = algo.TOPPRA([velocity, torque], path, gridpoints=grid, solver_wrapper="seidel")
_, sd, _ = instance.compute_parameterization(0.0, 0.0)
b = np.maximum(np.asarray(sd, dtype=float) ** 2, 0.0)
ds = np.diff(grid)
print(f"T = {np.sum(2.0 * ds / (np.sqrt(b[1:]) + np.sqrt(b[:-1]))):.6f} s")
"""


CLI = "cvxtopp solve --robot arm6 --path random:1 --grid {grid} --method toppra-lp --solver exact"
OURS, PEER, OLDER = "cvxtopp (this tree)", "toppra script (seidel)", "cvxtopp ({src})"


def commands(grid: int, compare: Path | None) -> dict[str, tuple[list[str], dict[str, str]]]:
    """The timed commands by label: (argv, environment)."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "PYTHONPATH": str(REPO / "src")}
    cli = [sys.executable, "-m", "cvxtopp.cli", *shlex.split(CLI.format(grid=grid))[1:]]
    out = {OURS: (cli, env), PEER: ([sys.executable, "-c", TOPPRA_SCRIPT, str(URDF), str(grid)], env)}
    if compare is not None:
        out[OLDER.format(src=compare)] = (cli, {**env, "PYTHONPATH": str(compare)})
    return out


def measure(grid: int, repeats: int, compare: Path | None) -> dict[str, float]:
    """Best wall-clock seconds of each command over ``repeats`` round-robin runs (one untimed run each first)."""
    cmds = commands(grid, compare)
    best = {name: float("inf") for name in cmds}
    for rnd in range(repeats + 1):
        for name, (cmd, env) in cmds.items():
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            if rnd > 0:  # the first round fills the numba caches
                best[name] = min(best[name], time.perf_counter() - t0)
    return best


def section(best: dict[str, float], grid: int, repeats: int, argv: list[str]) -> str:
    """The report's cold-start section (Markdown, between :data:`BEGIN` and :data:`END`)."""
    peer = best[PEER]
    rows = [f"| {name} | {seconds:.3f} | {seconds / peer:.3f} |" for name, seconds in best.items()]
    return "\n".join(
        [
            BEGIN,
            "## Cold start (one process per run)",
            "",
            f"Written by `python benchmarks/cold_start.py {' '.join(argv)}`".rstrip() + f" on"
            f" {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC ({os.cpu_count()} logical CPUs, load average"
            f" {', '.join(f'{x:.2f}' for x in os.getloadavg())} at the end, {platform.python_version()}). Each run"
            f" is a fresh process, timed from the parent; the commands alternate and the best of {repeats} runs"
            f" of each is kept. `{CLI.format(grid=grid)}` against a toppra script that does the same work"
            " (the same URDF, waypoints, spline, torque and velocity limits, grid; seidel; the duration printed;"
            " `TOPPRA_SCRIPT` in the benchmark).",
            "",
            "| command | best [s] | / toppra script |",
            "|---|---|---|",
            *rows,
            END,
        ]
    )


def write(text: str, report: Path = REPORT, begin: str = BEGIN, end: str = END) -> None:
    """Replace the section of ``report`` between ``begin`` and ``end`` (the cold-start one) by ``text``, or
    append it."""
    old = report.read_text(encoding="utf-8") if report.is_file() else ""
    if begin in old and end in old:
        head, rest = old.split(begin, 1)
        new = head + text + rest.split(end, 1)[1]
    else:
        new = old.rstrip("\n") + "\n\n" + text + "\n"
    report.write_text(new, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--compare", type=Path, default=None, metavar="SRC", help="also time cvxtopp from SRC")
    parser.add_argument("--write", action="store_true", help="write the section into reports/performance.md")
    args = parser.parse_args(argv)
    best = measure(args.grid, args.repeats, args.compare)
    text = section(best, args.grid, args.repeats, sys.argv[1:] if argv is None else list(argv))
    print(text)  # a script, not the library
    if args.write:
        write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
