"""Lower bounds of distances from convex shapes: convex hulls at a tight GJK tolerance, and convex pieces.

coal's GJK (default criterion) stops once the distance ``d`` it returns is within ``tol * (1 + d)`` of a lower
bound of the true one (the best separating plane it found): :func:`hull_lower` takes that off, so the distance
of two convex hulls gives a lower bound of the distance of the meshes inside them.

A link mesh's triangles are split into at most :data:`PIECES` patches (k-means of the triangles' centroids from
farthest points, deterministic), each replaced by the convex hull of its triangles' vertices. Every triangle lies
in its patch's hull, so the pieces' union contains the mesh and their least distance to a convex shape is a lower
bound of the mesh's. On a concave link (the UR5's forearm, whose hull spans the hollow between the elbow and the
wrist, where the held box comes) it is much tighter than the whole hull's: the pieces follow the surface (a flat
patch is made a thin slab first, :func:`solid_hull`). :class:`PairPieces` holds one pair's pieces as a small
GeometryModel, so that Pinocchio places them and coal measures them in one call each. Lengths in metres
(docs/method.md#between-samples-collisions).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

HULL_TOLERANCE = 1e-9
"""GJK's tolerance for the distances between convex shapes (:func:`hull_request`)."""

SWEPT_RADIUS = 10.0
"""[m] Largest swept-sphere radius (coal's spheres and capsules) that :func:`hull_lower`'s margin covers."""

EPA_SLACK = 1e-5
"""[m] Taken off a penetration depth (EPA converges to 1e-6 m) by :func:`hull_lower`."""

FLAT = 1e-6
"""A point set whose least spread (singular value) is at most this fraction of its largest is flat
(:func:`solid_hull`)."""

THICKEN = 1e-5
"""Thickness, as a fraction of its extent, that :func:`solid_hull` gives a flat point set."""

CONVEX_ENOUGH = 0.9
"""A link mesh filling at least this fraction of its convex hull's volume gets no convex pieces
(:func:`nearly_convex`: the Panda's meshes, hulls already; the UR5's upper arm and forearm fill 0.64-0.68)."""

PIECES = 8
"""Patches a link mesh is split into (fewer when it has fewer than 4 triangles per patch)."""


def hull_lower(d: float) -> float:
    """A lower bound [m] of the distance between two convex shapes whose GJK distance at :data:`HULL_TOLERANCE`
    is ``d`` [m] (and so of the distance between the meshes inside them), rounding included: GJK's margin
    ``tol * (1 + d + r)``, with coal's swept-sphere radius r of a sphere or capsule up to :data:`SWEPT_RADIUS`;
    where the shapes touch (``d <= 0``, EPA's depth, within its tolerance of 1e-6 m) 1e-5 m more."""
    return d - HULL_TOLERANCE * (1.0 + abs(d) + SWEPT_RADIUS) - 1e-12 - (EPA_SLACK if d <= 0.0 else 0.0)


PROJECTION_SLACK = 1e-12
"""[m] Taken off :func:`projection_gaps`, with :data:`HULL_TOLERANCE` times (1 + the gap), for the rounding of the
placements and projections and so that a bound stays below coal's own distance of the same shapes (GJK stops
within its tolerance of the distance and reports up to about 3e-11 m less on the Panda's links and the held box)."""


def projection_gaps(relative: NDArray[np.float64], offset: NDArray[np.float64], points_a: NDArray[np.float64],
                    points_b: NDArray[np.float64], directions: NDArray[np.float64],
                    starts: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
    """(K, n) lower bounds [m] of the distances between the convex hulls of n vertex sets a_i (in a's frame) and of a
    vertex set b (in its own) at K placements of b in a's frame, each from one direction fixed in a's frame
    (separating axis): two hulls' projections on any unit direction are apart by at most their distance (by
    exactly it on the direction joining their nearest points; where they overlap on it the gap is negative, and
    the signed distance of overlapping hulls, minus their penetration depth, is at least that too).

    ``relative`` (3K, 3): the K rotations ``R_b^T R_a`` stacked; ``offset`` (K, 3): b's origin in a's frame,
    ``R_a^T (t_b - t_a)`` [m]; ``points_a`` (W, 3): the a_i's vertices one set after the other, ``starts`` (n,)
    each set's first row (None: one set); ``points_b`` (V, 3); ``directions`` (n, 3): unit vectors, from a_i toward
    b."""
    K, n = len(offset), len(directions)
    toward = (relative @ directions.T).reshape(K, 3, n)  # the directions in b's frame at each placement
    if n > 1:
        toward = toward.transpose(1, 0, 2)
    low_b = (points_b @ toward.reshape(3, K * n) if n > 1 else points_b @ toward[:, :, 0].T).min(axis=0)
    low_b = low_b.reshape(K, n) + offset @ directions.T
    if starts is None:
        high_a = (points_a @ directions.T).max(axis=0)
    else:  # each set along its own direction
        owner = np.repeat(np.arange(n), np.diff(np.append(starts, len(points_a))))
        high_a = np.maximum.reduceat(np.einsum("ij,ij->i", points_a, directions[owner]), starts)
    gaps = low_b - high_a
    return gaps - HULL_TOLERANCE * (1.0 + np.abs(gaps)) - PROJECTION_SLACK


def geometry_data(model: pin.GeometryModel, hulls: bool = False) -> pin.GeometryData:
    """A GeometryData of ``model`` whose queries start cold: Pinocchio's requests keep coal's last GJK guess per
    pair and start from it, so that a penetration depth or a distance found at one configuration moved (by up to
    1e-6 m, EPA's tolerance) with the queries made before it; mag's results depend on the configuration only.
    ``hulls``: its distances between convex shapes, at :func:`hull_request`'s tolerance."""
    data = pin.GeometryData(model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # coal 3 marks the flag deprecated; it is still read
        for request in list(data.collisionRequests) + list(data.distanceRequests):
            request.enable_cached_gjk_guess = False
            request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
    if hulls:
        for request in data.distanceRequests:
            hull_request(request)
    return data


def hull_request(request: coal.DistanceRequest) -> coal.DistanceRequest:
    """``request`` set to :data:`HULL_TOLERANCE` and coal's default criterion, whose guarantee :func:`hull_lower`
    uses."""
    request.gjk_tolerance = HULL_TOLERANCE
    request.gjk_convergence_criterion = coal.GJKConvergenceCriterion.Default
    return request


def nearly_convex(mesh: coal.BVHModelBase, hull: coal.ConvexBase) -> bool:
    """Whether ``mesh`` fills at least :data:`CONVEX_ENOUGH` of its convex ``hull``'s volume (then its hull's
    distance is close to its own and the pieces would only cost; an open mesh's volume means nothing: not)."""
    volume, hull_volume = float(mesh.computeVolume()), float(hull.computeVolume())
    return hull_volume > 0.0 and CONVEX_ENOUGH * hull_volume <= abs(volume) <= hull_volume * (1.0 + 1e-6)


def mesh_pieces(mesh: coal.BVHModelBase, hull: coal.ConvexBase, count: int = PIECES) -> list[coal.ConvexBase]:
    """The convex pieces of ``mesh`` (its geometry frame; module docstring); ``hull`` (its whole convex hull) alone
    for a mesh of fewer than 8 triangles."""
    vertices = np.asarray(mesh.vertices(), dtype=float)
    triangles = np.array([[t[0], t[1], t[2]] for t in map(mesh.tri_indices, range(mesh.num_tris))],
                         dtype=np.int64).reshape(-1, 3)
    count = min(count, len(triangles) // 4)
    if count < 2:
        return [hull]
    label = _clusters(vertices[triangles].mean(axis=1), count)
    return [solid_hull(vertices[np.unique(triangles[label == j])]) for j in np.unique(label).tolist()]


def _clusters(points: NDArray[np.float64], count: int, rounds: int = 10) -> NDArray[np.int64]:
    """(V,) a cluster label per point: ``count`` centres started at farthest points (from the first point),
    then ``rounds`` of Lloyd's iterations (deterministic)."""
    centres = [points[0]]
    near = np.einsum("ij,ij->i", points - points[0], points - points[0])
    for _ in range(count - 1):
        centres.append(points[int(np.argmax(near))])
        step = points - centres[-1]
        near = np.minimum(near, np.einsum("ij,ij->i", step, step))
    at = np.array(centres)
    square = np.einsum("ij,ij->i", points, points)[:, None]
    for _ in range(rounds + 1):
        label = np.argmin(square - 2.0 * points @ at.T + np.einsum("ij,ij->i", at, at)[None], axis=1)
        size = np.bincount(label, minlength=count)
        sums = np.stack([np.bincount(label, weights=points[:, i], minlength=count) for i in range(3)], axis=1)
        at = np.where(size[:, None] > 0, sums / np.maximum(size, 1)[:, None], at)
    return label


def solid_hull(points: NDArray[np.float64]) -> coal.Convex:
    """coal's convex hull (with its faces, so that volumes are defined) of (N, 3) ``points`` [m]. A flat set (its
    least spread at most :data:`FLAT` of its largest), a straight one or a single point is first made a slab
    :data:`THICKEN` of its extent thick (at least 1 um) across its thin directions: qhull needs a volume (on a
    flat set it crashes the process), and the hull still contains the points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = pts.mean(axis=0)
    # (3, 3) axes whatever N: the full U of an (N, 3) SVD would be N x N (a 22 000-vertex mesh: 3.9 GB)
    _, spread, axes = np.linalg.svd(pts - centre, full_matrices=len(pts) < 3)
    spread = np.concatenate([spread, np.zeros(3 - len(spread))])
    extent = float(np.ptp((pts - centre) @ axes[0]))
    thick = max(THICKEN * extent, 1e-6)
    for i in range(3):
        if spread[i] <= FLAT * spread[0] or len(pts) < 4:
            pts = np.vstack([pts + thick * axes[i], pts - thick * axes[i]])
    vec = coal.StdVec_Vec3s()
    for p in pts:
        vec.append(p)
    return coal.Convex.convexHull(vec, True, None)


def shape_points(shape: coal.CollisionGeometry) -> NDArray[np.float64] | None:
    """(V, 3) points whose hull is ``shape`` (a mesh's vertices, a hull's points, a box's corners) in its own
    frame [m]; None for other shapes."""
    if isinstance(shape, coal.BVHModelBase):
        return np.asarray(shape.vertices(), dtype=float)
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), dtype=float)
    if isinstance(shape, coal.Box):
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        return corners * np.asarray(shape.halfSide, dtype=float)
    return None


def capsule_of(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """A capsule containing (V, 3) ``points`` [m]: its segment's two ends and its radius, about their principal
    axis (the radius the points' largest distance from the axis, the segment as short as that allows; rounding
    covered)."""
    centre = points.mean(axis=0)
    axis = np.linalg.svd(points - centre, full_matrices=False)[2][0]
    along = (points - centre) @ axis
    across = np.linalg.norm(points - centre - along[:, None] * axis, axis=1)
    radius = float(across.max())
    reach = np.sqrt(np.maximum(radius * radius - across * across, 0.0))
    t0, t1 = float(np.min(along + reach)), float(np.max(along - reach))
    if t0 > t1:  # round: one centre
        t0 = t1 = 0.5 * (t0 + t1)
        radius = float(np.max(np.linalg.norm(points - (centre + t0 * axis), axis=1)))
    return centre + t0 * axis, centre + t1 * axis, radius * (1 + 1e-9) + 1e-12


@dataclass
class PairPieces:
    """A mesh's convex pieces against one other geometry, as a GeometryModel of its own (the pieces first, on
    the mesh's joint at its placement; the other geometry last, every piece paired with it).

    Attributes:
        model: The pieces and the other geometry. data: Its GeometryData (requests at :data:`HULL_TOLERANCE`).
        mesh, other: The two geometries' indices in the model they come from.
    """

    model: pin.GeometryModel
    data: pin.GeometryData
    mesh: int
    other: int
    vertices: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))  # the pieces', mesh's frame [m]
    starts: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # each piece's first row

    @classmethod
    def of(cls, geom_model: pin.GeometryModel, mesh: int, pieces: list[coal.ConvexBase], other: int) -> PairPieces:
        """The convex ``pieces`` (:func:`mesh_pieces`) of geometry ``mesh`` of ``geom_model`` (a BVH mesh) against
        its geometry ``other`` (a convex or primitive shape)."""
        mesh_go, other_go = geom_model.geometryObjects[mesh], geom_model.geometryObjects[other]
        model = pin.GeometryModel()
        for n, piece in enumerate(pieces):
            model.addGeometryObject(pin.GeometryObject(f"{mesh_go.name}/{n}", mesh_go.parentJoint,
                                                       mesh_go.placement, piece))
        last = model.addGeometryObject(pin.GeometryObject(other_go.name, other_go.parentJoint, other_go.placement,
                                                          other_go.geometry))
        for n in range(last):
            model.addCollisionPair(pin.CollisionPair(n, last))
        vertices = [np.asarray(piece.points(), dtype=float).reshape(-1, 3) for piece in pieces]
        starts = np.cumsum([0] + [len(v) for v in vertices[:-1]]).astype(np.int64)
        return cls(model, geometry_data(model, hulls=True), mesh, other, np.concatenate(vertices), starts)

    def place(self, mesh: pin.SE3 | None, other: pin.SE3 | None) -> None:
        """Set the placements on their joints of the mesh (its pieces) and of the other geometry (the held
        object, a finger at its opening); None: as it is."""
        if mesh is not None:
            for g in range(self.model.ngeoms - 1):
                self.model.geometryObjects[g].placement = mesh
        if other is not None:
            self.model.geometryObjects[self.model.ngeoms - 1].placement = other

    def normals(self) -> NDArray[np.float64]:
        """(n, 3) each piece's direction toward the other geometry (world) at the last :meth:`lower`."""
        results = self.data.distanceResults
        return np.array([results[n].normal for n in range(self.model.ngeoms - 1)], dtype=float)

    def lower(self, model: pin.Model, data: pin.Data) -> float:
        """A lower bound [m] of the pair's distance with the joints placed in ``data`` (forward kinematics
        done): the least :func:`hull_lower` of the pieces' distances."""
        pin.updateGeometryPlacements(model, data, self.model, self.data)
        n = pin.computeDistances(self.model, self.data)
        return hull_lower(float(self.data.distanceResults[n].min_distance))


__all__ = ["HULL_TOLERANCE", "PIECES", "PROJECTION_SLACK", "PairPieces", "capsule_of", "geometry_data", "hull_lower",
           "hull_request", "mesh_pieces", "nearly_convex", "projection_gaps", "shape_points", "solid_hull"]
