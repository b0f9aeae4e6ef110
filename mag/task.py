"""Manipulation tasks: the object COM pose path, its time samples, and gravity."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag._arrays import readonly
from mag._yaml import as_choice, as_float, as_vector, load_yaml_mapping, require
from mag.data import resolve
from mag.exceptions import InputFileError


class TaskSpace(str, enum.Enum):
    """Rows of the world-aligned 6D EE twist the task constrains."""

    PLANAR = "planar"
    """(vx, vy, wz): the x-y plane, rotations about +z."""
    SPATIAL = "spatial"
    """All six rows (vx, vy, vz, wx, wy, wz)."""

    @property
    def rows(self) -> tuple[int, ...]:
        """Indices of the constrained rows in Pinocchio's [linear; angular] ordering."""
        return (0, 1, 5) if self is TaskSpace.PLANAR else (0, 1, 2, 3, 4, 5)


@dataclass(frozen=True)
class ObjectTrajectory:
    """The object COM pose and its derivatives at K time samples, world frame.

    Attributes:
        t: (K,) sample times in [s].
        p: (K, 3) COM position [m].
        R: (K, 3, 3) object orientation.
        v: (K, 3) COM linear velocity [m/s].
        omega: (K, 3) angular velocity [rad/s].
        a: (K, 3) COM linear acceleration [m/s^2].
        alpha: (K, 3) angular acceleration [rad/s^2].
    """

    t: NDArray[np.float64]
    p: NDArray[np.float64]
    R: NDArray[np.float64]
    v: NDArray[np.float64]
    omega: NDArray[np.float64]
    a: NDArray[np.float64]
    alpha: NDArray[np.float64]

    @property
    def duration(self) -> float:
        """T in [s]."""
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class Task:
    """A point-to-point move of the object COM pose (spec sections 4 and 9).

    Position ``p0 + s (p1 - p0)``, orientation ``R0 exp(s log(R0^T R1))``, with the quintic
    time scaling ``s = 10 u^3 - 15 u^4 + 6 u^5``, ``u = t / T``.

    Attributes:
        name: Task name.
        space: Task space (planar or spatial).
        p0, p1: (3,) start and end COM positions, world, [m].
        R0, R1: (3, 3) start and end object orientations, world.
        duration: T in [s].
        samples: K >= 2 uniform samples on [0, T], both ends included.
        gravity: (3,) gravity in the world frame [m/s^2].
    """

    name: str
    space: TaskSpace
    p0: NDArray[np.float64]
    p1: NDArray[np.float64]
    R0: NDArray[np.float64]
    R1: NDArray[np.float64]
    duration: float
    samples: int
    gravity: NDArray[np.float64]
    source: Path | None = None

    def __post_init__(self) -> None:
        """Check the values and make arrays read-only."""
        where = self.source or self.name
        for name in ("p0", "p1", "gravity"):
            try:
                v = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                v = np.full(1, np.nan)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise InputFileError(f"got {np.array2string(v.ravel()[:6])}; expected 3 finite numbers", source=where,
                                     field=name)
            object.__setattr__(self, name, v)
        if isinstance(self.samples, bool) or not isinstance(self.samples, (int, np.integer)):
            raise InputFileError(f"got {self.samples!r}; expected an integer >= 2", source=where, field="samples")
        if not isinstance(self.duration, (int, float, np.floating, np.integer)) or isinstance(self.duration, bool):
            raise InputFileError(f"got {self.duration!r}; expected a positive duration in s", source=where,
                                 field="duration")
        if not isinstance(self.space, TaskSpace):
            raise InputFileError(f"got {self.space!r}; expected a TaskSpace", source=where, field="space")
        from mag.schemas import MAX_DURATION, MIN_DURATION

        if not np.isfinite(self.duration) or not MIN_DURATION <= self.duration <= MAX_DURATION:
            raise InputFileError(f"got {self.duration!r}; expected a duration in s in [{MIN_DURATION:g}, "
                                 f"{MAX_DURATION:g}]", source=where, field="duration")
        if int(self.samples) != self.samples or self.samples < 2:
            raise InputFileError(f"got {self.samples!r}; expected an integer >= 2", source=where, field="samples")
        for name in ("R0", "R1"):
            try:
                R = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                R = np.zeros(1)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                    or np.linalg.det(R) < 0:
                raise InputFileError("expected a rotation matrix", source=where, field=name)
        if self.space is TaskSpace.PLANAR:
            for name, p in (("start.position", self.p0), ("end.position", self.p1)):
                if abs(p[2]) > 1e-12:
                    raise InputFileError(f"z = {p[2]}; expected 0 for a planar task", source=where, field=name)
            for name, R in (("start.rpy_deg", self.R0), ("end.rpy_deg", self.R1)):
                if abs(R[2, 2] - 1.0) > 1e-12:
                    raise InputFileError("expected a rotation about +z only for a planar task", source=where,
                                         field=name)
        for name in ("p0", "p1", "R0", "R1", "gravity"):
            object.__setattr__(self, name, readonly(getattr(self, name)))

    def sample(self) -> ObjectTrajectory:
        """The K samples of the COM path with velocities and accelerations (analytic, no differences)."""
        T = self.duration
        t = np.linspace(0.0, T, int(self.samples))
        u = t / T
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        sd = (30 * u**2 - 60 * u**3 + 30 * u**4) / T
        sdd = (60 * u - 180 * u**2 + 120 * u**3) / T**2
        dp = self.p1 - self.p0
        w_body = pin.log3(self.R0.T @ self.R1)
        w_world = self.R0 @ w_body
        R = np.array([self.R0 @ pin.exp3(si * w_body) for si in s])
        return ObjectTrajectory(
            t=readonly(t),
            p=readonly(self.p0 + s[:, None] * dp),
            R=readonly(R),
            v=readonly(sd[:, None] * dp),
            omega=readonly(sd[:, None] * w_world),
            a=readonly(sdd[:, None] * dp),
            alpha=readonly(sdd[:, None] * w_world),
        )


def _pose(data: object, path: Path, field: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if not isinstance(data, dict):
        raise InputFileError("expected a mapping with position and rpy_deg", source=path, field=field)
    p = as_vector(require(data, "position", path, f"{field}.position: [x, y, z] in m"), 3, path, f"{field}.position")
    if "quaternion" in data:
        qv = as_vector(data["quaternion"], 4, path, f"{field}.quaternion")
        if abs(np.linalg.norm(qv) - 1.0) > 1e-6:
            raise InputFileError("expected a unit quaternion [x, y, z, w]", source=path, field=f"{field}.quaternion")
        R = pin.Quaternion(qv[3], qv[0], qv[1], qv[2]).toRotationMatrix()
    else:
        rpy = as_vector(data.get("rpy_deg", [0.0, 0.0, 0.0]), 3, path, f"{field}.rpy_deg")
        R = pin.rpy.rpyToMatrix(*np.deg2rad(rpy))
    return p, np.asarray(R)


def load_task(path: str | Path) -> Task:
    """Read a task YAML file (see ``tasks/paper_line.yaml``).

    Raises:
        InputFileError: the file is missing or malformed, or a field has a bad value.
    """
    from mag.schemas import validate

    path = resolve(path)
    data = load_yaml_mapping(path)
    validate("task", data, path)
    space = as_choice(data.get("space", "spatial"), TaskSpace, path, "space")
    p0, R0 = _pose(require(data, "start", path, "a pose {position, rpy_deg}"), path, "start")
    p1, R1 = _pose(require(data, "end", path, "a pose {position, rpy_deg}"), path, "end")
    samples_raw = require(data, "samples", path, "an integer >= 2")
    if isinstance(samples_raw, bool) or not isinstance(samples_raw, int):
        raise InputFileError(f"got {samples_raw!r}; expected an integer >= 2", source=path, field="samples")
    return Task(
        name=str(data.get("name", path.stem)),
        space=space,
        p0=p0,
        p1=p1,
        R0=R0,
        R1=R1,
        duration=as_float(require(data, "duration", path, "a positive duration in s"), path, "duration"),
        samples=samples_raw,
        gravity=as_vector(require(data, "gravity", path, "[gx, gy, gz] in m/s^2"), 3, path, "gravity"),
        source=path,
    )
