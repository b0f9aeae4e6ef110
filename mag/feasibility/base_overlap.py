"""Obstacles that overlap the arm's base link, found once when the collision model is built.

The base link, and whatever is fixed to it, does not move: an obstacle inside it collides at every
configuration, so it is found once instead of along every path (obstacles are not paired with the base along
the path: a table the base stands on touches it). Lengths in metres, poses in the world frame
(docs/method.md#collisions).
"""

from __future__ import annotations

from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.feasibility.convex_bounds import shape_points

BASE_CLEAR = 1e-3
"""[m] How much higher than its own reach below the mount plane a base geometry is lifted for the second look of
:func:`base_overlaps`: an obstacle the lifted base does not touch is one the base stands on."""

_RAYS = np.array([[0.5773, 0.5774, 0.5773], [-0.2673, 0.8018, -0.5345], [0.8729, -0.2182, 0.4364]])
"""Directions of the rays whose crossings of a closed mesh say whether a point is inside it (a majority of three:
a ray through an edge or a vertex can miscount)."""


def base_overlaps(geom: pin.GeometryModel, hulls: pin.GeometryModel, names: Sequence[str], fixed: Sequence[int],
                  obstacles: Sequence[int], base: pin.SE3) -> list[tuple[tuple[str, str], float]]:
    """The obstacles (geometry indices ``obstacles`` of ``geom``, fixed in the world) that overlap the arm's base
    geometries (``fixed``: the base link's and those fixed to it), the base frame at ``base`` (world); ``hulls``:
    ``geom`` with its meshes as their convex hulls (same indices).

    An obstacle overlaps a base geometry when coal finds them in contact both as placed and with the base geometry
    lifted along the base's z by how far it reaches below the mount plane (the UR5's base link: 3 mm) and
    :data:`BASE_CLEAR` more: a table the base stands on touches only the unlifted base, a shelf just above it only
    the lifted one. A closed mesh is a surface to coal: an obstacle wholly inside it (its centre inside, not
    crossing the surface) overlaps it too.

    Returns:
        Per (base link, obstacle) name pair, once, the depth [m] of the obstacle in the base geometry's convex hull
        (the largest over that link's geometries; coal's signed distance): how far one must move to clear the
        other, at least the overlap's.
    """
    if not obstacles:
        return []
    up = base.rotation[:, 2]
    floor = float(up @ base.translation)
    found: dict[tuple[str, str], float] = {}
    for i in fixed:
        go = geom.geometryObjects[i]
        shape, placed = go.geometry, _transform(go.placement)
        lift = max(0.0, floor - lowest(shape, go.placement, up)) + BASE_CLEAR
        lifted = coal.Transform3s(go.placement.rotation, go.placement.translation + lift * up)
        hull, closed, looked = hulls.geometryObjects[i].geometry, None, False  # the closed mesh: when first needed
        for j in obstacles:
            ob = geom.geometryObjects[j]
            at = _transform(ob.placement)
            depth = _depth(hull, placed, ob.geometry, at)
            hit = _touch(shape, placed, ob.geometry, at) and _touch(shape, lifted, ob.geometry, at)
            if not hit and depth > 0 and not isinstance(ob.geometry, coal.Halfspace):  # inside the mesh, not crossing
                closed, looked = (closed, True) if looked else (_closed_mesh(shape), True)
                hit = closed is not None and mesh_contains(*closed, go.placement.actInv(ob.placement.act(
                    inner_point(ob.geometry))))
            if hit:
                key = (names[i], names[j])
                found[key] = max(found.get(key, 0.0), depth)
    return list(found.items())


def inner_point(shape: coal.CollisionGeometry) -> NDArray[np.float64]:
    """A point inside a convex shape, in its frame: a hull's vertex mean, else the origin (coal's primitives are
    centred there); a bounding box's centre can lie outside a hull (a tetrahedron's)."""
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), dtype=float).mean(axis=0)
    return np.zeros(3)


def lowest(shape: coal.CollisionGeometry, placement: pin.SE3, up: NDArray[np.float64]) -> float:
    """[m] The least height along the unit vector ``up`` (world) of ``shape`` at ``placement``: exact for a mesh,
    a convex hull, a box, a sphere, a cylinder, a capsule, a cone and an ellipsoid (coal's frames: an axis along
    z, centred); the bottom of its bounding sphere for another shape."""
    d = placement.rotation.T @ np.asarray(up, dtype=float)  # up in the shape's frame
    centre = float(placement.translation @ up)
    points = shape_points(shape)  # a mesh's vertices, a hull's points, a box's corners
    if points is not None:
        return centre + float(np.min(points @ d))
    if isinstance(shape, coal.Sphere):
        return centre - float(shape.radius)
    if isinstance(shape, coal.Ellipsoid):
        return centre - float(np.linalg.norm(np.asarray(shape.radii, dtype=float) * d))
    across = float(np.sqrt(max(0.0, 1.0 - d[2] ** 2)))
    if isinstance(shape, coal.Capsule):
        return centre - float(shape.halfLength) * abs(float(d[2])) - float(shape.radius)
    if isinstance(shape, coal.Cylinder):
        return centre - float(shape.halfLength) * abs(float(d[2])) - float(shape.radius) * across
    if isinstance(shape, coal.Cone):  # apex at +halfLength, base disc at -halfLength
        h, r = float(shape.halfLength), float(shape.radius)
        return centre - max(-h * float(d[2]), h * float(d[2]) + r * across)
    shape.computeLocalAABB()
    return float(placement.act(np.asarray(shape.aabb_center, dtype=float)) @ up) - float(shape.aabb_radius)


def mesh_contains(vertices: NDArray[np.float64], triangles: NDArray[np.int64], point: NDArray[np.float64]) -> bool:
    """Whether ``point`` (the mesh's frame) is inside the closed triangle mesh (V, 3) ``vertices``, (T, 3)
    ``triangles``: an odd number of crossings by most of three rays (Moeller-Trumbore)."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    e1, e2, s = b - a, c - a, np.asarray(point, dtype=float) - a
    odd = 0
    for ray in _RAYS:
        h = np.cross(ray, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-15
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        u = np.einsum("ij,ij->i", s, h) * inv
        qv = np.cross(s, e1)
        v = (qv @ ray) * inv
        t = np.einsum("ij,ij->i", e2, qv) * inv
        crossings = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        odd += int(np.count_nonzero(crossings)) % 2
    return odd >= 2


def _closed_mesh(shape: coal.CollisionGeometry) -> tuple[NDArray[np.float64], NDArray[np.int64]] | None:
    """A BVH mesh's vertices and triangles, its coincident vertices merged, when it is closed (every edge shared by
    exactly two triangles): a point can then be inside it; None for another shape or an open mesh."""
    if not isinstance(shape, coal.BVHModelBase) or shape.num_tris == 0:
        return None
    vertices = np.asarray(shape.vertices(), dtype=float)
    triangles = np.array([[shape.tri_indices(i)[k] for k in range(3)] for i in range(shape.num_tris)], dtype=np.int64)
    _, first, merged = np.unique(np.round(vertices, 9), axis=0, return_index=True, return_inverse=True)
    triangles = first[merged.reshape(-1)][triangles]
    edges = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    return (vertices, triangles) if np.all(count == 2) else None


def _touch(a: coal.CollisionGeometry, at_a: coal.Transform3s, b: coal.CollisionGeometry, at_b: coal.Transform3s
           ) -> bool:
    """Whether coal finds the two shapes in contact."""
    return bool(coal.collide(a, at_a, b, at_b, coal.CollisionRequest(), coal.CollisionResult()))


def _depth(hull: coal.CollisionGeometry, at: coal.Transform3s, other: coal.CollisionGeometry,
           at_other: coal.Transform3s) -> float:
    """[m] The penetration of ``other`` into the convex ``hull`` (a base mesh's hull, or a convex base shape): minus
    coal's signed distance, 0 when they are apart or only touch."""
    distance = coal.distance(hull, at, other, at_other, coal.DistanceRequest(), coal.DistanceResult())
    return max(0.0, -float(distance))


def _transform(placement: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(placement.rotation, placement.translation)


__all__ = ["BASE_CLEAR", "base_overlaps", "inner_point", "lowest", "mesh_contains"]
