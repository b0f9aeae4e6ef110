"""Angle helpers (plain numpy)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def wrap_to_pi(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap angles into (-pi, pi] [rad]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)
