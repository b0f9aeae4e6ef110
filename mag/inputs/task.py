"""Manipulation tasks: the object COM pose path, its time samples, and gravity.

A :class:`Task` is either a :class:`LineTask` (point-to-point move with quintic timing, spec
section 4) or a :class:`SampledTask` (a planner's own samples, :meth:`Task.from_samples`).
"""

from __future__ import annotations

import abc
import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

import mag.inputs.trajectory as tr
from mag import tolerances as tol
from mag._arrays import readonly
from mag.exceptions import InputFileError, UsageError
from mag.inputs._yaml import as_choice, as_float, as_vector, load_yaml_mapping, require
from mag.inputs.data import resolve_data
from mag.inputs.environment import Obstacle, load_environment
from mag.inputs.pose import Pose, read_pose
from mag.inputs.schemas import MAX_DURATION, MIN_DURATION, validate
from mag.inputs.space import TaskSpace
from mag.inputs.trajectory import _error, read_trajectory_csv, read_trajectory_npz, resample, waypoint_poses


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


class _TaskMeta(abc.ABCMeta):
    """Makes ``Task(name=..., p0=..., ...)`` build a :class:`LineTask` (the form older code uses)."""

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        """``Task(...)`` with the line fields is ``LineTask(...)``; subclasses construct as usual."""
        if cls is Task:
            return LineTask(*args, **kwargs)
        return super().__call__(*args, **kwargs)


class Task(metaclass=_TaskMeta):
    """A manipulation task: what the evaluator needs of one (docs/method.md#the-task).

    Every task has ``name``, ``space`` (:class:`TaskSpace`), ``gravity`` ((3,) world [m/s^2]),
    ``source`` (the file it came from, or None), ``environment`` (the obstacles fixed in the world,
    :class:`~mag.inputs.environment.Obstacle`, world frame [m]; ``()``: none) and :meth:`sample`, the
    object COM path at its K samples. ``Task(name=..., p0=..., ...)`` builds a :class:`LineTask`; :meth:`from_samples`
    builds a :class:`SampledTask` from a planner's trajectory.
    """

    name: str
    space: TaskSpace
    gravity: NDArray[np.float64]
    source: Path | None
    environment: tuple[Obstacle, ...]

    @abc.abstractmethod
    def sample(self) -> ObjectTrajectory:
        """The object COM pose, velocity and acceleration at the task's K samples (world frame)."""

    @abc.abstractmethod
    def at_times(self, t: NDArray[np.float64]) -> ObjectTrajectory:
        """The object COM path at any times ``t`` [s] from the first to the last sample (world frame):
        what the peak check evaluates between samples (docs/method.md#between-samples)."""

    @classmethod
    def from_samples(
        cls,
        t: Any,
        poses: Any,
        twists: Any = None,
        accels: Any = None,
        *,
        gravity: Any,
        space: TaskSpace | str = "spatial",
        name: str = "samples",
        source: Path | None = None,
    ) -> SampledTask:
        """A task through a planner's samples of the object COM pose (evaluated at those samples).

        Args:
            t: (K,) strictly increasing sample times [s], K >= 4.
            poses: Object COM frame in the world at each sample: (K, 4, 4) homogeneous transforms,
                a sequence of K ``pinocchio.SE3``, or (K, 7) rows ``x, y, z, qx, qy, qz, qw``
                (position [m], unit quaternion).
            twists: (K, 6) world-aligned ``vx, vy, vz, wx, wy, wz``: COM velocity [m/s] and angular
                velocity [rad/s]. None: from not-a-knot cubic splines (scipy's ``CubicSpline``) of
                the positions and of the unit quaternions (:class:`mag.inputs.trajectory.PoseSpline`).
            accels: (K, 6) their time derivatives [m/s^2, rad/s^2]. None: the splines' second
                derivatives, or, when ``twists`` are given, the derivative of a cubic spline
                through them.
            gravity: (3,) gravity in the world frame [m/s^2].
            space: ``"spatial"`` or ``"planar"`` (then z = 0, rotations about +z only).
            name: Task name.
            source: The file the samples came from (for error messages).

        Raises:
            MagError: fewer than 4 samples, times not strictly increasing, a pose that is not a rigid
                transform (det R != 1 or R not orthonormal, to 1e-6), or an array of the wrong shape.
        """

        where = source if source is not None else name
        tk = tr.check_times(t, where)
        p, R = tr.poses_to_arrays(poses, where)
        K = len(tk)
        if len(p) != K:
            raise tr._error(where, "poses", f"{len(p)} poses for {K} times; expected one pose per time")
        tw, ac, fitted, spline = _sample_rates(tk, p, R, twists, accels, where)
        try:
            space_v = TaskSpace(space)
        except ValueError:
            raise tr._error(where, "space", f"got {space!r}; expected 'spatial' or 'planar'") from None
        try:
            g = np.array(gravity, dtype=float)
        except (TypeError, ValueError):
            g = np.full(1, np.nan)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise tr._error(where, "gravity", f"got {gravity!r}; expected (3,) finite gravity in m/s^2")
        path = ObjectTrajectory(t=readonly(tk), p=readonly(p), R=readonly(R), v=readonly(tw[:, :3]),
                                omega=readonly(tw[:, 3:]), a=readonly(ac[:, :3]), alpha=readonly(ac[:, 3:]))
        between = spline if spline is not None and fitted == ("twists", "accels") else \
            tr.QuinticHermitePath(tk, p, R, tw, ac)
        return SampledTask(name=name, space=space_v, path=path, gravity=g, source=source, fitted=fitted,
                           between=between)


TWIST_MISMATCH = 0.25
"""Given twists that differ from the poses' own motion (:class:`mag.inputs.trajectory.PoseSpline` of the poses) at a
sample inside the path by more than this fraction of the path's largest speed get a note (:func:`twist_note`)."""


def twist_note(tk: NDArray[np.float64], p: NDArray[np.float64], R: NDArray[np.float64], tw: NDArray[np.float64]
               ) -> str | None:
    """A note when the given (K, 6) world-aligned twists ``tw`` do not match the motion of the (K, 3) positions
    ``p`` [m] and (K, 3, 3) orientations ``R`` at the times ``tk`` [s] (a twist in the body frame, in deg/s, or of
    another path): at a sample inside the path (the ends are the splines' least accurate), the COM velocity
    [m/s] or the angular velocity [rad/s] differs from the poses' splines by more than :data:`TWIST_MISMATCH` of
    the larger of the two paths' top speeds. None when they match, or for fewer than 6 samples (too coarse to
    tell). The twists are used as given either way."""
    K = len(tk)
    if K < 6:
        return None
    fit = tr.PoseSpline(tk, p, R).rates(tk)[0]
    parts = []
    for lo, what, unit in ((0, "velocity", "m/s"), (3, "angular velocity", "rad/s")):
        given, moved = tw[:, lo:lo + 3], fit[:, lo:lo + 3]
        err = np.linalg.norm(given[1:-1] - moved[1:-1], axis=1)
        top = max(float(np.linalg.norm(moved, axis=1).max()), float(np.linalg.norm(given, axis=1).max()))
        if err.max() > TWIST_MISMATCH * top + 1e-9:
            k = int(np.argmax(err)) + 1
            parts.append(f"{what} by {err.max():.3g} {unit} at t = {tk[k]:.4g} s (the poses move at "
                         f"{np.linalg.norm(moved[k]):.3g} {unit} there, the twist says {np.linalg.norm(given[k]):.3g})")
    if not parts:
        return None
    return ("the given twists do not match the poses' motion: " + "; ".join(parts) + "; expected world-aligned "
            "vx, vy, vz [m/s] and wx, wy, wz [rad/s] of the COM (they are used as given)")


def _sample_rates(tk: NDArray[np.float64], p: NDArray[np.float64], R: NDArray[np.float64], twists: Any, accels: Any,
                  where: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[str, ...], tr.PoseSpline | None]:
    """(K, 6) twists and accelerations of :meth:`Task.from_samples`: the given ones (checked), else fitted
    (splines of the poses, or the derivative of the given twists); the names of those fitted; and the pose
    spline when one was fitted (None otherwise)."""

    fitted: list[str] = []
    K = len(tk)
    spline = None
    if twists is None:
        spline = tr.PoseSpline(tk, p, R)
        tw, ac = spline.rates(tk)
        fitted.append("twists")
        if accels is None:
            fitted.append("accels")
    else:
        tw = tr.check_rates(twists, K, where, "twists")
        if accels is None:
            ac = tr.differentiate(tk, tw)
            fitted.append("accels")
    if accels is not None:
        ac = tr.check_rates(accels, K, where, "accels")
    return tw, ac, tuple(fitted), spline


@dataclass(frozen=True)
class LineTask(Task):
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
        source: File the task was read from, or None.
        environment: Obstacles fixed in the world (world frame, m); given as anything
            :func:`~mag.inputs.environment.load_environment` takes, stored as a checked tuple.
        notes: One-line remarks passed on to the evaluation's notes (the loader's: an end orientation given
            more than half a turn from the start's, which the line turns the short way).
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
    environment: tuple[Obstacle, ...] = ()
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        """Check the values and make arrays read-only."""
        where = self.source or self.name
        object.__setattr__(self, "environment", load_environment(self.environment, where=self.source))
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
            if R.shape != (3, 3) or not np.all(np.isfinite(R)) \
                    or not np.allclose(R.T @ R, np.eye(3), atol=tol.ROTATION) or np.linalg.det(R) < 0:
                raise InputFileError("expected a rotation matrix", source=where, field=name)
        if self.space is TaskSpace.PLANAR:
            for name, p in (("start.position", self.p0), ("end.position", self.p1)):
                if abs(p[2]) > tol.PLANAR:
                    raise InputFileError(f"z = {p[2]}; expected 0 for a planar task", source=where, field=name)
            for name, R in (("start.rpy_deg", self.R0), ("end.rpy_deg", self.R1)):
                if abs(R[2, 2] - 1.0) > tol.PLANAR:
                    raise InputFileError("expected a rotation about +z only for a planar task", source=where,
                                         field=name)
        _check_line_samples(self, where)
        for name in ("p0", "p1", "R0", "R1", "gravity"):
            object.__setattr__(self, name, readonly(getattr(self, name)))

    def sample(self) -> ObjectTrajectory:
        """The K samples of the COM path with velocities and accelerations (analytic, no differences)."""
        return self.at_times(np.linspace(0.0, self.duration, int(self.samples)))

    def at_times(self, t: NDArray[np.float64]) -> ObjectTrajectory:
        """The COM path at any times ``t`` in [0, T] [s] (used to check peaks between samples)."""
        T = self.duration
        t = np.asarray(t, dtype=float)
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


def _check_line_samples(task: LineTask, where: str | Path) -> None:
    """Refuse 2 samples of a line that moves: the quintic timing is at rest at both ends (zero velocity and
    acceleration), so the two samples say nothing of the motion (its D and P would be those of an arm at rest)
    and no joint path could be checked between them (docs/method.md#peaks-between-samples).

    Raises:
        InputFileError: ``samples`` is 2 and the start and end poses differ.
    """
    moves = np.max(np.abs(task.p1 - task.p0)) > tol.PLANAR or np.max(np.abs(task.R1 - task.R0)) > tol.PLANAR
    if int(task.samples) == 2 and moves:
        raise InputFileError("got 2, the start and the end, where a line task is at rest (quintic timing); expected "
                             "at least 3 samples for a task that moves (K uniform samples on [0, T], both ends "
                             "included)", source=where, field="samples")


PLANAR_TOLERANCE = 1e-9
"""Largest out-of-plane value (z [m], tilt, vz, wx, wy and their rates) of a planar sampled task."""


@dataclass(frozen=True)
class SampledTask(Task):
    """A task given by samples of the object COM trajectory (see :meth:`Task.from_samples`).

    Attributes:
        name: Task name.
        space: Task space (planar or spatial).
        path: The K samples: times [s], COM poses in the world, world-aligned twists and accelerations.
        gravity: (3,) gravity in the world frame [m/s^2].
        source: File the samples came from, or None.
        fitted: Which of ``"twists"``, ``"accels"`` were fitted by splines rather than given.
        between: The path between the samples (docs/method.md#between-samples): the spline mag fitted
            (poses only, or waypoints), else the quintic Hermite through the samples' poses, twists
            and accelerations. None: the quintic Hermite.
        environment: Obstacles fixed in the world (world frame, m); given as anything
            :func:`~mag.inputs.environment.load_environment` takes, stored as a checked tuple.
    """

    name: str
    space: TaskSpace
    path: ObjectTrajectory
    gravity: NDArray[np.float64]
    source: Path | None = None
    fitted: tuple[str, ...] = ()
    between: tr.PathInterpolant | None = dataclasses.field(default=None, compare=False, repr=False)
    environment: tuple[Obstacle, ...] = ()

    def __post_init__(self) -> None:
        """Check the planar constraints and the environment, and make gravity read-only."""
        where = self.source or self.name
        object.__setattr__(self, "environment", load_environment(self.environment, where=self.source))
        if self.space is TaskSpace.PLANAR:
            P = self.path
            checks = (("poses.z", P.p[:, 2]), ("poses.rotation", P.R[:, 2, 2] - 1.0), ("twists.vz", P.v[:, 2]),
                      ("twists.wx,wy", P.omega[:, :2]), ("accels.az", P.a[:, 2]),
                      ("accels.alphax,alphay", P.alpha[:, :2]))
            for field_name, values in checks:
                worst = float(np.max(np.abs(values)))
                if worst > PLANAR_TOLERANCE:

                    raise _error(where, field_name, f"out-of-plane value {worst:.3g}; expected 0 for a planar task "
                                 "(x-y plane, rotations about +z)")
        object.__setattr__(self, "gravity", readonly(self.gravity))
        if self.between is None:
            P = self.path
            object.__setattr__(self, "between", tr.QuinticHermitePath(P.t, P.p, P.R, np.hstack([P.v, P.omega]),
                                                                      np.hstack([P.a, P.alpha])))

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return self.path.duration

    @property
    def samples(self) -> int:
        """Number of samples K."""
        return len(self.path.t)

    @functools.cached_property
    def notes(self) -> tuple[str, ...]:
        """One-line remarks on the samples, passed on to the evaluation's notes: given twists that do not match
        the poses (:func:`twist_note`; none when the twists were fitted)."""
        if "twists" in self.fitted:
            return ()
        P = self.path
        note = twist_note(P.t, P.p, P.R, np.column_stack([P.v, P.omega]))
        return () if note is None else (f"{self.source or self.name}: twists: {note}",)

    def sample(self) -> ObjectTrajectory:
        """The samples as given (twists and accelerations given or spline-fitted, see ``fitted``)."""
        return self.path

    def at_times(self, t: NDArray[np.float64]) -> ObjectTrajectory:
        """The path at times ``t`` [s] in [t_0, t_K-1] (``between``; at a sample it is that sample's values).

        Raises:
            UsageError: a time outside the sampled interval or not finite.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        t0, t1 = float(self.path.t[0]), float(self.path.t[-1])
        slack = 1e-12 * max(1.0, abs(t0), abs(t1))
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(t < t0 - slack) or np.any(t > t1 + slack):
            raise UsageError(f"times outside [{t0:g}, {t1:g}] s; expected (M,) times within the samples",
                             source=self.source or self.name, field="t")
        assert self.between is not None  # set in __post_init__
        at = self.between.evaluate(np.clip(t, t0, t1))
        return ObjectTrajectory(t=readonly(t), p=readonly(at.p), R=readonly(at.R), v=readonly(at.twists[:, :3]),
                                omega=readonly(at.twists[:, 3:]), a=readonly(at.accels[:, :3]),
                                alpha=readonly(at.accels[:, 3:]))


DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
"""Gravity [m/s^2] of a bare trajectory file (CSV, or NPZ without ``gravity``): world z up."""

DEFAULT_WAYPOINT_SAMPLES = 101
"""K of a ``waypoints:`` task without ``samples:``."""


def _samples(data: dict[str, Any], path: Path, default: int | None, minimum: int) -> int:
    raw = data.get("samples", default) if default is not None else require(data, "samples", path,
                                                                             f"an integer >= {minimum}")
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < minimum:
        raise InputFileError(f"got {raw!r}; expected an integer >= {minimum}", source=path, field="samples")
    return raw


def load_trajectory_file(path: str | Path, *, gravity: Any = None, space: TaskSpace | str | None = None,
                         name: str | None = None) -> SampledTask:
    """A :class:`SampledTask` from a trajectory CSV or ``.npz`` file (evaluated at its samples).

    CSV header ``t,x,y,z,qx,qy,qz,qw[,vx,vy,vz,wx,wy,wz[,ax,ay,az,alphax,alphay,alphaz]]`` [s, m,
    unit quaternion, m/s, rad/s, m/s^2, rad/s^2]; NPZ arrays ``t`` (K,), ``poses`` ((K, 4, 4) or
    (K, 7)), optional ``twists``, ``accels`` (K, 6), ``gravity`` (3,) and ``space``. Poses are the
    object COM in the world; rates are world-aligned; missing rates are spline-fitted
    (:meth:`Task.from_samples`).

    Args:
        path: The ``.csv`` or ``.npz`` file.
        gravity: (3,) world gravity [m/s^2]; default: the NPZ's ``gravity``, else (0, 0, -9.81).
        space: ``spatial`` or ``planar``; default: the NPZ's ``space``, else spatial.
        name: Task name (default: the file stem).

    Raises:
        InputFileError: unreadable file, bad header or arrays, or a bad trajectory.
    """

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        arrays: dict[str, Any] = read_trajectory_csv(path)
    elif suffix == ".npz":
        arrays = read_trajectory_npz(path)
    else:
        raise InputFileError(f"suffix {path.suffix!r}; expected a trajectory .csv or .npz", source=path)
    if gravity is None:
        gravity = arrays.get("gravity", DEFAULT_GRAVITY)
    if space is None:
        space = str(arrays["space"]) if "space" in arrays else "spatial"
    return Task.from_samples(arrays["t"], arrays["poses"], arrays.get("twists"), arrays.get("accels"),
                             gravity=gravity, space=space, name=name or path.stem, source=path)


def load_task(path: Task | str | Path) -> Task:
    """Read a task: a task YAML, a trajectory CSV/NPZ, a bundled name (``"paper_line"``) or a Task.

    A task YAML has ``name``, ``space`` (planar or spatial), ``gravity`` [m/s^2] and one of
    (see ``tasks/``):

    - ``start``/``end`` poses ``{position [m], rpy_deg}``, ``duration`` [s], ``samples``: a
      :class:`LineTask` (quintic timing);
    - ``waypoints``: a list of at least 4 ``{t [s], position [m], rpy_deg}`` (or ``quaternion``),
      interpolated by splines (:mod:`mag.inputs.trajectory`) and sampled uniformly ``samples`` times
      (default 101) from the first to the last waypoint;
    - ``trajectory: FILE``: a CSV or NPZ of samples (path relative to the YAML), see
      :func:`load_trajectory_file`.

    and optionally ``environment``: the obstacles fixed in the world (mesh files relative to the YAML),
    see :mod:`mag.inputs.environment`; the task's ``environment``.

    Raises:
        InputFileError: the file is missing or malformed, or a field has a bad value.
    """

    if isinstance(path, Task):
        return path
    path = resolve_data(path, "tasks")
    if path.suffix.lower() in (".csv", ".npz"):
        return load_trajectory_file(path)
    data = load_yaml_mapping(path)
    validate("task", data, path)
    kinds = [k for k in ("start", "waypoints", "trajectory") if k in data]
    if len(kinds) != 1:
        raise InputFileError(f"has {', '.join(kinds) or 'none'}; expected exactly one of start/end (a line), "
                             "waypoints or trajectory", source=path)
    space = as_choice(data.get("space", "spatial"), TaskSpace, path, "space")
    name = str(data.get("name", path.stem))
    gravity = as_vector(require(data, "gravity", path, "[gx, gy, gz] in m/s^2"), 3, path, "gravity")
    environment = load_environment(data.get("environment"), base_dir=path.parent, where=path)
    if kinds[0] == "waypoints":
        task: Task = _waypoint_task(data, path, space, name, gravity)
    elif kinds[0] == "trajectory":
        file = data["trajectory"]
        if not isinstance(file, str) or not file.strip():
            raise InputFileError(f"got {file!r}; expected a .csv or .npz file path", source=path, field="trajectory")
        target = Path(file) if Path(file).is_absolute() else path.parent / file
        task = load_trajectory_file(target, gravity=gravity, space=space, name=name)
    else:
        task = _line_task(data, path, space, name, gravity)
    if environment and isinstance(task, (LineTask, SampledTask)):
        task = dataclasses.replace(task, environment=environment)
    return task


def _waypoint_task(data: dict[str, Any], path: Path, space: TaskSpace, name: str,
                   gravity: NDArray[np.float64]) -> Task:
    """A task YAML's ``waypoints``: splines sampled uniformly ``samples`` times (rates from the splines)."""

    tw, pw, Rw = waypoint_poses(data["waypoints"], path)
    K = _samples(data, path, DEFAULT_WAYPOINT_SAMPLES, 4)
    tk, at, spline = resample(tw, pw, Rw, K)
    poses = np.zeros((K, 4, 4))
    poses[:, :3, :3], poses[:, :3, 3], poses[:, 3, 3] = at.R, at.p, 1.0
    task = Task.from_samples(tk, poses, at.twists, at.accels, gravity=gravity, space=space, name=name, source=path)
    return dataclasses.replace(task, fitted=("twists", "accels"), between=spline)


def _long_turn(data: dict[str, Any], path: Path, R0: NDArray[np.float64], R1: NDArray[np.float64]) -> tuple[str, ...]:
    """A note when a line task's end angles differ from its start's by more than half a turn in one of them (each
    pose's ``rpy_deg`` or ``rpy``; a pose without an orientation is at zero angles; a quaternion has none): the line
    turns along the shortest rotation between the two orientations (docs/method.md#the-task), so ``yaw: 270`` is a
    turn of 90 degrees the other way and ``720`` none."""
    angles = [_rpy_degrees(data.get(end)) for end in ("start", "end")]
    a, b = angles
    if a is None or b is None or not any(isinstance(data.get(e), dict) and ({"rpy", "rpy_deg"} & set(data[e]))
                                         for e in ("start", "end")):
        return ()
    delta = b - a
    if np.max(np.abs(delta)) <= 180.0 + 1e-9:
        return ()
    turn = abs(round(float(np.degrees(np.linalg.norm(pin.log3(np.asarray(R0).T @ np.asarray(R1))))), 6))
    i = int(np.argmax(np.abs(delta)))
    return (f"{path}: the end's angles differ from the start's by {abs(float(delta[i])):.6g} deg in "
            f"{('roll', 'pitch', 'yaw')[i]}: a line turns the shortest way between its two orientations, "
            f"{turn:.4g} deg in all; a longer turn needs waypoints",)


def _rpy_degrees(pose: object) -> NDArray[np.float64] | None:
    """A task pose's roll, pitch, yaw [deg] as given (``rpy_deg``, or ``rpy`` [rad]); zeros without an orientation;
    None for a quaternion (or an entry that is not a mapping of three angles)."""
    if not isinstance(pose, dict):
        return None
    for key, to_deg in (("rpy_deg", 1.0), ("rpy", 180.0 / np.pi)):
        if key in pose:
            v = np.asarray(pose[key], dtype=float).reshape(-1) * to_deg
            return v if v.shape == (3,) else None
    return None if "quaternion" in pose else np.zeros(3)


def _line_task(data: dict[str, Any], path: Path, space: TaskSpace, name: str, gravity: NDArray[np.float64]) -> Task:
    """A task YAML's ``start``/``end`` poses, ``duration`` and ``samples``: a :class:`LineTask`."""
    start: Pose = read_pose(require(data, "start", path, "a pose {position, rpy_deg}"), path, "start",
                            require_position=True)
    end: Pose = read_pose(require(data, "end", path, "a pose {position, rpy_deg}"), path, "end",
                          require_position=True)
    p0, R0, p1, R1 = start.position, start.rotation, end.position, end.rotation
    return LineTask(
        notes=_long_turn(data, path, R0, R1),
        name=name,
        space=space,
        p0=p0,
        p1=p1,
        R0=R0,
        R1=R1,
        duration=as_float(require(data, "duration", path, "a positive duration in s"), path, "duration"),
        samples=_samples(data, path, None, 2),
        gravity=gravity,
        source=path,
    )
