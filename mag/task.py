"""Manipulation tasks: the object COM pose path, its time samples, and gravity."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag import tolerances as tol
from mag._arrays import readonly
from mag._yaml import as_choice, as_float, as_vector, load_yaml_mapping, require
from mag.data import resolve
from mag.exceptions import InputFileError
from mag.pose import Pose, read_pose
from mag.space import TaskSpace

__all__ = ["ObjectTrajectory", "Task", "TaskSpace", "load_task"]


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
    """A point-to-point move of the object COM pose (docs/method.md#the-task).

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
        if not np.isfinite(self.duration) or self.duration <= 0:
            raise InputFileError(f"got {self.duration!r}; expected a positive duration in s", source=where,
                                 field="duration")
        if int(self.samples) != self.samples or self.samples < 2:
            raise InputFileError(f"got {self.samples!r}; expected an integer >= 2", source=where, field="samples")
        for name in ("R0", "R1"):
            R = np.asarray(getattr(self, name), dtype=float)
            if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=tol.ROTATION) or np.linalg.det(R) < 0:
                raise InputFileError("expected a rotation matrix", source=where, field=name)
        if self.space is TaskSpace.PLANAR:
            for name, p in (("start.position", self.p0), ("end.position", self.p1)):
                if abs(p[2]) > tol.PLANAR:
                    raise InputFileError(f"z = {p[2]}; expected 0 for a planar task", source=where, field=name)
            for name, R in (("start.rpy_deg", self.R0), ("end.rpy_deg", self.R1)):
                if abs(R[2, 2] - 1.0) > tol.PLANAR:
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


def load_task(path: str | Path) -> Task:
    """Read a task YAML file (see ``tasks/paper_line.yaml``).

    Raises:
        InputFileError: the file is missing or malformed, or a field has a bad value.
    """
    path = resolve(path)
    data = load_yaml_mapping(path)
    space = as_choice(data.get("space", "spatial"), TaskSpace, path, "space")
    start: Pose = read_pose(require(data, "start", path, "a pose {position, rpy_deg}"), path, "start",
                            require_position=True)
    end: Pose = read_pose(require(data, "end", path, "a pose {position, rpy_deg}"), path, "end",
                          require_position=True)
    samples_raw = require(data, "samples", path, "an integer >= 2")
    if isinstance(samples_raw, bool) or not isinstance(samples_raw, int):
        raise InputFileError(f"got {samples_raw!r}; expected an integer >= 2", source=path, field="samples")
    return Task(
        name=str(data.get("name", path.stem)),
        space=space,
        p0=start.position,
        p1=end.position,
        R0=start.rotation,
        R1=end.rotation,
        duration=as_float(require(data, "duration", path, "a positive duration in s"), path, "duration"),
        samples=samples_raw,
        gravity=as_vector(require(data, "gravity", path, "[gx, gy, gz] in m/s^2"), 3, path, "gravity"),
        source=path,
    )
