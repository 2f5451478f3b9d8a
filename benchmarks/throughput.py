"""Throughput of ``cvxtopp bench`` on the study suite: rows per second with 1 and with 2 Dask workers.

Each run is ``cvxtopp bench --suite study --sample K --executor dask --jobs W --no-resume --out DIR`` in a fresh
process, one after the other (never two at once), on the same K paths. The rate is the rows of ``results.csv``
over the bench's own wall time (``run_info.json``: from the first unit submitted to the last row written; the
cluster's start-up is before it). The runs must give the same rows: identical keys and durations equal to 1e-12
(timing columns excepted), which the script checks.

Usage::

    python benchmarks/throughput.py                 # 200 paths, 1 then 2 workers
    python benchmarks/throughput.py --sample 40 --workers 1 2
    python benchmarks/throughput.py --write         # also replace the section of reports/performance.md
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cold_start import REPORT, write  # the benchmarks folder is a folder of scripts, not a package

BEGIN, END = "<!-- throughput: written by benchmarks/throughput.py -->", "<!-- /throughput -->"
#: the row key of a study (issue 17)
KEY = ["scenario", "path", "N", "scheme", "method", "smoother", "solver", "cvxtopp_version"]


def run(sample: int, workers: int, out: Path) -> dict[str, float]:
    """One bench run; its rows, the bench's wall time [s] and the process's wall time [s]."""
    cmd = [sys.executable, "-m", "cvxtopp.cli", "bench", "--suite", "study", "--sample", str(sample)]
    cmd += ["--executor", "dask", "--jobs", str(workers), "--no-resume", "--out", str(out)]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    process = time.perf_counter() - t0
    info = json.loads((out / "run_info.json").read_text(encoding="utf-8"))
    rows = len(pd.read_csv(out / "results.csv"))
    return {"rows": rows, "bench_s": float(info["wall_time_s"]), "process_s": process}


def same_rows(a: Path, b: Path) -> str:
    """'' when the two runs' rows agree (keys, durations to 1e-12), else what differs."""
    x = pd.read_csv(a / "results.csv").sort_values(KEY).reset_index(drop=True)
    y = pd.read_csv(b / "results.csv").sort_values(KEY).reset_index(drop=True)
    if not x[KEY].astype(str).equals(y[KEY].astype(str)):
        return "the keys differ"
    if not np.allclose(x["duration"], y["duration"], rtol=1e-12, atol=0.0, equal_nan=True):
        return "the durations differ"
    return ""


def section(runs: dict[int, dict[str, float]], sample: int, agree: str, argv: list[str]) -> str:
    base = runs[min(runs)]
    rate0 = base["rows"] / base["bench_s"]
    lines = [
        f"| {w} | {r['rows']:.0f} | {r['bench_s']:.1f} | {r['process_s']:.1f} | {r['rows'] / r['bench_s']:.2f} |"
        f" {r['rows'] / r['bench_s'] / rate0:.2f} |"
        for w, r in sorted(runs.items())
    ]
    return "\n".join(
        [
            BEGIN,
            "## Study throughput (Dask workers on this machine)",
            "",
            f"Written by `python benchmarks/throughput.py {' '.join(argv)}`".rstrip()
            + f" on {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC ({os.cpu_count()} logical CPUs, load average"
            f" {', '.join(f'{x:.2f}' for x in os.getloadavg())} at the end, {platform.python_version()}):"
            f" `cvxtopp bench --suite study --sample {sample} --executor dask --jobs W`, one run after the other."
            f" The rows of the runs {'agree (keys, durations to 1e-12)' if not agree else 'DIFFER: ' + agree}.",
            "",
            "| workers | rows | bench wall [s] | process wall [s] | rows/s | / 1 worker |",
            "|---|---|---|---|---|---|",
            *lines,
            END,
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sample", type=int, default=200)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--write", action="store_true", help="write the section into reports/performance.md")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        outs = {w: Path(tmp) / f"w{w}" for w in args.workers}
        runs = {w: run(args.sample, w, out) for w, out in outs.items()}
        first = outs[min(outs)]
        agree = "; ".join(filter(None, (same_rows(first, out) for out in outs.values())))
    text = section(runs, args.sample, agree, sys.argv[1:] if argv is None else list(argv))
    print(text)  # a script, not the library
    if args.write:
        write(text, REPORT, BEGIN, END)
    return 0 if not agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
