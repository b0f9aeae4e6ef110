"""The arms of a scene against each other along the task (docs/method.md#arms-against-each-other).

One :class:`BetweenArms` per scene, built from each arm's :class:`~mag.feasibility.collisions.ArmCollisions`
(the URDF's collision geometry on the Robot's chain, placed at the arm's base). Every geometry of one
arm is paired with every geometry of every other arm, except two geometries that are both fixed to the
world (two bases stand where the user put them). Each (arm, pair) joint path is placed once, one forward
kinematics per sample, and cached; a tuple of pairs then costs only the bounding-sphere test of its
geometry pairs at every sample and a ``coal.collide`` on the pairs whose spheres come within
:data:`~mag.feasibility.path_check.NEAR`. Arms with no collision geometry take no part. Lengths in
metres, poses in the world frame.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.exceptions import ModelError
from mag.feasibility.arm_motion import PathMotion, path_motion
from mag.feasibility.collisions import ArmCollisions, FingerMotion
from mag.feasibility.convex_bounds import hull_lower, hull_request, solid_hull
from mag.feasibility.motion_bound import ChainMotion, chain_motion
from mag.feasibility.path_check import MAX_BISECTIONS, NEAR, RESOLUTION
from mag.reasons import Reason, ReasonKind

JointPaths = Callable[[NDArray[np.int64]], tuple[NDArray[np.float64], NDArray[np.float64]]]
"""An arm's joint paths: pair indices (P,) -> (P, K, nq) q [rad or m] and (P, K, nv) qd of those pairs."""

CACHE_BYTES = 256 * 2**20
"""[bytes] Placed pair paths kept per scene; the oldest are dropped (and placed again if asked for)."""
MEMO_ENTRIES = 1 << 20
"""Results of (arm pair, pair, pair) checks kept (three or more arms share them between tuples)."""
BLOCK_ENTRIES = 1 << 21
"""Sphere gaps (tuples x samples x geometry pairs) computed per block."""

Contact = tuple[float, list[tuple[int, int, float]]]
"""The first time [s] two arms' paths are found in contact (a sample, or a point inside an interval) and the
contacts there: (geometry of the first, of the second, depth [m])."""


@dataclass
class ArmShapes:
    """One arm's collision geometry as arrays.

    Attributes:
        index: The arm's position in the scene. name: its name (in reasons).
        collisions: Its ArmCollisions (``model`` gives the forward kinematics; own ``data`` here).
        joint: (G,) parent joint of each geometry (0: fixed to the world).
        local: (G, 4, 4) each geometry's placement in its joint's frame (world for joint 0).
        centre: (G, 3) each bounding sphere's centre in its joint's frame [m]. radius: (G,) [m].
        box_centre: (G, 3) centre of each geometry's local AABB, geometry frame [m]; half: (G, 3) its
            half extents [m] (a box containing the geometry, turning with it).
        shapes: The coal shapes. links: per geometry, its link's name. data: Pinocchio data of its model.

    Placed pair paths are cached (:meth:`ensure`, then :meth:`slots` into :attr:`poses` and :attr:`centres`).
    """

    index: int
    name: str
    collisions: ArmCollisions
    joint: NDArray[np.int64]
    local: NDArray[np.float64]
    centre: NDArray[np.float64]
    radius: NDArray[np.float64]
    box_centre: NDArray[np.float64]
    half: NDArray[np.float64]
    shapes: list[coal.CollisionGeometry]
    links: list[str]
    data: pin.Data = field(repr=False)
    fingers: dict[int, FingerMotion] = field(default_factory=dict, repr=False)
    """Finger geometries and how they move with the gripper's opening (opened per pair: :meth:`place`)."""
    hulls: list[coal.CollisionGeometry] = field(default_factory=list, repr=False)
    """Per geometry its convex hull (a mesh's, built once; another shape itself): cheap lower bounds."""
    chain: ChainMotion | None = field(default=None, repr=False)
    """The joints for the bound between samples (None: a joint it does not cover; checked at the samples)."""
    poses: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0, 0, 4, 4)), repr=False)
    """(S, K, G, 4, 4) world placements of the geometries of the cached pairs, by slot."""
    centres: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0, 0, 3)), repr=False)
    """(S, K, G, 3) their bounding-sphere centres [m]."""
    _slot: dict[int, int] = field(default_factory=dict, repr=False)
    _motion: dict[int, PathMotion] = field(default_factory=dict, repr=False)
    _opening: dict[int, float | None] = field(default_factory=dict, repr=False)

    def slots(self, pairs: NDArray[np.int64]) -> NDArray[np.int64]:
        """The cache slots of ``pairs`` (placed by :meth:`ensure`)."""
        return np.array([self._slot[int(p)] for p in pairs], dtype=np.int64)

    def slot(self, pair: int) -> int:
        """The cache slot of one pair (placed by :meth:`ensure`)."""
        return self._slot[pair]

    def motion(self, pair: int) -> PathMotion | None:
        """The between-samples motion of a cached pair path (None without a chain or intervals)."""
        return self._motion.get(pair)

    def opening(self, pair: int) -> float | None:
        """The gripper's opening [m] while a cached pair holds (None: the fingers as locked)."""
        return self._opening.get(pair)

    def ensure(self, pairs: NDArray[np.int64], paths: JointPaths, limit: int, t: NDArray[np.float64],
               openings: NDArray[np.float64] | None = None) -> None:
        """Place the pair paths among ``pairs`` not cached yet, one forward kinematics per sample, their q and qd
        fetched in one call, the fingers at ``openings[pair]`` [m] (NaN or None: as locked), with their motion
        between the samples ``t`` [s]; the cache starts again when it would pass ``limit`` bytes."""
        wanted = sorted({int(p) for p in pairs})
        K, G = len(t), len(self.joint)
        if self.poses.shape[1:3] != (K, G):  # another task's samples (or none yet): start again
            self.poses, self.centres, self._slot = np.zeros((0, K, G, 4, 4)), np.zeros((0, K, G, 3)), {}
            self._motion = {}
        missing = [p for p in wanted if p not in self._slot]
        if not missing:
            return
        q, qd = paths(np.array(missing, dtype=np.int64))
        if (len(self._slot) + len(missing)) * K * G * 19 * 8 > limit:
            keep = [p for p in wanted if p in self._slot]
            old = self.slots(np.array(keep, dtype=np.int64))
            self.poses, self.centres = self.poses[old], self.centres[old]
            self._slot = {p: i for i, p in enumerate(keep)}
            self._motion = {p: m for p, m in self._motion.items() if p in self._slot}
        for p in missing:
            width = None if openings is None or not self.fingers else float(openings[p])
            self._opening[p] = width if width is not None and np.isfinite(width) else None
        placed = [self.place(qp, self._opening[p]) for p, qp in zip(missing, q, strict=True)]
        first = len(self._slot)
        self.poses = np.concatenate([self.poses, np.array([x[0] for x in placed])])
        self.centres = np.concatenate([self.centres, np.array([x[1] for x in placed])])
        self._slot.update({p: first + i for i, p in enumerate(missing)})
        if self.chain is not None and K >= 2:
            for i, p in enumerate(missing):
                self._motion[p] = path_motion(self.chain, self.collisions.model, self.joint,
                                              self._held(self._opening[p])[1], self.radius, q[i], qd[i], t)
        return None

    def _held(self, opening: float | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(G, 4, 4) the geometries' placements and (G, 3) sphere centres in their joints' frames, the fingers
        moved to ``opening`` [m] along their axes (None: as locked)."""
        if opening is None or not self.fingers:
            return self.local, self.centre
        local, centre = self.local.copy(), self.centre.copy()
        for g, finger in self.fingers.items():
            shift = finger.shift(opening)
            local[g, :3, 3] += shift
            centre[g] += shift
        return local, centre

    def place(self, q: NDArray[np.float64], opening: float | None = None
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World placements (K, G, 4, 4) and sphere centres (K, G, 3) [m] of a (K, nq) joint path, the fingers at
        ``opening`` [m] (None: as locked)."""
        model, data = self.collisions.model, self.data
        local, centre = self._held(opening)
        joints = np.empty((len(q), model.njoints, 4, 4))
        for k in range(len(q)):
            pin.forwardKinematics(model, data, q[k])
            joints[k] = [M.homogeneous for M in data.oMi]
        on = joints[:, self.joint]  # (K, G, 4, 4)
        centres = np.einsum("kgij,gj->kgi", on[:, :, :3, :3], centre) + on[:, :, :3, 3]
        return on @ local, centres


def arm_shapes(index: int, name: str, arm: ArmCollisions) -> ArmShapes:
    """The arrays of ``arm``'s geometries (bounding spheres and boxes from coal's local AABBs)."""
    geom = arm.geom_model
    gos = [geom.geometryObjects[g] for g in range(geom.ngeoms)]
    centre, radius = np.zeros((len(gos), 3)), np.zeros(len(gos))
    lo, hi = np.zeros((len(gos), 3)), np.zeros((len(gos), 3))
    for g, go in enumerate(gos):
        go.geometry.computeLocalAABB()
        centre[g] = go.placement.act(np.asarray(go.geometry.aabb_center, dtype=float))
        radius[g] = float(go.geometry.aabb_radius)
        lo[g], hi[g] = go.geometry.aabb_local.min_, go.geometry.aabb_local.max_
    try:
        chain: ChainMotion | None = chain_motion(arm.model)
    except ModelError:
        chain = None
    hulls = []
    for go in gos:
        shape = go.geometry
        if isinstance(shape, coal.BVHModelBase):
            shape = solid_hull(shape.vertices())
        hulls.append(shape)
    return ArmShapes(index=index, name=name, collisions=arm, chain=chain, hulls=hulls, fingers=dict(arm.fingers),
                     joint=np.array([go.parentJoint for go in gos], dtype=np.int64),
                     local=np.array([go.placement.homogeneous for go in gos]).reshape(-1, 4, 4),
                     centre=centre, radius=radius, box_centre=(lo + hi) / 2, half=(hi - lo) / 2,
                     shapes=[go.geometry for go in gos], links=[arm.link_of(g) for g in range(len(gos))],
                     data=arm.model.createData())


def boxes_apart(Ma: NDArray[np.float64], ca: NDArray[np.float64], ea: NDArray[np.float64],
                Mb: NDArray[np.float64], cb: NDArray[np.float64], eb: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(Q,) True where two oriented boxes are separated (the 15 axes of the separating-axis theorem).

    Box ``a``: centre ``ca`` (Q, 3) and half extents ``ea`` (Q, 3) [m] in the frame ``Ma`` (Q, 4, 4); ``b``
    likewise. Extents grow by :data:`BOX_SLACK` so that rounding never separates touching boxes. Written
    element by element over the Q pairs (numpy's batched 3 x 3 products are slower).
    """
    Ra, Rb = Ma[:, :3, :3].transpose(1, 2, 0), Mb[:, :3, :3].transpose(1, 2, 0)  # (3, 3, Q)
    pa = [Ma[:, i, 3] + sum(Ra[i, j] * ca[:, j] for j in range(3)) for i in range(3)]
    d = [Mb[:, i, 3] + sum(Rb[i, j] * cb[:, j] for j in range(3)) - pa[i] for i in range(3)]
    R = [[sum(Ra[k, i] * Rb[k, j] for k in range(3)) for j in range(3)] for i in range(3)]  # b's axes in a's frame
    t = [sum(Ra[k, i] * d[k] for k in range(3)) for i in range(3)]  # centre offset in a's frame
    A = [[np.abs(R[i][j]) + 1e-9 for j in range(3)] for i in range(3)]
    xa = [ea[:, i] + BOX_SLACK for i in range(3)]
    xb = [eb[:, j] + BOX_SLACK for j in range(3)]
    apart = np.zeros(len(Ma), dtype=bool)
    for i in range(3):
        apart |= np.abs(t[i]) > xa[i] + sum(A[i][j] * xb[j] for j in range(3))
    for j in range(3):
        apart |= np.abs(sum(R[i][j] * t[i] for i in range(3))) > sum(A[i][j] * xa[i] for i in range(3)) + xb[j]
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            apart |= np.abs(t[i2] * R[i1][j] - t[i1] * R[i2][j]) > (xa[i1] * A[i2][j] + xa[i2] * A[i1][j]
                                                                    + xb[j1] * A[i][j2] + xb[j2] * A[i][j1])
    return apart


ONSET_STEPS = 8
"""A tuple touching at a sample is also looked at in the interval before it, at this many equal steps: its
reason's time is the earliest of those points where the arms touch, or the sample's when none."""

BOX_SLACK = 1e-6
"""[m] Added to the half extents of the boxes of :func:`boxes_apart` (rounding of the placements)."""


@dataclass
class BetweenArms:
    """The arms of one scene with collision geometry, checked against each other (module docstring).

    Not thread-safe (its caches and Pinocchio data are written by every query).

    Attributes:
        arms: The arms with collision geometry, in scene order.
    """

    arms: tuple[ArmShapes, ...]
    _memo: dict[tuple[int, int, int, int], Contact | None] = field(default_factory=dict, repr=False)
    _request: coal.CollisionRequest = field(default_factory=coal.CollisionRequest, repr=False)
    _deep: coal.CollisionRequest = field(default_factory=coal.CollisionRequest, repr=False)
    _distance_request: coal.DistanceRequest = field(default_factory=lambda: hull_request(coal.DistanceRequest()),
                                                     repr=False)

    def __post_init__(self) -> None:
        """The request that also asks for the contact point (its penetration depth names how deep)."""
        self._deep.enable_contact = True

    @property
    def checked(self) -> bool:
        """True when at least two arms have collision geometry (else nothing is checked)."""
        return len(self.arms) >= 2

    def contacts(self, tuples: NDArray[np.int64], paths: Sequence[JointPaths], t: NDArray[np.float64],
                 openings: Sequence[NDArray[np.float64] | None] | None = None) -> dict[int, Reason]:
        """Per row of ``tuples`` (T, n) (pair indices, one column per scene arm) whose arms touch each other,
        at a sample or between two, the COLLISION reason of the first contact found; ``paths[a]`` gives arm
        ``a``'s joint paths; ``t`` (K,) sample times [s]; ``openings[a]`` (by pair index) arm ``a``'s gripper
        opening while holding [m] (NaN, or None for the arm or all: the fingers as locked). Rows whose arms
        stay apart are absent."""
        out: dict[int, Reason] = {}
        if not self.checked or not len(tuples):
            return out
        G = max(len(arm.joint) for arm in self.arms)
        step = max(1, BLOCK_ENTRIES // (len(t) * G * G))
        duos = [(A, B) for i, A in enumerate(self.arms) for B in self.arms[i + 1:]]
        for start in range(0, len(tuples), step):
            rows = tuples[start:start + step]
            for arm in self.arms:
                arm.ensure(rows[:, arm.index], paths[arm.index], CACHE_BYTES // len(self.arms), t,
                           None if openings is None else openings[arm.index])
            new = sum(len(np.unique(rows[:, [A.index, B.index]], axis=0)) for A, B in duos)
            if len(self._memo) + new > MEMO_ENTRIES:  # before any duo of the block: its rows all find theirs
                self._memo.clear()
            for A, B in duos:
                self._check_duo(A, B, rows, t)
            for r, row in enumerate(rows):
                found = {(A.index, B.index): c for A, B in duos
                         if (c := self._memo[(A.index, int(row[A.index]), B.index, int(row[B.index]))]) is not None}
                if found:
                    first = min(c[0] for c in found.values())
                    out[start + r] = self._reason({ab: c[1] for ab, c in found.items() if c[0] == first}, first)
        return out

    def _check_duo(self, A: ArmShapes, B: ArmShapes, rows: NDArray[np.int64], t: NDArray[np.float64]) -> None:
        """The first contact of each (pair of A, pair of B) in ``rows`` not checked yet, into the memo: at the
        samples, bounding spheres within NEAR, then boxes not apart, then coal, sample by sample. Pairs apart
        at every sample are then certified inside every interval (:meth:`_first_between`); pairs touching at a
        sample get the earliest touching point of the interval before it (:meth:`_onset`), the intervals before
        that one are not searched (a contact that starts there, ends, and touches again at the sample is
        reported at the later time; the verdict is the same)."""
        combos = np.unique(rows[:, [A.index, B.index]], axis=0)
        combos = np.array([c for c in combos.tolist() if (A.index, c[0], B.index, c[1]) not in self._memo],
                          dtype=np.int64).reshape(-1, 2)
        for pa, pb in combos.tolist():
            self._memo[(A.index, pa, B.index, pb)] = None
        if not len(combos):
            return
        quads = self._candidates(A, B, combos)  # (Q, 4): combo, k, ga, gb in that order
        breaks = np.flatnonzero(np.diff(quads[:, 0])) + 1
        for group in np.split(quads, breaks) if len(quads) else []:
            pa, pb = (int(x) for x in combos[group[0, 0]])
            self._memo[(A.index, pa, B.index, pb)] = self._first_contact(A, B, pa, pb, group[:, 1:], t)
        for pa, pb in combos.tolist():
            key = (A.index, pa, B.index, pb)
            at_sample = self._memo[key]
            if at_sample is None:
                self._memo[key] = self._first_between(A, B, pa, pb, len(t) - 1, t)
            else:
                self._memo[key] = self._onset(A, B, pa, pb, int(np.searchsorted(t, at_sample[0])), t) or at_sample

    def _candidates(self, A: ArmShapes, B: ArmShapes, combos: NDArray[np.int64]) -> NDArray[np.int64]:
        """(Q, 4) ``(combo, k, ga, gb)``, lexicographic, where geometry ga of A's pair and gb of B's pair have
        bounding spheres within NEAR and boxes not apart at sample k (never two geometries fixed to the world)."""
        sa, sb = A.slots(combos[:, 0]), B.slots(combos[:, 1])
        ca, cb = A.centres[sa], B.centres[sb]  # (M, K, Ga, 3), (M, K, Gb, 3)
        # squared distances of the centres by |a|^2 + |b|^2 - 2 a.b (one batched product; NEAR covers rounding)
        d2 = (np.einsum("mkgi,mkgi->mkg", ca, ca)[..., None] + np.einsum("mkhi,mkhi->mkh", cb, cb)[:, :, None]
              - 2.0 * ca @ np.swapaxes(cb, -1, -2))
        reach = (A.radius[:, None] + B.radius[None] + NEAR) ** 2
        near = d2 <= reach
        near[:, :, (A.joint == 0)[:, None] & (B.joint == 0)[None]] = False
        quads = np.argwhere(near)
        if not len(quads):
            return quads
        m, k, ga, gb = quads.T
        Ma, Mb = A.poses[sa[m], k, ga], B.poses[sb[m], k, gb]
        apart = boxes_apart(Ma, A.box_centre[ga], A.half[ga], Mb, B.box_centre[gb], B.half[gb])
        return quads[~apart]

    def _first_contact(self, A: ArmShapes, B: ArmShapes, pa: int, pb: int, near: NDArray[np.int64],
                       t: NDArray[np.float64]) -> Contact | None:
        """The first sample where pair ``pa`` of A touches pair ``pb`` of B, its time and every contact there;
        None when they stay apart. ``near``: (Q, 3) ``(k, ga, gb)`` to hand to coal, by sample."""
        Ma, Mb = A.poses[A.slot(pa)], B.poses[B.slot(pb)]
        for k, ga, gb in near.tolist():
            if self._collide(A.shapes[ga], Ma[k, ga], B.shapes[gb], Mb[k, gb], self._request) is None:
                continue
            at_k = near[near[:, 0] == k].tolist()
            hits = [(g, h, self._collide(A.shapes[g], Ma[k, g], B.shapes[h], Mb[k, h], self._deep)) for _, g, h in at_k]
            return float(t[k]), [(g, h, d) for g, h, d in hits if d is not None]
        return None

    def _first_between(self, A: ArmShapes, B: ArmShapes, pa: int, pb: int, upto: int, t: NDArray[np.float64]
                       ) -> Contact | None:
        """The first contact of pair ``pa`` of A with pair ``pb`` of B inside one of the first ``upto``
        intervals (None: none, or an arm without the bound). A geometry pair is free over interval k when its
        distance at an end exceeds how far the two geometries can come closer (:mod:`mag.feasibility.arm_motion`):
        first with the bounding spheres' gaps, then coal's distances at both ends, then by bisection."""
        ma, mb = A.motion(pa), B.motion(pb)
        if ma is None or mb is None or upto < 1:
            return None
        sa, sb = A.slot(pa), B.slot(pb)
        gap = _sphere_gaps(A, B, A.centres[sa, :upto + 1], B.centres[sb, :upto + 1])  # (upto + 1, Ga, Gb)
        bound = ma.move[:upto, :, None] + mb.move[:upto, None, :]  # (upto, Ga, Gb)
        todo = np.maximum(gap[:-1], gap[1:]) <= bound
        for k in np.flatnonzero(todo.any(axis=(1, 2))).tolist():
            duo = np.argwhere(todo[k])  # (n, 2): ga, gb
            ends = tuple(np.array([self._lower(A, g, A.poses[sa, j, g], B, h, B.poses[sb, j, h])
                                   for g, h in duo.tolist()]) for j in (k, k + 1))
            near = np.maximum(*ends) <= bound[k, duo[:, 0], duo[:, 1]]
            if near.any():
                found = self._bisect(A, B, (ma, mb, A.opening(pa), B.opening(pb)), k, (0.0, 1.0), duo[near],
                                     (ends[0][near], ends[1][near]), 0)
                if found is not None:
                    return float(t[k] + found[0] * (t[k + 1] - t[k])), found[1]
        return None

    def _onset(self, A: ArmShapes, B: ArmShapes, pa: int, pb: int, k: int, t: NDArray[np.float64]
               ) -> Contact | None:
        """The earliest of the points ``k - 1 + j / ONSET_STEPS`` (j = 1 .. ONSET_STEPS - 1) of the interval
        before sample ``k``, where the two pairs touch, with the contacts there (None: none of them, or no
        interval): a tuple already known to collide at sample k gets a closer time of its first contact."""
        ma, mb = A.motion(pa), B.motion(pb)
        if ma is None or mb is None or k < 1:
            return None
        k -= 1
        for j in range(1, ONSET_STEPS):
            s = j / ONSET_STEPS
            (Ma,), (ca,) = A.place(ma.config(A.collisions.model, k, s)[None], A.opening(pa))
            (Mb,), (cb,) = B.place(mb.config(B.collisions.model, k, s)[None], B.opening(pb))
            near = np.argwhere(_sphere_gaps(A, B, ca, cb) <= NEAR).tolist()
            hits = [(g, h, d) for g, h in near
                    if (d := self._collide(A.shapes[g], Ma[g], B.shapes[h], Mb[h], self._deep)) is not None]
            if hits:
                return float(t[k] + s * (t[k + 1] - t[k])), hits
        return None

    def _bisect(self, A: ArmShapes, B: ArmShapes, motions: tuple[PathMotion, PathMotion, float | None, float | None],
                k: int, span: tuple[float, float], duo: NDArray[np.int64], ends: tuple[NDArray[np.float64], ...],
                depth: int) -> tuple[float, list[tuple[int, int, float]]] | None:
        """The earliest bisection point ``s`` of ``span`` of interval k where one of the geometry pairs ``duo``
        (n, 2) touches, with the contacts there (None: the span is certified free), given lower bounds of their
        distances at the span's ends; spans whose bound is at most RESOLUTION are taken as free. ``motions``:
        both pair paths' motions and the two grippers' openings [m] (None: as locked)."""
        s0, s1 = span
        bound = motions[0].moves(k, s0, s1)[duo[:, 0]] + motions[1].moves(k, s0, s1)[duo[:, 1]]
        keep = (np.maximum(*ends) <= bound) & (bound > RESOLUTION)
        if not keep.any() or depth >= MAX_BISECTIONS:
            return None
        duo, ends = duo[keep], (ends[0][keep], ends[1][keep])
        s = 0.5 * (s0 + s1)
        Ma, _ = A.place(motions[0].config(A.collisions.model, k, s)[None], motions[2])
        Mb, _ = B.place(motions[1].config(B.collisions.model, k, s)[None], motions[3])
        mid, hits = np.empty(len(duo)), []
        for n, (g, h) in enumerate(duo.tolist()):
            mid[n] = self._lower(A, g, Ma[0, g], B, h, Mb[0, h])
            if mid[n] > 0.0:
                continue
            depth_found = self._collide(A.shapes[g], Ma[0, g], B.shapes[h], Mb[0, h], self._deep)
            if depth_found is not None:
                hits.append((g, h, depth_found))
                mid[n] = 0.0
            elif A.hulls[g] is not A.shapes[g] or B.hulls[h] is not B.shapes[h]:  # hulls touch, meshes do not
                mid[n] = self._distance(A.shapes[g], Ma[0, g], B.shapes[h], Mb[0, h])
        left = self._bisect(A, B, motions, k, (s0, s), duo, (ends[0], mid), depth + 1)
        if left is not None:
            return left
        if hits:
            return s, hits
        return self._bisect(A, B, motions, k, (s, s1), duo, (mid, ends[1]), depth + 1)

    def _lower(self, A: ArmShapes, g: int, Ma: NDArray[np.float64], B: ArmShapes, h: int,
               Mb: NDArray[np.float64]) -> float:
        """A lower bound [m] of the distance of geometry g of A and h of B at world placements Ma and Mb: their
        convex hulls' distance (GJK, less :func:`hull_lower`'s margin: between primitives too, GJK's distance is
        within its tolerance above the true one)."""
        return hull_lower(self._distance(A.hulls[g], Ma, B.hulls[h], Mb))

    def _distance(self, a: coal.CollisionGeometry, Ma: NDArray[np.float64], b: coal.CollisionGeometry,
                  Mb: NDArray[np.float64]) -> float:
        """coal's distance [m] between shapes ``a`` and ``b`` at world placements ``Ma`` and ``Mb`` (4, 4); 0 or
        less when they touch."""
        result = coal.DistanceResult()
        coal.distance(a, coal.Transform3s(Ma[:3, :3], Ma[:3, 3]), b, coal.Transform3s(Mb[:3, :3], Mb[:3, 3]),
                      self._distance_request, result)
        return float(result.min_distance)

    @staticmethod
    def _collide(a: coal.CollisionGeometry, Ma: NDArray[np.float64], b: coal.CollisionGeometry,
                 Mb: NDArray[np.float64], request: coal.CollisionRequest) -> float | None:
        """None when shapes ``a`` and ``b`` at world placements ``Ma`` and ``Mb`` (4, 4) are apart, else the
        penetration depth [m] (0 when the request asks for no contact point)."""
        result = coal.CollisionResult()
        coal.collide(a, coal.Transform3s(Ma[:3, :3], Ma[:3, 3]), b, coal.Transform3s(Mb[:3, :3], Mb[:3, 3]),
                     request, result)
        if not result.isCollision():
            return None
        return abs(float(result.getContact(0).penetration_depth)) if result.numContacts() else 0.0

    def _reason(self, hits: dict[tuple[int, int], list[tuple[int, int, float]]], t: float) -> Reason:
        """The COLLISION reason of the contacts at one sample, per arm pair (first arm's body first)."""
        bodies: list[tuple[str, str]] = []
        depth = 0.0
        for (a, b), contacts in sorted(hits.items()):
            A, B = self.arms[a], self.arms[b]
            for ga, gb, d in contacts:
                bodies.append((f"{A.links[ga]} of {A.name}", f"{B.links[gb]} of {B.name}"))
                depth = max(depth, d)
        bodies = list(dict.fromkeys(bodies))
        shown = [f"{x} with {y}" for x, y in bodies]
        detail = "; ".join(shown[:3]) + (f"; and {len(shown) - 3} more" if len(shown) > 3 else "")
        return Reason(ReasonKind.COLLISION, t=t, detail=detail, bodies=tuple(bodies), depth=depth, value=depth)


def _sphere_gaps(A: ArmShapes, B: ArmShapes, ca: NDArray[np.float64], cb: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., Ga, Gb) the gaps [m] between the bounding spheres of A's geometries centred at ``ca`` (..., Ga, 3)
    and B's at ``cb`` (..., Gb, 3); +inf for two geometries both fixed to the world (never paired)."""
    gap = (np.linalg.norm(ca[..., :, None, :] - cb[..., None, :, :], axis=-1) - A.radius[:, None] - B.radius[None])
    return np.where((A.joint == 0)[:, None] & (B.joint == 0)[None], np.inf, gap)


def between_arms(arms: Sequence[tuple[str, ArmCollisions]]) -> BetweenArms:
    """The check of a scene's arms against each other: ``arms`` are (name, collision model) in scene order;
    those without collision geometry are left out."""
    return BetweenArms(tuple(arm_shapes(i, name, ac) for i, (name, ac) in enumerate(arms) if ac.has_geometry))


__all__ = ["BetweenArms", "JointPaths", "arm_shapes", "between_arms", "boxes_apart"]
