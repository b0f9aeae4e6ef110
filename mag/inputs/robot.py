"""Robot models: URDF + optional YAML sidecar into one Pinocchio Model, EE frame, payload fusion."""

from __future__ import annotations

import enum
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag import tolerances as tol
from mag.exceptions import FrameNotFound, InputFileError, ModelError, UsageError
from mag.inputs._yaml import as_choice, as_float, load_yaml_mapping
from mag.inputs.data import data_root, resolve
from mag.inputs.gripper import Gripper, check_finger_travel, gripper_from_mapping
from mag.inputs.pose import Pose, read_pose
from mag.inputs.robot_library import urdf_for
from mag.inputs.schemas import validate
from mag.inputs.space import TaskSpace
from mag.quiet import quiet_stderr

TOOL_FRAME = "mag_tool"
"""Name of the frame mag adds when a TCP offset is given."""


class IKKind(str, enum.Enum):
    """Inverse-kinematics solver a robot uses."""

    AUTO = "auto"
    """Analytic 3R where the chain is one, else EAIK where it applies, else numerical."""
    ANALYTIC_3R = "analytic_3r"
    EAIK = "eaik"
    NUMERICAL = "numerical"


@dataclass
class Robot:
    """A serial arm loaded into Pinocchio, with the tool frame and payload slot.

    ``model`` and ``data`` are built once and reused; :func:`set_payload` assigns
    ``arm inertia + payload`` to the last joint's body in place (no model rebuild).

    Attributes:
        name: Robot name.
        model: Pinocchio model (armature included, base placed in the world).
        data: Pinocchio data of ``model``, reused by every computation.
        ee_frame: Name of the tool frame.
        ee_frame_id: Its Pinocchio frame id.
        payload_joint: Joint whose body carries the grasped object (parent of the tool frame).
        arm_inertia: The arm's own inertia of that body (kept to undo payloads).
        task_space: Task space the arm works in: ``planar`` arms (sidecar) accept planar tasks only;
            ``spatial`` (default) arms accept either.
        ik: IK solver kind.
        source: URDF path.
        base_in_world: Placement of the arm's base (its root joints' parent) in the world.
        warnings: Non-fatal remarks from loading.
        srdf, package_dirs: Where the collision model's SRDF and meshes are (sidecar; None: the defaults
            of :func:`mag.feasibility.collisions.arm_collisions`).
        mount: ``"plane"``: the plane z = 0 of the base frame is an obstacle for the moving links; ``"none"``.
        gripper: The gripper on the tool frame (sidecar ``gripper:``), None for a bare flange.
        ik_source: The sidecar whose ``ik:`` chose ``ik`` (named by an error of that solver); None: the caller's
            option, or the default.
    """

    name: str
    model: pin.Model
    data: pin.Data
    ee_frame: str
    ee_frame_id: int
    payload_joint: int
    arm_inertia: pin.Inertia
    task_space: TaskSpace = TaskSpace.SPATIAL
    ik: IKKind = IKKind.AUTO
    source: Path | None = None
    base_in_world: pin.SE3 = field(default_factory=pin.SE3.Identity)
    warnings: list[str] = field(default_factory=list)
    srdf: Path | None = None
    package_dirs: tuple[Path, ...] | None = None
    mount: str = "plane"
    gripper: Gripper | None = None
    ik_source: Path | None = None

    @property
    def ik_field(self) -> tuple[Path | None, str]:
        """The file and field an error of the chosen IK solver names: the sidecar's ``ik``, else the URDF and the
        caller's ``ik option`` (:class:`RobotOptions`; a sweep entry's ``ik``)."""
        if self.ik_source is not None:
            return self.ik_source, "ik"
        return self.source, "ik" if self.ik is IKKind.AUTO else "ik option"

    @property
    def nq(self) -> int:
        """Configuration size."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Velocity size (joint count for revolute/prismatic joints)."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints, in velocity order."""
        return [str(n) for n in list(self.model.names)[1:]]


def set_payload(robot: Robot, mass: float, com_in_ee: NDArray[np.float64], inertia_in_ee: NDArray[np.float64]) -> None:
    """Fuse a rigid payload into the last body: ``inertia = arm + payload`` (in place).

    Args:
        robot: The robot; its model's inertia of ``payload_joint`` is overwritten.
        mass: Payload mass in [kg] (0 removes the payload).
        com_in_ee: (3,) payload COM in the tool frame [m] (for a grasp at r_p: ``-R_g^T r_p``).
        inertia_in_ee: (3, 3) payload inertia about its COM, tool-frame axes [kg m^2].
    """
    if mass == 0.0:
        robot.model.inertias[robot.payload_joint] = robot.arm_inertia.copy()
        return
    robot.model.inertias[robot.payload_joint] = robot.arm_inertia + payload_inertia(robot, mass, com_in_ee,
                                                                                    inertia_in_ee)


def payload_inertia(robot: Robot, mass: float, com_in_ee: NDArray[np.float64], inertia_in_ee: NDArray[np.float64]
                    ) -> pin.Inertia:
    """The payload of :func:`set_payload` (mass [kg], COM [m] and inertia about it [kg m^2] in the tool frame) as a
    spatial inertia in the frame of ``robot.payload_joint``: what fusing adds to that body."""
    payload = pin.Inertia(float(mass), np.asarray(com_in_ee, dtype=float), np.asarray(inertia_in_ee, dtype=float))
    return robot.model.frames[robot.ee_frame_id].placement.act(payload)


def clear_payload(robot: Robot) -> None:
    """Restore the arm's own inertia of the last body."""
    robot.model.inertias[robot.payload_joint] = robot.arm_inertia.copy()


def frame_names(model: pin.Model) -> list[str]:
    """All frame names of a model, in model order."""
    return [str(f.name) for f in model.frames]


def frame_id(model: pin.Model, name: str, source: Path | str | None = None, field_name: str = "ee_frame") -> int:
    """Frame id of ``name``, raising :class:`FrameNotFound` with the valid names (Pinocchio returns an
    out-of-range id instead of raising)."""
    if not model.existFrame(name):
        valid = [n for n in frame_names(model) if n != "universe"]
        raise FrameNotFound(name, valid, source=source, field=field_name)
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    preferred = [i for i in matches if model.frames[i].type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
    return int((preferred or matches)[0])


def check_urdf_xml(path: Path) -> None:
    """Raise unless ``path`` is an existing, well-formed URDF XML file with at least one link."""
    if not path.is_file():
        raise InputFileError.missing(path, "a URDF file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputFileError(f"malformed XML: {exc}", source=path) from None
    if root.tag != "robot":
        raise InputFileError(f"root element <{root.tag}>; expected <robot>", source=path)
    if root.find("link") is None:
        raise InputFileError("no <link> element; expected a URDF robot", source=path)


def _check_link_inertials(path: Path) -> list[str]:
    """Check each <inertial> for a negative mass or an inertia with a negative principal moment.

    A singular (zero or rod-like) inertia with a positive mass is accepted with a warning: real
    URDFs carry point masses. Returns the warnings.
    """
    warnings: list[str] = []
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"link {link.get('name')!r}"
        m_el, i_el = inertial.find("mass"), inertial.find("inertia")
        try:
            mass = float(m_el.get("value", "")) if m_el is not None else 0.0
        except (TypeError, ValueError):
            raise InputFileError("mass value is not a number; expected kg", source=path, field=where) from None
        if not np.isfinite(mass) or mass < 0.0:
            raise ModelError(f"mass {mass}; expected a non-negative mass in kg", source=path, field=where)
        if i_el is None:
            continue
        try:
            v = {k: float(i_el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        except ValueError:
            raise InputFileError("inertia value is not a number; expected kg m^2", source=path, field=where) from None
        I = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
        eig = np.linalg.eigvalsh(I)
        if eig[0] < -tol.URDF_INERTIA_EIGEN:
            raise ModelError(
                f"inertia eigenvalues {np.round(eig, 9).tolist()}; expected a positive-definite inertia in kg m^2",
                source=path,
                field=where,
            )
        if mass > 0.0 and eig[0] <= tol.URDF_INERTIA_EIGEN:
            warnings.append(f"{where}: singular inertia (principal moments {np.round(eig, 9).tolist()} kg m^2)")
    return warnings


def _check_joints(path: Path) -> None:
    """Check each moving <joint>: a finite non-zero axis, lower and upper limits (revolute, prismatic) finite and
    ordered, non-negative effort/velocity."""
    root = ET.parse(path).getroot()
    for joint in root.iter("joint"):
        kind = joint.get("type", "")
        if kind not in ("revolute", "continuous", "prismatic"):
            continue
        where = f"joint {joint.get('name')!r}"
        axis_el = joint.find("axis")
        if axis_el is not None:
            text = axis_el.get("xyz", "1 0 0")
            try:
                axis = np.array([float(v) for v in text.split()])
            except ValueError:
                axis = np.array([])
            if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-9:
                raise ModelError(f"axis {text!r}; expected three finite numbers, not all zero", source=path,
                                 field=where)
        lim = joint.find("limit")
        if kind != "continuous":  # URDF reads a missing lower/upper as 0: the joint could not move
            missing = [k for k in ("lower", "upper") if lim is None or lim.get(k) is None]
            if missing:
                unit = "rad, or type continuous" if kind == "revolute" else "m"
                what = "no <limit>" if lim is None else f"<limit> without {' and '.join(missing)}"
                raise ModelError(f"{what} (URDF reads it as 0); expected lower and upper in {unit}", source=path,
                                 field=where)
        if lim is None:
            continue
        vals: dict[str, float] = {}
        for key in ("lower", "upper", "effort", "velocity"):
            raw = lim.get(key)
            if raw is None:
                continue
            try:
                vals[key] = float(raw)
            except ValueError:
                raise InputFileError(f"limit {key}={raw!r}; expected a number", source=path, field=where) from None
            if np.isnan(vals[key]):
                raise ModelError(f"limit {key}={raw!r}; expected a number", source=path, field=where)
        if kind != "continuous" and "lower" in vals and "upper" in vals and vals["lower"] > vals["upper"]:
            raise ModelError(f"limits lower={vals['lower']:g} > upper={vals['upper']:g}; expected lower <= upper",
                             source=path, field=where)
        for key in ("effort", "velocity"):
            if vals.get(key, 0.0) < 0:
                raise ModelError(f"limit {key}={vals[key]:g}; expected a non-negative {key}", source=path, field=where)


def sidecar_path(urdf: Path) -> Path:
    """The sidecar YAML next to a URDF: same stem, ``.yaml``."""
    return urdf.with_suffix(".yaml")


@dataclass(frozen=True)
class RobotOptions:
    """What a URDF cannot carry (sidecar YAML fields or CLI options); None means "from the sidecar/default".

    Attributes:
        ee_frame: Tool frame name (default: see :func:`load_robot`).
        tcp: Fixed TCP offset in the URDF tool frame (anything :meth:`Pose.of` accepts).
        base: Pose of the arm's base in the world (anything :meth:`Pose.of` accepts).
        armature: Reflected rotor inertia, scalar or one per velocity [kg m^2].
        locked_joints: Joint name -> value [rad or m] of joints to lock; joints off the chain
            to the EE frame are locked at their neutral value unless given here.
        task_space: Task space override.
        ik: IK solver override.
        srdf: SRDF of the collision model (disabled pairs), for arms example-robot-data does not ship.
        package_dirs: Folders where the URDF's ``package://`` meshes are looked for.
        mount: ``"plane"`` (default) or ``"none"``: the plane the base stands on as an obstacle.
        gripper: The gripper on the tool frame.
    """

    ee_frame: str | None = None
    tcp: Pose | None = None
    base: Pose | None = None
    armature: float | tuple[float, ...] | None = None
    locked_joints: dict[str, float] | None = None
    task_space: TaskSpace | None = None
    ik: IKKind | None = None
    srdf: Path | None = None
    package_dirs: tuple[Path, ...] | None = None
    mount: str | None = None
    gripper: Gripper | None = None

    def __post_init__(self) -> None:
        """Convert the poses to :class:`Pose` (a Pose, an SE3, a 4x4 transform or x,y,z[,r,p,y]) and check the
        other fields' types and values (a :class:`~mag.exceptions.UsageError` naming the field).

        Raises:
            UsageError: an ``ee_frame`` that is not a name, an armature that is not finite non-negative numbers,
                a ``locked_joints`` value that is not a finite number, an unknown task space, IK kind or mount.
        """
        for name in ("tcp", "base"):
            value = getattr(self, name)
            if value is not None:
                try:
                    object.__setattr__(self, name, Pose.of(value))
                except ValueError as exc:
                    raise UsageError(str(exc), field=name) from None
        if self.ee_frame is not None and (not isinstance(self.ee_frame, str) or not self.ee_frame.strip()):
            raise UsageError(f"got {self.ee_frame!r}; expected a frame name (str)", field="ee_frame")
        if self.armature is not None:
            scalar = isinstance(self.armature, (int, float, np.integer, np.floating))
            values: Any = [self.armature] if scalar else self.armature
            if isinstance(values, (str, bytes)) or not isinstance(values, (list, tuple, np.ndarray)) or any(
                    isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating))
                    or not np.isfinite(v) or v < 0 for v in values) or len(values) == 0:
                raise UsageError(f"got {self.armature!r}; expected a finite armature >= 0 in kg m^2, or one per "
                                 "joint velocity", field="armature")
            object.__setattr__(self, "armature", float(values[0]) if scalar else tuple(float(v) for v in values))
        if self.locked_joints is not None:
            if not isinstance(self.locked_joints, dict):
                raise UsageError(f"got {type(self.locked_joints).__name__}; expected a mapping joint name -> value "
                                 "[rad or m]", field="locked_joints")
            for joint, value in self.locked_joints.items():
                if not isinstance(joint, str) or isinstance(value, (bool, np.bool_)) or not isinstance(
                        value, (int, float, np.integer, np.floating)) or not np.isfinite(value):
                    raise UsageError(f"got {joint!r}: {value!r}; expected a joint name and a finite value [rad or m]",
                                     field=f"locked_joints.{joint}")
            object.__setattr__(self, "locked_joints", {k: float(v) for k, v in self.locked_joints.items()})
        for name, kind in (("task_space", TaskSpace), ("ik", IKKind)):
            value = getattr(self, name)
            if value is not None:
                try:
                    object.__setattr__(self, name, kind(value))
                except ValueError:
                    accepted = ", ".join(repr(c.value) for c in kind)
                    raise UsageError(f"got {value!r}; expected one of {accepted}", field=name) from None
        if self.mount is not None and self.mount not in ("plane", "none"):
            raise UsageError(f"got {self.mount!r}; expected 'plane' or 'none'", field="mount")


SIDECAR_FIELDS = ("ee_frame", "tcp", "base", "armature", "locked_joints", "task_space", "ik", "srdf", "package_dirs",
                  "mount", "gripper")
"""Fields a robot sidecar YAML (or a sweep's robot entry) may set."""


def option_key(field_name: str | None, keys: Iterable[str]) -> str | None:
    """The robot option among ``keys`` that an error of the robot loader is about, by the error's field
    (``locked_joints``, ``--lock / locked_joints option``, ``locked_joints.joint1``); None when it is about none
    of them (the URDF's own fault). Lets a scene or sweep file name its own field for the values it set."""
    if not field_name:
        return None
    return next((k for k in keys if field_name == k or field_name.endswith(f"{k} option")
                 or field_name.startswith(f"{k}.") or field_name.startswith(f"{k}[")), None)


def read_sidecar(path: Path) -> RobotOptions:
    """Read a robot sidecar YAML into :class:`RobotOptions`."""
    return options_from_mapping(load_yaml_mapping(path), path)


def options_from_mapping(data: dict[str, Any], path: Path) -> RobotOptions:
    """:class:`RobotOptions` from sidecar fields already read from ``path``, validated by the sidecar
    schema (errors name ``path``)."""

    validate("sidecar", data, path)

    tcp = read_pose(data["tcp"], path, "tcp") if "tcp" in data else None
    base = read_pose(data["base"], path, "base") if "base" in data else None
    armature: float | tuple[float, ...] | None = None
    if "armature" in data:
        raw = data["armature"]
        if isinstance(raw, list):
            armature = tuple(as_float(v, path, f"armature[{i}]", "an armature in kg m^2") for i, v in enumerate(raw))
        else:
            armature = as_float(raw, path, "armature", "an armature in kg m^2")
    locked = None
    if "locked_joints" in data:
        raw = data["locked_joints"]
        if not isinstance(raw, dict):
            raise InputFileError("expected a mapping joint name -> value", source=path, field="locked_joints")
        locked = {str(k): as_float(v, path, f"locked_joints.{k}") for k, v in raw.items()}
    task_space = as_choice(data["task_space"], TaskSpace, path, "task_space") if "task_space" in data else None
    ik = as_choice(data["ik"], IKKind, path, "ik") if "ik" in data else None
    ee = data.get("ee_frame")
    srdf = _sidecar_path(data["srdf"], path, "srdf", file=True) if "srdf" in data else None
    dirs = tuple(_sidecar_path(d, path, f"package_dirs[{i}]", file=False) for i, d in enumerate(data["package_dirs"])
                 ) if "package_dirs" in data else None
    return RobotOptions(
        ee_frame=None if ee is None else str(ee),
        tcp=tcp,
        base=base,
        armature=armature,
        locked_joints=locked,
        task_space=task_space,
        ik=ik,
        srdf=srdf,
        package_dirs=dirs,
        mount=None if data.get("mount") is None else str(data["mount"]),
        gripper=gripper_from_mapping(data["gripper"], path) if data.get("gripper") is not None else None,
    )


def _sidecar_path(value: str, sidecar: Path, field: str, file: bool) -> Path:
    """A path of the sidecar (relative to its folder) that must exist: a file or a folder."""
    target = Path(value) if Path(value).is_absolute() else sidecar.parent / value
    if not (target.is_file() if file else target.is_dir()):
        raise InputFileError(f"{value!r} not found; expected an existing {'file' if file else 'folder'} (relative "
                             "to the sidecar)", source=sidecar, field=field)
    return target


def _merge(a: RobotOptions, b: RobotOptions) -> RobotOptions:
    """Options of ``b`` where set, else ``a``."""
    return RobotOptions(**{k: (getattr(b, k) if getattr(b, k) is not None else getattr(a, k))
                           for k in RobotOptions.__dataclass_fields__})


REVOLUTE_JOINTS = frozenset({"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRUBX", "JointModelRUBY",
                             "JointModelRUBZ", "JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned"})
"""Pinocchio joint models of URDF revolute and continuous joints."""
PRISMATIC_JOINTS = frozenset({"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"})
"""Pinocchio joint models of URDF prismatic joints."""


def joint_unit(model: pin.Model, j: int) -> str:
    """The unit of joint ``j``'s position: ``m`` for a prismatic joint, else ``rad``."""
    return "m" if model.joints[j].shortname() in PRISMATIC_JOINTS else "rad"


def _fixed_depth(model: pin.Model, f: int) -> int:
    """Frames between frame ``f`` and its joint's frame (two per fixed joint: the joint's and the link's)."""
    depth = 0
    for _ in range(model.nframes):
        if f == 0 or model.frames[f].type == pin.FrameType.JOINT:
            break
        f = int(model.frames[f].parentFrame)
        depth += 1
    return depth


def _default_ee_frame(model: pin.Model) -> tuple[str, str]:
    """The tool frame of a URDF no sidecar or option names, and why it was picked: the deepest frame fixed
    (through fixed joints only) to the last joint of the longest revolute chain (documented as
    :data:`mag.inputs.schemas.EE_FRAME_DEFAULT`).

    The longest revolute chain ends at the revolute joint with the most revolute joints from the root
    (ties: fewer prismatic joints, then the later joint); gripper fingers on prismatic joints beyond it
    are not followed. Ties between frames at the same depth go to the later frame. A model without a
    revolute joint takes its deepest joint.
    """
    moving = range(1, model.njoints)
    revolute = [j for j in moving if model.joints[j].shortname() in REVOLUTE_JOINTS]

    def chain(j: int) -> tuple[int, int, int]:
        kinds = [model.joints[int(s)].shortname() for s in model.supports[j] if s > 0]
        n_rev = sum(k in REVOLUTE_JOINTS for k in kinds)
        return n_rev, -(len(kinds) - n_rev), j

    if revolute:
        joint = max(revolute, key=chain)
        why = "the end of the longest revolute chain"
    elif model.njoints > 1:
        joint = max(moving, key=lambda j: (len(model.supports[j]), j))
        why = "the deepest joint; the model has no revolute joint"
    else:
        joint, why = 0, "the world; the model has no moving joint"
    on_joint = [f for f in range(model.nframes) if model.frames[f].parentJoint == joint]
    best = max(on_joint, key=lambda f: (_fixed_depth(model, f), f))
    return str(model.frames[best].name), f"deepest frame fixed to {model.names[joint]}, {why}"


def _prismatic_on_chain(model: pin.Model, fid: int) -> list[str]:
    """Names of the prismatic joints between the root and frame ``fid``."""
    return [str(model.names[j]) for j in model.supports[model.frames[fid].parentJoint]
            if j > 0 and model.joints[j].shortname() in PRISMATIC_JOINTS]


def _zero_limit_warnings(model: pin.Model) -> list[str]:
    """One warning per kind of limit (effort, velocity) that is 0 on some joints: those are not checked."""
    out = []
    for what, limits, check in (("effort", model.effortLimit, "peak |tau| / effort"),
                                ("velocity", model.velocityLimit, "peak |qd| / velocity")):
        zero = [str(model.names[j]) for j in range(1, model.njoints)
                if np.any(np.asarray(limits[model.idx_vs[j]:model.idx_vs[j] + model.nvs[j]]) == 0.0)]
        if zero:
            out.append(f"{what} limit 0 in the URDF for {', '.join(zero)}: saturation ({check}) is not checked "
                       f"for {'it' if len(zero) == 1 else 'them'}")
    return out


def _checked_urdf(urdf: Path) -> list[str]:
    """Check a URDF's XML, inertials and joints (raising on errors); the inertial warnings."""
    check_urdf_xml(urdf)
    warnings = list(_check_link_inertials(urdf))
    _check_joints(urdf)
    return warnings


def load_robot(urdf: Robot | str | Path, options: RobotOptions | None = None, *, sidecar: str | Path | None = None,
               name: str | None = None, default_ee_frame: str | None = None) -> Robot:
    """Load a serial arm from a URDF (+ sidecar YAML next to it, if any) into one Pinocchio model.

    The chain from the root to the EE frame is kept; every other joint is locked with
    ``pinocchio.buildReducedModel`` at its value in ``locked_joints`` (default: neutral). Without an
    ``ee_frame`` (sidecar or option) the tool frame is the deepest frame fixed to the last joint of the
    longest revolute chain. ``Robot.warnings`` names that frame, a prismatic joint on the chain to the
    tool frame, and joints whose effort or velocity limit is 0 (not checked for saturation).

    Args:
        urdf: URDF path, a robot name of :mod:`mag.inputs.robot_library` (``"panda"``, ``"ur5"``,
            ``"planar_3r"``, ...; see :func:`load_robot_by_name_or_path`), or a loaded
            :class:`Robot`, returned as is.
        options: Overrides of the sidecar values.
        sidecar: Sidecar path (default: ``<urdf stem>.yaml`` when it exists).
        name: Robot name (default: the URDF stem, or the given robot name).
        default_ee_frame: The tool frame when neither ``options`` nor the sidecar name one (a named robot's;
            default: the deepest frame of the longest revolute chain). A sidecar's gripper is given in it then.

    Raises:
        InputFileError: missing or malformed file, a bad gripper block. ModelError: bad inertial values, a
            revolute or prismatic joint without lower and upper limits, floating base, bad armature size.
        FrameNotFound: unknown EE frame. UsageError: unknown robot name, or options given with a loaded Robot.
    """
    if isinstance(urdf, Robot):
        if options is not None or sidecar is not None or name is not None:
            raise UsageError("options, sidecar or name given with an already loaded Robot; expected a URDF path or "
                             "robot name with them", field="robot")
        return urdf
    if sidecar is None and name is None and urdf_for(urdf)[1] is not None:
        return load_robot_by_name_or_path(urdf, options)
    urdf = resolve(urdf)
    warnings = _checked_urdf(urdf)
    side, own, opts = _robot_options(urdf, sidecar, options)
    if opts.ee_frame is None and default_ee_frame:
        opts = _merge(opts, RobotOptions(ee_frame=default_ee_frame))
    model = _build_fixed_base_model(urdf)
    _checked_travel(model, opts.gripper, None if options is not None and options.gripper is not None else side, urdf)
    hand = _hand_frame(model, opts, options, own, default_ee_frame)
    model, fid, ee_name = _arm_to_tool_frame(model, opts, options, urdf, side, warnings)
    base = opts.base.to_se3() if opts.base is not None else pin.SE3.Identity()
    if opts.base is not None:
        place_base(model, base)
    payload_joint = int(model.frames[fid].parentJoint)
    if payload_joint == 0:
        raise ModelError(f"frame {ee_name!r} is fixed to the world; expected a frame on a moving link", source=urdf,
                         field="ee_frame")
    gripper = _gripper_in_tool(_checked_gripper(opts.gripper, model, fid, side), model, fid, side, hand)
    return Robot(
        name=name or urdf.stem,
        model=model, data=model.createData(),
        ee_frame=ee_name, ee_frame_id=fid, payload_joint=payload_joint,
        arm_inertia=model.inertias[payload_joint].copy(),
        task_space=opts.task_space or TaskSpace.SPATIAL, ik=opts.ik or IKKind.AUTO,
        source=urdf, base_in_world=base, warnings=warnings,
        srdf=opts.srdf, package_dirs=opts.package_dirs,
        mount=opts.mount or "plane", gripper=gripper,
        ik_source=side if own.ik is not None and (options is None or options.ik is None) else None,
    )


def _hand_frame(model: pin.Model, opts: RobotOptions, caller: RobotOptions | None, own: RobotOptions,
                default_ee_frame: str | None) -> tuple[str, pin.SE3] | None:
    """The frame the sidecar's gripper is given in, when the caller moved the tool frame from it (an ``--ee-frame``
    or ``--tcp`` of the caller's): the sidecar's (``own``) tool frame (its ``ee_frame``, else ``default_ee_frame``,
    else the default of the full ``model``) and its ``tcp``; None when there is nothing to move (no gripper, one the
    caller gives, in the caller's tool frame, or the tool frame not moved)."""
    if opts.gripper is None or caller is None or caller.gripper is not None or (caller.ee_frame is None
                                                                                and caller.tcp is None):
        return None
    name = own.ee_frame or default_ee_frame or _default_ee_frame(model)[0]
    return name, own.tcp.to_se3() if own.tcp is not None else pin.SE3.Identity()


def _gripper_in_tool(gripper: Gripper | None, model: pin.Model, fid: int, side: Path,
                     hand_frame: tuple[str, pin.SE3] | None) -> Gripper | None:
    """``gripper`` placed in the tool frame ``fid`` when the caller moved the tool frame from ``hand_frame``, the
    frame the sidecar gives it in (:func:`_hand_frame`: a URDF frame and a TCP), so that its closing axis and the
    point the fingers close about stay on the hand (:meth:`Gripper.in_tool`).

    Raises:
        ModelError: the tool frame is not fixed to the link of the frame the gripper is given in.
    """
    if gripper is None or hand_frame is None:
        return gripper
    hand, tcp = hand_frame
    g = frame_id(model, hand, side, field_name="ee_frame")
    M_g = model.frames[g].placement * tcp
    if int(model.frames[g].parentJoint) != int(model.frames[fid].parentJoint):
        raise ModelError(f"the tool frame {model.frames[fid].name!r} moves apart from {hand!r}, the frame the gripper "
                         "is given in; expected a tool frame on the hand's link", source=side, field="ee_frame")
    P = model.frames[fid].placement.inverse() * M_g
    return gripper.in_tool(P.rotation, P.translation)


def _checked_travel(full: pin.Model, gripper: Gripper | None, side: Path | None, urdf: Path) -> None:
    """Each finger joint of ``gripper`` must open to its share of the full opening within its limits in the URDF's
    ``full`` model (:func:`mag.inputs.gripper.check_finger_travel`), when the robot is loaded (a finger joint the
    URDF lacks, or one not of 1 DoF, is named later); errors name the sidecar ``side`` that gives the gripper, else
    the ``urdf`` (None: the caller's gripper)."""
    if gripper is None or not gripper.finger_joints:
        return
    where = side if side is not None and side.is_file() else urdf
    for name in gripper.finger_joints:
        j = full.getJointId(name) if full.existJointName(name) else 0
        if j == 0 or full.nqs[j] != 1:
            continue
        iq = full.idx_qs[j]
        check_finger_travel(name, gripper.opening[1] / len(gripper.finger_joints), len(gripper.finger_joints),
                            (float(full.lowerPositionLimit[iq]), float(full.upperPositionLimit[iq])), where)


def _checked_gripper(gripper: Gripper | None, model: pin.Model, fid: int, side: Path) -> Gripper | None:
    """``gripper`` when its finger joints are locked joints off the chain and its touch links are links of the
    arm's model (after reduction: the fingers are fixed to the tool's joint)."""
    if gripper is None:
        return None
    chain = {str(model.names[j]) for j in range(1, model.njoints)}
    for i, name in enumerate(gripper.finger_joints):
        if name in chain or not model.existFrame(name, pin.FrameType.FIXED_JOINT):
            raise InputFileError(f"{name!r} is not a locked finger joint; expected a joint off the chain to "
                                 f"{model.frames[fid].name} (locked)", source=side, field=f"gripper.finger_joints[{i}]")
    links = [str(f.name) for f in model.frames if f.type == pin.FrameType.BODY]
    for i, name in enumerate(gripper.touch_links):
        if name not in links:
            raise InputFileError(f"unknown link {name!r}; expected one of: {', '.join(links)}", source=side,
                                 field=f"gripper.touch_links[{i}]")
    return gripper


def _robot_options(urdf: Path, sidecar: str | Path | None, options: RobotOptions | None
                   ) -> tuple[Path, RobotOptions, RobotOptions]:
    """The sidecar path (given, or ``<urdf stem>.yaml``), its own options and those overridden by ``options``."""
    side = Path(sidecar) if sidecar is not None else sidecar_path(urdf)
    if sidecar is not None and not side.is_file():
        raise InputFileError.missing(side, "a robot sidecar YAML")
    own = read_sidecar(side) if side.is_file() else RobotOptions()
    return side, own, own if options is None else _merge(own, options)


def _build_fixed_base_model(urdf: Path) -> pin.Model:
    """Pinocchio's model of the URDF (its stderr noise folded into the error), refusing a floating base."""

    try:
        with quiet_stderr() as noise:
            model = pin.buildModelFromUrdf(str(urdf))
    except (ValueError, RuntimeError) as exc:
        detail = noise.text().strip().splitlines()
        if detail:
            exc = RuntimeError(f"{exc} ({detail[0].strip()})")
        raise InputFileError(f"Pinocchio cannot build a model: {exc}", source=urdf) from None
    for j in range(1, model.njoints):
        if model.joints[j].shortname() in ("JointModelFreeFlyer", "JointModelPlanar"):
            raise ModelError(f"joint {model.names[j]!r} is a {model.joints[j].shortname()[10:]} joint (floating "
                             "base); expected a fixed-base serial arm", source=urdf, field="joint")
    return model


def _arm_to_tool_frame(model: pin.Model, opts: RobotOptions, caller: RobotOptions | None, urdf: Path, side: Path,
                       warnings: list[str]) -> tuple[pin.Model, int, str]:
    """Armature, the chain from the root to the EE frame (other joints locked) and the TCP frame.

    ``caller``: the options the caller gave (the CLI's or the API's, before the sidecar's): an EE frame name or
    an armature from there is blamed on the option, not on the sidecar. Returns (model, tool frame id, name).
    """
    from_option = caller is not None and caller.ee_frame is not None
    ee_name = opts.ee_frame
    if not ee_name:
        ee_name, why = _default_ee_frame(model)
        warnings.append(f"tool frame not given: using {ee_name} ({why}); set ee_frame in a sidecar to choose")
    if from_option:
        fid = frame_id(model, ee_name, urdf, field_name="--ee-frame / ee_frame option")
    else:
        fid = frame_id(model, ee_name, side if opts.ee_frame else urdf)
    if opts.armature is not None:  # before locking: the armature is given per joint of the chain (or the model)
        given = caller is not None and caller.armature is not None
        _set_armature(model, fid, opts.armature, None if given else side,
                      "--armature / armature option" if given else "armature")
    fingers = set(opts.gripper.finger_joints) if opts.gripper is not None else set()
    by_caller = caller is not None and bool(caller.locked_joints)
    lock_field = "--lock / locked_joints option" if by_caller else "locked_joints"
    model = _reduce_to_chain(model, fid, opts.locked_joints or {}, urdf if by_caller else side, warnings, fingers,
                             lock_field)
    fid = frame_id(model, ee_name, side)
    prismatic = _prismatic_on_chain(model, fid)
    if prismatic:
        warnings.append(f"the chain to the tool frame {ee_name} has prismatic joint{'s' if len(prismatic) > 1 else ''} "
                        f"{', '.join(prismatic)} (a gripper finger?): the tool moves with "
                        f"{'it' if len(prismatic) == 1 else 'them'}; set ee_frame to a frame of the arm, or lock "
                        f"{'it' if len(prismatic) == 1 else 'them'} with locked_joints, if that is not meant")
    warnings.extend(_zero_limit_warnings(model))

    if opts.tcp is not None:
        tcp = opts.tcp.to_se3()
        parent = model.frames[fid]
        frame = pin.Frame(TOOL_FRAME, parent.parentJoint, fid, parent.placement * tcp, pin.FrameType.OP_FRAME)
        fid = int(model.addFrame(frame))
        ee_name = TOOL_FRAME
    return model, fid, ee_name


def _set_armature(model: pin.Model, fid: int, armature: float | tuple[float, ...], source: Path | None,
                  field: str = "armature") -> None:
    """Assign the armature [kg m^2] to the full model: one value, one per velocity of the chain root -> EE
    frame (in chain order, before any joint is locked), or one per velocity of the whole model (errors name
    ``source``, the sidecar, and ``field``; None: the caller's option)."""
    chain = [int(j) for j in model.supports[model.frames[fid].parentJoint] if j > 0]
    chain_v = [v for j in chain for v in range(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])]
    arm = np.asarray(armature, dtype=float)
    if arm.ndim > 1 or not np.all(np.isfinite(arm)):
        raise ModelError(f"got {armature!r}; expected finite numbers in kg m^2", source=source, field=field)
    if np.any(arm < 0):
        raise ModelError("expected non-negative armature in kg m^2", source=source, field=field)
    full = np.array(model.armature, dtype=float)
    if arm.ndim == 0:
        full[:] = float(arm)
    elif arm.size == len(chain_v):
        full[chain_v] = arm
    elif arm.size == model.nv:
        full[:] = arm
    else:
        raise ModelError(f"{arm.size} values; expected 1 or {len(chain_v)} (one per joint velocity of the chain to "
                         "the tool frame)", source=source, field=field)
    model.armature = full


def place_base(model: pin.Model, base_in_world: pin.SE3) -> None:
    """Place the arm's base in the world: premultiply the placements of everything on the universe."""
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            model.jointPlacements[j] = base_in_world * model.jointPlacements[j]
    for f in range(model.nframes):
        fr = model.frames[f]
        if fr.parentJoint == 0 and fr.name != "universe":
            fr.placement = base_in_world * fr.placement
            model.frames[f] = fr


def load_robot_by_name_or_path(spec: str | Path, options: RobotOptions | None = None) -> Robot:
    """Load ``spec`` as a URDF path (sidecar next to it) or as a name of :mod:`mag.inputs.robot_library`.

    A path is tried first (relative to the working directory, then to mag's data); a string that
    is not an existing file and has no ``.urdf`` suffix is looked up by name, with the named
    robot's default tool frame unless ``options`` or a sidecar names another.
    """
    urdf, entry = urdf_for(spec)
    if entry is None:
        return load_robot(urdf, options)
    sidecar = sidecar_path(urdf)
    if not sidecar.is_file() and entry.settings is not None:
        sidecar = data_root() / entry.settings  # mag's settings for a robot of example-robot-data
    return load_robot(urdf, options, name=entry.name, sidecar=sidecar if sidecar.is_file() else None,
                      default_ee_frame=entry.ee_frame)


LOCK_SLACK = 1e-3
"""[rad or m] How far past a joint's limit a locked value may be (a limit written rounded in the URDF, such as
1.91986 for 110 deg; the same slack as a current joint state's)."""


def _reduce_to_chain(model: pin.Model, fid: int, locked: dict[str, float], source: Path,
                     warnings: list[str], fingers: set[str] | None = None, field: str = "locked_joints") -> pin.Model:
    """Lock every joint that is not on the chain root -> EE frame (and those named in ``locked``, from ``field``:
    the sidecar's, or the caller's option); the warning names the locked joints but a gripper's ``fingers``
    (opened for the collision checks, not news)."""
    chain = set(int(j) for j in model.supports[model.frames[fid].parentJoint])
    for jname in locked:
        if not model.existJointName(jname):
            valid = [str(n) for n in list(model.names)[1:]]
            raise ModelError(f"unknown joint {jname!r}; expected one of: {', '.join(valid)}", source=source,
                             field=field)
    to_lock = [j for j in range(1, model.njoints) if j not in chain or str(model.names[j]) in locked]
    if not to_lock:
        return model
    q_ref = pin.neutral(model)
    for jname, value in locked.items():
        j = model.getJointId(jname)
        if model.nqs[j] == 2 and model.nvs[j] == 1:  # a continuous joint: locked at an angle, as (cos, sin)
            q_ref[model.idx_qs[j]:model.idx_qs[j] + 2] = np.cos(value), np.sin(value)
            continue
        if model.nqs[j] != 1:
            raise ModelError(f"joint {jname!r} has nq = {model.nqs[j]}; only 1-DoF joints can be locked at a value",
                             source=source, field=field)
        lo, hi = float(model.lowerPositionLimit[model.idx_qs[j]]), float(model.upperPositionLimit[model.idx_qs[j]])
        if lo < hi and not lo - LOCK_SLACK <= value <= hi + LOCK_SLACK:  # lo == hi: limits not given
            raise ModelError(f"joint {jname!r} locked at {value:.10g}, outside its limits [{lo:.10g}, {hi:.10g}] "
                             f"[{joint_unit(model, j)}]; expected a value within them", source=source, field=field)
        q_ref[model.idx_qs[j]] = value
    armature = {str(model.names[j]): model.armature[model.idx_vs[j]:model.idx_vs[j] + model.nvs[j]].copy()
                for j in range(1, model.njoints)}
    reduced = pin.buildReducedModel(model, to_lock, q_ref)
    # Older Pinocchio releases dropped the armature in buildReducedModel: restore it by joint name.
    for j in range(1, reduced.njoints):
        sl = slice(reduced.idx_vs[j], reduced.idx_vs[j] + reduced.nvs[j])
        kept = armature[str(reduced.names[j])]
        if not np.allclose(reduced.armature[sl], kept):
            reduced.armature[sl] = kept
    news = [str(model.names[j]) for j in to_lock if str(model.names[j]) not in (fingers or set())]
    if news:
        warnings.append("locked joints: " + ", ".join(news))
    return reduced
