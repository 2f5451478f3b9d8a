"""Paths from anywhere: ``JointPath.from_callable`` and ``JointPath.from_toppra`` (toppra's path protocol), with a
toppra ``SplineInterpolator`` as the oracle (optional: skipped without toppra)."""

from __future__ import annotations

import numpy as np
import pytest

import cvxtopp as ct

#: the arm6 waypoints of the oracle test: 6 waypoints (not-a-knot ends in both libraries)
SS = np.array([0.0, 0.15, 0.4, 0.55, 0.8, 1.0])
QS = np.random.default_rng(11).uniform(-1.0, 1.0, size=(6, 6))


def line_functions(direction: np.ndarray, start: np.ndarray):
    """q(s) = start + sin(s)·direction and its exact derivatives, vectorised: s (P,) → (P, n)."""

    def q(s):
        return start + np.sin(s)[:, None] * direction

    def dq(s):
        return np.cos(s)[:, None] * direction

    def ddq(s):
        return -np.sin(s)[:, None] * direction

    return q, dq, ddq


def test_from_callable_evaluates_the_callables(two_link) -> None:
    direction, start = np.array([0.8, -0.5]), np.array([0.2, 1.4])
    q, dq, ddq = line_functions(direction, start)
    path = ct.JointPath.from_callable(q, dq, ddq, (0.0, 1.2), name="arc", breakpoints=[0.0, 0.6, 0.3, 1.2])
    assert (path.dof, path.s_start, path.s_end, path.name) == (2, 0.0, 1.2, "arc")
    np.testing.assert_array_equal(path.breakpoints, [0.3, 0.6])  # sorted, the ends dropped
    s = np.linspace(0.0, 1.2, 7)
    for got, want in zip(path.derivatives(s), (q(s), dq(s), ddq(s)), strict=True):
        np.testing.assert_array_equal(got, want)
    result = ct.solve(ct.Problem(two_link, path, 60))
    assert result.feasibility == "certified" and result.duration > 0


@pytest.mark.parametrize(
    ("which", "bad", "field", "needle"),
    [
        (0, lambda s: np.sin(s), "q", "shape (P, n)"),
        (1, lambda s: np.ones((s.size, 3)), "dq", "need (3, 2)"),
        (2, lambda s: np.ones((s.size + 1, 2)), "ddq", "shape (P, n)"),
        (0, lambda s: float(s), "q", "vectorised"),
        (1, lambda s: np.where(s[:, None] > 0.9, np.nan, 1.0) * np.ones((1, 2)), "dq", "s=1.2"),
        (2, lambda s: np.full((s.size, 2), np.inf), "ddq", "s=0"),
        (1, "not callable", "dq", "callable"),
    ],
)
def test_from_callable_refuses_bad_output_at_construction(which: int, bad, field: str, needle: str) -> None:
    functions = list(line_functions(np.array([0.8, -0.5]), np.array([0.2, 1.4])))
    functions[which] = bad
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_callable(*functions, (0.0, 1.2))
    assert info.value.field == field and needle in str(info.value)


def test_from_callable_checks_every_later_evaluation(two_link) -> None:
    """A callable that is finite at the probe points (the ends and the middle) but not at s = 0.35: the Problem's
    grid finds it, and the error names the callable and the s."""
    q, dq, ddq = line_functions(np.array([0.8, -0.5]), np.array([0.2, 1.4]))

    def holed(s):
        out = ddq(s)
        out[np.isclose(s, 0.35), 1] = np.nan
        return out

    path = ct.JointPath.from_callable(q, dq, holed, (0.0, 1.2))
    with pytest.raises(ct.InvalidInputError) as info:
        ct.Problem(two_link, path, np.array([0.0, 0.35, 1.2]))
    assert info.value.field == "ddq" and "s=0.35 (joint 2)" in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"s_range": (1.0, 0.0)}, "s_range"),
        ({"s_range": (0.0, np.inf)}, "s_range"),
        ({"s_range": "ab"}, "s_range"),
        ({"s_range": (0.0, 1.0, 2.0)}, "s_range"),
        ({"breakpoints": [0.5, 2.0]}, "breakpoints"),
        ({"breakpoints": [np.nan]}, "breakpoints"),
        ({"name": 3}, "name"),
    ],
)
def test_from_callable_arguments(kwargs: dict, field: str) -> None:
    args = {"s_range": (0.0, 1.2), **kwargs}
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_callable(*line_functions(np.array([0.8, -0.5]), np.array([0.2, 1.4])), **args)
    assert info.value.field == field


class ProtocolPath:
    """An object with toppra's path protocol only: ``path(s, order)`` and ``path_interval`` (no dof, no
    waypoints), a scalar s giving shape (n,) as toppra's paths do."""

    def __init__(self) -> None:
        self.functions = line_functions(np.array([0.8, -0.5]), np.array([0.2, 1.4]))

    def __call__(self, s, order=0):
        arr = np.atleast_1d(np.asarray(s, dtype=float))
        out = self.functions[order](arr)
        return out[0] if np.ndim(s) == 0 else out

    @property
    def path_interval(self):
        return np.array([0.0, 1.2])


def test_from_toppra_takes_any_object_with_the_protocol() -> None:
    duck = ProtocolPath()
    path = ct.JointPath.from_toppra(duck, breakpoints=[0.5])
    assert (path.dof, path.s_start, path.s_end, path.name) == (2, 0.0, 1.2, "toppra")
    np.testing.assert_array_equal(path.breakpoints, [0.5])
    s = np.linspace(0.0, 1.2, 5)
    for order, got in enumerate(path.derivatives(s)):
        np.testing.assert_array_equal(got, duck(s, order))


def abstract(self) -> None:
    """What toppra's AbstractGeometricPath does for a property its subclass does not define."""
    raise NotImplementedError


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"path_interval": property(lambda self: np.array([1.0, 1.0]))}, "path_interval"),
        ({"dof": property(lambda self: 3)}, "q"),
        ({"dof": property(lambda self: 0)}, "dof"),
        ({"path_interval": property(abstract)}, "path"),
    ],
)
def test_from_toppra_refuses_a_broken_protocol(change: dict, field: str) -> None:
    broken = type("Broken", (ProtocolPath,), change)()
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_toppra(broken)
    assert info.value.field == field
    with pytest.raises(ct.InvalidInputError) as info:
        ct.JointPath.from_toppra(object())
    assert info.value.field == "path"


# ---------------------------------------------------------------------------------------------- toppra oracle
def test_toppra_spline_gives_the_waypoint_problem(arm6) -> None:
    """A toppra SplineInterpolator, wrapped unchanged, gives the Problem of JointPath.from_waypoints on the same
    waypoints (both scipy not-a-knot cubic splines): coefficients and rows to 1e-12, knots as breakpoints."""
    ta = pytest.importorskip("toppra")
    spline = ta.SplineInterpolator(SS, QS)
    wrapped = ct.JointPath.from_toppra(spline, name="toppra-spline")
    reference = ct.JointPath.from_waypoints(SS, QS)
    np.testing.assert_array_equal(wrapped.breakpoints, reference.breakpoints)
    ours, theirs = ct.Problem(arm6, reference, 80), ct.Problem(arm6, wrapped, 80)
    for name in ("q", "dq", "ddq", "m", "c", "g"):
        want = getattr(ours.nodes, name)
        np.testing.assert_allclose(getattr(theirs.nodes, name), want, rtol=0, atol=1e-12 * np.abs(want).max())
    for name in ("F", "G", "H", "lo", "hi"):
        want = getattr(ours.rows, name)
        np.testing.assert_allclose(getattr(theirs.rows, name), want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))
    result, expected = ct.solve(theirs), ct.solve(ours)
    assert result.feasibility == "certified" and result.status == "optimal"
    assert result.duration == pytest.approx(expected.duration, rel=1e-12)


def test_toppra_single_joint_spline_is_one_column() -> None:
    ta = pytest.importorskip("toppra")
    spline = ta.SplineInterpolator(SS, QS[:, 0])
    path = ct.JointPath.from_toppra(spline)
    assert path.dof == 1 and path.q(np.array([0.2, 0.3])).shape == (2, 1)
    np.testing.assert_array_equal(path.breakpoints, SS[1:-1])


def test_any_exception_of_a_user_path_function_is_named() -> None:
    """A user's q(s) that raises anything (here ZeroDivisionError) is a bad input naming the function."""

    def q(s):
        raise ZeroDivisionError("boom")

    with pytest.raises(ct.InvalidInputError, match="ZeroDivisionError"):
        ct.JointPath.from_callable(q, lambda s: s[:, None] * 0, lambda s: s[:, None] * 0, (0.0, 1.0))
