"""The report's "What to use" comes from the rows: a synthetic frame with known winners."""

from __future__ import annotations

import pandas as pd

from cvxtopp.bench import recommend
from cvxtopp.bench.results import COLUMNS


def _row(scn: str, N: int, method: str, solver: str, smoother: str, T: float, t: float, jump: float) -> dict:
    row = dict.fromkeys(COLUMNS, "")
    row.update(
        scenario=scn,
        N=N,
        method=method,
        solver=solver,
        smoother=smoother,
        scheme="interpolation",
        external=False,
        status="optimal",
        feasibility="certified",
        duration=T,
        total_time_s=t,
        torque_jump=jump,
        path="random:1",
    )
    return row


def _frame() -> pd.DataFrame:
    rows = []
    for k, scn in enumerate(("a-cert", "b-cert")):
        T = 1.0 + k
        rows += [
            _row(scn, 100, "socp", "CLARABEL", "none", T, 0.10, 2.0),
            _row(scn, 100, "toppra-lp", "CLARABEL", "none", T * (1 + 1e-7), 0.30, 2.0),
            _row(scn, 100, "toppra-lp", "exact", "none", T * (1 + 2e-7), 0.02, 2.0),
            _row(scn, 100, "toppra-lp", "CLARABEL", "improved-bezier", T * 1.002, 0.5, 0.09),
            _row(scn, 100, "toppra-lp", "CLARABEL", "bezier", T * 1.001, 0.5, 0.2 if k else 0.09),
        ]
    return pd.DataFrame(rows)


def test_recommendations_name_the_measured_winners_and_quote_them() -> None:
    from cvxtopp.bench.tables import tradeoff_rows

    frame = _frame()
    lines = recommend.recommendations(frame, tradeoff_rows(frame), pd.DataFrame())
    fastest = next(line for line in lines if line.startswith("**Fastest certified**"))
    assert "`--method toppra-lp --solver exact`" in fastest and "median 0.20×" in fastest and "2 certified" in fastest
    smooth = next(line for line in lines if line.startswith("**Smoothest"))
    # bezier is shorter but leaves a larger jump in one unit: at equal jump improved-bezier is the one that holds
    assert "`--method toppra-lp --smooth improved-bezier`" in smooth and "+0.200 %" in smooth
    assert "toppra-lp + bezier +0.100 % (1/2)" in smooth
    assert not any(line.startswith("**Seed") for line in lines)  # no circle rows: nothing said
