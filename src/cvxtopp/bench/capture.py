"""The library's warnings during a benchmark run: collected for the report instead of printed over the progress bar.

:class:`WarningLog` counts each distinct message once; :func:`capture` routes the ``cvxtopp`` loggers' warnings
into one while a block runs (a throw-away one for the warm-up, whose solves are not the user's).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

__all__ = ["WarningLog", "capture"]


class WarningLog(logging.Handler):
    """A logging handler that keeps each distinct warning message once, with how often it was seen."""

    def __init__(self) -> None:
        super().__init__(level=logging.WARNING)
        self.counts: dict[str, int] = {}
        self.unit = ""  # the benchmark unit the messages come from, as their prefix

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno >= logging.ERROR:  # errors still reach the terminal, through the root's handlers
            logging.getLogger().handle(record)
        else:
            self.add([f"{self.unit + ': ' if self.unit else ''}{record.name}: {record.getMessage()}"])

    def add(self, messages: Iterable[str]) -> None:
        """Count ``messages`` (one occurrence each)."""
        for message in messages:
            self.counts[message] = self.counts.get(message, 0) + 1

    def lines(self) -> list[str]:
        """One line per distinct message, in the order first seen, with its count when it repeats."""
        return [m if n == 1 else f"{m} ({n}×)" for m, n in self.counts.items()]

    def messages(self) -> list[str]:
        """Every occurrence, in order of first appearance (to pass to another process's log)."""
        return [m for m, n in self.counts.items() for _ in range(n)]


@contextmanager
def capture(sink: WarningLog | None = None, *, unit: str = "") -> Iterator[WarningLog]:
    """Route the ``cvxtopp`` loggers' warnings into ``sink`` (a new :class:`WarningLog` when ``None``), each
    prefixed by ``unit``, while the block runs; nothing of them reaches the terminal. Errors are still printed."""
    sink = WarningLog() if sink is None else sink
    logger = logging.getLogger("cvxtopp")
    saved = logger.propagate, sink.unit
    sink.unit = unit
    logger.addHandler(sink)
    logger.propagate = False
    try:
        yield sink
    finally:
        logger.propagate, sink.unit = saved
        logger.removeHandler(sink)
