"""Objectives of socp and smooth-socp (issue 15): parsing, values, the time–energy trade-off, user objectives,
certification, the refusal by time-only methods, and an independent CVXPY model of thermal energy and torque
variation."""

from __future__ import annotations

import json

import cvxpy as cp
import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp.cli import main
from cvxtopp.feasibility import dense_check
from cvxtopp.objectives import (
    Linear,
    Objective,
    ThermalEnergy,
    Time,
    TorqueVariation,
    UserObjective,
    as_objective,
    evaluate_objective,
    interval_torques,
    parse_objective,
    thermal_energy,
    torque_variation,
)

from . import tolerances as tol


@pytest.fixture(scope="module")
def small(two_link, circle) -> ct.Problem:
    return ct.Problem(two_link, circle, 40)


# ------------------------------------------------------------------ parsing and composition
@pytest.mark.parametrize(
    ("text", "label"),
    [("time", "time"), ("time+0.1*thermal", "time+0.1*thermal"), ("time + 0.5*tv", "time+0.5*tv"),
     ("2*time+1e-3*thermal+tv", "2*time+0.001*thermal+tv"), ("THERMAL", "thermal")],
)  # fmt: skip
def test_parse_objective_labels(text: str, label: str) -> None:
    assert parse_objective(text).label == label
    assert parse_objective(parse_objective(text).label).label == label  # the label reads back


@pytest.mark.parametrize(
    ("text", "reason"),
    [("", "expected terms"), ("time+heat", "unknown term 'heat'"), ("time+linear", "cvxtopp.objectives.Linear"),
     ("-1*time", "cannot read"), ("time+0*thermal+0*time", "names a term twice"), ("0*time", "weight > 0"),
     ("time+", "cannot read")],
)  # fmt: skip
def test_parse_objective_refuses(text: str, reason: str) -> None:
    with pytest.raises(ct.InvalidInputError, match="objective") as info:
        parse_objective(text)
    assert info.value.field == "objective" and reason in info.value.reason


def test_terms_compose_with_operators() -> None:
    objective = Time() + 0.1 * ThermalEnergy() + TorqueVariation() * 0.5
    assert isinstance(objective, Objective) and objective.label == "time+0.1*thermal+0.5*tv"
    assert as_objective(ThermalEnergy()).label == "thermal" and not as_objective("thermal").time_only
    assert as_objective("2*time").time_only and as_objective("time+0*thermal").time_only
    assert sum([Time(), 0.2 * ThermalEnergy()]).label == "time+0.2*thermal"
    with pytest.raises(ct.InvalidInputError, match="thermal.weights"):
        ThermalEnergy((1.0, -1.0))
    with pytest.raises(ct.InvalidInputError, match="objective"):
        as_objective(3.0)


# ------------------------------------------------------------------ values
def test_value_functions_by_hand(small: ct.Problem) -> None:
    """The numpy values against loops over the definitions (docs/objectives.md)."""
    result = ct.solve(small, "socp", certify=False)
    profile, nodes = result.profile, small.nodes
    w = np.array([0.3, 2.0])
    energy, variation, previous = 0.0, 0.0, None
    for k in range(small.N):
        a, b = profile.a[k], profile.b[k]
        tau = nodes.m[k] * a + nodes.c[k] * b + nodes.g[k]
        t_k = 2.0 * (small.s[k + 1] - small.s[k]) / (np.sqrt(profile.b[k]) + np.sqrt(profile.b[k + 1]))
        energy += t_k * float(w @ tau**2)
        if previous is not None:
            variation += float(w @ np.abs(tau - previous))
        previous = tau
    assert thermal_energy(small, profile, w) == pytest.approx(energy, rel=1e-12)
    assert torque_variation(small, profile, w) == pytest.approx(variation, rel=1e-12)
    assert interval_torques(small, profile).shape == (small.N, 2)
    value = evaluate_objective(Time() + 0.5 * ThermalEnergy(tuple(w)), small, profile)
    assert value.value == pytest.approx(result.duration + 0.5 * energy, rel=1e-12)
    assert value.term("thermal") == pytest.approx(energy, rel=1e-12) and np.isnan(value.term("tv"))


def _independent_model(problem: ct.Problem, weights: np.ndarray, kind: str, lam: float) -> float:
    """min T + λ·term over the interpolation rows, written with other atoms: a and b both variables,
    e ≤ sqrt(b), interval times inv_pos(e_k + e_{k+1}), thermal quad_over_lin per interval, tv norm1. e is fixed
    at the ends (ṡ = 0 there): b_0 = 0 met only to the solver's tolerance ε would otherwise let e_0 ≈ √ε buy
    a start speed the profile does not have."""
    N = problem.N
    rows, nodes, delta = problem.rows, problem.nodes, problem.delta
    b, a, e = cp.Variable(N + 1), cp.Variable(N), cp.Variable(N + 1)
    cons = [b[1:] == b[:-1] + 2 * cp.multiply(delta, a), b[0] == 0, b[N] == 0, e <= cp.sqrt(b), e[0] == 0, e[N] == 0]
    cons += [b <= problem.b_upper] if np.isfinite(problem.b_upper).all() else []
    for k in range(N):
        linear = rows.F[k] * a[k] + rows.G[k] * b[k]  # interpolation: b̂ = b_k; E is folded into F
        cons += [linear <= rows.hi[k], linear >= rows.lo[k]]
    taus = [nodes.m[k] * a[k] + nodes.c[k] * b[k] + nodes.g[k] for k in range(N)]
    time = sum(2 * delta[k] * cp.inv_pos(e[k] + e[k + 1]) for k in range(N))
    if kind == "thermal":
        term = sum(
            2 * delta[k] * cp.quad_over_lin(cp.multiply(np.sqrt(weights), taus[k]), e[k] + e[k + 1]) for k in range(N)
        )
    else:
        term = sum(cp.norm1(cp.multiply(weights, taus[k + 1] - taus[k])) for k in range(N - 1))
    problem_cvx = cp.Problem(cp.Minimize(time + lam * term), cons)
    problem_cvx.solve(solver="CLARABEL")
    assert problem_cvx.status == "optimal"
    return float(problem_cvx.value)


@pytest.mark.parametrize(("kind", "lam"), [("thermal", 0.05), ("tv", 0.02)])
def test_optimum_matches_an_independent_cvxpy_model(two_link, circle, kind: str, lam: float) -> None:
    problem = ct.Problem(two_link, circle, 24)
    w = np.array([1.5, 0.5])
    term = ThermalEnergy(tuple(w)) if kind == "thermal" else TorqueVariation(tuple(w))
    result = ct.solve(problem, "socp", objective=Time() + lam * term, certify=False)
    assert result.status == "optimal" and result.objective.label == f"time+{lam:g}*{kind}"
    reference = _independent_model(problem, w, kind, lam)
    assert result.objective.value == pytest.approx(reference, rel=tol.OBJECTIVE_ORACLE_REL)


# ------------------------------------------------------------------ the time–energy trade-off
def test_time_energy_trade_off_is_monotone(small: ct.Problem) -> None:
    fastest = ct.solve(small, "socp", certify=False)
    weights = (1e-9, 1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)
    runs = [ct.solve(small, "socp", objective=f"time+{lam:g}*thermal", certify=False) for lam in weights]
    T = np.array([r.duration for r in runs])
    E = np.array([r.objective.term("thermal") for r in runs])
    assert all(r.status == "optimal" for r in runs)
    assert np.all(np.diff(T) >= -tol.PARETO_MONOTONE_REL * T[:-1])  # T rises with λ
    assert np.all(np.diff(E) <= tol.PARETO_MONOTONE_REL * E[:-1])  # E falls with λ
    assert T[-1] > 1.2 * T[0] and E[-1] < 0.8 * E[0]  # and not trivially: both move
    assert T[0] == pytest.approx(fastest.duration, rel=tol.PARETO_TIME_LIMIT_REL)  # the λ → 0 end


# ------------------------------------------------------------------ certification
def test_thermal_weighted_solve_on_arm6_is_certified(arm6, random6) -> None:
    problem = ct.Problem(arm6, random6, 60)
    result = ct.solve(problem, "socp", objective="time+0.001*thermal")
    assert result.feasibility == "certified" and result.status == "optimal"
    check = dense_check(result.problem, result.profile)  # again, from the profile alone
    assert check.worst <= tol.CONTINUOUS_LIMIT
    assert result.exchange_rounds >= 1  # the exchange rounds re-solved the thermal-weighted program
    again = evaluate_objective(parse_objective("time+0.001*thermal"), result.problem, result.profile)
    assert result.objective.value == pytest.approx(again.value, rel=1e-12)  # evaluated on the final problem
    fastest = ct.solve(problem, "socp")
    assert result.objective.term("thermal") < thermal_energy(fastest.problem, fastest.profile)


def test_smooth_socp_minimises_an_objective(small: ct.Problem) -> None:
    from cvxtopp.metrics import torque_jump

    plain = ct.solve(small, "smooth-socp", max_jump=0.3, certify=False)
    energetic = ct.solve(small, "smooth-socp", max_jump=0.3, objective="time+0.1*thermal", certify=False)
    assert torque_jump(small, energetic.profile) <= 0.3 * (1 + 1e-6)
    assert energetic.objective.term("thermal") < thermal_energy(small, plain.profile)
    assert energetic.settings["objective"] == "time+0.1*thermal"


def test_viscous_friction_iterates_on_the_objective(two_link, circle) -> None:
    robot = two_link.with_limits(coulomb=(1.0, 0.5), viscous=(2.0, 1.0))
    problem = ct.Problem(robot, circle, 40)
    result = ct.solve(problem, "socp", objective="time+0.05*thermal", certify=False)
    assert result.status == "optimal" and result.friction_iterations >= 2
    history = np.array(result.history)  # the objective's values: they never rise beyond the solver's accuracy
    best = np.minimum.accumulate(history)
    assert result.objective.value == pytest.approx(best[-1], rel=1e-9)
    assert result.friction_stop in ("converged", "rose")


# ------------------------------------------------------------------ linear and user objectives
def test_linear_objective_needs_its_grid(small: ct.Problem) -> None:
    on_b, on_a = np.linspace(-0.1, 0.1, small.N + 1), np.linspace(0.0, 0.05, small.N)
    term = Linear(on_b, on_a)
    result = ct.solve(small, "socp", objective=Time() + term, refine=False)
    assert result.feasibility == "certified"
    assert result.objective.term("linear") == pytest.approx(on_b @ result.profile.b + on_a @ result.profile.a)
    with pytest.raises(ct.InvalidInputError, match="refine") as info:
        ct.solve(small, "socp", objective=Time() + term)
    assert info.value.field == "refine"
    with pytest.raises(ct.InvalidInputError, match="objective"):
        ct.solve(ct.Problem(small.robot, small.path, 20), "socp", objective=Time() + term, certify=False)
    with pytest.raises(ct.InvalidInputError, match="linear.on_a"):
        Linear(on_b, on_a[:-1])


def test_user_objective_receives_the_variables(small: ct.Problem) -> None:
    def effort(v) -> cp.Expression:
        assert v.b.shape == (small.N + 1,) and v.a.shape == (small.N,) and v.tau.shape == (small.N, 2)
        return v.duration + 1e-3 * cp.sum_squares(v.a)

    result = ct.solve(small, "socp", objective=UserObjective(effort, name="effort"), certify=False)
    expected = result.duration + 1e-3 * float(np.sum(result.profile.a**2))
    assert result.objective.label == "effort" and result.objective.value == pytest.approx(expected, rel=1e-9)
    just_time = ct.solve(small, "socp", objective=UserObjective(lambda v: v.duration), certify=False)
    fastest = ct.solve(small, "socp", certify=False)
    assert just_time.duration == pytest.approx(fastest.duration, rel=tol.PARETO_TIME_LIMIT_REL)
    # the torque expression is the path-projected torque of the profile
    probe = UserObjective(lambda v: v.duration + 1e-6 * cp.sum(cp.abs(v.tau)), name="probe")
    probed = ct.solve(small, "socp", objective=probe, certify=False)
    tau = interval_torques(small, probed.profile)
    assert probed.objective.value == pytest.approx(probed.duration + 1e-6 * np.abs(tau).sum(), rel=1e-9)


@pytest.mark.parametrize(
    ("function", "reason"),
    [(lambda v: v.b[1] * v.b[2], "not DCP"), (lambda v: cp.sqrt(v.b[3]), "must be convex"),
     (lambda v: v.a, "must be a scalar"), (lambda v: 3.0, "must return a CVXPY expression"),
     (lambda v: v.nothing, "raised AttributeError")],
)  # fmt: skip
def test_user_objective_refused(small: ct.Problem, function, reason: str) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(small, "socp", objective=UserObjective(function), certify=False)
    assert info.value.field == "objective" and reason in info.value.reason


# ------------------------------------------------------------------ methods, options, CLI, bench
def test_time_only_methods_refuse_other_objectives(small: ct.Problem) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(small, "toppra-lp", objective="time+0.1*thermal")
    assert info.value.field == "objective" and "toppra-lp minimises time only" in info.value.reason
    assert "socp" in info.value.reason
    result = ct.solve(small, "toppra-lp", objective="time", certify=False)
    assert result.objective.label == "time" and result.objective.value == pytest.approx(result.duration, rel=1e-15)
    from cvxtopp.formulations import methods

    caps = {name: spec.capabilities.objectives for name, spec in methods().items()}
    assert caps["toppra-lp"] == ("time",) and {"thermal", "tv", "user"} <= set(caps["socp"])
    assert caps["smooth-socp"] == caps["socp"]


def test_socp_options_hold_an_objective() -> None:
    from cvxtopp.formulations import SocpOptions

    options = SocpOptions(objective="time+0.5*tv")
    assert isinstance(options.objective, Objective) and options.goal.label == "time+0.5*tv"
    with pytest.raises(ct.InvalidInputError, match="objective"):
        SocpOptions(objective="speed")


def test_cli_objective(capsys) -> None:
    code = main(["solve", "--grid", "60", "--objective", "time+0.1*thermal", "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0 and payload["objective"] == "time+0.1*thermal"
    terms = payload["objective_terms"]
    assert payload["objective_value"] == pytest.approx(terms["time"] + 0.1 * terms["thermal"], rel=1e-12)
    assert terms["time"] == pytest.approx(payload["duration"], rel=1e-15)
    code = main(["solve", "--grid", "60", "--objective", "time+0.1*heat"])
    err = capsys.readouterr().err
    assert code != 0 and "--objective='time+0.1*heat': unknown term 'heat'" in err
    code = main(["solve", "--grid", "60", "--method", "toppra-lp", "--objective", "time+tv"])
    assert code != 0 and "--objective='time+tv': toppra-lp minimises time only" in capsys.readouterr().err


def test_bench_rows_record_the_objective() -> None:
    from cvxtopp.bench.plan import capabilities, plan_unit
    from cvxtopp.bench.scenario import Scenario
    from cvxtopp.bench.unit import run_unit

    scenario = Scenario(
        "circle-energy", "two-link", "circle", grids=(24,), objective=["time+0.1*thermal", "time"],
        methods=("socp", "toppra-lp"), smoothers=("none",), solvers=("CLARABEL",), peers=False,
        exact_stage_solver=False,
    )  # fmt: skip
    assert scenario.objective == ("time+0.1*thermal",)
    caps = capabilities(peers=False)
    assert [t.key for t in plan_unit(scenario, 24, caps)][-1] == "socp|none|CLARABEL|time+0.1*thermal"
    rows = {(r["method"], r["objective"]): r for r in run_unit(scenario, 24, caps)}
    energetic, fastest = rows[("socp", "time+0.1*thermal")], rows[("socp", "time")]
    assert energetic["status"] == "optimal" and energetic["gap"] > 0  # against the time-optimal socp row
    assert energetic["thermal_energy"] < fastest["thermal_energy"]
    assert fastest["objective_value"] == pytest.approx(fastest["duration"], rel=1e-15)
    assert np.isfinite(rows[("toppra-lp", "time")]["thermal_energy"])
    with pytest.raises(ct.InvalidInputError, match="scenario.objective"):
        Scenario("bad", "two-link", "circle", objective="time+heat")


def test_readme_objective_examples_run_verbatim(capsys) -> None:
    import re
    import shlex
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "objective=" in b)
    exec(compile(block, "README.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["time", "thermal", "tv", "user"]
    assert all(line.endswith("optimal certified") for line in lines)
    durations = [float(line.split("T = ")[1].split()[0]) for line in lines]
    assert min(durations[1:]) >= durations[0]  # the other objectives cost time
    command = next(b for b in re.findall(r"```bash\n(.*?)```", text, flags=re.S) if "--objective" in b).strip()
    assert main(shlex.split(command)[1:]) == 0
    assert "objective           time+0.1*thermal = " in capsys.readouterr().out


def test_bench_report_compares_the_objectives(tmp_path, monkeypatch) -> None:
    from cvxtopp.bench import runner

    suite = tmp_path / "energy.toml"
    suite.write_text(
        'name = "energy"\n[[scenario]]\nname = "circle-energy"\nrobot = "two-link"\npath = "circle"\ngrids = [24]\n'
        'methods = ["socp", "toppra-lp"]\nsmoothers = ["none"]\nsolvers = ["CLARABEL"]\nexact_stage_solver = false\n'
        'objective = ["time+0.1*thermal", "time+0.05*tv"]\n'
    )
    monkeypatch.setattr(runner, "warm_up", lambda caps: 0.0)  # only the runtimes need it
    assert main(["bench", "--suite", str(suite), "--out", str(tmp_path / "out"), "--no-peers"]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    section = text.split("## Objectives", 1)[1].split("\n## ", 1)[0]
    runs = [line.split("|")[3].strip() for line in section.splitlines() if line.startswith("| circle-energy")]
    assert runs == ["socp", "toppra-lp", "socp {time+0.1*thermal}", "socp {time+0.05*tv}"]
    from cvxtopp.bench.results import load_rows

    rows = load_rows(tmp_path / "out" / "results.csv")
    assert set(rows["objective"]) == {"time", "time+0.1*thermal", "time+0.05*tv"}
    assert rows["thermal_energy"].notna().all() and rows["objective_value"].notna().all()


@pytest.mark.parametrize("terms", [((None, "time"),), ((1.0, "time"),), "time", ((True, None),)])
def test_objective_constructor_refuses_what_is_not_weighted_terms(terms) -> None:
    from cvxtopp.objectives import Objective

    with pytest.raises(ct.InvalidInputError, match="objective"):
        Objective(terms)
