"""`mag view` on infeasible pairs (issue 21 item 6): a colliding UR5 pair is shown with its bodies in red from the
collision time; a feasible pair's view is unchanged; a pair with no joint path is a one-line error."""

from __future__ import annotations

import socket

import numpy as np
import pytest
import trimesh
from conftest import ROOT, error_line, run_cli
from scene_geometry import gap_to_object

import mag
from mag.exceptions import UsageError
from mag.inputs.candidates import read_candidates_csv
from mag.inputs.robot import load_robot_by_name_or_path
from mag.reasons import ReasonKind
from mag.views.viewer import OBJECT_NODE, RED, GraspView, grasp_scene, pair_reason, write_static

TWO_CANDIDATES = "rx,ry,rz,qx,qy,qz,qw\n0.05,0.0,0.04,1.0,0.0,0.0,0.0\n1.5,0.0,0.0,1.0,0.0,0.0,0.0\n"
"""Candidate 1 on the box's top face (some UR5 branches hit the forearm), candidate 2 1.5 m away (unreachable)."""


@pytest.fixture(scope="module")
def ur5_two(tmp_path_factory):
    """The UR5 holding the box along the spatial line at the two candidates of TWO_CANDIDATES."""
    csv = tmp_path_factory.mktemp("view") / "two.csv"
    csv.write_text(TWO_CANDIDATES)
    robot = load_robot_by_name_or_path("ur5")
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    ev = mag.evaluate(robot, box, mag.load_task(ROOT / "tasks" / "spatial_line.yaml"),
                      candidates=read_candidates_csv(csv))
    return robot, ev, box, csv


def _colliding(ev) -> int:
    """The first pair that fails by a collision after the first sample (so the start time is telling)."""
    for i in np.flatnonzero(~ev.feasible):
        why = pair_reason(ev, int(i))
        if why is not None and why.kind is ReasonKind.COLLISION and why.t:
            return int(i)
    raise AssertionError(f"no colliding pair after t = 0 among {list(ev.reasons)}")


def test_colliding_pair_is_shown_red_from_the_collision_time(ur5_two):
    """The parts of the links in contact and the held object are hit (RED), no other; the view starts at the
    collision time, where (checked with coal on the scene's own meshes, not mag's collision model) a red link
    first touches the box: it is clear of it at every earlier instant shown."""
    robot, ev, box, _ = ur5_two
    i = _colliding(ev)
    why = pair_reason(ev, i)
    scene = grasp_scene(robot, ev, i, box, geometry="collision", every=10)
    bodies = {b for pair in why.bodies for b in pair}
    assert {p.link for p in scene.parts if p.hit} == bodies and "held object" in bodies
    assert all(p.shown_colour == RED for p in scene.parts if p.hit)
    assert all(p.shown_colour == p.colour != RED for p in scene.parts if not p.hit)
    assert scene.parts[-1].name == OBJECT_NODE and scene.parts[-1].hit
    assert scene.t[scene.start] == pytest.approx(why.t, abs=1e-12) and scene.start > 0
    assert scene.reason == ev.reasons[i] and scene.kind == "collision" and "infeasible (collision)" in scene.title
    assert f"in contact at t = {why.t:.4g} s" in " ".join(scene.notes)
    links = [g for g, p in enumerate(scene.parts[:-1]) if p.hit]
    assert gap_to_object(scene, links, box.size, scene.start) < 1e-4
    assert all(gap_to_object(scene, links, box.size, n) > 1e-3 for n in range(scene.start))


def test_served_and_written_views_carry_the_red_bodies_and_the_time(ur5_two, tmp_path):
    """The viser view holds the hit parts in RED, paused at the collision time named in its text; the GLB is
    the collision pose with those parts red and the reason and time in its extras."""
    robot, ev, box, _ = ur5_two
    i = _colliding(ev)
    t_hit = pair_reason(ev, i).t
    scene = grasp_scene(robot, ev, i, box, geometry="collision", every=10)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    view = GraspView(scene, port=port)
    try:
        assert view.slider.value == pytest.approx(t_hit) and not view.playing.value
        hit = [p for p in scene.parts if p.hit]
        assert hit and all(tuple(view.handles[p.name].color) == RED for p in hit)
        assert f"in contact at t = {t_hit:.4g} s" in view.text.content and str(ev.reasons[i]) in view.text.content
        import zstandard  # viser's recording: 8-byte length, then a zstd frame of msgpack messages

        blob = view.server.get_scene_serializer().serialize()
        raw = zstandard.ZstdDecompressor().decompress(blob[8:], max_output_size=int.from_bytes(blob[:8], "little"))
        assert all(p.name.encode() in raw for p in scene.parts)
    finally:
        view.stop()
    write_static(scene, tmp_path / "v.glb")
    glb = trimesh.load(tmp_path / "v.glb")
    assert glb.metadata["mag_t"] == pytest.approx(t_hit) and glb.metadata["mag_reason"] == ev.reasons[i]
    for part in scene.parts:
        node = part.name.strip("/").replace("/", "_")
        colour = tuple(glb.geometry[glb.graph[node][1]].visual.main_color[:3])
        assert (colour == RED) == part.hit, (part.name, colour)
        np.testing.assert_allclose(glb.graph[node][0], scene.poses[scene.start][scene.parts.index(part)], atol=1e-9)


def test_feasible_pair_view_is_unchanged(ur5_two):
    """A feasible pair: every 10th sample and the last, from t = 0, no reason, nothing red, its MAG in the title."""
    robot, ev, box, _ = ur5_two
    i = ev.best_index()
    scene = grasp_scene(robot, ev, i, box, geometry="collision", every=10)
    np.testing.assert_array_equal(scene.t, ev.t[np.unique(np.append(np.arange(0, len(ev.t), 10), len(ev.t) - 1))])
    assert scene.start == 0 and scene.reason == "" and scene.kind == "" and scene.notes == ()
    assert not any(p.hit for p in scene.parts) and f"MAG {ev.MAG[i]:.4f}" in scene.title


def test_pair_without_joint_path_is_a_one_line_error(ur5_two):
    """The unreachable candidate has no q at all: grasp_scene refuses it, naming its reason."""
    robot, ev, box, _ = ur5_two
    i = int(np.flatnonzero(ev.ids == 2)[0])
    assert not np.isfinite(ev.joint_series(i).q).any()
    with pytest.raises(UsageError, match=r"has no joint path to show: unreachable") as info:
        grasp_scene(robot, ev, i, box, geometry="collision")
    assert "\n" not in str(info.value)


def test_view_cli_on_infeasible_pairs(ur5_two, tmp_path):
    """`mag view --id --branch` of a colliding pair writes its view and prints the reason and what is red; the
    unreachable candidate exits 2 with one line naming the reason."""
    _, ev, _, csv = ur5_two
    i = _colliding(ev)
    args = ("view", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--candidates", str(csv), "--quiet")
    result = run_cli(*args, "--id", str(ev.ids[i]), "--branch", str(ev.branches[i]), "--out", str(tmp_path / "v.png"))
    assert result.exit_code == 0, result.output
    assert f"note: infeasible: {ev.reasons[i]}" in result.output and "note: in red: forearm_link" in result.output
    assert (tmp_path / "v.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    result = run_cli(*args, "--id", "2", "--out", str(tmp_path / "u.png"))
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1
    assert "candidate 2" in error_line(result) and "has no joint path to show: unreachable" in error_line(result)
    assert not (tmp_path / "u.png").exists()


def test_an_obstacle_hit_between_the_ends_is_drawn_once_in_red(tmp_path, monkeypatch):
    """The static PNG draws a part that stays put (an obstacle) once, at the failing instant, in RED when it is
    in contact there: copies at the later instants, in the obstacle's own colour, covered the red one (found by a
    helper). A ball on the box's way halfway along the line: every pair's held object hits it then."""
    import pinocchio as pin

    import mag.views.plots as plots
    from mag.inputs.environment import Obstacle
    from mag.views.meshes import OBSTACLE_COLOUR

    robot = load_robot_by_name_or_path("ur5")
    box, task = mag.load_object("box"), mag.load_task("spatial_line")
    path = task.sample()
    k = len(path.t) // 2
    ball = Obstacle(name="ball", shape="sphere", size=(0.02,),
                    pose=pin.SE3(np.eye(3), path.p[k] + path.R[k] @ np.array([box.size[0] / 2 + 0.01, 0.0, 0.0])))
    ev = mag.evaluate(robot, box, task, environment=[ball], require_feasible=False)
    i = next(int(i) for i in range(len(ev)) if (w := pair_reason(ev, i)) is not None and w.bodies
             and any("ball" in b for pair in w.bodies for b in pair) and 0 < w.t < path.t[-1])
    scene = grasp_scene(robot, ev, i, box, task=task, environment=[ball])
    j = next(n for n, p in enumerate(scene.parts) if "ball" in p.name)
    assert scene.parts[j].hit and scene.start < len(scene.t) - 1
    drawn = []
    monkeypatch.setattr(plots, "save", lambda fig, out: drawn.append(fig))
    write_static(scene, tmp_path / "v.png")
    (fig,) = drawn
    faces = len(scene.parts[j].mesh.faces)
    copies = [c for ax in fig.axes for c in ax.collections if len(c.get_facecolor()) == faces]
    assert len(copies) == 1, len(copies)
    rgb = copies[0].get_facecolor()[:, :3]

    def along(colour) -> np.ndarray:
        u = np.asarray(colour, dtype=float) / np.linalg.norm(colour)
        return rgb @ u / np.linalg.norm(rgb, axis=1)

    assert np.all(along(RED) > 0.999) and np.all(along(OBSTACLE_COLOUR) < 0.99)


def test_a_mesh_obstacle_is_drawn_as_the_hull_mag_checks(tmp_path):
    """A torus obstacle is checked as its convex hull, solid inside (its hole is not free: docs/method.md): the
    view draws that hull, not the torus a link seemed to pass through (found by a helper)."""
    from mag.feasibility.path_check import obstacle_shape
    from mag.inputs.environment import Obstacle
    from mag.views.meshes import obstacle_part

    stl = tmp_path / "torus.stl"
    trimesh.creation.torus(0.1, 0.03).export(stl)
    torus = Obstacle(name="ring", shape="mesh", size=(1.0,), mesh=stl)
    drawn = obstacle_part(torus).mesh
    checked, notes = obstacle_shape(torus)
    assert drawn.is_convex and notes  # the hull, said to differ from the mesh
    assert drawn.volume == pytest.approx(float(checked.computeVolume()), rel=1e-6)
    assert drawn.volume > 1.5 * trimesh.load_mesh(stl).volume
