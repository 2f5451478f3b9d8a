"""The terminal side of the ``cvxtopp`` command: standard output that fails as one error line, SIGTERM as an
exception, and error messages worded with the command's options.

* :class:`GuardedStdout` turns a failed write to standard output (a closed pipe, a full disk) into
  :class:`StdoutFailed`, which the command reports in one line;
* :func:`on_sigterm_raise` makes SIGTERM raise :class:`Terminated`, so that every ``finally`` runs (the bench ends
  its workers);
* :func:`in_flag_terms` words an :class:`~cvxtopp.errors.InvalidInputError` about a field that a ``cvxtopp
  solve`` option sets with that option and the value as typed (:data:`FLAG_OF`).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
from typing import NoReturn, TextIO

from .errors import CvxtoppError, InvalidInputError

__all__ = [
    "FLAG_OF",
    "GuardedStdout",
    "StdoutFailed",
    "Terminated",
    "in_flag_terms",
    "on_sigterm_raise",
    "silence_stdout",
]


class StdoutFailed(Exception):
    """Writing to standard output failed (a closed pipe, a full disk): an output problem, not a bug."""

    def __init__(self, error: OSError) -> None:
        self.error = error
        super().__init__(str(error))


class GuardedStdout:
    """Standard output whose write and flush failures raise :class:`StdoutFailed` (everything else delegated)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except OSError as exc:
            raise StdoutFailed(exc) from exc

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            raise StdoutFailed(exc) from exc

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream, name)


def silence_stdout(stream: TextIO) -> None:
    """After a failed write: point the process's stdout at /dev/null, so that the interpreter's final flush of
    what is still buffered neither fails again nor changes the exit code."""
    if stream is not sys.__stdout__:
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # no file descriptor behind it: nothing will be flushed to it either
        pass


class Terminated(BaseException):
    """SIGTERM arrived. A BaseException like KeyboardInterrupt, so that no ``except Exception`` (a failed run
    becomes a row in the bench) swallows it and every ``finally`` runs: the bench ends its workers."""


def _raise_terminated(signum: int, frame: object) -> NoReturn:
    raise Terminated(signum)


def on_sigterm_raise() -> object:
    """Make SIGTERM raise :class:`Terminated` in the main thread; returns the old handler (None: unchanged)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    try:
        return signal.signal(signal.SIGTERM, _raise_terminated)
    except (ValueError, OSError):  # signals unavailable here
        return None


#: the library's name of a field → the option of ``cvxtopp solve`` that sets it (its ``args`` attribute is the
#: option's name with ``_`` for ``-``); the limits (True) also name the library's field, since the option's value
#: is not the value refused
FLAG_OF = {
    "max_jump": ("--max-jump", False),
    "objective": ("--objective", False),
    "jerk_limits": ("--jerk-limit", True),
    "dt": ("--dt", False),
    "trajectory_csv": ("--trajectory-csv", False),
    "trajectory_json": ("--trajectory-json", False),
    "grid": ("--grid", False),
    "scheme": ("--scheme", False),
    "sd_start": ("--sd-start", False),
    "sd_end": ("--sd-end", False),
    "coulomb": ("--coulomb", True),
    "viscous": ("--viscous", True),
    "velocity_limits": ("--vel-limit", True),
    "acceleration_limits": ("--acc-limit", True),
    "method": ("--method", False),
    "solver": ("--solver", False),
    "smoother": ("--smooth", False),
}


def in_flag_terms(exc: CvxtoppError, args: argparse.Namespace) -> str:
    """The error's message, with a field that a ``cvxtopp solve`` option sets named by that option and shown with
    the value as the user typed it (``--vel-limit='-1'``, not ``velocity_limits=array([-1., -1.])``)."""
    if not (isinstance(exc, InvalidInputError) and args.command == "solve"):
        return str(exc)
    mapped = FLAG_OF.get(exc.field)
    typed_ee = re.fullmatch(r"constraints\[(\d+)\].*", exc.field)
    if typed_ee and int(typed_ee.group(1)) < len(getattr(args, "ee_speed", None) or ()):  # --ee-speed FRAME=V
        item = args.ee_speed[int(typed_ee.group(1))]
        return str(InvalidInputError("--ee-speed", item, exc.reason.replace(f"{exc.field}=", "--ee-speed ")))
    if exc.field == "torque_limits":  # set by --torque-limit, scaled by --torque-scale
        if getattr(args, "torque_limit", None) is not None:
            mapped = ("--torque-limit", True)
        elif getattr(args, "torque_scale", 1.0) != 1.0:
            mapped = ("--torque-scale", True)
    if mapped is None:
        return str(exc)
    flag, name_api = mapped
    reason = exc.reason.replace(f"{exc.field}=", f"{flag} ") + (f" (API: {exc.field})" if name_api else "")
    typed = getattr(args, flag[2:].replace("-", "_"), None)
    shown = exc.value if typed is None else typed
    if shown is None:
        return f"{flag}: {reason}"
    return str(InvalidInputError(flag, shown, reason))
