"""Writing the bench's and the report's output folder: checked up front, failures in words, reports staged.

* :func:`check_writable` creates the folder and a probe file in it before any work starts, so that a read-only
  place, a full disk or a parent that is a file is refused at once (an :class:`~cvxtopp.errors.InvalidInputError`
  of the option).
* :func:`output_errors` turns an ``OSError`` while writing into an :class:`~cvxtopp.errors.OutputError` that
  names the option, the folder, the file and what is left unchanged; :func:`os_reason` words the OS's reason.
* :func:`staged_folder` collects files in a temporary folder inside the output folder and moves them into place
  (one rename each) only when every one is written, so a failure leaves the previous files as they were.
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import InvalidInputError, OutputError
from ..files import atomic_write

log = logging.getLogger(__name__)

__all__ = ["STAGE_PREFIX", "check_writable", "os_reason", "output_errors", "staged_folder"]

#: the name prefix of the temporary folders of :func:`staged_folder` (inside the output folder)
STAGE_PREFIX = ".report.partial-"
#: the files written last when a staged folder is moved into place (the README names the others)
_LAST = ("README.md",)


def os_reason(exc: OSError) -> str:
    """The OS's reason for a failed write in words, e.g. ``disk full (No space left on device)``.

    Parameters
    ----------
    exc : OSError
        The error of the write.

    Returns
    -------
    str
        A full disk, a quota and a file-size limit are named as such, followed by the OS's text; any other error
        is the OS's text (``strerror``), or the exception's text when it has none.
    """
    text = exc.strerror or str(exc) or type(exc).__name__
    named = {
        errno.ENOSPC: "disk full",
        errno.EDQUOT: "disk quota exceeded",
        errno.EFBIG: "file too large for the file-size limit",
    }.get(exc.errno or 0)
    return f"{named} ({text})" if named else text


def _file_ancestor(folder: Path) -> Path | None:
    """The nearest existing ancestor of ``folder`` (or ``folder`` itself) that is not a folder, if any."""
    for place in (folder, *folder.parents):
        if os.path.lexists(place):
            return None if place.is_dir() else place
    return None


def check_writable(folder: str | Path, field: str) -> Path:
    """Create ``folder`` (and its parents) and write a probe file in it, which is removed again.

    Parameters
    ----------
    folder : str or Path
        The output folder.
    field : str
        The option that named it (``--out``), for the message.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    InvalidInputError
        When ``folder`` or one of its parents is a file, when it cannot be created, or when a file cannot be
        written in it (a read-only place, a full disk), with the OS's reason.
    """
    folder = Path(folder)
    blocker = _file_ancestor(folder)
    if blocker == folder:
        raise InvalidInputError(field, str(folder), "exists and is not a folder")
    if blocker is not None:
        raise InvalidInputError(field, str(folder), f"cannot be created: {blocker} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(field, str(folder), f"cannot be created: {os_reason(exc)}") from exc
    try:
        fd, name = tempfile.mkstemp(prefix=".cvxtopp-probe-", dir=folder)
        try:
            os.write(fd, b"probe\n")
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(name)
    except OSError as exc:
        raise InvalidInputError(field, str(folder), f"is not writable: {os_reason(exc)}") from exc
    return folder


@contextmanager
def output_errors(field: str, folder: str | Path, unchanged: str) -> Iterator[None]:
    """Turn an ``OSError`` raised inside the block into an :class:`~cvxtopp.errors.OutputError`.

    Parameters
    ----------
    field : str
        The option that named the folder (``--out``).
    folder : str or Path
        The output folder.
    unchanged : str
        What a failure inside the block leaves as it was, e.g. ``the previous results.csv is unchanged``.
    """
    try:
        yield
    except OSError as exc:
        target = exc.filename2 or exc.filename  # a rename names its destination second
        where = f" while writing {target}" if target else ""
        raise OutputError(field, str(folder), f"{os_reason(exc)}{where}; {unchanged}") from exc


@contextmanager
def staged_folder(out: Path) -> Iterator[Path]:
    """A temporary folder inside ``out`` whose files replace those of ``out`` when the block ends without error.

    Each file is moved to the same place relative to ``out`` by one rename, the README last; through a
    symbolic link, or onto a special file, it is copied instead (:func:`~cvxtopp.files.atomic_write`).
    On an error nothing is moved. The temporary folder is removed in both cases.

    Parameters
    ----------
    out : Path
        The folder the files belong in (created when missing).
    """
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out))
    try:
        yield stage
        _move_into(stage, out)
    except OSError as exc:  # name the file by its place in out, not in the temporary folder
        for attr in ("filename", "filename2"):
            name = getattr(exc, attr)
            if isinstance(name, str) and name.startswith(str(stage) + os.sep):
                setattr(exc, attr, str(out / name[len(str(stage)) + 1 :]))
        raise
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _move_into(stage: Path, out: Path) -> None:
    files = [p for p in stage.rglob("*") if p.is_file()]
    files.sort(key=lambda p: (p.relative_to(stage).as_posix() in _LAST, p.relative_to(stage).as_posix()))
    for item in files:
        dest = out / item.relative_to(stage)
        if dest.is_symlink() or (dest.exists() and not stat.S_ISREG(dest.stat().st_mode)):
            _copy(item, dest)
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.replace(item, dest)
        except OSError as exc:
            if exc.errno != errno.EXDEV:  # a sub-folder of out on another file system: copy instead
                raise
            _copy(item, dest)
    log.debug("moved %d report files from %s into %s", len(files), stage, out)


def _copy(item: Path, dest: Path) -> None:
    """Copy ``item`` to ``dest`` atomically, through a link or onto a special file."""

    def write(tmp: Path) -> None:
        shutil.copyfile(item, tmp)

    atomic_write(dest, write, suffix=item.suffix)
