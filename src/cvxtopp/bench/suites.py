"""Benchmark suites: scenarios (robot × path × grid sizes × limits × friction) and the methods to run on them.

A **suite** is a named list of :class:`Scenario` (both defined, and validated, in :mod:`cvxtopp.bench.scenario`;
re-exported here). Each scenario is run at every grid size in ``grids`` with
every method × smoother × solver it lists (see :mod:`cvxtopp.bench.runner`). Two suites are built in:

* ``default`` — what ``cvxtopp bench`` runs: the seed's two-link circle (Shen et al., seed §4) at
  N ∈ {100, 250, 500, 1000, 2000}; the same circle with Coulomb f_c = (1.0, 0.5) N·m and viscous
  K_v = (2.0, 1.0) N·m·s/rad friction; eight seeded random waypoint paths on the shipped 6-DoF ``arm6``
  (torque limits only; its URDF velocity limits are removed so that the runs exercise the dynamics rows); two of
  them again *with* the URDF velocity limits (3.15 rad/s), where the SOCP is known to end "inaccurate"; and,
  when example-robot-data is installed, UR5 and Panda scenarios with their URDF torque and velocity limits.
  The solvers other than Clarabel (SCS is slow on 6-DoF SOCPs) run on the first seed(s) of each group only,
  to keep the suite's run time within CI-like budgets.
* ``quick`` — a smoke test for CI: the circle at N ∈ {100, 250}, one arm6 path.

Both run their scenarios in the ``collocation`` scheme (the seed's reproduction, grid-feasible only) and again
as ``<name>-cert`` copies in the default ``interpolation`` scheme, certified between grid points
(:func:`certified_copy`).

Suite files
-----------
A suite can also be read from a TOML (``.toml``, parsed by :mod:`tomllib`) or JSON (``.json``) file with the
same structure::

    name = "my-suite"
    description = "what it is for"
    certified_copies = true         # also every scenario as <name>-cert in the default scheme (certified)
    kind = "bench"                  # or "study": many paths, a report of distributions (default "bench")

    [defaults]                      # any Scenario field; applies to every scenario below
    grids = [250]
    solvers = ["all"]

    [[scenario]]
    name = "circle"
    robot = "two-link"              # two-link | arm6 | urdf:PATH | erd:ur5 | erd:panda | erd:xarm7 | erd:kinova
    path = "circle"                 # circle | random:SEED | waypoints:CSV
    grids = [100, 1000]
    sets_at = [1000]                # toppra-lp also computes the reachable sets here; profiles are kept

    [[scenario]]
    name = "arm6"
    robot = "arm6"
    path = "random"
    seeds = [1, 2, 3]               # expands into arm6-s1, arm6-s2, arm6-s3 with path random:SEED
    velocity_limits = "none"        # "robot" (the model's own, default) | "none" | [v1, …, vn] rad/s
    objective = ["time+0.1*thermal"]  # socp and smooth-socp once more per objective (docs/objectives.md)

Fields (all optional except ``name``, ``robot`` and ``path``): see :class:`Scenario`. Unknown keys are an
error that lists the valid ones. ``benchmarks/*.toml`` holds the built-in suites written in this format.
"""

from __future__ import annotations

import json
import logging
from dataclasses import fields, replace
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path
from typing import Literal

import numpy as np
import tomllib

from ..errors import InvalidInputError
from ..path import JointPath
from ..robot import Robot
from .scenario import Scenario, Suite

log = logging.getLogger(__name__)

__all__ = [
    "Scenario",  # from .scenario
    "Suite",  # from .scenario
    "load_suite",
    "builtin_suites",
    "build_robot",
    "build_path",
    "missing_requirement",
    "SEED_FRICTION",
]

#: the friction of the seed's scenario with friction (seed eq. 12–13): (f_c [N·m], K_v [N·m·s/rad]) per joint.
SEED_FRICTION = ((1.0, 0.5), (2.0, 1.0))

#: example-robot-data models: URDF below the package's ``robots`` folder, joints to lock (fingers).
ERD_ROBOTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", ()),
    "kinova": ("kinova_description/robots/kinova.urdf", ()),  # three continuous joints
}


# ----------------------------------------------------------------------------- built-in suites
def _default_suite() -> Suite:
    circle = Scenario(
        "circle",
        "two-link",
        "circle",
        grids=(100, 250, 500, 1000, 2000),
        scheme="collocation",
        solver_grids=(100, 250, 500, 1000),
        sets_at=(1000,),
        description="seed §4: planar two-link arm, τmax = (20, 10) N·m, circle r = 0.5 m about (0, 1) m",
    )
    fc, kv = SEED_FRICTION
    friction = Scenario(
        "circle-friction",
        "two-link",
        "circle",
        grids=(250, 1000),
        scheme="collocation",
        coulomb=fc,
        viscous=kv,
        solver_grids=(250,),
        description="the seed's circle with Coulomb f_c = (1.0, 0.5) N·m and viscous K_v = (2.0, 1.0) N·m·s/rad",
    )
    arm = tuple(
        Scenario(
            f"arm6-s{seed}",
            "arm6",
            f"random:{seed}",
            grids=(500,),
            scheme="collocation",
            velocity_limits="none",
            solvers=("all",) if seed <= 2 else ("CLARABEL",),
            description="shipped 6-DoF arm, 6 random waypoints, torque limits only",
        )
        for seed in range(1, 9)
    )
    arm_vel = tuple(
        Scenario(
            f"arm6-vel-s{seed}",
            "arm6",
            f"random:{seed}",
            grids=(500,),
            scheme="collocation",
            velocity_limits="robot",
            solvers=("all",) if seed == 1 else ("CLARABEL",),
            description="shipped 6-DoF arm, random waypoints, torque + URDF velocity limits 3.15 rad/s",
        )
        for seed in (1, 2)
    )
    erd = tuple(
        Scenario(
            f"{name}-s{seed}",
            f"erd:{name}",
            f"random:{seed}",
            grids=(500,),
            scheme="collocation",
            velocity_limits="robot",
            solvers=("all",) if seed == 1 else ("CLARABEL",),
            description=f"example-robot-data {name}{locked}, random waypoints, URDF torque + velocity limits",
        )
        for name, locked in (("ur5", ""), ("panda", " (fingers locked)"))
        for seed in (1, 2)
    )
    grid_feasible = (circle, friction) + arm + arm_vel + erd
    return Suite(
        "default",
        grid_feasible + tuple(certified_copy(sc) for sc in grid_feasible),
        description="the seed's circle, with friction, random 6-DoF paths; UR5/Panda with example-robot-data",
    )


def certified_copy(scenario: Scenario) -> Scenario:
    """``scenario`` in the default scheme (interpolation, certified), named ``<name>-cert``, Clarabel only.

    The peers run in the grid-feasible original (they do not depend on our scheme).
    """
    return replace(
        scenario,
        name=f"{scenario.name}-cert",
        scheme="interpolation",
        solvers=("CLARABEL",),
        peers=False,
        sets_at=(),
        description=f"{scenario.description} (certified between grid points)",
    )


def _quick_suite() -> Suite:
    circle = Scenario(
        "circle",
        "two-link",
        "circle",
        grids=(100, 250),
        scheme="collocation",
        solver_grids=(100,),
        sets_at=(250,),
        description="seed §4: planar two-link arm on the circle (smoke test)",
    )
    arm = Scenario(
        "arm6-s1",
        "arm6",
        "random:1",
        grids=(100,),
        scheme="collocation",
        velocity_limits="none",
        solvers=("CLARABEL",),
        description="shipped 6-DoF arm, random waypoints (seed 1), torque limits only",
    )
    return Suite(
        "quick",
        (circle, arm, certified_copy(circle), certified_copy(arm)),
        description="CI smoke test: the same kinds of files, on a small suite",
    )


#: the study's robots, in the order its paths cycle through them
STUDY_ROBOTS = ("arm6", "erd:ur5", "erd:panda", "erd:kinova")
#: the study's number of random paths, and the grid sizes they cycle through (runtime against N)
STUDY_PATHS = 1000
STUDY_GRIDS = (50, 100, 200)
#: every STUDY_CVXPY-th path also runs toppra-lp with its CVXPY stage LPs (the others: the exact stage solver,
#: the same LPs), and every STUDY_SMOOTH-th path (a multiple) the smoothers and smooth-socp
STUDY_CVXPY = 10
STUDY_SMOOTH = 100


def _study_suite() -> Suite:
    """``study``: :data:`STUDY_PATHS` seeded random waypoint paths spread over :data:`STUDY_ROBOTS`, each in the
    default scheme (certified) and in the reference scheme (collocation, the seed's and toppra's)."""
    scenarios: list[Scenario] = []
    for k in range(STUDY_PATHS):
        robot, seed = STUDY_ROBOTS[k % len(STUDY_ROBOTS)], k // len(STUDY_ROBOTS) + 1
        smooth = k % STUDY_SMOOTH == 0
        base = Scenario(
            f"study-{robot.removeprefix('erd:')}-s{seed}",
            robot,
            f"random:{seed}",
            grids=(STUDY_GRIDS[(k // len(STUDY_ROBOTS)) % len(STUDY_GRIDS)],),
            scheme="interpolation",
            velocity_limits="robot",
            methods=("socp", "toppra-lp", "smooth-socp") if smooth else ("socp", "toppra-lp"),
            smoothers=("none", "bezier", "improved-bezier") if smooth else ("none",),
            solvers=("CLARABEL",),
            peers=False,
            cvxpy_stages=k % STUDY_CVXPY == 0,
            description=f"{robot}, random waypoints (seed {seed}), URDF torque + velocity limits",
        )
        reference = replace(
            base, name=f"{base.name}-coll", scheme="collocation", methods=("socp", "toppra-lp"), smoothers=("none",)
        )
        scenarios += [base, reference]
    return Suite(
        "study",
        tuple(scenarios),
        description=f"{STUDY_PATHS} random paths on {', '.join(STUDY_ROBOTS)}, certified and collocation",
        kind="study",
    )


def sample_suite(suite: Suite, k: int) -> Suite:
    """The first ``k`` paths of ``suite`` (a path: its scenarios with the same robot and path, all schemes)."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise InvalidInputError("--sample", k, "must be an integer >= 1 (the number of paths)")
    paths: list[tuple[str, str]] = []
    for scn in suite.scenarios:
        if (scn.robot, scn.path) not in paths:
            paths.append((scn.robot, scn.path))
    keep = set(paths[:k])
    picked = tuple(scn for scn in suite.scenarios if (scn.robot, scn.path) in keep)
    return replace(suite, scenarios=picked, description=f"{suite.description} (sample of {len(keep)} paths)")


def builtin_suites() -> dict[str, Suite]:
    """The built-in suites by name (``default``, ``quick``, ``study``)."""
    return {"default": _default_suite(), "quick": _quick_suite(), "study": _study_suite()}


# ----------------------------------------------------------------------------- suite files
_SCENARIO_KEYS = tuple(f.name for f in fields(Scenario))


def _scenario_from_mapping(entry: dict[str, object], defaults: dict[str, object], where: str) -> list[Scenario]:
    merged = {**defaults, **entry}
    seeds = merged.pop("seeds", None)
    unknown = sorted(set(merged) - set(_SCENARIO_KEYS))
    if unknown:
        raise InvalidInputError(where, unknown, f"unknown keys; valid: {', '.join(_SCENARIO_KEYS + ('seeds',))}")
    for key in ("name", "robot", "path"):
        if key not in merged:
            raise InvalidInputError(where, key, "is required")
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in merged.items()}
    if seeds is None:
        return [Scenario(**kwargs)]  # type: ignore[arg-type]  # keys checked above; Scenario checks the values
    if (
        not isinstance(seeds, list)
        or not seeds
        or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in seeds)
    ):
        raise InvalidInputError(f"{where}.seeds", seeds, "must be a non-empty list of integers >= 0")
    base = Scenario(**{**kwargs, "path": "random:0"})  # type: ignore[arg-type]  # keys checked above; Scenario checks the values
    return [replace(base, name=f"{base.name}-s{int(s)}", path=f"random:{int(s)}") for s in seeds]


def suite_from_mapping(data: dict[str, object], source: str = "mapping") -> Suite:
    """Build a :class:`Suite` from parsed TOML/JSON (see the module docstring for the format)."""
    valid = ("name", "description", "dt", "kind", "defaults", "scenario", "certified_copies")
    unknown = sorted(set(data) - set(valid))
    if unknown:
        raise InvalidInputError("suite", unknown, f"unknown top-level keys; valid: {', '.join(valid)}")
    raw_defaults = data.get("defaults", {})
    if not isinstance(raw_defaults, dict):
        raise InvalidInputError("suite.defaults", raw_defaults, "must be a table")
    defaults = dict(raw_defaults)
    entries = data.get("scenario", [])
    if not isinstance(entries, list) or not entries:
        raise InvalidInputError("suite.scenario", entries, "need a non-empty list of [[scenario]] tables")
    scenarios: list[Scenario] = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise InvalidInputError(f"scenario[{i}]", entry, "must be a table")
        scenarios += _scenario_from_mapping(entry, defaults, f"scenario[{i}]")
    copies = data.get("certified_copies", False)
    if not isinstance(copies, bool):
        raise InvalidInputError("suite.certified_copies", copies, "must be true or false")
    if copies:  # every scenario again in the default scheme, as `<name>-cert` (certified_copy)
        scenarios += [certified_copy(sc) for sc in scenarios]
    dt = data.get("dt", 1e-3)
    if isinstance(dt, bool) or not isinstance(dt, (int, float)):
        raise InvalidInputError("suite.dt", dt, "must be a number [s]")
    return Suite(
        name=str(data.get("name", Path(source).stem)),
        scenarios=tuple(scenarios),
        description=str(data.get("description", "")),
        dt=float(dt),
        source=source,
        kind=str(data.get("kind", "bench")),
    )


def load_suite(spec: str) -> Suite:
    """``default``, ``quick`` or the path of a ``.toml`` / ``.json`` suite file."""
    builtins = builtin_suites()
    if spec in builtins:
        return builtins[spec]
    path = Path(spec)
    if not path.is_file():
        raise InvalidInputError("suite", spec, f"not a built-in suite ({', '.join(builtins)}) nor a file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError("suite", spec, f"unreadable: {exc}") from exc
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InvalidInputError("suite", spec, f"could not be parsed: {exc}") from exc
    return suite_from_mapping(data, source=str(path))


# ----------------------------------------------------------------------------- building the objects
def _erd_root() -> Path | None:
    """The ``robots`` folder of an installed example-robot-data; None when it is not installed.

    Release 6 ships only data (no Python module), found through the distribution's files; older releases ship
    ``example_robot_data.getModelPath``.
    """
    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        return None
    for rel in ("cmeel.prefix/share/example-robot-data/robots", "share/example-robot-data/robots"):
        root = Path(str(dist.locate_file(rel)))
        if root.is_dir():
            return root
    try:  # older releases ship a Python module that knows its model folder
        import example_robot_data

        probe = "ur_description/urdf/ur5_robot.urdf"
        root = Path(example_robot_data.getModelPath(probe))  # the folder that contains ``probe``
        return root if (root / probe).is_file() else None
    except Exception:  # any failure means "not available"
        return None


def missing_requirement(scenario: Scenario, erd_root: Path | None | Literal["detect"] = "detect") -> str:
    """Empty when the scenario can run here; otherwise a one-line reason (a missing extra).

    ``erd_root`` is the ``robots`` folder of example-robot-data that ``erd:`` robots are looked up in (None: not
    installed); ``"detect"`` finds the installed one.
    """
    if scenario.robot.startswith("erd:"):
        name = scenario.robot[4:]
        if name not in ERD_ROBOTS:
            return f"unknown example-robot-data robot {name!r} (valid: {', '.join(ERD_ROBOTS)})"
        root = _erd_root() if isinstance(erd_root, str) else erd_root
        if root is None:
            return "example-robot-data is not installed (pip install 'cvxtopp[robots]')"
        if not (root / ERD_ROBOTS[name][0]).is_file():
            return f"example-robot-data has no {ERD_ROBOTS[name][0]}"
    return ""


def _erd_robot(name: str) -> Robot:
    import pinocchio as pin

    root = _erd_root()
    if name not in ERD_ROBOTS or root is None:
        raise InvalidInputError("robot", f"erd:{name}", missing_requirement(Scenario("x", f"erd:{name}", "circle")))
    rel, locked = ERD_ROBOTS[name]
    model = pin.buildModelFromUrdf(str(root / rel))
    if locked:
        ids = [model.getJointId(j) for j in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return Robot.create(
        model,
        np.asarray(model.effortLimit, dtype=float),
        velocity_limits=np.asarray(model.velocityLimit, dtype=float),
        name=name,
    )


def build_robot(scenario: Scenario) -> Robot:
    """The Robot of ``scenario`` with its limits and friction applied."""
    spec = scenario.robot
    if spec == "two-link":
        robot = Robot.two_link()
    elif spec == "arm6":
        robot = Robot.arm6()
    elif spec.startswith("urdf:"):
        robot = Robot.from_urdf(spec[5:])
    elif spec.startswith("erd:"):
        robot = _erd_robot(spec[4:])
    else:
        raise InvalidInputError("robot", spec, f"valid: two-link, arm6, urdf:PATH, erd:{'|'.join(ERD_ROBOTS)}")
    n = robot.dof
    changes: dict[str, object] = {
        "coulomb": np.asarray(scenario.coulomb) if scenario.coulomb else np.zeros(n),
        "viscous": np.asarray(scenario.viscous) if scenario.viscous else np.zeros(n),
    }
    if scenario.velocity_limits == "none":
        changes["velocity_limits"] = np.inf
    elif not isinstance(scenario.velocity_limits, str):
        changes["velocity_limits"] = np.asarray(scenario.velocity_limits)
    if scenario.acceleration_limits:
        changes["acceleration_limits"] = np.asarray(scenario.acceleration_limits)
    if scenario.torque_scale != 1.0:
        changes["torque_limits"] = np.stack(
            [robot.torque_lower * scenario.torque_scale, robot.torque_upper * scenario.torque_scale], axis=1
        )
    return robot.with_limits(**changes)


def build_path(scenario: Scenario, robot: Robot) -> JointPath:
    """The JointPath of ``scenario`` for ``robot``.

    ``random:SEED`` draws 6 waypoints uniformly in q_mid ± min(1 rad, 0.4·range) per joint, where q_mid and
    range come from the model's position limits (±1 rad when the limits are infinite), so the path stays inside
    the joint range.
    """
    spec = scenario.path
    lower = upper = None
    if spec.startswith("random:") and scenario.robot not in ("arm6", "two-link"):
        # arm6 / two-link keep ±1 rad: the same path as `cvxtopp solve --path random:SEED`
        lo = np.asarray(robot.model.lowerPositionLimit, dtype=float)
        hi = np.asarray(robot.model.upperPositionLimit, dtype=float)
        finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo) & (hi - lo < 1e6)  # ±inf: a continuous joint
        lo, hi = np.where(finite, lo, 0.0), np.where(finite, hi, 0.0)
        mid = np.where(finite, 0.5 * (lo + hi), 0.0)
        half = np.where(finite, np.minimum(1.0, 0.4 * (hi - lo)), 1.0)
        lower, upper = mid - half, mid + half
    return JointPath.from_spec(spec, robot.dof, lower, upper)
