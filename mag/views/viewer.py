"""A 3D view of a grasp: the arm's own meshes holding the object along the task.

:func:`grasp_scene` computes, with Pinocchio, the world pose of every visual (or collision)
geometry of the URDF and of the object at each task sample (pure data). :func:`serve` shows it
in a browser with viser (optional extra ``mag[view]``), animated along the task;
:func:`write_static` writes one instant (or several) as a PNG (matplotlib) or a GLB file.
"""

from __future__ import annotations

import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import trimesh
from numpy.typing import NDArray

import mag.views.plots as plots
from mag._atomic import atomic_path
from mag.exceptions import MagError, UsageError
from mag.inputs.candidates import inside_outline
from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot
from mag.results.evaluation import Evaluation
from mag.views.overlap import chain_points, object_pose

OBJECT_NODE = "/object"
ROBOT_NODE = "/robot"
LAMINA_THICKNESS = 0.02
"""Thickness [m] given to a planar object (a lamina) in the 3D view."""
STATIC_FORMATS = (".png", ".glb")
LIGHT = np.array([0.4, -0.5, 0.77]) / np.linalg.norm([0.4, -0.5, 0.77])
"""Direction of the light of static PNG views (world frame)."""


@dataclass(frozen=True)
class Part:
    """One rigid mesh of the scene, in its own frame [m]; ``colour`` RGB 0-255."""

    name: str
    mesh: trimesh.Trimesh
    colour: tuple[int, int, int]


@dataclass(frozen=True)
class GraspScene:
    """Parts of the arm and the object and their world placements at each sample.

    Attributes:
        parts: Robot parts (names under ``/robot``), then the object (``/object``).
        poses: (K, P, 4, 4) world placement of each part at each sample [m].
        t: (K,) sample times [s].
        title: What is shown (robot, object, candidate, branch).
    """

    parts: tuple[Part, ...]
    poses: NDArray[np.float64]
    t: NDArray[np.float64]
    title: str
    notes: tuple[str, ...] = field(default_factory=tuple)


def _package_dirs(urdf: Path) -> list[str]:
    """Directories that resolve the URDF's ``package://NAME/...`` paths (the parents of ancestors named NAME)."""
    names = set(re.findall(r"package://([^/\"']+)/", urdf.read_text(errors="ignore")))
    dirs = [str(p.parent) for p in urdf.resolve().parents if p.name in names]
    return dirs + [str(urdf.resolve().parent)]


def _primitive(geometry: Any, scale: NDArray[np.float64], path: str) -> trimesh.Trimesh | None:
    """A trimesh for an hpp-fcl geometry: mesh file, box, cylinder, sphere or capsule."""
    kind = type(geometry).__name__
    if path and Path(path).is_file():
        mesh = trimesh.load(path, force="mesh")
        mesh.apply_scale(scale)
        return mesh  # type: ignore[return-value]  # force="mesh" gives a Trimesh
    if kind == "Box":
        return trimesh.creation.box(extents=2 * np.asarray(geometry.halfSide))
    if kind == "Cylinder":
        return trimesh.creation.cylinder(radius=geometry.radius, height=2 * geometry.halfLength)
    if kind == "Sphere":
        return trimesh.creation.icosphere(radius=geometry.radius, subdivisions=2)
    if kind == "Capsule":
        return trimesh.creation.capsule(radius=geometry.radius, height=2 * geometry.halfLength)
    return None


def _robot_geometry(robot: Robot, kind: str) -> tuple[list[Part], pin.GeometryModel | None]:
    if robot.source is None:
        return [], None
    gtype = pin.GeometryType.VISUAL if kind == "visual" else pin.GeometryType.COLLISION
    try:
        geom = pin.buildGeomFromUrdf(robot.model, str(robot.source), gtype, package_dirs=_package_dirs(robot.source))
    except (ValueError, RuntimeError):
        return [], None
    parts, keep = [], pin.GeometryModel()
    for go in geom.geometryObjects:
        mesh = _primitive(go.geometry, np.asarray(go.meshScale), go.meshPath)
        if mesh is None:
            continue
        colour = tuple(int(255 * c) for c in np.asarray(go.meshColor)[:3])
        parts.append(Part(f"{ROBOT_NODE}/{go.name}", mesh, colour))  # type: ignore[arg-type]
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


def _segment_transform(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Placement of a z-axis cylinder centred between ``a`` and ``b`` along the segment."""
    z = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = (a + b) / 2
    return T


def grasp_scene(robot: Robot, ev: Evaluation, index: int, obj: GraspObject, *, geometry: str = "visual",
                every: int = 1) -> GraspScene:
    """World placements of the arm's meshes and of the held object at every ``every``-th sample of pair ``index``.

    The object is placed by the grasp: R_obj = R_ee R_g^T, p_obj = p_ee - R_obj r_p, with the pair's
    grasp point ``ev.r_p[index]`` and orientation ``ev.R_g[index]``. A URDF without geometry (the
    paper's 3R) is drawn as cylinders between its joints.
    """
    if not ev.feasible[index]:
        raise UsageError(f"pair {index} (candidate {ev.ids[index]}, branch {ev.branches[index]}) is infeasible: "
                         f"{ev.reasons[index]}; expected a feasible pair to show", field="--id")
    parts, geom = _robot_geometry(robot, geometry)
    data = robot.model.createData()
    ks = np.arange(0, len(ev.t), max(1, every))
    if ks[-1] != len(ev.t) - 1:
        ks = np.append(ks, len(ev.t) - 1)
    notes = []
    sticks = 0
    q_path = ev.joint_series(index).q[0]
    if geom is None or not parts:
        pts = chain_points(robot, data, q_path[0])
        pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]]
        sticks = len(pts) - 1
        for j in range(sticks):
            length = float(np.linalg.norm(pts[j + 1] - pts[j]))
            parts.append(Part(f"{ROBOT_NODE}/link{j + 1}", trimesh.creation.cylinder(radius=0.02, height=length),
                              (230, 120, 30)))
        notes.append(f"{robot.name} has no meshes in its URDF: links drawn as cylinders between its joints")
    parts.append(Part(OBJECT_NODE, object_mesh(obj), (70, 140, 230)))
    poses = np.zeros((len(ks), len(parts), 4, 4))
    gdata = pin.GeometryData(geom) if geom is not None and not sticks else None
    for n, k in enumerate(ks):
        q = q_path[k]
        pts = chain_points(robot, data, q)  # also runs the forward kinematics for the geometry below
        if gdata is not None:
            pin.updateGeometryPlacements(robot.model, data, geom, gdata)
            for g in range(len(parts) - 1):
                poses[n, g] = gdata.oMg[g].homogeneous
        else:
            pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]]
            for j in range(sticks):
                poses[n, j] = _segment_transform(pts[j], pts[j + 1])
        poses[n, -1] = object_pose(data.oMf[robot.ee_frame_id], ev.r_p[index], ev.R_g[index]).homogeneous
    title = f"{ev.robot} holding {ev.object_name}: candidate {ev.ids[index]}, branch {ev.branches[index]}, " \
            f"MAG {ev.MAG[index]:.4f}"
    return GraspScene(tuple(parts), poses, ev.t[ks], title, tuple(notes))


def _wxyz(T: NDArray[np.float64]) -> NDArray[np.float64]:
    q = pin.Quaternion(T[:3, :3])
    return np.array([q.w, q.x, q.y, q.z])


def _import_viser():
    try:
        import viser
    except ImportError:

        raise MagError("the 3D viewer needs the optional package viser; expected it installed: "
                       "pip install 'mag[view]'") from None
    return viser


class GraspView:
    """A running viser server showing a :class:`GraspScene` (stop it with :meth:`stop`)."""

    def __init__(self, scene: GraspScene, host: str = "127.0.0.1", port: int = 8080) -> None:
        """Start the server on ``host:port`` and add every part at its first placement."""
        viser = _import_viser()
        self.scene = scene
        self.server = viser.ViserServer(host=host, port=port, label="mag view", verbose=False)
        self.handles: dict[str, Any] = {}
        for part, T in zip(scene.parts, scene.poses[0], strict=True):
            if part.name == OBJECT_NODE or not hasattr(part.mesh.visual, "material"):
                h = self.server.scene.add_mesh_simple(part.name, np.asarray(part.mesh.vertices, dtype=np.float32),
                                                      np.asarray(part.mesh.faces, dtype=np.uint32), color=part.colour,
                                                      position=T[:3, 3], wxyz=_wxyz(T))
            else:
                h = self.server.scene.add_mesh_trimesh(part.name, part.mesh, position=T[:3, 3], wxyz=_wxyz(T))
            self.handles[part.name] = h
        self.server.scene.add_grid("/ground", width=2.0, height=2.0, position=(0.0, 0.0, 0.0))
        gui = self.server.gui
        gui.add_markdown(f"**{scene.title}**" + "".join(f"\n\n{n}" for n in scene.notes))
        self.slider = gui.add_slider("t [s]", min=float(scene.t[0]), max=float(scene.t[-1]),
                                     step=float(np.min(np.diff(scene.t))) if len(scene.t) > 1 else 1.0,
                                     initial_value=float(scene.t[0]))
        self.playing = gui.add_checkbox("play", initial_value=True)
        self.slider.on_update(lambda _event: self.show(int(np.argmin(np.abs(scene.t - self.slider.value)))))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """Address of the viewer."""
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def show(self, k: int) -> None:
        """Place every part at sample ``k`` of the scene."""
        with self.server.atomic():
            for part, T in zip(self.scene.parts, self.scene.poses[k], strict=True):
                h = self.handles[part.name]
                h.position = T[:3, 3]
                h.wxyz = _wxyz(T)

    def play(self, speed: float = 1.0) -> None:
        """Animate along the task in a background thread (loops; pauses when 'play' is unticked)."""
        def run() -> None:
            k = 0
            while not self._stop.is_set():
                if self.playing.value:
                    self.slider.value = float(self.scene.t[k])
                    k = (k + 1) % len(self.scene.t)
                dt = float(np.mean(np.diff(self.scene.t))) if len(self.scene.t) > 1 else 0.1
                time.sleep(max(0.02, dt / speed))

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the animation and the server."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.server.stop()


def write_static(scene: GraspScene, path: Path, instants: int = 3) -> None:
    """Write a static view: ``.png`` (matplotlib, ``instants`` poses from start to end, equal axes) or
    ``.glb`` (the first pose, for any glTF viewer)."""

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in STATIC_FORMATS:
        raise UsageError(f"got {path.name!r}; expected a .png or .glb file", field="--out")
    if suffix == ".glb":
        tm = trimesh.Scene()
        for part, T in zip(scene.parts, scene.poses[0], strict=True):
            tm.add_geometry(part.mesh, node_name=part.name.strip("/").replace("/", "_"), transform=T)
        _atomic_bytes(path, tm.export(file_type="glb"))
        return
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection


    fig = plots.MagFigure(figsize=(7.5, 6.5), layout="constrained")
    ax = fig.add_subplot(111, projection="3d")
    ks = np.unique(np.linspace(0, len(scene.t) - 1, instants).round().astype(int))
    corners = []
    for n, k in enumerate(ks):
        alpha = 0.25 + 0.75 * (n + 1) / len(ks)
        for part, T in zip(scene.parts, scene.poses[k], strict=True):
            mesh = part.mesh
            if len(mesh.faces) > 4000:
                mesh = mesh.convex_hull  # keep the PNG light; the browser view has the full meshes
            v = mesh.vertices @ T[:3, :3].T + T[:3, 3]
            normals = mesh.face_normals @ T[:3, :3].T
            light = 0.35 + 0.65 * np.abs(normals @ LIGHT)  # two-sided Lambert shading
            rgb = np.clip(np.outer(light, np.asarray(part.colour) / 255.0), 0.0, 1.0)
            ax.add_collection3d(Poly3DCollection(v[mesh.faces], facecolors=np.column_stack([rgb, np.full(len(rgb),
                                                 alpha)]), edgecolor="none", label="_part"))
            corners.append(v)
    allv = np.vstack(corners)
    centre, half = (allv.max(axis=0) + allv.min(axis=0)) / 2, (allv.max(axis=0) - allv.min(axis=0)).max() / 2
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    times = ", ".join(f"{scene.t[k]:.2f}" for k in ks)
    ax.set_title(f"{scene.title}\nt = {times} s (fainter: earlier)", fontsize=9)
    plots.save(fig, path)


def _atomic_bytes(path: Path, data: bytes) -> None:

    with atomic_path(path, suffix=path.suffix) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
