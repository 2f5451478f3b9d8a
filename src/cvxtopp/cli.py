"""Command line: ``cvxtopp solve`` and ``cvxtopp bench`` / ``cvxtopp report``.

Exit codes: 0 success; 2 a :class:`~cvxtopp.errors.CvxtoppError` (an output folder that cannot be written is an
:class:`~cvxtopp.errors.OutputError` naming ``--out``) or a standard output that cannot be written (one line on
stderr, no traceback unless ``--debug``); 3 an inaccurate solver status without
``--accept-inaccurate``; 130 interrupted (Ctrl-C); 143 terminated (SIGTERM; a bench ends its workers first);
1 anything else (a bug, with its traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn, TextIO, cast

from .cli_problem import ROBOTS as ROBOTS
from .cli_problem import add_problem_options, apply_limit_options, build_path, build_robot, parse_ee_speeds
from .cli_problem import parse_limits as parse_limits
from .cli_problem import parse_vector as parse_vector
from .cli_terminal import GuardedStdout, StdoutFailed, Terminated, in_flag_terms, on_sigterm_raise, silence_stdout
from .errors import CvxtoppError, InvalidInputError

log = logging.getLogger(__name__)

EXIT_OK, EXIT_BUG, EXIT_INPUT, EXIT_INACCURATE = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's convention for Ctrl-C
EXIT_TERMINATED = 143  # 128 + SIGTERM

#: the default sampling period of ``solve`` [s], and the most samples the default takes (a longer motion is
#: sampled every T/AUTO_SAMPLES)
DEFAULT_DT = 1e-3
AUTO_SAMPLES = 1_000_000
#: The unit of every number in ``cvxtopp solve --json`` (also printed in the payload's ``units``).
JSON_UNITS = {
    "duration": "s",
    "dt": "s (the sampling period of torque_rate and the exported samples)",
    "torque_jump": "fraction of tau_max: max_j |tau_j(k+1) - tau_j(k)| / tau_max_j over grid points",
    "torque_rate": "tau_max/s: max_j |d tau_j/dt| / tau_max_j",
    "grid_violation": "fraction of the limit, at the grid points",
    "continuous_violation": "fraction of the limit, anywhere on the path (dense RNEA check)",
    "build_time_s": "s",
    "solve_time_s": "s",
    "total_time_s": "s",
    "ee_speed": "per --ee-speed FRAME=V: limit in m/s; max_ratio = max over the path of |v_ee| / limit (dense check)",
    "s": "path coordinate (path units)",
    "sd": "path velocity ds/dt (path units/s)",
    "objective_value": "the objective's weighted sum (its terms in their own units)",
    "objective_terms": "unweighted term values: time s, thermal N^2 m^2 s, tv N m",
}


class _HelpFormatter(argparse.HelpFormatter):
    """Help with each option's default, where the text does not give it already (and not for flags)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.nargs == 0 or action.default in (None, [], argparse.SUPPRESS):
            return text
        return f"{text} (default: {action.default})"


class _OneLineParser(argparse.ArgumentParser):
    """argparse with the CLI's error contract: a bad option is one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INPUT, f"cvxtopp: error: {self.prog}: {message} (see {self.prog} --help)\n")


def make_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    parser = _OneLineParser(
        prog="cvxtopp",
        description="Smooth time-optimal path parameterisation.",
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks for cvxtopp errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True)

    solve = sub.add_parser("solve", help="solve one problem and print the result", formatter_class=_HelpFormatter)
    add_problem_options(solve)
    solve.add_argument("--method", default="socp", help="socp | toppra-lp | … (see cvxtopp methods)")
    solve.add_argument(
        "--solver",
        default=None,
        help="CVXPY solver name, or exact for toppra-lp's exact stage LPs (see cvxtopp methods; default CLARABEL)",
    )
    solve.add_argument("--smooth", default="none", help="none | bezier | improved-bezier")
    solve.add_argument("--max-jump", type=float, default=None, help="δ for --method smooth-socp")
    solve.add_argument(
        "--objective",
        default=None,
        help="what socp / smooth-socp minimise: terms [weight*]time|thermal|tv joined by +, e.g. time+0.1*thermal",
    )
    solve.add_argument(
        "--jerk-limit", default=None, metavar="J1,…", help="joint jerk limits [rad/s³] for --method jerk-scp"
    )
    solve.add_argument(
        "--option", action="append", default=[], metavar="NAME=VALUE", help="a method option (see cvxtopp methods)"
    )
    solve.add_argument(
        "--setting",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a solver setting: socp_backend, socp_split, direct, or solver_options.NAME for the solver",
    )
    solve.add_argument("--json", action="store_true", help="print one JSON object")
    solve.add_argument("--trajectory-csv", default=None, metavar="FILE", help="write the time samples to FILE (CSV)")
    solve.add_argument(
        "--trajectory-json",
        default=None,
        metavar="FILE",
        help="write the time samples to FILE as a ROS trajectory_msgs/JointTrajectory (JSON)",
    )
    solve.add_argument(
        "--dt",
        type=float,
        default=None,
        help=f"trajectory sampling period [s] (default: {DEFAULT_DT:g} s, or T/{AUTO_SAMPLES:.0e} for a motion longer"
        f" than {DEFAULT_DT * AUTO_SAMPLES:g} s)",
    )
    solve.add_argument("--accept-inaccurate", action="store_true", help="exit 0 on an inaccurate solver status")

    sub.add_parser("methods", help="list the formulations")

    bench = sub.add_parser(
        "bench",
        help="run a benchmark suite and write the report",
        formatter_class=_HelpFormatter,
    )
    bench.add_argument("--suite", default="default", help="default | quick | study | FILE")
    bench.add_argument("--out", default="reports", help="report folder (default reports/)")
    bench.add_argument("--quick", action="store_true", help="the quick suite (a smoke test)")
    bench.add_argument("--peers", dest="peers", action="store_true", default=True, help="run peers if installed")
    bench.add_argument("--no-peers", dest="peers", action="store_false", help="skip peer tools")
    bench.add_argument("--jobs", type=int, default=1, help="parallel processes (local), or the LocalCluster's workers")
    bench.add_argument(
        "--sample", type=int, default=None, metavar="K", help="run only the first K paths of the suite (a quick look)"
    )
    bench.add_argument(
        "--executor",
        default="local",
        metavar="SPEC",
        help="local | dask (a LocalCluster of --jobs workers) | dask=tcp://HOST:PORT (a running dask scheduler)",
    )
    bench.add_argument(
        "--no-resume",
        dest="resume",
        action="store_false",
        help="run every unit, ignoring an interrupted run's results.csv.partial in --out",
    )
    bench.add_argument(
        "--repeat", type=int, default=1, metavar="K", help="run each task K times and keep the fastest (best of K)"
    )

    report = sub.add_parser("report", help="rebuild the report from saved results", formatter_class=_HelpFormatter)
    report.add_argument("--from", dest="source", required=True, help="results CSV written by cvxtopp bench")
    report.add_argument("--out", default=None, help="report folder (default: the CSV's folder)")
    return parser


def _solve_command(args: argparse.Namespace) -> int:
    from . import metrics
    from .api import solve
    from .problem import Problem

    robot = apply_limit_options(build_robot(args.robot, args.torque_limit), args)
    path = build_path(args.path, robot, args.robot)
    speeds = parse_ee_speeds(args.ee_speed, robot)
    problem = Problem(
        robot, path, args.grid, scheme=args.scheme, sd_start=args.sd_start, sd_end=args.sd_end, constraints=speeds
    )
    options = _assignments(args.option, "--option")
    if args.max_jump is not None:
        options["max_jump"] = args.max_jump
    if args.objective is not None:
        options["objective"] = args.objective
    jerk = parse_vector("--jerk-limit", args.jerk_limit, robot.dof)
    if jerk is not None:
        options["jerk_limits"] = tuple(float(v) for v in jerk)
    settings: dict[str, object] = {}
    solver_options: dict[str, object] = {}
    for name, value in _assignments(args.setting, "--setting").items():
        if name.startswith("solver_options."):
            solver_options[name.removeprefix("solver_options.")] = value
        else:
            settings[name] = value
    if solver_options:
        settings["solver_options"] = solver_options
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = solve(problem, args.method, args.solver, options=options, settings=settings, certify=args.certify)
        if args.smooth != "none":
            from .smoothing import smooth

            result = smooth(result, method=args.smooth)
    dt = args.dt if args.dt is not None else max(DEFAULT_DT, result.duration / AUTO_SAMPLES)
    samples = result.trajectory().sample(dt)
    solved = result.problem  # the grid of the returned profile (refined around the switches when certified)
    values = metrics.evaluate_samples(result, samples).as_dict()
    del values["duration"]
    ee_speed = [
        {"frame": c.frame, "limit": c.limit, "max_ratio": ratio}
        for c, ratio in zip(speeds, metrics.ee_speed_ratios(solved, result.profile), strict=True)
    ]
    if args.trajectory_csv:
        samples.to_csv(args.trajectory_csv)
    if args.trajectory_json:
        samples.to_ros_json(args.trajectory_json)
    if args.json:
        payload = {
            "method": result.method,
            "smoother": result.smoother,
            "robot": robot.name,
            "path": path.name,
            "scheme": problem.scheme,
            "grid": solved.N,
            "grid_requested": problem.N,
            "solver": result.solver,
            "status": result.status,
            "feasibility": result.feasibility,
            "exchange_rounds": result.exchange_rounds,
            "interior_rows": len(result.problem.interior),
            "solver_status": result.solver_status,
            "duration": result.duration,
            "dt": dt,
            "objective": result.objective.label,
            "objective_value": result.objective.value,
            "objective_terms": {t.name: t.value for t in result.objective.terms},
            **values,
            "ee_speed": ee_speed,
            "build_time_s": result.timings.build_s,
            "solve_time_s": result.timings.solve_s,
            "total_time_s": result.timings.total_s,
            "iterations": result.iterations,
            "friction_iterations": result.friction_iterations,
            "notes": list(result.notes),
            "units": JSON_UNITS,
            "s": result.s.tolist(),
            "sd": result.sd.tolist(),
        }
        print(json.dumps(_json_safe(payload), allow_nan=False))
    else:
        print(
            f"{result.method}{'' if result.smoother == 'none' else ' + ' + result.smoother} on {robot.name}/"
            f"{path.name}, N={solved.N} ({problem.scheme}"
            + (f", {problem.N} refined around the switches" if solved.N != problem.N else "")
            + f"), solver {result.solver}: {result.status}"
        )
        print(f"  duration            {result.duration:.6f} s")
        goal = result.objective
        if goal.label != "time":
            terms = ", ".join(f"{t.name} {t.value:.6g} {t.unit}" for t in goal.terms)
            print(f"  objective           {goal.label} = {goal.value:.6g} ({terms})")
        print(f"  torque_jump         {values['torque_jump']:.4g} τmax (largest step between grid points)")
        print(f"  torque_rate         {values['torque_rate']:.4g} τmax/s (largest |dτ/dt|)")
        print(f"  grid_violation      {values['grid_violation']:.3g} of the limit (at the grid points)")
        cv = values["continuous_violation"]
        print(f"  continuous_violation {cv:.3g} of the limit (RNEA on every interval; {result.feasibility})")
        for entry in ee_speed:
            print(
                f"  ee_speed            max |v| of {entry['frame']} = {entry['max_ratio']:.6f} of its limit"
                f" {entry['limit']:g} m/s"
            )
        tm = result.timings
        parts = [("coefficients", tm.coefficients_s), ("build", tm.build_s), ("solve", tm.solve_s)]
        parts += [("smoothing", tm.smoothing_s)] if tm.smoothing_s else []
        parts += [("check", tm.check_s)] if tm.check_s else []
        split = ", ".join(f"{k} {v * 1e3:.1f}" for k, v in parts)
        print(f"  time                {tm.total_s * 1e3:.1f} ms ({split})")
        for note in result.notes:
            print(f"  note: {note}")
        if dt != DEFAULT_DT and args.dt is None:
            print(f"  note: sampled every {dt:.3g} s, 1/{AUTO_SAMPLES:.0e} of the motion (--dt sets the period)")
    if result.feasibility == "grid-only":
        print(
            f"cvxtopp: warning: grid-feasible only: between grid points a limit is exceeded by"
            f" {values['continuous_violation']:.3g} of itself ({problem.scheme}); the default interpolation scheme"
            " is certified",
            file=sys.stderr,
        )
    if result.status == "inaccurate" and not args.accept_inaccurate:
        from .api import inaccuracy, remedy

        print(f"cvxtopp: inaccurate result: {inaccuracy(result)}; {remedy(result, flags=True)}", file=sys.stderr)
        return EXIT_INACCURATE
    return EXIT_OK


def _assignments(items: list[str], flag: str) -> dict[str, object]:
    """NAME=VALUE pairs; VALUE as JSON where it parses (numbers, true/false, lists), else the string."""
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise InvalidInputError(flag, item, "expected NAME=VALUE")
        try:
            value: object = json.loads(text)
        except json.JSONDecodeError:
            value = text
        out[name.strip()] = value
    return out


def _methods_command(_: argparse.Namespace) -> int:
    from dataclasses import MISSING, fields

    from .formulations import methods

    for name, spec in methods().items():
        print(f"{name:16s} {spec.description}")
        print(f"{'':16s} {spec.capabilities.summary()}")
        shown = []
        for f in fields(spec.options):
            default = (
                "required"
                if f.name in spec.capabilities.requires
                else (repr(f.default) if f.default is not MISSING else "…")
            )
            shown.append(f"{f.name}={default}")
        print(f"{'':16s} options: {', '.join(shown) or 'none'}; solvers: {', '.join(spec.solvers())}")
    return EXIT_OK


def _bench_command(args: argparse.Namespace) -> int:
    from .bench.run import run_bench

    return run_bench(args)


def _report_command(args: argparse.Namespace) -> int:
    from .bench.report import rebuild_report
    from .bench.writing import output_errors

    source = Path(args.source)
    folder = Path(args.out) if args.out else source.parent
    try:
        with output_errors("--out", folder, "the previous report is unchanged"):
            out = rebuild_report(source, folder)
    except InvalidInputError as exc:
        flag = {"results_csv": "--from", "out": "--out"}.get(exc.field)
        if flag is None:
            raise
        raise InvalidInputError(flag, exc.value, exc.reason) from exc
    print(f"report written to {out}")
    return EXIT_OK


COMMANDS = {
    "solve": _solve_command,
    "methods": _methods_command,
    "bench": _bench_command,
    "report": _report_command,
}


def _json_safe(value: object) -> object:
    """``value`` with every non-finite float as None (strict JSON has no NaN or inf: a value not evaluated)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cvxtopp`` console script; returns the exit code."""
    parser = make_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    stdout = sys.stdout
    sys.stdout = cast(TextIO, GuardedStdout(stdout))
    old_sigterm = on_sigterm_raise()
    try:
        code = COMMANDS[args.command](args)
        sys.stdout.flush()  # a full disk or a closed pipe shows here, while the error can still be reported
        return code
    except CvxtoppError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"cvxtopp: error: {in_flag_terms(exc, args)}", file=sys.stderr)
        return EXIT_INPUT
    except StdoutFailed as exc:
        if args.debug:
            traceback.print_exc()
        silence_stdout(stdout)
        reason = "broken pipe (the reader closed it)" if isinstance(exc.error, BrokenPipeError) else str(exc.error)
        print(f"cvxtopp: error: standard output cannot be written: {reason}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        if args.debug:
            traceback.print_exc()
        print("cvxtopp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        if args.debug:
            traceback.print_exc()
        print("cvxtopp: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except Exception:  # a bug: say so loudly
        traceback.print_exc()
        return EXIT_BUG
    finally:
        sys.stdout = stdout
        if old_sigterm is not None:
            signal.signal(signal.SIGTERM, cast("signal._HANDLER", old_sigterm))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
