"""The memory a certified solve needs, estimated before anything is allocated, and the refusal of a grid that
would not fit."""

from __future__ import annotations

import os

from .errors import InvalidInputError

__all__ = [
    "MEMORY_BASE",
    "MEMORY_PER_INTERVAL",
    "MEMORY_PER_JOINT",
    "available_memory",
    "check_memory",
    "memory_estimate",
]

#: peak memory of a certified solve, [bytes] = MEMORY_BASE + N·(MEMORY_PER_INTERVAL + MEMORY_PER_JOINT·n), with a
#: margin of 1.5 over the peaks measured for socp and toppra-lp (docs/performance-notes.md)
MEMORY_BASE = 0.5e9
MEMORY_PER_INTERVAL = 1.5 * 5.0e3
MEMORY_PER_JOINT = 1.5 * 0.8e3


def memory_estimate(N: int, dof: int) -> float:
    """Estimated peak memory of a certified solve on N intervals of an n-joint robot [bytes]."""
    return MEMORY_BASE + N * (MEMORY_PER_INTERVAL + MEMORY_PER_JOINT * dof)


def available_memory() -> float:
    """The memory this machine can give now [bytes] (Linux ``MemAvailable``, else the physical memory; inf when
    neither is known)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def check_memory(N: int, dof: int) -> None:
    """Refuse a grid whose solve would not fit in memory, before anything is allocated."""
    need, have = memory_estimate(N, dof), available_memory()
    if need > have:
        largest = int((have - MEMORY_BASE) / (MEMORY_PER_INTERVAL + MEMORY_PER_JOINT * dof))
        raise InvalidInputError(
            "grid",
            N,
            f"a solve on {N} intervals needs about {need / 1e9:.3g} GB, more than the {have / 1e9:.3g} GB available"
            f" (the largest N that fits for {dof} joints is about {max(largest, 0)})",
        )
