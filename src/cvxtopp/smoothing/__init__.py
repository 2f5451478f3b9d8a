"""Smoothers: turn a bang–bang time law into one whose torques do not jump (seed §3.3).

A smoother takes a :class:`~cvxtopp.result.Result` and returns a *new* Result on the same Problem, with
``smoother`` set to its name, the original timings kept plus ``Timings.smoothing_s``, and every repair it made
recorded in ``notes``. Smoothers are registered by name:

* ``"none"``            — the result unchanged;
* ``"bezier"``          — the seed's quadratic Bezier curve at each switch (:mod:`.bezier`);
* ``"improved-bezier"`` — the seed's rational quadratic curve, its factor K (eq. 22) in p1's weight (1/K by
  default, the reading under which the curve lies closer to the profile as the seed states; see
  :mod:`.bezier`).

The smoothed profile always satisfies the limits at the constraint points (``grid_violation`` ≤ 1e-6, or no
worse than the input where the input itself was worse); a profile that does not is never returned.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

from ..certify import checked, exchange, finish
from ..errors import InfeasibleError, InvalidInputError
from ..formulations.polish import polish
from ..metrics import grid_violation
from ..problem import Problem
from ..result import Profile, Result
from .bezier import smooth_profile
from .curves import RationalQuadraticBezier, p1_weight, slope_weight
from .switches import Switch, SwitchRule, detect_switches
from .windows import BezierOptions, Window

__all__ = [
    "smooth",
    "available_smoothers",
    "register_smoother",
    "BezierOptions",
    "RationalQuadraticBezier",
    "Switch",
    "SwitchRule",
    "Window",
    "detect_switches",
    "slope_weight",
    "p1_weight",
]

#: A smoother: (result, **options) -> Result.
Smoother = Callable[..., Result]

_SMOOTHERS: dict[str, tuple[Smoother, str]] = {}


def register_smoother(name: str, description: str) -> Callable[[Smoother], Smoother]:
    """Decorator: register a smoother under ``name``."""

    def deco(fn: Smoother) -> Smoother:
        _SMOOTHERS[name] = (fn, description)
        return fn

    return deco


def available_smoothers() -> dict[str, str]:
    """Registered smoother names → one-line descriptions."""
    return {name: desc for name, (_, desc) in sorted(_SMOOTHERS.items())}


def smooth(result: Result, method: str = "improved-bezier", **options: object) -> Result:
    """Smooth ``result`` with the smoother registered as ``method``.

    Parameters
    ----------
    result : Result
        A solved time law (any formulation).
    method : str
        ``"none"``, ``"bezier"`` or ``"improved-bezier"`` (see :func:`available_smoothers`).
    **options
        Fields of :class:`~cvxtopp.smoothing.bezier.BezierOptions` (``mse_tolerance``, ``min_points``,
        ``violation_tol``, ``rule``, ``local_resolve``, ``jump_target``, ``jump_accept``, ``window_penalty_max``,
        ``weight_rule``).

    Returns
    -------
    Result
        A new Result; ``result`` itself for ``"none"``.

    Raises
    ------
    InvalidInputError
        Unknown smoother name (the message lists the valid ones) or unknown option; a result whose method has
        its own time law (``jerk-scp``), which the smoothers do not apply to.
    InfeasibleError
        The smoothed profile violates the limits (a bug guard; windows are checked one by one before this).
    """
    try:
        fn = _SMOOTHERS[method][0]
    except KeyError:
        raise InvalidInputError(
            "smoother", method, f"unknown smoother; valid: {', '.join(sorted(_SMOOTHERS))}"
        ) from None
    if method != "none" and _own_law(result):
        raise InvalidInputError(
            "smoother",
            method,
            f"{result.method}'s time law is its own (continuous s̈); the smoothers reshape constant-s̈ profiles",
        )
    return fn(result, **options)


def _own_law(result: Result) -> bool:
    """True for a result of a method with its own time law and check (``jerk-scp``)."""
    from ..formulations.registry import get_method

    try:
        return get_method(result.method).capabilities.checks_itself
    except InvalidInputError:  # a peer's or a hand-made result: not a registered method
        return False


@register_smoother("none", "no smoothing: the result unchanged")
def _none(result: Result, **options: object) -> Result:
    if options:
        raise InvalidInputError("options", sorted(options), "the 'none' smoother takes no options")
    return result


def _bezier_options(options: dict[str, object]) -> BezierOptions:
    valid = set(BezierOptions.__dataclass_fields__)
    unknown = sorted(set(options) - valid)
    if unknown:
        raise InvalidInputError("options", unknown, f"unknown smoothing option; valid: {', '.join(sorted(valid))}")
    return BezierOptions(**options)  # type: ignore[arg-type]  # names checked above; BezierOptions checks values


def _run_bezier(result: Result, name: str, improved: bool, options: dict[str, object]) -> Result:
    opts = _bezier_options(options)
    t0 = time.perf_counter()
    before = grid_violation(result.problem, result.profile)

    def produce(p: Problem) -> tuple[Profile, tuple[Window, ...], tuple[str, ...], int]:
        profile, windows, notes, found = smooth_profile(p, result.profile, improved=improved, options=opts)
        # windows joined at their ends (or rows added since) may exceed a row by ~1e-6: move b the least that
        # meets every row exactly, as the formulations do (an exactly feasible profile is returned as it is)
        b, moved, ok = polish(p, profile.b)
        if ok and moved > 0.0:
            profile = Profile.from_b(p.s, b)
        return profile, windows, notes, found

    certified = result.feasibility == "certified"
    if certified:
        # keep the certificate: windows that leave the limits between grid points get rows there and are
        # smoothed again (the input profile keeps every limit, so it meets the new rows)
        ex = exchange(result.problem, produce, lambda out: out[0])
        problem, check_s = ex.problem, ex.check_s
        profile, windows, notes, found = ex.value
    else:
        problem, check_s = result.problem, 0.0
        profile, windows, notes, found = produce(problem)
    after = grid_violation(problem, profile)
    elapsed = time.perf_counter() - t0 - check_s
    if after > max(opts.violation_tol, before):
        raise InfeasibleError(
            f"{name}: the smoothed profile violates the limits by {after:.3g} (input {before:.3g}); not returned"
        )
    all_notes = (*result.notes, *notes)
    own = [w for w in windows if w.switch.kind != "kink"]  # the switches' windows; the others are step 6's spans
    settings = dict(result.settings)
    settings["smoothing"] = {
        "mse_tolerance": opts.mse_tolerance,
        "min_points": opts.min_points,
        "violation_tol": opts.violation_tol,
        "local_resolve": opts.local_resolve,
        "jump_accept": opts.jump_accept,
        "window_penalty_max": opts.window_penalty_max,
        "weight_rule": opts.weight_rule,
        "switch_threshold": opts.rule.threshold,
    }
    smoothed = result.with_profile(
        profile,
        problem=problem,
        smoother=name,
        timings=replace(result.timings, smoothing_s=result.timings.smoothing_s + elapsed),
        notes=all_notes,
        settings=settings,
        grid_violation=after,
        switches=found,
        switches_curved=sum(1 for w in own if w.curve is not None),
        switches_resolved=sum(1 for w in own if w.resolved is not None),
        jumps_resolved=len(windows) - len(own),
    )
    return finish(smoothed, ex, name) if certified else checked(smoothed)


@register_smoother("bezier", "seed §3.3: quadratic Bezier curve in (s, ṡ) at each switch of s̈, checked and repaired")
def _bezier(result: Result, **options: object) -> Result:
    return _run_bezier(result, "bezier", False, options)


@register_smoother(
    "improved-bezier", "seed §3.3: rational quadratic Bezier, eq. 22's factor K in p1's weight, checked and repaired"
)
def _improved_bezier(result: Result, **options: object) -> Result:
    return _run_bezier(result, "improved-bezier", True, options)
