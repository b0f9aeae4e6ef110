"""One rigid pose type for every pose mag reads: YAML files, CLI options and the Python API."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mag import tolerances as tol
from mag._arrays import readonly
from mag.exceptions import InputFileError, UsageError
from mag.inputs._yaml import as_vector

ORIENTATION_KEYS = ("rpy", "rpy_deg", "quaternion")
"""YAML keys of an orientation: roll-pitch-yaw [rad], roll-pitch-yaw [deg], unit quaternion [x, y, z, w]."""
POSITION_KEYS = ("xyz", "position")
"""YAML keys of a position [m] (synonyms)."""


def rotation_from_quaternion(xyzw: ArrayLike) -> NDArray[np.float64]:
    """(3, 3) rotation of a unit quaternion ``[x, y, z, w]`` (normalised first).

    Raises:
        ValueError: not 4 numbers, or a norm not within 1e-6 of 1.
    """
    q = np.asarray(xyzw, dtype=float).reshape(-1)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > tol.UNIT_QUATERNION:
        raise ValueError(f"got {q.tolist()}; expected a unit quaternion [x, y, z, w]")
    q = q / np.linalg.norm(q)
    return np.asarray(pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix(), dtype=float)


def rotation_from_rpy(rpy: ArrayLike) -> NDArray[np.float64]:
    """(3, 3) rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` of roll-pitch-yaw angles [rad] (URDF convention)."""
    r = np.asarray(rpy, dtype=float).reshape(-1)
    if r.shape != (3,):
        raise ValueError(f"got {r.tolist()}; expected roll, pitch, yaw")
    return np.asarray(pin.rpy.rpyToMatrix(*r), dtype=float)


@dataclass(frozen=True, eq=False)
class Pose:
    """A rigid pose: where a frame is and how it is turned, relative to a parent frame.

    Attributes:
        position: (3,) origin of the frame in the parent frame [m] (read-only).
        rotation: (3, 3) rotation matrix, frame axes in the parent frame (read-only).
    """

    position: NDArray[np.float64]
    rotation: NDArray[np.float64]

    def __post_init__(self) -> None:
        """Check shapes and that the rotation is proper; make arrays read-only."""
        p = np.asarray(self.position, dtype=float)
        R = np.asarray(self.rotation, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"position {p.tolist()}; expected 3 finite numbers in m")
        if (R.shape != (3, 3) or not np.all(np.isfinite(R))
                or not np.allclose(R.T @ R, np.eye(3), atol=tol.ROTATION) or np.linalg.det(R) <= 0):
            raise ValueError("expected a rotation matrix (orthonormal, det +1)")
        object.__setattr__(self, "position", readonly(p))
        object.__setattr__(self, "rotation", readonly(R))

    def __eq__(self, other: object) -> bool:
        """Exact equality of position and rotation."""
        if not isinstance(other, Pose):
            return NotImplemented
        return bool(np.array_equal(self.position, other.position) and np.array_equal(self.rotation, other.rotation))

    __hash__ = None  # type: ignore[assignment]  # holds arrays

    @classmethod
    def identity(cls) -> Pose:
        """The identity pose."""
        return cls(np.zeros(3), np.eye(3))

    @classmethod
    def from_xyz_rpy(cls, xyz: ArrayLike = (0.0, 0.0, 0.0), rpy: ArrayLike = (0.0, 0.0, 0.0)) -> Pose:
        """Position [m] and roll-pitch-yaw [rad] (``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
        return cls(np.asarray(xyz, dtype=float), rotation_from_rpy(rpy))

    @classmethod
    def from_quaternion(cls, xyz: ArrayLike, xyzw: ArrayLike) -> Pose:
        """Position [m] and a unit quaternion ``[x, y, z, w]``."""
        return cls(np.asarray(xyz, dtype=float), rotation_from_quaternion(xyzw))

    @classmethod
    def from_matrix(cls, T: ArrayLike) -> Pose:
        """A (4, 4) homogeneous transform whose last row is [0, 0, 0, 1]."""
        M = np.asarray(T, dtype=float)
        if M.shape != (4, 4) or not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0]):
            raise ValueError("expected a 4x4 homogeneous transform with last row [0, 0, 0, 1]")
        return cls(M[:3, 3], M[:3, :3])

    @classmethod
    def of(cls, value: Pose | pin.SE3 | ArrayLike) -> Pose:
        """A pose from what the API accepts: a Pose, a ``pinocchio.SE3``, a (4, 4) transform, or 3 or 6
        numbers ``x, y, z [m][, roll, pitch, yaw [rad]]``.

        Raises:
            ValueError: anything else.
        """
        if isinstance(value, Pose):
            return value
        if isinstance(value, pin.SE3):
            return cls(np.array(value.translation), np.array(value.rotation))
        a = np.asarray(value, dtype=float)
        if a.shape == (4, 4):
            return cls.from_matrix(a)
        if a.shape == (3,):
            return cls.from_xyz_rpy(a)
        if a.shape == (6,):
            return cls.from_xyz_rpy(a[:3], a[3:])
        raise ValueError(f"got an array of shape {a.shape}; expected a Pose, an SE3, a 4x4 transform or "
                         "x,y,z[,roll,pitch,yaw]")

    def to_se3(self) -> pin.SE3:
        """The Pinocchio placement."""
        return pin.SE3(np.array(self.rotation), np.array(self.position))

    def as_matrix(self) -> NDArray[np.float64]:
        """(4, 4) homogeneous transform."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, self.position
        return T


def read_pose(raw: Any, path: Path, field: str, *, require_position: bool = False) -> Pose:
    """A pose from a YAML mapping, naming the file and field on error.

    Accepted: a position ``xyz`` or ``position`` [m] (default 0 unless ``require_position``) and at
    most one orientation ``rpy`` [rad], ``rpy_deg`` [deg] or ``quaternion`` [x, y, z, w] (default
    identity); or ``matrix``, a 4x4 homogeneous transform, alone.

    Raises:
        InputFileError: not a mapping, unknown or conflicting keys, bad values.
    """
    expected = "a pose {xyz or position: [m], rpy: [rad] or rpy_deg: [deg] or quaternion: [x, y, z, w]}"
    if not isinstance(raw, Mapping):
        raise InputFileError(f"got {raw!r}; expected {expected}", source=path, field=field)
    unknown = sorted(set(raw) - set(POSITION_KEYS) - set(ORIENTATION_KEYS) - {"matrix"})
    if unknown:
        raise InputFileError(f"unknown keys {unknown}; expected {expected}", source=path, field=field)
    if "matrix" in raw:
        if len(raw) > 1:
            raise InputFileError("matrix given with other keys; expected a 4x4 matrix alone", source=path,
                                 field=f"{field}.matrix")
        rows = raw["matrix"]
        if not isinstance(rows, list) or len(rows) != 4:
            raise InputFileError(f"got {rows!r}; expected 4 rows of 4 numbers", source=path, field=f"{field}.matrix")
        M = np.array([as_vector(r, 4, path, f"{field}.matrix[{i}]") for i, r in enumerate(rows)])
        try:
            return Pose.from_matrix(M)
        except ValueError as exc:
            raise InputFileError(str(exc), source=path, field=f"{field}.matrix") from None
    pos_keys = [k for k in POSITION_KEYS if k in raw]
    rot_keys = [k for k in ORIENTATION_KEYS if k in raw]
    if len(pos_keys) > 1 or len(rot_keys) > 1:
        raise InputFileError(f"both {pos_keys + rot_keys} given; expected one position and one orientation",
                             source=path, field=field)
    if not pos_keys and require_position:
        raise InputFileError("missing; expected [x, y, z] in m", source=path, field=f"{field}.position")
    xyz = as_vector(raw[pos_keys[0]], 3, path, f"{field}.{pos_keys[0]}") if pos_keys else np.zeros(3)
    R = np.eye(3)
    if rot_keys:
        key = rot_keys[0]
        where = f"{field}.{key}"
        if key == "quaternion":
            try:
                R = rotation_from_quaternion(as_vector(raw[key], 4, path, where))
            except ValueError:
                raise InputFileError("expected a unit quaternion [x, y, z, w]", source=path, field=where) from None
        else:
            angles = as_vector(raw[key], 3, path, where)
            R = rotation_from_rpy(np.deg2rad(angles) if key == "rpy_deg" else angles)
    return Pose(xyz, R)


def parse_pose_option(text: str | None, option: str) -> Pose | None:
    """A pose from a CLI option ``x,y,z[,roll,pitch,yaw]`` [m, rad]; None when not given.

    Raises:
        UsageError: not 3 or 6 comma-separated numbers.
    """
    if text is None:
        return None
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (3, 6) or not all(np.isfinite(values)):
        raise UsageError(f"got {text!r}; expected 3 or 6 comma-separated numbers (x,y,z [m][,roll,pitch,yaw [rad]])",
                         field=option)
    return Pose.from_xyz_rpy(values[:3], values[3:] if len(values) == 6 else (0.0, 0.0, 0.0))
