"""The meshes of a grasp view: the arm's URDF geometry with its own colours, the held object, the obstacles.

Pure data (trimesh meshes in their own frames [m], colours RGB 0-255), shared by the browser view, the static
PNG and the GLB of :mod:`mag.views.viewer`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import trimesh
from numpy.typing import NDArray

from mag.inputs.candidates import inside_outline
from mag.inputs.environment import Obstacle
from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot

ROBOT_NODE = "/robot"
OBSTACLE_NODE = "/obstacles"
LAMINA_THICKNESS = 0.02
"""Thickness [m] given to a planar object (a lamina) in the 3D view."""
RED = (230, 30, 30)
"""Colour (RGB 0-255) of the bodies in contact at the collision an infeasible pair fails with."""
OBJECT_COLOUR = (245, 180, 20)
"""The held object's colour: amber, apart from the arms' greys and whites, the red of a collision and the
blue-grey background of the browser view."""
OBSTACLE_COLOUR = (120, 160, 120)
"""Obstacles (the task's environment): a muted green."""
STICK_COLOUR = (230, 120, 30)
"""Links of a URDF without geometry (drawn as cylinders between its joints)."""
PLANE_SIDE = 2.0
"""Side [m] of the square drawn for a half-space obstacle (a table top)."""


@dataclass(frozen=True)
class Part:
    """One rigid mesh of the scene, in its own frame [m]; ``colour`` RGB 0-255.

    Attributes:
        link: The URDF link (body frame) carrying it, or the obstacle (``obstacle NAME``: :attr:`Obstacle.body`),
            as collision reasons name it ("" if none).
        hit: In contact at the collision the shown pair fails with: drawn in :data:`RED` (:attr:`shown_colour`)
            instead of ``colour``.
        face_colours: (F, 3) RGB 0-255 of each face, from the mesh file's own materials, or None: every face
            in ``colour``. Read-only.
        ground: A half-space obstacle's square (:data:`PLANE_SIDE`): the static picture frames the other parts and
            draws the plane once, under them and see-through, cut to their frame.
    """

    name: str
    mesh: trimesh.Trimesh
    colour: tuple[int, int, int]
    link: str = ""
    hit: bool = False
    face_colours: NDArray[np.uint8] | None = None
    ground: bool = False  # a half-space obstacle's square (the static picture draws it under the rest, once)

    def __post_init__(self) -> None:
        """Make the face colours read-only (checked against the face count)."""
        if self.face_colours is not None:
            fc = np.array(self.face_colours, dtype=np.uint8).reshape(-1, 3)
            if len(fc) != len(self.mesh.faces):
                raise ValueError(f"got {len(fc)} face colours; expected one per face ({len(self.mesh.faces)})")
            fc.setflags(write=False)
            object.__setattr__(self, "face_colours", fc)

    @property
    def shown_colour(self) -> tuple[int, int, int]:
        """:data:`RED` for a part in contact, else its own colour."""
        return RED if self.hit else self.colour

    def colour_groups(self) -> list[tuple[tuple[int, int, int], NDArray[np.int64]]]:
        """(colour, face indices) of each colour the part is drawn in, the most common first; one group in
        :data:`RED` for a part in contact."""
        if self.hit or self.face_colours is None:
            return [(self.shown_colour, np.arange(len(self.mesh.faces)))]
        colours, inverse, counts = np.unique(self.face_colours, axis=0, return_inverse=True, return_counts=True)
        order = np.argsort(-counts, kind="stable")
        inverse = inverse.reshape(-1)
        return [(tuple(int(c) for c in colours[g]), np.flatnonzero(inverse == g)) for g in order]  # type: ignore[misc]

    def face_rgb(self) -> NDArray[np.uint8]:
        """(F, 3) colour of each face as drawn (:data:`RED` everywhere for a part in contact)."""
        if self.hit or self.face_colours is None:
            return np.tile(np.asarray(self.shown_colour, dtype=np.uint8), (len(self.mesh.faces), 1))
        return np.asarray(self.face_colours)


def package_dirs(urdf: Path) -> list[str]:
    """Directories that resolve the URDF's ``package://NAME/...`` paths (the parents of ancestors named NAME)."""
    names = set(re.findall(r"package://([^/\"']+)/", urdf.read_text(errors="ignore")))
    dirs = [str(p.parent) for p in urdf.resolve().parents if p.name in names]
    return dirs + [str(urdf.resolve().parent)]


def _rgb(visual: Any) -> NDArray[np.uint8] | None:
    """(F, 3) face colours a mesh file gives (its material's colour, or its face/vertex colours); None if none."""
    kind = getattr(visual, "kind", None)
    if kind == "texture":
        material = visual.material
        colour = getattr(material, "baseColorFactor", None)
        colour = material.main_color if colour is None else colour
        return np.tile(np.asarray(colour, dtype=np.uint8)[:3], (len(visual.mesh.faces), 1))
    if kind in ("face", "vertex"):
        return np.asarray(visual.face_colors, dtype=np.uint8)[:, :3]
    return None


def _linear_to_srgb(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """COLLADA colours (Blender writes its linear values, trimesh reads them as 0-255) as the sRGB colours the
    browser and matplotlib expect: without it the UR5's 0.18 grey shows as a near-black 45 instead of 117."""
    c = np.asarray(rgb, dtype=float) / 255.0
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return np.asarray(np.clip(np.round(255 * s), 0, 255), dtype=np.uint8)


def load_mesh_file(path: str, scale: NDArray[np.float64]) -> tuple[trimesh.Trimesh, NDArray[np.uint8] | None]:
    """A mesh file as one mesh (its sub-meshes placed by the file's own scene graph, scaled) and its face
    colours from the file's materials, or None where the file gives none."""
    loaded = trimesh.load(path)
    found = loaded.dump(concatenate=False) if isinstance(loaded, trimesh.Scene) else [loaded]
    meshes = [m for m in found if isinstance(m, trimesh.Trimesh) and len(m.faces)]
    rgb = [_rgb(m.visual) for m in meshes]
    colours = None
    if all(c is not None for c in rgb) and meshes:
        colours = np.vstack(rgb)  # type: ignore[arg-type]  # every entry checked above
        if Path(path).suffix.lower() == ".dae":
            colours = _linear_to_srgb(colours)
    mesh = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False) for m in meshes])
    if not isinstance(mesh, trimesh.Trimesh):  # a file without triangles: nothing to draw
        return trimesh.Trimesh(), None
    mesh.apply_scale(scale)
    return mesh, colours


def _primitive(geometry: Any, scale: NDArray[np.float64], path: str
               ) -> tuple[trimesh.Trimesh | None, NDArray[np.uint8] | None]:
    """A trimesh for a coal geometry (mesh file, box, cylinder, sphere or capsule) and the file's face colours."""
    kind = type(geometry).__name__
    if path and Path(path).is_file():
        return load_mesh_file(path, scale)
    if kind == "Box":
        return trimesh.creation.box(extents=2 * np.asarray(geometry.halfSide)), None
    if kind == "Cylinder":
        return trimesh.creation.cylinder(radius=geometry.radius, height=2 * geometry.halfLength), None
    if kind == "Sphere":
        return trimesh.creation.icosphere(radius=geometry.radius, subdivisions=2), None
    if kind == "Capsule":
        return trimesh.creation.capsule(radius=geometry.radius, height=2 * geometry.halfLength), None
    return None, None


def robot_geometry(robot: Robot, kind: str) -> tuple[list[Part], pin.GeometryModel | None]:
    """The arm's visual (or collision) geometry as parts, and the Pinocchio geometry model that places them.

    A geometry's colour is the URDF's ``<material>`` where it gives one (Pinocchio's ``overrideMaterial``),
    else the mesh file's own materials per face, else Pinocchio's default ``meshColor``.
    """
    if robot.source is None:
        return [], None
    gtype = pin.GeometryType.VISUAL if kind == "visual" else pin.GeometryType.COLLISION
    try:
        geom = pin.buildGeomFromUrdf(robot.model, str(robot.source), gtype, package_dirs=package_dirs(robot.source))
    except (ValueError, RuntimeError):
        return [], None
    parts, keep = [], pin.GeometryModel()
    for go in geom.geometryObjects:
        mesh, faces = _primitive(go.geometry, np.asarray(go.meshScale), go.meshPath)
        if mesh is None or not len(mesh.faces):
            continue
        colour = tuple(int(round(255 * c)) for c in np.asarray(go.meshColor)[:3])
        if go.overrideMaterial:
            faces = None
        elif faces is not None:
            values, counts = np.unique(faces, axis=0, return_counts=True)
            colour = tuple(int(c) for c in values[int(np.argmax(counts))])
        link = str(robot.model.frames[go.parentFrame].name) if go.parentFrame < robot.model.nframes else ""
        parts.append(Part(f"{ROBOT_NODE}/{go.name}", mesh, colour, link, face_colours=faces))  # type: ignore[arg-type]
        keep.addGeometryObject(go)
    return parts, keep


def object_mesh(obj: GraspObject) -> trimesh.Trimesh:
    """The object as a closed mesh in the object frame (COM at the origin) [m]; a planar lamina is
    extruded to ``LAMINA_THICKNESS`` about z = 0."""
    if obj.shape == "box":
        return trimesh.creation.box(extents=obj.size)
    if obj.shape == "cylinder":
        return trimesh.creation.cylinder(radius=obj.size[0], height=obj.size[1])
    if obj.shape == "mesh":
        mesh = trimesh.load_mesh(obj.mesh_file, force="mesh")
        mesh.apply_scale(obj.size[0] if obj.size else 1.0)
        mesh.apply_translation(-obj.mesh_offset)
        return mesh
    from scipy.spatial import Delaunay

    assert obj.outline is not None
    tri = Delaunay(obj.outline)
    faces = tri.simplices[inside_outline(obj.outline[tri.simplices].mean(axis=1), obj.outline, tol=0.0)]
    mesh = trimesh.creation.extrude_triangulation(obj.outline, faces, LAMINA_THICKNESS)
    mesh.apply_translation([0.0, 0.0, -LAMINA_THICKNESS / 2])
    return mesh


def obstacle_part(obstacle: Obstacle) -> Part:
    """An obstacle of the task's environment as a part in its own frame (placed by ``obstacle.pose``); a
    half-space is drawn as a thin :data:`PLANE_SIDE` square just below its plane, a mesh as its convex hull (what
    the collision checks take)."""
    size = obstacle.size
    if obstacle.shape == "box":
        mesh = trimesh.creation.box(extents=size)
    elif obstacle.shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=size[0], height=size[1])
    elif obstacle.shape == "sphere":
        mesh = trimesh.creation.icosphere(radius=size[0], subdivisions=2)
    elif obstacle.shape == "plane":
        mesh = trimesh.creation.box(extents=(PLANE_SIDE, PLANE_SIDE, 0.004))
        mesh.apply_translation([0.0, 0.0, -0.002])
    else:  # its convex hull: the collision shape mag checks (solid inside; a torus's hole is not free)
        mesh = load_mesh_file(str(obstacle.mesh), np.full(3, size[0]))[0].convex_hull
    return Part(f"{OBSTACLE_NODE}/{obstacle.name}", mesh, OBSTACLE_COLOUR, obstacle.body,  # named as reasons do
                ground=obstacle.shape == "plane")
