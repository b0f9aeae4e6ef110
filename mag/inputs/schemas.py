"""One declared schema per input file kind (pydantic v2, unknown keys refused), and their translation
into mag's one-line errors.

Each loader (:func:`mag.inputs.objects.load_object`, :func:`mag.inputs.task.load_task`,
:func:`mag.inputs.scene.load_scene`, :func:`mag.inputs.environment.load_environment`,
:func:`mag.inputs.robot.read_sidecar`, :func:`mag.inputs.candidates.read_candidates_csv`) validates the raw
mapping with :func:`validate` first; the existing record constructors then build the values. The ranges
stated here are physical bounds for a grasped object handled by robot arms, and for the obstacles around
them (not tuning knobs).

``python -m mag.inputs.schemas`` rewrites ``docs/schemas/<kind>.schema.json`` and the docs/inputs.md reference
tables; tests check both are up to date.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import typing
from collections.abc import Iterator
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, ClassVar, Literal, Union, get_args, get_origin

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator
from pydantic.fields import FieldInfo

from mag.exceptions import InputFileError

# ---------------------------------------------------------------------------------------------- ranges
MAX_MASS = 1.0e4
"""Largest object mass [kg]."""
MAX_INERTIA = 1.0e5
"""Largest inertia component [kg m^2]."""
MAX_SIZE = 10.0
"""Largest object dimension or outline coordinate [m]."""
MAX_DENSITY = 1.0e5
"""Largest density [kg/m^3] (osmium: 22 600)."""
MAX_POSITION = 100.0
"""Largest world coordinate of a pose or a base [m]."""
MAX_DURATION = 1.0e4
"""Longest task [s]."""
MIN_DURATION = 1.0e-3
"""Shortest task [s]."""
MAX_SAMPLES = 100_000
"""Most time samples of a task."""
MAX_GRAVITY = 100.0
"""Largest gravity component [m/s^2]."""
MAX_ANGLE_DEG = 720.0
"""Largest angle in degrees."""
MAX_ANGLE_RAD = 4 * math.pi
"""Largest angle in radians."""
MIN_PITCH = 1.0e-3
"""Smallest grid pitch [m]."""
MAX_LC = 100.0
"""Largest characteristic length [m]."""
MAX_TUPLES = 10_000_000
"""Largest cap on listed tuples."""
MAX_ARMS = 8
"""Most arms in a scene."""
MAX_VERTICES = 1000
"""Most outline vertices."""
MAX_ARMATURE = 100.0
"""Largest armature [kg m^2]."""
MAX_JOINT_VALUE = 1000.0
"""Largest locked joint value [rad or m]."""
MAX_WAYPOINTS = 10_000
"""Most task waypoints."""
MAX_OBSTACLES = 1000
"""Most obstacles in an environment (a task's, a scene's own, or the two together)."""
MAX_OBSTACLE_SIZE = 100.0
"""Largest obstacle dimension (edge, radius, length) [m]: a room's wall, not an object in a hand."""
MAX_SCALE = 1000.0
"""Largest scale factor of a mesh's coordinates (objects and obstacles)."""


class Strict(BaseModel):
    """Base of every schema: unknown keys are errors, numbers finite, no coercion from strings."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)
    form: ClassVar[str | None] = None
    """The expected value an error names when something else is given (None: the mapping of its keys,
    see :func:`model_form`)."""
    expects: ClassVar[dict[str, str]] = {}
    """What a missing required field should hold, by field name, for its error (default: "a value")."""
    list_file: ClassVar[str | None] = None
    """The one field of a file kind whose file may also be a bare list of that field's entries (the
    JSON Schema accepts both; the reference tables of the entries follow this model's)."""


def model_form(model: type[BaseModel]) -> str:
    """What a value of ``model`` looks like, for errors: its :attr:`Strict.form`, else
    ``a mapping {required[, optional]}``."""
    form = getattr(model, "form", None)
    if isinstance(form, str):
        return form
    required = [k for k, f in model.model_fields.items() if f.is_required()]
    optional = [k for k, f in model.model_fields.items() if not f.is_required()]
    if not required:
        return f"a mapping with any of {{{', '.join(optional)}}}"
    rest = f"[, {', '.join(optional)}]" if optional else ""
    return f"a mapping {{{', '.join(required)}{rest}}}"


DEFAULT_KEY = "x-default"
"""JSON Schema keyword (and reference-table column) stating what an absent optional field means."""


def _default(text: str) -> Any:
    """Field metadata: what an absent optional field means (``x-default`` in the JSON Schema, the default
    column of the reference tables), for defaults decided by the loader rather than the schema."""
    return Field(json_schema_extra={DEFAULT_KEY: text})


def _num(lo: float | None = None, hi: float | None = None, *, gt: float | None = None, unit: str = "",
         what: str = "") -> Any:
    """The range of a finite number (int or float, never bool): ``Annotated[float, _num(...)]``."""
    desc = " ".join(s for s in (what, f"[{unit}]" if unit else "") if s)
    return Field(ge=lo, le=hi, gt=gt, description=desc)


Length = Annotated[float, _num(-MAX_SIZE, MAX_SIZE, unit="m", what="coordinate")]
Position = Annotated[float, _num(-MAX_POSITION, MAX_POSITION, unit="m", what="position")]
Vec3Pos = Annotated[list[Position], Field(min_length=3, max_length=3, description="[x, y, z] [m]")]
Deg = Annotated[float, _num(-MAX_ANGLE_DEG, MAX_ANGLE_DEG, unit="deg", what="angle")]
Rad = Annotated[float, _num(-MAX_ANGLE_RAD, MAX_ANGLE_RAD, unit="rad", what="angle")]
Vec3Rad = Annotated[list[Rad], Field(min_length=3, max_length=3, description="[roll, pitch, yaw] [rad]")]
Unit = Annotated[float, _num(-MAX_SIZE, MAX_SIZE, what="quaternion component (the quaternion must have norm 1)")]
Text = Annotated[str, Field(max_length=10_000)]
Name = Annotated[str, Field(min_length=1, max_length=200)]
FilePath = Annotated[str, Field(min_length=1, max_length=4096, description="file path (relative to this file)")]


def _unit_quaternion(q: list[float] | None) -> list[float] | None:
    if q is not None and abs(math.sqrt(sum(v * v for v in q)) - 1.0) > 1e-6:
        raise ValueError(f"norm {math.sqrt(sum(v * v for v in q)):.6g}; expected a unit quaternion [x, y, z, w]")
    return q


# ---------------------------------------------------------------------------------------------- objects
class InertiaSchema(Strict):
    """Inertia about the COM, object axes [kg m^2]; products default to 0."""

    ixx: Annotated[float, Field(gt=0, le=MAX_INERTIA, description="moment [kg m^2]")]
    iyy: Annotated[float, Field(gt=0, le=MAX_INERTIA, description="moment [kg m^2]")]
    izz: Annotated[float, Field(gt=0, le=MAX_INERTIA, description="moment [kg m^2]")]
    ixy: Annotated[float, _num(-MAX_INERTIA, MAX_INERTIA, unit="kg m^2", what="product")] = 0.0
    ixz: Annotated[float, _num(-MAX_INERTIA, MAX_INERTIA, unit="kg m^2", what="product")] = 0.0
    iyz: Annotated[float, _num(-MAX_INERTIA, MAX_INERTIA, unit="kg m^2", what="product")] = 0.0


Mass = Annotated[float, Field(gt=0, le=MAX_MASS, description="mass [kg]")]
Density = Annotated[float, Field(gt=0, le=MAX_DENSITY, description="density of a uniform solid [kg/m^3]")]
Size = Annotated[float, Field(gt=0, le=MAX_SIZE, description="length [m]")]
InertiaValue = Union[InertiaSchema, Annotated[list[Annotated[list[Annotated[float, _num(-MAX_INERTIA, MAX_INERTIA)]],
                                                               Field(min_length=3, max_length=3)]],
                                               Field(min_length=3, max_length=3)]]


ObjectName = Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[^/\\\x00]+$",
                                  description="object name (no path separators: it names output files)")]


class _ObjectCommon(Strict):
    name: ObjectName | None = None
    source: Text | None = None
    note: Text | None = None


def segments_cross(outline: np.ndarray) -> tuple[int, int] | None:
    """First pair (i, j) of non-adjacent edges of a closed polygon that touch or cross, else None."""
    n = len(outline)
    a, b = outline, np.roll(outline, -1, axis=0)

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    for i in range(n):
        j = np.arange(i + 1, n)
        j = j[(j != i + 1) & ~((i == 0) & (j == n - 1))]  # skip adjacent edges (they share a vertex)
        if len(j) == 0:
            continue
        p1, p2, q1, q2 = a[i], b[i], a[j], b[j]
        o1, o2 = orient(p1, p2, q1), orient(p1, p2, q2)
        o3, o4 = orient(q1, q2, p1[None]), orient(q1, q2, p2[None])
        proper = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        collinear = (o1 == 0) & (o2 == 0)
        if np.any(collinear):  # collinear segments: overlap of their projections
            lo1, hi1 = np.minimum(p1, p2), np.maximum(p1, p2)
            lo2, hi2 = np.minimum(q1, q2), np.maximum(q1, q2)
            overlap = np.all((lo2 <= hi1) & (lo1 <= hi2), axis=-1)
            proper = np.where(collinear, overlap, proper)
        hit = np.flatnonzero(proper)
        if len(hit):
            return i, int(j[hit[0]])
    return None


class PolygonObject(_ObjectCommon):
    """A planar lamina: outline [m] in a drawing frame, mass [kg], inertia about the COM [kg m^2]."""

    shape: Literal["polygon"] = "polygon"
    outline: Annotated[list[Annotated[list[Length], Field(min_length=2, max_length=2)]],
                       Field(min_length=3, max_length=MAX_VERTICES,
                             description="simple polygon, >= 3 [x, y] vertices [m]")]
    mass: Mass
    inertia: InertiaValue

    @field_validator("outline")
    @classmethod
    def _simple(cls, v: list[list[float]]) -> list[list[float]]:
        pts = np.asarray(v, dtype=float)
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        if abs(area) < 1e-9:
            raise ValueError(f"area {area:.3g} m^2; expected a simple polygon with a positive area")
        hit = segments_cross(pts)
        if hit is not None:
            raise ValueError(f"edges {hit[0]} and {hit[1]} intersect; expected a simple (non-self-intersecting) "
                             "polygon")
        return v


def _mass_or_density(m: Any) -> Any:
    """A solid's mass [kg] (with its inertia or not) or its density [kg/m^3], one of them."""
    if m.mass is None and m.density is None:
        raise ValueError("mass: missing; expected mass [kg] (and optionally inertia) or density [kg/m^3]")
    if m.mass is not None and m.density is not None:
        raise ValueError("both mass and density given; expected one of them")
    if m.inertia is not None and m.mass is None:
        raise ValueError("inertia without mass; expected mass with it")
    return m


class _Solid(_ObjectCommon):
    """A solid object: its mass (+ inertia) or its density, one of them (checked after its fields)."""

    @model_validator(mode="after")
    def _one_of_mass_and_density(self) -> Any:
        return _mass_or_density(self)


class BoxObject(_Solid):
    """A uniform box: edges (a, b, c) along x, y, z [m]; mass [kg] (+ inertia) or density."""

    shape: Literal["box"]
    size: Annotated[list[Size], Field(min_length=3, max_length=3, description="[a, b, c] edges [m]")]
    mass: Mass | None = None
    inertia: InertiaValue | None = None
    density: Density | None = None


class CylinderObject(_Solid):
    """A uniform solid cylinder, axis along z: radius, length [m]; mass [kg] (+ inertia) or density."""

    shape: Literal["cylinder"]
    radius: Size
    length: Size
    mass: Mass | None = None
    inertia: InertiaValue | None = None
    density: Density | None = None


class MeshObject(_Solid):
    """A closed triangle mesh (STL/OBJ/PLY, through trimesh); mass [kg] (+ inertia) or density."""

    shape: Literal["mesh"]
    file: FilePath
    scale: Annotated[float, Field(gt=0, le=MAX_SCALE, description="scale factor of the mesh coordinates")] = 1.0
    mass: Mass | None = None
    inertia: InertiaValue | None = None
    density: Density | None = None


OBJECT_SHAPES: dict[str, type[Strict]] = {"polygon": PolygonObject, "box": BoxObject, "cylinder": CylinderObject,
                                          "mesh": MeshObject}


# ---------------------------------------------------------------------------------------------- poses
RpyDeg = Annotated[list[Deg], Field(min_length=3, max_length=3, description="[roll, pitch, yaw] [deg]")]
Quaternion = Annotated[list[Unit], Field(min_length=4, max_length=4, description="unit [x, y, z, w]")]
MatrixRow = Annotated[list[Annotated[float, _num(-MAX_POSITION, MAX_POSITION)]], Field(min_length=4, max_length=4)]


class PoseSchema(Strict):
    """A pose (mag.inputs.pose.read_pose): xyz or position [m], at most one of rpy [rad], rpy_deg [deg] or a unit
    quaternion [x, y, z, w] (default identity); or a 4x4 homogeneous matrix alone."""

    form: ClassVar[str | None] = ("a pose mapping {xyz: [x, y, z], rpy: [r, p, y]} [m, rad] (or position for xyz; "
                                  "rpy_deg [deg] or quaternion [x, y, z, w] for rpy; or matrix: a 4x4 transform)")

    xyz: Vec3Pos | None = None
    position: Vec3Pos | None = None
    rpy: Vec3Rad | None = None
    rpy_deg: RpyDeg | None = None
    quaternion: Quaternion | None = None
    matrix: Annotated[list[MatrixRow], Field(min_length=4, max_length=4, description="4x4 transform [m]")] | None \
        = None

    _unit = field_validator("quaternion")(_unit_quaternion)

    @model_validator(mode="after")
    def _one_each(self) -> PoseSchema:
        pos = [k for k in ("xyz", "position") if getattr(self, k) is not None]
        rot = [k for k in ("rpy", "rpy_deg", "quaternion") if getattr(self, k) is not None]
        if self.matrix is not None and (pos or rot):
            raise ValueError("matrix given with other keys; expected a 4x4 matrix alone")
        if len(pos) > 1:
            raise ValueError(f"both {' and '.join(pos)} given; expected one position")
        if len(rot) > 1:
            raise ValueError(f"both {' and '.join(rot)} given; expected one orientation")
        return self


# ---------------------------------------------------------------------------------------------- environments
ObstacleName = Annotated[str, Field(min_length=1, max_length=200, description="obstacle name, unique in the "
                                    "environment (a task's and its scene's together); not 'mount plane' nor "
                                    "'held object', mag's own bodies in collision reasons")]
ObstacleSize = Annotated[float, Field(gt=0, le=MAX_OBSTACLE_SIZE, description="length [m]")]
OBSTACLE_POSE_DEFAULT = "identity: the obstacle frame is the world frame"
ObstaclePose = Annotated[PoseSchema | None, _default(OBSTACLE_POSE_DEFAULT)]
OBSTACLE_FORM = ("an obstacle mapping {name, shape: box, cylinder, sphere, plane or mesh, its sizes[, pose]} "
                 "(docs/inputs.md, environment)")


class _Obstacle(Strict):
    """Base of the obstacle entries: their common error form."""

    form: ClassVar[str | None] = OBSTACLE_FORM
    expects: ClassVar[dict[str, str]] = {"name": "a non-empty obstacle name, unique in the environment"}


class BoxObstacle(_Obstacle):
    """A box centred at its pose: edges [a, b, c] [m] along the pose's x, y, z."""

    expects: ClassVar[dict[str, str]] = {**_Obstacle.expects, "size": "[a, b, c], 3 edge lengths in m"}
    name: ObstacleName
    shape: Literal["box"]
    size: Annotated[list[ObstacleSize], Field(min_length=3, max_length=3, description="[a, b, c] edges [m]")]
    pose: ObstaclePose = None


class CylinderObstacle(_Obstacle):
    """A solid cylinder centred at its pose, axis along the pose's z: radius, length [m]."""

    expects: ClassVar[dict[str, str]] = {**_Obstacle.expects, "radius": "a radius in m",
                                         "length": "a length in m (along the pose's z)"}
    name: ObstacleName
    shape: Literal["cylinder"]
    radius: ObstacleSize
    length: ObstacleSize
    pose: ObstaclePose = None


class SphereObstacle(_Obstacle):
    """A solid sphere centred at its pose's origin: radius [m]."""

    expects: ClassVar[dict[str, str]] = {**_Obstacle.expects, "radius": "a radius in m"}
    name: ObstacleName
    shape: Literal["sphere"]
    radius: ObstacleSize
    pose: ObstaclePose = None


class PlaneObstacle(_Obstacle):
    """A half-space: the plane through the pose's origin, normal the pose's +z (outward); the solid is below (-z)."""

    name: ObstacleName
    shape: Literal["plane"]
    pose: ObstaclePose = None


class MeshObstacle(_Obstacle):
    """A triangle mesh file (path relative to this file), its coordinates times scale [m] in the pose's frame; it
    collides as its convex hull, solid inside (a note says so when the hull differs from the mesh)."""

    expects: ClassVar[dict[str, str]] = {**_Obstacle.expects, "file": "a mesh file path (relative to this file)"}
    name: ObstacleName
    shape: Literal["mesh"]
    file: FilePath
    scale: Annotated[float, Field(gt=0, le=MAX_SCALE, description="scale factor of the mesh coordinates")] = 1.0
    pose: ObstaclePose = None


OBSTACLE_SHAPES: dict[str, type[Strict]] = {"box": BoxObstacle, "cylinder": CylinderObstacle,
                                            "sphere": SphereObstacle, "plane": PlaneObstacle, "mesh": MeshObstacle}
"""The obstacle entry of each ``shape``."""
ObstacleEntry = Annotated[Union[BoxObstacle, CylinderObstacle, SphereObstacle, PlaneObstacle, MeshObstacle],
                          Field(discriminator="shape")]
EnvironmentList = Annotated[list[ObstacleEntry], Field(max_length=MAX_OBSTACLES, description="obstacles, fixed in "
                                                       "the world (see the environment tables)")]


class EnvironmentSchema(Strict):
    """Obstacles fixed in the world: a file `environment: [...]` (or a bare list), or a task's or scene's key."""

    list_file: ClassVar[str | None] = "environment"
    expects: ClassVar[dict[str, str]] = {"environment": "a list of obstacles"}
    environment: EnvironmentList


# ---------------------------------------------------------------------------------------------- tasks
class WaypointSchema(Strict):
    """A timed COM pose of a waypoint task: t [s], position [m], rpy_deg [deg] or a unit quaternion."""

    t: Annotated[float, Field(ge=-MAX_DURATION, le=MAX_DURATION, description="time [s]")]
    position: Vec3Pos
    rpy_deg: RpyDeg | None = None
    quaternion: Quaternion | None = None

    _unit = field_validator("quaternion")(_unit_quaternion)

    @model_validator(mode="after")
    def _one_orientation(self) -> WaypointSchema:
        if self.rpy_deg is not None and self.quaternion is not None:
            raise ValueError("both rpy_deg and quaternion given; expected one of them")
        return self


class TaskSchema(Strict):
    """A point-to-point COM move (quintic time scaling), or waypoints / a trajectory file (mag.inputs.task.load_task).

    The path kind, the number of waypoints (>= 4) and their increasing times are checked by the loader."""

    name: Name | None = None
    space: Literal["planar", "spatial"] = "spatial"
    start: PoseSchema | None = None
    end: PoseSchema | None = None
    duration: Annotated[float, Field(ge=MIN_DURATION, le=MAX_DURATION, description="T [s]")] | None = None
    samples: Annotated[int, Field(ge=2, le=MAX_SAMPLES, description="K (line: required, at least 3 when it "
                                  "moves; waypoints: default 101)")] | None = None
    gravity: Annotated[list[Annotated[float, _num(-MAX_GRAVITY, MAX_GRAVITY, unit="m/s^2")]],
                       Field(min_length=3, max_length=3, description="[m/s^2], world")]
    waypoints: Annotated[list[WaypointSchema], Field(max_length=MAX_WAYPOINTS,
                                                     description="timed poses, t increasing, >= 4")] | None = None
    trajectory: FilePath | None = None
    environment: Annotated[EnvironmentList | None, _default("none: no obstacles")] = None

    @model_validator(mode="after")
    def _line_fields(self) -> TaskSchema:
        kinds = [k for k in ("start", "waypoints", "trajectory") if getattr(self, k) is not None]
        if not kinds and self.end is not None:
            raise ValueError("start: missing (end given); expected start and end poses for a line (or waypoints, "
                             "or trajectory, without end)")
        if len(kinds) != 1:
            raise ValueError(f"has {', '.join(kinds) or 'none'}; expected exactly one of start/end (a line), "
                             "waypoints or trajectory")
        if kinds == ["start"]:
            missing = [k for k in ("end", "duration", "samples") if getattr(self, k) is None]
            if missing:
                raise ValueError(f"missing {', '.join(missing)}; expected start, end (poses), duration [s] and "
                                 "samples for a line")
        elif self.end is not None:
            raise ValueError("end given with waypoints or trajectory; expected start/end only for a line")
        return self


# ---------------------------------------------------------------------------------------------- sidecar
Armature = Annotated[float, Field(ge=0, le=MAX_ARMATURE, description="reflected rotor inertia [kg m^2]")]
LockedJoints = dict[Name, Annotated[float, _num(-MAX_JOINT_VALUE, MAX_JOINT_VALUE, unit="rad or m")]]


EE_FRAME_DEFAULT = ("for a robot given by name, its tool frame (`mag robots`); for a URDF path, the deepest frame "
                    "fixed (through fixed joints only) to the last joint of the longest revolute chain")
"""The tool frame mag.inputs.robot.load_robot picks when no sidecar or option names one."""
TCP_DEFAULT = "none: the tool frame itself"
BASE_DEFAULT = "identity: the base at the world origin"
LOCKED_DEFAULT = "none: the joints off the chain to the tool frame are locked at their neutral value (0)"
ARMATURE_DEFAULT = "`0.0` (a URDF carries no armature)"
TASK_SPACE_DEFAULT = "`spatial`"
SRDF_DEFAULT = ("for a robot of example-robot-data, the SRDF it ships; else none: the pairs of adjacent links "
                "are not checked")
PACKAGE_DIRS_DEFAULT = ("example-robot-data's folders for its robots; else the URDF's folder and its parents "
                        "(where package:// meshes are looked for)")
IK_DEFAULT = ("`auto`: analytic_3r for a planar 3R chain (three revolute-z joints along +x), else eaik where EAIK "
              "solves the chain (a 6R chain of a known family, or a 7R arm with one joint as redundancy "
              "parameter), else numerical (mag.physics.ik.choose_ik)")


MOUNT_DEFAULT = ("`plane`: the plane z = 0 of the base frame is an obstacle for every link but the base link and "
                 "what is fixed to it")
GRIPPER_DEFAULT = ("none: a bare flange (collisions only; the links on the tool's joint may touch the object); "
                   "the Franka hand for `panda`")
MAX_OPENING = 1.0
"""Widest gripper opening [m]."""
UnitLength = Annotated[float, Field(ge=0, le=MAX_OPENING)]


class GripperSchema(Strict):
    """A parallel gripper in the tool frame: its opening, closing axis, finger depth, finger joints and the links
    that may touch the object."""

    opening: Annotated[list[UnitLength], Field(min_length=2, max_length=2,
                                               description="[min, max] distance between the fingers [m]")]
    closing_axis: Annotated[list[Annotated[float, Field(ge=-1, le=1)]],
                            Field(min_length=3, max_length=3, description="direction the fingers close along, "
                                  "tool frame (normalised)")]
    finger_depth: Annotated[float, Field(ge=0, le=MAX_OPENING, description="how far the tool point lies inside "
                                         "the surface for mag's default candidates [m]")] = 0.0
    finger_joints: Annotated[list[Name], Field(max_length=8, description="prismatic joints of the fingers; each "
                                               "moves opening / their number")] = []
    touch_links: Annotated[list[Name], Field(max_length=16, description="links that may touch the held "
                                             "object")] = []
    margin: Annotated[float, Field(ge=0, le=MAX_OPENING, description="opening beyond the chord while holding "
                                   "[m]")] = 0.01

    @model_validator(mode="after")
    def _ordered(self) -> GripperSchema:
        """min <= max opening and a non-zero closing axis."""
        if self.opening[0] > self.opening[1]:
            raise ValueError(f"opening [{self.opening[0]:g}, {self.opening[1]:g}]; expected [min, max] with "
                             "min <= max")
        if not sum(c * c for c in self.closing_axis) > 1e-12:
            raise ValueError("closing_axis is zero; expected a direction in the tool frame")
        twice = sorted({j for j in self.finger_joints if self.finger_joints.count(j) > 1})
        if twice:
            raise ValueError(f"finger_joints names {', '.join(map(repr, twice))} twice; expected each finger joint "
                             "once")
        return self


class SidecarSchema(Strict):
    """What a URDF cannot carry: tool frame, TCP, base, armature, locked joints, task space, IK, where the
    collision model's SRDF and meshes are (paths relative to the sidecar), the mount plane and the gripper."""

    ee_frame: Annotated[Name | None, _default(EE_FRAME_DEFAULT)] = None
    tcp: Annotated[PoseSchema | None, _default(TCP_DEFAULT)] = None
    base: Annotated[PoseSchema | None, _default(BASE_DEFAULT)] = None
    armature: Annotated[Armature | Annotated[list[Armature], Field(min_length=1, max_length=64)] | None,
                        _default(ARMATURE_DEFAULT)] = None
    locked_joints: Annotated[LockedJoints | None, _default(LOCKED_DEFAULT)] = None
    task_space: Annotated[Literal["planar", "spatial"] | None, _default(TASK_SPACE_DEFAULT)] = None
    ik: Annotated[Literal["auto", "analytic_3r", "eaik", "numerical"] | None, _default(IK_DEFAULT)] = None
    srdf: Annotated[Annotated[str, Field(min_length=1, max_length=4096)] | None, _default(SRDF_DEFAULT)] = None
    package_dirs: Annotated[Annotated[list[Annotated[str, Field(min_length=1, max_length=4096)]],
                                      Field(min_length=1, max_length=32)] | None, _default(PACKAGE_DIRS_DEFAULT)] = None
    mount: Annotated[Literal["plane", "none"] | None, _default(MOUNT_DEFAULT)] = None
    gripper: Annotated[GripperSchema | None, _default(GRIPPER_DEFAULT)] = None


# ---------------------------------------------------------------------------------------------- scenes
class ArmSchema(Strict):
    """One arm of a scene: robot (URDF path or name), base pose, optional tool and grasp rotation."""

    name: Name | None = None
    robot: Annotated[str, Field(min_length=1, max_length=4096, description="URDF path or robot name")]
    base: Annotated[PoseSchema | None, _default(BASE_DEFAULT)] = None
    tcp: Annotated[PoseSchema | None, _default(TCP_DEFAULT)] = None
    ee_frame: Annotated[Name | None, _default(f"the robot sidecar's ee_frame; else {EE_FRAME_DEFAULT}")] = None
    locked_joints: Annotated[LockedJoints | None, _default(LOCKED_DEFAULT)] = None
    mount: Annotated[Literal["plane", "none"] | None,
                     _default("the robot sidecar's mount; else " + MOUNT_DEFAULT)] = None
    ik: Annotated[Literal["auto", "analytic_3r", "eaik", "numerical"] | None,
                  _default("the robot sidecar's ik; else " + IK_DEFAULT)] = None
    grasp_rpy: Vec3Rad = [0.0, 0.0, 0.0]


class GridSchema(Strict):
    """The default candidates at a grid pitch [m]."""

    pitch: Annotated[float, Field(ge=MIN_PITCH, le=MAX_SIZE, description="grid pitch h [m]")] = 0.1


Weight = Annotated[float, Field(ge=0, le=1, description="weight")]


class SceneSchema(Strict):
    """Several arms holding one object along one task."""

    name: Name | None = None
    object: FilePath
    task: FilePath
    arms: Annotated[list[ArmSchema], Field(min_length=1, max_length=MAX_ARMS)]
    candidates: FilePath | GridSchema = GridSchema()
    weights: Literal["default", "static", "kinematic", "dynamic"] | Annotated[
        list[Weight], Field(min_length=3, max_length=3)] | Annotated[str, Field(pattern=r"^[^,]+,[^,]+,[^,]+$")] \
        = "default"
    load_sharing: Literal["equal", "min-norm"] = "equal"
    lc: Annotated[float, Field(gt=0, le=MAX_LC, description="Lc [m]")] | Literal["unit"] = 1.0
    min_distance: Annotated[float, Field(ge=0, le=MAX_SIZE, description="between grasp points [m]")] = 0.0
    max_tuples: Annotated[int, Field(ge=1, le=MAX_TUPLES, description="best feasible tuples kept")] | None = None
    prefilter: bool = False
    environment: Annotated[EnvironmentList | None, _default("none: the task's obstacles only (these are added to "
                                                             "them)")] = None


# ---------------------------------------------------------------------------------------------- candidates
CandLen = Annotated[float, _num(-MAX_SIZE, MAX_SIZE, unit="m", what="grasp point")]


class CandidateRow(Strict):
    """One row of a candidates CSV (object frame): rx, ry[, rz] [m], optional quaternion or rpy [rad]."""

    rx: CandLen
    ry: CandLen
    rz: CandLen = 0.0
    qx: Unit | None = None
    qy: Unit | None = None
    qz: Unit | None = None
    qw: Unit | None = None
    roll: Rad | None = None
    pitch: Rad | None = None
    yaw: Rad | None = None
    # The unit norm of (qx, qy, qz, qw) is checked by read_candidates_csv (a per-row Python validator here
    # would triple the time of a 100k-row file).


SCHEMAS: dict[str, type[BaseModel] | dict[str, type[Strict]]] = {
    "object": OBJECT_SHAPES,
    "task": TaskSchema,
    "scene": SceneSchema,
    "environment": EnvironmentSchema,
    "sidecar": SidecarSchema,
    "candidates": CandidateRow,
}
"""Every input file kind and its schema (objects: one model per shape)."""


# ---------------------------------------------------------------------------------------------- errors
def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _inner_models(annotation: Any) -> list[type[BaseModel]]:
    """Pydantic models reachable from an annotation (through Optional, Union, list, dict, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        out += _inner_models(arg)
    return out


def _tags(m: type[BaseModel]) -> set[Any]:
    """The single values of ``m``'s one-value Literal fields (``shape: Literal["box"]``): what a discriminated union
    tags its branch with in an error location."""
    out = set()
    for f in m.model_fields.values():
        if typing.get_origin(f.annotation) is Literal and len(typing.get_args(f.annotation)) == 1:
            out.add(typing.get_args(f.annotation)[0])
    return out


def _models_at(model: type[BaseModel], loc: tuple[Any, ...]) -> list[type[BaseModel]]:
    """The models that may hold the value at a raw pydantic location ``loc`` (list indices skipped; a union's branch
    tag, a class name or a discriminator value, narrows the alternatives to that branch)."""
    models = [model]
    for step in loc:
        if isinstance(step, int):
            continue
        nxt: list[type[BaseModel]] = []
        for m in models:
            if step in m.model_fields:
                nxt += _inner_models(m.model_fields[step].annotation)
        if not nxt:
            nxt = [m for m in models if m.__name__ == step or step in _tags(m)]
        models = nxt or models
    return models


def _known_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """Field names of the model that holds the key at ``loc`` (its last element is the unknown key)."""
    return sorted({k for m in _models_at(model, loc[:-1]) for k in m.model_fields})


def _field_name(loc: tuple[Any, ...]) -> str:
    """``arms[0].base.xyz`` from a cleaned pydantic location."""
    out = ""
    for step in loc:
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else str(step))
    return out


def _clean_loc(loc: tuple[Any, ...], model: type[BaseModel] | None) -> tuple[Any, ...]:
    """Drop pydantic's union-branch tags (``list[...]``, ``InertiaSchema``, ``literal[...]``) from a location."""
    names = set()
    if model is not None:
        stack = [model]
        seen: set[type] = set()
        while stack:
            m = stack.pop()
            if m in seen:
                continue
            seen.add(m)
            for name, f in m.model_fields.items():
                names.add(name)
                stack += _inner_models(f.annotation)
    out = []
    for step in loc:
        if isinstance(step, int) or step in names:
            out.append(step)
    return tuple(out)


_TYPE_ERRORS = {"model_type": "", "list_type": "a list", "dict_type": "a mapping", "string_type": "a string",
                "bool_type": "true or false", "float_type": "a number", "int_type": "an integer"}
"""Pydantic's wrong-type errors and what they expect (``model_type``: the model's :func:`model_form`)."""


def _summary(doc: str | None) -> str:
    """A docstring's first paragraph as one line (a table's description; its first line alone was cut mid-sentence)."""
    first = (doc or "").strip().split("\n\n")[0]
    return " ".join(line.strip() for line in first.splitlines())


_BOUND_NOTES = {"samples": "K uniform samples on [0, T], both ends included; at least 3 for a line that moves"}
"""What a field's lower bound means, said with it (a task of 1 sample, told '>= 2', would next be told 3)."""


def _models_named(model: type[BaseModel] | None) -> dict[str, type[BaseModel]]:
    """Every model reachable from ``model``, by class name."""
    out: dict[str, type[BaseModel]] = {}
    stack = [model] if model is not None else []
    while stack:
        m = stack.pop()
        if m.__name__ in out:
            continue
        out[m.__name__] = m
        for f in m.model_fields.values():
            stack += _inner_models(f.annotation)
    return out


def _expected(err: dict[str, Any], model: type[BaseModel] | None = None) -> str:
    ctx = err.get("ctx") or {}
    kind = err["type"]
    if kind == "model_type":
        inner = _models_named(model).get(str(ctx.get("class_name")))
        return model_form(inner) if inner is not None else "a mapping"
    if kind in _TYPE_ERRORS:
        return _TYPE_ERRORS[kind]
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        sym = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values()))
        said = f"a number {sym} {bound:g}" if isinstance(bound, (int, float)) else f"a value {sym} {bound}"
        note = _BOUND_NOTES.get(str(err["loc"][-1])) if err.get("loc") else None
        return f"{said} ({note})" if note and kind == "greater_than_equal" else said
    if kind == "finite_number":
        return "a finite number"
    if kind in ("float_type", "int_type", "float_parsing", "int_from_float"):
        return "an integer" if kind.startswith("int") else "a number"
    if kind in ("string_too_short", "string_too_long"):
        short = kind == "string_too_short"
        n = ctx.get("min_length" if short else "max_length")
        return f"a text of {'at least' if short else 'at most'} {n} character{'' if n == 1 else 's'}"
    if kind in ("too_short", "too_long"):
        n = ctx.get("min_length" if kind == "too_short" else "max_length")
        exact = model is not None and _list_lengths(model, tuple(err["loc"])) == (n, n)
        bound = "exactly" if exact else "at least" if kind == "too_short" else "at most"
        return f"{bound} {n} item{'' if n == 1 else 's'}"
    if kind == "literal_error":
        return f"one of {ctx.get('expected')}"
    if kind == "missing":
        return "a value (required)"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    msg = err["msg"]
    return msg[0].lower() + msg[1:] if msg else kind


def _list_lengths(model: type[BaseModel], loc: tuple[Any, ...]) -> tuple[int | None, int | None]:
    """The (min, max) items of the list at a raw pydantic location ``loc`` (a field, or an item of a list field
    for the indices after its name), from its constraints; (None, None) where no model field is found there."""
    loc = _clean_loc(loc, model)
    last = max((n for n, step in enumerate(loc) if isinstance(step, str)), default=None)
    if last is None:
        return None, None
    for m in _models_at(model, loc[:last]):
        field = m.model_fields.get(loc[last])
        if field is None:
            continue
        node: Any = field
        for _ in loc[last + 1:]:  # an item of the list (of lists ...)
            node = _list_item(node)
        found = list(_length_limits(node))
        lo = next((c.min_length for c in found if getattr(c, "min_length", None) is not None), None)
        hi = next((c.max_length for c in found if getattr(c, "max_length", None) is not None), None)
        return lo, hi
    return None, None


def _list_item(node: Any) -> Any:
    """The item annotation of the list annotation (or field) ``node``: through ``Annotated`` and the list branch
    of a union; None when it is no list."""
    node = _bare(node.annotation if isinstance(node, FieldInfo) else node)
    if get_origin(node) in (Union, UnionType):
        node = next((_bare(a) for a in get_args(node) if get_origin(_bare(a)) is list), None)
    return get_args(node)[0] if get_origin(node) is list else None


def _bare(node: Any) -> Any:
    """``node`` without its ``Annotated`` wrappers."""
    while get_origin(node) is Annotated:
        node = get_args(node)[0]
    return node


def _length_limits(node: Any) -> Iterator[Any]:
    """The constraint objects of a field (its metadata, an ``Annotated`` or ``Optional`` annotation's), outermost
    first: the list's own before its items'."""
    if isinstance(node, FieldInfo):
        yield from node.metadata
        yield from _length_limits(node.annotation)
        return
    for item in getattr(node, "__metadata__", ()):
        yield from _length_limits(item) if isinstance(item, FieldInfo) else (item,)
    if get_origin(node) in (Union, UnionType):
        for arg in get_args(node):
            yield from _length_limits(arg)
    elif get_origin(node) is Annotated:
        yield from _length_limits(get_args(node)[0])


def _priority(err: dict[str, Any]) -> tuple[int, int]:
    """Order errors so that the most telling one is reported: unknown key, missing, range, then type."""
    if err["type"] in ("extra_forbidden", "missing"):
        return (0 if err["type"] == "extra_forbidden" else 1), -len(err["loc"])
    return 2, -len(err["loc"]) * 10 + (0 if err["type"] == "value_error" else 1 if "type" not in err["type"] else 2)


def _union_error(err: dict[str, Any], model: type[BaseModel]) -> tuple[str, str] | None:
    """(key, detail) of an error on a discriminated union's entry: its tag (``shape``) missing or unknown, or the
    entry not a mapping; None for other errors."""
    kind, ctx, raw = err["type"], err.get("ctx") or {}, err.get("input")
    if kind == "model_attributes_type":
        forms = dict.fromkeys(model_form(m) for m in _models_at(model, tuple(err["loc"])))
        return "", f"got {_short(raw)}; expected {' or '.join(forms) or 'a mapping'}"
    if kind not in ("union_tag_invalid", "union_tag_not_found"):
        return None
    key = str(ctx.get("discriminator", "")).strip("'")
    tags = [t for m in _models_at(model, tuple(err["loc"])) for t in _tags(m) if key in m.model_fields]
    expected = f"one of {', '.join(map(str, dict.fromkeys(tags)))}"
    if kind == "union_tag_not_found" or not isinstance(raw, dict) or key not in raw:
        return key, f"missing; expected {expected}"
    return key, f"got {_short(raw[key])}; expected {expected}"


def _missing(model: type[BaseModel], loc: tuple[Any, ...]) -> str:
    """What the missing field at the raw location ``loc`` should hold (:attr:`Strict.expects`, else a value)."""
    for m in _models_at(model, loc[:-1]):
        said = getattr(m, "expects", {}).get(loc[-1])
        if said:
            return f"missing; expected {said}"
    return "missing; expected a value (required)"


def translate(exc: ValidationError, model: type[BaseModel], source: str | Path | None,
              prefix: str = "", joiner: str = ".") -> InputFileError:
    """The one-line :class:`InputFileError` of the most telling error of a pydantic ValidationError."""
    errors: list[dict[str, Any]] = sorted((dict(e) for e in exc.errors(include_url=False)), key=_priority)
    err = errors[0]
    union = _union_error(err, model)
    if union is not None:
        field = _field_name((*_clean_loc(tuple(err["loc"]), model), *([union[0]] if union[0] else [])))
        field = f"{prefix}{joiner}{field}" if prefix and field else prefix or field
        return InputFileError(union[1], source=source, field=field or None)
    if err["type"] == "extra_forbidden":  # the unknown key itself may also be a field name elsewhere
        loc = (*_clean_loc(tuple(err["loc"][:-1]), model), err["loc"][-1])
    else:
        loc = _clean_loc(tuple(err["loc"]), model)
    field = _field_name(loc)
    if prefix:
        field = f"{prefix}{joiner}{field}" if field else prefix
    if err["type"] == "extra_forbidden":
        key = str(err["loc"][-1])
        known = _known_keys(model, tuple(err["loc"]))
        field = _field_name(loc[:-1])
        if prefix:
            field = f"{prefix}{joiner}{field}" if field else prefix
        close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return InputFileError(f"unknown key {key!r}{hint} (expected one of: {', '.join(known)})", source=source,
                              field=field or None)
    if err["type"] == "missing":
        return InputFileError(_missing(model, tuple(err["loc"])), source=source, field=field)
    expected = _expected(err, model)
    if err["type"] in _TYPE_ERRORS:  # a union: every alternative at this place, once each
        here = [e for e in errors if e["type"] in _TYPE_ERRORS and _clean_loc(tuple(e["loc"]), model) == loc]
        expected = " or ".join(dict.fromkeys(_expected(e, model) for e in here))
    detail = f"got {_short(err.get('input'))}; expected {expected}"
    if err["type"] == "value_error":
        detail = _expected(err)
        named = re.fullmatch(r"([a-z_][a-z0-9_]*): (.+)", detail, flags=re.DOTALL)
        if named is not None and not loc:  # a whole-mapping rule that names its field ("mass: missing; ...")
            field, detail = f"{field}{joiner}{named.group(1)}" if field else named.group(1), named.group(2)
    return InputFileError(detail, source=source, field=field or None)


def validate(kind: str, data: Any, source: str | Path | None, prefix: str = "", joiner: str = ".") -> BaseModel:
    """Validate a raw mapping (from YAML or a CSV row) against the schema of ``kind``.

    Raises:
        InputFileError: naming the file, the field, the value got and what was expected.
    """
    schema = SCHEMAS[kind]
    if isinstance(schema, dict):  # objects: one schema per shape
        shape = data.get("shape", "polygon") if isinstance(data, dict) else None
        if not isinstance(shape, str) or shape not in schema:
            raise InputFileError(f"got {_short(shape)}; expected one of {', '.join(schema)}", source=source,
                                 field="shape")
        schema = schema[shape]
    if not isinstance(data, dict):
        raise InputFileError(f"got {_short(data)}; expected a mapping", source=source, field=prefix or None)
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        raise translate(exc, schema, source, prefix, joiner) from None


def validate_rows(kind: str, rows: list[dict[str, Any]], source: str | Path | None, prefixes: list[str],
                  joiner: str = ".") -> None:
    """Validate many rows of one kind at once (one pydantic call); the first bad row is reported as by
    :func:`validate`, with its prefix (``line 12``)."""

    schema = SCHEMAS[kind]
    assert not isinstance(schema, dict)
    adapter = _ADAPTERS.get(kind)
    if adapter is None:
        adapter = _ADAPTERS[kind] = TypeAdapter(list[schema])  # type: ignore[valid-type]
    try:
        adapter.validate_python(rows)
    except ValidationError as exc:
        first = min(int(e["loc"][0]) for e in exc.errors(include_url=False) if e["loc"])
        validate(kind, rows[first], source, prefixes[first], joiner)
        raise InputFileError(f"row {first + 1} does not match the {kind} schema", source=source) from None


_ADAPTERS: dict[str, Any] = {}


# ---------------------------------------------------------------------------------------------- generated docs
def json_schemas() -> dict[str, dict[str, Any]]:
    """JSON Schema (draft 2020-12, as pydantic writes it) of every kind."""
    out: dict[str, dict[str, Any]] = {}
    for kind, schema in SCHEMAS.items():
        if isinstance(schema, dict):
            defs: dict[str, Any] = {}
            variants = []
            for model in schema.values():
                js = model.model_json_schema(ref_template="#/$defs/{model}")
                defs.update(js.pop("$defs", {}))
                defs[model.__name__] = js
                variants.append({"$ref": f"#/$defs/{model.__name__}"})
            out[kind] = {"title": "mag object file", "anyOf": variants, "$defs": defs}
        else:
            js = schema.model_json_schema()
            js["title"] = f"mag {kind} {'row' if kind == 'candidates' else 'file'}"
            out[kind] = _with_bare_list(schema, js)
        out[kind]["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return out


def _with_bare_list(model: type[BaseModel], js: dict[str, Any]) -> dict[str, Any]:
    """The JSON Schema of a file kind whose file may also be a bare list (:attr:`Strict.list_file`): either form."""
    key = getattr(model, "list_file", None)
    if not key:
        return js
    defs = js.pop("$defs", {})
    title = js.pop("title")
    defs[model.__name__] = js
    return {"title": title, "anyOf": [{"$ref": f"#/$defs/{model.__name__}"}, js["properties"][key]], "$defs": defs}


def _discriminated(annotation: Any) -> tuple[str, list[type[BaseModel]]] | None:
    """(discriminator key, models) of a discriminated union anywhere in an annotation (through Optional, list,
    Annotated), else None."""
    if typing.get_origin(annotation) is Annotated:
        base, *meta = typing.get_args(annotation)
        for m in meta:
            key = getattr(m, "discriminator", None)
            if isinstance(key, str):
                return key, _inner_models(base)
        return _discriminated(base)
    for arg in typing.get_args(annotation):
        found = _discriminated(arg)
        if found is not None:
            return found
    return None


_KEYS = ("ge", "gt", "le", "lt", "min_length", "max_length")
_SYM = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<", "min_length": "len >=", "max_length": "len <="}


def _constraints(annotation: Any, found: list[str], desc: list[str]) -> None:
    """Collect range texts and descriptions from Annotated metadata, through Optional/Union/list."""
    if typing.get_origin(annotation) is Annotated:
        for m in typing.get_args(annotation)[1:]:
            _meta(m, found, desc)
        _constraints(typing.get_args(annotation)[0], found, desc)
        return
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is list:
        inner: list[str] = []
        _constraints(args[0], inner, desc)
        found += [f"each {t}" for t in inner]
    elif origin is dict:
        inner = []
        _constraints(args[1], inner, desc)
        found += [f"each value {t}" for t in inner]
    else:
        for arg in args:
            _constraints(arg, found, desc)


def _meta(m: Any, found: list[str], desc: list[str]) -> None:
    for sub in getattr(m, "metadata", []) or []:
        _meta(sub, found, desc)
    for k in _KEYS:
        v = getattr(m, k, None)
        if v is not None and not callable(v):
            found.append(f"{_SYM[k]} {v:g}" if isinstance(v, (int, float)) else f"{_SYM[k]} {v}")
    d = getattr(m, "description", None)
    if isinstance(d, str) and d:
        desc.append(d)


def _field_rows(model: type[BaseModel], prefix: str = "") -> list[str]:
    rows = []
    for name, f in model.model_fields.items():
        key = f"{prefix}{name}"
        found: list[str] = []
        desc: list[str] = [f.description] if f.description else []
        for m in f.metadata:
            _meta(m, found, desc)
        _constraints(f.annotation, found, desc)
        inner = [] if _discriminated(f.annotation) else _inner_models(f.annotation)  # entries: tables of their own
        rng = ", ".join(dict.fromkeys(found)).replace("each each", "each")
        for n in (2, 3, 4):
            rng = rng.replace(f"len >= {n}, len <= {n}", f"len {n}").replace(f"len >= {n}, each len <= {n}",
                                                                              f"each len {n}")
        extra = f.json_schema_extra if isinstance(f.json_schema_extra, dict) else {}
        default = ("required" if f.is_required() else f"`{f.default!r}`" if f.default is not None
                   else str(extra.get(DEFAULT_KEY, "none")))
        if inner:
            desc.append(_summary(inner[0].__doc__))
        kind = _plain_type(f.annotation)
        rows.append(f"| `{key}` | {kind} | {rng} | {default} | {'; '.join(dict.fromkeys(desc))} |")
        for m in inner:
            if m is not model and len(prefix) < 40:
                rows += _field_rows(m, prefix=f"{key}.")
    return rows


def _plain_type(annotation: Any) -> str:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Annotated:
        union = _discriminated(annotation)
        if union is not None and typing.get_origin(args[0]) is not list:
            key, models = union
            return "mapping by `" + key + "`: " + ", ".join(f"`{t}`" for m in models for t in sorted(_tags(m))
                                                            if key in m.model_fields)
        return _plain_type(args[0])
    if origin is list:
        return f"list of {_plain_type(args[0])}"
    if origin is dict:
        return f"map {_plain_type(args[0])} -> {_plain_type(args[1])}"
    if origin is Literal:
        return " or ".join(f"`{a}`" for a in args)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return f"{annotation.__name__.removesuffix('Schema')} (below)"
    if args:  # Union / Optional
        return " or ".join(dict.fromkeys(_plain_type(a) for a in args if a is not type(None)))
    return {"float": "number", "int": "integer", "str": "text", "bool": "true/false"}.get(
        getattr(annotation, "__name__", ""), getattr(annotation, "__name__", str(annotation)))


def reference_tables() -> str:
    """Markdown reference tables of every input kind, generated from the schemas."""
    out = []
    for kind, schema in SCHEMAS.items():
        models = list(schema.values()) if isinstance(schema, dict) else [schema]
        for model in models:
            shape = next((k for k, v in schema.items() if v is model), "") if isinstance(schema, dict) else ""
            title = f"{kind} (`shape: {shape}`)" if shape else kind
            doc = _summary(model.__doc__)
            out += [f"#### {title}", "", doc, "", "| key | type | range | default | meaning |", "|---|---|---|---|---|",
                    *_field_rows(model), ""]
            out += _entry_tables(kind, model)
    return "\n".join(out).rstrip() + "\n"


def _entry_tables(kind: str, model: type[BaseModel]) -> list[str]:
    """The tables of the entries of a discriminated list (:attr:`Strict.list_file`), one per tag: ``environment
    (`shape: box`)``, ...; nothing for other models."""
    key = getattr(model, "list_file", None)
    union = _discriminated(model.model_fields[key].annotation) if key else None
    if union is None:
        return []
    tag_key, models = union
    out: list[str] = []
    for m in models:
        tag = ", ".join(str(t) for t in sorted(_tags(m)) if tag_key in m.model_fields)
        doc = _summary(m.__doc__)
        out += [f"#### {kind} (`{tag_key}: {tag}`)", "", doc, "", "| key | type | range | default | meaning |",
                "|---|---|---|---|---|", *_field_rows(m), ""]
    return out


README_BEGIN = "<!-- schema tables: generated by `python -m mag.inputs.schemas`; do not edit -->"
README_END = "<!-- end of schema tables -->"


def render_readme(text: str) -> str:
    """docs/inputs.md text with the block between the markers replaced by :func:`reference_tables`."""
    head, sep, rest = text.partition(README_BEGIN)
    if not sep:
        raise ValueError("README has no schema-table marker")
    _, sep2, tail = rest.partition(README_END)
    if not sep2:
        raise ValueError("README has no end-of-schema-table marker")
    return f"{head}{README_BEGIN}\n\n{reference_tables()}\n{README_END}{tail}"


def write_all(root: Path) -> list[Path]:
    """Write docs/schemas/<kind>.schema.json and the tables of docs/inputs.md under ``root``; returns the files."""

    out_dir = root / "docs" / "schemas"
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for kind, js in json_schemas().items():
        p = out_dir / f"{kind}.schema.json"
        p.write_text(json.dumps(js, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        written.append(p)
    readme = root / "docs" / "inputs.md"
    readme.write_text(render_readme(readme.read_text(encoding="utf-8")), encoding="utf-8")
    written.append(readme)
    return written


if __name__ == "__main__":  # pragma: no cover - maintenance script
    for p in write_all(Path(__file__).resolve().parents[2]):
        print(f"wrote {p}")
