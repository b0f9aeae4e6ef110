"""One BLAS thread per work unit.

numpy's OpenBLAS starts one thread per core and hands them mag's small matrix products (the placements and bounds
of a path's samples, a few thousand 4 x 4 products at once); on a work unit that is asked to use one core (``jobs
= 1``, or one of N worker processes) the second thread only waits and wakes: the UR5 box task took about a fifth
longer with it, and N workers ran 2N threads on N cores. :func:`one_blas_thread` limits every BLAS library loaded
in the process (threadpoolctl) for the duration of a block and gives back the caller's setting after it.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from functools import lru_cache

from threadpoolctl import ThreadpoolController

LATE_BLAS_MODULES = ("scipy.linalg", "scipy.spatial", "scipy.interpolate")
"""Modules mag imports on demand that may load a BLAS of their own (scipy's): a controller is made again once they
are loaded, so that it limits that one too."""


@lru_cache(maxsize=8)
def _controller(loaded: frozenset[str]) -> ThreadpoolController:
    """The BLAS libraries loaded now (``loaded``: which of :data:`LATE_BLAS_MODULES` are; about 2 ms to find)."""
    return ThreadpoolController()


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread, then give back the thread counts there were."""
    loaded = frozenset(name for name in LATE_BLAS_MODULES if name in sys.modules)
    with _controller(loaded).limit(limits=1, user_api="blas"):
        yield


__all__ = ["one_blas_thread"]
