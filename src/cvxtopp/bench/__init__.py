"""Benchmarks: suites of scenarios, the runner (→ pandas DataFrame + CSV) and the report (Markdown + PNG).

``cvxtopp bench`` = :func:`cvxtopp.bench.runner.run_bench`; ``cvxtopp report --from CSV`` =
:func:`cvxtopp.bench.report.rebuild_report`. matplotlib is imported only by :mod:`cvxtopp.bench.report` and
:mod:`cvxtopp.bench.figures`, and only when a report is written.
"""

from __future__ import annotations

from .suites import Scenario, Suite, builtin_suites, load_suite

__all__ = ["Scenario", "Suite", "builtin_suites", "load_suite"]
