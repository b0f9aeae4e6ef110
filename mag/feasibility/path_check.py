"""Executable along the task: a pair's joint path against the arm itself, the held object and the world.

One Pinocchio GeometryModel per (arm, object, obstacles): the arm's collision geometry and its self-collision
pairs (:mod:`mag.feasibility.collisions`); the held object (:func:`object_shape`), carried by the holding
joint at the grasp's offset, paired with every arm geometry (the base link's too: it is fixed in the world as
an obstacle is) except, for an arm without a gripper, those on the holding joint (a bare flange touches it);
with a gripper, the fingers open to the pair's opening and may touch the object (up to :data:`TOUCH_DEPTH`),
the rest of the hand may not; each obstacle and the mount plane (world frame, fixed) paired with every moving
arm geometry and with the held object, except the object against the obstacles it rests on (within
:data:`SUPPORT_GAP`) from the first (back from the last) sample while it stays so, and inside the interval
after. :meth:`PathCollisions.check_path` checks the samples and the intervals between them (certified against
the bound of :mod:`mag.feasibility.motion_bound`, bisected where it is not enough) and measures the clearance;
:meth:`PathCollisions.check_paths` does so for the pairs of a work unit, their samples placed and bounded
together; :meth:`PathCollisions.first_collision` checks the samples only. Lengths in metres, poses in the
world frame (docs/method.md#collisions, docs/method.md#between-samples-collisions).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple, TypeVar

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.exceptions import ModelError, UsageError
from mag.feasibility.base_overlap import base_overlaps
from mag.feasibility.collisions import ArmCollisions, arm_collisions
from mag.feasibility.convex_bounds import (
    PairPieces,
    capsule_of,
    geometry_data,
    hull_lower,
    mesh_pieces,
    nearly_convex,
    projection_gaps,
    shape_points,
    solid_hull,
)
from mag.feasibility.motion_bound import (
    ChainMotion,
    by_velocity,
    chain_motion,
    geometry_weights,
    hermite_config,
    hermite_span,
    interval_hermites,
    joint_placements,
    pair_weights,
    prismatic_extent,
)
from mag.feasibility.shapes import HULL_VOLUME_TOLERANCE, mesh_hull, object_shape
from mag.inputs.environment import MOUNT_NAME, OBJECT_NAME, RESERVED_NAMES, Obstacle
from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot
from mag.reasons import Reason, ReasonKind

TOUCH_DEPTH = 5e-4
"""[m] How far a touch link (a finger) may sink into the held object: fingers resting on it are allowed."""

NEAR = 0.01
"""[m] Bounding spheres closer than this hand their pair to coal (any positive margin is exact; this one
covers the placement's rounding)."""
REASON_SLACK = 1e-6
"""[m] A collision's reason asks coal again (with contacts) for the pairs whose lower bound at that configuration is
within this of their margin: the others cannot collide (the bounds are sound to about 1e-10 m, rounding of the
placements and GJK's tolerance included: tests/test_projection_bound.py)."""
SUPPORT_GAP = 1e-3
"""An obstacle whose surface the held object is within this distance [m] of at the first (last) sample, outside
it or inside it, is one it rests on there: the object may touch it at the samples from there on (back from
there) while it stays within this distance of it, and inside the interval after them, where it leaves
(reaches) it (:meth:`PathCollisions._resting`). An object deeper inside an obstacle there collides with it."""

ENDS_KEPT = 256
"""Tasks whose held object's distances to the obstacles at the first and last pose a model keeps."""

EXACT_WITHIN = 0.05
"""[m] A mesh, hull or box whose bounding sphere comes within this of a plane obstacle gets its exact distance to
the plane (its lowest vertex) among the first bounds; farther, the sphere's gap is its first bound (the
clearance's search takes the exact distance where it needs it). At least :data:`NEAR`: every plane pair that
:meth:`PathCollisions._sample_hit` looks at is then decided from its vertices while its security margin is at
most ``EXACT_WITHIN - NEAR`` (0 today; -5e-4 m for a finger); another would be decided by coal."""

RESOLUTION = 1e-4
"""[m] A part of an interval whose pair bound is below this is accepted when its ends are free: a contact
between samples shallower than this may be missed (the bound halves with each bisection)."""

MAX_BISECTIONS = 14
"""Bisections of one interval at most (down to dt / 2**14), whatever the bound still is."""

BOX_CLEAR = 1e-4
"""[m] A pair with a box whose other geometry's bounding sphere is farther than this from the box (beyond a
positive margin) cannot touch it: :meth:`PathCollisions._sample_hit` does not ask coal (it would say free)."""

CAPSULE_SLENDER = 0.5
"""A geometry gets a capsule bound (:meth:`PathCollisions._capsule_gaps`) when the capsule's radius is at most this
fraction of its bounding sphere's (a long link: the UR5's upper arm and forearm)."""

FIRST_CHUNK = 8
"""Paths whose first samples :meth:`PathCollisions._first_sample_hits` looks at together."""

FIRST_RATE = 0.125
"""Share of the paths looked at so far colliding at their first sample below which the first samples' look
stops (the UR5 box task: 32 of 76; the Panda's: 1 of 39)."""

BLOCK = 64
"""Pairs whose samples :meth:`PathCollisions.check_paths` places and bounds at once (bounded memory)."""

FIRST_BLOCK = 1024
"""Paths whose first samples :meth:`PathCollisions.start_collisions` places and bounds at once (one sample each: the
numpy set-up of a batch, about 2 ms, is then paid once for a whole ranking)."""

PROJECT_AFTER = 4
"""The clearance search bounds a pair's other samples by its hulls' projections (:meth:`PathCollisions._project`)
from the hulls' distance it takes at this many samples of a path on: most pairs need a few, some most of the
path's (a projection costs a few distances, its set-up for the path a few more)."""

TIGHTEN_AFTER = 6
"""A pair whose first bounds come within :data:`NEAR` of it at more than this many samples of a path is first
bounded by projection (:meth:`PathCollisions._tightened`) before coal checks it there (the UR5's forearm and the
held box, in the forearm's hollow along most box-task paths; the Panda's links 2 and 5)."""


_VERTICES, _PLANE, _HULLS_EXACT, _HULLS = range(4)
"""How :meth:`PathCollisions._lower_one` bounds a pair: a vertex shape against a plane by its vertices, another
shape against a plane by coal, two hulls exactly (no mesh), two hulls by :func:`hull_lower`."""


@dataclass(frozen=True)
class PathVerdict:
    """What :meth:`PathCollisions.check_path` found on one pair's path.

    Attributes:
        reason: The first collision, at a sample or between two, as a COLLISION Reason; None when free.
        clearance: Least distance [m] along the path (:meth:`PathCollisions.check_path`); minus the
            penetration depth of the collision when there is one (0 when coal gives no depth); NaN for an arm
            without collision geometry; inf when no pair counts.
        t: Time of the least distance (or of the collision) [s]; None when nothing was measured.
        bodies: The two bodies at the least distance (or the first pair in contact).
        subdivisions: Configurations evaluated between samples (bisection points).
    """

    reason: Reason | None
    clearance: float
    t: float | None = None
    bodies: tuple[str, str] | None = None
    subdivisions: int = 0

    def __post_init__(self) -> None:
        """Refuse a collision reported with a positive clearance."""
        if self.reason is not None and self.clearance > 0:
            raise ValueError(f"clearance {self.clearance} m with a collision; expected <= 0")


@dataclass
class _Walk:
    """One path being checked: samples, the lower bounds of every pair's distance found so far, the bounds of
    the intervals and the least distance measured."""

    q: NDArray[np.float64]
    t: NDArray[np.float64]
    lb: NDArray[np.float64]  # (K, P) lower bound of each pair's distance at each sample [m]
    exact: NDArray[np.bool_]  # (K, P) lb is the distance itself
    refined: NDArray[np.bool_]  # (K, P) lb is the convex hulls' (or the exact) distance
    pieced: NDArray[np.bool_]  # (K, P) lb is the convex pieces' distance (or the pair has none: PathCollisions._pieces)
    inexact: NDArray[np.bool_]  # (K, P) ~exact
    coef: NDArray[np.float64] = field(default_factory=lambda: np.zeros((4, 0, 0)))  # (4, K-1, nv) Hermite
    roots: NDArray[np.float64] = field(default_factory=lambda: np.zeros((2, 0, 0)))  # (2, K-1, nv) of x', or NaN
    at_roots: NDArray[np.float64] = field(default_factory=lambda: np.zeros((2, 0, 0)))  # (2, K-1, nv) x there
    weights: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))  # (P, nv) pair_weights
    bound: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))  # (K-1, P) [m]
    reach: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))  # (K, P) cumulated bound [m]
    placed: tuple[int, float] | None = None
    box_gap: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))  # (K, P) sphere to box, or -inf
    opening: float | None = None
    object_p: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))  # held object at the first sample
    object_R: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    resting: NDArray[np.int64] = field(default_factory=lambda: np.zeros((2, 0), dtype=np.int64))  # (2, P) spans
    counted: NDArray[np.bool_] | None = None  # (P,) pairs in the clearance between samples (PathCollisions._counted)
    joints: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0, 4, 4)))  # (K, nj, 4, 4) placements
    frames: dict[int, tuple[NDArray[np.float64], ...]] = field(default_factory=dict)  # PathCollisions._pair_frames
    best: float = np.inf
    best_t: float | None = None
    best_pair: int = -1
    subdivisions: int = 0


class _Column(NamedTuple):
    """One pair's columns of a :class:`_Walk` (views: the walk's arrays are column-major): (K,) lower bounds, where
    exact, inexact, refined and pieced, and the cumulated interval bounds (None without intervals)."""

    lb: NDArray[np.float64]
    exact: NDArray[np.bool_]
    inexact: NDArray[np.bool_]
    refined: NDArray[np.bool_]
    pieced: NDArray[np.bool_]
    reach: NDArray[np.float64] | None

    @classmethod
    def of(cls, walk: _Walk, pair: int) -> _Column:
        """``pair``'s columns of ``walk``."""
        return cls(walk.lb[:, pair], walk.exact[:, pair], walk.inexact[:, pair], walk.refined[:, pair],
                   walk.pieced[:, pair], walk.reach[:, pair] if walk.reach.size else None)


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
        world_pairs: Per pair, True for the held object against an obstacle or the arm's base link (and what is
            fixed to it: in the world too); not checked where the object rests on it at the ends, nor inside the
            interval after (:meth:`_resting`).
        base_overlap: The collision of obstacles overlapping the arm's base link or what is fixed to it
            (:func:`mag.feasibility.base_overlap.base_overlaps`): every path checked has it at its first sample;
            None when no obstacle does. overlap_notes: A line per (base link, obstacle) (also among ``notes``).
    """

    arm: ArmCollisions
    geom_model: pin.GeometryModel
    geom_data: pin.GeometryData
    object_index: int | None
    names: list[str]
    notes: list[str]
    holder: int = 0
    world_pairs: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    base_overlap: Reason | None = None
    overlap_notes: list[str] = field(default_factory=list)
    _centre: list[NDArray[np.float64]] = field(default_factory=list, repr=False)
    _radius: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _pairs: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64), repr=False)
    _plane: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _normal: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    _offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _joint: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)
    _local: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    _points: dict[int, NDArray[np.float64]] = field(default_factory=dict, repr=False)
    _on_plane: dict[int, tuple[int, NDArray[np.float64], float]] = field(default_factory=dict, repr=False)
    _finger_base: dict[int, pin.SE3] = field(default_factory=dict, repr=False)
    _hulls: pin.GeometryModel = field(default_factory=pin.GeometryModel, repr=False)
    _hull_data: pin.GeometryData = field(default_factory=lambda: pin.GeometryData(pin.GeometryModel()), repr=False)
    _hull_exact: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _same: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _margin: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _clear: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _chain: ChainMotion | None = field(default=None, repr=False)
    _chain_error: str = field(default="", repr=False)
    _varying: list[int] = field(default_factory=list, repr=False)
    _kinds: list[int] = field(default_factory=list, repr=False)
    _uncommon: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0), dtype=bool), repr=False)
    _box_pairs: dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]] = field(default_factory=dict, repr=False)
    _masks: dict[tuple[object, ...], NDArray[np.bool_]] = field(default_factory=dict, repr=False)
    _ends: dict[tuple[object, ...], NDArray[np.float64]] = field(default_factory=dict, repr=False)
    _spans: dict[tuple[object, ...], NDArray[np.int64]] = field(default_factory=dict, repr=False)
    _pieces: dict[int, PairPieces] = field(default_factory=dict, repr=False)
    _no_pieces: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _stale: set[int] = field(default_factory=set, repr=False)
    _moving_pieces: frozenset[int] = field(default=frozenset(), repr=False)  # pieces following the object, fingers
    _opening: tuple[float | None, ...] = field(default=(), repr=False)  # the fingers' opening as set, or ()
    _meshes_at_joints: bool = field(default=False, repr=False)  # geom_data placed at arm.data's joints
    _capsules: dict[int, tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], float]] = field(
        default_factory=dict, repr=False)
    _projected: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _box_geoms: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)
    _box_half: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    _box_of: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)
    _box_pair: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)
    _box_other: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)

    def __post_init__(self) -> None:
        """Bounding spheres of every geometry (local centre, radius [m]), the pairs as index arrays, the planes
        (world normal and offset) of half-space obstacles, and what the between-samples check needs."""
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
        self._points = {g: pts for g in range(G) if (pts := shape_points(self.geom_model.geometryObjects[g].geometry))
                        is not None}  # vertices of meshes, hulls and boxes, geometry frame [m]
        self._on_plane = {c: (int(a), self._normal[b], float(self._offset[b])) for c, (a, b) in enumerate(self._pairs)
                          if self._plane[b] and int(a) in self._points}
        self._finger_base = {g: self.geom_model.geometryObjects[g].placement.copy() for g in self.arm.fingers}
        self._varying = ([] if self.object_index is None else [self.object_index]) + sorted(self.arm.fingers)
        self._between_setup()
        self._capsules_setup()

    def _capsules_setup(self) -> None:
        """A capsule around each geometry with vertices that is fixed on its joint (not the held object nor a
        finger): its ends in the joint's frame and its radius, with the pairs it bounds against the other
        geometry's sphere (not against a plane)."""
        a, b = self._pairs.T
        for g, points in self._points.items():
            if g in self._varying:
                continue
            pairs = np.flatnonzero(((a == g) | (b == g)) & ~self._plane[b])
            if not pairs.size:
                continue
            start, end, radius = capsule_of(points)
            if radius > CAPSULE_SLENDER * self._radius[g]:
                continue  # hardly tighter than the sphere: not worth its cost
            placement = self.geom_model.geometryObjects[g].placement
            ends = np.array([placement.act(start), placement.act(end)])
            self._capsules[g] = (pairs, np.where(a[pairs] == g, b[pairs], a[pairs]), ends, radius)

    def _between_setup(self) -> None:
        """Convex hulls of the meshes (a second GeometryModel, same indices and pairs), the pair kinds (same
        joint, margin, counted in the clearance) and the chain of the motion bound."""
        hulls = self.geom_model.copy()
        for g, go in enumerate(hulls.geometryObjects):
            if isinstance(go.geometry, coal.BVHModelBase):
                go.geometry = solid_hull(go.geometry.vertices())
                if g in self._points:  # a mesh's lowest vertex over a plane is one of its hull's (a subset)
                    self._points[g] = np.asarray(go.geometry.points(), dtype=float)
        self._hulls, self._hull_data = hulls, geometry_data(hulls, hulls=True)
        meshes = np.array([isinstance(go.geometry, coal.BVHModelBase) for go in self.geom_model.geometryObjects],
                          dtype=bool)
        a, b = self._pairs.T
        self._hull_exact = ~(meshes[a] | meshes[b])
        self._kinds = [_VERTICES if c in self._on_plane else _PLANE if self._plane[b[c]] else
                       _HULLS_EXACT if self._hull_exact[c] else _HULLS for c in range(len(self._pairs))]
        self._boxes_setup(hulls)
        self._same = self._joint[a] == self._joint[b]
        self._margin = np.array([float(r.security_margin) for r in self.geom_data.collisionRequests])
        on_holder = self._joint == self.holder
        held = -1 if self.object_index is None else self.object_index
        self._clear = ~(((a == held) & on_holder[b]) | ((b == held) & on_holder[a]))
        # Geometries on adjacent joints (one the parent of the other; the world and the first joint: the mount
        # plane and the shoulder) are close by construction, at their joint: their distance says nothing about
        # the grasp and stays out of the clearance (they are still checked for collisions).
        parents = np.asarray(self.arm.model.parents, dtype=np.int64)
        ja, jb = self._joint[a], self._joint[b]
        own = np.arange(self.geom_model.ngeoms) < self.arm.geom_model.ngeoms  # the arm's own (its base too)
        own |= np.array([name == MOUNT_NAME for name in self.names], dtype=bool)
        self._clear &= ~(((parents[ja] == jb) & (ja != 0) & own[b]) | ((parents[jb] == ja) & (jb != 0) & own[a]))
        try:
            self._chain = chain_motion(self.arm.model)
        except ModelError as exc:
            self._chain, self._chain_error = None, str(exc)
        if self._chain is not None:  # joints below the pair's deepest common support (pair_weights)
            self._uncommon = ~(self._chain.below[:, self._joint[a]] & self._chain.below[:, self._joint[b]])
        kinds, split = np.array(self._kinds), dict[int, list[coal.ConvexBase] | None]()
        for c in np.flatnonzero(self._clear & (meshes[a] != meshes[b]) & (kinds == _HULLS)).tolist():
            mesh, other = (int(a[c]), int(b[c])) if meshes[a[c]] else (int(b[c]), int(a[c]))  # and a convex one
            if mesh not in split:
                shape, hull = self.geom_model.geometryObjects[mesh].geometry, hulls.geometryObjects[mesh].geometry
                split[mesh] = None if nearly_convex(shape, hull) else mesh_pieces(shape, hull)
            pieces = split[mesh]
            if pieces is not None:
                self._pieces[c] = PairPieces.of(self.geom_model, mesh, pieces, other)
        self._no_pieces = ~np.isin(np.arange(len(self._pairs)), list(self._pieces))
        self._moving_pieces = frozenset(c for c, p in self._pieces.items()  # made stale when those move
                                        if p.mesh in self._varying or p.other in self._varying)

    def _boxes_setup(self, hulls: pin.GeometryModel) -> None:
        """The pairs with a box, against the other geometry's bounding sphere (:meth:`_box_gaps`: each box, the
        larger of two, its pairs and the other geometries, also flattened), and the pairs :meth:`_project` bounds
        (two vertex shapes, not on one joint, without coal's swept-sphere radius)."""
        a, b = self._pairs.T
        swept = np.array([float(go.geometry.getSweptSphereRadius()) for go in hulls.geometryObjects])  # a mesh has none
        vertices = np.array([g in self._points for g in range(hulls.ngeoms)], dtype=bool)
        self._projected = (vertices[a] & vertices[b] & ~self._plane[b] & (swept[a] == 0.0) & (swept[b] == 0.0)
                           & (self._joint[a] != self._joint[b]))  # pairs bounded by :meth:`_project`
        boxes = np.array([isinstance(go.geometry, coal.Box) for go in self.geom_model.geometryObjects], dtype=bool)
        side = np.where(boxes[b] & (~boxes[a] | (self._radius[b] >= self._radius[a])), 1, 0)  # the box (the larger)
        box = np.where(side == 1, b, a)
        for g in np.flatnonzero(boxes).tolist():
            pairs = np.flatnonzero((boxes[a] | boxes[b]) & ~self._plane[b] & (box == g))
            if pairs.size:
                self._box_pairs[g] = (pairs, self._pairs[pairs, 1 - side[pairs]])
        self._box_geoms = np.array(list(self._box_pairs), dtype=np.int64)
        self._box_half = np.array([self.geom_model.geometryObjects[g].geometry.halfSide for g in self._box_pairs],
                                  dtype=float).reshape(-1, 3)
        parts = [(np.full(len(p), n), p, o) for n, (p, o) in enumerate(self._box_pairs.values())]
        self._box_of, self._box_pair, self._box_other = (np.concatenate([x[i] for x in parts]).astype(np.int64)
                                                         if parts else np.zeros(0, dtype=np.int64) for i in range(3))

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
            self._hulls.geometryObjects[self.object_index].placement = offset
            self._local[self.object_index] = offset.act(self._centre[self.object_index])
            self._stale = set(self._moving_pieces)
        self.set_opening(opening)

    def set_opening(self, opening: float | None) -> None:
        """Move the finger geometries to a gripper opening [m] (None: back to their locked placement); nothing
        to do when they are there already."""
        if self.arm.fingers and self._opening == (opening,):
            return
        self._opening = (opening,)
        for g, motion in self.arm.fingers.items():
            base = self._finger_base[g]
            placement = pin.SE3(base.rotation, base.translation + motion.shift(opening))
            self.geom_model.geometryObjects[g].placement = placement
            self._hulls.geometryObjects[g].placement = placement
            self._local[g] = placement.act(self._centre[g])
        self._stale = set(self._moving_pieces)

    def first_collision(self, q: NDArray[np.float64], object_p: NDArray[np.float64], object_R: NDArray[np.float64],
                        t: NDArray[np.float64], opening: float | None = None) -> Reason | None:
        """The first sample of a pair's (K, nq) joint path where something collides, as a Reason naming the
        bodies and the time; None when every sample is free (the samples only: :meth:`check_path` also checks
        between them). ``object_p`` (K, 3) [m] and ``object_R`` (K, 3, 3): the held object's COM pose in the
        world at each sample (it is carried by the holding joint from the first); ``t`` (K,) [s];
        ``opening``: the gripper's opening while holding [m].

        A pair of geometries is decided only at the samples where their bounding spheres (or a sphere and an
        obstacle's plane) come within :data:`NEAR` of each other, then by their convex hulls, then by coal
        on the meshes (a mesh, box or hull against a plane: by its vertices)."""
        if not self.checked:
            return None
        _checked_object_path(object_p, object_R, len(np.asarray(t)))
        if self.base_overlap is not None:
            return self._overlap_at(t)
        walk = self._start(q, None, t, object_p, object_R, opening)
        hit = self._sample_hit(walk)
        if hit is None:
            return None
        return self._reason(walk.q[hit], float(walk.t[hit]), _exempt(walk, hit, interval=False),
                            gap=walk.lb[hit])

    def check_path(self, q: NDArray[np.float64], qd: NDArray[np.float64], t: NDArray[np.float64],
                   object_p: NDArray[np.float64], object_R: NDArray[np.float64],
                   opening: float | None = None) -> PathVerdict:
        """A pair's joint path checked at its samples and between them, with its clearance
        (docs/method.md#between-samples-collisions).

        Between samples ``k`` and ``k+1`` the path is the cubic Hermite through ``(q_k, qd_k)`` and
        ``(q_k+1, qd_k+1)`` (:mod:`mag.feasibility.motion_bound`). An interval is free for a pair when the
        pair's distance at one end exceeds the bound on how far the two geometries move relative to each
        other over it; otherwise it is bisected (q at the midpoint by the Hermite; a collision there is the
        reason, at that time) until the bound is below :data:`RESOLUTION` or :data:`MAX_BISECTIONS`. The
        distances are lower bounds found cheapest first: bounding spheres, then convex hulls (less
        :func:`hull_lower`), exact for a mesh, box or hull against a plane (its vertices); coal on the meshes
        only when the hulls touch. The held object against an obstacle it rests on at the first (last) sample is
        not checked while it stays on it nor inside the interval after (:meth:`_resting`); pairs on one joint
        (the object and the hand) keep their distance and are checked at the first sample.

        The clearance is the least distance [m] between the arm and itself, the arm and the obstacles and
        mount plane, and the arm and the held object without the geometries on the holding joint (hand,
        fingers): exact at the samples (branch and bound over the lower bounds: coal's mesh distance only for the pairs
        whose bound is below the least distance found), and over the bisection points evaluated, where the
        same rule gives the exact distance of the pairs evaluated there. Between those points it is only
        known to be at least the clearance at an end less the bound.

        Args:
            q: (K, nq) joint path [rad or m].
            qd: (K, nv) joint rates at the samples [rad/s or m/s].
            t: (K,) sample times [s], increasing.
            object_p: (K, 3) held object's COM position in the world [m] at each sample (the first places it in
                the hand; the first and last say what it rests on there, :meth:`_resting`).
            object_R: (K, 3, 3) its orientation.
            opening: The gripper's opening while holding [m] (None: fingers as locked).

        Returns:
            The first collision (or None) and the clearance.

        Raises:
            UsageError: shapes that do not match the arm or times that do not increase.
            ModelError: a joint the motion bound does not cover (not revolute or prismatic).
        """
        if not self.checked:
            return PathVerdict(None, float("nan"))
        q, t = self._checked_path(q, t, qd)
        return next(self.check_paths(q[None], np.asarray(qd, dtype=float)[None], t, object_p, object_R, [opening]))

    def check_paths(self, q: NDArray[np.float64], qd: NDArray[np.float64], t: NDArray[np.float64],
                    object_p: NDArray[np.float64], object_R: NDArray[np.float64],
                    openings: Sequence[float | None], starts_checked: bool = False) -> Iterator[PathVerdict]:
        """:meth:`check_path` of N pairs' paths ``q`` (N, K, nq) with rates ``qd`` (N, K, nv), at the same times
        ``t`` and object poses, ``openings`` (N,) each pair's gripper opening: their verdicts, in order. The
        samples' placements, first lower bounds and interval bounds are computed for :data:`BLOCK` pairs at
        once, after the first samples of all (:meth:`_first_sample_hits`): a path colliding there, at the
        earliest time it can, is decided without the rest; ``starts_checked``: the caller found every path's
        first sample free already (:meth:`start_collisions`), which is not looked at again on its own.

        Raises:
            UsageError, ModelError: as :meth:`check_path`.
        """
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        if not self.checked:
            yield from (PathVerdict(None, float("nan")) for _ in range(len(q)))
            return
        if len(q):
            self._checked_path(q[0], t, qd[0])
        if self._chain is None:
            raise ModelError(self._chain_error, field="joint")
        t = np.asarray(t, dtype=float)
        _checked_object_path(object_p, object_R, len(t))
        if self.base_overlap is not None:
            reason = self._overlap_at(t)
            yield from (PathVerdict(reason, -float(reason.depth or 0.0), reason.t, reason.bodies[0])
                        for _ in range(len(q)))
            return
        early = {} if starts_checked else self._first_sample_hits(q, t, object_p, object_R, openings)
        rest = np.array([n for n in range(len(q)) if n not in early], dtype=np.int64)
        later = self._full_checks(q[rest], qd[rest], t, object_p, object_R, [openings[n] for n in rest.tolist()])
        for n in range(len(q)):
            yield early[n] if n in early else next(later)

    def start_collisions(self, q0: NDArray[np.float64], t: NDArray[np.float64], object_p: NDArray[np.float64],
                         object_R: NDArray[np.float64], openings: Sequence[float | None]) -> list[Reason | None]:
        """Per (B, nq) configuration of ``q0``, the collision at the first sample of the task (times ``t`` (K,)
        [s], the held object's (K, 3) and (K, 3, 3) poses in the world) as :meth:`check_path` would name it,
        else None; ``openings`` (B,): each one's gripper opening [m] while holding. Paths whose starts are all
        free may then be checked with ``starts_checked`` (:meth:`check_paths`)."""
        q0 = np.asarray(q0, dtype=float)
        if not self.checked or not len(q0):
            return [None] * len(q0)
        t = np.asarray(t, dtype=float)
        self._checked_path(q0[:1], t[:1])
        _checked_object_path(object_p, object_R, len(t))
        if self.base_overlap is not None:
            return [self._overlap_at(t)] * len(q0)
        early = self._first_sample_hits(q0[:, None], t, object_p, object_R, openings, every=True)
        return [early[n].reason if n in early else None for n in range(len(q0))]

    def _first_sample_hits(self, q: NDArray[np.float64], t: NDArray[np.float64], object_p: NDArray[np.float64],
                           object_R: NDArray[np.float64], openings: Sequence[float | None], every: bool = False
                           ) -> dict[int, PathVerdict]:
        """The verdicts of the paths of ``q`` (N, K, nq) that collide at their first sample (the same as
        :meth:`check_path` gives them: nothing before it is checked), by index; their first samples placed
        and bounded together, :data:`FIRST_CHUNK` paths at a time, and no more once fewer than
        :data:`FIRST_RATE` of those looked at collide there (the look costs a little per path); ``every``: all of
        them, :data:`FIRST_BLOCK` at a time."""
        early: dict[int, PathVerdict] = {}
        size = FIRST_BLOCK if every else FIRST_CHUNK
        for n0 in range(0, len(q), size):
            chunk = slice(n0, n0 + size)
            walks = self._starts(q[chunk, :1], None, t[:1], object_p, object_R, list(openings[chunk]))
            for n, walk in enumerate(walks, start=n0):
                if self._maybe_hit(walk):
                    self.hold(walk.q[0], walk.object_p, walk.object_R, walk.opening)
                    if self._sample_hit(walk) == 0:
                        early[n] = self._verdict(walk, 0, None)
            if not every and len(early) < FIRST_RATE * (n0 + len(walks)):
                break
        return early

    def _overlap_at(self, t: NDArray[np.float64]) -> Reason:
        """:attr:`base_overlap` at the first of the sample times ``t`` [s]."""
        assert self.base_overlap is not None
        return replace(self.base_overlap, t=float(np.asarray(t, dtype=float)[0]))

    def _maybe_hit(self, walk: _Walk) -> bool:
        """Whether :meth:`_sample_hit` could find a collision on ``walk`` (a pair within its margin, or not
        exact and within :data:`NEAR` of it)."""
        margin, near = self._near(walk)
        return bool(np.any(near & (~walk.exact | (margin <= 0.0))))

    def _near(self, walk: _Walk) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(K, P) each pair's lower bound less its margin at each sample, and where :meth:`_sample_hit` looks
        (checked there and within :data:`NEAR`)."""
        margin = walk.lb - self._margin
        return margin, self._mask("check", len(walk.t), walk.resting) & (margin <= NEAR)

    def _full_checks(self, q: NDArray[np.float64], qd: NDArray[np.float64], t: NDArray[np.float64],
                     object_p: NDArray[np.float64], object_R: NDArray[np.float64],
                     openings: list[float | None]) -> Iterator[PathVerdict]:
        """:meth:`check_paths`' verdicts, in order, by the samples and intervals of :data:`BLOCK` paths at once."""
        for n0 in range(0, len(q), BLOCK):
            block = slice(n0, n0 + BLOCK)
            for walk in self._starts(q[block], qd[block], t, object_p, object_R, openings[block]):
                self.hold(walk.q[0], walk.object_p, walk.object_R, walk.opening)
                hit = self._sample_hit(walk)
                if hit is None:
                    self._sample_clearance(walk)
                yield self._verdict(walk, hit, self._between(walk, len(t) - 1 if hit is None else hit))

    def _verdict(self, walk: _Walk, hit: int | None, between: tuple[int, float] | None) -> PathVerdict:
        """The verdict from the first sample in collision and the first collision between samples."""
        if between is not None:
            k, s = between
            reason = self._reason(self._config(walk, k, s), float(walk.t[k] + s * (walk.t[k + 1] - walk.t[k])),
                                  _exempt(walk, k, interval=True))
        elif hit is not None:
            reason = self._reason(walk.q[hit], float(walk.t[hit]), _exempt(walk, hit, interval=False),
                                  gap=walk.lb[hit])
        else:
            bodies = None if walk.best_pair < 0 else self._pair_names(walk.best_pair)
            return PathVerdict(None, float(walk.best), walk.best_t, bodies, walk.subdivisions)
        depth = float(reason.depth or 0.0)
        return PathVerdict(reason, -depth if depth else 0.0, reason.t, reason.bodies[0] if reason.bodies else None,
                           walk.subdivisions)

    def _pair_names(self, pair: int) -> tuple[str, str]:
        """The names of pair ``pair``'s two bodies, in the model's order."""
        p = self.geom_model.collisionPairs[pair]
        return self.names[p.first], self.names[p.second]

    def _checked_path(self, q: NDArray[np.float64], t: NDArray[np.float64], qd: NDArray[np.float64] | None = None
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``q`` (K, nq) and ``t`` (K,) as float arrays, checked with ``qd`` (K, nv) against the arm.

        Raises:
            UsageError: shapes that do not match the arm or times that do not increase.
        """
        model = self.arm.model
        q, t = np.asarray(q, dtype=float), np.asarray(t, dtype=float)
        if q.ndim != 2 or q.shape[1] != model.nq or t.shape != (len(q),) or len(q) == 0:
            raise UsageError(f"joint path of shape {q.shape} at times of shape {t.shape}; expected (K, {model.nq}) "
                             "and (K,)", field="q")
        if len(t) > 1 and not np.all(np.diff(t) > 0):
            raise UsageError("sample times do not increase; expected increasing times [s]", field="t")
        if qd is not None and np.shape(qd) != (len(q), model.nv):
            raise UsageError(f"joint rates of shape {np.shape(qd)}; expected ({len(q)}, {model.nv})", field="qd")
        return q, t

    def _start(self, q: NDArray[np.float64], qd: NDArray[np.float64] | None, t: NDArray[np.float64],
               object_p: NDArray[np.float64], object_R: NDArray[np.float64], opening: float | None) -> _Walk:
        """One path's walk (:meth:`_starts`), the model holding the object as for it."""
        q, t = self._checked_path(q, t, qd)
        walk = self._starts(q[None], None if qd is None else np.asarray(qd, dtype=float)[None], t, object_p,
                            object_R, [opening])[0]
        return walk

    def _starts(self, q: NDArray[np.float64], qd: NDArray[np.float64] | None, t: NDArray[np.float64],
                object_p: NDArray[np.float64], object_R: NDArray[np.float64], openings: list[float | None]
                ) -> list[_Walk]:
        """Per path of ``q`` (B, K, nq): hold the object, place every geometry at every sample (batched over the
        paths and samples), and take the first lower bounds: the bounding spheres' gaps, exact distances of
        meshes, hulls and boxes to planes, the interval bounds (``qd`` (B, K, nv) given). The model is left
        holding the object as for the last path."""
        B, K = q.shape[:2]
        p0, R0 = np.asarray(object_p, dtype=float)[0], np.asarray(object_R, dtype=float)[0]
        resting = self._resting(object_p, object_R)
        if K < len(object_p):  # the first samples only: the last is not among them
            resting = np.stack([resting[0], np.zeros_like(resting[1])])
        local = np.empty((B,) + self._local.shape)
        placed = {g: np.empty((B, 4, 4)) for g in self._varying}
        for n in range(B):
            self.hold(q[n, 0], p0, R0, openings[n])
            local[n] = self._local
            for g, out in placed.items():
                out[n] = self.geom_model.geometryObjects[g].placement.homogeneous
        joints = self._joint_placements(q.reshape(B * K, -1)).reshape((B, K, -1, 4, 4))
        bounds = None if qd is None else self._interval_bounds(q, qd, t, local)
        lb, exact, box_gap = self._gaps(joints, local, placed)
        # each walk's (K, P) arrays column-major (a pair along the path contiguous): views of (B, P, K) copies
        lb, exact = _pair_major(lb), _pair_major(exact)
        refined, pieced, inexact = exact.copy(), exact | self._no_pieces[None, :, None], ~exact
        walks = [_Walk(q=q[n], t=t, lb=lb[n].T, exact=exact[n].T, refined=refined[n].T, pieced=pieced[n].T,
                       inexact=inexact[n].T, box_gap=box_gap[n], opening=openings[n], object_p=p0, object_R=R0,
                       resting=resting, joints=joints[n])
                 for n in range(B)]
        if bounds is not None:
            coef, roots, at_roots, weights, bound, reach = bounds
            reach = _pair_major(reach)
            for n, walk in enumerate(walks):
                walk.coef, walk.weights, walk.bound = coef[:, n], weights[n], bound[n]
                walk.reach, walk.roots, walk.at_roots = reach[n].T, roots[:, n], at_roots[:, n]
        return walks

    def _joint_placements(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """(K, nj, 4, 4) the joints' world placements at the samples (batched; one forwardKinematics per sample
        for joints the batch does not cover)."""
        if self._chain is not None:
            return joint_placements(self._chain, q)
        model, data = self.arm.model, self.arm.data
        joints = np.empty((len(q), model.njoints, 4, 4))
        for k in range(len(q)):
            pin.forwardKinematics(model, data, q[k])
            joints[k] = [M.homogeneous for M in data.oMi]
        return joints

    def _sphere_gaps(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """(P,) the bounding spheres' gaps of the pairs at configuration ``q`` (a sphere and a plane: its centre's
        height over the plane less its radius), with the object and fingers as held: lower bounds of the pairs'
        distances, looser than :meth:`_gaps`' (no boxes, capsules or vertices), for one configuration."""
        pin.forwardKinematics(self.arm.model, self.arm.data, q)
        joints = np.array([M.homogeneous for M in self.arm.data.oMi])[self._joint]  # (G, 4, 4)
        return self._centre_gaps(np.einsum("gij,gj->ig", joints[:, :3, :3], self._local) + joints[:, :3, 3].T)

    def _centre_gaps(self, centres: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., P) the bounding spheres' gaps of the pairs from their (3, ..., G) world centres, component by
        component: the centres' distance less both radii, or for a sphere and a plane the centre's height over the
        plane less its radius."""
        a, b = self._pairs.T
        dx, dy, dz = (centres[i][..., a] - centres[i][..., b] for i in range(3))
        gap = np.sqrt(dx * dx + dy * dy + dz * dz) - self._radius[a] - self._radius[b]
        planes = np.flatnonzero(self._plane[b])
        if planes.size:  # sphere of a vs the half-space below plane b: height of a's centre over the plane
            n, on_a = self._normal[b[planes]], a[planes]
            height = centres[0][..., on_a] * n[:, 0] + centres[1][..., on_a] * n[:, 1] + centres[2][..., on_a] * n[:, 2]
            gap[..., planes] = height - self._offset[b[planes]] - self._radius[on_a]
        return gap

    def _gaps(self, joints: NDArray[np.float64], local: NDArray[np.float64], placed: dict[int, NDArray[np.float64]]
              ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
        """(B, K, P) lower bounds of the pairs' distances at the samples of B paths, where they are exact, and the
        distance of a box to the other geometry's bounding sphere (-inf for pairs without a box), from the (B, K,
        nj, 4, 4) joint placements, the (B, G, 3) bounding-sphere centres in the joints' frames and the (B, 4, 4)
        placements of the geometries held per path (object, fingers).

        Bounding spheres: the distance of their centres less both radii (a sphere and a plane: the centre's
        height over the plane less the radius), or for a box the box's distance to the other's sphere where
        that is larger; a mesh, hull or box against a plane: its lowest vertex's height
        over the plane, exact (each face is the hull of its vertices; the lowest vertex is one of its convex
        hull's), where its sphere comes within :data:`EXACT_WITHIN` of it. Computed component by component on
        (B, K, ...) arrays (numpy's fastest here)."""
        on = np.moveaxis(joints[..., :3, :], (-2, -1), (0, 1))[..., self._joint]  # (3, 4, B, K, G): R | t per geometry
        x = np.moveaxis(local, -1, 0)[:, :, None, :]  # (3, B, 1, G)
        centres = (on[:, 0] * x[0] + on[:, 2] * x[2]) + on[:, 1] * x[1] + on[:, 3]  # (3, B, K, G), world
        gap = self._centre_gaps(centres)
        exact = np.zeros(gap.shape, dtype=bool)
        box_gap = np.full(gap.shape, -np.inf)
        if self._box_pair.size:
            self._box_gaps(on, centres, placed, gap, box_gap)
        self._capsule_gaps(on, centres, gap)
        for c, (g, normal, offset) in self._on_plane.items():
            rows = gap[..., c] <= EXACT_WITHIN  # (B, K) where the sphere comes near the plane
            if not rows.any():
                continue
            fixed = placed.get(g)
            local_g = (self.geom_model.geometryObjects[g].placement.homogeneous if fixed is None
                       else np.broadcast_to(fixed[:, None], rows.shape + (4, 4))[rows])
            M = joints[:, :, self._joint[g]][rows] @ local_g  # (m, 4, 4)
            heights = np.einsum("mji,j->mi", M[:, :3, :3], normal) @ self._points[g].T  # (m, V)
            gap[..., c][rows] = heights.min(axis=-1) + M[:, :3, 3] @ normal - offset
            exact[..., c][rows] = True
        return gap, exact, box_gap

    def _box_gaps(self, on: NDArray[np.float64], centres: NDArray[np.float64], placed: dict[int, NDArray[np.float64]],
                  gap: NDArray[np.float64], box_gap: NDArray[np.float64]) -> None:
        """Each box pair's distance of the box to the other geometry's bounding sphere into the (B, K, P) ``box_gap``
        (exact), and ``gap`` raised to it, from :meth:`_gaps`' (3, 4, B, K, G) joint placements per geometry and (3,
        B, K, G) sphere centres, with the boxes' placements on their joints (``placed``: (B, 4, 4) per path where
        held: the object)."""
        B = on.shape[2]
        boxes = self._box_geoms
        fixed = np.array([self.geom_model.geometryObjects[g].placement.homogeneous for g in boxes.tolist()])
        L = np.broadcast_to(fixed, (B,) + fixed.shape).copy()  # (B, nbox, 4, 4) the boxes on their joints
        for n, g in enumerate(boxes.tolist()):
            if g in placed:
                L[:, n] = placed[g]
        L = np.moveaxis(L[..., :3, :], (-2, -1), (0, 1))[:, :, :, None]  # (3, 4, B, 1, nbox)
        J = on[..., boxes]  # (3, 4, B, K, nbox)
        R = [[J[i, 0] * L[0, m] + J[i, 1] * L[1, m] + J[i, 2] * L[2, m] for m in range(3)] for i in range(3)]
        t = [J[i, 0] * L[0, 3] + J[i, 1] * L[1, 3] + J[i, 2] * L[2, 3] + J[i, 3] for i in range(3)]
        of, other = self._box_of, self._box_other
        rel = [centres[i][..., other] - t[i][..., of] for i in range(3)]  # (B, K, nb) world, then the box's axes
        out = [np.maximum(np.abs(R[0][m][..., of] * rel[0] + R[1][m][..., of] * rel[1] + R[2][m][..., of] * rel[2])
                          - self._box_half[of, m], 0.0) for m in range(3)]
        pairs = self._box_pair
        box_gap[..., pairs] = np.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]) - self._radius[other]
        gap[..., pairs] = np.maximum(gap[..., pairs], box_gap[..., pairs])  # the box itself, not its sphere

    def _capsule_gaps(self, on: NDArray[np.float64], centres: NDArray[np.float64], gap: NDArray[np.float64]) -> None:
        """Raise the (B, K, P) ``gap`` of each pair with a capsule to the capsule's distance to the other
        geometry's bounding sphere, from :meth:`_gaps`' (3, 4, B, K, G) joint placements per geometry and (3, B, K,
        G) spheres' centres in the world (component by component: numpy's fastest here)."""
        for g, (pairs, others, ends, radius) in self._capsules.items():
            M = on[..., g]  # (3, 4, B, K)
            span = ends[1] - ends[0]
            start = [M[i, 0] * ends[0][0] + M[i, 1] * ends[0][1] + M[i, 2] * ends[0][2] + M[i, 3] for i in range(3)]
            axis = [M[i, 0] * span[0] + M[i, 1] * span[1] + M[i, 2] * span[2] for i in range(3)]
            rel = [centres[i][..., others] - start[i][..., None] for i in range(3)]  # (B, K, n) each
            s = (rel[0] * axis[0][..., None] + rel[1] * axis[1][..., None] + rel[2] * axis[2][..., None])
            np.clip(s / max(float(span @ span), 1e-300), 0.0, 1.0, out=s)
            off = [rel[i] - s * axis[i][..., None] for i in range(3)]
            d = np.sqrt(off[0] * off[0] + off[1] * off[1] + off[2] * off[2]) - radius - self._radius[others]
            gap[..., pairs] = np.maximum(gap[..., pairs], d)

    def _interval_bounds(self, q: NDArray[np.float64], qd: NDArray[np.float64], t: NDArray[np.float64],
                         local: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...] | None:
        """The Hermite of every interval of the (B, K, nq) paths in tangent coordinates, its derivative's roots
        and the values there, and each pair's weights and bound over it [m] with their sums along the path
        (``local``: (B, G, 3) the bounding-sphere centres as held); None without intervals."""
        chain = self._chain
        if chain is None or len(t) < 2:
            return None
        coef, roots, at_roots = interval_hermites(self.arm.model, q, qd, t)  # (4, B, K-1, nv), (2, B, K-1, nv)
        lo, hi = hermite_span(coef, roots, at_roots, 0.0, 1.0)
        weights = self._path_weights(q, lo, hi, local)  # (B, P, nv)
        bound = np.matmul(hi - lo, weights.transpose(0, 2, 1))  # (B, K-1, P)
        reach = np.concatenate([np.zeros((len(q), 1, bound.shape[2])), np.cumsum(bound, axis=1)], axis=1)
        return coef, roots, at_roots, weights, bound, reach

    def _path_weights(self, q: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64],
                      local: NDArray[np.float64]) -> NDArray[np.float64]:
        """(B, P, nv) :func:`pair_weights` of each path: its geometries' weights with the centres ``local``
        (B, G, 3) and its prismatic joints' largest ``|q|`` over the Hermite's range ``lo``, ``hi`` (without
        prismatic joints, every path's at once)."""
        chain = self._chain
        assert chain is not None
        B, G = local.shape[:2]
        prismatic = np.flatnonzero(~chain.revolute[1:]) + 1
        if not prismatic.size:
            weights = geometry_weights(chain, np.tile(self._joint, B), local.reshape(B * G, 3),
                                       np.tile(self._radius, B), np.zeros(chain.njoints))
            w = weights.reshape(chain.njoints, B, G).transpose(1, 0, 2)  # (B, nj, G)
            w = (w[:, :, self._pairs[:, 0]] + w[:, :, self._pairs[:, 1]]) * self._uncommon  # (B, nj, P)
            return np.ascontiguousarray(np.moveaxis(by_velocity(chain, w.transpose(1, 0, 2)), 0, -1))  # (B, P, nv)
        out = np.empty((B, len(self._pairs), lo.shape[-1]))
        for n in range(B):
            extent = prismatic_extent(chain, q[n], lo[n], hi[n])
            weights = geometry_weights(chain, self._joint, local[n], self._radius, extent)
            out[n] = pair_weights(chain, weights, self._joint, self._pairs)
        return out

    def _config(self, walk: _Walk, k: int, s: float) -> NDArray[np.float64]:
        """The Hermite's configuration at ``s`` in [0, 1] of interval ``k``."""
        return hermite_config(self.arm.model, walk.q[k], walk.coef[:, k], s)

    def _put(self, walk: _Walk, k: int, s: float = 0.0) -> None:
        """Place the joints and hulls at sample ``k`` (``s = 0``) or inside interval ``k`` (the meshes when they
        are needed: :meth:`_meshes_placed`)."""
        if walk.placed != (k, s):
            self._place(walk.q[k] if s == 0.0 else self._config(walk, k, s), meshes=False)
            walk.placed = (k, s)

    def _place(self, q: NDArray[np.float64], meshes: bool = True) -> None:
        """Every geometry at configuration ``q`` (the held object with the holding joint): the hulls, and the
        meshes (``meshes``; else when :meth:`_meshes_placed` is asked)."""
        pin.forwardKinematics(self.arm.model, self.arm.data, q)
        pin.updateGeometryPlacements(self.arm.model, self.arm.data, self._hulls, self._hull_data)
        self._meshes_at_joints = False
        if meshes:
            self._meshes_placed()

    def _meshes_placed(self) -> None:
        """The meshes (geom_model) placed where the joints are (after :meth:`_place`)."""
        if not self._meshes_at_joints:
            pin.updateGeometryPlacements(self.arm.model, self.arm.data, self.geom_model, self.geom_data)
            self._meshes_at_joints = True

    def _counted(self, walk: _Walk) -> NDArray[np.bool_]:
        """(P,) the pairs that count in ``walk``'s clearance inside its intervals (the ``count`` mask's, not those on
        one joint), found once per walk."""
        if walk.counted is None:
            walk.counted = self._mask("count", len(walk.t), walk.resting)[-1]
        return walk.counted

    def _lower(self, pairs: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Lower bounds of the distances of ``pairs`` at the placed configuration and where they are exact
        (:meth:`_lower_one`)."""
        found = [self._lower_one(c) for c in pairs.tolist()]
        return np.array([d for d, _ in found], dtype=float), np.array([e for _, e in found], dtype=bool)

    def _lower_one(self, pair: int) -> tuple[float, bool]:
        """A lower bound of ``pair``'s distance at the placed configuration and whether it is exact: a plane pair
        exactly (vertices, or coal's primitive), else the convex hulls' distance (exact when neither is a mesh,
        else by :func:`hull_lower`)."""
        kind = self._kinds[pair]
        if kind == _VERTICES:
            return self._plane_distance(pair, self._hull_data), True
        if kind == _PLANE:
            self._meshes_placed()
            pin.computeDistance(self.geom_model, self.geom_data, pair)
            return float(self.geom_data.distanceResults[pair].min_distance), True
        d = float(pin.computeDistance(self._hulls, self._hull_data, pair).min_distance)
        if kind == _HULLS_EXACT:
            return d, True
        return hull_lower(d), False

    def _plane_distance(self, pair: int, data: pin.GeometryData | None = None) -> float:
        """A mesh, hull or box against a plane obstacle, at the placed configuration: the height of its lowest
        vertex over the plane [m] (negative below; each face is the hull of its vertices), with the placements
        of ``data`` (the meshes', by default; the hulls' are the same)."""
        g, normal, offset = self._on_plane[pair]
        M = (self.geom_data if data is None else data).oMg[g]
        return float(np.min(self._points[g] @ (M.rotation.T @ normal)) + float(normal @ M.translation) - offset)

    @property
    def _mesh_below(self) -> dict[int, tuple[int, NDArray[np.float64], float]]:
        """The pairs of a mesh and a plane obstacle: pair -> (mesh geometry, plane normal, offset)."""
        meshes = {c: v for c, v in self._on_plane.items()
                  if isinstance(self.geom_model.geometryObjects[v[0]].geometry, coal.BVHModelBase)}
        return meshes

    def _below(self, pair: int) -> bool:
        """A vertex shape against a plane obstacle, at the placed configuration: a surface meets the half-space
        below a plane exactly when one of its vertices does."""
        return self._plane_distance(pair) <= 0.0

    def _exact(self, pair: int) -> float:
        """The distance [m] of ``pair``'s meshes at the placed configuration (coal; they must not intersect)."""
        self._meshes_placed()
        return float(pin.computeDistance(self.geom_model, self.geom_data, pair).min_distance)

    def _collides(self, pair: int, lower: float, exact: bool) -> bool:
        """Whether ``pair`` intersects at the placed configuration (coal on the meshes, with the pair's security
        margin; a vertex shape against a plane from its exact distance)."""
        if exact and pair in self._on_plane:
            return lower - float(self._margin[pair]) <= 0.0
        self._meshes_placed()
        return bool(pin.computeCollision(self.geom_model, self.geom_data, pair))

    def _refine(self, walk: _Walk, k: int, pairs: NDArray[np.int64]) -> None:
        """Raise the lower bounds of ``pairs`` at sample ``k`` to the hulls' distances (the convex pieces' for a
        pair that has them)."""
        for c in pairs[~walk.refined[k, pairs]].tolist():
            self._refine_at(walk, k, c, _Column.of(walk, c))

    def _refine_at(self, walk: _Walk, k: int, pair: int, col: _Column) -> tuple[float, bool]:
        """Raise ``pair``'s lower bound at sample ``k`` to its next bound and those at the other samples to it less
        the bounds of the intervals between (``col``: the pair's columns of the walk); the bound and whether it is
        the distance itself. The next bound: after its first bound, its convex pieces' where it has them (tighter
        than its hulls', whose union they are within), else its hulls'; then coal's mesh distance."""
        self._put(walk, k)
        if col.refined[k]:
            d, is_exact = self._exact(pair), True
        elif not col.pieced[k]:
            d, is_exact = self._pieces_lower(pair), False
            col.pieced[k] = True
        else:
            d, is_exact = self._lower_one(pair)
        lb = col.lb
        value = d if is_exact else max(float(lb[k]), d)
        lb[k], col.exact[k], col.inexact[k], col.refined[k] = value, is_exact, not is_exact, True
        if col.reach is not None:  # |reach[j] - reach[k]|: the bounds of the intervals between k and j
            np.maximum(lb, value - np.abs(col.reach - col.reach[k]), out=lb, where=col.inexact)
        return value, is_exact

    def _project_from(self, walk: _Walk, c: int, col: _Column, k: int, value: float) -> None:
        """:meth:`_project` from the bound :meth:`_refine_at` just took at sample ``k`` (``value`` [m]): its convex
        pieces' directions, or its hulls' when they are apart (their direction of nearest points)."""
        if c in self._pieces:
            self._project(walk, c, col, k)
        elif value > 0.0:
            self._project(walk, c, col, k, np.asarray(self._hull_data.distanceResults[c].normal, dtype=float))

    def _pieces_lower(self, pair: int) -> float:
        """``pair``'s convex pieces' lower bound [m] at the placed configuration (the pieces moved to the held
        object and the fingers as set, when they changed)."""
        pieces = self._pieces[pair]
        if pair in self._stale:
            moving = self.geom_model.geometryObjects
            pieces.place(moving[pieces.mesh].placement if pieces.mesh in self._varying else None,
                         moving[pieces.other].placement if pieces.other in self._varying else None)
            self._stale.discard(pair)
        return pieces.lower(self.arm.model, self.arm.data)

    def _sample_hit(self, walk: _Walk) -> int | None:
        """The first sample where a pair collides (None: every sample is free); pairs on one joint are decided
        at the first sample, the held object against the obstacles it rests on not where it rests on them. A
        pair is looked at where its lower bound is within :data:`NEAR`; a vertex shape against a plane (exact)
        collides where it is at most 0, the others as coal finds them (the geometries placed, not their hulls),
        but for a box and a geometry whose bounding sphere is farther from it than :data:`BOX_CLEAR` (free)."""
        margin, near = self._near(walk)
        below = np.flatnonzero((near & walk.exact & (margin <= 0.0)).any(axis=1))
        first = int(below[0]) if below.size else None
        clear = walk.box_gap[:first] - np.maximum(self._margin, 0.0) > BOX_CLEAR
        ks, cs = np.nonzero(self._tightened(walk, near[:first] & ~walk.exact[:first] & ~clear))
        model, data, geom, gd = self.arm.model, self.arm.data, self.geom_model, self.geom_data
        placed = -1
        for k, c in zip(ks.tolist(), cs.tolist(), strict=True):
            if k != placed:
                pin.forwardKinematics(model, data, walk.q[k])
                pin.updateGeometryPlacements(model, data, geom, gd)
                placed, walk.placed = k, None
            if pin.computeCollision(geom, gd, c):
                return k
        return first

    def _tightened(self, walk: _Walk, ask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """``ask`` (k, P), the (sample, pair) :meth:`_sample_hit` would hand coal (its own array, changed here),
        less those a tighter bound certifies free: a pair asked at more than :data:`TIGHTEN_AFTER` samples gets its
        hulls' (convex pieces') distance at the one of least bound (:meth:`_refine_at`) and the projection bound
        from there at all (:meth:`_project_from`); a sample whose bound then exceeds the pair's margin is free (the
        bound is one of the meshes' distance, rounding included)."""
        if np.count_nonzero(ask) <= TIGHTEN_AFTER or not walk.joints.size:  # no pair asked often enough (a cheap look)
            return ask
        cols = np.flatnonzero((np.count_nonzero(ask, axis=0) > TIGHTEN_AFTER) & self._projected)
        if not cols.size:
            return ask
        for c in cols.tolist():
            col, rows = _Column.of(walk, c), np.flatnonzero(ask[:, c])
            k = int(rows[np.argmin(col.lb[rows])])
            if col.refined[k]:
                continue
            self._project_from(walk, c, col, k, self._refine_at(walk, k, c, col)[0])
            ask[rows, c] = col.lb[rows] - self._margin[c] <= 0.0
        return ask

    def _mask(self, kind: str, K: int, resting: NDArray[np.int64] | None = None) -> NDArray[np.bool_]:
        """(K, P) the pairs looked at per sample of a K-sample path (read only): ``check`` for collisions (pairs on
        one joint at the first sample, the held object against the obstacles it rests on (``resting`` (2, P),
        :meth:`_resting`) not where it rests on them); ``count`` in the clearance (:attr:`_clear`, less the held
        object against the obstacles it rests on at the first or last sample: it leaves and reaches them, so that
        distance is near zero by the task's design; against the others it counts)."""
        spans = None if resting is None else (resting > 0).any(axis=0) if kind == "count" else resting
        key = (kind, K, None if spans is None else spans.tobytes())  # the clearance's: which pairs, not how long
        mask = self._masks.get(key)
        if mask is None:
            if kind == "check":
                mask = np.ones((K, len(self._pairs)), dtype=bool)
                if resting is not None and resting.size:  # the object rests on its supports at the ends
                    mask &= ~_on_supports(resting, K, intervals=False)
            else:
                supports = resting.any(axis=0) if resting is not None and resting.size else False
                mask = np.broadcast_to(self._clear & ~supports, (K, len(self._pairs))).copy()
            mask[1:, self._same] = False
            mask.flags.writeable = False
            self._keep_mask(key, mask)
        return mask

    def _record(self, walk: _Walk, pair: int, distance: float, t: float) -> None:
        """Keep ``distance`` [m] of ``pair`` at time ``t`` if it is the least measured."""
        if distance < walk.best:
            walk.best, walk.best_t, walk.best_pair = distance, t, pair

    def _sample_clearance(self, walk: _Walk) -> None:
        """The least distance at the samples over the pairs that count (:meth:`check_path`), exact, by best-first
        branch and bound: the (sample, pair) of least lower bound comes first; a first bound is raised to the
        hulls' distance (the convex pieces' where the pair has them, :meth:`_refine_at`), that to coal's mesh
        distance, which is recorded; it stops when the least lower bound left is not below the least distance
        recorded. Mesh distances are taken only where the hulls' (pieces') bound is below the least distance
        (the meshes cost most)."""
        count, lb, exact, t = self._mask("count", len(walk.t), walk.resting), walk.lb, walk.exact, walk.t
        known = count & exact
        if known.any():
            k0, c0 = (int(i) for i in np.unravel_index(int(np.argmin(np.where(known, lb, np.inf))), known.shape))
            self._record(walk, c0, float(lb[k0, c0]), float(t[k0]))
        skip = np.where(count & ~exact, 0.0, np.inf).T.copy()  # (P, K): + inf where not to look (pair-major)
        low = lb.T + skip
        heap = [(float(low[c, k]), c) for c, k in enumerate(np.argmin(low, axis=1).tolist()) if low[c, k] < walk.best]
        heapq.heapify(heap)
        while heap:
            key, c = heapq.heappop(heap)
            if key >= walk.best:
                break
            self._clear_pair(walk, c, skip[c], heap)

    def _clear_pair(self, walk: _Walk, c: int, skip: NDArray[np.float64], heap: list[tuple[float, int]]) -> None:
        """:meth:`_sample_clearance`'s refinements of pair ``c`` while its least bound is the least of all (its
        placement is then reused): the sample of least bound gets its next bound (:meth:`_refine_at`), until that
        bound is not below the least distance recorded, or is above the next pair's on the ``heap`` (then the pair
        goes back on it). ``skip`` (K,): + inf at the samples not to look at (its exact ones among them). From the
        pair's :data:`PROJECT_AFTER`-th hulls' distance along the path on, each raises its bounds at every sample
        by projection (:meth:`_project`; not from convex pieces here: their projections cost more than they save)."""
        col = _Column.of(walk, c)
        projected = bool(self._projected[c]) and walk.joints.size > 0 and c not in self._pieces
        taken = int(np.count_nonzero(col.refined))  # the hulls' distances (or more) taken along the path so far
        while True:
            column = col.lb + skip
            k = int(column.argmin())
            now = float(column[k])
            if now >= walk.best:
                return
            if heap and now > heap[0][0]:  # raised past another pair's: back in its place
                heapq.heappush(heap, (now, c))
                return
            hulls = not col.refined[k]  # the hulls' distance comes next there (this pair has no pieces)
            value, is_exact = self._refine_at(walk, k, c, col)
            taken += hulls
            if projected and hulls and taken >= PROJECT_AFTER:
                self._project_from(walk, c, col, k, value)
            if is_exact:
                self._record(walk, c, value, float(walk.t[k]))
                skip[k] = np.inf

    def _project(self, walk: _Walk, c: int, col: _Column, k: int, normal: NDArray[np.float64] | None = None) -> None:
        """Raise pair ``c``'s inexact bounds along ``walk`` to the gaps of its hulls' projections on the direction
        of their nearest points at sample ``k`` (``normal``: world frame, from the pair's first geometry to its
        second), kept fixed in one geometry's frame (:func:`projection_gaps`); a pair with convex pieces (its
        pieces' distances just taken at ``k``; ``normal`` not used): to the least of its pieces' gaps, each on its
        own direction. Where the pair's relative placement changes little along the path (the Panda's link 5 and
        a finger, the UR5's forearm and the held box), that bound is within micrometres of its distance at every
        sample, where the bounds of the intervals between grow by millimetres a sample."""
        pieces = self._pieces.get(c)
        if pieces is not None:
            a, b, points_a, starts = pieces.mesh, pieces.other, pieces.vertices, pieces.starts
            directions = pieces.normals()
        else:
            assert normal is not None
            a, b = (int(g) for g in self._pairs[c])
            if len(self._points[a]) < len(self._points[b]):  # the direction fixed on the larger: one extent
                a, b, normal = b, a, -normal
            points_a, starts, directions = self._points[a], None, normal[None]
        frames = walk.frames.get(c)
        if frames is None:
            frames = walk.frames[c] = self._pair_frames(walk, a, b)
        if not np.all(np.isfinite(directions)):  # coal gave no direction: no bound
            return
        rotation, relative, offset = frames
        gaps = projection_gaps(relative, offset, points_a, self._points[b], directions @ rotation[k], starts)
        np.maximum(col.lb, gaps.min(axis=1), out=col.lb, where=col.inexact)

    def _pair_frames(self, walk: _Walk, a: int, b: int) -> tuple[NDArray[np.float64], ...]:
        """Geometry ``a``'s (K, 3, 3) world rotations along ``walk``, and ``b``'s placement in ``a``'s frame: the
        rotations ``R_b^T R_a`` stacked (3K, 3) and (K, 3) ``R_a^T (t_b - t_a)`` [m] (from the walk's joint
        placements and the hulls' placements on their joints, as held)."""
        K, hulls = len(walk.joints), self._hulls.geometryObjects
        A, B = ((walk.joints[:, self._joint[g], :3].reshape(3 * K, 4) @ hulls[g].placement.homogeneous).reshape(K, 3, 4)
                for g in (a, b))  # the geometries' [R | t] along the path
        Ra = np.ascontiguousarray(A[:, :, :3])
        B[:, :, 3] -= A[:, :, 3]
        relative = B[:, 0, :3, None] * Ra[:, 0, None, :]  # R_b^T R_a, row i: sum_j Rb[j, i] Ra[j, :]
        relative += B[:, 1, :3, None] * Ra[:, 1, None, :]
        relative += B[:, 2, :3, None] * Ra[:, 2, None, :]
        offset = Ra[:, 0] * B[:, 0, 3:] + Ra[:, 1] * B[:, 1, 3:] + Ra[:, 2] * B[:, 2, 3:]  # R_a^T (t_b - t_a)
        return Ra, relative.reshape(3 * K, 3), offset

    def _between(self, walk: _Walk, upto: int) -> tuple[int, float] | None:
        """The first interval (of the first ``upto``) with a collision inside and where in it (``s`` in (0, 1));
        None when they are all free.

        Per pair, ``anchor`` is a lower bound of its distance less its margin over the interval's start: the
        best one found at an earlier sample less the bounds of the intervals since; interval ``k`` is free for
        the pair when the anchor, or the bound at its end, exceeds its bound; else the ends get their hulls'
        distances, then the interval is bisected. The intervals go in order; each pair's anchor runs on its
        own (:meth:`_next_todo`) up to its next interval to look into, and only the pairs whose bound at some
        interval's end is below the bound (the others never are: a pair's bounds change only when looked into)."""
        K, margin = len(walk.t), self._margin
        if K < 2 or walk.bound.size == 0:
            return None
        active = self._active(K, walk.resting)
        cols = np.flatnonzero((active[:upto] & (walk.lb[1:upto + 1] - margin <= walk.bound[:upto])).any(axis=0))
        state = {c: self._next_todo(walk, c, 0, -np.inf, upto) for c in cols.tolist()}
        state = {c: v for c, v in state.items() if v[0] < upto}
        while state:
            k = min(v[0] for v in state.values())
            pairs = np.array(sorted(c for c, v in state.items() if v[0] == k), dtype=np.int64)
            found, anchor = self._interval(walk, k, pairs, np.array([state[c][1] for c in pairs.tolist()]))
            if found is not None:
                return k, found
            bound = walk.bound[k]
            for c, a in zip(pairs.tolist(), anchor.tolist(), strict=True):
                state[c] = self._next_todo(walk, c, k + 1, a - float(bound[c]), upto)
                if state[c][0] >= upto:
                    del state[c]
        return None

    def _keep_mask(self, key: tuple[object, ...], mask: NDArray[np.bool_]) -> None:
        """Keep ``mask`` under ``key``; a planner's many tasks in one process (other lengths, other support spans)
        keep the memory bounded: the masks go when there are :data:`ENDS_KEPT` of them."""
        if len(self._masks) >= ENDS_KEPT:
            self._masks.clear()
        self._masks[key] = mask

    def _active(self, K: int, resting: NDArray[np.int64]) -> NDArray[np.bool_]:
        """(K-1, P) the pairs checked inside each interval: not those on one joint, nor the held object against
        the obstacles it rests on (``resting`` (2, P), :meth:`_resting`) inside the intervals of its spans at the
        ends (it leaves and reaches its supports: :func:`_on_supports`); read only."""
        key = ("active", K, resting.tobytes())
        active = self._masks.get(key)
        if active is None:
            active = np.broadcast_to(~self._same, (K - 1, len(self._same))).copy()
            if resting.size:
                active &= ~_on_supports(resting, K, intervals=True)
            active.flags.writeable = False
            self._keep_mask(key, active)
        return active

    def _resting(self, object_p: NDArray[np.float64], object_R: NDArray[np.float64]) -> NDArray[np.int64]:
        """(2, P) per pair of the held object and an obstacle it rests on at the first (row 0) or the last (row 1) of
        its (K, 3) positions and (K, 3, 3) orientations in the world, within :data:`SUPPORT_GAP` of its surface there,
        outside or inside (:meth:`_end_distances`): the samples from that end through which it stays so (0: it does
        not rest on it there). A box lifted off a table from 0.5 mm inside it is still inside at the second sample
        of a minimum-jerk lift; the pair is not checked at those samples nor inside the interval after them (where
        the object leaves the support, or reaches it at the last)."""
        ends = self._end_distances(object_p, object_R)
        spans = (np.abs(ends) <= SUPPORT_GAP).astype(np.int64)
        if not spans.any():
            return spans
        p, R = np.asarray(object_p, dtype=float), np.asarray(object_R, dtype=float)
        key = ("spans", p.tobytes(), R.tobytes())
        kept = self._spans.get(key)
        if kept is not None:
            return kept
        for row, c in zip(*np.nonzero(spans), strict=True):
            spans[row, c] = self._support_span(int(c), p, R, last=bool(row))
        spans.flags.writeable = False
        if len(self._spans) >= ENDS_KEPT:  # a planner's many tasks in one process: the memory stays bounded
            self._spans.clear()
        self._spans[key] = spans
        return spans

    def _support_span(self, pair: int, object_p: NDArray[np.float64], object_R: NDArray[np.float64], last: bool
                      ) -> int:
        """How many samples from the first (``last``: from the last) the held object stays within
        :data:`SUPPORT_GAP` of the obstacle of ``pair`` (coal's signed distance, object poses as in
        :meth:`_resting`); at least 1, the end itself."""
        p, R = np.asarray(object_p, dtype=float), np.asarray(object_R, dtype=float)
        span = 1
        for k in range(len(p) - 2, -1, -1) if last else range(1, len(p)):
            if abs(self._held_distance(pair, p[k], R[k])) > SUPPORT_GAP:
                break
            span += 1
        return span

    def _held_distance(self, pair: int, p: NDArray[np.float64], R: NDArray[np.float64]) -> float:
        """coal's signed distance [m] of the held object's shape at world pose (p, R) to the obstacle of ``pair``
        (one of :attr:`world_pairs`: fixed in the world)."""
        shapes, cp = self.geom_model.geometryObjects, self.geom_model.collisionPairs[pair]
        other = shapes[cp.second if cp.first == self.object_index else cp.first]
        M = other.placement
        return float(coal.distance(shapes[self.object_index].geometry, coal.Transform3s(R, p), other.geometry,
                                   coal.Transform3s(M.rotation, M.translation), coal.DistanceRequest(),
                                   coal.DistanceResult()))

    def _end_distances(self, object_p: NDArray[np.float64], object_R: NDArray[np.float64]) -> NDArray[np.float64]:
        """(2, P) coal's signed distance [m] of the held object's shape at its first and at its last pose to each
        obstacle it is paired with (+inf for the other pairs; the same for every arm path of a task)."""
        p, R = np.asarray(object_p, dtype=float), np.asarray(object_R, dtype=float)
        key = ("ends", p[0].tobytes(), R[0].tobytes(), p[-1].tobytes(), R[-1].tobytes())
        distances = self._ends.get(key)
        if distances is None:
            distances = np.full((2, len(self._pairs)), np.inf)
            if self.object_index is not None:
                for c in np.flatnonzero(self.world_pairs[:len(self._pairs)]).tolist():
                    for row, k in enumerate((0, len(p) - 1)[:min(len(p), 2)]):  # one pose: first and last
                        distances[row, c] = self._held_distance(c, p[k], R[k])
                if len(p) == 1:
                    distances[1] = distances[0]
            distances.flags.writeable = False
            if len(self._ends) >= ENDS_KEPT:  # a planner's many tasks in one process: the memory stays bounded
                self._ends.clear()
            self._ends[key] = distances
        return distances

    def inside_at_ends(self, t: NDArray[np.float64], object_p: NDArray[np.float64],
                       object_R: NDArray[np.float64]) -> list[str]:
        """A line per obstacle the held object is inside of (deeper than :data:`SUPPORT_GAP`) at the task's first or
        last pose (times ``t`` (K,) [s], poses (K, 3) and (K, 3, 3) in the world): every path collides with it
        there, whatever the arm does. Obstacles are convex (a mesh obstacle is its hull); the arm's base link,
        a triangle mesh whose signed distance is not a depth, is left to the reasons."""
        if not self.checked or self.object_index is None:
            return []
        distances = self._end_distances(object_p, object_R)
        lines = []
        ends = ((0, "first"),) if len(t) == 1 else ((0, "first"), (len(t) - 1, "last"))
        for row, (k, which) in enumerate(ends):
            for c in np.flatnonzero(distances[row] < -SUPPORT_GAP).tolist():
                pair = self.geom_model.collisionPairs[c]
                other = self.geom_model.geometryObjects[pair.second if pair.first == self.object_index else pair.first]
                if isinstance(other.geometry, coal.BVHModelBase):  # a base link's mesh: no depth (its triangles')
                    continue
                a, b = self._pair_names(c)
                other = b if a == OBJECT_NAME else a
                lines.append(f"the held object is {-distances[row, c] * 1000:.3g} mm inside {other} at the task's "
                             f"{which} pose (t = {float(t[k]):g} s), expected on it (within "
                             f"{SUPPORT_GAP * 1000:g} mm) or clear of it")
        return lines

    def _next_todo(self, walk: _Walk, c: int, k0: int, anchor: float, upto: int) -> tuple[int, float]:
        """The next interval from ``k0`` (before ``upto``; ``upto`` when none) that pair ``c`` must look into and
        its anchor there, from its ``anchor`` before ``k0`` (:meth:`_between`: the same steps, one pair)."""
        if k0 >= upto:
            return upto, anchor
        lower = (walk.lb[k0:upto + 1, c] - self._margin[c]).tolist()
        bound = walk.bound[k0:upto, c].tolist()
        active = self._active(len(walk.t), walk.resting)[k0:upto, c].tolist()
        for i, b in enumerate(bound):
            anchor = max(anchor, lower[i])
            if active[i] and anchor <= b and lower[i + 1] <= b:
                return k0 + i, anchor
            anchor -= b
        return upto, anchor

    def _interval(self, walk: _Walk, k: int, pairs: NDArray[np.int64], anchor: NDArray[np.float64]
                  ) -> tuple[float | None, NDArray[np.float64]]:
        """Look into interval ``k`` for ``pairs`` with their ``anchor``: their ends' hulls' distances (their convex
        pieces' where they have them, :meth:`_refine`), then the bisection; where a collision is (None: free) and their
        anchors raised by their distances at ``k``."""
        bound, margin = walk.bound[k], self._margin
        self._refine(walk, k, pairs)
        anchor = np.maximum(anchor, walk.lb[k, pairs] - margin[pairs])
        near = pairs[anchor <= bound[pairs]]
        self._refine(walk, k + 1, near)
        near = near[walk.lb[k + 1, near] - margin[near] <= bound[near]]
        if near.size:
            return self._bisect(walk, k, (0.0, 1.0), near, (walk.lb[k, near], walk.lb[k + 1, near]), 0), anchor
        return None, anchor

    def _bisect(self, walk: _Walk, k: int, span: tuple[float, float], pairs: NDArray[np.int64],
                ends: tuple[NDArray[np.float64], NDArray[np.float64]], depth: int) -> float | None:
        """The earliest bisection point of ``span`` of interval ``k`` where one of ``pairs`` collides (None: the
        span is certified free), given lower bounds of their distances at the span's ends."""
        s0, s1 = span
        lo, hi = hermite_span(walk.coef[:, k], walk.roots[:, k], walk.at_roots[:, k], s0, s1)
        bound = walk.weights[pairs] @ (hi - lo)
        keep = (np.maximum(*ends) - self._margin[pairs] <= bound) & (bound > RESOLUTION)
        if not keep.any() or depth >= MAX_BISECTIONS:
            return None
        pairs, ends = pairs[keep], (ends[0][keep], ends[1][keep])
        s = 0.5 * (s0 + s1)
        mid, hit = self._at_point(walk, k, s, pairs)
        left = self._bisect(walk, k, (s0, s), pairs, (ends[0], mid), depth + 1)
        if left is not None or hit:
            return s if left is None else left
        return self._bisect(walk, k, (s, s1), pairs, (mid, ends[1]), depth + 1)

    def _at_point(self, walk: _Walk, k: int, s: float, pairs: NDArray[np.int64]) -> tuple[NDArray[np.float64], bool]:
        """Lower bounds of the distances of ``pairs`` at ``s`` in interval ``k`` and whether one collides there;
        a pair whose hulls touch there (and its convex pieces, where it has them) gets coal's verdict on the
        meshes (then its exact distance), a pair that counts in the clearance its exact distance when its bound
        (the pieces' where it has them) is below the least measured."""
        self._put(walk, k, s)
        walk.subdivisions += 1
        lower, exact = self._lower(pairs)
        t = float(walk.t[k] + s * (walk.t[k + 1] - walk.t[k]))
        counts = self._counted(walk)
        for n, c in enumerate(pairs.tolist()):
            if (not exact[n] and c in self._pieces
                    and (lower[n] - self._margin[c] <= 0.0 or (counts[c] and lower[n] < walk.best))):
                lower[n] = max(float(lower[n]), self._pieces_lower(c))
            if lower[n] - self._margin[c] <= 0.0:
                if self._collides(c, float(lower[n]), bool(exact[n])):
                    return lower, True
                if not exact[n]:
                    lower[n], exact[n] = self._exact(c), True
            if counts[c] and lower[n] < walk.best:
                if not exact[n]:
                    lower[n], exact[n] = self._exact(c), True
                self._record(walk, c, float(lower[n]), t)
        return lower, False

    def _reason(self, q: NDArray[np.float64], t: float, exempt: NDArray[np.bool_] | None = None,
                gap: NDArray[np.float64] | None = None) -> Reason:
        """The collision at ``q``: every pair whose lower bound is within :data:`REASON_SLACK` of its margin computed
        again with its contact to name them, with the deepest penetration [m] (a pair whose bound is farther cannot
        collide); ``exempt``: (P,) the pairs of the object and the obstacles it rests on there (the samples of its
        spans at the ends and the interval after them: :func:`_exempt`); ``gap``: (P,) lower bounds of the pairs'
        distances at ``q`` when known (else the bounding spheres' gaps)."""
        if gap is None:
            gap = self._sphere_gaps(q)
        self._place(q)
        gd = self.geom_data
        bodies: list[tuple[str, str]] = []
        depth = 0.0
        for c in np.flatnonzero(gap - self._margin <= REASON_SLACK).tolist():
            if exempt is not None and exempt[c]:
                continue
            request = gd.collisionRequests[c]
            request.enable_contact = True
            hit = pin.computeCollision(self.geom_model, gd, c)
            request.enable_contact = False
            if hit:
                bodies.append(self._pair_names(c))
                result = gd.collisionResults[c]
                if result.numContacts():
                    depth = max(depth, abs(float(result.getContact(0).penetration_depth)))
        return contact_reason(list(dict.fromkeys(bodies)), depth, t)


_A = TypeVar("_A", bound=np.generic)


def _pair_major(x: NDArray[_A]) -> NDArray[_A]:
    """A (B, K, P) array as a C-contiguous (B, P, K) copy: its [n].T is path n's (K, P) array, column-major."""
    return np.ascontiguousarray(np.swapaxes(x, 1, 2))


def _checked_object_path(object_p: NDArray[np.float64], object_R: NDArray[np.float64], K: int) -> None:
    """The held object's poses must be one per sample: (K, 3) positions and (K, 3, 3) orientations."""
    if np.shape(object_p) != (K, 3) or np.shape(object_R) != (K, 3, 3):
        raise UsageError(f"object poses of shapes {np.shape(object_p)} and {np.shape(object_R)}; expected ({K}, 3) "
                         f"and ({K}, 3, 3), one per sample", field="object_p")


def _on_supports(spans: NDArray[np.int64], K: int, intervals: bool) -> NDArray[np.bool_]:
    """(K, P) (``intervals``: (K - 1, P)) where the held object is on a support it rests on, from the (2, P) ``spans``
    of :meth:`PathCollisions._resting`: the samples of a span, and the intervals from its first sample up to the
    one after its last (the object leaves the support, or reaches it, inside it)."""
    n = K - 1 if intervals else K
    k = np.arange(n)[:, None]
    return (k < spans[0]) | (k >= n - spans[1])


def _exempt(walk: _Walk, k: int, interval: bool) -> NDArray[np.bool_] | None:
    """(P,) the pairs of the held object and the obstacles it rests on at sample ``k`` of the path (``interval``:
    inside interval ``k``; :func:`_on_supports`); None when none is."""
    if not walk.resting.size:
        return None
    on = _on_supports(walk.resting, len(walk.t), interval)[k]
    return on if on.any() else None


def path_collisions(robot: Robot, obj: GraspObject, obstacles: Sequence[Obstacle] = ()) -> PathCollisions:
    """The collision model of ``robot`` holding ``obj`` among ``obstacles`` and its mount plane (module
    docstring); :func:`_refuse_reserved` names first."""
    _refuse_reserved(obstacles)
    arm = arm_collisions(robot)
    notes = [] if arm.has_geometry else [arm.note]
    geom = arm.geom_model.copy()
    names = [arm.link_of(i) for i in range(geom.ngeoms)]
    holder = int(robot.model.frames[robot.ee_frame_id].parentJoint)
    if not arm.has_geometry:
        return PathCollisions(arm, geom, geometry_data(geom), None, names, notes, holder=holder)
    moving = [i for i in range(geom.ngeoms) if geom.geometryObjects[i].parentJoint != 0]
    fixed = [i for i in range(geom.ngeoms) if geom.geometryObjects[i].parentJoint == 0]  # the base link and its own
    shape, warnings = object_shape(obj)
    notes += warnings
    object_index = int(geom.addGeometryObject(pin.GeometryObject(OBJECT_NAME, holder, pin.SE3.Identity(), shape)))
    names.append(OBJECT_NAME)
    touch = _touching(robot, arm, geom, moving, holder)
    notes += _convex_touch(geom, touch, names)
    for i in moving:
        if i in touch or geom.geometryObjects[i].parentJoint != holder or robot.gripper is not None:
            geom.addCollisionPair(pin.CollisionPair(i, object_index))
    world_pairs = []
    for i in fixed:  # the held object against the arm's base, fixed in the world as an obstacle is
        geom.addCollisionPair(pin.CollisionPair(i, object_index))
        world_pairs.append(len(geom.collisionPairs) - 1)
    world = list(obstacles)
    if robot.mount != "none":
        world.append(mount_plane(robot))
    given = []  # the obstacles' indices (not the mount plane's)
    for n, ob in enumerate(world):
        shape, hull_notes = obstacle_shape(ob)
        notes += hull_notes
        index = _add_fixed(geom, ob.name, shape, ob.pose)
        names.append(ob.name if ob.name == MOUNT_NAME else ob.body)
        if n < len(obstacles):
            given.append(index)
        for i in moving:
            geom.addCollisionPair(pin.CollisionPair(i, index))
        geom.addCollisionPair(pin.CollisionPair(object_index, index))
        world_pairs.append(len(geom.collisionPairs) - 1)
    gd = geometry_data(geom)
    mask = np.zeros(len(geom.collisionPairs), dtype=bool)
    mask[world_pairs] = True
    for k, pair in enumerate(geom.collisionPairs):
        if {pair.first, pair.second} & {object_index} and {pair.first, pair.second} & touch:
            gd.collisionRequests[k].security_margin = -TOUCH_DEPTH
    model = PathCollisions(arm, geom, gd, object_index, names, notes, holder=holder, world_pairs=mask)
    overlaps = base_overlaps(geom, model._hulls, names, fixed, given, robot.base_in_world)  # its hulls, built once
    if overlaps:  # the time is a path's first sample's (:meth:`PathCollisions._overlap_at`)
        origin = {names[i]: f" ({ob.origin})" if ob.origin else "" for i, ob in zip(given, obstacles, strict=True)}
        model.overlap_notes = [f"{b}{origin[b]} overlaps the arm's base link {a} (depth {depth * 1000:.3g} mm): every "
                               "configuration collides with it; move the obstacle or the base "
                               "(docs/method.md#collisions)" for (a, b), depth in overlaps]
        model.notes += model.overlap_notes
        model.base_overlap = contact_reason([b for b, _ in overlaps], max(d for _, d in overlaps), 0.0)
    return model


def _refuse_reserved(obstacles: Sequence[Obstacle]) -> None:
    """Raise :class:`UsageError` for an obstacle named as one of mag's own bodies
    (:data:`mag.inputs.environment.RESERVED_NAMES`: its reasons and the clearance would take it for that body),
    however the obstacles were put together."""
    for ob in obstacles:
        if ob.name.strip() in RESERVED_NAMES:
            raise UsageError(f"obstacle named {ob.name!r}, the name of mag's own {ob.name.strip()}; expected another "
                             "name", field="environment")


def contact_reason(bodies: list[tuple[str, str]], depth: float, t: float) -> Reason:
    """A COLLISION reason at ``t`` [s] naming the pairs of ``bodies`` in contact (three, then how many more) with
    the deepest penetration ``depth`` [m]."""
    hits = [f"{a} with {b}" for a, b in bodies]
    shown = "; ".join(hits[:3]) + (f"; and {len(hits) - 3} more" if len(hits) > 3 else "")
    return Reason(ReasonKind.COLLISION, t=t, detail=shown or "contact", bodies=tuple(bodies), depth=depth,
                  value=depth)


def _touching(robot: Robot, arm: ArmCollisions, geom: pin.GeometryModel, moving: list[int], holder: int) -> set[int]:
    """The geometries that may touch the held object: the gripper's touch links (the fingers)."""
    if robot.gripper is None:
        return set()
    links = set(robot.gripper.touch_links)
    return {i for i in moving if arm.link_of(i) in links and geom.geometryObjects[i].parentJoint == holder}


def _convex_touch(geom: pin.GeometryModel, touch: set[int], names: list[str]) -> list[str]:
    """Make each touch geometry of ``geom`` that is a mesh its convex hull (in place): the allowance of
    :data:`TOUCH_DEPTH` is a negative security margin, which coal takes on convex shapes only (on a mesh it
    raises). The notes name a hull that differs from its mesh by more than :data:`HULL_VOLUME_TOLERANCE` of
    its volume (it is the touch link's collision shape against everything, solid inside)."""
    notes = []
    for i in sorted(touch):
        go = geom.geometryObjects[i]
        if not isinstance(go.geometry, coal.BVHModelBase):
            continue
        hull, volume, hull_volume, differs = mesh_hull(go.geometry)
        go.geometry = hull
        if differs:
            notes.append(f"{names[i]}: a touch link's collision mesh is taken as its convex hull "
                         f"({hull_volume:.6g} m^3, the mesh {volume:.6g} m^3), solid inside: the fingers' allowance "
                         "on the held object needs convex shapes (docs/method.md#collisions)")
    return notes


def mount_plane(robot: Robot) -> Obstacle:
    """The plane z = 0 of the robot's base frame as an obstacle (the half-space below it)."""
    return Obstacle(name=MOUNT_NAME, shape="plane", size=(), pose=robot.base_in_world.copy())


def _add_fixed(geom: pin.GeometryModel, name: str, shape: coal.CollisionGeometry, pose: pin.SE3) -> int:
    """Add a geometry fixed to the world (joint 0) at ``pose``; its index."""
    return int(geom.addGeometryObject(pin.GeometryObject(name, 0, 0, pose, shape)))


def obstacle_shape(ob: Obstacle) -> tuple[coal.CollisionGeometry, list[str]]:
    """The coal shape of an obstacle in its own frame (a plane: the half-space below its +z; a mesh: its convex
    hull) and a note when that hull differs from the mesh by more than :data:`HULL_VOLUME_TOLERANCE` of its
    volume, as for a held object (a bin or a shelf is solid inside its hull)."""
    if ob.shape == "box":
        return coal.Box(*ob.size), []
    if ob.shape == "cylinder":
        return coal.Cylinder(ob.size[0], ob.size[1]), []
    if ob.shape == "sphere":
        return coal.Sphere(ob.size[0]), []
    if ob.shape == "plane":
        return coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0), []
    loader = coal.MeshLoader()
    scale = ob.size[0] if ob.size else 1.0
    hull, volume, hull_volume, differs = mesh_hull(loader.load(str(ob.mesh), np.full(3, scale)))
    if not differs:
        return hull, []
    name = Path(str(ob.mesh)).name
    what = (f"mesh {name} encloses no volume (open or flat): its convex hull ({hull_volume:.6g} m^3)" if volume <= 0.0
            else f"the convex hull of mesh {name} ({hull_volume:.6g} m^3) differs from the mesh ({volume:.6g} m^3) by "
            f"more than {100 * HULL_VOLUME_TOLERANCE:g} %; the hull")
    return hull, [f"{ob.body}: {what} is the collision shape, solid inside (give a concave obstacle's parts as "
                  "obstacles of their own)"]


__all__ = ["MOUNT_NAME", "OBJECT_NAME", "TOUCH_DEPTH", "PathCollisions", "PathVerdict", "mount_plane", "obstacle_shape",
           "path_collisions"]
