"""A 3D view of a grasp: the arm's own meshes holding the object along the task.

:func:`grasp_scene` computes, with Pinocchio, the world pose of every visual (or collision)
geometry of the URDF and of the object at each task sample (pure data). :func:`serve` shows it
in a browser with viser (optional extra ``mag[view]``), animated along the task;
:func:`write_static` writes one instant (or several) as a PNG (matplotlib) or a GLB file.

An infeasible pair is shown too, as far as its joint path goes, with its reason; when it fails by a
collision the bodies in contact are drawn in :data:`RED` and the view starts at the collision time.
"""

from __future__ import annotations

import socket
import textwrap
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np
import pinocchio as pin
import trimesh
from numpy.typing import NDArray

from mag._atomic import atomic_path
from mag.exceptions import MagError, UsageError
from mag.feasibility.motion_bound import hermite_at, hermite_coefficients
from mag.inputs.environment import Obstacle
from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot
from mag.inputs.task import Task
from mag.reasons import Reason, ReasonKind
from mag.results.evaluation import Evaluation
from mag.views.framing import Framing, frame_points, up_axis, view_direction
from mag.views.meshes import (
    OBJECT_COLOUR,
    OBSTACLE_NODE,
    RED,
    ROBOT_NODE,
    STICK_COLOUR,
    Part,
    object_mesh,
    obstacle_part,
    robot_geometry,
)
from mag.views.overlap import chain_points, object_pose

__all__ = ["OBJECT_NODE", "OBSTACLE_NODE", "RED", "ROBOT_NODE", "GraspScene", "GraspView", "Part", "grasp_scene",
           "object_mesh", "pair_reason", "view_pair", "write_static"]

OBJECT_NODE = "/object"
STATIC_FORMATS = (".png", ".glb")
LIGHT = np.array([0.4, -0.5, 0.77]) / np.linalg.norm([0.4, -0.5, 0.77])
"""Direction of the light of static PNG views (world frame)."""
HELD_OBJECT = "held object"
"""The held object's name in collision reasons (:data:`mag.inputs.environment.OBJECT_NAME`)."""


@dataclass(frozen=True)
class GraspScene:
    """Parts of the arm, the obstacles and the object and their world placements at each sample.

    Attributes:
        parts: Robot parts (names under ``/robot``), obstacles (under ``/obstacles``), then the object
            (``/object``, always last).
        poses: (K, P, 4, 4) world placement of each part at each sample [m].
        t: (K,) sample times [s].
        title: What is shown (robot, object, candidate, branch).
        notes: One-line remarks (no meshes, why the pair is infeasible, what is red, where the path ends).
        start: Sample of ``t`` the view starts at: where an infeasible pair fails (its collision), else 0.
        reason: Why the pair is infeasible ("" for a feasible pair).
        kind: The failed check (:class:`~mag.reasons.ReasonKind` value, e.g. "collision"), "" if feasible.
        grasp: (4, 4) the grasp frame (the end effector's) in the object frame: rotation R_g, origin r_p [m].
        up: (3,) the task's up axis (against its gravity), world, unit.
        plane_normal: (3,) normal of a planar task's plane (world), or None for a spatial task.
    """

    parts: tuple[Part, ...]
    poses: NDArray[np.float64]
    t: NDArray[np.float64]
    title: str
    notes: tuple[str, ...] = field(default_factory=tuple)
    start: int = 0
    reason: str = ""
    kind: str = ""
    grasp: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    up: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    plane_normal: NDArray[np.float64] | None = None

    @property
    def robot_parts(self) -> list[int]:
        """Indices in ``parts`` of the arm's parts."""
        return [i for i, p in enumerate(self.parts) if p.name.startswith(ROBOT_NODE + "/")]

    def path(self) -> NDArray[np.float64]:
        """(K, 3) the held object's COM at each shown sample, world [m]."""
        return np.asarray(self.poses[:, -1, :3, 3])

    def camera(self) -> Framing:
        """Where the browser camera starts: every part at every sample in the frame (a half-space obstacle
        aside), the task's up axis up, seen from in front of the arm's reach."""
        pts = []
        for i, part in enumerate(self.parts):
            if part.name.startswith(OBSTACLE_NODE) and part.mesh.extents.max() > 1.5:
                continue  # a floor or a wall: framing it would leave the arm small
            T = self.poses[:, i]
            corners = np.asarray(trimesh.bounds.corners(part.mesh.bounds))
            pts.append((corners @ np.transpose(T[:, :3, :3], (0, 2, 1)) + T[:, None, :3, 3]).reshape(-1, 3))
        reach = self.path().mean(axis=0) - self.poses[0, 0, :3, 3]
        return frame_points(np.concatenate(pts), self.up, view_direction(self.up, reach, self.plane_normal))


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
                every: int = 1, task: Task | None = None, environment: Sequence[Obstacle] = ()) -> GraspScene:
    """World placements of the arm's meshes and of the held object at every ``every``-th sample of pair ``index``.

    The object is placed by the grasp: R_obj = R_ee R_g^T, p_obj = p_ee - R_obj r_p, with the pair's
    grasp point ``ev.r_p[index]`` and orientation ``ev.R_g[index]``. A URDF without geometry (the
    paper's 3R) is drawn as cylinders between its joints. An infeasible pair is shown where its joint
    path exists, with its reason in ``notes``; its failing sample is always shown and the view starts
    there (``start``); the bodies of a collision reason are drawn in :data:`RED`. With the ``task``, its
    obstacles are drawn too, and its gravity and space set the up axis and the plane of the view; so are the
    obstacles of ``environment`` (those given besides the task's, as to :func:`mag.evaluate`).

    Raises:
        UsageError: an infeasible pair without any joint path (unreachable), naming its reason.
    """
    reason = pair_reason(ev, index)
    t_shown, qs, start = _shown_path(robot, ev, index, every, reason)
    parts, geom = robot_geometry(robot, geometry)
    if not parts and geometry != "visual":  # a URDF of visuals only: draw those rather than sticks
        parts, geom = robot_geometry(robot, "visual")
    data = robot.model.createData()
    notes = []
    if geom is None or not parts:
        geom = None
        _add_sticks(robot, data, qs[0], parts)
        notes.append(f"{robot.name} has no meshes in its URDF: links drawn as cylinders between its joints")
    arm = len(parts)
    world = [*(task.environment if task is not None else ()), *environment]
    parts += [obstacle_part(o) for o in world] + [Part(OBJECT_NODE, object_mesh(obj), OBJECT_COLOUR, HELD_OBJECT)]
    parts, unseen = _mark_hits(parts, reason)
    poses = np.zeros((len(qs), len(parts), 4, 4))
    poses[:, :arm] = _arm_poses(robot, data, geom, qs, arm)
    for j, o in enumerate(world):
        poses[:, arm + j] = o.pose.homogeneous
    for n in range(len(qs)):  # _arm_poses left data at each q in turn: recompute the end effector here
        pin.framesForwardKinematics(robot.model, data, qs[n])
        poses[n, -1] = object_pose(data.oMf[robot.ee_frame_id], ev.r_p[index], ev.R_g[index]).homogeneous
    text, kind = str(ev.reasons[index]), _kind_of(ev, index, reason)
    what = f"MAG {ev.MAG[index]:.4f}" if ev.feasible[index] else f"infeasible ({kind})"
    title = f"{ev.robot} holding {ev.object_name}: candidate {ev.ids[index]}, branch {ev.branches[index]}, {what}"
    if not ev.feasible[index]:
        notes += _infeasible_notes(text, parts, unseen, float(t_shown[start]),
                                   None if t_shown[-1] == ev.t[-1] else float(t_shown[-1]), float(ev.t[0]))
    grasp = pin.SE3(np.asarray(ev.R_g[index]), np.asarray(ev.r_p[index])).homogeneous
    planar = task is not None and str(getattr(task.space, "value", task.space)) == "planar"
    return GraspScene(tuple(parts), poses, t_shown, title, tuple(notes), start, "" if ev.feasible[index] else text,
                      kind, grasp, up_axis(task.gravity if task is not None else None),
                      np.array([0.0, 0.0, 1.0]) if planar else None)


def _arm_poses(robot: Robot, data: pin.Data, geom: pin.GeometryModel | None, qs: NDArray[np.float64], count: int
               ) -> NDArray[np.float64]:
    """(K, count, 4, 4) world placements of the arm's ``count`` parts at each configuration of ``qs``: its
    geometry placed by Pinocchio, or (``geom`` None) the cylinders of :func:`_add_sticks` between its joints."""
    out = np.zeros((len(qs), count, 4, 4))
    gdata = pin.GeometryData(geom) if geom is not None else None
    for n, q in enumerate(qs):
        pts = chain_points(robot, data, q)  # also runs the forward kinematics for the geometry below
        if gdata is not None:
            pin.updateGeometryPlacements(robot.model, data, geom, gdata)
            for g in range(count):
                out[n, g] = gdata.oMg[g].homogeneous
        else:
            pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]]
            for j in range(count):
                out[n, j] = _segment_transform(pts[j], pts[j + 1])
    return out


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
        raise UsageError(f"candidate {ev.ids[index]}, branch {ev.branches[index]} has no joint path "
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
    coef = hermite_coefficients(pin.difference(robot.model, q0, q1), dt * qd0, dt * qd1)
    return np.asarray(pin.integrate(robot.model, q0, hermite_at(coef, s)))


def _add_sticks(robot: Robot, data: pin.Data, q: NDArray[np.float64], parts: list[Part]) -> int:
    """Append one cylinder per link of a URDF without geometry (between its joints at ``q``); their number."""
    pts = chain_points(robot, data, q)
    pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]]
    for j in range(len(pts) - 1):
        length = float(np.linalg.norm(pts[j + 1] - pts[j]))
        parts.append(Part(f"{ROBOT_NODE}/link{j + 1}", trimesh.creation.cylinder(radius=0.02, height=length),
                          STICK_COLOUR))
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
                      t_end: float | None, t_first: float) -> list[str]:
    """What the view of an infeasible pair says: the reason, what is red, where it starts and ends [s] (``t_end``
    None: at the task's end; at its first sample ``t_first``: a branch the start screen stopped)."""
    notes = [f"infeasible: {text}"]
    red = list(dict.fromkeys(p.link for p in parts if p.hit))
    if red:
        notes.append(f"in red: {', '.join(red)}, in contact at t = {t_start:.4g} s (the view starts there)")
    elif t_start > 0:
        notes.append(f"the view starts at t = {t_start:.4g} s, where the pair fails")
    if unseen:
        notes.append(f"also in contact, not drawn: {', '.join(unseen)}")
    if t_end is not None and t_end == t_first:
        notes.append("the branch is not followed past its start, where it fails (docs/method.md#the-start-screen): "
                     "nothing is shown after it")
    elif t_end is not None:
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
                       "pip install -e '.[view]' in mag's folder") from None
    return viser


def check_serving(port: int, host: str = "127.0.0.1") -> None:
    """Check, before any work, that viser is installed and that ``port`` is one the viewer may listen on (a busy
    one is not an error: the viewer takes the next free port, as viser does, and ``mag view`` says so).

    Raises:
        UsageError: ``port`` outside 1 to 65535, or not allowed (a port below 1024 without the right).
        MagError: viser is not installed.
    """
    _import_viser()
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise UsageError(f"got {port!r}; expected a port from 1 to 65535", field="--port")
    with socket.socket() as s:
        try:
            s.bind((host, port))
        except PermissionError:
            raise UsageError(f"got {port}; not allowed to listen there, expected a port from 1024 to 65535",
                             field="--port") from None
        except OSError:
            pass  # busy (or the address is taken): viser moves to the next port


BACKGROUND = ((72, 82, 100), (28, 32, 40))
"""Top and bottom colours (RGB) of the browser view's background: a dark blue-grey, against which the white
and the uncoloured (Pinocchio's 229 grey) meshes, the dark ones lit, the amber object and the red of a
collision all read."""
PATH_COLOUR = (90, 220, 255)
"""The held object's path in the browser view (cyan)."""
READY = "scene loaded"
"""Text the panel shows once every part of the scene has been sent (after them): a browser test waits for it."""


def _background(height: int = 64) -> NDArray[np.uint8]:
    """A vertical gradient image (height x 2 x 3) from ``BACKGROUND[0]`` (top) to ``BACKGROUND[1]``."""
    s = np.linspace(0.0, 1.0, height)[:, None]
    rows = (1 - s) * np.asarray(BACKGROUND[0]) + s * np.asarray(BACKGROUND[1])
    return np.repeat(rows[:, None, :], 2, axis=1).round().astype(np.uint8)


class GraspView:
    """A running viser server showing a :class:`GraspScene` (stop it with :meth:`stop`).

    mag draws the scene itself rather than with ``pinocchio.visualize.ViserVisualizer`` (Pinocchio 4.1):
    that class places the geometry by its own forward kinematics at one q, while a scene here is replayed
    from precomputed placements (shared with the PNG and the GLB, with an infeasible pair's interpolated
    failing instant); it draws a mesh file without a URDF colour in Pinocchio's near-white default or
    as a GLB the browser loads later (no sign that the scene is there), and colours a whole model in one
    colour, not the bodies of a collision; it has no held object, and its camera methods are not implemented.
    """

    def __init__(self, scene: GraspScene, host: str = "127.0.0.1", port: int = 8080) -> None:
        """Start the server on ``host:port`` (the next free port if busy: :attr:`port`), the camera framing
        the scene; the panel first (title, time slider, play), then every part at its placement at
        ``scene.start``, the object's path and the grasp frame, then the :data:`READY` line.

        An infeasible pair starts paused at its failing sample, with a button that goes back to it.
        """
        viser = _import_viser()
        self.scene = scene
        self.server = viser.ViserServer(host=host, port=port, label="mag view", verbose=False)
        self._stage()
        self._panel()
        self.handles: dict[str, Any] = {}
        for part, T in zip(scene.parts, scene.poses[scene.start], strict=True):
            self.handles[part.name] = self._add_part(part, T)
        self._marks()
        self.server.gui.add_markdown(f"{READY}: {len(scene.parts)} parts, {len(scene.t)} samples")
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _stage(self) -> None:
        """Theme, background, lights, up axis and the camera framing the scene (set before a client connects)."""
        scene, server = self.scene, self.server
        server.gui.configure_theme(dark_mode=True, control_width="medium", show_share_button=False)
        server.scene.set_up_direction(tuple(float(u) for u in scene.up))
        frame = scene.camera()
        self._lights(frame)
        cam = server.initial_camera
        cam.fov, cam.up = frame.fov, tuple(float(u) for u in frame.up)
        cam.position, cam.look_at = tuple(float(v) for v in frame.position), tuple(float(v) for v in frame.look_at)
        lowest = min(float(scene.up @ T[:3, 3]) for T in scene.poses[:, :, :, :].reshape(-1, 4, 4))
        side = float(2 * np.ceil(np.linalg.norm(frame.position - frame.look_at)))
        z_to_up = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), scene.up)
        server.scene.add_grid("/ground", width=side, height=side, cell_size=0.1, section_size=0.5,
                              cell_color=(90, 98, 112), section_color=(130, 140, 158), shadow_opacity=0.0,
                              position=tuple(min(lowest, 0.0) * scene.up), wxyz=(z_to_up.w, z_to_up.x, z_to_up.y,
                                                                                 z_to_up.z))

    def _lights(self, frame: Framing) -> None:
        """Lights that need no download (viser's default environment map is fetched from the web, which a
        closed machine never answers): a hemisphere light, a key light from over the camera's shoulder and a
        fill light from the other side, no shadows (software WebGL draws them slowly)."""
        scene = self.server.scene
        scene.configure_environment_map(hdri=None)
        scene.configure_default_lights(enabled=False, cast_shadow=False)
        up = self.scene.up
        view = frame.position - frame.look_at
        side = np.cross(up, view)
        scene.add_light_hemisphere("/lights/sky", sky_color=(255, 255, 255), ground_color=(90, 90, 100),
                                   intensity=1.2)
        for name, towards, power in (("key", view + side * 0.6 + up * np.linalg.norm(view), 2.2),
                                     ("fill", -view - side + up * 0.3 * np.linalg.norm(view), 0.8)):
            q = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), towards / np.linalg.norm(towards))
            scene.add_light_directional(f"/lights/{name}", intensity=power, position=tuple(frame.look_at + towards),
                                        wxyz=(q.w, q.x, q.y, q.z))

    def _panel(self) -> None:
        """The side panel, sent before the meshes so it shows from the first frame: the pair and its MAG (or
        reason), the notes, the time slider, play, a switch for the arm, and an infeasible pair's button."""
        scene, gui = self.scene, self.server.gui
        self.text = gui.add_markdown(f"**{scene.title}**" + "".join(f"\n\n{n}" for n in scene.notes))
        t_start = float(scene.t[scene.start])
        self.slider = gui.add_slider("t [s]", min=float(scene.t[0]), max=float(scene.t[-1]),
                                     step=float(np.min(np.diff(scene.t))) if len(scene.t) > 1 else 1.0,
                                     initial_value=t_start)
        self.playing = gui.add_checkbox("play", initial_value=not scene.reason)
        self.arm = gui.add_checkbox("show arm", initial_value=True)
        self.arm.on_update(lambda _event: self._show_arm(bool(self.arm.value)))
        if scene.reason:
            button = gui.add_button(f"go to t = {t_start:.4g} s ({scene.kind})")
            button.on_click(lambda _event: self._go_to_start())
        self.slider.on_update(lambda _event: self.show(int(np.argmin(np.abs(scene.t - self.slider.value)))))

    def _add_part(self, part: Part, T: NDArray[np.float64]) -> Any:
        """One part at placement ``T``: a mesh per colour of its faces, the first one the part's node, the others
        its children (so that placing the node moves them all)."""
        add = self.server.scene.add_mesh_simple
        handle = None
        for n, (colour, faces) in enumerate(part.colour_groups()):
            sub = cast(trimesh.Trimesh, part.mesh.submesh([faces], append=True)  # append=True: one mesh
                       if len(faces) < len(part.mesh.faces) else part.mesh)
            name, at = (part.name, {"position": T[:3, 3], "wxyz": _wxyz(T)}) if n == 0 else (f"{part.name}/c{n}", {})
            h = add(name, np.asarray(sub.vertices, dtype=np.float32), np.asarray(sub.faces, dtype=np.uint32),
                    color=colour, side="double", cast_shadow=False, receive_shadow=False, **at)
            handle = h if n == 0 else handle
        return handle

    def _marks(self) -> None:
        """What matters beside the bodies: the held object's path (a cyan line through its COM at each sample)
        and the grasp frame (axes, a child of the object, so it moves with it)."""
        path = self.scene.path()
        if len(path) > 1:
            seg = np.stack([path[:-1], path[1:]], axis=1).astype(np.float32)
            self.server.scene.add_line_segments("/path", seg, colors=PATH_COLOUR, thickness=3.0,
                                            thickness_units="screen")
        size = float(np.clip(self.scene.parts[-1].mesh.extents.max(), 0.05, 0.3))
        G = self.scene.grasp
        self.server.scene.add_frame(f"{OBJECT_NODE}/grasp", axes_length=0.6 * size, axes_radius=0.04 * size,
                                    position=G[:3, 3], wxyz=_wxyz(G))

    def _show_arm(self, visible: bool) -> None:
        """Show or hide the arm's parts (to see what it hides)."""
        for i in self.scene.robot_parts:
            self.handles[self.scene.parts[i].name].visible = visible

    def _go_to_start(self) -> None:
        """Pause and show the sample the view started at (an infeasible pair's failing one)."""
        self.playing.value = False
        self.slider.value = float(self.scene.t[self.scene.start])

    @property
    def port(self) -> int:
        """The port the viewer listens on."""
        return int(self.server.get_port())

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


def write_static(scene: GraspScene, path: Path, instants: int = 3, hide: Sequence[int] = ()) -> None:
    """Write a static view: ``.png`` (matplotlib, ``instants`` poses from start to end, equal axes; an
    infeasible pair adds its failing instant, with the parts in contact in :data:`RED`, and its reason) or
    ``.glb`` (the pose at ``scene.start``, for any glTF viewer; parts in contact in :data:`RED`). The PNG
    frames every part but draws none of those at the indices ``hide`` (the same view without them)."""

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in STATIC_FORMATS:
        raise UsageError(f"got {path.name!r}; expected a .png or .glb file", field="--out")
    if suffix == ".glb":
        _write_glb(scene, path)
        return
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    import mag.views.plots as plots  # matplotlib only for a PNG: a served view starts without it

    fig = plots.MagFigure(figsize=(7.5, 6.5), layout="constrained")
    ax = fig.add_subplot(111, projection="3d")
    ks = np.linspace(0, len(scene.t) - 1, instants).round().astype(int)
    ks = np.unique(np.r_[ks, scene.start] if scene.reason else ks)
    corners = _draw_parts(ax, scene, ks, hide, Poly3DCollection)
    allv = np.vstack(corners)
    centre, half = (allv.max(axis=0) + allv.min(axis=0)) / 2, (allv.max(axis=0) - allv.min(axis=0)).max() / 2
    _draw_grounds(ax, scene, hide, centre, half)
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


def _draw_parts(ax, scene: GraspScene, ks: NDArray[np.int64], hide: Sequence[int],  # noqa: ANN001
                collection: type) -> list[NDArray[np.float64]]:
    """Draw the parts of ``scene`` (not its grounds) at the instants ``ks`` on the 3D ``ax``, fainter earlier, but
    none at the indices ``hide``; the (V, 3) world vertices of every part drawn or hidden, to frame the view. A
    part that stays put (an obstacle) is drawn once, at the failing instant (red there) or the last, opaque:
    copies at the other instants drew over its red. ``collection``: matplotlib's Poly3DCollection."""
    still = [bool(np.allclose(scene.poses[ks, i], scene.poses[ks[0], i])) for i in range(len(scene.parts))]
    once = scene.start if scene.reason else ks[-1]
    corners = []
    for n, k in enumerate(ks):
        alpha = 0.25 + 0.75 * (n + 1) / len(ks)
        for i, (part, T) in enumerate(zip(scene.parts, scene.poses[k], strict=True)):
            if part.ground or (still[i] and k != once):  # a ground is framed by the rest, drawn once (a 2 m square
                continue  # framed alone hid the arm)
            mesh = part.mesh
            if len(mesh.faces) > 4000:
                mesh = mesh.convex_hull  # keep the PNG light; the browser view has the full meshes
            v = mesh.vertices @ T[:3, :3].T + T[:3, 3]
            normals = mesh.face_normals @ T[:3, :3].T
            light = 0.35 + 0.65 * np.abs(normals @ LIGHT)  # two-sided Lambert shading
            colour = part.shown_colour if k == scene.start else part.colour  # red at the collision only
            rgb = np.clip(np.outer(light, np.asarray(colour) / 255.0), 0.0, 1.0)
            corners.append(v)
            if i in hide:
                continue
            shade = np.full(len(rgb), 1.0 if still[i] else alpha)
            ax.add_collection3d(collection(v[mesh.faces], facecolors=np.column_stack([rgb, shade]), edgecolor="none",
                                           label="_part"))
    return corners


def _draw_grounds(ax, scene: GraspScene, hide: Sequence[int], centre: NDArray[np.float64],  # noqa: ANN001
                  half: float) -> None:
    """The half-space obstacles of ``scene`` on ``ax``: each plane's part of the frame (a cube of half side
    ``half`` [m] about ``centre``) as one see-through quadrilateral, red when in contact, under the rest."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for i, (part, T) in enumerate(zip(scene.parts, scene.poses[scene.start], strict=True)):
        if not part.ground or i in hide:
            continue
        normal, origin = T[:3, 2], T[:3, 3]  # the square's top face is the plane (its z up, at its origin)
        a = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(normal, a)
        foot = centre - ((centre - origin) @ normal) * normal  # the frame's centre dropped onto the plane
        quad = np.array([foot + half * (sa * a + sb * b) for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        colour = np.asarray(part.shown_colour, dtype=float) / 255.0
        ax.add_collection3d(Poly3DCollection([quad], facecolors=[(*colour, 0.18)], edgecolor=(*colour, 0.6),
                                             label="_ground", zorder=-1))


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
