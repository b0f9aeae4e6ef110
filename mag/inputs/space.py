"""Task spaces: which rows of the world-aligned 6D twist a task constrains (plain maths, no records)."""

from __future__ import annotations

import enum


class TaskSpace(str, enum.Enum):
    """Rows of the world-aligned 6D EE twist the task constrains (docs/method.md#frames-and-units)."""

    PLANAR = "planar"
    """(vx, vy, wz): the x-y plane, rotations about +z."""
    SPATIAL = "spatial"
    """All six rows (vx, vy, vz, wx, wy, wz)."""

    @property
    def rows(self) -> tuple[int, ...]:
        """Indices of the constrained rows in Pinocchio's [linear; angular] ordering."""
        return (0, 1, 5) if self is TaskSpace.PLANAR else (0, 1, 2, 3, 4, 5)
