"""Where the browser view's camera starts: looking at the arm and the object, the task's up axis up.

Pure geometry (NumPy): a pinhole camera placed so that every given point is inside a fraction of the frame.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FOV = np.radians(45.0)
"""Vertical field of view [rad] of the browser camera."""
ASPECT = 1.6
"""Width over height the framing assumes (a 1280 x 800 window)."""
FILL = 0.85
"""Fraction of the frame's height the scene fills; of its width, ``FILL * SIDE_FREE``."""
SIDE_FREE = 0.72
"""Part of the frame's width left free by the side panel (viser's panel floats over the right)."""
ELEVATION = np.radians(22.0)
"""How far above the horizontal [rad] the camera looks down on a spatial scene."""
AZIMUTH = np.radians(40.0)
"""How far [rad] the camera turns about the up axis from straight in front of the arm's reach."""


class Framing(NamedTuple):
    """A camera start: ``position`` and ``look_at`` [m] in the world, ``up`` (unit), ``fov`` [rad] (vertical)."""

    position: NDArray[np.float64]
    look_at: NDArray[np.float64]
    up: NDArray[np.float64]
    fov: float


def up_axis(gravity: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """The task's up axis: against gravity (unit), +z when there is none."""
    g = np.zeros(3) if gravity is None else np.asarray(gravity, dtype=float)
    n = float(np.linalg.norm(g))
    return -g / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])


def _unit(v: NDArray[np.float64], fallback: NDArray[np.float64]) -> NDArray[np.float64]:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else fallback


def view_direction(up: NDArray[np.float64], reach: NDArray[np.float64], plane_normal: NDArray[np.float64] | None
                   ) -> NDArray[np.float64]:
    """Unit vector from the scene's centre towards the camera.

    A planar task is seen nearly face on (along its plane's normal, turned 15 degrees about the up axis); a
    spatial one from in front of the arm's reach (``reach``: from the base towards the object [m]), turned by
    :data:`AZIMUTH` about the up axis and raised by :data:`ELEVATION`.
    """
    any_side = _unit(np.cross(up, [1.0, 0.0, 0.0]), _unit(np.cross(up, [0.0, 1.0, 0.0]), np.array([0.0, 1.0, 0.0])))
    if plane_normal is not None:
        front, tilt, turn = _unit(plane_normal - up * float(plane_normal @ up), any_side), 0.0, np.radians(15.0)
    else:
        front, tilt, turn = _unit(reach - up * float(reach @ up), np.cross(any_side, up)), ELEVATION, AZIMUTH
    side = np.cross(up, front)
    horizontal = np.cos(turn) * front + np.sin(turn) * side
    return np.cos(tilt) * horizontal + np.sin(tilt) * up


def frame_points(points: NDArray[np.float64], up: NDArray[np.float64], towards_camera: NDArray[np.float64],
                 fov: float = FOV) -> Framing:
    """The camera that looks along ``-towards_camera`` at the centre of ``points`` ((N, 3) [m]) from the nearest
    distance at which each point is inside :data:`FILL` of the frame's height and ``FILL * SIDE_FREE`` of its
    width (a pinhole camera, frame :data:`ASPECT` wide)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = (pts.max(axis=0) + pts.min(axis=0)) / 2
    back = _unit(towards_camera, np.array([1.0, 0.0, 0.0]))
    right = _unit(np.cross(up, back), np.array([1.0, 0.0, 0.0]))
    cam_up = np.cross(back, right)
    rel = pts - centre
    x, y, z = rel @ right, rel @ cam_up, rel @ back
    tan_v = np.tan(fov / 2) * FILL
    tan_h = np.tan(fov / 2) * ASPECT * FILL * SIDE_FREE
    distance = float(max(np.max(z + np.abs(y) / tan_v), np.max(z + np.abs(x) / tan_h), 0.05))
    return Framing(centre + distance * back, centre, up, float(fov))
