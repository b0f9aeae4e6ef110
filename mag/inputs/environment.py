"""Environments: the obstacles fixed in the world around the arms, read from YAML or the API and checked.

An obstacle is a ``box``, ``cylinder``, ``sphere``, ``plane`` (a half-space) or ``mesh`` at a pose in the
world frame (lengths in m, angles in rad). The YAML form (docs/inputs.md, environment tables) is a list
of mappings, under the key ``environment`` of a task, of a scene, or of a file of its own (which may also
hold the bare list)::

    environment:
      - {name: table, shape: plane}                      # the half-space z <= 0
      - {name: shelf, shape: box, size: [0.4, 0.8, 0.02], pose: {xyz: [0.6, 0, 0.5]}}
      - {name: post, shape: cylinder, radius: 0.05, length: 1.0, pose: {xyz: [0.3, 0.4, 0.5]}}
      - {name: lamp, shape: sphere, radius: 0.1, pose: {xyz: [0, 0, 1.5]}}
      - {name: bin, shape: mesh, file: meshes/bin.stl, scale: 0.001, pose: {xyz: [0.5, -0.5, 0], rpy: [0, 0, 1.57]}}

This module only reads and validates; the check of the arms against the obstacles belongs to
:mod:`mag.feasibility`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union, cast

import coal
import numpy as np
import pinocchio as pin

from mag.exceptions import InputFileError, UsageError
from mag.inputs._yaml import load_yaml_document
from mag.inputs.pose import Pose, read_pose
from mag.inputs.schemas import MAX_OBSTACLE_SIZE, MAX_OBSTACLES, MAX_SCALE, validate

OBSTACLE_SHAPES = ("box", "cylinder", "sphere", "plane", "mesh")
"""The shapes an obstacle may have."""

SIZE_FORMS = {
    "box": (3, "(a, b, c): 3 edge lengths in m along the pose's x, y, z"),
    "cylinder": (2, "(radius, length) in m, the axis along the pose's z"),
    "sphere": (1, "(radius,) in m"),
    "plane": (0, "(): a half-space has no size"),
    "mesh": (1, "(scale,): the factor of the mesh file's coordinates (to m)"),
}
"""Per shape: how many numbers ``Obstacle.size`` holds, and what they are."""

FIELD = "environment"
"""The YAML key of an environment, and the field its errors name (``environment[2].size``)."""

OBJECT_NAME = "held object"
"""Name of the held object's geometry in collision reasons (not an obstacle's)."""

MOUNT_NAME = "mount plane"
"""Name of the plane the base stands on in collision reasons (an obstacle unless the robot's ``mount`` is ``none``;
mag's own, not a user's: the clearance knows it by that name)."""

RESERVED_NAMES = (MOUNT_NAME, OBJECT_NAME)
"""Names an environment's obstacle may not take: the reasons and the clearance would take it for mag's own."""


@dataclass(frozen=True)
class Obstacle:
    """One obstacle, fixed in the world.

    Attributes:
        name: Its name, unique in its environment (non-empty); reasons name the obstacle by it.
        shape: ``box``, ``cylinder``, ``sphere``, ``plane`` or ``mesh``.
        size: Per shape: box ``(a, b, c)``, edge lengths [m] along the pose's x, y, z, centred at the pose;
            cylinder ``(radius, length)`` [m], axis the pose's z, centred at the pose; sphere ``(radius,)``
            [m] about the pose's origin; plane ``()``: the half-space below (-z) the plane through the pose's
            origin whose outward normal is the pose's +z (identity: the half-space z <= 0, a table top);
            mesh ``(scale,)``: the mesh file's coordinates times scale are metres in the pose's frame.
        pose: The obstacle's frame in the world (``pinocchio.SE3``, translation [m]); default identity. Given
            as anything :meth:`mag.inputs.pose.Pose.of` takes (SE3, Pose, 4x4, x,y,z[,r,p,y]); stored as a copy.
        mesh: The mesh file (shape ``mesh`` only; it must exist), else None.
        origin: Where it was given, for messages (``table.yaml: environment[0]``; set when read from a file),
            else None. Not part of its value (equality, hash).

    Raises:
        UsageError: a bad value, naming the obstacle and the field.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    pose: pin.SE3 = field(default_factory=pin.SE3.Identity)
    mesh: Path | None = None
    origin: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        """Check every field; store the size as floats, a copy of the pose and the mesh as a Path."""
        label = f"obstacle {self.name!r}"
        if not isinstance(self.name, str) or not self.name.strip():
            raise UsageError(f"got {self.name!r}; expected a non-empty name", source="obstacle", field="name")
        if not isinstance(self.shape, str) or self.shape not in SIZE_FORMS:
            raise UsageError(f"got {self.shape!r}; expected one of {', '.join(OBSTACLE_SHAPES)}", source=label,
                             field="shape")
        object.__setattr__(self, "size", _sizes(self.size, self.shape, label))
        try:
            pose = Pose.of(self.pose).to_se3()
        except (TypeError, ValueError) as exc:
            raise UsageError(f"{exc}; expected the obstacle frame in the world (m, rad)", source=label,
                             field="pose") from None
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "mesh", _mesh_path(self.mesh, self.shape, label))

    @property
    def body(self) -> str:
        """The obstacle as collision reasons name it: ``obstacle NAME``."""
        return f"obstacle {self.name}"

    def __hash__(self) -> int:
        """A hash of the values (``pinocchio.SE3`` hashes by identity, not by value)."""
        return hash((self.name, self.shape, self.size, self.mesh, self.pose.homogeneous.tobytes()))


def _sizes(size: Any, shape: str, label: str) -> tuple[float, ...]:
    """``size`` as a tuple of floats, checked against the shape's form (positive, finite, at most the limit)."""
    count, what = SIZE_FORMS[shape]
    limit = MAX_SCALE if shape == "mesh" else MAX_OBSTACLE_SIZE
    values: list[float] | None = None
    if not isinstance(size, (str, bytes)):
        try:
            raw = np.asarray(size, dtype=object).reshape(-1).tolist()
            if not any(isinstance(v, bool) for v in raw):
                values = [float(v) for v in raw]
        except (TypeError, ValueError):
            values = None
    if values is None or len(values) != count or not all(math.isfinite(v) and 0.0 < v <= limit for v in values):
        bound = f", each in (0, {limit:g}]" if count else ""
        raise UsageError(f"got {size!r}; expected {what}{bound}", source=label, field="size")
    return tuple(values)


def _mesh_path(mesh: Any, shape: str, label: str) -> Path | None:
    """The mesh file of a ``mesh`` obstacle (it must exist); None for the other shapes."""
    if shape != "mesh":
        if mesh is not None:
            raise UsageError(f"got {mesh!r}; expected None (a mesh file only for shape mesh)", source=label,
                             field="mesh")
        return None
    if not isinstance(mesh, (str, os.PathLike)) or isinstance(mesh, bytes) or not str(mesh):
        raise UsageError(f"got {mesh!r}; expected the path of an existing mesh file", source=label, field="mesh")
    path = Path(mesh)
    if not path.is_file():
        what = "is a directory, not a file" if path.is_dir() else "not found"
        raise UsageError(f"mesh file {str(path)!r} {what}; expected an existing mesh file", source=label,
                         field="mesh")
    try:  # coal's loader keeps triangles only: a file with none (points, lines) is an error here too
        coal.MeshLoader().load(str(path), np.ones(3))
    except (ValueError, RuntimeError) as exc:
        raise UsageError(f"coal cannot read mesh {str(path)!r} ({coal_message(exc)}); expected a mesh file "
                         "(STL, OBJ, PLY, DAE, ...) with triangles", source=label, field="mesh") from None
    return path


def coal_message(exc: Exception) -> str:
    """The reason line of a coal (assimp) loader error, without its C++ file and line (the first line of
    anything else)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    for i, line in enumerate(lines):
        if line.startswith("message:") and i + 1 < len(lines) and not lines[i + 1].startswith("Hint"):
            return lines[i + 1].rstrip(".")
    return lines[0] if lines else type(exc).__name__


EnvironmentSource = Union[str, "os.PathLike[str]", Sequence[Union[Obstacle, dict[str, Any]]], None]
"""What :func:`load_environment` takes."""


def load_environment(source: EnvironmentSource, base_dir: str | Path | None = None,
                     where: str | Path | None = None) -> tuple[Obstacle, ...]:
    """The obstacles of an environment, checked (module docstring for the YAML form).

    Args:
        source: A YAML file (``environment: [...]``, or the bare list); a list of obstacle mappings as in
            the YAML (an already parsed ``environment:``), of :class:`Obstacle`, or of both; or None (no
            obstacles: ``()``).
        base_dir: The directory a mapping's relative mesh ``file`` is read from (default: the YAML file's
            directory; for a list, the working directory).
        where: What errors name as the source (default: the YAML file). A :class:`~pathlib.Path`: the
            file the list was read from (a task's or scene's YAML).

    Returns:
        The obstacles in the given order; names unique, at most
        :data:`mag.inputs.schemas.MAX_OBSTACLES`.

    Raises:
        InputFileError: from a file (``source`` a path, or ``where`` a Path): a bad file, entry or value,
            a duplicate name, a missing mesh file; one line naming the file and the field
            (``environment[2].size``).
        UsageError: the same for API values (a list, ``where`` not a Path), and a ``source`` of another type.
    """

    if source is None:
        return ()
    if isinstance(source, (str, os.PathLike)) and not isinstance(source, bytes):
        path = Path(source)
        items = _read_file(path)
        return _build(items, Path(base_dir) if base_dir is not None else path.parent,
                      where if where is not None else path)
    if isinstance(source, (list, tuple)):
        try:
            return _build(list(source), Path(base_dir) if base_dir is not None else None, where)
        except InputFileError as exc:
            if isinstance(where, Path):
                raise
            raise UsageError(exc.detail, source=exc.source, field=exc.field) from None
    raise UsageError(f"got {type(source).__name__}; expected an environment YAML path, a list of obstacle mappings "
                     "or Obstacles, or None", source=where, field=FIELD)


def merge_environments(first: Sequence[Obstacle], second: Sequence[Obstacle], where: str | Path | None,
                       also: str = "the task's environment") -> tuple[Obstacle, ...]:
    """``first`` then ``second`` (a task's obstacles, then its scene's): names unique across both, at most
    :data:`~mag.inputs.schemas.MAX_OBSTACLES` in all.

    Raises:
        InputFileError: ``where`` a Path (the file of ``second``), and a name of ``second`` is in ``first`` (the
            error names ``environment[i].name`` of ``second``; ``also`` says where the other one is), or too
            many obstacles.
        UsageError: the same for API values (``where`` not a Path).
    """
    error = InputFileError if isinstance(where, Path) else UsageError
    names = {o.name for o in first}
    for i, o in enumerate(second):
        if o.name in names:
            raise error(f"duplicate obstacle name {o.name!r} (also in {also}); expected names unique across both "
                        "environments", source=where, field=f"{FIELD}[{i}].name")
    if len(first) + len(second) > MAX_OBSTACLES:
        raise error(f"{len(first)} + {len(second)} obstacles; expected at most {MAX_OBSTACLES} in all",
                    source=where, field=FIELD)
    return tuple(first) + tuple(second)


def besides_the_task(task: object, source: EnvironmentSource) -> tuple[Obstacle, ...]:
    """The obstacles of ``source`` (:func:`load_environment`) that a run adds to ``task``'s own environment, their
    names unique across both: a duplicate is an error naming ``source``'s file and entry when it is a path."""
    obstacles = load_environment(source)
    where = Path(source) if isinstance(source, (str, os.PathLike)) and not isinstance(source, bytes) else None
    task_source = getattr(task, "source", None)
    also = f"the task's environment, {task_source}" if task_source else "the task's environment"
    merge_environments(tuple(getattr(task, "environment", ())), obstacles, where, also=also)  # raises on a clash
    return obstacles


def _read_file(path: Path) -> list[Any]:
    """The obstacle entries of an environment file: ``environment: [...]`` or a bare list (schema-checked)."""
    data = load_yaml_document(path)
    if isinstance(data, list):
        data = {FIELD: data}
    if not isinstance(data, dict):
        raise InputFileError(f"got {type(data).__name__}; expected a mapping {{environment: [...]}} or a list of "
                             "obstacles at the top level", source=path)
    validate("environment", data, path)
    return list(data[FIELD])


def _build(items: list[Any], base: Path | None, where: str | Path | None) -> tuple[Obstacle, ...]:
    """Obstacles from entries (mappings or Obstacles), names unique; InputFileError naming ``where``."""
    if len(items) > MAX_OBSTACLES:
        raise InputFileError(f"{len(items)} obstacles; expected at most {MAX_OBSTACLES}", source=where, field=FIELD)
    out = [item if isinstance(item, Obstacle) else _from_mapping(item, i, base, where) for i, item in enumerate(items)]
    seen: dict[str, int] = {}
    for i, o in enumerate(out):
        if o.name.strip() in RESERVED_NAMES:
            whose = "plane the arm stands on" if o.name.strip() == MOUNT_NAME else "object the arm holds"
            raise InputFileError(f"got {o.name!r}, the name mag gives the {whose}; expected another name",
                                 source=where, field=f"{FIELD}[{i}].name")
        if o.name in seen:
            raise InputFileError(f"duplicate obstacle name {o.name!r} (also {FIELD}[{seen[o.name]}]); expected "
                                 "unique names", source=where, field=f"{FIELD}[{i}].name")
        seen[o.name] = i
    return tuple(out)


def _plain(value: Any) -> Any:
    """``value`` with numpy arrays, numpy scalars and tuples as the lists and numbers YAML gives (an API mapping)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _from_mapping(raw: Any, i: int, base: Path | None, where: str | Path | None) -> Obstacle:
    """Entry ``i``: checked against its shape's schema, then built (a relative mesh file is read from ``base``). An
    API mapping may give arrays and tuples for lists, and a ``pose`` as a :class:`Pose`, a ``pin.SE3`` or a 4 x 4
    transform (array)."""
    at = f"{FIELD}[{i}]"
    given_pose = raw.get("pose") if isinstance(raw, dict) else None
    if isinstance(given_pose, (pin.SE3, Pose)) or (isinstance(given_pose, np.ndarray) and given_pose.shape == (4, 4)):
        raw = {k: v for k, v in raw.items() if k != "pose"}
    else:
        given_pose = None
    raw = _plain(raw)
    try:
        validate("environment", {FIELD: [raw]}, where)
    except InputFileError as exc:  # validated alone: renumber its field
        name = exc.field or FIELD
        name = at + name[len(f"{FIELD}[0]"):] if name.startswith(f"{FIELD}[0]") else name
        raise InputFileError(exc.detail, source=where, field=name) from None
    shape = raw["shape"]
    size = _entry_size(raw, shape)
    pose = given_pose if given_pose is not None else pin.SE3.Identity() if raw.get("pose") is None else \
        read_pose(raw["pose"], cast(Path, where), f"{at}.pose").to_se3()
    mesh = _mesh_file(raw["file"], base, where, f"{at}.file") if shape == "mesh" else None
    try:
        return Obstacle(name=raw["name"], shape=shape, size=size, pose=pose, mesh=mesh,
                        origin=f"{where}: {at}" if where is not None else None)
    except UsageError as exc:
        key = "file" if exc.field == "mesh" else exc.field  # the YAML's key for Obstacle.mesh
        raise InputFileError(exc.detail, source=where, field=f"{at}.{key}") from None


def _entry_size(raw: dict[str, Any], shape: str) -> tuple[float, ...]:
    """``Obstacle.size`` of a validated entry: box ``size``, cylinder ``radius, length``, sphere ``radius``,
    plane nothing, mesh ``scale`` (default 1)."""
    if shape == "box":
        return tuple(raw["size"])
    if shape == "cylinder":
        return raw["radius"], raw["length"]
    if shape == "sphere":
        return (raw["radius"],)
    return (raw.get("scale", 1.0),) if shape == "mesh" else ()


def _mesh_file(file: str, base: Path | None, where: str | Path | None, at: str) -> Path:
    """A mesh entry's file: absolute, or relative to ``base`` (the YAML's directory); it must exist."""
    rel = Path(file)
    path = rel if rel.is_absolute() or base is None else base / rel
    if not path.is_file():
        origin = f"relative to {str(base)!r}" if base is not None and not rel.is_absolute() else "as given"
        what = "is a directory, not a file" if path.is_dir() else f"not found ({origin})"
        raise InputFileError(f"mesh file {str(path)!r} {what}; expected an existing mesh file", source=where, field=at)
    return path
