"""Angle helpers (plain numpy): wrapping into (-pi, pi] and continuous joint paths."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_to_pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped into (-pi, pi] [rad] (pi stays pi, -pi becomes pi), elementwise."""
    a = np.asarray(angle, dtype=np.float64)
    return np.asarray(np.pi - np.mod(np.pi - a, 2.0 * np.pi), dtype=np.float64)


def continuous_path(angles: ArrayLike) -> NDArray[np.float64]:
    """The first sample wrapped into (-pi, pi], later samples unwrapped from it.

    See ``docs/method.md#joint-paths-and-limits``.

    Args:
        angles: ([C,] K, n) joint angles [rad], time on the second-to-last axis.
    """
    unwrapped = np.unwrap(np.asarray(angles, dtype=np.float64), axis=-2)
    first = unwrapped[..., :1, :]
    return np.asarray(unwrapped + (wrap_to_pi(first) - first), dtype=np.float64)


def into_limits(angles: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped into (-pi, pi], then moved by whole turns into [lower, upper] where they fall
    outside it (a turn up when below, down when above) [rad]; infinite limits leave them wrapped."""
    a = wrap_to_pi(angles)
    lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    turn = 2.0 * np.pi
    with np.errstate(invalid="ignore"):
        up = a + turn * np.ceil((lo - a) / turn)
        down = a - turn * np.ceil((a - hi) / turn)
    return np.asarray(np.where(a < lo, up, np.where(a > hi, down, a)), dtype=np.float64)
