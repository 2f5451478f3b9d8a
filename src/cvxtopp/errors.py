"""One exception hierarchy for everything cvxtopp raises on purpose.

Every exception carries the data that explains it, and its message names the offending field or grid point.

    CvxtoppError
    ├── InvalidInputError   bad user input (field, value)
    ├── InfeasibleError     no admissible time law (grid index, s, binding joint)
    └── SolverError         a solver ended in a status that is not a result (method, solver, stage, status)
"""

from __future__ import annotations

from typing import Any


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
        where = f" at stage {self.stage}" if self.stage >= 0 else ""
        extra = f": {detail}" if detail else ""
        super().__init__(f"method={method} solver={solver}{where} ended with status {status!r}{extra}")
