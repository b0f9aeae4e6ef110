"""The 3D grasp view: scene poses from Pinocchio, a headless viser server on 127.0.0.1, static PNG/GLB."""

from __future__ import annotations

import socket
import urllib.request

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, error_line, run_cli

import mag
from mag.inputs.candidates import surface_candidates
from mag.inputs.robot import load_robot_by_name_or_path
from mag.views.viewer import OBJECT_NODE, GraspView, grasp_scene, write_static


@pytest.fixture(scope="module")
def ur5_box():
    robot = load_robot_by_name_or_path("ur5")
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    ev = mag.evaluate(robot, box, mag.load_task(ROOT / "tasks" / "spatial_line.yaml"),
                      candidates=surface_candidates(box)[6:8])
    return robot, ev, box


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scene_places_the_arm_meshes_and_the_object(ur5_box):
    """Every visual geometry of the UR5 URDF is a part; the box sits at the task's start pose at t = 0 and the
    tool frame touches the grasp point at every sample."""
    robot, ev, box = ur5_box
    i = ev.best_index()
    scene = grasp_scene(robot, ev, i, box, every=10)
    geom = pin.buildGeomFromUrdf(robot.model, str(robot.source), pin.GeometryType.VISUAL,
                                 package_dirs=[str(robot.source.parents[4])])
    names = [p.name for p in scene.parts]
    assert names[:-1] == [f"/robot/{g.name}" for g in geom.geometryObjects] and names[-1] == OBJECT_NODE
    T0 = scene.poses[0, -1]
    np.testing.assert_allclose(T0[:3, 3], [0.5, -0.15, 0.35], atol=1e-4)
    np.testing.assert_allclose(T0[:3, :3], np.eye(3), atol=1e-4)
    Tend = scene.poses[-1, -1]
    np.testing.assert_allclose(Tend[:3, 3], [0.5, 0.15, 0.45], atol=1e-4)
    np.testing.assert_allclose(Tend[:3, :3], pin.rpy.rpyToMatrix(0, 0, np.radians(30)), atol=1e-4)
    data = robot.model.createData()
    for n, k in enumerate(np.append(np.arange(0, len(ev.t), 10), len(ev.t) - 1)[:len(scene.t)]):
        pin.framesForwardKinematics(robot.model, data, ev.q[i, k])
        grasp_world = scene.poses[n, -1][:3, :3] @ ev.r_p[i] + scene.poses[n, -1][:3, 3]
        np.testing.assert_allclose(grasp_world, data.oMf[robot.ee_frame_id].translation, atol=1e-6)


def test_headless_server_serves_the_scene(ur5_box):
    """The viewer listens on 127.0.0.1 only, serves its page, and holds the links and the object at their poses."""
    robot, ev, box = ur5_box
    scene = grasp_scene(robot, ev, ev.best_index(), box, every=10)
    port = _free_port()
    view = GraspView(scene, port=port)
    try:
        assert view.server.get_host() == "127.0.0.1"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read(4000).lower()
        assert set(view.handles) == {p.name for p in scene.parts}
        for k in (0, len(scene.t) - 1):
            view.show(k)
            for part, T in zip(scene.parts, scene.poses[k], strict=True):
                np.testing.assert_allclose(view.handles[part.name].position, T[:3, 3], atol=1e-6)
            h = view.handles[OBJECT_NODE]
            R = pin.Quaternion(*h.wxyz).toRotationMatrix()  # w, x, y, z
            np.testing.assert_allclose(R, scene.poses[k, -1][:3, :3], atol=1e-6)
        import zstandard  # viser's .viser recording: 8-byte length, then a zstd frame of msgpack messages

        blob = view.server.get_scene_serializer().serialize()
        raw = zstandard.ZstdDecompressor().decompress(blob[8:], max_output_size=int.from_bytes(blob[:8], "little"))
        for part in scene.parts:
            assert part.name.encode() in raw, part.name
    finally:
        view.stop()
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=2):
        pass


def test_static_png_and_glb(ur5_box, tmp_path):
    robot, ev, box = ur5_box
    scene = grasp_scene(robot, ev, ev.best_index(), box, every=25)
    write_static(scene, tmp_path / "v.png")
    assert (tmp_path / "v.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    write_static(scene, tmp_path / "v.glb")
    assert (tmp_path / "v.glb").read_bytes()[:4] == b"glTF"


def test_a_plane_obstacle_stays_under_the_arm_in_the_png(ur5_box, tmp_path, monkeypatch):
    """A table plane (the README's) in the static view: the picture is framed on the arm and the object, not on the
    plane's 2 m square (framed alone, it filled the image and hid the arm; found by a helper), and the plane is one
    see-through quadrilateral inside that frame."""
    import mag.views.plots as plots

    robot, ev, box = ur5_box
    table = [{"name": "table", "shape": "plane"}]
    plain = grasp_scene(robot, ev, ev.best_index(), box, every=25)
    scene = grasp_scene(robot, ev, ev.best_index(), box, every=25, environment=mag.load_environment(table))
    figures = []
    monkeypatch.setattr(plots, "save", lambda fig, path: figures.append(fig))
    for s in (plain, scene):
        write_static(s, tmp_path / "v.png")
    (alone, with_table) = ([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()] for ax in (f.axes[0] for f in figures))
    span = lambda lims: max(hi - lo for lo, hi in lims)  # noqa: E731
    assert span(with_table) < 1.5 * span(alone) < 2.0  # framed on the arm (the plane's square is 2 m)
    grounds = [c for c in figures[1].axes[0].collections if c.get_label() == "_ground"]
    assert len(grounds) == 1 and grounds[0].get_facecolor()[0][3] < 0.5


def test_view_cli_static_3r_and_errors(tmp_path):
    """`mag view --out` on the paper's 3R (no meshes: cylinders) writes a PNG; bad ids and suffixes are refused."""
    out = tmp_path / "v.png"
    result = run_cli("view", "--object", "bar", "--out", str(out), "--quiet")
    assert result.exit_code == 0, result.output
    assert "links drawn as cylinders" in result.output and out.stat().st_size > 1000
    result = run_cli("view", "--object", "bar", "--id", "999", "--out", str(out), "--quiet")
    assert result.exit_code == 2 and "--id: got 999" in error_line(result)
    result = run_cli("view", "--out", str(tmp_path / "v.html"))
    assert result.exit_code == 2 and "expected a .png or .glb file" in error_line(result)


@pytest.mark.parametrize("port", ["70000", "-1", "0"])
def test_view_refuses_a_port_out_of_range(port):
    """`mag view --port 70000` (or -1, 0) is a one-line usage error (exit 2) before any work, not a thread
    traceback and a server that neither serves nor exits (issue 22)."""
    result = run_cli("view", "--object", "bar", "--port", port, "--quiet")
    assert result.exit_code == 2 and f"--port: got {port}; expected a port from 1 to 65535" in error_line(result)


def test_view_says_when_a_busy_port_moves():
    """With the asked port taken, `mag view` serves on another one and says which (issue 22)."""
    import subprocess
    import sys

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = subprocess.Popen([sys.executable, "-m", "mag.cli", "view", "--object", "bar", "--port", str(port),
                                 "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        try:
            lines = []
            assert proc.stdout is not None
            for line in proc.stdout:
                lines.append(line)
                if line.startswith("viewer at"):
                    break
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    said = "".join(lines)
    note = next((ln for ln in lines if ln.startswith(f"note: port {port} is busy")), None)
    assert note is not None, said
    moved = int(note.rsplit(" ", 1)[1])
    assert moved != port and f"viewer at http://127.0.0.1:{moved}" in said


def test_view_takes_the_options_of_evaluate(tmp_path, monkeypatch):
    """`mag view` with evaluate's robot, input and scoring options (--base, --tcp, --environment, --approach,
    --min-clearance, --rolls, --lc) shows a pair of the very evaluation `mag.evaluate` gives with them: the
    pair chosen is its best; the verdicts, reasons and MAG are equal; each option leaves its mark (the robot's
    base and tool, approach, clearance and table reasons, two rolls per candidate, Lc); the table is drawn
    (recorded on the way; the real scene is built and written)."""
    import mag.views.viewer as viewer

    box = mag.load_object(ROOT / "objects" / "box.yaml")
    line = tmp_path / "line.yaml"  # the bundled spatial line at 11 samples (fewer states to check)
    line.write_text((ROOT / "tasks" / "spatial_line.yaml").read_text().replace("samples: 51", "samples: 11"))
    task = mag.load_task(line)
    start = task.sample().p[0]
    table = tmp_path / "table.yaml"  # the box rests on it at the start (notebook 03's table)
    table.write_text("environment:\n  - {name: table, shape: box, size: [0.4, 0.8, 0.1], "
                     f"pose: {{xyz: [{start[0]}, 0.0, {start[2] - box.size[2] / 2 - 0.05}], rpy: [0, 0, 0]}}}}\n")
    shown = []
    real = viewer.grasp_scene

    def recording(robot, ev, index, obj, **kw):
        shown.append((robot, ev, index, kw))
        return real(robot, ev, index, obj, **kw)

    monkeypatch.setattr(viewer, "grasp_scene", recording)
    result = run_cli("view", "--robot", "ur5", "--object", str(ROOT / "objects" / "box.yaml"), "--task",
                     str(line), "--base", "0,0,0.02", "--tcp", "0,0,0.01", "--environment", str(table),
                     "--approach", "0.3", "--min-clearance", "0.005", "--rolls", "2", "--lc", "unit",
                     "--out", str(tmp_path / "v.glb"), "--quiet")
    assert result.exit_code == 0, result.output
    robot, ev, index, kw = shown[0]
    np.testing.assert_allclose(robot.base_in_world.translation, [0.0, 0.0, 0.02], atol=1e-15)
    plain = load_robot_by_name_or_path("ur5")
    tool, plain_tool = (r.model.frames[r.ee_frame_id].placement for r in (robot, plain))
    np.testing.assert_allclose(plain_tool.actInv(tool).translation, [0.0, 0.0, 0.01], atol=1e-12)
    ref = mag.evaluate(robot, box, task, environment=table, approach=0.3, min_clearance=0.005, rolls=2, lc="unit")
    assert index == ref.best_index()
    np.testing.assert_array_equal(ev.feasible, ref.feasible)
    np.testing.assert_allclose(ev.MAG, ref.MAG, rtol=1e-12, equal_nan=True)
    reasons = [str(r) for r in ev.reasons]
    assert reasons == [str(r) for r in ref.reasons]
    assert any(r.startswith("approach") for r in reasons) and any(r.startswith("clearance") for r in reasons)
    assert any("obstacle table" in r for r in reasons)
    assert len(set(ev.ids.tolist())) == 2 * len(set(mag.evaluate(plain, box, task, collisions=False).ids.tolist()))
    assert ev.lc == "unit"
    assert [o.name for o in kw["environment"]] == ["table"]
