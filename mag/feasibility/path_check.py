"""Executable along the task: a pair's joint path against the arm itself, the held object and the world.

One Pinocchio GeometryModel per (arm, object, obstacles): the arm's collision geometry and its
self-collision pairs (:mod:`mag.feasibility.collisions`); the held object (:func:`object_shape`), carried
by the holding joint at the grasp's offset, paired with every moving arm geometry except, for an arm
without a gripper, those on the holding joint (a bare flange touches it); with a gripper, the fingers open
to the pair's opening and may touch the object (up to :data:`TOUCH_DEPTH`), the rest of the hand may not;
each obstacle and the mount plane (world frame, fixed) paired with every moving arm geometry and with the
held object, except at the first and last sample, where the object rests on its supports. Lengths in
metres, poses in the world frame (docs/method.md#collisions).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.feasibility.collisions import ArmCollisions, arm_collisions
from mag.feasibility.shapes import object_shape
from mag.inputs.environment import Obstacle
from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot
from mag.reasons import Reason, ReasonKind

OBJECT_NAME = "held object"
"""Name of the held object's geometry in the reasons."""

MOUNT_NAME = "mount plane"
"""Name of the plane the base stands on (an obstacle unless the robot's ``mount`` is ``none``)."""

TOUCH_DEPTH = 5e-4
"""[m] How far a touch link (a finger) may sink into the held object: fingers resting on it are allowed."""

NEAR = 0.01
"""[m] Bounding spheres closer than this hand their pair to coal (any positive margin is exact; this one
covers the placement's rounding)."""


@dataclass
class PathCollisions:
    """The collision model of one arm holding one object among obstacles, built once per work unit.

    Attributes:
        arm: The arm's own collision model (self-collision pairs, finger motions).
        geom_model: The arm's geometries, the held object (``object_index``, on joint ``holder``; None without
            a shape) and the obstacles, with every pair to check. geom_data: Its reused GeometryData.
        names: Per geometry index, the link or obstacle name used in reasons.
        notes: One-line remarks (no geometry, a polygon extruded, a mesh's hull).
        holder: The joint holding the object (the tool frame's).
        world_pairs: Per pair, True for the held object against an obstacle (not checked at the end samples).
    """

    arm: ArmCollisions
    geom_model: pin.GeometryModel
    geom_data: pin.GeometryData
    object_index: int | None
    names: list[str]
    notes: list[str]
    holder: int = 0
    world_pairs: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    _centre: list[NDArray[np.float64]] = field(default_factory=list, repr=False)
    _radius: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _pairs: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64), repr=False)
    _plane: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _normal: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    _offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _joint: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)
    _local: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    _vertices: dict[int, NDArray[np.float64]] = field(default_factory=dict, repr=False)
    _mesh_below: dict[int, tuple[int, NDArray[np.float64], float]] = field(default_factory=dict, repr=False)
    _finger_base: dict[int, pin.SE3] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        """Bounding spheres of every geometry (local centre, radius [m]), the pairs as index arrays, and the
        planes (world normal and offset) of half-space obstacles."""
        G = self.geom_model.ngeoms
        self._centre, radius = [], np.zeros(G)
        self._plane, self._normal, self._offset = np.zeros(G, dtype=bool), np.zeros((G, 3)), np.zeros(G)
        for g in range(G):
            go = self.geom_model.geometryObjects[g]
            shape = go.geometry
            if isinstance(shape, coal.Halfspace):
                self._plane[g] = True
                self._normal[g] = go.placement.rotation @ shape.n
                self._offset[g] = float(self._normal[g] @ go.placement.translation) + float(shape.d)
                self._centre.append(np.zeros(3))
                continue
            shape.computeLocalAABB()
            self._centre.append(np.asarray(shape.aabb_center, dtype=float).copy())
            radius[g] = float(shape.aabb_radius)
        self._radius = radius
        self._joint = np.array([self.geom_model.geometryObjects[g].parentJoint for g in range(G)], dtype=np.int64)
        self._local = np.array([self.geom_model.geometryObjects[g].placement.act(self._centre[g]) for g in range(G)]
                               ).reshape(G, 3)  # centres in their joints' frames (the object's: set per pair)
        self._pairs = np.array([[p.first, p.second] for p in self.geom_model.collisionPairs], dtype=np.int64
                               ).reshape(-1, 2)
        swap = self._plane[self._pairs[:, 0]]  # a plane always second
        self._pairs[swap] = self._pairs[swap][:, ::-1]
        shapes = [self.geom_model.geometryObjects[g].geometry for g in range(G)]
        self._vertices = {g: np.asarray(shape.vertices(), dtype=float) for g, shape in enumerate(shapes)
                          if isinstance(shape, coal.BVHModelBase)}  # meshes: their vertices, geometry frame [m]
        self._mesh_below = {c: (int(a), self._normal[b], float(self._offset[b])) for c, (a, b) in enumerate(self._pairs)
                            if self._plane[b] and int(a) in self._vertices}
        self._finger_base = {g: self.geom_model.geometryObjects[g].placement.copy() for g in self.arm.fingers}

    @property
    def checked(self) -> bool:
        """False when the arm has no collision geometry (nothing is checked)."""
        return self.arm.has_geometry

    def hold(self, q0: NDArray[np.float64], object_p: NDArray[np.float64], object_R: NDArray[np.float64],
             opening: float | None = None) -> None:
        """Attach the held object to the holding joint at its pose (p, R) [m] (world) when the arm is at
        ``q0``, and set the fingers to ``opening`` [m] (None: as locked)."""
        if self.object_index is not None:
            pin.forwardKinematics(self.arm.model, self.arm.data, q0)
            offset = self.arm.data.oMi[self.holder].actInv(pin.SE3(object_R, object_p))
            self.geom_model.geometryObjects[self.object_index].placement = offset
            self._local[self.object_index] = offset.act(self._centre[self.object_index])
        self.set_opening(opening)

    def set_opening(self, opening: float | None) -> None:
        """Move the finger geometries to a gripper opening [m] (None: back to their locked placement)."""
        for g, motion in self.arm.fingers.items():
            base = self._finger_base[g]
            shift = 0.0 if opening is None else opening * motion.share - motion.locked
            placement = pin.SE3(base.rotation, base.translation + shift * motion.axis)
            self.geom_model.geometryObjects[g].placement = placement
            self._local[g] = placement.act(self._centre[g])

    def first_collision(self, q: NDArray[np.float64], object_p: NDArray[np.float64], object_R: NDArray[np.float64],
                        t: NDArray[np.float64], opening: float | None = None) -> Reason | None:
        """The first sample of a pair's (K, nq) joint path where something collides, as a Reason naming the
        bodies and the time; None when the whole path is free. ``object_p`` (K, 3) [m] and ``object_R``
        (K, 3, 3): the held object's COM pose in the world at each sample (it is carried by the holding joint
        from the first); ``t`` (K,) [s]; ``opening``: the gripper's opening while holding [m].

        A pair of geometries is handed to coal only at the samples where their bounding spheres (or a
        sphere and an obstacle's plane) come within :data:`NEAR` of each other."""
        if not self.checked:
            return None
        self.hold(q[0], object_p[0], object_R[0], opening)
        near = self._near(q)  # (K, P)
        near[[0, -1]] &= ~self.world_pairs  # the object rests on its supports at the ends
        geom, gd = self.geom_model, self.geom_data
        for k in np.flatnonzero(near.any(axis=1)).tolist():
            self._place(q[k])
            if any(self._below(int(c)) if int(c) in self._mesh_below else pin.computeCollision(geom, gd, int(c))
                   for c in np.flatnonzero(near[k]).tolist()):
                return self._reason(q[k], float(t[k]), ends=k in (0, len(q) - 1))
        return None

    def _below(self, pair: int) -> bool:
        """A mesh against a plane obstacle, at the placed configuration: a surface meets the half-space
        below a plane exactly when one of its vertices does (each triangle is the hull of its vertices)."""
        g, normal, offset = self._mesh_below[pair]
        M = self.geom_data.oMg[g]
        return bool(np.min(self._vertices[g] @ (M.rotation.T @ normal)) + float(normal @ M.translation) <= offset)

    def _place(self, q: NDArray[np.float64]) -> None:
        """Every geometry at configuration ``q`` (the held object with the holding joint)."""
        pin.forwardKinematics(self.arm.model, self.arm.data, q)
        pin.updateGeometryPlacements(self.arm.model, self.arm.data, self.geom_model, self.geom_data)

    def _near(self, q: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(K, P) True where pair P's bounding spheres (a sphere and a plane) are within :data:`NEAR`.

        Sphere centres from the joints' placements at each sample (one forward kinematics per sample; the
        obstacles' fixed)."""
        model, data = self.arm.model, self.arm.data
        joints = np.empty((len(q), model.njoints, 4, 4))
        for k in range(len(q)):
            pin.forwardKinematics(model, data, q[k])
            joints[k] = [M.homogeneous for M in data.oMi]
        on = joints[:, self._joint]  # (K, G, 4, 4)
        centres = np.einsum("kgij,gj->kgi", on[:, :, :3, :3], self._local) + on[:, :, :3, 3]
        a, b = self._pairs.T
        gap = np.linalg.norm(centres[:, a] - centres[:, b], axis=2) - self._radius[a] - self._radius[b]
        planes = np.flatnonzero(self._plane[b])
        if planes.size:  # sphere of a vs the half-space below plane b: height of a's centre over the plane
            n, off = self._normal[b[planes]], self._offset[b[planes]]
            gap[:, planes] = np.einsum("kpi,pi->kp", centres[:, a[planes]], n) - off - self._radius[a[planes]]
        return gap <= NEAR

    def _reason(self, q: NDArray[np.float64], t: float, ends: bool = False) -> Reason:
        """The collision at ``q`` (all pairs computed again to name them, with the deepest penetration [m]);
        ``ends``: at the first or last sample, where the object may rest on an obstacle."""
        gd = self.geom_data
        for k in range(len(gd.collisionRequests)):
            gd.collisionRequests[k].enable_contact = True
        pin.computeCollisions(self.arm.model, self.arm.data, self.geom_model, gd, q, False)
        bodies: list[tuple[str, str]] = []
        depth = 0.0
        for k, pair in enumerate(self.geom_model.collisionPairs):
            result = gd.collisionResults[k]
            if result.isCollision() and not (ends and self.world_pairs[k]):
                bodies.append((self.names[pair.first], self.names[pair.second]))
                if result.numContacts():
                    depth = max(depth, abs(float(result.getContact(0).penetration_depth)))
        bodies = list(dict.fromkeys(bodies))
        hits = [f"{a} with {b}" for a, b in bodies]
        shown = "; ".join(hits[:3]) + (f"; and {len(hits) - 3} more" if len(hits) > 3 else "")
        return Reason(ReasonKind.COLLISION, t=t, detail=shown or "contact", bodies=tuple(bodies), depth=depth,
                      value=depth)


def path_collisions(robot: Robot, obj: GraspObject, obstacles: Sequence[Obstacle] = ()) -> PathCollisions:
    """The collision model of ``robot`` holding ``obj`` among ``obstacles`` and its mount plane (module
    docstring)."""
    arm = arm_collisions(robot)
    notes = [] if arm.has_geometry else [arm.note]
    geom = arm.geom_model.copy()
    names = [arm.link_of(i) for i in range(geom.ngeoms)]
    holder = int(robot.model.frames[robot.ee_frame_id].parentJoint)
    if not arm.has_geometry:
        return PathCollisions(arm, geom, pin.GeometryData(geom), None, names, notes, holder=holder)
    moving = [i for i in range(geom.ngeoms) if geom.geometryObjects[i].parentJoint != 0]
    shape, warnings = object_shape(obj)
    notes += warnings
    object_index = int(geom.addGeometryObject(pin.GeometryObject(OBJECT_NAME, holder, pin.SE3.Identity(), shape)))
    names.append(OBJECT_NAME)
    touch = _touching(robot, arm, geom, moving, holder)
    for i in moving:
        if i in touch or geom.geometryObjects[i].parentJoint != holder or robot.gripper is not None:
            geom.addCollisionPair(pin.CollisionPair(i, object_index))
    world = list(obstacles)
    if robot.mount != "none":
        world.append(mount_plane(robot))
    world_pairs = []
    for ob in world:
        index = _add_fixed(geom, ob.name, obstacle_shape(ob), ob.pose)
        names.append(ob.name if ob.name == MOUNT_NAME else f"obstacle {ob.name}")
        for i in moving:
            geom.addCollisionPair(pin.CollisionPair(i, index))
        geom.addCollisionPair(pin.CollisionPair(object_index, index))
        world_pairs.append(len(geom.collisionPairs) - 1)
    gd = pin.GeometryData(geom)
    mask = np.zeros(len(geom.collisionPairs), dtype=bool)
    mask[world_pairs] = True
    for k, pair in enumerate(geom.collisionPairs):
        if {pair.first, pair.second} & {object_index} and {pair.first, pair.second} & touch:
            gd.collisionRequests[k].security_margin = -TOUCH_DEPTH
    return PathCollisions(arm, geom, gd, object_index, names, notes, holder=holder, world_pairs=mask)


def _touching(robot: Robot, arm: ArmCollisions, geom: pin.GeometryModel, moving: list[int], holder: int) -> set[int]:
    """The geometries that may touch the held object: the gripper's touch links (the fingers)."""
    if robot.gripper is None:
        return set()
    links = set(robot.gripper.touch_links)
    return {i for i in moving if arm.link_of(i) in links and geom.geometryObjects[i].parentJoint == holder}


def mount_plane(robot: Robot) -> Obstacle:
    """The plane z = 0 of the robot's base frame as an obstacle (the half-space below it)."""
    return Obstacle(name=MOUNT_NAME, shape="plane", size=(), pose=robot.base_in_world.copy())


def _add_fixed(geom: pin.GeometryModel, name: str, shape: coal.CollisionGeometry, pose: pin.SE3) -> int:
    """Add a geometry fixed to the world (joint 0) at ``pose``; its index."""
    return int(geom.addGeometryObject(pin.GeometryObject(name, 0, 0, pose, shape)))


def obstacle_shape(ob: Obstacle) -> coal.CollisionGeometry:
    """The coal shape of an obstacle in its own frame (a plane: the half-space below its +z)."""
    if ob.shape == "box":
        return coal.Box(*ob.size)
    if ob.shape == "cylinder":
        return coal.Cylinder(ob.size[0], ob.size[1])
    if ob.shape == "sphere":
        return coal.Sphere(ob.size[0])
    if ob.shape == "plane":
        return coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    loader = coal.MeshLoader()
    scale = ob.size[0] if ob.size else 1.0
    mesh = loader.load(str(ob.mesh), np.full(3, scale))
    mesh.buildConvexHull(True, "Qt")
    return mesh.convex


__all__ = ["MOUNT_NAME", "OBJECT_NAME", "TOUCH_DEPTH", "PathCollisions", "mount_plane", "obstacle_shape", "path_collisions"]
