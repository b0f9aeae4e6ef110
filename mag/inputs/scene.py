"""Scenes: several arms holding one object along one task (docs/method.md#cooperating-arms), read from YAML."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mag.exceptions import InputFileError, MagError, TaskError
from mag.inputs._yaml import as_choice, as_float, as_vector, load_yaml_mapping, require
from mag.inputs.candidates import Candidate, as_candidates, default_candidates, read_candidate_points_or_poses
from mag.inputs.data import data_root, resolve
from mag.inputs.environment import Obstacle, load_environment, merge_environments
from mag.inputs.gripper import default_rolls, finger_depth
from mag.inputs.objects import GraspObject, load_object
from mag.inputs.pose import read_pose, rotation_from_rpy
from mag.inputs.robot import IKKind, Robot, RobotOptions, load_robot_by_name_or_path, option_key
from mag.inputs.schemas import validate
from mag.inputs.space import TaskSpace
from mag.inputs.task import Task, load_task
from mag.inputs.weights import Weights, parse_weights
from mag.options import LcOption


class LoadSharing(str, enum.Enum):
    """How the object's load is split between the arms."""

    EQUAL = "equal"
    """Each arm carries 1/n of the object's mass and inertia, fused to its last link (the paper)."""
    MIN_NORM = "min-norm"
    """The object wrench is distributed by the pseudo-inverse of G (no internal force)."""


@dataclass(frozen=True)
class Arm:
    """One arm of a scene.

    Attributes:
        name: Unique arm name.
        robot: The loaded robot (base placed in the world).
        R_g: (3, 3) EE orientation relative to the object at the grasp (identity, or an approach angle).
    """

    name: str
    robot: Robot
    R_g: NDArray[np.float64]


@dataclass(frozen=True)
class Scene:
    """Arms, object, task, candidates, weights and load-sharing model of a cooperative evaluation.

    ``environment`` holds the scene's own obstacles (world frame, m; the scene YAML's ``environment:``,
    mesh files relative to it); the task's stay in ``task.environment``, and :attr:`obstacles` gives the
    two together. Names are unique across both (checked on construction).
    """

    name: str
    arms: tuple[Arm, ...]
    object: GraspObject
    task: Task
    candidates: tuple[Candidate, ...]
    weights: Weights
    load_sharing: LoadSharing
    lc: LcOption = 1.0
    min_distance: float = 0.0
    max_tuples: int | None = None
    prefilter: bool = False
    source: Path | None = None
    environment: tuple[Obstacle, ...] = ()
    default_candidates: tuple[Candidate, ...] | None = field(default=None, repr=False, compare=False)
    """The default grid the scene file asked for (``candidates: {pitch: m}``). While :attr:`candidates` is that
    very tuple, :func:`mag.evaluate_scene` moves each tool point to the middle of its chord along the arms'
    closing axis, when their grippers open and agree on it (docs/method.md#the-gripper); candidates put in its
    place are taken as given."""

    def __post_init__(self) -> None:
        """Check the scene's obstacles (:func:`~mag.inputs.environment.load_environment`; stored as a tuple) and
        that their names differ from the task's.

        Raises:
            InputFileError: from a scene file (``source``); UsageError: from the API.
        """
        own = load_environment(self.environment, where=self.source)
        task_env = tuple(getattr(self.task, "environment", ()))
        also = f"the task's environment ({self.task.source})" if getattr(self.task, "source", None) else \
            "the task's environment"
        merge_environments(task_env, own, self.source, also=also)
        object.__setattr__(self, "environment", own)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """Every obstacle of the scene's world: the task's environment, then the scene's own (world frame, m)."""
        return tuple(getattr(self.task, "environment", ())) + self.environment


def _path(value: Any, scene: Path, field: str, what: str) -> Path:
    """The file a scene's ``field`` names: next to the scene first, then from the working directory, then in mag's
    data (also as seen from its scenes/ folder: a copy of a bundled scene keeps its ``../objects/...``)."""
    if not isinstance(value, str):
        raise InputFileError(f"got {value!r}; expected {what}", source=scene, field=field)
    p = Path(value)
    tries = [p] if p.is_absolute() else [scene.parent / p, p, data_root() / p, data_root() / "scenes" / p]
    for path in tries:
        if path.exists():
            return path
    raise InputFileError(f"{value}: file not found next to the scene or in mag's data; expected {what}", source=scene,
                         field=field)


def load_scene(path: str | Path) -> Scene:
    """Read a scene YAML (see ``scenes/*.yaml`` and ``scenes/README.md``).

    An optional ``environment:`` lists the scene's own obstacles (:mod:`mag.inputs.environment`; mesh
    files relative to the scene YAML), in the world besides its task's (names unique across both).

    Raises:
        InputFileError: missing or malformed file, no arms, duplicate arm names, bad fields, an obstacle
            name also in the task's environment.
        MagError: any problem of the robot, object or task files it names.
    """

    path = resolve(path)
    data = load_yaml_mapping(path)
    validate("scene", data, path)
    arms_raw = data.get("arms")
    if not isinstance(arms_raw, list) or not arms_raw:
        raise InputFileError("no arms; expected a list of at least one arm {name, robot, base}", source=path,
                             field="arms")
    what = {"object": "an object YAML path", "task": "a task YAML path"}
    obj_path, task_path = (_path(require(data, key, path, kind), path, key, kind) for key, kind in what.items())
    obj, task = load_object(obj_path), load_task(task_path)
    arms = _load_arms(arms_raw, path)
    _check_arms_fit_the_task(arms, task, path)
    cand_raw = data.get("candidates", {})
    candidates = _scene_candidates(cand_raw, path, obj, task, arms)
    sharing = as_choice(data.get("load_sharing", "equal"), LoadSharing, path, "load_sharing")
    try:
        weights = parse_weights(data.get("weights", "default"))
    except Exception as exc:  # UsageError: re-raise naming the file
        raise InputFileError(str(exc), source=path) from None
    lc_raw = data.get("lc", 1.0)
    lc: LcOption = "unit" if lc_raw == "unit" else as_float(lc_raw, path, "lc")
    max_tuples = data.get("max_tuples")
    return Scene(
        name=str(data.get("name", path.stem)),
        arms=arms,
        object=obj,
        task=task,
        candidates=candidates,
        default_candidates=candidates if isinstance(cand_raw, dict) else None,
        weights=weights,
        load_sharing=sharing,
        lc=lc,
        min_distance=as_float(data.get("min_distance", 0.0), path, "min_distance"),
        max_tuples=None if max_tuples is None else int(as_float(max_tuples, path, "max_tuples")),
        prefilter=bool(data.get("prefilter", False)),
        source=path,
        environment=load_environment(data.get("environment"), base_dir=path.parent, where=path),
    )


def _check_arms_fit_the_task(arms: tuple[Arm, ...], task: Task, path: Path) -> None:
    """Refuse, naming the scene file, the arm and the task file, an arm that cannot follow the task at all:
    fewer joints than the task's rows, or a planar arm (sidecar ``task_space: planar``) with a spatial task
    or with a base that turns its plane out of the world x-y plane.

    Raises:
        TaskError: one of those, ``source`` the scene file and ``field`` the arm entry.
    """
    rows = len(task.space.rows)
    file = str(task.source) if task.source is not None else task.name
    kind = "" if task.source is None or task.source.suffix.lower() not in (".csv", ".npz") else \
        " (a trajectory file without a space is spatial; use a task YAML with trajectory: and space: planar)"
    for i, arm in enumerate(arms):
        label, robot = f"arm {arm.name!r} ({arm.robot.name})", arm.robot
        if robot.nv < rows:
            raise TaskError(f"{label} has {robot.nv} joints but the task {file} is {task.space.value}{kind}, with "
                            f"{rows} task-space rows; expected an arm with at least {rows} joints", source=path,
                            field=f"arms[{i}]")
        planar = robot.task_space is TaskSpace.PLANAR
        if planar and task.space is TaskSpace.SPATIAL:
            raise TaskError(f"{label} works in the x-y plane but the task {file} is spatial{kind}; expected a planar "
                            "task", source=path, field=f"arms[{i}]")
        if planar and abs(abs(float(robot.base_in_world.rotation[2, 2])) - 1.0) > 1e-9:
            raise TaskError(f"{label}: the base turns the arm's plane out of the world x-y plane; expected a base "
                            "rotated about z (or flipped, z down)", source=path, field=f"arms[{i}].base")


def _load_arms(arms_raw: list[Any], path: Path) -> tuple[Arm, ...]:
    """The scene's arms, in file order; names default to ``arm1``, ``arm2``, ... and must be unique."""
    names: list[str] = []
    arms = []
    for i, raw in enumerate(arms_raw):
        field = f"arms[{i}]"
        if not isinstance(raw, dict):
            raise InputFileError("expected a mapping {name, robot, base, ...}", source=path, field=field)
        name = str(raw.get("name", f"arm{i + 1}"))
        if name in names:
            raise InputFileError(f"duplicate arm name {name!r}; expected unique names", source=path,
                                 field=f"{field}.name")
        names.append(name)
        arms.append(_load_arm(raw, name, path, field))
    return tuple(arms)


ARM_ROBOT_KEYS = ("ee_frame", "locked_joints", "mount", "ik")
"""An arm entry's keys that are robot options: errors in them are the scene file's."""


def _load_arm(raw: dict[str, Any], name: str, path: Path, field: str) -> Arm:
    """One arm entry: robot (a path next to the scene, or a name) with its tool, base and locks, and grasp_rpy."""
    spec = require(raw, "robot", path, "a URDF path or a robot name")
    text = str(spec)
    robot_spec: str | Path = text  # a name, or a path the loader resolves (its error names the file)
    if Path(text).suffix or "/" in text or "\\" in text:  # a path: next to the scene, or from mag's scenes/
        robot_spec = _path(text, path, f"{field}.robot", "a URDF path or a robot name")
    locked = raw.get("locked_joints")
    if locked is not None and not isinstance(locked, dict):
        raise InputFileError("expected a mapping joint -> value", source=path, field=f"{field}.locked_joints")
    base = read_pose(raw["base"], path, f"{field}.base") if "base" in raw else None
    tcp = read_pose(raw["tcp"], path, f"{field}.tcp") if "tcp" in raw else None
    joints = {str(k): as_float(v, path, f"{field}.locked_joints.{k}") for k, v in locked.items()} if locked else None
    try:  # RobotOptions checks its values, the loader the frame and joint names against the robot
        opts = RobotOptions(ee_frame=raw.get("ee_frame"), base=base, tcp=tcp, locked_joints=joints,
                            mount=None if raw.get("mount") is None else str(raw["mount"]),
                            ik=None if raw.get("ik") is None else IKKind(str(raw["ik"])))
        robot = load_robot_by_name_or_path(robot_spec, opts)
    except MagError as exc:  # the arm entry's own values are this file's fields; the URDF's faults stay its own
        key = option_key(exc.field, ARM_ROBOT_KEYS)
        if key is None and exc.field != "robot":
            raise
        raise InputFileError(exc.detail, source=path, field=f"{field}.{key or 'robot'}") from None
    grasp = as_vector(raw.get("grasp_rpy", [0, 0, 0]), 3, path, f"{field}.grasp_rpy")
    return Arm(name=name, robot=robot, R_g=rotation_from_rpy(grasp))


def _scene_candidates(cand_raw: Any, path: Path, obj: GraspObject, task: Task,
                      arms: tuple[Arm, ...]) -> tuple[Candidate, ...]:
    """``candidates``: a CSV path (next to the scene) or ``{pitch: m}`` for the default grid (when every arm has
    a gripper: at the least finger depth and with the most rolls, docs/method.md#the-gripper)."""
    if isinstance(cand_raw, str):
        found = read_candidate_points_or_poses(_path(cand_raw, path, "candidates",
                                                     "a candidates CSV path or {pitch: m}"))
        return found if isinstance(found, tuple) else as_candidates(found, obj, task.space is TaskSpace.SPATIAL)
    if isinstance(cand_raw, dict):
        pitch = as_float(cand_raw.get("pitch", 0.1), path, "candidates.pitch")
        grippers = [a.robot.gripper for a in arms]
        depth = min(finger_depth(g) for g in grippers)
        rolls = max(default_rolls(g) for g in grippers) if all(g is not None for g in grippers) else 1
        return default_candidates(obj, task.space is TaskSpace.SPATIAL, pitch, depth=depth, rolls=rolls)
    raise InputFileError("expected a CSV path or {pitch: m}", source=path, field="candidates")
