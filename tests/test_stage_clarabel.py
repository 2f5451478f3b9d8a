"""The stage LPs on directly assembled Clarabel data equal the full LPs, and the exact path loads no CVXPY."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cvxtopp as ct
from cvxtopp.formulations import stage_exact
from cvxtopp.formulations.toppra_clarabel import ClarabelStageSolver, kept_sides
from cvxtopp.formulations.toppra_stages import StageData

from . import tolerances as tol


@pytest.fixture(scope="module")
def stage_data() -> StageData:
    """arm6 with its URDF velocity limits, interpolation: rows at both ends of each interval."""
    problem = ct.Problem(ct.Robot.arm6(), ct.JointPath.random_waypoints(6, seed=2), 60)
    return StageData.linear(problem)


def _calls(data: StageData) -> list[tuple[int, float, float, float, float]]:
    """(stage, xlo, xhi, tlo, thi) inside [0, b_upper]: the whole box and sub-intervals of it."""
    rng = np.random.default_rng(0)
    out = []
    for k in range(data.N):
        xu, tu = float(data.x_upper[k]), float(data.x_upper[k + 1])
        out.append((k, 0.0, xu, 0.0, tu))
        a, b = np.sort(rng.uniform(0.0, xu, 2))
        c, d = np.sort(rng.uniform(0.0, tu, 2))
        out.append((k, float(a), float(b), float(c), float(d)))
    return out


@pytest.mark.skipif(not stage_exact.HAVE_NUMBA, reason="the row sides are pruned with the compiled kernels")
def test_pruned_rows_and_pair_equal_the_full_lps(stage_data: StageData) -> None:
    upper, lower = kept_sides(stage_data)
    assert (upper.sum() + lower.sum()) < 0.5 * 2 * stage_data.Au.size  # most sides cannot bind
    pruned, full = ClarabelStageSolver(stage_data), ClarabelStageSolver(stage_data, prune=False)
    scale = max(1.0, float(stage_data.x_upper.max()))
    for k, xlo, xhi, tlo, thi in _calls(stage_data):
        pair, out = pruned.lp2_pair(k, xlo, xhi, tlo, thi)
        for i, c in enumerate(((0.0, 1.0), (0.0, -1.0))):
            z, ref = full.lp2(k, c, xlo, xhi, tlo, thi)
            zp, outp = pruned.lp2(k, c, xlo, xhi, tlo, thi)
            assert outp.ok == ref.ok == out.ok
            if ref.ok:
                assert pair is not None
                assert abs(zp[1] - z[1]) <= tol.EXACT_VS_CVXPY_SETS * scale
                assert abs(pair[i] - z[1]) <= tol.EXACT_VS_CVXPY_SETS * scale
        if out.ok:  # max u at a state of the stage's set
            x = 0.5 * (pair[0] + pair[1])
            u, a = full.lp1(k, x, tlo, thi)
            up, b = pruned.lp1(k, x, tlo, thi)
            assert a.ok and b.ok and abs(up - u) <= tol.EXACT_VS_CVXPY_SETS * max(1.0, abs(u))


def test_exact_solve_from_the_cli_imports_no_cvxpy() -> None:
    code = (
        "import sys\n"
        "from cvxtopp import cli\n"
        "assert cli.main(['solve', '--robot', 'two-link', '--path', 'circle', '--grid', '40',"
        " '--method', 'toppra-lp', '--solver', 'exact']) == 0\n"
        "heavy = [m for m in ('cvxpy', 'clarabel', 'matplotlib', 'pandas', 'cvxtopp.bench') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
