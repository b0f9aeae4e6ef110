"""One BLAS thread per work unit.

numpy's OpenBLAS starts one thread per core and hands them mag's small matrix products (the placements and bounds
of a path's samples, a few thousand 4 x 4 products at once); on a work unit that is asked to use one core (``jobs
= 1``, or one of N worker processes) the second thread only waits and wakes: the UR5 box task took about a fifth
longer with it, and N workers ran 2N threads on N cores. :func:`one_blas_thread` limits every BLAS library loaded
in the process (threadpoolctl) while a block runs in the main thread (a worker process's too) and gives back the
caller's setting after it. Blocks in other threads leave the setting alone: it is the process's, and OpenBLAS
(0.3.31) does not take a new count from a thread other than the one that last set it, so a planner evaluating in a
pool of threads keeps its own.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Iterator
from functools import lru_cache
from typing import Any

from threadpoolctl import ThreadpoolController

LATE_BLAS_MODULES = ("scipy.linalg", "scipy.spatial", "scipy.interpolate")
"""Modules mag imports on demand that may load a BLAS of their own (scipy's): a controller is made again once they
are loaded, so that it limits that one too."""

_lock = threading.Lock()
_inside = 0  # units running under the limit
_limiter: Any = None  # threadpoolctl's limiter while _inside > 0


@lru_cache(maxsize=8)
def _controller(loaded: frozenset[str]) -> ThreadpoolController:
    """The BLAS libraries loaded now (``loaded``: which of :data:`LATE_BLAS_MODULES` are; about 2 ms to find)."""
    return ThreadpoolController()


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread, then give back the thread counts there were (in the main thread; in
    another, as they are)."""
    global _inside, _limiter
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with _lock:
        if _inside == 0:
            loaded = frozenset(name for name in LATE_BLAS_MODULES if name in sys.modules)
            _limiter = _controller(loaded).limit(limits=1, user_api="blas")
        _inside += 1
    try:
        yield
    finally:
        with _lock:
            _inside -= 1
            if _inside == 0:
                _limiter.restore_original_limits()
                _limiter = None


def _forked() -> None:
    """A forked child starts with no unit running (the parent's are not its own) and a free lock."""
    global _lock, _inside, _limiter
    _lock, _inside, _limiter = threading.Lock(), 0, None


os.register_at_fork(after_in_child=_forked)

__all__ = ["one_blas_thread"]
