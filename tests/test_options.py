"""Typed method options and solver settings: the registry validates them through the API and the CLI."""

from __future__ import annotations

import dataclasses

import pytest

import cvxtopp as ct
from cvxtopp.cli import main
from cvxtopp.formulations import SocpOptions, SolverSettings, ToppraOptions, get_method, methods
from cvxtopp.formulations.options import SmoothSocpOptions, parse
from cvxtopp.problem import SCHEMES

METHODS = sorted(methods())
REQUIRED: dict[str, dict[str, object]] = {"smooth-socp": {"max_jump": 0.2}, "jerk-scp": {"jerk_limits": (50.0,)}}
#: the CLI flags that give a method its required options
REQUIRED_FLAGS = {"smooth-socp": ["--max-jump", "0.2"], "jerk-scp": ["--jerk-limit", "50"]}


def _float_option(method: str) -> str:
    """A float-typed option of ``method`` (every method has one)."""
    import typing

    options = get_method(method).options
    hints = typing.get_type_hints(options)
    return next(f.name for f in dataclasses.fields(options) if hints[f.name] is float)


@pytest.fixture(scope="module")
def small() -> ct.Problem:
    return ct.Problem(ct.Robot.two_link(), ct.JointPath.two_link_circle(), 30)


@pytest.mark.parametrize("method", METHODS)
def test_an_unknown_option_names_itself_and_lists_the_valid_ones(small: ct.Problem, method: str) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(small, method, colour="red", **REQUIRED.get(method, {}))
    err = info.value
    assert err.field == "colour"
    for name in get_method(method).option_names():
        assert name in err.reason


@pytest.mark.parametrize("method", METHODS)
def test_an_option_of_the_wrong_type_is_refused(small: ct.Problem, method: str) -> None:
    name = _float_option(method)
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(small, method, **{name: "tight"}, **REQUIRED.get(method, {}))
    assert info.value.field == name and "float" in info.value.reason


@pytest.mark.parametrize("method", METHODS)
def test_the_cli_refuses_a_bad_option_with_one_line(capsys, method: str) -> None:
    extra = REQUIRED_FLAGS.get(method, [])
    code = main(["solve", "--robot", "two-link", "--path", "circle", "--grid", "30", "--method", method,
                 *extra, "--option", "colour=red"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "colour" in err and "valid:" in err


def test_options_of_another_method_are_refused(small: ct.Problem) -> None:
    """The failures the registry replaces: a TypeError after fallbacks, an AttributeError inside a solver."""
    with pytest.raises(ct.InvalidInputError, match="reachable"):
        ct.solve(small, "socp", reachable=False)
    with pytest.raises(ct.InvalidInputError, match="ccp_tol"):
        ct.solve(small, "toppra-lp", ccp_tol="1e-3")


def test_settings_are_validated_separately(small: ct.Problem) -> None:
    with pytest.raises(ct.InvalidInputError) as info:
        ct.solve(small, "socp", settings={"socp_bakend": "cvxpy"})
    assert info.value.field == "socp_bakend" and "socp_backend" in info.value.reason
    with pytest.raises(ct.InvalidInputError, match="not a Clarabel setting"):
        ct.solve(small, "socp", settings={"solver_options": {"max_iterations": 3}})
    with pytest.raises(ct.InvalidInputError, match="exact stage backend takes no solver options"):
        ct.solve(small, "toppra-lp", solver="exact", settings={"solver_options": {"max_iter": 3}})
    with pytest.raises(ct.InvalidInputError, match="'direct' or 'cvxpy'"):
        ct.solve(small, "socp", settings={"socp_backend": "fast"})
    assert ct.solve(small, "socp", settings=SolverSettings(socp_backend="cvxpy")).status == "optimal"


def test_options_accept_an_instance_a_mapping_and_keywords(small: ct.Problem) -> None:
    a = ct.solve(small, "toppra-lp", reachable=False)
    b = ct.solve(small, "toppra-lp", options=ToppraOptions(reachable=False))
    c = ct.solve(small, "toppra-lp", options={"reachable": True}, reachable=False)
    assert a.duration == b.duration == c.duration
    assert a.reachable.size == 0 and c.reachable.size == 0
    assert ct.solve(small, "smooth-socp", options=SmoothSocpOptions(max_jump=0.2)).settings["max_jump"] == 0.2


def test_options_that_are_no_mapping_are_refused(small: ct.Problem) -> None:
    with pytest.raises(ct.InvalidInputError, match="expected ToppraOptions or a mapping"):
        ct.solve(small, "toppra-lp", options=[("reachable", False)], trim=True)
    with pytest.raises(ct.InvalidInputError, match="expected SocpOptions or a mapping"):
        ct.solve(small, "socp", options=3)


def test_a_required_option_is_asked_for(small: ct.Problem) -> None:
    with pytest.raises(ct.InvalidInputError, match="needs max_jump"):
        ct.solve(small, "smooth-socp")
    with pytest.raises(ct.InvalidInputError, match="finite and > 0"):
        ct.solve(small, "smooth-socp", max_jump=-1.0)


def test_parse_converts_what_is_safe_and_nothing_else() -> None:
    assert parse(SocpOptions, {"ccp_max_iter": 7.0, "ccp_tol": 1}, "option").ccp_max_iter == 7
    assert parse(ToppraOptions, {"chord_ratios": [0.5, 2]}, "option").chord_ratios == (0.5, 2.0)
    assert parse(ToppraOptions, {"trim": True}, "option").trim is True
    for bad in ({"ccp_max_iter": True}, {"ccp_max_iter": 2.5}, {"ccp_tol": "1e-9"}):
        with pytest.raises(ct.InvalidInputError):
            parse(SocpOptions, bad, "option")
    with pytest.raises(ct.InvalidInputError, match="'stalls'"):
        parse(ToppraOptions, {"trim": "sometimes"}, "option")
    with pytest.raises(ct.InvalidInputError, match="expected SocpOptions"):
        parse(SocpOptions, ToppraOptions(), "option")


def test_every_method_declares_its_capabilities() -> None:
    for name, spec in methods().items():
        caps = spec.capabilities
        assert spec.name == name and set(caps.schemes) == set(SCHEMES)
        assert set(caps.requires) <= set(spec.option_names())
        assert set(caps.optional_sets) <= set(caps.sets)
        assert spec.solvers(), name
        assert dataclasses.is_dataclass(spec.options) and spec.options.__dataclass_params__.frozen  # type: ignore[attr-defined]  # not in typeshed's DataclassInstance
        fastest = spec.make_options(REQUIRED.get(name), fastest=True)
        for flag in caps.optional_sets:
            assert getattr(fastest, flag) is False


def test_methods_command_prints_capabilities_and_options(capsys) -> None:
    assert main(["methods"]) == 0
    out = capsys.readouterr().out
    for name, spec in methods().items():
        assert name in out
        for option in spec.option_names():
            assert option in out
    assert "max_jump=required" in out and "returns controllable+reachable sets" in out


def test_cli_settings_reach_the_solver(capsys) -> None:
    code = main(["solve", "--robot", "two-link", "--path", "circle", "--grid", "30", "--no-certify",
                 "--setting", "solver_options.max_iter=2"])  # fmt: skip
    assert code != 0 and "MaxIterations" in capsys.readouterr().err
