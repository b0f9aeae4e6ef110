"""Joint axes of revolute joints, in their own frames (read from Pinocchio's joint models)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def joint_axis(joint) -> NDArray[np.float64] | None:  # noqa: ANN001 - Pinocchio JointModel
    """Unit axis of a revolute joint in its own frame, or None for any other joint kind."""
    kind = joint.shortname()
    for prefix in ("JointModelRUB", "JointModelR"):
        if kind.startswith(prefix) and kind[len(prefix):] in _AXES:
            return _AXES[kind[len(prefix):]]
    if kind in ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned"):
        axis = np.asarray(joint.extract().axis, dtype=float)
        return axis / np.linalg.norm(axis)
    return None


__all__ = ["joint_axis"]
