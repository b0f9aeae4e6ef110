"""Flat panels of an object's surface for maps: a box's six faces, a cylinder's unrolled side and caps.

Pure geometry (no drawing): each grasp point is assigned to one panel and given 2D coordinates in
it, in [m], in the object frame. Planar objects (grasp points in the x-y plane) have one panel, the
outline itself; meshes have none (they are drawn in 3D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mag.inputs.candidates import distance_to_outline, inside_outline
from mag.inputs.objects import GraspObject

PLANE_TOLERANCE = 1e-9
"""Grasp points with |rz| at most this [m] lie in the outline's plane."""


@dataclass(frozen=True)
class Panel:
    """One flat piece of the surface.

    Attributes:
        name: ``outline``, ``+x`` ... ``-z`` (box faces), ``side (unrolled)``, ``+z cap``, ``-z cap``.
        xlabel, ylabel: Axis labels of the panel's 2D coordinates (with units).
        border: (M, 2) closed polyline of the panel's boundary [m].
        com: (2,) where the COM projects on the panel [m], or None (the unrolled side).
    """

    name: str
    xlabel: str
    ylabel: str
    border: NDArray[np.float64]
    com: NDArray[np.float64] | None


@dataclass(frozen=True)
class Layout:
    """Panels of an object and, per grasp point, its panel index and 2D coordinates [m]."""

    panels: tuple[Panel, ...]
    panel_of: NDArray[np.int64]
    uv: NDArray[np.float64]


def is_planar(obj: GraspObject, r_p: NDArray[np.float64]) -> bool:
    """True when the object has an outline and every grasp point lies in its plane (rz = 0)."""
    return obj.outline is not None and bool(np.all(np.abs(r_p[:, 2]) <= PLANE_TOLERANCE))


def _rectangle(hu: float, hv: float) -> NDArray[np.float64]:
    return np.array([[-hu, -hv], [hu, -hv], [hu, hv], [-hu, hv], [-hu, -hv]])


def _circle(r: float, n: int = 73) -> NDArray[np.float64]:
    ang = np.linspace(0.0, 2.0 * np.pi, n)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def _box(obj: GraspObject, r_p: NDArray[np.float64], approach: NDArray[np.float64] | None = None) -> Layout:
    half = np.asarray(obj.size, dtype=float) / 2
    names = "xyz"
    panels = []
    for axis in range(3):
        u, v = [k for k in range(3) if k != axis]
        for sign in "+-":
            panels.append(Panel(f"{sign}{names[axis]} face", f"r{names[u]} [m]", f"r{names[v]} [m]",
                                _rectangle(half[u], half[v]), np.zeros(2)))
    if approach is None:  # the face the point is nearest, relative to the box's size
        ratio = np.abs(r_p) / half
        axis = np.argmax(ratio, axis=1)
        negative = r_p[np.arange(len(r_p)), axis] < 0
    else:  # the face the hand approaches: its outward normal against the approach axis
        axis = np.argmax(np.abs(approach), axis=1)
        negative = approach[np.arange(len(approach)), axis] > 0
    panel_of = 2 * axis + negative.astype(int)
    uv = np.array([[p[k] for k in range(3) if k != a] for p, a in zip(r_p, axis, strict=True)]).reshape(-1, 2)
    return Layout(tuple(panels), panel_of.astype(np.int64), uv)


def _cylinder(obj: GraspObject, r_p: NDArray[np.float64], approach: NDArray[np.float64] | None = None) -> Layout:
    r, length = obj.size
    panels = (
        Panel("side (unrolled)", "arc r atan2(ry, rx) [m]", "rz [m]", _rectangle(np.pi * r, length / 2), None),
        Panel("+z cap", "rx [m]", "ry [m]", _circle(r), np.zeros(2)),
        Panel("-z cap", "rx [m]", "ry [m]", _circle(r), np.zeros(2)),
    )
    rho = np.hypot(r_p[:, 0], r_p[:, 1])
    if approach is None:  # the nearer of the side and the caps
        side = (r - rho) < (length / 2 - np.abs(r_p[:, 2]))
        top = r_p[:, 2] >= 0
    else:  # approached across the axis: the side; along it: the cap it comes through
        side = np.abs(approach[:, 2]) < np.hypot(approach[:, 0], approach[:, 1])
        top = approach[:, 2] < 0
    panel_of = np.where(side, 0, np.where(top, 1, 2))
    arc = r * np.arctan2(r_p[:, 1], r_p[:, 0])
    uv = np.where(side[:, None], np.column_stack([arc, r_p[:, 2]]), r_p[:, :2])
    return Layout(panels, panel_of.astype(np.int64), uv)


def layout(obj: GraspObject, r_p: NDArray[np.float64], approach: NDArray[np.float64] | None = None) -> Layout | None:
    """Panels for the grasp points ``r_p`` (N, 3) [m] of ``obj``; None for a mesh (draw it in 3D). ``approach``
    (N, 3): each grasp's approach axis in the object frame (its ``R_g``'s z, into the object), which picks the
    face of a box or cylinder it is drawn on (a tool point inside the object, at a gripper's finger depth and on
    the middle of its chord, may be nearer another face); without it, the face nearest the point."""
    r_p = np.asarray(r_p, dtype=float).reshape(-1, 3)
    if approach is not None:
        approach = np.asarray(approach, dtype=float).reshape(-1, 3)
    if is_planar(obj, r_p):
        assert obj.outline is not None
        border = np.vstack([obj.outline, obj.outline[:1]])
        return Layout((Panel("outline", "rx [m]", "ry [m]", border, np.zeros(2)),),
                      np.zeros(len(r_p), dtype=np.int64), r_p[:, :2].copy())
    if obj.shape == "box":
        return _box(obj, r_p, approach)
    if obj.shape == "cylinder":
        return _cylinder(obj, r_p, approach)
    return None


def wireframe(obj: GraspObject) -> list[NDArray[np.float64]]:
    """Polylines (M, 3) of the object's edges in the object frame [m], for drawings."""
    if obj.shape == "box":
        a, b, c = np.asarray(obj.size, dtype=float) / 2
        ring = np.array([[-a, -b], [a, -b], [a, b], [-a, b], [-a, -b]])
        lines = [np.column_stack([ring, np.full(5, z)]) for z in (-c, c)]
        lines += [np.array([[x, y, -c], [x, y, c]]) for x, y in ring[:4]]
        return lines
    if obj.shape == "cylinder":
        r, length = obj.size
        circle = _circle(r, 49)
        lines = [np.column_stack([circle, np.full(len(circle), z)]) for z in (-length / 2, length / 2)]
        lines += [np.array([[r * np.cos(t), r * np.sin(t), -length / 2], [r * np.cos(t), r * np.sin(t), length / 2]])
                  for t in np.linspace(0, 2 * np.pi, 4, endpoint=False)]
        return lines
    if obj.shape == "mesh":
        import trimesh

        mesh = trimesh.load_mesh(obj.mesh_file, force="mesh")
        mesh.apply_scale(obj.size[0] if obj.size else 1.0)
        sharp = mesh.face_adjacency_edges[mesh.face_adjacency_angles > np.radians(20.0)]
        edges = sharp if len(sharp) else mesh.edges_unique
        return [mesh.vertices[e] - obj.mesh_offset for e in edges[:2000]]
    assert obj.outline is not None
    ring = np.vstack([obj.outline, obj.outline[:1]])
    return [np.column_stack([ring, np.zeros(len(ring))])]


def inside_object(obj: GraspObject, points: NDArray[np.float64], margin: float = 1e-3) -> NDArray[np.bool_]:
    """(P,) True where (P, 3) object-frame points [m] are inside the object, deeper than ``margin`` [m].

    A planar lamina (polygon) has no thickness: a point is inside when it lies in its plane
    (|z| <= margin) and inside the outline by more than ``margin``.
    """

    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if obj.shape == "box":
        return np.all(np.abs(p) < np.asarray(obj.size) / 2 - margin, axis=1)
    if obj.shape == "cylinder":
        r, length = obj.size
        return (np.hypot(p[:, 0], p[:, 1]) < r - margin) & (np.abs(p[:, 2]) < length / 2 - margin)
    if obj.shape == "mesh":
        import trimesh

        mesh = trimesh.load_mesh(obj.mesh_file, force="mesh")
        mesh.apply_scale(obj.size[0] if obj.size else 1.0)
        q = p + obj.mesh_offset
        return mesh.contains(q) & (np.abs(trimesh.proximity.signed_distance(mesh, q)) > margin)
    assert obj.outline is not None
    flat = np.abs(p[:, 2]) <= margin
    xy = p[:, :2]
    return flat & inside_outline(xy, obj.outline, tol=0.0) & (distance_to_outline(xy, obj.outline) > margin)
