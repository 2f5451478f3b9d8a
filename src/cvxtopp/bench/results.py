"""The results of a benchmark run on disk: the ``results.csv`` schema and I/O, and the saved profiles.

* :data:`COLUMNS` is the CSV / DataFrame schema, in order; :class:`RowWriter` appends rows to a CSV one whole
  line at a time (a failed write, such as on a full disk, leaves none of its line), and :func:`load_rows` reads
  a CSV back (also one cut short by a killed run).
* :func:`run_label` names a row's kind of run for the tables and figures.
* :func:`save_profiles` writes the profiles of one unit to ``profiles/<scenario>__N<N>.npz``;
  :class:`SavedProfiles` and :func:`figure_unit` read them back for the report's figures.

Nothing here solves a problem or draws a figure.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..errors import InvalidInputError
from ..files import atomic_write
from ..result import Profile

if TYPE_CHECKING:
    from .scenario import Scenario

log = logging.getLogger(__name__)

__all__ = [
    "COLUMNS",
    "FLOAT_COLUMNS",
    "INT_COLUMNS",
    "OK_STATUSES",
    "PARQUET_DIR",
    "PARTIAL_CSV",
    "PARTIAL_DIR",
    "PROFILE_DIR",
    "RESULTS_CSV",
    "RowWriter",
    "SavedProfiles",
    "figure_unit",
    "load_rows",
    "one_line",
    "profile_file",
    "run_label",
    "save_profiles",
    "solved_rows",
    "time_rows",
]

RESULTS_CSV = "results.csv"
#: the same rows in Parquet, partitioned by scenario (``results.parquet/scenario=NAME/…``), when pyarrow is installed
PARQUET_DIR = "results.parquet"
#: the rows of a run in progress; renamed over :data:`RESULTS_CSV` only when the run has finished, so an
#: interrupted re-run leaves the previous run's results untouched (and this file for inspection)
PARTIAL_CSV = "results.csv.partial"
#: the profiles of a run in progress (``run.partial/profiles/``), moved to :data:`PROFILE_DIR` when it has finished
PARTIAL_DIR = "run.partial"
PROFILE_DIR = "profiles"
#: the statuses of a run that returned a profile
OK_STATUSES = ("optimal", "inaccurate")

#: the CSV / DataFrame columns, in order.
COLUMNS = (
    "scenario",
    "robot",
    "path",
    "dof",
    "N",
    "scheme",
    "limits",
    "method",
    "smoother",
    "solver",
    "objective",
    "external",
    "status",
    "feasibility",
    "solver_status",
    "error",
    "duration",
    "gap",
    "torque_jump",
    "torque_rate",
    "grid_violation",
    "continuous_violation",
    "coefficients_time_s",
    "build_time_s",
    "solve_time_s",
    "smoothing_time_s",
    "check_time_s",
    "total_time_s",
    "wall_time_s",
    "iterations",
    "friction_iterations",
    "exchange_rounds",
    "max_jump",
    "objective_value",
    "thermal_energy",
    "profile_key",
    "notes",
    "cvxtopp_version",
)

#: the columns read back as floats (an empty cell is NaN)
FLOAT_COLUMNS = (
    "duration",
    "gap",
    "torque_jump",
    "torque_rate",
    "grid_violation",
    "continuous_violation",
    "coefficients_time_s",
    "build_time_s",
    "solve_time_s",
    "smoothing_time_s",
    "check_time_s",
    "total_time_s",
    "wall_time_s",
    "max_jump",
    "objective_value",
    "thermal_energy",
)
#: the columns read back as integers (an empty cell is −1)
INT_COLUMNS = ("dof", "N", "iterations", "friction_iterations", "exchange_rounds")
#: the columns a CSV must have to be read as results (older runs may lack some of the others)
REQUIRED_COLUMNS = ("scenario", "N", "method", "status")


# ----------------------------------------------------------------------------- rows
def one_line(text: object) -> str:
    """``text`` as one line: every run of whitespace (newlines included) becomes one space."""
    return " ".join(str(text).split())


def run_label(row: pd.Series) -> str:
    """A row's kind of run for tables and figures.

    Parameters
    ----------
    row : pandas.Series
        One row of the results (needs ``method``, ``smoother``, ``solver`` and ``external``).

    Returns
    -------
    str
        The method, then ``{objective}`` unless time (or absent, in older results), `` + smoother`` unless none,
        ``[solver]`` unless Clarabel, and ``(external)`` for a peer.
    """
    text = str(row["method"])
    objective = row.get("objective", "time")
    if isinstance(objective, str) and objective not in ("time", ""):
        text += f" {{{objective}}}"
    if row["smoother"] != "none":
        text += f" + {row['smoother']}"
    if row["solver"] not in ("CLARABEL", "external", ""):
        text += f" [{row['solver']}]"
    return text + (" (external)" if bool(row["external"]) else "")


def solved_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows whose run returned a profile (status in :data:`OK_STATUSES`)."""
    return frame[frame["status"].isin(OK_STATUSES)]


def time_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows that minimise time (``objective`` ``time``, or empty in results written before the column)."""
    if "objective" not in frame.columns:
        return frame
    return frame[frame["objective"].isin(("time", ""))]


# ----------------------------------------------------------------------------- CSV
class RowWriter:
    """Appends rows to a CSV, all or nothing: an interrupted run or a full disk leaves complete lines only.

    Each row is encoded at once and written at the end of the file (``os.pwrite``, repeated while the OS takes
    only part of it), then ``fsync``-ed. When a write or the ``fsync`` fails (a full disk), the file is cut back
    to the rows before it and the ``OSError`` is raised, with the CSV as its ``filename``.

    Parameters
    ----------
    path : Path
        The CSV to create (its folder is created; an existing file is replaced). The header is written at once.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)  # closed in close()
        self._size = 0
        try:
            self._write(list(COLUMNS))
        except BaseException:
            self.close()
            raise

    def _write(self, values: list[object]) -> None:
        self._write_lines([values])

    def write_text(self, text: str) -> None:
        """Append ``text``: whole CSV lines already encoded (rows kept from an interrupted run), in one write."""
        self._write_bytes(text.encode("utf-8"))

    def _write_lines(self, lines: list[list[object]]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(lines)
        self._write_bytes(buf.getvalue().encode("utf-8"))

    def _write_bytes(self, encoded: bytes) -> None:
        data = memoryview(encoded)
        done = 0
        try:
            while done < len(data):
                done += os.pwrite(self._fd, data[done:], self._size + done)
            os.fsync(self._fd)
        except OSError as exc:
            try:
                os.ftruncate(self._fd, self._size)
            except OSError as again:  # pragma: no cover - truncating never needs space
                log.warning("could not cut %s back to its complete rows: %s", self.path, again)
            if exc.filename is None:
                exc.filename = str(self.path)
            raise
        self._size += len(data)

    def write(self, row: dict[str, object]) -> None:
        """Append one row (missing columns are empty)."""
        self._write([_csv_value(row.get(c, "")) for c in COLUMNS])

    def write_rows(self, rows: list[dict[str, object]]) -> None:
        """Append ``rows`` (a unit's) in one write: all of them or, on a failure, none."""
        self._write_lines([[_csv_value(row.get(c, "")) for c in COLUMNS] for row in rows])

    def close(self) -> None:
        """Close the file (again: nothing)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _csv_value(value: object) -> object:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return one_line(value)
    return value


def load_rows(path: str | Path) -> pd.DataFrame:
    """Reload the results of a run: a CSV (also one cut short by a killed run) or a Parquet store.

    Parameters
    ----------
    path : str or Path
        A CSV written by :class:`RowWriter`; a :data:`PARQUET_DIR` folder (:func:`write_parquet`); or a run's
        folder, read from its :data:`PARQUET_DIR` when it has one, else from its :data:`RESULTS_CSV`.

    Returns
    -------
    pandas.DataFrame
        Every column of :data:`COLUMNS` (missing ones empty), typed: :data:`FLOAT_COLUMNS` as floats,
        :data:`INT_COLUMNS` as integers, ``external`` as booleans. A trailing partial line is dropped.
    """
    path = Path(path)
    if path.is_dir() and (path.name == PARQUET_DIR or (path / PARQUET_DIR).is_dir()):
        return _typed(_read_parquet(path if path.name == PARQUET_DIR else path / PARQUET_DIR), path)
    if path.is_dir() and (path / RESULTS_CSV).is_file():
        path = path / RESULTS_CSV
    if path.is_dir():
        raise InvalidInputError("results_csv", str(path), f"is a folder without {RESULTS_CSV} or {PARQUET_DIR}")
    if not path.exists():
        raise InvalidInputError("results_csv", str(path), "file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError("results_csv", str(path), f"unreadable: {exc}") from exc
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    if not text.strip():
        return pd.DataFrame({c: pd.Series(dtype=object) for c in COLUMNS})
    try:
        frame = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InvalidInputError("results_csv", str(path), f"not a results CSV: {one_line(exc)}") from exc
    return _typed(frame, path)


def _read_parquet(folder: Path) -> pd.DataFrame:
    try:
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise InvalidInputError(
            "results_csv", str(folder), "reading Parquet needs pyarrow (pip install pyarrow)"
        ) from exc
    try:
        frame = pq.read_table(folder).to_pandas()
    except (OSError, ValueError) as exc:
        raise InvalidInputError("results_csv", str(folder), f"unreadable Parquet: {one_line(exc)}") from exc
    frame["scenario"] = frame["scenario"].astype(str)  # the partition column comes back as a category
    return frame


def write_parquet(frame: pd.DataFrame, folder: Path) -> Path:
    """Write ``frame`` to ``folder`` (:data:`PARQUET_DIR`) partitioned by scenario, replacing it whole: the new
    store is written beside it and swapped in by two renames. Returns the folder."""
    import shutil
    import tempfile

    folder = Path(folder)
    table = frame[list(COLUMNS)].copy()
    for c in COLUMNS:
        if c not in FLOAT_COLUMNS and c not in INT_COLUMNS and c != "external":
            table[c] = table[c].astype(str)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    old = folder.with_name(f".{folder.name}.old")
    try:
        parts = max(1024, int(table["scenario"].nunique()))  # pyarrow refuses more than 1024 unless told
        table.to_parquet(tmp / "store", partition_cols=["scenario"], index=False, max_partitions=parts)
        shutil.rmtree(old, ignore_errors=True)
        if folder.exists():
            os.replace(folder, old)
        os.replace(tmp / "store", folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return folder


def _typed(frame: pd.DataFrame, path: Path) -> pd.DataFrame:
    """The rows with every column of :data:`COLUMNS`, typed (floats, integers with −1 for empty, booleans)."""
    absent = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if absent:
        raise InvalidInputError(
            "results_csv", str(path), f"not a results CSV written by cvxtopp bench: no column {', '.join(absent)}"
        )
    missing = [c for c in COLUMNS if c not in frame.columns]
    for c in missing:
        frame[c] = ""
    for c in FLOAT_COLUMNS:
        frame[c] = pd.to_numeric(frame[c].replace("", np.nan), errors="coerce").astype(float)
    for c in INT_COLUMNS:
        number = pd.to_numeric(frame[c].replace("", np.nan), errors="coerce")
        frame[c] = number.where(np.isfinite(number) & (number == number.round())).fillna(-1).astype(int)
    frame["external"] = frame["external"].astype(str).str.lower().isin(("true", "1"))
    return frame


# ----------------------------------------------------------------------------- saved profiles
def profile_file(scenario: Scenario, N: int) -> str:
    """The saved profiles of one unit, relative to the output folder: ``profiles/<scenario>__N<N>.npz``."""
    return f"{PROFILE_DIR}/{scenario.name}__N{N}.npz"


def save_profiles(out: Path, rel: str, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``out/rel`` as a compressed ``.npz``, atomically."""

    def write(tmp: Path) -> None:
        np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]  # numpy's stub matches **arrays to allow_pickle

    atomic_write(out / rel, write, suffix=".npz")


class SavedProfiles:
    """Profiles saved by the runner for one unit (``profiles/<scenario>__N<N>.npz``).

    Parameters
    ----------
    folder : Path
        The run's output folder.
    rel : str
        The file, relative to ``folder`` (:func:`profile_file`).
    """

    def __init__(self, folder: Path, rel: str) -> None:
        self.rel = rel
        with np.load(folder / rel) as data:
            self.arrays = {k: data[k] for k in data.files}
        self.s = self.arrays["s"]

    def profile(self, key: str) -> Profile | None:
        """The profile of the row ``key`` (``method|smoother|solver``), or None when it was not saved."""
        b, a = self.arrays.get(f"{key}::b"), self.arrays.get(f"{key}::a")
        if b is None or a is None:
            return None
        return Profile(self.arrays.get(f"{key}::s", self.s), b, a)  # a certified run has its own (refined) grid


def figure_unit(frame: pd.DataFrame, folder: Path) -> tuple[str, int, SavedProfiles] | None:
    """The unit whose profiles the seed-style figures show.

    Parameters
    ----------
    frame : pandas.DataFrame
        The results (:func:`load_rows`).
    folder : Path
        The folder the profiles were saved in (the CSV's folder).

    Returns
    -------
    (str, int, SavedProfiles) or None
        Scenario name, N and the profiles of the circle at the largest N with readable saved profiles (else of
        any path), or None when no profiles were saved.
    """
    keyed = frame[frame["profile_key"].astype(str).str.len() > 0]
    if keyed.empty:
        return None
    keyed = keyed.assign(_circle=keyed["path"] == "circle")
    keyed = keyed.sort_values(["_circle", "N"], ascending=[False, False])
    for _, row in keyed.iterrows():
        rel = str(row["profile_key"]).split("#")[0]
        if (folder / rel).is_file():
            try:
                return str(row["scenario"]), int(row["N"]), SavedProfiles(folder, rel)
            except (OSError, ValueError, KeyError) as exc:
                log.warning("could not read %s: %s", rel, exc)
    return None
