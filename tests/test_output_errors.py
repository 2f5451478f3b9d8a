"""Issue 16, output robustness of ``cvxtopp bench --out`` and ``cvxtopp report --out``.

A folder that cannot be written (under /proc or /sys, on a read-only file system, below a file, on a full disk)
is refused before anything is solved; a disk that fills up during a run ends it with one line naming ``--out``,
leaves only whole lines in ``results.csv.partial`` and the previous ``results.csv`` and report as they were; a
report is written to a temporary folder and moved into place only when complete.

The full disk is real in a subprocess: a file-size limit (``RLIMIT_FSIZE``, writes past it fail with EFBIG like
a full disk) and, where ``mount`` is permitted, a small tmpfs that is filled up (ENOSPC).
"""

from __future__ import annotations

import errno
import os
import resource
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from cvxtopp import cli
from cvxtopp.bench import figures_report, results, runner
from cvxtopp.bench import run as bench_run
from cvxtopp.bench.report import rebuild_report
from cvxtopp.bench.results import PARTIAL_CSV, RESULTS_CSV, RowWriter, load_rows
from cvxtopp.bench.writing import STAGE_PREFIX, check_writable, staged_folder
from cvxtopp.errors import InvalidInputError

from .test_bench_processes import ENV, NO_WARM_CLI, TINY
from .test_cli_errors import assert_one_line_error, run

#: twelve quick rows, no saved profiles: a run long enough to fill a small disk with rows
MANY = (
    '[defaults]\nsmoothers = ["none"]\nsolvers = ["CLARABEL"]\npeers = false\nmethods = ["socp"]\n'
    '[[scenario]]\nname = "circle"\nrobot = "two-link"\npath = "circle"\n'
    "grids = [30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41]\n"
)
HEADER_BYTES = len(",".join(results.COLUMNS)) + 1


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name → bytes)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _error_line(code: int, err: str, *needles: str) -> str:
    """Exit 2, no traceback, exactly one ``cvxtopp: error:`` line (a progress bar may precede it) with the needles."""
    assert code == cli.EXIT_INPUT, err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("cvxtopp: error: ")]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def _assert_whole_lines(csv_path: Path) -> int:
    """``csv_path`` ends with a newline and every line has every column; returns the number of rows."""
    text = csv_path.read_text()
    assert text.endswith("\n"), text[-200:]
    rows = load_rows(csv_path)
    assert set(rows["status"]) <= {"optimal"}
    assert len(text.splitlines()) == len(rows) + 1
    return len(rows)


def _file_size_limit(limit: int) -> Callable[[], None]:
    """A ``preexec_fn``: files of the child cannot grow past ``limit`` bytes (EFBIG, not SIGXFSZ)."""

    def apply() -> None:  # pragma: no cover - runs in the child
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def _cli(*argv: str, limit: int | None = None) -> subprocess.CompletedProcess[str]:
    """``cvxtopp ARGV`` in a subprocess without the bench's warm-up, optionally under a file-size limit."""
    return subprocess.run(
        [sys.executable, "-c", NO_WARM_CLI, *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        timeout=180,
        check=False,
        preexec_fn=None if limit is None else _file_size_limit(limit),
    )


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished bench of the TINY suite (2 rows, saved profiles, a report); tests copy it."""
    folder = tmp_path_factory.mktemp("first")
    suite = folder / "tiny.toml"
    suite.write_text(TINY)
    warm_up = runner.warm_up
    runner.warm_up = lambda caps: 0.0  # type: ignore[assignment]  # only the runtimes need it
    try:
        assert cli.main(["bench", "--suite", str(suite), "--out", str(folder / "out"), "--no-peers"]) == 0
    finally:
        runner.warm_up = warm_up  # type: ignore[assignment]
    return folder / "out"


@pytest.fixture
def previous(first_run: Path, tmp_path: Path) -> Path:
    """A copy of the first run's output folder."""
    out = tmp_path / "out"
    shutil.copytree(first_run, out)
    return out


def _mount_tmpfs(where: Path, options: str) -> Iterator[Path]:
    where.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True, check=False, timeout=30
    )
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.decode(errors='replace').strip()}")
    try:
        yield where
    finally:
        if subprocess.run(["umount", str(where)], capture_output=True, check=False, timeout=30).returncode != 0:
            subprocess.run(["umount", "-l", str(where)], capture_output=True, check=False, timeout=30)


@pytest.fixture
def read_only_mount(tmp_path: Path) -> Iterator[Path]:
    yield from _mount_tmpfs(tmp_path / "ro", "ro,size=1m")


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    yield from _mount_tmpfs(tmp_path / "disk", "size=1m")


def _fill(disk: Path, keep_pages: int) -> None:
    """Fill the tmpfs ``disk`` up to ``keep_pages`` free pages."""
    vfs = os.statvfs(disk)
    free = (vfs.f_bavail - keep_pages) * vfs.f_frsize
    with open(disk / "filler", "wb") as fh:
        fh.write(b"\0" * max(0, free))
    assert os.statvfs(disk).f_bavail == keep_pages


# ---------------------------------------------------------------------------------------------- refused up front
def _no_solving(monkeypatch: pytest.MonkeyPatch) -> None:
    def started(*args: object, **kwargs: object) -> None:
        raise AssertionError("the suite started although --out cannot be written")

    monkeypatch.setattr(bench_run, "run_suite", started)


@pytest.mark.parametrize(
    ("place", "needle"),
    [
        ("/proc/cvxtopp-x", "cannot be created: No such file or directory"),
        ("/sys/cvxtopp-x", "cannot be created: "),
        ("/sys", "is not writable: "),
        ("FILE/sub", "is a file, not a folder"),
    ],
    ids=["under /proc", "under /sys", "/sys itself", "below a file"],
)
def test_bench_out_that_cannot_be_written_is_refused_before_solving(
    tmp_path: Path, capsys, monkeypatch, place: str, needle: str
) -> None:
    if place.startswith("/sys") and not Path("/sys/kernel").is_dir():
        pytest.skip("no sysfs here")
    if place.startswith("FILE"):
        (tmp_path / "FILE").write_text("keep\n")
        place = str(tmp_path / place)
    _no_solving(monkeypatch)
    code, _, err = run(["bench", "--quick", "--no-peers", "--out", place], capsys)
    assert_one_line_error(code, err, f"--out={place!r}", needle)


def test_bench_out_on_a_read_only_file_system_is_refused(read_only_mount: Path, capsys, monkeypatch) -> None:
    _no_solving(monkeypatch)
    for place in (read_only_mount, read_only_mount / "sub"):
        code, _, err = run(["bench", "--quick", "--no-peers", "--out", str(place)], capsys)
        assert_one_line_error(code, err, f"--out={str(place)!r}", "Read-only file system")


def test_bench_out_on_a_full_disk_is_refused(small_disk: Path, capsys, monkeypatch) -> None:
    _fill(small_disk, 0)
    _no_solving(monkeypatch)
    code, _, err = run(["bench", "--quick", "--no-peers", "--out", str(small_disk / "r")], capsys)
    assert_one_line_error(code, err, "--out=", "is not writable: disk full (No space left on device)")
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler", "r"]  # the probe is gone


def test_check_writable_names_the_field(tmp_path: Path) -> None:
    assert check_writable(tmp_path / "a" / "b", "out") == tmp_path / "a" / "b"
    assert list((tmp_path / "a" / "b").iterdir()) == []
    with pytest.raises(InvalidInputError) as info:
        check_writable("/proc/cvxtopp-x", "out")
    assert info.value.field == "out" and "No such file or directory" in info.value.reason


# ---------------------------------------------------------------------------------------------- full disk mid-run
def test_row_writer_cuts_a_failed_row_back(tmp_path: Path, monkeypatch) -> None:
    """The OS takes half a row, then reports a full disk: the file keeps the whole rows before it."""
    path = tmp_path / "rows.csv"
    writer = RowWriter(path)
    writer.write({"scenario": "a", "N": 10, "method": "socp", "status": "optimal"})
    before = path.read_bytes()
    real_pwrite = os.pwrite

    def half_then_full(fd: int, data: bytes, offset: int) -> int:
        if len(data) > 10:
            return real_pwrite(fd, bytes(data[: len(data) // 2]), offset)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(results.os, "pwrite", half_then_full)
    with pytest.raises(OSError) as info:
        writer.write({"scenario": "b" * 40, "N": 20, "method": "socp", "status": "optimal"})
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(path)
    assert path.read_bytes() == before
    monkeypatch.setattr(results.os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(errno.EIO, "I/O error")))
    monkeypatch.setattr(results.os, "pwrite", real_pwrite)
    with pytest.raises(OSError, match="I/O error"):  # a failed fsync: the row is not kept either
        writer.write({"scenario": "c", "N": 30, "method": "socp", "status": "optimal"})
    writer.close()
    assert path.read_bytes() == before
    assert len(load_rows(path)) == 1


def test_bench_file_size_limit_mid_run_keeps_the_previous_results(previous: Path) -> None:
    """Writes past a file-size limit fail with EFBIG, as on a full disk: the partial CSV ends after a whole row."""
    before = _snapshot(previous)
    suite = previous.parent / "many.toml"
    suite.write_text(MANY)
    res = _cli("bench", "--suite", str(suite), "--out", str(previous), "--no-peers", limit=HEADER_BYTES + 1300)
    line = _error_line(res.returncode, res.stderr, f"--out={str(previous)!r}", "file too large", "(File too large)")
    assert f"while writing {previous / PARTIAL_CSV}" in line and "previous results.csv and report are unchanged" in line
    assert 1 <= _assert_whole_lines(previous / PARTIAL_CSV) < 12
    after = _snapshot(previous)
    assert {k: v for k, v in after.items() if k != PARTIAL_CSV} == before  # results.csv, README, figures
    assert not list(previous.glob(f"{STAGE_PREFIX}*"))


def test_bench_full_disk_mid_run_is_one_line(small_disk: Path, first_run: Path) -> None:
    """A real ENOSPC: a tmpfs with one free page (a header and a few rows) when the run starts."""
    out = small_disk / "out"
    shutil.copytree(first_run, out)
    before = _snapshot(out)
    suite = small_disk.parent / "many.toml"
    suite.write_text(MANY)
    _fill(small_disk, 1)
    res = _cli("bench", "--suite", str(suite), "--out", str(out), "--no-peers")
    line = _error_line(res.returncode, res.stderr, f"--out={str(out)!r}", "disk full (No space left on device)")
    assert "the previous results.csv and report are unchanged" in line
    assert 1 <= _assert_whole_lines(out / PARTIAL_CSV) < 12
    assert {k: v for k, v in _snapshot(out).items() if k != PARTIAL_CSV} == before


def test_bench_whose_report_fails_keeps_the_previous_report(previous: Path, capsys, monkeypatch) -> None:
    """The rows are complete (results.csv is the new run's), the report cannot be written: the old one stays."""
    before = _snapshot(previous)

    def disk_full(frame: object, path: Path) -> Path:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(figures_report, "duration_figure", disk_full)
    monkeypatch.setattr(runner, "warm_up", lambda caps: 0.0)
    suite = previous.parent / "tiny.toml"
    suite.write_text(TINY)
    code, _, err = run(["bench", "--suite", str(suite), "--out", str(previous), "--no-peers"], capsys)
    line = _error_line(code, err, f"--out={str(previous)!r}", "disk full (No space left on device) while writing ")
    assert line.endswith("results.csv has the new rows; the previous report is unchanged")
    after = _snapshot(previous)
    assert after["results.csv"] != before["results.csv"] and len(load_rows(previous / RESULTS_CSV)) == 2
    assert {k: after[k] for k in before if k.startswith(("README", "figures/"))} == {
        k: v for k, v in before.items() if k.startswith(("README", "figures/"))
    }
    assert not list(previous.glob(f"{STAGE_PREFIX}*"))


# ---------------------------------------------------------------------------------------------- report --out
def _other_report(first_run: Path, tmp_path: Path) -> Path:
    """A report folder built from the first run's first row only (so a rebuild from both rows differs)."""
    folder = tmp_path / "other"
    folder.mkdir()
    lines = (first_run / RESULTS_CSV).read_text().splitlines(keepends=True)
    (folder / RESULTS_CSV).write_text("".join(lines[:2]))
    rebuild_report(folder / RESULTS_CSV)
    return folder


@pytest.mark.parametrize("place", ["/proc/cvxtopp-x", "/sys"], ids=["under /proc", "/sys itself"])
def test_report_out_that_cannot_be_written(first_run: Path, capsys, place: str) -> None:
    code, _, err = run(["report", "--from", str(first_run / RESULTS_CSV), "--out", place], capsys)
    assert_one_line_error(code, err, f"--out={place!r}")


def test_report_out_on_a_read_only_file_system(first_run: Path, read_only_mount: Path, capsys) -> None:
    code, _, err = run(["report", "--from", str(first_run / RESULTS_CSV), "--out", str(read_only_mount)], capsys)
    assert_one_line_error(code, err, f"--out={str(read_only_mount)!r}", "Read-only file system")


def test_report_that_fails_midway_leaves_the_previous_report(first_run: Path, tmp_path: Path, capsys, monkeypatch):
    other = _other_report(first_run, tmp_path)
    before = _snapshot(other)

    def disk_full(frame: object, path: Path) -> Path:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(figures_report, "duration_figure", disk_full)
    code, _, err = run(["report", "--from", str(first_run / RESULTS_CSV), "--out", str(other)], capsys)
    line = assert_one_line_error(code, err, f"--out={str(other)!r}", "disk full (No space left on device) while ")
    assert line.endswith(f"writing {other / 'figures' / 'duration_vs_n.png'}; the previous report is unchanged")
    assert _snapshot(other) == before


def test_report_under_a_file_size_limit_leaves_the_previous_report(first_run: Path, tmp_path: Path) -> None:
    """A real EFBIG: the CSV and the README fit under the limit, the figures do not."""
    other = _other_report(first_run, tmp_path)
    before = _snapshot(other)
    res = _cli("report", "--from", str(first_run / RESULTS_CSV), "--out", str(other), limit=20_000)
    _error_line(res.returncode, res.stderr, f"--out={str(other)!r}", "(File too large) while writing ", "unchanged")
    assert _snapshot(other) == before


def test_report_onto_a_folder_named_readme_is_one_line(first_run: Path, tmp_path: Path, capsys) -> None:
    """An OSError of the move into place (README.md is a folder) names --out and the file."""
    out = tmp_path / "out"
    (out / "README.md").mkdir(parents=True)
    code, _, err = run(["report", "--from", str(first_run / RESULTS_CSV), "--out", str(out)], capsys)
    assert_one_line_error(code, err, f"--out={str(out)!r}", "Is a directory", f"writing {out / 'README.md'}")
    assert (out / "README.md").is_dir() and not list(out.glob(f"{STAGE_PREFIX}*"))


def test_staged_folder_moves_nothing_on_an_error(tmp_path: Path) -> None:
    (tmp_path / "a.txt").write_text("old\n")
    with pytest.raises(RuntimeError), staged_folder(tmp_path) as stage:
        (stage / "a.txt").write_text("new\n")
        raise RuntimeError("stop")
    assert (tmp_path / "a.txt").read_text() == "old\n" and sorted(os.listdir(tmp_path)) == ["a.txt"]
    with staged_folder(tmp_path) as stage:
        (stage / "sub").mkdir()
        (stage / "sub" / "b.txt").write_text("b\n")
        (stage / "a.txt").write_text("new\n")
    assert (tmp_path / "a.txt").read_text() == "new\n" and (tmp_path / "sub" / "b.txt").read_text() == "b\n"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "sub"]
