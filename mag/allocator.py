"""Allocator settings for processes that run evaluations (docs/method.md#work-units-and-processes).

An evaluation makes and frees many NumPy temporaries of a few MB (the (pairs, samples, ...) stacks
of one work unit). glibc's malloc serves blocks that large by ``mmap`` until its adaptive threshold
has grown, and returns freed memory at the top of the heap to the system above a small threshold,
so a fresh process touches new pages for every such temporary: page faults take about a tenth of a
UR5 ranking. :func:`tune_allocator` fixes both thresholds, so the temporaries reuse heap memory.

The ``mag`` command and mag's worker processes call it. A program that embeds mag (a planner)
may call it once at start-up; it changes the allocator of the whole process: up to
:data:`TRIM_THRESHOLD` of freed memory stays with the process instead of going back to the system.
"""

from __future__ import annotations

import ctypes
import platform
import sys

MMAP_THRESHOLD = 32 * 2**20
"""Blocks at least this large [bytes] are mapped afresh (glibc M_MMAP_THRESHOLD)."""
TRIM_THRESHOLD = 64 * 2**20
"""Freed memory at the top of the heap beyond this [bytes] goes back to the system (glibc M_TRIM_THRESHOLD)."""

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def _glibc() -> ctypes.CDLL | None:
    """This process's C library when it is glibc (Linux), else None (macOS, Windows, musl)."""
    if not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc":
        return None
    try:
        return ctypes.CDLL(None)
    except OSError:  # pragma: no cover - the running process always has its C library
        return None


def tune_allocator() -> bool:
    """Set glibc malloc's mmap and trim thresholds for this process; False (nothing changed) where the C
    library is not glibc (macOS, Windows, musl)."""
    libc = _glibc()
    if libc is None:
        return False
    mallopt = libc.mallopt
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))


def release_free_memory() -> None:
    """Give the heap's free memory back to the system (glibc ``malloc_trim``; nothing elsewhere)."""
    libc = _glibc()
    if libc is not None:
        libc.malloc_trim(0)


__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "release_free_memory", "tune_allocator"]
