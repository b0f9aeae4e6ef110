"""Environments of obstacles as an input (mag.inputs.environment): every shape with its pose, the defaults,
one-line errors naming the file and the field, the task's and the scene's ``environment:``, the API forms."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, error_line, run_cli

import mag
from mag.exceptions import InputFileError, UsageError
from mag.inputs import schemas
from mag.inputs.environment import Obstacle, load_environment, merge_environments
from mag.inputs.scene import load_scene
from mag.inputs.task import LineTask, SampledTask, load_task

TASK = ROOT / "tasks" / "paper_line.yaml"
STL = """solid t
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 1 0 0
vertex 0 1 0
endloop
endfacet
endsolid t
"""

EVERY_SHAPE = """environment:
  - {name: table, shape: plane}
  - {name: shelf, shape: box, size: [0.4, 0.8, 0.02], pose: {xyz: [0.6, 0, 0.5], rpy: [0, 0, 0.5]}}
  - {name: post, shape: cylinder, radius: 0.05, length: 1.0, pose: {position: [0.3, 0.4, 0.5], rpy_deg: [90, 0, 0]}}
  - {name: lamp, shape: sphere, radius: 0.1, pose: {xyz: [0, 0, 1.5], quaternion: [0, 0, 0.7071067811865476,
      0.7071067811865476]}}
  - name: bin
    shape: mesh
    file: meshes/bin.stl
    scale: 0.001
    pose: {matrix: [[0, -1, 0, 0.5], [1, 0, 0, -0.5], [0, 0, 1, 0], [0, 0, 0, 1]]}
  - {name: wall, shape: plane, pose: {xyz: [0, 1, 0], rpy_deg: [90, 0, 0]}}
"""


def _mesh(folder, name="bin.stl"):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(STL)
    return folder / name


def _write(tmp_path, text, name="env.yaml"):
    tmp_path.mkdir(parents=True, exist_ok=True)
    f = tmp_path / name
    f.write_text(text)
    return f


def _error(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text, text
    return text


def test_every_shape_is_read_with_its_pose(tmp_path):
    mesh = _mesh(tmp_path / "meshes")
    env = load_environment(_write(tmp_path, EVERY_SHAPE))
    assert [(o.name, o.shape, o.size) for o in env] == [
        ("table", "plane", ()), ("shelf", "box", (0.4, 0.8, 0.02)), ("post", "cylinder", (0.05, 1.0)),
        ("lamp", "sphere", (0.1,)), ("bin", "mesh", (0.001,)), ("wall", "plane", ())]
    table, shelf, post, lamp, bin_, wall = env
    assert table.pose.isIdentity() and table.mesh is None
    np.testing.assert_allclose(shelf.pose.translation, [0.6, 0.0, 0.5])
    np.testing.assert_allclose(shelf.pose.rotation, pin.rpy.rpyToMatrix(0.0, 0.0, 0.5))
    np.testing.assert_allclose(post.pose.translation, [0.3, 0.4, 0.5])
    np.testing.assert_allclose(post.pose.rotation @ [0, 0, 1], [0, -1, 0], atol=1e-12)  # axis: the pose's z
    np.testing.assert_allclose(lamp.pose.rotation, pin.rpy.rpyToMatrix(0.0, 0.0, np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(bin_.pose.homogeneous, [[0, -1, 0, 0.5], [1, 0, 0, -0.5], [0, 0, 1, 0], [0, 0, 0, 1]])
    assert bin_.mesh == mesh
    np.testing.assert_allclose(wall.pose.rotation @ [0, 0, 1], [0, -1, 0], atol=1e-12)  # outward normal -y
    assert all(isinstance(o.pose, pin.SE3) for o in env)


def test_defaults_and_no_environment(tmp_path):
    _mesh(tmp_path)
    env = load_environment(_write(tmp_path, "environment:\n  - {name: table, shape: plane}\n"
                                            "  - {name: m, shape: mesh, file: bin.stl}\n"))
    assert env[0] == Obstacle("table", "plane", (), pin.SE3.Identity())
    assert env[1].size == (1.0,) and env[1].pose.isIdentity()
    assert load_environment(None) == () and load_environment([]) == ()
    assert load_environment(_write(tmp_path, "environment: []\n", "empty.yaml")) == ()
    assert load_task(TASK).environment == ()
    assert Obstacle("floor", "plane", ()).pose.isIdentity()  # the pose defaults to identity in the API too


def test_bare_list_file(tmp_path):
    f = _write(tmp_path, "- {name: table, shape: plane}\n- {name: ball, shape: sphere, radius: 0.2}\n")
    env = load_environment(f)
    assert [o.name for o in env] == ["table", "ball"] and env[1].size == (0.2,)
    with pytest.raises(InputFileError) as info:
        load_environment(_write(tmp_path, "- {name: ball, shape: sphere, radius: -0.2}\n", "bad.yaml"))
    assert _error(info) == f"{tmp_path / 'bad.yaml'}: environment[0].radius: got -0.2; expected a number > 0"


BAD = [
    ("  - {name: t, shape: plane}\n  - {name: c, shape: cone, radius: 1}\n", "environment[1].shape",
     "got 'cone'; expected one of box, cylinder, sphere, plane, mesh"),
    ("  - {name: b, shape: box, size: [0.1, -0.2, 0.3]}\n", "environment[0].size[1]",
     "got -0.2; expected a number > 0"),
    ("  - {name: s, shape: sphere, radius: .inf}\n", "environment[0].radius", "got inf; expected a finite number"),
    ("  - {name: b, shape: box, size: [1, 1, 200]}\n", "environment[0].size[2]", "got 200; expected a number <= 100"),
    ("  - {name: b, shape: box}\n", "environment[0].size", "missing; expected [a, b, c], 3 edge lengths in m"),
    ("  - {name: b, shape: box, size: [1, 1]}\n", "environment[0].size", "got [1, 1]; expected exactly 3 items"),
    ("  - {name: c, shape: cylinder, radius: 0.1}\n", "environment[0].length",
     "missing; expected a length in m (along the pose's z)"),
    ("  - {name: t, shape: plane}\n  - {name: t, shape: sphere, radius: 1}\n", "environment[1].name",
     "duplicate obstacle name 't' (also environment[0]); expected unique names"),
    ("  - {name: t, shape: plane}\n  - {name: mount plane, shape: sphere, radius: 1}\n", "environment[1].name",
     "got 'mount plane', the name mag gives the plane the arm stands on; expected another name"),
    ("  - {name: held object, shape: sphere, radius: 1}\n", "environment[0].name",
     "got 'held object', the name mag gives the object the arm holds; expected another name"),
    ("  - {name: t, shape: plane}\n  - {name: b, shape: box, size: [1, 1, 1], colour: red}\n", "environment[1]",
     "unknown key 'colour' (expected one of: name, pose, shape, size)"),
    ("  - {name: b, shape: box, sise: [1, 1, 1]}\n", "environment[0]", "unknown key 'sise'; did you mean 'size'?"),
    ("  - {name: t, shape: plane, pose: {xyz: [0, 0, 0], rpyy: [0, 0, 0]}}\n", "environment[0].pose",
     "unknown key 'rpyy'; did you mean 'rpy'?"),
    ("  - {name: t, shape: plane, pose: [0, 0, 1]}\n", "environment[0].pose", "got [0, 0, 1]; expected a pose mapping"),
    ("  - {name: t, shape: plane, pose: {quaternion: [0, 0, 0, 2]}}\n", "environment[0].pose.quaternion",
     "norm 2; expected a unit quaternion"),
    ("  - {shape: plane}\n", "environment[0].name", "missing; expected a non-empty obstacle name"),
    ("  - {name: '', shape: plane}\n", "environment[0].name", "got ''; expected a text of at least 1 character"),
    ("  - {name: '  ', shape: plane}\n", "environment[0].name", "got '  '; expected a non-empty name"),
    ("  - {name: t}\n", "environment[0].shape", "missing; expected one of box, cylinder, sphere, plane, mesh"),
    ("  - 3\n", "environment[0]", "got 3; expected an obstacle mapping {name, shape: box, cylinder, sphere, plane or "
     "mesh, its sizes[, pose]}"),
    ("  - {name: m, shape: mesh, file: parts/none.stl}\n", "environment[0].file", "parts/none.stl' not found "
     "(relative to"),
    ("  - {name: m, shape: mesh}\n", "environment[0].file", "missing; expected a mesh file path"),
    ("  - {name: m, shape: mesh, file: bin.stl, scale: 0}\n", "environment[0].scale", "got 0; expected a number > 0"),
    ("  - {name: t, shape: plane, size: []}\n", "environment[0]", "unknown key 'size' (expected one of: name, pose, "
     "shape)"),
]


@pytest.mark.parametrize("body,field,needle", BAD)
def test_bad_entries_name_the_file_and_the_field(tmp_path, body, field, needle):
    _mesh(tmp_path)
    f = _write(tmp_path, "environment:\n" + body)
    with pytest.raises(InputFileError) as info:
        load_environment(f)
    text = _error(info)
    assert text.startswith(f"{f}: {field}: "), text
    assert needle in text, text
    assert info.value.source == f and info.value.field == field


@pytest.mark.parametrize("text,needle", [
    ("obstacles: []\n", "unknown key 'obstacles' (expected one of: environment)"),
    ("{}\n", "environment: missing; expected a list of obstacles"),
    ("environment: 5\n", "environment: got 5; expected a list"),
    ("", "got NoneType; expected a mapping {environment: [...]} or a list of obstacles"),
    ("environment: [{name: a, shape: plane, name: b}]\n", "duplicate key 'name' (line 1)"),
    ("environment: [\n", "malformed YAML"),
    ("environment:\n" + "  - {name: t, shape: plane}\n" * 1001, "environment: got [{'name': 't', 'shape': 'plane'}"),
])
def test_bad_files_are_one_line_errors(tmp_path, text, needle):
    f = _write(tmp_path, text)
    with pytest.raises(InputFileError) as info:
        load_environment(f)
    assert _error(info).startswith(f"{f}: ") and needle in _error(info)
    with pytest.raises(InputFileError, match="file not found"):
        load_environment(tmp_path / "none.yaml")


def test_too_many_obstacles_is_refused():
    with pytest.raises(UsageError, match=r"^environment: 1001 obstacles; expected at most 1000$"):
        load_environment([{"name": f"p{i}", "shape": "plane"} for i in range(1001)])


def test_mesh_path_is_relative_to_the_yaml(tmp_path, monkeypatch):
    mesh = _mesh(tmp_path / "data" / "meshes")
    f = _write(tmp_path / "data", "environment:\n  - {name: bin, shape: mesh, file: meshes/bin.stl}\n")
    elsewhere = tmp_path / "elsewhere"
    _mesh(elsewhere / "meshes", "other.stl")
    monkeypatch.chdir(elsewhere)
    assert load_environment(f)[0].mesh == mesh  # not the working directory's
    g = _write(tmp_path / "data", "environment:\n  - {name: bin, shape: mesh, file: meshes/other.stl}\n", "g.yaml")
    with pytest.raises(InputFileError) as info:  # exists from the working directory, not next to the YAML
        load_environment(g)
    assert _error(info) == (f"{g}: environment[0].file: mesh file '{tmp_path / 'data' / 'meshes' / 'other.stl'}' "
                            f"not found (relative to '{tmp_path / 'data'}'); expected an existing mesh file")
    absolute = _write(tmp_path, f"environment:\n  - {{name: bin, shape: mesh, file: '{mesh}'}}\n", "abs.yaml")
    assert load_environment(absolute)[0].mesh == mesh


def _task_yaml(tmp_path, environment: str, name: str = "task.yaml"):
    text = TASK.read_text() + "environment:\n" + environment
    return _write(tmp_path, text, name)


@pytest.mark.parametrize("name,content,needle", [
    ("garbage.stl", b"not a mesh at all\n" * 3, "coal cannot read mesh"),
    ("empty.obj", b"", "coal cannot read mesh"),
    ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n", "coal cannot read mesh"),
    ("lines.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n", "coal cannot read mesh"),
    ("blob.ply.txt", b"ply\nformat ascii 1.0\nend_header\n", "coal cannot read mesh"),
])
def test_an_unreadable_obstacle_mesh_is_an_input_error(tmp_path, name, content, needle):
    """A mesh file coal cannot read (not a mesh, empty, vertices without faces, an unknown format) is refused when
    the environment is read, naming the YAML file and ``environment[0].file`` (the CLI: one line, exit 1), and
    the API's Obstacle naming its ``mesh``; before, coal's loader failed later, inside the evaluation, as an
    internal error."""
    (tmp_path / name).write_bytes(content)
    env = tmp_path / "env.yaml"
    env.write_text(f"environment:\n  - {{name: m, shape: mesh, file: {name}}}\n")
    with pytest.raises(InputFileError, match=needle) as info:
        load_environment(env)
    assert info.value.field == "environment[0].file" and str(env) in str(info.value)
    with pytest.raises(UsageError, match=needle) as info:
        Obstacle(name="m", shape="mesh", size=(1.0,), mesh=tmp_path / name)
    assert info.value.field == "mesh"
    result = run_cli("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--environment",
                     str(env), "--quiet")
    assert result.exit_code == 1 and "environment[0].file: coal cannot read mesh" in error_line(result)


def test_a_task_yaml_carries_its_environment(tmp_path):
    mesh = _mesh(tmp_path / "meshes")
    f = _task_yaml(tmp_path, "  - {name: table, shape: plane, pose: {xyz: [0, -0.1, 0], rpy_deg: [-90, 0, 0]}}\n"
                             "  - {name: bin, shape: mesh, file: meshes/bin.stl, scale: 0.01}\n")
    task = load_task(f)
    assert isinstance(task, LineTask) and [o.name for o in task.environment] == ["table", "bin"]
    np.testing.assert_allclose(task.environment[0].pose.translation, [0.0, -0.1, 0.0])
    assert task.environment[1].mesh == mesh and task.environment[1].size == (0.01,)
    assert dataclasses.replace(task, duration=3.0).environment == task.environment  # replace keeps it
    assert mag.load_task(f).environment == task.environment


def test_waypoint_and_trajectory_tasks_carry_their_environment(tmp_path):
    wps = "".join(f"  - {{t: {t}, position: [{0.1 * t}, 1.0, 0.0]}}\n" for t in range(4))
    f = _write(tmp_path, "name: w\nspace: planar\ngravity: [0, -9.81, 0]\nwaypoints:\n" + wps
               + "environment:\n  - {name: floor, shape: plane}\n", "w.yaml")
    task = load_task(f)
    assert isinstance(task, SampledTask) and task.environment[0].name == "floor"
    rows = "".join(f"{0.5 * k},{0.1 * k},1,0,0,0,0,1\n" for k in range(5))
    (tmp_path / "path.csv").write_text("t,x,y,z,qx,qy,qz,qw\n" + rows)
    g = _write(tmp_path, "name: c\nspace: planar\ngravity: [0, -9.81, 0]\ntrajectory: path.csv\n"
               "environment:\n  - {name: ball, shape: sphere, radius: 0.1, pose: {xyz: [0, 2, 0]}}\n", "c.yaml")
    task = load_task(g)
    assert isinstance(task, SampledTask) and task.environment[0].size == (0.1,)
    np.testing.assert_allclose(task.environment[0].pose.translation, [0.0, 2.0, 0.0])


@pytest.mark.parametrize("environment,field,needle", [
    ("  - {name: b, shape: box, size: [1, -1, 1]}\n", "environment[0].size[1]", "got -1; expected a number > 0"),
    ("  - {name: t, shape: plane}\n  - {name: t, shape: plane}\n", "environment[1].name", "duplicate obstacle name"),
    ("  - {name: m, shape: mesh, file: none.stl}\n", "environment[0].file", "none.stl' not found"),
    ("  - {name: t, shape: plane, colour: 1}\n", "environment[0]", "unknown key 'colour'"),
])
def test_bad_task_environments_name_the_task_file(tmp_path, environment, field, needle):
    f = _task_yaml(tmp_path, environment)
    with pytest.raises(InputFileError) as info:
        load_task(f)
    assert _error(info).startswith(f"{f}: {field}: ") and needle in _error(info)


def _scene(tmp_path, scene_env: str, task_env: str = "  - {name: table, shape: plane}\n"):
    task = _task_yaml(tmp_path, task_env)
    text = (f"name: s\nobject: {ROOT / 'objects' / 'bar.yaml'}\ntask: task.yaml\ncandidates: {{pitch: 0.5}}\n"
            f"arms:\n  - {{name: left, robot: {ROOT / 'robots' / 'planar_3r.urdf'}}}\n")
    return task, _write(tmp_path, text + ("environment:\n" + scene_env if scene_env else ""), "scene.yaml")


def test_an_environment_file_repeating_a_task_obstacles_name_is_refused(tmp_path):
    """`--environment FILE` (and ``environment=`` in the API) beside a task with its own ``environment:``: a name
    in both is an error naming the file, the entry and the task (reasons name obstacles by name: two ``table``s
    would be told apart by nothing); other names are added."""
    task = _task_yaml(tmp_path, "  - {name: table, shape: plane}\n")
    env = _write(tmp_path, "environment:\n  - {name: post, shape: sphere, radius: 0.05, pose: {xyz: [2, 2, 0]}}\n"
                 "  - {name: table, shape: sphere, radius: 0.05, pose: {xyz: [3, 3, 0]}}\n", "env.yaml")
    result = run_cli("evaluate", "--robot", str(ROOT / "robots" / "planar_3r.urdf"), "--object", "bar", "--task",
                     str(task), "--environment", str(env), "--quiet")
    line = error_line(result)
    assert result.exit_code == 1 and line.startswith(f"error: {env}: environment[1].name: duplicate obstacle "
                                                     "name 'table'") and str(task) in line
    with pytest.raises(UsageError, match="duplicate obstacle name 'table'"):
        mag.evaluate("planar_3r", "bar", load_task(task), environment=[{"name": "table", "shape": "plane"}])
    fine = _write(tmp_path, "environment:\n  - {name: post, shape: sphere, radius: 0.05, pose: {xyz: [2, 2, 0]}}\n",
                  "fine.yaml")
    assert run_cli("evaluate", "--robot", str(ROOT / "robots" / "planar_3r.urdf"), "--object", "bar", "--task",
                   str(task), "--environment", str(fine), "--quiet").exit_code == 0


def test_a_scene_yaml_carries_its_environment_beside_the_tasks(tmp_path):
    mesh = _mesh(tmp_path / "scene_meshes")
    _, f = _scene(tmp_path, "  - {name: post, shape: cylinder, radius: 0.05, length: 2, pose: {xyz: [0.7, 0, 0]}}\n"
                            "  - {name: crate, shape: mesh, file: scene_meshes/bin.stl}\n")
    scene = load_scene(f)
    assert [o.name for o in scene.task.environment] == ["table"]
    assert [o.name for o in scene.environment] == ["post", "crate"] and scene.environment[1].mesh == mesh
    assert [o.name for o in scene.obstacles] == ["table", "post", "crate"]
    np.testing.assert_allclose(scene.environment[0].pose.translation, [0.7, 0.0, 0.0])
    _, g = _scene(tmp_path / "plain", "")
    assert load_scene(g).environment == () and [o.name for o in load_scene(g).obstacles] == ["table"]


def test_scene_obstacle_names_are_unique_across_the_task(tmp_path):
    task, f = _scene(tmp_path, "  - {name: post, shape: sphere, radius: 1}\n  - {name: table, shape: plane}\n")
    with pytest.raises(InputFileError) as info:
        load_scene(f)
    assert _error(info) == (f"{f}: environment[1].name: duplicate obstacle name 'table' (also in the task's "
                            f"environment ({task})); expected names unique across both environments")
    _, g = _scene(tmp_path / "bad", "  - {name: b, shape: box, size: [1, 1]}\n")
    with pytest.raises(InputFileError) as info:
        load_scene(g)
    assert _error(info) == f"{g}: environment[0].size: got [1, 1]; expected exactly 3 items"


def test_scene_api_checks_its_environment(tmp_path):
    _, f = _scene(tmp_path, "")
    scene = dataclasses.replace(load_scene(f), source=None, environment=[{"name": "ball", "shape": "sphere",
                                                                          "radius": 0.1}])
    assert isinstance(scene.environment, tuple) and scene.environment[0].size == (0.1,)
    with pytest.raises(UsageError, match=r"^environment\[0\].name: duplicate obstacle name 'table'"):
        dataclasses.replace(scene, environment=[Obstacle("table", "plane", ())])


def test_api_forms(tmp_path):
    mesh = _mesh(tmp_path / "m")
    mappings = [{"name": "table", "shape": "plane"},
                {"name": "shelf", "shape": "box", "size": [0.4, 0.8, 0.02], "pose": {"xyz": [0.6, 0, 0.5]}},
                {"name": "bin", "shape": "mesh", "file": "m/bin.stl"}]
    env = load_environment(mappings, base_dir=tmp_path)
    assert [o.name for o in env] == ["table", "shelf", "bin"] and env[2].mesh == mesh
    again = load_environment(list(env))
    assert again == env and all(a is b for a, b in zip(again, env, strict=True))
    mixed = load_environment((env[0], {"name": "ball", "shape": "sphere", "radius": 0.2}))
    assert [o.shape for o in mixed] == ["plane", "sphere"]
    with pytest.raises(UsageError) as info:
        load_environment([*mappings[:2], {"name": "ball", "shape": "sphere", "radius": -1}], base_dir=tmp_path)
    assert _error(info) == "environment[2].radius: got -1; expected a number > 0"
    with pytest.raises(UsageError, match=r"^environment\[1\].name: duplicate obstacle name 'table'"):
        load_environment([env[0], env[0]])
    with pytest.raises(UsageError, match=r"^my planner: environment\[0\].shape: got 'cone'"):
        load_environment([{"name": "c", "shape": "cone"}], where="my planner")
    with pytest.raises(InputFileError, match=r"^/x/t.yaml: environment\[0\].shape: got 'cone'"):
        load_environment([{"name": "c", "shape": "cone"}], where=Path("/x/t.yaml"))  # read from that file
    with pytest.raises(UsageError, match="got int; expected an environment YAML path, a list of obstacle mappings"):
        load_environment(3)  # type: ignore[arg-type]


def test_obstacle_checks_its_values(tmp_path):
    mesh = _mesh(tmp_path)
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    assert Obstacle("b", "box", [1, 2, 3], T).pose.translation.tolist() == [1.0, 2.0, 3.0]  # 4x4, list size
    assert Obstacle("s", "sphere", 0.5, [0, 0, 1]).size == (0.5,)
    assert Obstacle("m", "mesh", (2,), mesh=str(mesh)).mesh == mesh
    se3 = pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([0.1, 0.0, 0.0]))
    ob = Obstacle("c", "cylinder", (0.1, 1.0), se3)
    se3.translation = np.array([9.0, 9.0, 9.0])
    assert ob.pose.translation.tolist() == [0.1, 0.0, 0.0]  # a copy
    assert hash(ob) == hash(Obstacle("c", "cylinder", (0.1, 1.0), ob.pose))
    bad = [(("", "plane", ()), "name: got ''; expected a non-empty name"),
           (("c", "cone", ()), "shape: got 'cone'; expected one of box, cylinder, sphere, plane, mesh"),
           (("b", "box", (1, 2)), "size: got (1, 2); expected (a, b, c): 3 edge lengths in m"),
           (("b", "box", (1, 2, -3)), "size: got (1, 2, -3); expected (a, b, c)"),
           (("b", "box", (1, 2, float("nan"))), "size: got (1, 2, nan)"),
           (("s", "sphere", (True,)), "size: got (True,); expected (radius,) in m"),
           (("p", "plane", (1.0,)), "size: got (1.0,); expected (): a half-space has no size"),
           (("c", "cylinder", "ab"), "size: got 'ab'; expected (radius, length) in m"),
           (("p", "plane", (), np.diag([1.0, 1.0, -1.0, 1.0])), "pose: expected a rotation matrix"),
           (("p", "plane", (), "x"), "pose: "),
           (("m", "mesh", (1.0,)), "mesh: got None; expected the path of an existing mesh file"),
           (("m", "mesh", (1.0,), pin.SE3.Identity(), tmp_path / "no.stl"), "mesh: mesh file"),
           (("p", "plane", (), pin.SE3.Identity(), mesh), "mesh: got")]
    for args, needle in bad:
        with pytest.raises(UsageError) as info:
            Obstacle(*args)
        assert needle in _error(info), (args, _error(info))


def test_tasks_take_an_environment_from_the_api():
    task = load_task(TASK)
    moved = dataclasses.replace(task, environment=[{"name": "floor", "shape": "plane"}])
    assert isinstance(moved.environment, tuple) and moved.environment[0].name == "floor"
    with pytest.raises(InputFileError, match=r"paper_line.yaml: environment\[1\].name: duplicate obstacle name"):
        dataclasses.replace(task, environment=[Obstacle("f", "plane", ()), Obstacle("f", "plane", ())])
    samples = mag.Task.from_samples(np.linspace(0, 1, 5), np.tile(np.eye(4), (5, 1, 1)), gravity=[0, 0, -9.81])
    assert samples.environment == ()
    assert dataclasses.replace(samples, environment=[Obstacle("f", "plane", ())]).environment[0].shape == "plane"
    with pytest.raises(UsageError, match=r"^environment\[0\].size"):
        dataclasses.replace(samples, environment=[{"name": "b", "shape": "box", "size": [1, 1]}])


def test_merge_environments():
    a, b = Obstacle("a", "plane", ()), Obstacle("b", "sphere", (1.0,))
    assert merge_environments((a,), (b,), None) == (a, b)
    with pytest.raises(UsageError, match=r"^environment\[0\].name: duplicate obstacle name 'a' \(also in the task's"):
        merge_environments((a,), (a,), None)


def test_json_schema_accepts_both_file_forms(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    js = json.loads((ROOT / "docs" / "schemas" / "environment.schema.json").read_text())
    entries = [{"name": "table", "shape": "plane"}, {"name": "b", "shape": "box", "size": [1, 1, 1],
                                                      "pose": {"xyz": [0, 0, 1]}}]
    jsonschema.validate({"environment": entries}, js)
    jsonschema.validate(entries, js)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate([{"name": "b", "shape": "box"}], js)
    task = json.loads((ROOT / "docs" / "schemas" / "task.schema.json").read_text())
    assert "environment" in task["properties"] and "environment" in schemas.SceneSchema.model_fields
    tables = schemas.reference_tables()
    for shape in ("box", "cylinder", "sphere", "plane", "mesh"):
        assert f"#### environment (`shape: {shape}`)" in tables


def test_a_concave_mesh_obstacle_says_its_hull_is_the_shape(tmp_path):
    """A mesh obstacle collides as its convex hull: two posts in one STL are one solid block between them. The
    collision model says so in a note (the volumes: trimesh's of the mesh and of its hull, here); a box mesh, its
    own hull, gets none."""
    import trimesh

    from mag.feasibility.path_check import path_collisions
    from mag.inputs.environment import Obstacle

    posts = trimesh.util.concatenate([trimesh.creation.box([0.05, 0.05, 0.6]).apply_translation([0, y, 0.3])
                                      for y in (-0.6, 0.6)])
    posts.export(tmp_path / "posts.stl")
    trimesh.creation.box([0.1, 0.2, 0.3]).export(tmp_path / "cube.stl")
    assert posts.convex_hull.volume > 10 * posts.volume
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    model = path_collisions(robot, box, [Obstacle(name="posts", shape="mesh", size=(1.0,), mesh=tmp_path / "posts.stl",
                                                  pose=pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.0])))])
    hull = [n for n in model.notes if "obstacle posts" in n]
    assert len(hull) == 1 and "the convex hull of mesh posts.stl" in hull[0], model.notes
    assert f"{posts.convex_hull.volume:.3g}" in hull[0] and "the hull is the collision shape" in hull[0]
    cube = path_collisions(robot, box, [Obstacle(name="cube", shape="mesh", size=(1.0,), mesh=tmp_path / "cube.stl",
                                                 pose=pin.SE3(np.eye(3), np.array([0.5, 0.5, 0.5])))])
    assert not [n for n in cube.notes if "obstacle cube" in n], cube.notes


def test_api_obstacle_mappings_take_arrays_tuples_and_transforms():
    """A planner's mapping may give numpy arrays, numpy numbers and tuples where YAML gives lists, and a pose as a
    pin.SE3 or a 4 x 4 transform: the same obstacles as the plain mappings; a transform that is not rigid is the
    entry's pose error."""
    from mag.inputs.environment import load_environment

    M = np.eye(4)
    M[:3, 3] = [0.5, 0.2, 0.3]
    plain = load_environment([{"name": "b", "shape": "box", "size": [0.1, 0.2, 0.3], "pose": {"xyz": [0.5, 0.2, 0.3]}},
                              {"name": "s", "shape": "sphere", "radius": 0.1, "pose": {"xyz": [0.5, 0.2, 0.3]}}])
    for box_pose, sphere_pose in (({"xyz": (0.5, 0.2, 0.3)}, pin.SE3(M)), ({"xyz": np.array([0.5, 0.2, 0.3])}, M)):
        given = load_environment([{"name": "b", "shape": "box", "size": np.array([0.1, 0.2, 0.3]), "pose": box_pose},
                                  {"name": "s", "shape": "sphere", "radius": np.float64(0.1), "pose": sphere_pose}])
        assert given == plain
    bad = M.copy()
    bad[:3, :3] = 0.0
    with pytest.raises(UsageError, match=r"environment\[0\]\.pose: expected a rotation matrix"):
        load_environment([{"name": "s", "shape": "sphere", "radius": 0.1, "pose": bad}])
