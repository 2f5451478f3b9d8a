"""The three TOPP-RA passes over one :class:`~.toppra_stages.StageData`: controllable sets backward, the greedy
forward pass (with trimmed targets near zero-inertia points) and the reachable sets (see :mod:`.toppra_lp`).
"""

from __future__ import annotations

import logging

import numpy as np

from ..diagnose import infeasible_error
from ..errors import CvxtoppError, InvalidInputError
from ..problem import Problem
from ..result import Profile
from .base import SolveOutcome, check_outcome
from .toppra_stages import METHOD, StageSolver

log = logging.getLogger(__name__)

__all__ = ["Passes", "TRIM_TOL"]

#: trimming of the greedy targets (:meth:`Passes._trim`), relative to max(1, max K_{k+1}): f_k(hi) within
#: TRIM_TOL of min(hi, max K_{k+1}) keeps hi, as does a rise of f_k to the left of hi below TRIM_GAIN (far
#: above the stage LPs' ~1e-10); the largest maximiser of f_k is located to TRIM_SLACK, the crossing
#: f_k(x) = x to TRIM_TOL within TRIM_ITERATIONS chords.
TRIM_TOL = 1e-9
TRIM_GAIN = 1e-8
TRIM_SLACK = 1e-10
TRIM_ITERATIONS = 30


class Passes:
    """The three TOPP-RA passes over one StageData, counting iterations and solver time."""

    def __init__(self, problem: Problem, stage: StageSolver, trim: bool | str = "stalls") -> None:
        self.problem = problem
        self.stage = stage
        if trim not in (True, False, "stalls"):
            raise InvalidInputError("trim", trim, 'must be True, False or "stalls"')
        self.trim: bool | str = "stalls" if isinstance(trim, str) else bool(trim)  # see :meth:`forward`
        self.iterations = 0
        self.seconds = 0.0
        self.inaccurate = False
        self.last_status = "n/a"
        self.relaxed = 0.0

    def _spend(self, out: SolveOutcome) -> None:
        """Count an LP's iterations and seconds (also those of an attempt that is retried)."""
        self.iterations += out.iterations
        self.seconds += out.seconds

    def _account(self, out: SolveOutcome, k: int) -> None:
        self._spend(out)
        self.inaccurate |= out.inaccurate
        self.last_status = out.raw_status
        if out.ok:
            check_outcome(out, METHOD, self.stage.name, stage=k)

    def _infeasible(self, out: SolveOutcome, k: int, what: str) -> CvxtoppError | None:
        if out.ok:
            return None
        self._spend(out)  # the failed LP's time counts too
        if out.status.startswith("infeasible"):
            log.info("%s: the %s became empty at stage %d; diagnosing", METHOD, what, k)
            return infeasible_error(self.problem, METHOD, self.stage.name, f"{what} empty at stage {k}", stage=k)
        check_outcome(out, METHOD, self.stage.name, stage=k)  # raises SolverError
        return None

    def _whole_pass(self, name: str, n_lps: int, *args: object) -> np.ndarray | None:
        """Run the stage solver's whole-pass kernel ``name`` when it has one (e.g. the exact backend).

        Returns its result, or None when there is no such kernel or it stopped at an empty set (the
        per-stage loop then reruns and raises the diagnosed error).
        """
        kernel = getattr(self.stage, name, None)
        if kernel is None:
            return None
        value, bad, seconds = kernel(*args)
        self.seconds += seconds
        if bad >= 0:
            return None
        self.iterations += n_lps
        self.last_status = self.stage.name
        return value

    def controllable(self) -> np.ndarray:
        """K_k for k = N…0, shape (N+1, 2)."""
        p, d = self.problem, self.stage.data
        N = d.N
        K = self._whole_pass("controllable_sets", 2 * N, p.b_end)  # None: no whole-pass kernel, or it failed
        if K is None:
            K = np.empty((N + 1, 2))
            K[N] = (p.b_end, p.b_end)
            for k in range(N - 1, -1, -1):
                K[k] = self._one_step_set(k, K[k + 1, 0], K[k + 1, 1], raise_empty=True)
        # the sets' ends come from interior-point LPs, located to ~1e-9 relative (the forward pass widens rows
        # up to 1e-7 for the same reason): b_start within 1e-7 of K_0 is inside (found by property tests)
        tol = 1e-7 * max(1.0, K[0, 1])
        if not (K[0, 0] - tol <= p.b_start <= K[0, 1] + tol):
            raise infeasible_error(
                p, METHOD, self.stage.name, f"ṡ_start outside K_0 = [{np.sqrt(K[0, 0]):.6g}, {np.sqrt(K[0, 1]):.6g}]"
            )
        return K

    def _one_step_set(self, k: int, tlo: float, thi: float, raise_empty: bool) -> tuple[float, float] | None:
        """[min x, max x] over admissible (u, x) at k with 0 ≤ x ≤ b_upper_k, x + 2Δ_k u ∈ [tlo, thi].

        None when that set is empty and not ``raise_empty`` (else the diagnosed error is raised).
        """
        d = self.stage.data
        pair = getattr(self.stage, "lp2_pair", None)  # both LPs in one solve, where the backend offers it
        both = pair(k, 0.0, float(d.x_upper[k]), tlo, thi) if pair is not None else None
        if both is not None:
            z, out = both
            if out.ok and z is not None:
                self._account(out, k)
                lo_k, hi_k = max(float(z[0]), 0.0), min(float(z[1]), float(d.x_upper[k]))
                return lo_k, max(hi_k, lo_k)
            self._spend(out)  # not solved: the two LPs apart decide (and diagnose an empty set)
        bounds = []
        for c in ((0.0, 1.0), (0.0, -1.0)):
            z, out = self.stage.lp2(k, c, 0.0, float(d.x_upper[k]), tlo, thi)
            if not out.ok and not raise_empty:
                self._spend(out)
                return None
            err = self._infeasible(out, k, "controllable set")
            if err is not None:
                raise err
            self._account(out, k)
            bounds.append(z[1])
        lo_k, hi_k = max(bounds[0], 0.0), min(bounds[1], float(d.x_upper[k]))
        return lo_k, max(hi_k, lo_k)

    def targets(self, K: np.ndarray) -> np.ndarray:
        """The greedy pass's target sets T_k ⊆ K_k, shape (N+1, 2): K with the tops of falling stages trimmed.

        At a falling stage (:meth:`StageData.falling_stages`, a zero-inertia point) the largest next state
        f_k(x) from x falls as x rises, and the top of K_k can be a state that is controllable only by a step
        that lands at the bottom of K_{k+1}: the greedy pass, which rides the top of the sets, stops the robot
        there (ṡ ≈ 0) and starts it again. The discrete constraints do not force this (the SOCP on the same
        grid passes at full speed): the row of the zero-inertia point pins b_k ≈ h/G with a tilt F·u/G that
        only a huge deceleration u exploits. T_k keeps the states x of K_k whose best step does not fall
        below both x and the top of T_{k+1} (f_k(x) ≥ min(x, max T_{k+1}); :meth:`_trim`), and T_{k−1}, … are
        the one-step sets of the trimmed T_k. Every T_k is a subset of K_k, so the greedy profile stays
        feasible; where no top is trimmed T = K and the pass is the plain one. K itself (the Result's
        ``controllable``) is not changed. If b_start falls outside T_0, K is used.
        """
        p = self.problem
        kernel = getattr(self.stage, "greedy_targets", None)
        T: np.ndarray | None
        if kernel is not None:
            T, n_lps, seconds = kernel(K)
            self.iterations += n_lps
            self.seconds += seconds
        else:
            T = self._targets(K)
        tol = 1e-7 * max(1.0, K[0, 1])
        if T is None or not (T[0, 0] - tol <= p.b_start <= T[0, 1] + tol):
            return K
        return T

    def _targets(self, K: np.ndarray) -> np.ndarray | None:
        """:meth:`targets` by per-stage LPs; None when a trimmed set became empty."""
        d = self.stage.data
        falling = d.falling_stages()
        T = K.copy()
        for k in range(d.N - 1, -1, -1):
            tlo, thi = float(T[k + 1, 0]), float(T[k + 1, 1])
            if T[k + 1, 1] != K[k + 1, 1] or T[k + 1, 0] != K[k + 1, 0]:
                bounds = self._one_step_set(k, tlo, thi, raise_empty=False)
                if bounds is None:
                    return None
                T[k] = bounds
            if falling[k] and T[k, 1] > T[k, 0]:
                T[k, 1] = self._trim(k, float(T[k, 0]), float(T[k, 1]), tlo, thi)
        return T

    def _trim(self, k: int, lo: float, hi: float, tlo: float, thi: float) -> float:
        """The largest x in [lo, hi] with f_k(x) ≥ min(x, thi), f_k(x) the largest next state from x.

        f_k is concave (the projection of a polygon). If f_k(hi) ≥ min(hi, thi), or f_k does not rise to
        the left of hi, hi is kept. Otherwise x_a (the largest maximiser of f_k) is found by two LPs, and
        the answer is x_a if f_k(x_a) < x_a, else the crossing f_k(x) = x in [x_a, hi], by regula falsi
        (Illinois; f_k is piecewise linear, one chord is usually exact). Any value in [lo, hi] keeps the
        targets feasible; the accuracy only matters for the duration.
        """
        dd = float(self.stage.data.two_delta[k])
        scale = max(1.0, thi)

        def f(x: float) -> float | None:
            u, out = self._greedy_u(k, x, tlo, thi)
            if not out.ok:
                return None
            self._account(out, k)
            return min(max(x + dd * u, tlo), thi)

        f_hi = f(hi)
        if f_hi is None or f_hi >= min(hi, thi) - TRIM_TOL * scale:
            return hi
        z, out = self.stage.lp2(k, (-dd, -1.0), lo, hi, tlo, thi)  # max x + 2Δu over [lo, hi]
        if not out.ok:
            self._spend(out)
            return hi
        self._account(out, k)
        best = min(float(z[1] + dd * z[0]), thi)
        if best <= f_hi + TRIM_GAIN * scale:
            return hi  # f_k does not fall at hi: a genuine bound
        z, out = self.stage.lp2(k, (0.0, -1.0), lo, hi, best - TRIM_SLACK * scale, thi)  # largest maximiser
        if not out.ok:
            self._spend(out)
            return hi
        self._account(out, k)
        a = min(max(float(z[1]), lo), hi)
        f_a = f(a)
        if f_a is None:
            return hi
        ga, b, gb = f_a - a, hi, f_hi - hi
        if ga <= 0.0:
            return a
        side = 0
        for _ in range(TRIM_ITERATIONS):
            c = b - gb * (b - a) / (gb - ga)
            f_c = f(c)
            if f_c is None:
                break
            gc = f_c - c
            if abs(gc) <= TRIM_TOL * scale:
                return c
            if gc > 0.0:
                a, ga = c, gc
                if side > 0:
                    gb *= 0.5
                side = 1
            else:
                b, gb = c, gc
                if side < 0:
                    ga *= 0.5
                side = -1
        return a

    def _greedy_u(self, k: int, x: float, tlo: float, thi: float) -> tuple[float, SolveOutcome]:
        """max u with (u, x) admissible at k and x + 2Δ_k u ∈ [tlo, thi], retried with widened rows."""
        u, out = self.stage.lp1(k, x, tlo, thi)
        relax = 0.0
        while not out.ok and relax < 1e-7:
            # x_k sits on the boundary of K_k, which an interior-point solver locates to ~1e-9
            # relative: retry with the rows widened by a tolerance far below grid_violation's 1e-6.
            self._spend(out)
            relax = 1e-10 if relax == 0.0 else 10.0 * relax
            u, out = self.stage.lp1(k, x, tlo, thi, relax=relax)
        if relax > 0.0 and out.ok:
            self.relaxed = max(self.relaxed, relax)
        return u, out

    def forward(self, K: np.ndarray) -> Profile:
        """Greedy forward pass inside K, or inside the trimmed targets :meth:`targets` (``trim``).

        ``trim="stalls"`` (the default) runs the plain pass and, only when it stops the robot at an interior
        grid point (:func:`~cvxtopp.scaling.stalled_points`), runs it again inside the targets; ``True``
        always uses the targets, ``False`` never.
        """
        from ..scaling import stalled_points

        p = self.problem
        if self.trim is True:
            x = self._greedy(self.targets(K))
        else:
            x = self._greedy(K)
            if self.trim == "stalls" and stalled_points(x, K).size:
                T = self.targets(K)
                if T is not K:
                    x = self._greedy(T)
        return Profile.from_b(p.s, x)

    def _greedy(self, T: np.ndarray) -> np.ndarray:
        """The greedy states x_k inside the sets T (K or the targets), shape (N+1,)."""
        p, d = self.problem, self.stage.data
        N = d.N
        x = self._whole_pass("greedy_forward", N, T, p.b_start)  # None: no kernel, or it failed
        if x is None:
            targets, two_delta = T.tolist(), d.two_delta.tolist()  # Python floats: the same arithmetic, faster
            xk = min(max(float(p.b_start), targets[0][0]), targets[0][1])
            states = [xk]
            for k in range(N):
                tlo, thi = targets[k + 1]
                u, out = self._greedy_u(k, xk, tlo, thi)
                err = self._infeasible(out, k, "greedy step (x outside its controllable set)")
                if err is not None:
                    raise err
                self._account(out, k)
                xk = min(max(xk + two_delta[k] * u, tlo), thi)
                states.append(xk)
            x = np.array(states)
        x[0], x[N] = p.b_start, p.b_end
        return x

    def reachable(self) -> np.ndarray:
        """L_k for k = 0…N, shape (N+1, 2) (intersected with the one-step sets χ_k)."""
        p, d = self.problem, self.stage.data
        N = d.N
        L_fast = self._whole_pass("reachable_sets", 4 * N, p.b_start)
        if L_fast is not None:
            return L_fast
        chi = np.empty((N + 1, 2))
        chi[N] = (0.0, d.x_upper[N])
        for k in range(N):
            vals = []
            for c in ((0.0, 1.0), (0.0, -1.0)):
                z, out = self.stage.lp2(k, c, 0.0, float(d.x_upper[k]), 0.0, float(d.x_upper[k + 1]))
                if not out.ok:
                    self._spend(out)
                    vals = [np.nan, np.nan]
                    break
                self._account(out, k)
                vals.append(z[1])
            chi[k] = vals
        L = np.full((N + 1, 2), np.nan)
        L[0] = (p.b_start, p.b_start)
        for k in range(N):
            if np.isnan(L[k]).any() or np.isnan(chi[k + 1]).any():
                break
            vals = []
            for sign in (1.0, -1.0):
                c = (sign * d.two_delta[k], sign * 1.0)
                z, out = self.stage.lp2(k, c, float(L[k, 0]), float(L[k, 1]), 0.0, float(d.x_upper[k + 1]))
                if not out.ok:
                    self._spend(out)
                    vals = [np.nan, np.nan]
                    break
                self._account(out, k)
                vals.append(z[1] + d.two_delta[k] * z[0])
            lo_k, hi_k = max(vals[0], chi[k + 1, 0]), min(vals[1], chi[k + 1, 1])
            L[k + 1] = (lo_k, hi_k) if lo_k <= hi_k + 1e-9 * max(1.0, abs(hi_k)) else (np.nan, np.nan)
        return L
