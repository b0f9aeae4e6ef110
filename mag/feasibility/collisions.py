"""Self-collisions of an arm: the collision geometry of its URDF on the Robot's own reduced chain.

:func:`arm_collisions` builds an :class:`ArmCollisions` once per robot: the URDF's collision
GeometryModel reduced to the same chain, locked at the same joint values and placed at the same base as
the :class:`~mag.inputs.robot.Robot`; its pairs are every pair of geometries minus those an SRDF
disables (or, without a usable SRDF, minus those on adjacent joints). Queries then reuse one
``pin.GeometryData``. Lengths are in metres and placements in the world frame.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mag.exceptions import InputFileError, ModelError, UsageError
from mag.feasibility.convex_bounds import geometry_data
from mag.inputs.gripper import check_finger_travel
from mag.inputs.robot import Robot, place_base, sidecar_path
from mag.inputs.robot_library import example_robot_data_root
from mag.quiet import quiet_stderr

PLACEMENT_MATCH = 1e-9
"""[m or rad] The reduced collision model's joint and frame placements must equal the Robot's within this."""

LinkPair = tuple[str, str]
"""Names of two links (the links carrying two geometries)."""


@dataclass(frozen=True)
class FingerMotion:
    """How a finger geometry moves with the gripper's opening: along ``axis`` (unit, the holding joint's frame)
    by ``opening * share - locked`` [m] from its placement in the reduced model (finger joint at ``locked``)."""

    axis: NDArray[np.float64]
    share: float
    locked: float

    def shift(self, opening: float | None) -> NDArray[np.float64]:
        """(3,) the finger's displacement [m] at ``opening`` [m] from its locked placement (None: zero)."""
        return np.zeros(3) if opening is None else (opening * self.share - self.locked) * self.axis


@dataclass
class ArmCollisions:
    """The arm's collision geometry on the Robot's chain, with the self-collision pairs to check.

    Built by :func:`arm_collisions`; ``model``, ``data`` and ``geom_data`` are created once and reused by
    every query (not thread-safe: one ArmCollisions per thread). A configuration ``q`` is one of the
    Robot's configurations (``robot.nq`` values, the Robot's joint order).

    Attributes:
        robot_name: Name of the Robot it was built for.
        model: The Robot's chain, rebuilt from the URDF with the same locked joints, values and base
            (checked against ``robot.model``; it has no TCP frame).
        data: Pinocchio data of ``model``.
        geom_model: Collision geometry on ``model`` (world frame, metres) with the pairs checked.
        geom_data: Its GeometryData, reused by every query.
        has_geometry: False when the URDF has no collision geometry (every query says "free").
        note: One line on what is checked (the pair rule and the SRDF), or why nothing is.
        srdf: SRDF whose disabled pairs were removed, None when none was used.
        warnings: Remarks from building (no SRDF found, SRDF disabling no pair, ...).
        fingers: Geometry index -> how it moves with the gripper's opening (the Robot's gripper fingers).
    """

    robot_name: str
    model: pin.Model
    data: pin.Data
    geom_model: pin.GeometryModel
    geom_data: pin.GeometryData
    has_geometry: bool
    note: str
    srdf: Path | None = None
    warnings: list[str] = field(default_factory=list)
    fingers: dict[int, FingerMotion] = field(default_factory=dict)

    def link_of(self, geometry: int) -> str:
        """Name of the link (body frame) carrying geometry object ``geometry``."""
        go = self.geom_model.geometryObjects[geometry]
        frame = self.model.frames[go.parentFrame] if go.parentFrame < self.model.nframes else None
        return str(frame.name) if frame is not None else str(go.name)

    def checked_pairs(self) -> list[LinkPair]:
        """Link pairs checked, each once, in pair order (several geometries of a link count once)."""
        return _unique([(self.link_of(p.first), self.link_of(p.second)) for p in self.geom_model.collisionPairs])

    def in_collision(self, q: ArrayLike) -> bool:
        """True when some checked pair intersects at configuration ``q`` [rad or m] (stops at the first)."""
        if not self.has_geometry:
            return False
        return bool(pin.computeCollisions(self.model, self.data, self.geom_model, self.geom_data,
                                          self._config(q), True))

    def colliding_pairs(self, q: ArrayLike) -> list[LinkPair]:
        """Link pairs intersecting at configuration ``q`` [rad or m], each once, in pair order."""
        if not self.has_geometry:
            return []
        pin.computeCollisions(self.model, self.data, self.geom_model, self.geom_data, self._config(q), False)
        return self._hits()

    def first_collisions(self, qs: ArrayLike) -> tuple[int, list[LinkPair]]:
        """The first sample of a joint path ``qs`` (K, nq) in collision and its colliding link pairs.

        Returns ``(-1, [])`` when the whole path is free (or there is no geometry).
        """
        path = np.asarray(qs, dtype=float)
        if path.ndim != 2 or path.shape[1] != self.model.nq:
            raise UsageError(f"joint path of shape {path.shape}; expected (K, {self.model.nq})", field="qs")
        if not self.has_geometry:
            return -1, []
        for k in range(path.shape[0]):
            if pin.computeCollisions(self.model, self.data, self.geom_model, self.geom_data,
                                     self._config(path[k]), True):
                return k, self.colliding_pairs(path[k])
        return -1, []

    def _config(self, q: ArrayLike) -> NDArray[np.float64]:
        """``q`` as a finite (nq,) float vector."""
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.model.nq,) or not np.all(np.isfinite(arr)):
            raise UsageError(f"configuration of shape {arr.shape}; expected {self.model.nq} finite values",
                             field="q")
        return arr

    def _hits(self) -> list[LinkPair]:
        """Colliding link pairs of the last full computeCollisions."""
        out = []
        for k, pair in enumerate(self.geom_model.collisionPairs):
            if self.geom_data.collisionResults[k].isCollision():
                out.append((self.link_of(pair.first), self.link_of(pair.second)))
        return _unique(out)


def _unique(pairs: Sequence[LinkPair]) -> list[LinkPair]:
    """``pairs`` without repeats, in order."""
    return list(dict.fromkeys(pairs))


def arm_collisions(robot: Robot, srdf: str | Path | None = None,
                   package_dirs: Sequence[str | Path] | None = None) -> ArmCollisions:
    """The self-collision model of ``robot``, built once (meshes loaded, pairs chosen).

    The URDF's collision geometry (``pin.buildGeomFromUrdf``) is reduced with the Robot's locked
    joints at the Robot's values (read back from ``robot.model``'s frames, so sidecar and API locks
    alike) and placed at ``robot.base_in_world``; the result is checked against ``robot.model``.
    Pairs: every pair of geometries on different joints (``addAllCollisionPairs``; geometries on one
    joint never move against each other), minus

    * the SRDF's ``disable_collisions`` pairs (``pin.removeCollisionPairs``): ``srdf`` when given,
      else for an example-robot-data URDF the SRDF it ships (``<description>/srdf/<urdf stem>.srdf``,
      or the stem without ``_robot``);
    * when no SRDF is given or found, or the SRDF disables no pair (example-robot-data's kinova):
      the pairs on adjacent joints (one the parent of the other), which touch at their joint by
      construction; a warning says so.

    Args:
        robot: A loaded Robot (its ``source`` URDF is read again).
        srdf: SRDF of the arm (needed for a user URDF to get its disabled pairs).
        package_dirs: Folders resolving ``package://`` mesh paths; default: example-robot-data's for its
            URDFs, else the URDF's folder and its parents.

    Raises:
        InputFileError: a mesh cannot be found or read, or the SRDF is missing or malformed.
        ModelError: the URDF does not reduce to the Robot's chain (other joint names or placements).
    """
    if robot.source is None:
        return _no_geometry(robot, f"robot {robot.name} has no URDF: collisions are not checked")
    urdf = Path(robot.source)
    srdf = srdf if srdf is not None else robot.srdf  # the sidecar's, when the caller names none
    package_dirs = package_dirs if package_dirs is not None else robot.package_dirs
    with quiet_stderr():
        full = pin.buildModelFromUrdf(str(urdf))
    geom = _collision_geometry(full, urdf, package_dirs)
    if geom.ngeoms == 0:
        return _no_geometry(robot, f"{robot.name}: no collision geometry in {urdf.name}: collisions are not checked")
    carried = _carried_by_fingers(robot, full, geom)
    model, geom = _reduce_like(robot, full, geom)
    fingers = {i: carried[str(go.name)] for i, go in enumerate(geom.geometryObjects) if str(go.name) in carried}
    _place_geometry_base(geom, robot.base_in_world)
    _check_same_chain(robot, model)
    srdf_path = Path(srdf) if srdf is not None else _shipped_srdf(urdf)
    warnings: list[str] = []
    geom.addAllCollisionPairs()
    disabled = _apply_srdf(model, geom, srdf_path) if srdf_path is not None else 0
    if disabled == 0:
        removed = _remove_adjacent_pairs(model, geom)
        why = "no SRDF given or found" if srdf_path is None else f"SRDF {srdf_path} disables no pair"
        warnings.append(f"{why}: {removed} pairs of geometries on adjacent joints are not checked")
    rule = "minus pairs on adjacent joints"
    if disabled and srdf_path is not None:
        rule = f"minus the pairs SRDF {srdf_path.name} disables"
    note = f"{len(geom.collisionPairs)} self-collision pairs of {geom.ngeoms} geometries from {urdf.name} ({rule})"
    return ArmCollisions(robot_name=robot.name, model=model, data=model.createData(), geom_model=geom,
                         geom_data=geometry_data(geom), has_geometry=True, note=note,
                         srdf=srdf_path if disabled else None, warnings=warnings, fingers=fingers)


def _check_travel(robot: Robot, name: str, need: float, fingers: int, limits: tuple[float, float]) -> None:
    """:func:`mag.inputs.gripper.check_finger_travel`, naming the sidecar's gripper block (or the URDF)."""
    side = sidecar_path(robot.source) if robot.source is not None else None
    check_finger_travel(name, need, fingers, limits, side if side is not None and side.is_file() else robot.source)


def _carried_by_fingers(robot: Robot, full: pin.Model, geom: pin.GeometryModel) -> dict[str, FingerMotion]:
    """Geometry name -> motion, for the geometries carried by the gripper's finger joints (prismatic, locked at
    the Robot's values): the joint's axis in its parent joint's frame (the holding joint once reduced)."""
    gripper = robot.gripper
    if gripper is None or not gripper.finger_joints:
        return {}
    q = _locked_values(robot, full, list(range(1, full.njoints)))
    data = full.createData()
    pin.forwardKinematics(full, data, q)
    holder = str(robot.model.names[robot.model.frames[robot.ee_frame_id].parentJoint])
    kept = set(robot.joint_names)
    out: dict[str, FingerMotion] = {}
    for name in gripper.finger_joints:
        j = full.getJointId(name) if full.existJointName(name) else 0
        if j == 0 or full.nvs[j] != 1:
            raise ModelError(f"finger joint {name!r} is not a 1-DoF joint of the URDF; expected a prismatic finger "
                             "joint", source=robot.source, field="gripper.finger_joints")
        parent = int(full.parents[j])
        up = parent  # the holding joint, above joints that are locked (they ride on it once reduced)
        while up != 0 and str(full.names[up]) != holder and str(full.names[up]) not in kept:
            up = int(full.parents[up])
        if str(full.names[up]) != holder:
            raise ModelError(f"finger joint {name!r} hangs from joint {full.names[parent]!r}; expected a finger on "
                             f"the tool's joint {holder!r} (or on joints locked below it)", source=robot.source,
                             field="gripper.finger_joints")
        jdata = full.joints[j].createData()
        full.joints[j].calc(jdata, q)
        s = np.asarray(jdata.S, dtype=float).reshape(6)
        if np.linalg.norm(s[3:]) > 1e-12 or np.linalg.norm(s[:3]) < 1e-12:
            raise ModelError(f"finger joint {name!r} is not prismatic; expected a prismatic finger joint",
                             source=robot.source, field="gripper.finger_joints")
        in_holder = data.oMi[up].rotation.T @ data.oMi[parent].rotation  # the parent's axes in the holder's
        axis = in_holder @ full.jointPlacements[j].rotation @ (s[:3] / np.linalg.norm(s[:3]))
        motion = FingerMotion(axis=axis, share=1.0 / len(gripper.finger_joints), locked=float(q[full.idx_qs[j]]))
        _check_travel(robot, name, gripper.opening[1] * motion.share, len(gripper.finger_joints),
                      (float(full.lowerPositionLimit[full.idx_qs[j]]), float(full.upperPositionLimit[full.idx_qs[j]])))
        below = {k for k in range(1, full.njoints) if j in list(full.supports[k])}
        out.update({str(go.name): motion for go in geom.geometryObjects if go.parentJoint in below})
    return out


def _no_geometry(robot: Robot, note: str) -> ArmCollisions:
    """An ArmCollisions that checks nothing (every query answers "free")."""
    geom = pin.GeometryModel()
    return ArmCollisions(robot_name=robot.name, model=robot.model, data=robot.model.createData(), geom_model=geom,
                         geom_data=geometry_data(geom), has_geometry=False, note=note, warnings=[note])


def _package_dirs(urdf: Path, given: Sequence[str | Path] | None) -> list[str]:
    """Folders resolving ``package://`` paths: ``given``, example-robot-data's share folder for its URDFs,
    and (when nothing is given) the URDF's folder and its parents."""
    dirs = [str(Path(d)) for d in given or []]
    root = example_robot_data_root()
    if root is not None and urdf.resolve().is_relative_to(root.resolve()):
        dirs.append(str(root.parents[1]))
    if not given:
        dirs += [str(p) for p in urdf.resolve().parents]
    return dirs


def _collision_geometry(full: pin.Model, urdf: Path, given: Sequence[str | Path] | None) -> pin.GeometryModel:
    """The URDF's collision GeometryModel on the full model (meshes loaded)."""
    dirs = _package_dirs(urdf, given)
    try:
        with quiet_stderr() as noise:
            return pin.buildGeomFromUrdf(full, str(urdf), pin.GeometryType.COLLISION, package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:
        detail = " ".join(noise.text().split()[:20])
        why = str(exc).rstrip(".") + (f" ({detail})" if detail else "")
        raise InputFileError(f"cannot load the collision geometry: {why}; "
                             "expected its meshes under one of the package folders "
                             f"{', '.join(dirs[:3])}{', ...' if len(dirs) > 3 else ''} (give package_dirs)",
                             source=urdf) from None


def _shipped_srdf(urdf: Path) -> Path | None:
    """example-robot-data's SRDF of one of its URDFs (``../srdf/<stem>.srdf`` or without ``_robot``), else None."""
    root = example_robot_data_root()
    if root is None or not urdf.resolve().is_relative_to(root.resolve()):
        return None
    folder = urdf.resolve().parents[1] / "srdf"
    for stem in (urdf.stem, urdf.stem.removesuffix("_robot")):
        if (folder / f"{stem}.srdf").is_file():
            return folder / f"{stem}.srdf"
    return None


def _reduce_like(robot: Robot, full: pin.Model, geom: pin.GeometryModel) -> tuple[pin.Model, pin.GeometryModel]:
    """``full`` and ``geom`` reduced to the Robot's joints, the others locked at the Robot's values."""
    names = [str(n) for n in list(full.names)[1:]]
    unknown = [n for n in robot.joint_names if n not in names]
    if unknown:
        raise ModelError(f"the Robot's joints {', '.join(unknown)} are not in the URDF; expected the Robot loaded "
                         "from this URDF", source=robot.source, field="joint")
    keep = set(robot.joint_names)
    to_lock = [j for j in range(1, full.njoints) if str(full.names[j]) not in keep]
    if to_lock:
        model, geom = pin.buildReducedModel(full, geom, to_lock, _locked_values(robot, full, to_lock))
    else:
        model = full
    reduced = [str(n) for n in list(model.names)[1:]]
    if reduced != robot.joint_names:
        raise ModelError(f"the URDF reduces to joints {reduced}; expected the Robot's {robot.joint_names}",
                         source=robot.source, field="joint")
    place_base(model, robot.base_in_world)
    return model, geom


def _locked_values(robot: Robot, full: pin.Model, to_lock: list[int]) -> NDArray[np.float64]:
    """Full configuration with the locked 1-DoF joints at the Robot's values (else neutral).

    buildReducedModel leaves a FIXED_JOINT frame per locked joint, placed after the joint's motion:
    the motion is ``jointPlacement^-1 * (frame of the parent side)^-1 * frame``, its value the twist
    ``log6`` along the joint's motion subspace.
    """
    q0 = pin.neutral(full)
    v = np.zeros(full.nv)
    rm = robot.model
    for j in to_lock:
        name = str(full.names[j])
        if full.nvs[j] != 1 or not rm.existFrame(name, pin.FrameType.FIXED_JOINT):
            continue
        frame = rm.frames[rm.getFrameId(name, pin.FrameType.FIXED_JOINT)]
        parent = str(full.names[full.parents[j]])
        if full.parents[j] != 0 and rm.existFrame(parent, pin.FrameType.FIXED_JOINT):
            side = rm.frames[rm.getFrameId(parent, pin.FrameType.FIXED_JOINT)].placement
        elif frame.parentJoint == 0:
            side = robot.base_in_world
        else:
            side = pin.SE3.Identity()
        motion = full.jointPlacements[j].inverse() * side.inverse() * frame.placement
        jdata = full.joints[j].createData()
        full.joints[j].calc(jdata, q0)
        s = np.asarray(jdata.S, dtype=float).reshape(6)
        v[full.idx_vs[j]] = float(s @ pin.log6(motion).vector) / float(s @ s)
    return np.asarray(pin.integrate(full, q0, v), dtype=float)


def _place_geometry_base(geom: pin.GeometryModel, base: pin.SE3) -> None:
    """Premultiply the placements of the geometries fixed to the world by the base, as place_base does frames."""
    for go in geom.geometryObjects:
        if go.parentJoint == 0:
            go.placement = base * go.placement


def _check_same_chain(robot: Robot, model: pin.Model) -> None:
    """Raise unless ``model``'s joint and frame placements are the Robot's (its TCP frame, added last, aside)."""
    rm = robot.model
    bad = [str(model.names[j]) for j in range(1, model.njoints)
           if not model.jointPlacements[j].isApprox(rm.jointPlacements[j], PLACEMENT_MATCH)]
    if model.nframes > rm.nframes:
        bad.append(f"{model.nframes} frames for {rm.nframes}")
    else:
        bad += [str(f.name) for i, f in enumerate(model.frames)
                if f.name != rm.frames[i].name or f.parentJoint != rm.frames[i].parentJoint
                or not f.placement.isApprox(rm.frames[i].placement, PLACEMENT_MATCH)]
    if bad:
        raise ModelError(f"the collision model of the URDF differs from the Robot's model at {', '.join(bad[:5])}; "
                         "expected the Robot as load_robot built it from this URDF", source=robot.source,
                         field="locked_joints")


def _apply_srdf(model: pin.Model, geom: pin.GeometryModel, srdf: Path) -> int:
    """Remove the pairs the SRDF disables; returns how many of ``geom``'s pairs it removed."""
    if not srdf.is_file():
        raise InputFileError.missing(srdf, "an SRDF file")
    try:
        ET.parse(srdf)
    except ET.ParseError as exc:
        raise InputFileError(f"malformed XML: {exc}", source=srdf) from None
    before = len(geom.collisionPairs)
    try:
        with quiet_stderr():
            pin.removeCollisionPairs(model, geom, str(srdf))
    except (ValueError, RuntimeError) as exc:
        raise InputFileError(f"Pinocchio cannot read the SRDF: {exc}", source=srdf) from None
    return before - len(geom.collisionPairs)


def _remove_adjacent_pairs(model: pin.Model, geom: pin.GeometryModel) -> int:
    """Remove the pairs of geometries on the same joint or on a parent and child joint; returns how many."""
    drop = []
    for pair in geom.collisionPairs:
        a = geom.geometryObjects[pair.first].parentJoint
        b = geom.geometryObjects[pair.second].parentJoint
        if a == b or model.parents[a] == b or model.parents[b] == a:
            drop.append(pin.CollisionPair(pair.first, pair.second))
    for pair in drop:
        geom.removeCollisionPair(pair)
    return len(drop)
