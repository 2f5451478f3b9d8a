"""One exception hierarchy for everything cvxtopp raises on purpose.

Every exception carries the data that explains it, and its message names the offending field or grid point.

    CvxtoppError
    ├── InvalidInputError   bad user input (field, value)
    ├── InfeasibleError     no admissible time law (grid index, s, binding joint)
    ├── SolverError         a solver ended in a status that is not a result (method, solver, stage, status)
    └── OutputError         an output could not be written: a full disk, a read-only place (field, value, reason)
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np


class CvxtoppError(Exception):
    """Base class of every error cvxtopp raises on purpose."""


class InvalidInputError(CvxtoppError, ValueError):
    """Bad input: the message names the field and the offending value.

    Parameters
    ----------
    field : str
        Name of the offending argument, option or file.
    value : Any
        The offending value (shortened in the message when long).
    reason : str
        What is wrong with it.
    """

    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        text = repr(value)
        if len(text) > 80:
            text = text[:77] + "..."
        super().__init__(f"{field}={text}: {reason}")


class InfeasibleError(CvxtoppError):
    """No admissible time law exists on this grid.

    Parameters
    ----------
    message : str
        What became empty.
    index : int
        First grid index where the feasible set is empty (-1 when unknown).
    s : float
        Path coordinate of that grid point (nan when unknown).
    joint : int
        Index of the binding joint (-1 when unknown).
    """

    def __init__(self, message: str, index: int = -1, s: float = float("nan"), joint: int = -1) -> None:
        self.index = int(index)
        self.s = float(s)
        self.joint = int(joint)
        where = []
        if self.index >= 0:
            where.append(f"grid index {self.index}")
        if self.s == self.s:  # not nan
            where.append(f"s={self.s:.6g}")
        if self.joint >= 0:
            where.append(f"joint {self.joint + 1}")
        super().__init__(message + (f" (at {', '.join(where)})" if where else ""))


class SolverError(CvxtoppError):
    """A solver ended in a status that is not a usable result.

    Parameters
    ----------
    method : str
        Formulation name, e.g. ``"socp"``.
    solver : str
        Solver name, e.g. ``"CLARABEL"``.
    status : str
        The solver's own status string.
    stage : int
        Stage index for per-stage methods (-1 for whole-problem solves).
    detail : str
        Optional extra explanation.
    """

    def __init__(self, method: str, solver: str, status: str, stage: int = -1, detail: str = "") -> None:
        self.method = method
        self.solver = solver
        self.status = status
        self.stage = int(stage)
        self.detail = detail
        where = f" at stage {self.stage}" if self.stage >= 0 else ""
        extra = f": {detail}" if detail else ""
        super().__init__(f"method={method} solver={solver}{where} ended with status {status!r}{extra}")


class OutputError(CvxtoppError):
    """An output could not be written (a full disk, a read-only place): the message names the option and the
    folder, then the OS's reason, the file and what was left unchanged.

    Parameters
    ----------
    field : str
        The option that named the output, e.g. ``"--out"``.
    value : Any
        The folder or file it named.
    reason : str
        What failed, e.g. ``disk full (No space left on device) writing reports/results.csv.partial; …``.
    """

    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}={str(value)!r}: {reason}")


# ---------------------------------------------------------------------- argument checks of the entry points


def real(field: str, value: object, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite real float: not a bool, string, None, sequence or complex number.

    ``positive`` requires > 0, ``nonnegative`` requires >= 0.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InvalidInputError(field, value, f"must be a real number, not {type(value).__name__}")
    out = float(value)
    if not np.isfinite(out):
        raise InvalidInputError(field, value, "must be finite")
    if positive and not out > 0:
        raise InvalidInputError(field, value, "must be > 0")
    if nonnegative and not out >= 0:
        raise InvalidInputError(field, value, "must be >= 0")
    return out


def integer(field: str, value: object, *, minimum: int | None = None) -> int:
    """``value`` as an int (an int or numpy integer, not a bool), at least ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(field, value, f"must be an integer, not {type(value).__name__}")
    if minimum is not None and value < minimum:
        raise InvalidInputError(field, value, f"must be an integer >= {minimum}")
    return int(value)


def real_array(field: str, value: object, noun: str = "an array of real numbers") -> np.ndarray:
    """``value`` as a float array of real numbers: no strings, None, bools, complex numbers or ragged lists."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise InvalidInputError(field, value, f"must be {noun}") from exc
    if raw.dtype.kind not in "iuf":
        raise InvalidInputError(field, value, f"must be {noun}, got dtype {raw.dtype}")
    return raw.astype(float)
