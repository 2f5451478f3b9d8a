"""Files written atomically: a temporary file in the same folder, then a rename (docs/errors.md, Output files).

Every file cvxtopp writes (the trajectory exports, the bench's results, figures and report) goes through
:func:`atomic_write` or :func:`atomic_write_text`.
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_text"]


def atomic_write(path: str | Path, write: Callable[[Path], object], suffix: str = "") -> Path:
    """Create ``path`` by ``write(temporary_path)`` in the same folder, then a rename.

    A crash before the rename leaves the old file (if any) untouched and no temporary behind. The file gets
    the usual permissions (0666 less the umask), not mkstemp's 0600. ``suffix`` keeps writers that look at the
    extension (matplotlib, numpy) happy.

    The rename is for regular files only; nothing ``path`` points at is replaced by something else:

    * a symbolic link is written through: its target is replaced atomically, the link stays a link;
    * a special file (a character or block device such as ``/dev/null``, a named pipe) is written to directly
      (opened for writing, no rename; a pipe blocks until it has a reader): the writer fills a temporary file in
      the system's temporary folder, whose bytes are then copied into ``path``. What cannot be opened for
      writing (a socket) raises the ``OSError`` of ``open``.

    Returns the path written (the link's target for a link). An ``OSError`` of ``write`` that names no file (a
    full disk under ``savefig``) is given ``path`` as its ``filename``.
    """
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        _write_special(path, write, suffix)
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is None:  # a writer's failed write names no file: ours
            exc.filename = str(path)
        raise
    return path


def _write_special(path: Path, write: Callable[[Path], object], suffix: str) -> None:
    """Write to a device, pipe or socket in place: the writer fills a private temporary, copied into ``path``."""
    fd, name = tempfile.mkstemp(prefix="cvxtopp.", suffix=suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        with open(tmp, "rb") as src, open(path, "wb") as dst:  # O_TRUNC does nothing to devices and pipes
            shutil.copyfileobj(src, dst)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`)."""
    atomic_write(path, lambda tmp: tmp.write_text(text))
