"""A 3D view of a grasp: the arm's own meshes holding the object along the task.

:func:`grasp_scene` computes, with Pinocchio, the world pose of every visual (or collision)
geometry of the URDF and of the object at each task sample (pure data). :func:`serve` shows it
in a browser with viser (optional extra ``mag[view]``), animated along the task;
:func:`write_static` writes one instant (or several) as a PNG (matplotlib) or a GLB file.

An infeasible pair is shown too, as far as its joint path goes, with its reason; when it fails by a
collision the bodies in contact are drawn in :data:`RED` and the view starts at the collision time.
"""

from __future__ import annotations

import re
import textwrap
import threading
import time
from dataclasses import dataclass, field, replace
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
from mag.reasons import Reason, ReasonKind
from mag.results.evaluation import Evaluation
from mag.views.overlap import chain_points, object_pose

OBJECT_NODE = "/object"
ROBOT_NODE = "/robot"
LAMINA_THICKNESS = 0.02
"""Thickness [m] given to a planar object (a lamina) in the 3D view."""
STATIC_FORMATS = (".png", ".glb")
LIGHT = np.array([0.4, -0.5, 0.77]) / np.linalg.norm([0.4, -0.5, 0.77])
"""Direction of the light of static PNG views (world frame)."""
RED = (230, 30, 30)
"""Colour (RGB 0-255) of the bodies in contact at the collision an infeasible pair fails with."""
HELD_OBJECT = "held object"
"""The held object's name in collision reasons (:data:`mag.feasibility.path_check.OBJECT_NAME`)."""


@dataclass(frozen=True)
class Part:
    """One rigid mesh of the scene, in its own frame [m]; ``colour`` RGB 0-255.

    Attributes:
        link: The URDF link (body frame) carrying it, as collision reasons name it ("" if none).
        hit: In contact at the collision the shown pair fails with: drawn in :data:`RED` (:attr:`shown_colour`)
            instead of ``colour``.
    """

    name: str
    mesh: trimesh.Trimesh
    colour: tuple[int, int, int]
    link: str = ""
    hit: bool = False

    @property
    def shown_colour(self) -> tuple[int, int, int]:
        """:data:`RED` for a part in contact, else its own colour."""
        return RED if self.hit else self.colour


@dataclass(frozen=True)
class GraspScene:
    """Parts of the arm and the object and their world placements at each sample.

    Attributes:
        parts: Robot parts (names under ``/robot``), then the object (``/object``).
        poses: (K, P, 4, 4) world placement of each part at each sample [m].
        t: (K,) sample times [s].
        title: What is shown (robot, object, candidate, branch).
        notes: One-line remarks (no meshes, why the pair is infeasible, what is red, where the path ends).
        start: Sample of ``t`` the view starts at: where an infeasible pair fails (its collision), else 0.
        reason: Why the pair is infeasible ("" for a feasible pair).
        kind: The failed check (:class:`~mag.reasons.ReasonKind` value, e.g. "collision"), "" if feasible.
    """

    parts: tuple[Part, ...]
    poses: NDArray[np.float64]
    t: NDArray[np.float64]
    title: str
    notes: tuple[str, ...] = field(default_factory=tuple)
    start: int = 0
    reason: str = ""
    kind: str = ""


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
        link = str(robot.model.frames[go.parentFrame].name) if go.parentFrame < robot.model.nframes else ""
        parts.append(Part(f"{ROBOT_NODE}/{go.name}", mesh, colour, link))  # type: ignore[arg-type]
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
    paper's 3R) is drawn as cylinders between its joints. An infeasible pair is shown where its joint
    path exists, with its reason in ``notes``; its failing sample is always shown and the view starts
    there (``start``); the bodies of a collision reason are drawn in :data:`RED`.

    Raises:
        UsageError: an infeasible pair without any joint path (unreachable), naming its reason.
    """
    reason = pair_reason(ev, index)
    t_shown, qs, start = _shown_path(robot, ev, index, every, reason)
    parts, geom = _robot_geometry(robot, geometry)
    data = robot.model.createData()
    notes = []
    sticks = 0
    if geom is None or not parts:
        sticks = _add_sticks(robot, data, qs[0], parts)
        notes.append(f"{robot.name} has no meshes in its URDF: links drawn as cylinders between its joints")
    parts.append(Part(OBJECT_NODE, object_mesh(obj), (70, 140, 230), HELD_OBJECT))
    parts, unseen = _mark_hits(parts, reason)
    poses = np.zeros((len(qs), len(parts), 4, 4))
    gdata = pin.GeometryData(geom) if geom is not None and not sticks else None
    for n, q in enumerate(qs):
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
    text, kind = str(ev.reasons[index]), _kind_of(ev, index, reason)
    what = f"MAG {ev.MAG[index]:.4f}" if ev.feasible[index] else f"infeasible ({kind})"
    title = f"{ev.robot} holding {ev.object_name}: candidate {ev.ids[index]}, branch {ev.branches[index]}, {what}"
    if not ev.feasible[index]:
        notes += _infeasible_notes(text, parts, unseen, float(t_shown[start]),
                                   None if t_shown[-1] == ev.t[-1] else float(t_shown[-1]))
    return GraspScene(tuple(parts), poses, t_shown, title, tuple(notes), start,
                      "" if ev.feasible[index] else text, kind)


def pair_reason(ev: Evaluation, index: int) -> Reason | None:
    """The reason record of infeasible pair ``index`` (bodies, time, depth), or None: a feasible pair, or an
    evaluation that keeps no record matching its ``reasons`` text (only the text is then known)."""
    if ev.feasible[index] or ev.series is None or ev.pair_index is None:
        return None
    why = ev.series.why[int(ev.pair_index[index])]
    return why if isinstance(why, Reason) and why.text == str(ev.reasons[index]) else None


def _kind_of(ev: Evaluation, index: int, reason: Reason | None) -> str:
    """The failed check of pair ``index`` ("" if feasible): from the record, else the start of the text."""
    if ev.feasible[index]:
        return ""
    if reason is not None:
        return reason.kind.value
    text = str(ev.reasons[index])
    return next((k.value for k in ReasonKind if text.startswith(k.value)), "infeasible")


def _shown_path(robot: Robot, ev: Evaluation, index: int, every: int, reason: Reason | None
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """Times [s] and joint configurations to show where pair ``index``'s joint path exists (every ``every``-th
    sample, the last one and the failing instant), and the position among them of the instant the view starts
    at: the failing one (the last existing sample before it, if it has no q), else the first."""
    rows = ev.joint_series(index)
    q_path, qd_path, n = rows.q[0], rows.qd[0], len(ev.t)
    exists = np.zeros(n, dtype=bool)
    if q_path.shape[:1] == (n,):
        exists = np.asarray(np.isfinite(q_path).all(axis=1), dtype=bool)
    if not exists.any():
        raise UsageError(f"pair {index} (candidate {ev.ids[index]}, branch {ev.branches[index]}) has no joint path "
                         f"to show: {ev.reasons[index]}; expected a pair that reaches its first sample", field="--id")
    ks = np.unique(np.r_[np.arange(0, n, max(1, every)), n - 1])
    ks = ks[exists[ks]]
    t, qs = ev.t[ks], q_path[ks]
    if reason is None or reason.t is None:
        return t, qs, 0
    mark = _failing_instant(robot, ev.t, q_path, qd_path, exists, float(reason.t))
    at = int(np.searchsorted(t, mark[0]))
    if at < len(t) and abs(t[at] - mark[0]) < 1e-12:
        return t, qs, at
    return np.insert(t, at, mark[0]), np.insert(qs, at, mark[1], axis=0), at


def _failing_instant(robot: Robot, t: NDArray[np.float64], q_path: NDArray[np.float64],
                     qd_path: NDArray[np.float64], exists: NDArray[np.bool_], t_fail: float
                     ) -> tuple[float, NDArray[np.float64]]:
    """(time [s], q) to show a failure at ``t_fail`` [s]: its sample; between two samples (a collision found
    there), its own time with q from :func:`_hermite_q`; without a q there, the last existing sample before."""
    k = int(np.clip(np.searchsorted(t, t_fail + 1e-9) - 1, 0, len(t) - 1))  # the sample at or before it
    rates = k + 1 < len(t) and bool(np.isfinite(q_path[k:k + 2]).all() and np.isfinite(qd_path[k:k + 2]).all())
    if t_fail - t[k] > 1e-9 and rates:
        dt = float(t[k + 1] - t[k])
        q = _hermite_q(robot, q_path[k], q_path[k + 1], qd_path[k], qd_path[k + 1], dt, (t_fail - t[k]) / dt)
        return t_fail, q
    have = np.flatnonzero(exists[:k + 1])
    j = int(have[-1]) if have.size else int(np.flatnonzero(exists)[0])
    return float(t[j]), q_path[j]


def _hermite_q(robot: Robot, q0: NDArray[np.float64], q1: NDArray[np.float64], qd0: NDArray[np.float64],
               qd1: NDArray[np.float64], dt: float, s: float) -> NDArray[np.float64]:
    """q at ``s`` in [0, 1] between two samples ``dt`` [s] apart: the cubic Hermite through (q0, qd0) and
    (q1, qd1) in the tangent coordinates of q0, ``q(s) = integrate(q0, x(s))``, the path the collision check
    reads between samples (:mod:`mag.feasibility.motion_bound`)."""
    dx = pin.difference(robot.model, q0, q1)
    x = (s**3 - 2 * s**2 + s) * dt * qd0 + (-2 * s**3 + 3 * s**2) * dx + (s**3 - s**2) * dt * qd1
    return np.asarray(pin.integrate(robot.model, q0, x))


def _add_sticks(robot: Robot, data: pin.Data, q: NDArray[np.float64], parts: list[Part]) -> int:
    """Append one cylinder per link of a URDF without geometry (between its joints at ``q``); their number."""
    pts = chain_points(robot, data, q)
    pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]]
    for j in range(len(pts) - 1):
        length = float(np.linalg.norm(pts[j + 1] - pts[j]))
        parts.append(Part(f"{ROBOT_NODE}/link{j + 1}", trimesh.creation.cylinder(radius=0.02, height=length),
                          (230, 120, 30)))
    return len(pts) - 1


def _mark_hits(parts: list[Part], reason: Reason | None) -> tuple[list[Part], list[str]]:
    """The parts with those in contact at a collision reason in :data:`RED`, and the bodies in contact that no
    part draws (obstacles)."""
    if reason is None or reason.kind is not ReasonKind.COLLISION:
        return parts, []
    names = list(dict.fromkeys(b for pair in reason.bodies for b in pair))
    out = [replace(p, hit=True) if p.link and p.link in names else p for p in parts]
    drawn = {p.link for p in out if p.hit}
    return out, [b for b in names if b not in drawn]


def _infeasible_notes(text: str, parts: list[Part], unseen: list[str], t_start: float,
                      t_end: float | None) -> list[str]:
    """What the view of an infeasible pair says: the reason, what is red, where it starts and ends [s]."""
    notes = [f"infeasible: {text}"]
    red = list(dict.fromkeys(p.link for p in parts if p.hit))
    if red:
        notes.append(f"in red: {', '.join(red)}, in contact at t = {t_start:.4g} s (the view starts there)")
    elif t_start > 0:
        notes.append(f"the view starts at t = {t_start:.4g} s, where the pair fails")
    if unseen:
        notes.append(f"also in contact, not drawn: {', '.join(unseen)}")
    if t_end is not None:
        notes.append(f"the joint path ends at t = {t_end:.4g} s: nothing is shown after it")
    return notes


def view_pair(ev: Evaluation, candidate: int | None, branch: str | None) -> int | None:
    """The pair ``mag view`` shows when it may be infeasible, or None to pick the best feasible one: the pair
    (candidate, branch) when both are given; a candidate without any feasible branch: its pair whose joint
    path goes furthest."""
    if candidate is None:
        return None
    rows = np.flatnonzero(ev.ids == candidate)
    if branch is not None:
        rows = rows[ev.branches[rows] == branch]
        return int(rows[0]) if rows.size else None
    if not rows.size or ev.feasible[rows].any():
        return None
    q = ev.joint_rows(rows).q
    reach = np.isfinite(q).all(axis=2).sum(axis=1) if q.ndim == 3 else np.zeros(len(rows))
    return int(rows[int(np.argmax(reach))])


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
        """Start the server on ``host:port`` and add every part at its placement at ``scene.start``.

        An infeasible pair starts paused at its failing sample, with a button that goes back to it.
        """
        viser = _import_viser()
        self.scene = scene
        self.server = viser.ViserServer(host=host, port=port, label="mag view", verbose=False)
        self.handles: dict[str, Any] = {}
        for part, T in zip(scene.parts, scene.poses[scene.start], strict=True):
            if part.name == OBJECT_NODE or part.hit or not hasattr(part.mesh.visual, "material"):
                h = self.server.scene.add_mesh_simple(part.name, np.asarray(part.mesh.vertices, dtype=np.float32),
                                                      np.asarray(part.mesh.faces, dtype=np.uint32),
                                                      color=part.shown_colour, position=T[:3, 3], wxyz=_wxyz(T))
            else:
                h = self.server.scene.add_mesh_trimesh(part.name, part.mesh, position=T[:3, 3], wxyz=_wxyz(T))
            self.handles[part.name] = h
        self.server.scene.add_grid("/ground", width=2.0, height=2.0, position=(0.0, 0.0, 0.0))
        gui = self.server.gui
        self.text = gui.add_markdown(f"**{scene.title}**" + "".join(f"\n\n{n}" for n in scene.notes))
        t_start = float(scene.t[scene.start])
        self.slider = gui.add_slider("t [s]", min=float(scene.t[0]), max=float(scene.t[-1]),
                                     step=float(np.min(np.diff(scene.t))) if len(scene.t) > 1 else 1.0,
                                     initial_value=t_start)
        self.playing = gui.add_checkbox("play", initial_value=not scene.reason)
        if scene.reason:
            button = gui.add_button(f"go to t = {t_start:.4g} s ({scene.kind})")
            button.on_click(lambda _event: self._go_to_start())
        self.slider.on_update(lambda _event: self.show(int(np.argmin(np.abs(scene.t - self.slider.value)))))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _go_to_start(self) -> None:
        """Pause and show the sample the view started at (an infeasible pair's failing one)."""
        self.playing.value = False
        self.slider.value = float(self.scene.t[self.scene.start])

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
            k = self.scene.start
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
    """Write a static view: ``.png`` (matplotlib, ``instants`` poses from start to end, equal axes; an
    infeasible pair adds its failing instant, with the parts in contact in :data:`RED`, and its reason) or
    ``.glb`` (the pose at ``scene.start``, for any glTF viewer; parts in contact in :data:`RED`)."""

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in STATIC_FORMATS:
        raise UsageError(f"got {path.name!r}; expected a .png or .glb file", field="--out")
    if suffix == ".glb":
        _write_glb(scene, path)
        return
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection


    fig = plots.MagFigure(figsize=(7.5, 6.5), layout="constrained")
    ax = fig.add_subplot(111, projection="3d")
    ks = np.linspace(0, len(scene.t) - 1, instants).round().astype(int)
    ks = np.unique(np.r_[ks, scene.start] if scene.reason else ks)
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
            colour = part.shown_colour if k == scene.start else part.colour  # red at the collision only
            rgb = np.clip(np.outer(light, np.asarray(colour) / 255.0), 0.0, 1.0)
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
    times = ", ".join(f"{scene.t[k]:.2f}" + (f" ({scene.kind})" if scene.reason and k == scene.start else "")
                      for k in ks)
    why = "".join(f"{line}\n" for line in textwrap.wrap(scene.reason, 100))
    ax.set_title(f"{scene.title}\n{why}t = {times} s (fainter: earlier)", fontsize=9)
    plots.save(fig, path)


def _write_glb(scene: GraspScene, path: Path) -> None:
    """The pose at ``scene.start`` as a GLB; parts in contact in :data:`RED`, and an infeasible pair's reason and
    shown time [s] in the scene's ``extras`` (``mag_reason``, ``mag_t``)."""
    tm = trimesh.Scene()
    for part, T in zip(scene.parts, scene.poses[scene.start], strict=True):
        mesh = part.mesh
        if part.hit:
            mesh = mesh.copy()
            mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=(*RED, 255))
        tm.add_geometry(mesh, node_name=part.name.strip("/").replace("/", "_"), transform=T)
    if scene.reason:
        tm.metadata.update(mag_reason=scene.reason, mag_t=float(scene.t[scene.start]))
    _atomic_bytes(path, tm.export(file_type="glb"))


def _atomic_bytes(path: Path, data: bytes) -> None:

    with atomic_path(path, suffix=path.suffix) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
