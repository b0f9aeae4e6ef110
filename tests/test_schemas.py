"""Strict inputs: one schema per file kind, unknown keys with suggestions, physical ranges, URDF checks."""

from __future__ import annotations

import json
import shutil
import time

import numpy as np
import pytest
from conftest import ROOT
from strict_helpers import run_main

import mag
from mag.exceptions import InputFileError, MagError, ModelError
from mag.inputs import schemas
from mag.inputs._yaml import load_yaml_mapping
from mag.inputs.robot import RobotOptions, load_robot

RECT = ROOT / "objects" / "rectangle.yaml"
TASK = ROOT / "tasks" / "paper_line.yaml"
URDF = ROOT / "robots" / "planar_3r.urdf"


def _edited(tmp_path, src, old, new, name=None):
    text = src.read_text()
    assert old in text, old
    f = tmp_path / (name or src.name)
    f.write_text(text.replace(old, new, 1))
    return f


def test_misspelled_task_key_is_an_error_with_a_suggestion(tmp_path):
    """`rpy_degs:` instead of `rpy_deg:` used to be ignored (the 10 deg turn silently lost)."""
    f = _edited(tmp_path, TASK, "rpy_deg: [0.0, 0.0, 10.0]  # roll", "rpy_degs: [0.0, 0.0, 10.0]  # roll")
    r = run_main("evaluate", "--object", str(RECT), "--task", str(f))
    assert r.code == 1
    assert r.error_line() == (f"error: {f}: start: unknown key 'rpy_degs'; did you mean 'rpy_deg'? "
                              "(expected one of: matrix, position, quaternion, rpy, rpy_deg, xyz)")


def test_misspelled_object_key(tmp_path):
    f = _edited(tmp_path, RECT, "inertia:", "inertiaa:")
    with pytest.raises(InputFileError, match="unknown key 'inertiaa'; did you mean 'inertia'"):
        mag.load_object(f)


@pytest.mark.parametrize("src,old,new,needle", [
    (RECT, "mass: 22.27", "mass: 1e308", "mass: got 1e+308; expected a number <= 10000"),
    (RECT, "mass: 22.27", "mass: .nan", "mass: got nan; expected a finite number"),
    (RECT, "mass: 22.27", "mass: true", "mass: got True; expected a number"),
    (RECT, "mass: 22.27", "mass: '22.27'", "mass: got '22.27'; expected a number"),
    (RECT, "[-0.625, -0.25], [0.625, -0.25], [0.625, 0.25], [-0.625, 0.25]",
     "[0, 0], [4, 0], [4, 2], [1, -1], [0, 2]",
     "outline: edges 0 and 2 intersect; expected a simple (non-self-intersecting) polygon"),
    (RECT, "[-0.625, -0.25], [0.625, -0.25], [0.625, 0.25], [-0.625, 0.25]", "[0, 0], [1, 0], [2, 0]",
     "expected a simple polygon with a positive area"),
    (RECT, "[-0.625, -0.25], [0.625, -0.25], [0.625, 0.25], [-0.625, 0.25]",
     "[-500, -0.25], [500, -0.25], [500, 0.25], [-500, 0.25]", "outline[0][0]: got -500; expected a number >= -10"),
    (TASK, "duration: 2.0", "duration: 1e-300", "duration: got 1e-300; expected a number >= 0.001"),
    (TASK, "samples: 101", "samples: 10000000", "samples: got 10000000; expected a number <= 100000"),
    (TASK, "samples: 101", "samples: 5.5", "samples: got 5.5; expected an integer"),
    (TASK, "gravity: [0.0, -9.81, 0.0]", "gravity: [0.0, .inf, 0.0]", "gravity[1]: got inf; expected a finite"),
    (TASK, "gravity: [0.0, -9.81, 0.0]", "gravity: [0.0, -9.81]", "got [0.0, -9.81]; expected exactly 3 items"),
    (TASK, "gravity: [0.0, -9.81, 0.0]", "gravity: [0.0, -9.81, 0.0, 1.0]", "expected exactly 3 items"),
    (TASK, "rpy_deg: [0.0, 0.0, 10.0]  # roll-pitch-yaw of the object frame [deg]", "quaternion: [0, 0, 1]",
     "start.quaternion: got [0, 0, 1]; expected exactly 4 items"),
    (TASK, "rpy_deg: [0.0, 0.0, 10.0]  # roll-pitch-yaw of the object frame [deg]",
     "rpy_deg: [0.0, 0.0, 10.0]\n  quaternion: [0, 0, 0, 1]",
     "both rpy_deg and quaternion given"),
])
def test_ranges_and_shapes(tmp_path, src, old, new, needle):
    f = _edited(tmp_path, src, old, new)
    with pytest.raises(InputFileError) as info:
        (mag.load_object if src == RECT else mag.load_task)(f)
    assert needle in str(info.value) and str(info.value).startswith(str(f))


def test_bundled_files_pass_their_schemas():
    for f in sorted((ROOT / "objects").glob("*.yaml")):
        mag.load_object(f)
    for f in sorted((ROOT / "tasks").glob("*.yaml")):
        mag.load_task(f)
    for f in sorted((ROOT / "scenes").glob("*.yaml")):
        schemas.validate("scene", load_yaml_mapping(f), f)


def test_segments_cross_against_hand_checked_polygons():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    l_shape = np.array([[0, 0], [1.5, 0], [1.5, 0.3], [0.3, 0.3], [0.3, 0.9], [0, 0.9]])
    bowtie = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], dtype=float)  # edges 0 and 2 cross at (0.5, 0.5)
    touching = np.array([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]], dtype=float)  # vertex 3 lies on edge 0
    assert schemas.segments_cross(square) is None
    assert schemas.segments_cross(l_shape) is None
    assert schemas.segments_cross(bowtie) == (0, 2)
    assert schemas.segments_cross(touching) == (0, 2)


@pytest.mark.parametrize("body,needle", [
    ("max_tuples: 0\n", "max_tuples: got 0; expected a number >= 1"),
    ("max_tuples: -5\n", "max_tuples: got -5; expected a number >= 1"),
    ("lc: 0\n", "lc: got 0; expected a number > 0"),
    ("min_distance: -1\n", "min_distance: got -1; expected a number >= 0"),
    ("candidates: {pitch: -1}\n", "candidates.pitch: got -1; expected a number >= 0.001"),
    ("candidates: {pich: 0.1}\n", "candidates: unknown key 'pich'; did you mean 'pitch'?"),
    ("weights: [0.5, 0.5, x]\n", "weights[2]: got 'x'; expected a number"),
])
def test_bad_scene_values_name_the_file(tmp_path, body, needle):
    for name in ("objects", "tasks", "robots"):
        shutil.copytree(ROOT / name, tmp_path / name)
    (tmp_path / "scenes").mkdir()
    f = tmp_path / "scenes" / "s.yaml"
    text = (ROOT / "scenes" / "two_3r_bar.yaml").read_text()
    text = text.replace("candidates: {pitch: 0.1}", "").replace("weights: default", "")
    f.write_text(text + body)
    with pytest.raises(InputFileError) as info:
        mag.load_scene(f)
    assert str(info.value).startswith(str(f)) and needle in str(info.value)


def test_sidecar_unknown_key_suggests(tmp_path):
    shutil.copy(URDF, tmp_path / "arm.urdf")
    sidecar = (ROOT / "robots" / "planar_3r.yaml").read_text()
    (tmp_path / "arm.yaml").write_text(sidecar.replace("ee_frame:", "ee_fram:"))
    with pytest.raises(InputFileError, match="unknown key 'ee_fram'; did you mean 'ee_frame'"):
        load_robot(tmp_path / "arm.urdf")


def test_candidates_csv_rows_numbered_as_in_the_file_and_ranges(tmp_path):
    f = tmp_path / "c.csv"
    f.write_text("rx,ry\n0.1,0.0\n\n\n0.2,nan\n")
    with pytest.raises(InputFileError, match=r"line 5: got \['0.2', 'nan'\]; expected finite numbers"):
        mag.read_candidates_csv(f)
    f.write_text("rx,ry\n0.1,0.0\n50,0\n")
    with pytest.raises(InputFileError, match="line 3, column rx: got 50.0; expected a number <= 10"):
        mag.read_candidates_csv(f)


def test_non_utf8_inputs_are_one_line_errors(tmp_path):
    f = tmp_path / "c.csv"
    f.write_bytes("rx,ry\n0.1,0.0\n0.2,0.\xe9\n".encode("latin-1"))
    r = run_main("evaluate", "--object", str(RECT), "--candidates", str(f))
    assert r.code == 1 and "not UTF-8 text" in r.error_line()
    g = tmp_path / "o.yaml"
    g.write_bytes(RECT.read_bytes().replace(b"rectangle", "r\xe9ctangle".encode("latin-1")))
    r = run_main("evaluate", "--object", str(g))
    assert r.code == 1 and "not UTF-8 text" in r.error_line()


def test_yaml_alias_bomb_is_refused_quickly(tmp_path):
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, cur in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]")
    f = tmp_path / "bomb.yaml"
    f.write_text("\n".join(lines) + "\n")
    t0 = time.perf_counter()
    with pytest.raises(InputFileError, match="more than 1000000 nodes once aliases are expanded"):
        mag.load_object(f)
    assert time.perf_counter() - t0 < 2.0


def test_yaml_duplicate_keys_are_refused(tmp_path):
    f = _edited(tmp_path, RECT, "mass: 22.27", "mass: 22.27\nmass: 2.0")
    with pytest.raises(InputFileError, match="duplicate key 'mass'"):
        mag.load_object(f)


def _urdf(tmp_path, old, new):
    text = URDF.read_text()
    assert old in text
    f = tmp_path / "arm.urdf"
    f.write_text(text.replace(old, new, 1))
    return f


def test_zero_joint_axis_is_a_model_error(tmp_path):
    f = _urdf(tmp_path, '<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>')
    with pytest.raises(ModelError, match="joint 'joint1': axis '0 0 0'; expected three finite numbers, not all zero"):
        load_robot(f)


def test_inverted_joint_limits_are_a_model_error(tmp_path):
    f = _urdf(tmp_path, 'lower="-6.283185307179586" upper="6.283185307179586"', 'lower="1.0" upper="-1.0"')
    r = run_main("evaluate", "--robot", str(f), "--object", str(RECT))
    assert r.code == 1
    assert "joint 'joint1': limits lower=1 > upper=-1; expected lower <= upper" in r.error_line()


def test_urdfdom_messages_do_not_reach_stderr(tmp_path, capfd):
    """A URDF that parses as XML but that urdfdom rejects: its C++ 'Error:' lines are folded into one line."""
    f = _urdf(tmp_path, '<parent link="link1"/>', '<parent link="no_such_link"/>')
    with pytest.raises(MagError) as info:
        load_robot(f)
    captured = capfd.readouterr()
    assert captured.err == "" and captured.out == ""
    assert "Pinocchio cannot build a model" in str(info.value)


def test_locked_joint_reduces_the_sidecar_armature():
    """`--lock joint1=0.5` on the paper arm: the sidecar's 3 armature values follow the 2 joints kept."""
    robot = load_robot(URDF, RobotOptions(locked_joints={"joint1": 0.5}))
    assert robot.nv == 2 and robot.joint_names == ["joint2", "joint3"]
    np.testing.assert_array_equal(robot.model.armature, [2.0, 2.0])
    r = run_main("evaluate", "--lock", "joint1=0.5", "--object", str(RECT))
    assert r.code == 1 and "planar_3r has 2 joints" in r.error_line()  # a real reason, not the armature


def test_task_waypoints_and_trajectory_shapes(tmp_path):
    """The task schema takes issue 11's path kinds (types and ranges here; the count of waypoints and
    their increasing times are the loader's, which names the waypoint)."""
    base = {"samples": 5, "gravity": [0, 0, -9.81]}
    wps = [{"t": 0, "position": [0, 0, 0]}, {"t": 1, "position": [0.1, 0, 0], "rpy_deg": [0, 0, 5]},
           {"t": 2, "position": [0.2, 0, 0], "quaternion": [0, 0, 0, 1]}, {"t": 3, "position": [0.3, 0, 0]}]
    ok = schemas.validate("task", {**base, "waypoints": wps}, "t")
    assert len(ok.waypoints) == 4
    schemas.validate("task", {"gravity": [0, 0, -9.81], "trajectory": "path.csv"}, "t")
    with pytest.raises(InputFileError, match=r"waypoints\[1\]: both rpy_deg and quaternion given"):
        schemas.validate("task", {**base, "waypoints": [wps[0], {**wps[1], "quaternion": [0, 0, 0, 1]}]}, "t")
    with pytest.raises(InputFileError, match=r"waypoints\[0\]: unknown key 'rpy'"):
        schemas.validate("task", {**base, "waypoints": [{**wps[0], "rpy": [0, 0, 0]}]}, "t")
    with pytest.raises(InputFileError, match="expected exactly one of start/end"):
        schemas.validate("task", {**base, "trajectory": "p.csv", "waypoints": wps}, "t")
    with pytest.raises(InputFileError, match="end given with waypoints or trajectory"):
        schemas.validate("task", {**base, "waypoints": wps, "end": {"position": [0, 0, 0]}}, "t")
    f = tmp_path / "t.yaml"
    f.write_text("gravity: [0, 0, -9.81]\nwaypoints:\n"
                 + "".join(f"  - {{t: {t}, position: [0, 0, 0]}}\n" for t in (0, 1, 1, 2)))
    with pytest.raises(InputFileError, match=r"waypoints.t\[2\]: time 1.0 after 1.0"):
        mag.load_task(f)


def test_json_schema_files_are_up_to_date():
    for kind, js in schemas.json_schemas().items():
        f = ROOT / "docs" / "schemas" / f"{kind}.schema.json"
        assert json.loads(f.read_text()) == js, f"{f} is stale: run python -m mag.inputs.schemas"


def test_readme_reference_tables_are_up_to_date():
    text = (ROOT / "docs" / "inputs.md").read_text()
    assert schemas.render_readme(text) == text, "docs/inputs.md tables are stale: run python -m mag.inputs.schemas"


@pytest.mark.parametrize("pose,needle", [
    ({"xyz": [0, 0, 0], "position": [0, 0, 0]}, "both xyz and position given; expected one position"),
    ({"rpy": [0, 0, 0], "rpy_deg": [0, 0, 0]}, "both rpy and rpy_deg given; expected one orientation"),
    ({"matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "xyz": [0, 0, 0]},
     "matrix given with other keys"),
    ({"quaternion": [0, 0, 0, 2]}, "norm 2; expected a unit quaternion"),
])
def test_sidecar_pose_forms(pose, needle):
    """Sidecar and scene poses take mag.inputs.pose.read_pose's forms (xyz/position, rpy/rpy_deg/quaternion, matrix)
    with one position and one orientation at most; EAIK is a valid ik."""
    schemas.validate("sidecar", {"tcp": {"xyz": [0, 0, 0.1], "rpy_deg": [0, 0, 90]}, "ik": "eaik"}, "s")
    with pytest.raises(InputFileError, match=needle):
        schemas.validate("sidecar", {"base": pose}, "s")


@pytest.mark.parametrize("kind,data,needle", [
    ("sidecar", {"tcp": [0, 0, 0.1]}, "tcp: got [0, 0, 0.1]; expected a pose mapping {xyz: [x, y, z], rpy: [r, p, y]}"),
    ("sidecar", {"base": 3}, "base: got 3; expected a pose mapping {xyz: [x, y, z], rpy: [r, p, y]}"),
    ("object", {"shape": "box", "size": [1, 1, 1], "mass": 1.0, "inertia": 5},
     "inertia: got 5; expected a mapping {ixx, iyy, izz[, ixy, ixz, iyz]} or a list"),
    ("scene", {"object": "o.yaml", "task": "t.yaml", "arms": [3]},
     "arms[0]: got 3; expected a mapping {robot[, name, base, tcp, ee_frame, locked_joints, mount, ik, grasp_rpy]}"),
    ("scene", {"object": "o.yaml", "task": "t.yaml", "arms": [{"robot": "ur5"}], "candidates": 5},
     "candidates: got 5; expected a string or a mapping with any of {pitch}"),
    ("task", {"gravity": [0, 0, -9.81], "waypoints": [1, 2, 3, 4]},
     "waypoints[0]: got 1; expected a mapping {t, position[, rpy_deg, quaternion]}"),
])
def test_nested_model_type_errors_name_the_expected_form(kind, data, needle):
    """Something else where a nested mapping belongs is reported with the form of that mapping (and of every
    alternative of a union), never pydantic's class name."""
    with pytest.raises(InputFileError) as info:
        schemas.validate(kind, data, "f.yaml")
    assert needle in str(info.value)
    assert "Schema" not in str(info.value) and "instance of" not in str(info.value)


def _x_default(model, key):
    return model.model_fields[key].json_schema_extra[schemas.DEFAULT_KEY]


def test_documented_sidecar_defaults_match_the_loader(tmp_path):
    """The defaults the sidecar schema documents (reference tables, JSON Schema) are what a URDF without a
    sidecar gets: task space spatial, ik auto resolving by its rule, no armature, base at the origin, no TCP,
    the tool frame by the ee_frame rule (a named robot: its own tool frame)."""
    from mag.inputs.robot import SIDECAR_FIELDS, IKKind, load_robot_by_name_or_path
    from mag.inputs.robot_library import NAMED_ROBOTS, resolve_named_robot
    from mag.physics.ik import choose_ik

    S = schemas.SidecarSchema
    assert tuple(S.model_fields) == SIDECAR_FIELDS
    shutil.copy(URDF, tmp_path / "arm.urdf")  # the paper's 3R without its sidecar
    arm = load_robot(tmp_path / "arm.urdf")
    shutil.copy(resolve_named_robot("panda")[0], tmp_path / "panda.urdf")
    panda = load_robot(tmp_path / "panda.urdf")
    two = load_robot(tmp_path / "arm.urdf", RobotOptions(locked_joints={"joint3": 0.0}))
    for robot in (arm, panda, two):
        assert _x_default(S, "task_space") == f"`{robot.task_space.value}`" == "`spatial`"
        assert _x_default(S, "ik").startswith(f"`{robot.ik.value}`: ")
        assert np.all(robot.model.armature == 0.0) and _x_default(S, "armature").startswith("`0.0`")
        assert robot.base_in_world.isIdentity() and _x_default(S, "base").startswith("identity")
        assert robot.ee_frame != "mag_tool" and _x_default(S, "tcp").startswith("none: the tool frame itself")
    rule = _x_default(S, "ik")
    assert [choose_ik(r).kind for r in (arm, panda, two)] == [IKKind.ANALYTIC_3R, IKKind.EAIK, IKKind.NUMERICAL]
    assert "analytic_3r for a planar 3R chain" in rule and "a 7R arm with one joint as redundancy parameter" in rule
    assert rule.endswith("else numerical (mag.physics.ik.choose_ik)")
    assert "the deepest frame fixed (through fixed joints only) to the last joint of the longest revolute chain" \
        in _x_default(S, "ee_frame")
    assert panda.ee_frame == "panda_hand_tcp" and arm.ee_frame == "ee"
    assert "fixed to panda_joint7, the end of the longest revolute chain" in panda.warnings[0]
    assert load_robot_by_name_or_path("ur5").ee_frame == NAMED_ROBOTS["ur5"].ee_frame
    assert "panda_finger_joint1" in " ".join(panda.warnings)  # off the chain: locked at neutral
    tables = schemas.reference_tables()
    for key in SIDECAR_FIELDS:
        assert f"| {_x_default(S, key)} |" in tables, key


def test_robots_readme_lists_every_sidecar_field_with_its_default():
    """robots/README.md's sidecar table has one row per field, its default as the schema documents it."""
    rows = {}
    for line in (ROOT / "robots" / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if len(cells) == 3 and cells[0].startswith("`") and cells[0].strip("`") in schemas.SidecarSchema.model_fields:
            rows[cells[0].strip("`")] = cells[2]
    assert list(rows) == list(schemas.SidecarSchema.model_fields)
    for key, default in rows.items():
        assert default == _x_default(schemas.SidecarSchema, key), key


def test_evaluate_help_names_candidate_columns_and_task_kinds():
    """--candidates names every header the CSV reader takes (orientation columns too); --task names the line
    and waypoints YAML, the trajectory CSV (its pose columns) and NPZ."""
    import mag.cli.commands
    from mag.inputs.candidates import HEADERS
    from mag.inputs.trajectory import CSV_ACCEL, CSV_POSE, CSV_TWIST

    text = mag.cli.commands.EV_CANDIDATES.help
    for header in HEADERS:
        tail = header[3:] if len(header) > 3 else header
        assert ",".join(tail) in text, header
    text = mag.cli.commands.EV_TASK.help
    for needle in ("line YAML", "waypoints YAML", "trajectory CSV", "NPZ", ",".join(CSV_POSE), ",".join(CSV_TWIST),
                   ",".join(CSV_ACCEL)):
        assert needle in text, needle
