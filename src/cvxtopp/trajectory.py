"""Profile → time-domain samples (t, s, ṡ, s̈, q, q̇, q̈, τ), by exact constant-s̈ integration.

On interval k, s̈ = a_k is constant, so with τ the time since s_k:
ṡ(τ) = ṡ_k + a_k τ and s(τ) = s_k + ṡ_k τ + a_k τ²/2, exactly. Joint quantities follow from the path:
q̇ = q′ṡ, q̈ = q′s̈ + q″ṡ², and the torque is re-evaluated by pinocchio RNEA plus the friction model
(f_c·sign(q̇) + K_v·q̇) — independently of the linear model the formulations use.
"""

from __future__ import annotations

import numbers
import os
import shutil
import stat
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import InvalidInputError

if TYPE_CHECKING:
    from .problem import Problem
    from .result import Profile

__all__ = ["Trajectory", "sample", "atomic_write", "atomic_write_text"]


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


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Time samples; arrays of shape (P,) or (P, n).

    Attributes
    ----------
    t : [s]; s : [path units]; sd : [path units/s]; sdd : [path units/s²]
    q : [rad]; dq : [rad/s]; ddq : [rad/s²]; tau : [N·m] (RNEA + friction)
    """

    t: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray

    @property
    def duration(self) -> float:
        """Final time [s]."""
        return float(self.t[-1])

    def to_csv(self, path: str | Path) -> None:
        """Write ``t,s,sd,sdd,q1..qn,dq1..dqn,ddq1..ddqn,tau1..taun`` atomically."""
        n = self.q.shape[1]
        names = ["t", "s", "sd", "sdd"]
        for prefix in ("q", "dq", "ddq", "tau"):
            names += [f"{prefix}{j + 1}" for j in range(n)]
        table = np.column_stack([self.t, self.s, self.sd, self.sdd, self.q, self.dq, self.ddq, self.tau])
        lines = [",".join(names)]
        lines += [",".join(f"{v:.12g}" for v in row) for row in table]
        try:
            atomic_write_text(path, "\n".join(lines) + "\n")
        except OSError as exc:  # a directory, a read-only place, a full disk: bad output path, not a bug
            raise InvalidInputError("trajectory_csv", str(path), f"cannot be written: {exc}") from exc


def sample(problem: Problem, profile: Profile, dt: float = 1e-3) -> Trajectory:
    """Sample ``profile`` every ``dt`` seconds (the final time T is always included).

    Parameters
    ----------
    problem : Problem
        Supplies the path and the robot.
    profile : Profile
    dt : float
        Sampling period [s], > 0.
    """
    if isinstance(dt, np.ndarray) and dt.ndim == 0:
        dt = dt[()]
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real):
        raise InvalidInputError("dt", dt, f"sampling period must be a real number [s], not {type(dt).__name__}")
    if not (np.isfinite(dt) and dt > 0):
        raise InvalidInputError("dt", dt, "sampling period must be finite and > 0")
    dt = float(dt)
    grid_t = profile.times()
    T = float(grid_t[-1])
    if not np.isfinite(T):
        raise InvalidInputError("profile", "b", "an interval has ṡ = 0 at both ends: infinite duration")
    count = int(np.floor(T / dt + 1e-9))
    if count > 5_000_000:
        raise InvalidInputError("dt", dt, f"would give {float(count):.3g} samples for T={T:.6g} s; use a larger dt")
    t = np.append(np.arange(count + 1) * dt, T) if T - count * dt > 1e-12 else np.arange(count + 1) * dt
    t[-1] = T
    k = np.clip(np.searchsorted(grid_t, t, side="right") - 1, 0, profile.a.shape[0] - 1)
    tau = t - grid_t[k]
    a = profile.a[k]
    sd0 = profile.sd[k]
    sd = np.maximum(sd0 + a * tau, 0.0)
    s = profile.s[k] + sd0 * tau + 0.5 * a * tau**2
    s = np.clip(s, profile.s[0], profile.s[-1])
    s[-1] = profile.s[-1]
    path, robot = problem.path, problem.robot
    q, dqs, ddqs = path.derivatives(s)
    dq = dqs * sd[:, None]
    ddq = dqs * a[:, None] + ddqs * (sd**2)[:, None]
    torque = robot.inverse_dynamics(q, dq, ddq) + robot.friction_torque(dq)
    return Trajectory(t=t, s=s, sd=sd, sdd=a, q=q, dq=dq, ddq=ddq, tau=torque)
