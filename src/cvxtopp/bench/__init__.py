"""Benchmarks: suites of scenarios, the runner (→ pandas DataFrame + CSV) and the report (Markdown + PNG).

``cvxtopp bench`` = :func:`cvxtopp.bench.run.run_bench` (the runner, then the report); ``cvxtopp report --from
CSV`` = :func:`cvxtopp.bench.report.rebuild_report`. The modules, by responsibility:

* :mod:`~cvxtopp.bench.scenario` — :class:`Scenario` and :class:`Suite`, validated descriptions of runs;
* :mod:`~cvxtopp.bench.suites` — the built-in suites, suite files (TOML / JSON), robots and paths of a scenario;
* :mod:`~cvxtopp.bench.runner` — runs the units of a suite and writes one row per run;
* :mod:`~cvxtopp.bench.peers` — toppra and copp-py on our problems (imported lazily: optional);
* :mod:`~cvxtopp.bench.results` — the ``results.csv`` schema and I/O, and the saved profiles;
* :mod:`~cvxtopp.bench.environment` — the environment and ``run_info.json``;
* :mod:`~cvxtopp.bench.tables`, :mod:`~cvxtopp.bench.findings` — the report's tables and sentences;
* :mod:`~cvxtopp.bench.figures`, :mod:`~cvxtopp.bench.figures_report` — the figures, the only modules that
  import matplotlib, and only when a figure is drawn;
* :mod:`~cvxtopp.bench.report` — writes the report from the files alone;
* :mod:`~cvxtopp.bench.run` — ``cvxtopp bench``: the runner, then ``run_info.json`` and the report.
"""

from __future__ import annotations

from .suites import Scenario, Suite, builtin_suites, load_suite

__all__ = ["Scenario", "Suite", "builtin_suites", "load_suite"]
