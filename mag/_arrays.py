"""Small array helpers shared by the records and the maths (no Pinocchio)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def readonly(a: ArrayLike) -> NDArray[np.float64]:
    """A float copy of ``a`` that cannot be written (frozen dataclasses are only shallowly frozen)."""
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def skew(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., 3, 3) cross-product matrices ``[r]x`` of (..., 3) vectors."""
    out = np.zeros(r.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -r[..., 2], r[..., 1]
    out[..., 1, 0], out[..., 1, 2] = r[..., 2], -r[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -r[..., 1], r[..., 0]
    return out


def max_abs_last(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``max(|x|)`` over the last axis (NaN where any entry is NaN), by pairwise maxima: for the short
    last axes of joint vectors this is several times faster than ``np.max(..., axis=-1)``."""
    a = np.abs(x)
    out = a[..., 0].copy()
    for j in range(1, a.shape[-1]):
        np.maximum(out, a[..., j], out=out)
    return out


def cross_rows(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross products over the last axis of (..., 3) stacks, broadcasting (``np.cross`` without its
    per-call axis shuffling)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
