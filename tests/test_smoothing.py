"""Smoothing (issue 3): the Bezier curve itself, switch detection, the smoothers' safety and the seed scenario,
random paths, smooth-socp against the smoothers, the CLI and the figures.

References are independent of the code under test: closed forms (the explicit Bernstein form, the rational
quarter circle of a conic), central finite differences, the SOCP's own optimality (a smoothed profile is a
feasible point of smooth-socp at δ = its jump), and the problem's limit rows re-evaluated on the output.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp import cli, metrics
from cvxtopp.smoothing import (
    RationalQuadraticBezier,
    SwitchRule,
    available_smoothers,
    detect_switches,
    p1_weight,
    slope_weight,
    smooth,
)

from . import tolerances as tol
from .models import line, unit_mass

# ----------------------------------------------------------------------------- the curve

P0, P1, P2 = (0.2, 1.0), (0.9, 2.5), (1.7, 0.4)


@pytest.mark.parametrize("w", [0.6, 1.0, 1.4])
def test_curve_endpoints_and_end_tangents(w: float) -> None:
    c = RationalQuadraticBezier(P0, P1, P2, w)
    assert np.allclose(c.point(0.0), P0, atol=tol.CURVE_IDENTITY)
    assert np.allclose(c.point(1.0), P2, atol=tol.CURVE_IDENTITY)
    d0, d1 = c.derivative(0.0), c.derivative(1.0)
    # B'(0) = 2w(p1 - p0), B'(1) = 2w(p2 - p1) (Farin, rational quadratic conics)
    assert np.allclose(d0, 2 * w * (np.subtract(P1, P0)), atol=1e-12)
    assert np.allclose(d1, 2 * w * (np.subtract(P2, P1)), atol=1e-12)
    # directions: parallel to the control polygon's legs
    for d, leg in ((d0, np.subtract(P1, P0)), (d1, np.subtract(P2, P1))):
        assert abs(d[0] * leg[1] - d[1] * leg[0]) <= 1e-12 * np.linalg.norm(d) * np.linalg.norm(leg)
        assert float(d @ leg) > 0


def test_weight_one_is_the_plain_bezier() -> None:
    t = np.linspace(0.0, 1.0, 101)
    explicit = (
        ((1 - t) ** 2)[:, None] * np.array(P0)
        + (2 * t * (1 - t))[:, None] * np.array(P1)
        + (t**2)[:, None] * np.array(P2)
    )
    assert np.allclose(RationalQuadraticBezier(P0, P1, P2, 1.0).point(t), explicit, atol=tol.CURVE_IDENTITY)


def test_rational_weight_gives_the_conic() -> None:
    # p0 = (1, 0), p1 = (1, 1), p2 = (0, 1) with w = cos(45°) = 1/√2 is the exact unit quarter circle; this is
    # also the seed's K for slopes of equal magnitude, K(k, -k) = 1/√2.
    c = RationalQuadraticBezier((1.0, 0.0), (1.0, 1.0), (0.0, 1.0), 1.0 / math.sqrt(2.0))
    radius = np.linalg.norm(c.point(np.linspace(0, 1, 201)), axis=1)
    assert np.allclose(radius, 1.0, atol=tol.CURVE_IDENTITY)
    assert slope_weight(3.0, -3.0) == pytest.approx(1.0 / math.sqrt(2.0), abs=1e-15)


@pytest.mark.parametrize(
    ("k1", "k2", "expected"),
    [(1.0, 1.0, 1 / math.sqrt(2)), (3.0, -4.0, 0.8), (-4.0, 3.0, 0.8), (2.0, 0.0, 1.0), (0.0, 0.0, 1.0)],
)
def test_slope_weight_at_known_slopes(k1: float, k2: float, expected: float) -> None:
    assert slope_weight(k1, k2) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("w", [0.7, 1.0, 1.3])
def test_curve_derivative_against_finite_differences(w: float) -> None:
    c = RationalQuadraticBezier(P0, P1, P2, w)
    t = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    fd = (c.point(t + h) - c.point(t - h)) / (2 * h)
    assert np.allclose(c.derivative(t), fd, atol=tol.FINITE_DIFFERENCE)


def test_parameter_at_inverts_x_and_weight_orders_the_curves() -> None:
    p0, p1, p2 = (0.0, 1.0), (0.45, 2.0), (1.0, 0.8)  # p1 above the chord
    x = np.linspace(0.0, 1.0, 57)
    for w in (0.72, 1.0):
        c = RationalQuadraticBezier(p0, p1, p2, w)
        t = c.parameter_at(x)
        assert np.all(np.diff(t) > 0)
        assert np.allclose(c.point(t)[:, 0], x, atol=1e-12)
    # with p1 above the chord, a weight < 1 pulls the curve towards the chord (lower at every x), a weight > 1
    # towards p1 (higher at every x)
    low, plain, high = (RationalQuadraticBezier(p0, p1, p2, w).y_at(x[1:-1]) for w in (0.72, 1.0, 1.39))
    assert np.all(low < plain) and np.all(plain < high)


# ----------------------------------------------------------------------------- switch detection


def _profile_from_a(s: np.ndarray, a: np.ndarray, b0: float = 1.0) -> ct.Profile:
    b = b0 + np.concatenate([[0.0], np.cumsum(2.0 * a * np.diff(s))])
    return ct.Profile(s=s, b=b, a=a)


def test_bang_bang_switch_found_at_its_node() -> None:
    s = np.linspace(0.0, 1.0, 401)
    a = np.where(s[:-1] < 0.6, 3.0, -4.0)
    sw = detect_switches(_profile_from_a(s, a, b0=0.5))
    assert len(sw) == 1
    k = int(np.flatnonzero(s[:-1] >= 0.6)[0])
    assert (sw[0].first, sw[0].last, sw[0].kind) == (k, k, "max-to-min")
    assert sw[0].relative == pytest.approx(1.0)


@pytest.mark.parametrize("N", [200, 1000])
def test_grid_noise_and_kinks_are_not_switches(N: int) -> None:
    s = np.linspace(0.0, 1.0, N + 1)
    mid = 0.5 * (s[:-1] + s[1:])
    smooth_a = 5.0 * np.sin(2 * np.pi * mid)
    kink = np.where(mid < 0.4, 0.0, -80.0 * (mid - 0.4))  # continuous, slope jumps
    chatter = 0.02 * np.ptp(smooth_a) * (-1.0) ** np.arange(N)  # ±2 % of the range, every node
    for a in (smooth_a, smooth_a + kink, smooth_a + chatter):
        assert detect_switches(_profile_from_a(s, a, b0=4.0)) == ()
    assert detect_switches(_profile_from_a(s, np.full(N, 1.5))) == ()


def test_switches_of_the_seed_optimum_do_not_depend_on_N(two_link, circle) -> None:
    # the big max-to-min switches Sp1 and Sp3 are found at the same s for any N, and the kink at s≈0.088 (the
    # binding joint changes, s̈ continuous) never; the SOCP's small chatter at the zero-inertia point near
    # s≈1.14 (3–6 % of the s̈ range) may or may not count, depending on how the grid falls
    found = []
    for N in (200, 400, 800):
        res = ct.solve(ct.Problem(two_link, circle, N, scheme="collocation"), "socp")
        switches = detect_switches(res.profile)
        assert not any(sw.s < 0.3 for sw in switches)
        found.append([sw.s for sw in switches if sw.relative > 0.1])
    assert all(len(f) == 2 for f in found)
    assert np.allclose(found[0], found[2], atol=2 * np.pi / 200)
    assert np.allclose(found[1], found[2], atol=2 * np.pi / 400)


def test_switch_rule_validates() -> None:
    with pytest.raises(ct.InvalidInputError, match="threshold"):
        SwitchRule(threshold=0.0)


# ----------------------------------------------------------------------------- the seed scenario

SEED = {"original": 1.4788, "bezier": 1.5048, "improved-bezier": 1.4975}


@pytest.fixture(scope="module")
def seed_problem(two_link, circle) -> ct.Problem:
    return ct.Problem(two_link, circle, 1000, scheme="collocation")


@pytest.fixture(scope="module")
def seed_results(seed_problem) -> dict[str, ct.Result]:
    base = ct.solve(seed_problem, "toppra-lp", reachable=False)
    return {"original": base, **{m: smooth(base, m) for m in ("bezier", "improved-bezier")}}


def test_seed_smoothers_safe_short_and_continuous(seed_problem, seed_results) -> None:
    base = seed_results["original"]
    assert metrics.torque_jump(seed_problem, base.profile) > 1.5  # a bang–bang switch scores ≈ 2
    for name in ("bezier", "improved-bezier"):
        res = seed_results[name]
        assert res.smoother == name and res.method == "toppra-lp"
        assert res.problem is seed_problem
        assert res.duration > base.duration
        assert res.duration / base.duration - 1 <= tol.SMOOTH_PENALTY_MAX
        assert metrics.grid_violation(seed_problem, res.profile) <= tol.GRID_VIOLATION
        # the whole profile, the kink at s≈0.088 included (step 6 re-solves it), not only the switches
        assert metrics.torque_jump(seed_problem, res.profile) <= tol.SMOOTH_JUMP_MAX
        assert res.timings.solve_s == base.timings.solve_s and res.timings.smoothing_s > 0
        assert res.switches >= 1 and res.switches_curved + res.switches_resolved >= 1
        assert res.jumps_resolved >= 1  # step 6 re-solved what was left, the kink of s̈ near s≈0.088


def test_seed_duration_order(seed_results) -> None:
    # the seed's order: original < improved-bezier < bezier (1.4788 < 1.4975 < 1.5048 s)
    t = {k: r.duration for k, r in seed_results.items()}
    assert t["original"] < t["improved-bezier"] < t["bezier"]


def test_improved_window_lies_above_the_plain_one(seed_problem, seed_results) -> None:
    # on the window both smoothers keep as a curve (the peak at s≈2.35) the default weight 1/K ≥ 1 puts the
    # improved curve between the plain curve and the profile, as the seed's Fig. 5 and Fig. 9 show
    s = seed_problem.s
    k = int(np.argmin(np.abs(s - 2.35)))
    sd = {n: np.sqrt(r.profile.b) for n, r in seed_results.items()}
    lo, hi = k - 20, k + 20
    assert np.all(sd["bezier"][lo:hi] <= sd["improved-bezier"][lo:hi] + 1e-12)
    assert np.all(sd["improved-bezier"][lo:hi] <= sd["original"][lo:hi] + 1e-12)
    assert np.any(sd["bezier"][lo:hi] < sd["improved-bezier"][lo:hi] - 1e-4)


def test_weight_rule_literal_k_reverses_the_order(seed_problem, seed_results) -> None:
    base = seed_results["original"]
    literal = smooth(base, "improved-bezier", weight_rule="K")
    assert literal.settings["smoothing"]["weight_rule"] == "K"
    assert literal.duration > seed_results["improved-bezier"].duration
    # the literal weight K ≤ 1 lies under the plain curve: the seed's order of the two smoothers reverses
    assert literal.duration > seed_results["bezier"].duration
    assert metrics.grid_violation(seed_problem, literal.profile) <= tol.GRID_VIOLATION
    with pytest.raises(ct.InvalidInputError, match="weight_rule"):
        smooth(base, "improved-bezier", weight_rule="2K")


def test_p1_weight_rules() -> None:
    assert p1_weight(3.0, -4.0) == pytest.approx(1.25, abs=1e-15)
    assert p1_weight(3.0, -4.0, "K") == pytest.approx(0.8, abs=1e-15)
    assert p1_weight(1.0, -1.0) == pytest.approx(math.sqrt(2.0), abs=1e-15)
    assert p1_weight(2.0, 0.0) == p1_weight(2.0, 0.0, "K") == 1.0


def test_seed_kink_is_order_delta(two_link, circle) -> None:
    # the optimum's jump at the kink of s̈ near s≈0.088 (the binding joint changes; step 6 of the smoothers
    # re-solves it) falls like Δ (÷4 when N grows ×4), which a switch would not do
    jumps = []
    for N in (500, 2000):
        pb = ct.Problem(two_link, circle, N, scheme="collocation")
        prof = ct.solve(pb, "socp").profile
        k = int(np.argmin(np.abs(pb.s - 0.088)))
        gain = np.abs(pb.nodes.m[1:-1]) / pb.robot.torque_scale
        jump = (gain * np.abs(np.diff(prof.a))[:, None]).max(axis=1)
        jumps.append(float(jump[k - 3 : k + 3].max()))
    assert jumps[1] / jumps[0] == pytest.approx(0.25, abs=0.1)


def test_smoother_registry_and_none(seed_results) -> None:
    assert set(available_smoothers()) == {"none", "bezier", "improved-bezier"}
    base = seed_results["original"]
    assert smooth(base, "none") is base
    with pytest.raises(ct.InvalidInputError, match="valid: bezier, improved-bezier, none"):
        smooth(base, "spline")
    with pytest.raises(ct.InvalidInputError, match="unknown smoothing option"):
        smooth(base, "bezier", window=3)


def test_no_switch_returns_profile_unchanged(seed_problem) -> None:
    s = seed_problem.s
    prof = ct.Profile.from_b(s, 0.01 + 0.02 * s)  # constant s̈, far inside the limits
    res = ct.Result(
        problem=seed_problem, profile=prof, method="socp", solver="x", status="optimal", solver_status="x",
        timings=ct.Timings(),
    )  # fmt: skip
    out = smooth(res, "improved-bezier")
    assert out is not res and out.smoother == "improved-bezier"
    assert np.array_equal(out.profile.b, prof.b)
    assert out.switches == 0


@pytest.mark.parametrize("end", ["sd_start", "sd_end"])
def test_switch_near_a_path_end(end: str) -> None:
    # unit mass on a line, L = 2, F = 3: with b = 1.88·F·L at one end, the single switch falls 3 % of the path
    # from that end (node 6 of 200), where one side has only a few points
    force, length = 3.0, 2.0
    pb = ct.Problem(
        unit_mass(force), line(length), 200, **{end: math.sqrt(1.88 * force * length)}, scheme="collocation"
    )
    base = ct.solve(pb, "socp")
    (sw,) = detect_switches(base.profile)
    assert min(sw.first, pb.N - sw.first) == 6
    for name in ("bezier", "improved-bezier"):
        res = smooth(base, name)
        assert metrics.grid_violation(pb, res.profile) <= tol.GRID_VIOLATION
        assert metrics.torque_jump(pb, res.profile) <= tol.SMOOTH_JUMP_MAX
        assert 0 < res.duration / base.duration - 1 <= tol.SMOOTH_PENALTY_MAX
        assert res.switches == 1 and res.switches_resolved + res.jumps_resolved >= 1  # the repair is recorded
        # the curve alone (no local re-solve) on a side of 6 points: admissible, a tenth of the jump
        curve_only = smooth(base, name, local_resolve=False)
        assert metrics.grid_violation(pb, curve_only.profile) <= tol.GRID_VIOLATION
        assert metrics.torque_jump(pb, curve_only.profile) <= 0.11 * metrics.torque_jump(pb, base.profile)
        assert (curve_only.switches, curve_only.switches_curved, curve_only.jumps_resolved) == (1, 1, 0)


def test_close_switches() -> None:
    # a feasible bang–bang profile with three switches 10 nodes apart (peak, notch, peak): |τ| = |s̈| ≤ 3
    force, length, n = 3.0, 2.0, 200
    pb = ct.Problem(unit_mass(force), line(length), n, scheme="collocation")
    a = np.concatenate([np.full(90, force), np.full(10, -force), np.full(10, force), np.full(90, -force)])
    b = np.concatenate([[0.0], np.cumsum(2.0 * a * np.diff(pb.s))])
    b[-1] = 0.0  # exact zero (the sum is zero up to rounding)
    prof = ct.Profile.from_b(pb.s, b)
    res = ct.Result(
        problem=pb, profile=prof, method="socp", solver="x", status="optimal", solver_status="x", timings=ct.Timings()
    )
    kinds = [sw.kind for sw in detect_switches(prof)]
    assert kinds == ["max-to-min", "min-to-max", "max-to-min"]
    jump0 = metrics.torque_jump(pb, prof)
    for name in ("bezier", "improved-bezier"):
        out = smooth(res, name)
        assert metrics.grid_violation(pb, out.profile) <= tol.GRID_VIOLATION
        assert metrics.torque_jump(pb, out.profile) <= tol.SMOOTH_JUMP_MAX
        assert out.switches == 3
        # the curves alone: one per switch, the notch's included, admissible and 7x smoother
        curve_only = smooth(res, name, local_resolve=False)
        assert (curve_only.switches, curve_only.switches_curved) == (3, 3)
        assert metrics.grid_violation(pb, curve_only.profile) <= tol.GRID_VIOLATION
        assert metrics.torque_jump(pb, curve_only.profile) <= jump0 / 7


@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_smoothing_with_viscous_friction(method: str) -> None:
    # the seed's circle with Coulomb and viscous friction: the local re-solves linearise √b̂ from above
    # (convex–concave iterations), and the result is judged by the exact rows
    robot = ct.Robot.two_link(coulomb=(1.0, 0.5), viscous=(2.0, 1.0))
    pb = ct.Problem(robot, ct.JointPath.two_link_circle(), 300, scheme="collocation")
    assert pb.rows.has_sqrt
    base = ct.solve(pb, method)
    out = smooth(base, "improved-bezier")
    assert metrics.grid_violation(pb, out.profile) <= tol.GRID_VIOLATION
    assert metrics.torque_jump(pb, out.profile) < 0.5 * metrics.torque_jump(pb, base.profile)
    assert out.switches_resolved + out.jumps_resolved >= 1  # the local re-solves ran


@pytest.mark.slow
@pytest.mark.parametrize("method", ["socp", "toppra-lp"])
def test_smoothing_with_viscous_friction_seed_grid(method: str) -> None:
    """The same at N = 1000 (run with -m slow): the whole-profile jump reaches the seed bar."""
    robot = ct.Robot.two_link(coulomb=(1.0, 0.5), viscous=(2.0, 1.0))
    pb = ct.Problem(robot, ct.JointPath.two_link_circle(), 1000, scheme="collocation")
    base = ct.solve(pb, method)
    for name in ("bezier", "improved-bezier"):
        out = smooth(base, name)
        assert metrics.grid_violation(pb, out.profile) <= tol.GRID_VIOLATION
        assert metrics.torque_jump(pb, out.profile) <= tol.SMOOTH_JUMP_MAX
        assert out.duration / base.duration - 1 <= tol.SMOOTH_PENALTY_MAX


# ----------------------------------------------------------------------------- smooth-socp vs the smoothers


def test_smooth_socp_at_the_improved_jump_wins_on_duration(two_link, circle) -> None:
    pb = ct.Problem(two_link, circle, 600, scheme="collocation")
    base = ct.solve(pb, "socp")
    imp = smooth(base, "improved-bezier")
    delta = metrics.torque_jump(pb, imp.profile)
    ss = ct.solve(pb, "smooth-socp", max_jump=delta)
    assert ss.method == "smooth-socp" and ss.settings["max_jump"] == delta
    # the smoothed profile is a feasible point of smooth-socp at this δ, so the SOCP optimum cannot be longer
    assert ss.duration <= imp.duration * (1 + tol.SMOOTH_SOCP_REL)
    assert ss.duration >= base.duration * (1 - tol.SMOOTH_SOCP_REL)
    assert metrics.torque_jump(pb, ss.profile) <= delta * (1 + tol.SMOOTH_SOCP_REL) + tol.SMOOTH_SOCP_REL
    assert metrics.grid_violation(pb, ss.profile) <= tol.GRID_VIOLATION


@pytest.mark.parametrize("bad", [None, 0.0, -1.0, float("nan"), "x"])
def test_smooth_socp_needs_a_positive_max_jump(two_link, circle, bad) -> None:
    pb = ct.Problem(two_link, circle, 50, scheme="collocation")
    options = {} if bad is None else {"max_jump": bad}
    with pytest.raises(ct.InvalidInputError, match="max_jump"):
        ct.solve(pb, "smooth-socp", **options)


# ----------------------------------------------------------------------------- random paths


def _check_random(robot: ct.Robot, seed: int, method: str, N: int) -> tuple[float, float]:
    path = ct.JointPath.random_waypoints(robot.dof, n_waypoints=6, seed=seed)
    pb = ct.Problem(robot, path, N, scheme="collocation")
    options = {"reachable": False} if method == "toppra-lp" else {}
    base = ct.solve(pb, method, **options)
    jump0 = metrics.torque_jump(pb, base.profile)
    worst_pen, worst_jump = 0.0, 0.0
    for name in ("bezier", "improved-bezier"):
        res = smooth(base, name)
        assert metrics.grid_violation(pb, res.profile) <= max(
            tol.GRID_VIOLATION, metrics.grid_violation(pb, base.profile)
        )
        jump = metrics.torque_jump(pb, res.profile)
        assert jump < jump0 or not detect_switches(base.profile)
        worst_pen = max(worst_pen, res.duration / base.duration - 1)
        worst_jump = max(worst_jump, jump)
    return worst_pen, worst_jump


@pytest.mark.parametrize(
    ("robot_name", "seed", "method"),
    [("two-link", 3, "socp"), ("two-link", 4, "toppra-lp"), ("arm6", 1, "socp"), ("arm6", 2, "toppra-lp")],
)
def test_random_paths_small(two_link, arm6, robot_name: str, seed: int, method: str) -> None:
    robot = two_link if robot_name == "two-link" else arm6
    _check_random(robot, seed, method, N=300)


@pytest.mark.slow
def test_random_paths_sweep(two_link, arm6) -> None:
    """20 random paths (10 per robot: two-link and arm6), socp and toppra-lp bases, N = 500 (run with -m slow)."""
    worst_pen, worst_jump = 0.0, 0.0
    for robot in (two_link, arm6):
        for method in ("socp", "toppra-lp"):
            for seed in range(10, 20):
                pen, jump = _check_random(robot, seed, method, N=500)
                worst_pen, worst_jump = max(worst_pen, pen), max(worst_jump, jump)
    assert worst_pen <= tol.SMOOTH_PENALTY_MAX


# ----------------------------------------------------------------------------- CLI and figures


@pytest.mark.parametrize(
    "args",
    [
        ["--method", "toppra-lp", "--smooth", "improved-bezier"],
        ["--method", "socp", "--smooth", "bezier"],
        ["--method", "smooth-socp", "--max-jump", "0.05"],
    ],
)
def test_cli_smoothing_json(args: list[str], capsys) -> None:
    code = cli.main(["solve", "--grid", "300", "--json", *args])
    out = capsys.readouterr().out
    assert code == 0
    payload = json.loads(out)
    assert {"torque_rate", "smoother", "torque_jump", "grid_violation"} <= set(payload)
    if "--smooth" in args:
        assert payload["smoother"] == args[args.index("--smooth") + 1]
        assert payload["torque_jump"] < 1.0
    else:
        assert payload["smoother"] == "none" and payload["method"] == "smooth-socp"
        assert payload["torque_jump"] <= 0.05 * (1 + tol.SMOOTH_SOCP_REL) + tol.SMOOTH_SOCP_REL
    assert payload["grid_violation"] <= tol.GRID_VIOLATION


def test_figures_write_pngs(seed_results, two_link, circle, tmp_path) -> None:
    from cvxtopp.bench import figures

    rs = [seed_results[k] for k in ("original", "bezier", "improved-bezier")]
    paths = [
        figures.phase_plane_figure(rs, tmp_path / "pp.png"),
        figures.sdd_figure(rs, tmp_path / "sdd.png"),
        figures.torque_figure([rs[0], rs[2]], tmp_path / "tau.png", dt=5e-3),
    ]
    # the report's entry point, on a small problem
    pb = ct.Problem(two_link, circle, 200, scheme="collocation")
    base = ct.solve(pb, "socp")
    profiles = [base.profile, *(smooth(base, m).profile for m in ("bezier", "improved-bezier"))]
    paths += figures.smoothing_figures(pb, *profiles, tmp_path / "report")
    assert len(paths) == 6 and len({p.name for p in paths}) == 6
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
