"""Keep the caller's OpenMP thread count across Pinocchio's batched calls.

``pin.rneaInParallel(n, ...)`` sets the calling thread's OpenMP default to ``n`` threads and leaves
it so; mag calls it with one thread per work unit (mag/scoring/series.py). :func:`threads_kept` restores the
previous default through the OpenMP runtime Pinocchio already loaded, so a program that embeds mag
keeps its own setting. Where no OpenMP runtime is loaded (or it is not GNU's), it does nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
from collections.abc import Iterator
from functools import lru_cache


@lru_cache(maxsize=1)
def _runtime() -> ctypes.CDLL | None:
    """The GNU OpenMP runtime this process has loaded (dlopen returns the loaded instance), or None."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            paths = {line.split()[-1] for line in maps if "libgomp" in line and "/" in line}
    except OSError:
        return None
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
            lib.omp_get_max_threads.restype = ctypes.c_int
            lib.omp_set_num_threads.argtypes = [ctypes.c_int]
            return lib
        except (OSError, AttributeError):
            continue
    return None


@contextlib.contextmanager
def threads_kept() -> Iterator[None]:
    """Run the block, then give this thread back the OpenMP default thread count it had before."""
    lib = _runtime()
    before = lib.omp_get_max_threads() if lib is not None else None
    try:
        yield
    finally:
        if lib is not None and before is not None:
            lib.omp_set_num_threads(before)


__all__ = ["threads_kept"]
