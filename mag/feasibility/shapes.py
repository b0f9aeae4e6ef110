"""Collision shapes of grasped objects: a :class:`~mag.inputs.objects.GraspObject` as a coal geometry.

Every shape is in the object frame (origin at the COM, the object's axes), in metres: a box is
``coal.Box(size)``, a cylinder ``coal.Cylinder(radius, length)`` along z (the axis
:mod:`mag.inputs.objects` gives cylinders), a planar outline the convex hull of the outline extruded
by a thickness about z = 0, a mesh its convex hull. Hulls over-approximate concave objects; a
warning says so.
"""

from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np
from numpy.typing import NDArray

from mag.exceptions import InputFileError, UsageError
from mag.feasibility.convex_bounds import solid_hull
from mag.inputs.objects import GraspObject

LAMINA_THICKNESS = 0.02
"""[m] Default thickness a planar (polygon) object is extruded to, centred on z = 0 (the 3D view's)."""

HULL_AREA_TOLERANCE = 1e-9
"""Relative excess of the outline's convex-hull area over the outline's area above which the outline is
not convex (a warning)."""

HULL_VOLUME_TOLERANCE = 0.01
"""Relative difference between a mesh's convex-hull volume and the mesh's volume above which the hull is
said to over-approximate the mesh (a warning)."""


def object_shape(obj: GraspObject, thickness: float = LAMINA_THICKNESS) -> tuple[coal.CollisionGeometry, list[str]]:
    """The object's collision geometry in the object frame [m] and warnings on its approximation.

    Args:
        obj: The object (``box``, ``cylinder``, ``polygon`` or ``mesh``).
        thickness: Extrusion [m] of a planar outline, centred on z = 0 (polygon objects only).

    Returns:
        ``(geometry, warnings)``: a ``coal.Box``, ``coal.Cylinder`` or ``coal.Convex``; the warnings
        name a non-convex outline or a mesh whose convex hull differs from it by more than
        :data:`HULL_VOLUME_TOLERANCE`.

    Raises:
        UsageError: ``thickness`` not positive, or an unknown shape.
        InputFileError: the mesh file cannot be read.
    """
    if obj.shape == "box":
        return coal.Box(*(float(s) for s in obj.size)), []
    if obj.shape == "cylinder":
        return coal.Cylinder(float(obj.size[0]), float(obj.size[1])), []
    if obj.shape == "polygon":
        if not np.isfinite(thickness) or thickness <= 0:
            raise UsageError(f"thickness {thickness!r}; expected a positive thickness in m", field="thickness")
        return _lamina(obj, float(thickness))
    if obj.shape == "mesh":
        return _mesh_hull(obj)
    raise UsageError(f"shape {obj.shape!r}; expected box, cylinder, polygon or mesh", field="shape")


def convex_hull_2d(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Convex hull of (N, 2) points, counter-clockwise, without collinear vertices (monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)
    return np.array(_half_hull(pts) + _half_hull(pts[::-1]), dtype=float)


def _half_hull(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Lower hull of points sorted by (x, y) (upper hull for the reversed order), last point left out."""
    out: list[tuple[float, float]] = []
    for p in seq:
        while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0.0:
            out.pop()
        out.append(p)
    return out[:-1]


def _cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    """z of (a - o) x (b - o)."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def polygon_area(outline: NDArray[np.float64]) -> float:
    """Unsigned area of a simple polygon (N, 2) [m^2] (shoelace)."""
    x, y = outline[:, 0], outline[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


def _lamina(obj: GraspObject, thickness: float) -> tuple[coal.Convex, list[str]]:
    """The outline's convex hull extruded to ``thickness`` about z = 0."""
    assert obj.outline is not None
    outline = np.asarray(obj.outline, dtype=float)
    hull = convex_hull_2d(outline)
    warnings = []
    area, hull_area = polygon_area(outline), polygon_area(hull)
    if hull_area > area * (1.0 + HULL_AREA_TOLERANCE):
        warnings.append(f"object {obj.name}: outline not convex; its convex hull ({hull_area:.6g} m^2 for "
                        f"{area:.6g} m^2, {100.0 * (hull_area / area - 1.0):.1f} % more) is the collision shape")
    h = 0.5 * thickness
    points = np.vstack([np.column_stack([hull, np.full(len(hull), z)]) for z in (-h, h)])
    return solid_hull(points), warnings


def _mesh_hull(obj: GraspObject) -> tuple[coal.Convex, list[str]]:
    """The mesh's convex hull in the object frame (mesh axes at the COM ``mesh_offset``, scale ``size[0]``)."""
    if obj.mesh_file is None:
        raise InputFileError("mesh object without a mesh file; expected file", source=obj.source, field="file")
    scale = float(obj.size[0]) if obj.size else 1.0
    try:
        mesh = coal.MeshLoader().load(str(obj.mesh_file), np.full(3, scale))
    except (ValueError, RuntimeError) as exc:
        raise InputFileError(f"coal cannot read mesh {str(obj.mesh_file)!r}: {exc}", source=obj.source,
                             field="file") from None
    hull, volume, hull_volume, differs = mesh_hull(mesh, np.asarray(obj.mesh_offset, dtype=float))
    warnings = []
    if differs:
        warnings.append(f"object {obj.name}: the convex hull of mesh {obj.mesh_file.name} ({hull_volume:.6g} m^3) "
                        f"differs from the mesh ({volume:.6g} m^3) by more than {100 * HULL_VOLUME_TOLERANCE:g} %; "
                        "the hull is the collision shape")
    return hull, warnings


class MeshHull(NamedTuple):
    """A mesh's solid convex hull (:func:`mesh_hull`): the hull, the mesh's and the hull's volumes [m^3], and whether
    they differ by more than :data:`HULL_VOLUME_TOLERANCE` of the mesh's (or the mesh encloses none)."""

    hull: coal.Convex
    volume: float
    hull_volume: float
    differs: bool


def mesh_hull(mesh: coal.BVHModelBase, offset: NDArray[np.float64] | None = None) -> MeshHull:
    """The solid convex hull of a coal mesh's vertices (less ``offset`` (3,) [m]) as the collision shape of a held
    object, an obstacle or a touch link, and how far it is from the mesh (their notes say when it differs)."""
    vertices = np.asarray(mesh.vertices(), dtype=float)
    hull = solid_hull(vertices if offset is None else vertices - offset)
    volume, hull_volume = abs(float(mesh.computeVolume())), float(hull.computeVolume())
    differs = volume <= 0.0 or abs(hull_volume - volume) > HULL_VOLUME_TOLERANCE * volume
    return MeshHull(hull, volume, hull_volume, differs)
