"""Every bad API call and every valid-looking input is a MagError naming what is wrong (issue 22, "Errors"):
where a built-in exception is documented, the MagError is also that built-in."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT
from strict_helpers import run_main

import mag
from mag.exceptions import IndexUsageError, InputFileError, MagError, NoFeasibleError, TaskError, UsageError
from mag.inputs.robot import IKKind, RobotOptions
from mag.inputs.trajectory import read_trajectory_csv

URDF = ROOT / "robots" / "planar_3r.urdf"
I3 = np.diag([1.0, 1.0, 1.5])


@pytest.fixture(scope="module")
def ev(arm, objects, paper_task):
    return mag.evaluate(arm, objects["rectangle"], dataclasses.replace(paper_task, samples=11))


# ------------------------------------------------------------------------------------ objects
@pytest.mark.parametrize("outline,needle", [
    (np.zeros((0, 2)), "outline: got []; expected at least 3 finite [x, y] vertices in m"),
    ([], "outline: got []; expected at least 3 finite [x, y] vertices in m"),
    ([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]], "outline: got [0.0 0.0 1.0 nan 0.0 1.0]; expected at least 3 finite"),
    ([[0.0, 0.0], [1.0, 0.0]], "expected at least 3 finite [x, y] vertices"),
    ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], "outline: degenerate polygon (zero area); expected a simple polygon"),
    ("abc", "expected at least 3 finite [x, y] vertices in m"),
])
def test_bad_outlines_are_input_errors(outline, needle):
    """An empty, NaN, two-vertex, flat or non-numeric outline is refused (it was stored as given before)."""
    with pytest.raises(InputFileError) as info:
        mag.GraspObject(name="plate", mass=1.0, inertia=I3, outline=outline)
    assert str(info.value).startswith("plate: ") and needle in str(info.value)


def test_a_good_outline_is_kept_read_only():
    """A list of vertices becomes a read-only (N, 2) float array."""
    obj = mag.GraspObject(name="plate", mass=1.0, inertia=I3, outline=[[-1, -1], [1, -1], [1, 1], [-1, 1]])
    assert obj.outline is not None and obj.outline.shape == (4, 2) and not obj.outline.flags.writeable


# ------------------------------------------------------------------------------------ evaluate and results
def test_progress_must_be_callable(arm, objects, paper_task):
    """A progress that is not a function is a UsageError before any work (a TypeError mid-run before)."""
    with pytest.raises(UsageError, match=r"^progress: got int '5'; expected a function progress\(done, total\)"):
        mag.evaluate(arm, objects["rectangle"], paper_task, progress=5)


def test_rows_out_of_range_are_index_usage_errors(ev):
    """ev.row / ev.grasp out of range: a MagError that is also an IndexError; negative rows count from the end."""
    n = len(ev)
    for call in (ev.row, ev.grasp, ev.joint_series):
        with pytest.raises(IndexUsageError) as info:
            call(n)
        assert isinstance(info.value, IndexError) and isinstance(info.value, UsageError)
        assert str(info.value) == f"i: row {n} out of range; expected -{n} <= i < {n} ({n} rows)"
    with pytest.raises(IndexUsageError, match="expected an integer row index"):
        ev.row(1.5)
    with pytest.raises(IndexUsageError, match="rows .* out of range"):
        ev.joint_rows([0, n])
    assert (ev.row(-1)["id"], ev.row(-1)["branch"]) == (ev.row(n - 1)["id"], ev.row(n - 1)["branch"])


def test_best_of_nothing_feasible_is_a_mag_error_and_a_value_error(ev):
    """filter(...).best() with nothing feasible: NoFeasibleError, both a MagError (TaskError) and the
    documented ValueError, so `except ValueError` keeps working."""
    empty = ev.filter(feasible=False)
    for call in (empty.best, empty.best_index):
        with pytest.raises(NoFeasibleError) as info:
            call()
        assert isinstance(info.value, ValueError) and isinstance(info.value, TaskError)
        assert str(info.value).startswith(f"best: no feasible row of {len(empty)}; expected a result with at least")
    try:
        empty.best()
    except ValueError as exc:
        assert isinstance(exc, MagError)


@pytest.mark.parametrize("kwargs,needle", [
    ({"branch": 3}, "branch: got 3; expected a branch name (str)"),
    ({"feasible": "yes"}, "feasible: got 'yes'; expected True or False"),
    ({"min_mag": "0.5"}, "min_mag: got '0.5'; expected a number"),
    ({"min_mag": float("nan")}, "min_mag: got nan"),
    ({"ids": 5}, "ids: got 5; expected a list of candidate ids (integers)"),
    ({"ids": ["a"]}, "ids: got ['a']"),
])
def test_filter_conditions_are_checked(ev, kwargs, needle):
    """A condition of the wrong type is a UsageError (it matched nothing, or raised from numpy, before)."""
    with pytest.raises(UsageError) as info:
        ev.filter(**kwargs)
    assert str(info.value) == needle or str(info.value).startswith(needle)


def test_filter_ids_take_any_iterable(ev):
    """ids may be a generator (read once)."""
    some = sorted(set(ev.ids.tolist()))[:2]
    assert set(ev.filter(ids=(i for i in some)).ids.tolist()) == set(some)


# ------------------------------------------------------------------------------------ robot options
@pytest.mark.parametrize("kwargs,needle", [
    ({"armature": "abc"}, "armature: got 'abc'; expected a finite armature >= 0 in kg m^2"),
    ({"armature": [0.1, -1.0, 0.1]}, "armature: got [0.1, -1.0, 0.1]"),
    ({"armature": float("inf")}, "armature: got inf"),
    ({"armature": []}, "armature: got []"),
    ({"ee_frame": 123}, "ee_frame: got 123; expected a frame name (str)"),
    ({"locked_joints": {"joint1": float("nan")}}, "locked_joints.joint1: got 'joint1': nan; expected a joint name"),
    ({"locked_joints": [("joint1", 0.0)]}, "locked_joints: got list; expected a mapping joint name -> value"),
    ({"task_space": "3d"}, "task_space: got '3d'; expected one of 'planar', 'spatial'"),
    ({"ik": "magic"}, "ik: got 'magic'; expected one of 'auto', 'analytic_3r', 'eaik', 'numerical'"),
    ({"mount": "wall"}, "mount: got 'wall'; expected 'plane' or 'none'"),
])
def test_bad_robot_options_are_usage_errors(kwargs, needle):
    """RobotOptions checks its fields (armature='abc' was a ValueError, ee_frame=123 a Pinocchio ArgumentError
    at load_robot, a NaN lock was accepted)."""
    with pytest.raises(UsageError) as info:
        mag.load_robot(URDF, RobotOptions(**kwargs))
    assert needle in str(info.value) and str(info.value).startswith(needle.split(":")[0])


def test_good_robot_options_are_normalised():
    """Lists become tuples of floats, text choices their enums; the loaded arm takes them."""
    opts = RobotOptions(armature=[1, 2, 3], locked_joints={"joint1": np.float64(0.5)}, task_space="planar",
                        ik="numerical")
    assert opts.armature == (1.0, 2.0, 3.0) and opts.locked_joints == {"joint1": 0.5}
    assert opts.task_space is mag.TaskSpace.PLANAR and opts.ik is IKKind.NUMERICAL
    assert RobotOptions(armature=np.float64(0.25)).armature == 0.25
    robot = mag.load_robot(URDF, RobotOptions(armature=0.5))
    assert np.allclose(robot.model.armature, 0.5)


def test_an_armature_of_the_wrong_size_names_where_it_came_from(tmp_path):
    """A wrong-sized armature from the caller (--armature, RobotOptions) is blamed on the option, not on a sidecar
    the arm may not even have (the UR5's was named, a file that does not exist); one from a sidecar names it."""
    with pytest.raises(MagError) as info:
        mag.load_robot("ur5", RobotOptions(armature=(1.0, 2.0)))
    assert str(info.value).startswith("--armature / armature option: 2 values; expected 1 or 6")
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(URDF.read_text())
    (tmp_path / "arm.yaml").write_text("armature: [0.1, 0.2]\n")
    with pytest.raises(MagError) as info:
        mag.load_robot(urdf)
    assert str(info.value).startswith(f"{tmp_path / 'arm.yaml'}: armature: 2 values; expected 1 or 3")


# ------------------------------------------------------------------------------------ tasks
@pytest.mark.parametrize("gravity", ["abc", ["a", "b", "c"], 1j, None])
def test_text_gravity_in_from_samples_is_a_usage_error(gravity):
    """String gravity in Task.from_samples was a bare ValueError (task.py's np.asarray)."""
    poses = np.tile(np.eye(4), (5, 1, 1))
    with pytest.raises(UsageError, match=r"^samples: gravity: got .*; expected \(3,\) finite gravity in m/s\^2"):
        mag.Task.from_samples(np.linspace(0, 1, 5), poses, gravity=gravity)


def test_two_samples_of_a_moving_line_are_refused_naming_samples(tmp_path, paper_task):
    """samples: 2 was refused as "no (candidate, branch) pair is feasible": both samples of a line are at rest
    (quintic timing), so it says nothing of the motion; now the message is about samples. A still task of 2
    samples stays valid."""
    f = tmp_path / "two.yaml"
    f.write_text((ROOT / "tasks" / "paper_line.yaml").read_text().replace("samples: 101", "samples: 2"))
    r = run_main("evaluate", "--object", "rectangle", "--task", str(f))
    assert r.code == 1
    assert r.error_line() == (f"error: {f}: samples: got 2, the start and the end, where a line task is at rest "
                              "(quintic timing); expected at least 3 samples for a task that moves (K uniform "
                              "samples on [0, T], both ends included)")
    still = dataclasses.replace(paper_task, p1=paper_task.p0, samples=2)
    assert still.samples == 2
    with pytest.raises(InputFileError, match="samples: got 2"):
        dataclasses.replace(paper_task, samples=2)
    assert dataclasses.replace(paper_task, samples=3).samples == 3


# ------------------------------------------------------------------------------------ CSV files
def test_a_candidate_row_of_empty_fields_is_refused(tmp_path):
    """`,` (or `0.1,`) between candidate rows names the file, line and column (it was skipped silently)."""
    for row, column in ((",", "rx"), ("0.1,", "ry"), (" , ", "rx")):
        f = tmp_path / "c.csv"
        f.write_text(f"rx,ry\n0.0,0.0\n{row}\n0.3,0.1\n")
        with pytest.raises(InputFileError) as info:
            mag.read_candidates_csv(f)
        assert str(info.value) == f"{f}: line 3, column {column}: empty; expected a number"
    f.write_text("rx,ry\n0.0,0.0\n\n   \n0.3,0.1\n")  # blank lines stay skipped
    assert len(mag.read_candidates_csv(f)) == 2


def test_a_utf8_bom_is_accepted_in_csv_files(tmp_path):
    """Spreadsheets write a byte-order mark: candidates and trajectory CSVs with one read as without."""
    c = tmp_path / "c.csv"
    c.write_bytes(b"\xef\xbb\xbfrx,ry\n0.0,0.0\n0.3,0.1\n")
    assert [cand.r_p.tolist() for cand in mag.read_candidates_csv(c)] == [[0.0, 0.0, 0.0], [0.3, 0.1, 0.0]]
    rows = "".join(f"{0.1 * k},{0.3 + 0.01 * k},0,0,0,0,0,1\n" for k in range(5))
    t = tmp_path / "t.csv"
    t.write_bytes(b"\xef\xbb\xbf" + ("t,x,y,z,qx,qy,qz,qw\n" + rows).encode())
    assert mag.load_task(t).samples == 5


def test_a_trajectory_row_of_empty_fields_is_refused(tmp_path):
    """The trajectory CSV reader refuses a row of empty fields too, with its real line number."""
    t = tmp_path / "t.csv"
    t.write_text("t,x,y,z,qx,qy,qz,qw\n\n0,0,0,0,0,0,0,1\n,,,,,,,\n")
    with pytest.raises(InputFileError) as info:
        read_trajectory_csv(t)
    assert str(info.value) == f"{t}: line 4, column t: empty; expected a number"


# ------------------------------------------------------------------------------------ scenes
def _scene(tmp_path, text: str):
    f = tmp_path / "scene.yaml"
    f.write_text(text.replace("../", f"{ROOT}/"))
    return f


def test_a_planar_arm_rolled_out_of_its_plane_names_the_scene_and_arm(tmp_path):
    """The error named the URDF (field base) from deep in the IK; now the scene file, the arm entry and its name."""
    text = (ROOT / "scenes" / "two_3r_bar.yaml").read_text()
    text = text.replace("base: {xyz: [1.5, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}", "base: {xyz: [1.5, 0.0, 0.0], "
                        "rpy: [0.5, 0.0, 0.0]}")
    f = _scene(tmp_path, text)
    r = run_main("evaluate", "--scene", str(f))
    assert r.code == 1
    assert r.error_line() == (f"error: {f}: arms[1].base: arm 'right' (planar_3r): the base turns the arm's plane "
                              "out of the world x-y plane; expected a base rotated about z (or flipped, z down)")


def test_a_scene_whose_task_is_a_csv_names_the_csv(tmp_path, paper_task):
    """A trajectory CSV is spatial: a planar arm cannot follow it, and the error names the CSV and says how to
    make it planar (it named only the scene before)."""
    path = paper_task.at_times(np.linspace(0.0, 2.0, 11))
    lines = ["t,x,y,z,qx,qy,qz,qw"]
    for k in range(11):
        quaternion = [0.0, 0.0, np.sin(np.pi / 36), np.cos(np.pi / 36)]  # 10 deg about +z, as the task
        lines.append(",".join(str(v) for v in [path.t[k], *path.p[k], *quaternion]))
    csv = tmp_path / "path.csv"
    csv.write_text("\n".join(lines) + "\n")
    text = (ROOT / "scenes" / "two_3r_bar.yaml").read_text().replace("../tasks/paper_line.yaml", str(csv))
    f = _scene(tmp_path, text)
    with pytest.raises(TaskError) as info:
        mag.load_scene(f)
    assert str(info.value) == (f"{f}: arms[0]: arm 'left' (planar_3r) has 3 joints but the task {csv} is spatial "
                               "(a trajectory file without a space is spatial; use a task YAML with trajectory: and "
                               "space: planar), with 6 task-space rows; expected an arm with at least 6 joints")
    planar = tmp_path / "planar.yaml"
    planar.write_text(f"name: p\nspace: planar\ngravity: [0, -9.81, 0]\ntrajectory: {csv}\n")
    ok = mag.load_scene(_scene(tmp_path, text.replace(str(csv), str(planar))))
    assert ok.task.space is mag.TaskSpace.PLANAR  # the same CSV through a planar task YAML loads
