"""The planner's interface: array candidates, names everywhere, Grasp records, DataFrame/JSON/Parquet output."""

from __future__ import annotations

import csv
import json
import sys

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, error_line, run_cli

import mag
from mag.exceptions import InputFileError, MagError, UsageError
from mag.inputs.candidates import as_candidates, grid_candidates, surface_candidates
from mag.results.evaluation import RESULT_COLUMNS

POINTS = np.array([[0.0, 0.0, 0.0], [0.3, 0.1, 0.0], [-0.4, -0.2, 0.0], [0.6, 0.25, 0.0]])


@pytest.fixture(scope="module")
def rect_points(arm, objects, paper_task):
    """The rectangle evaluated at four grasp points given as an (N, 3) array."""
    return mag.evaluate(arm, objects["rectangle"], paper_task, candidates=POINTS)


def test_point_array_equals_candidate_list(arm, objects, paper_task, rect_points):
    """(N, 3) points score as the same points given as Candidates, ids 1..N, the COM marked."""
    cands = [mag.Candidate(id=i + 1, r_p=p, is_com=not p.any()) for i, p in enumerate(POINTS)]
    ref = mag.evaluate(arm, objects["rectangle"], paper_task, candidates=cands)
    np.testing.assert_array_equal(rect_points.ids, ref.ids)
    np.testing.assert_array_equal(rect_points.MAG, ref.MAG)
    assert rect_points.is_com.tolist() == ref.is_com.tolist() == [True, True, False, False, False, False, False, False]


@pytest.mark.parametrize("form", ["matrices", "xyzw", "se3"])
def test_pose_forms_equal_the_points(arm, objects, paper_task, rect_points, form):
    """(N, 4, 4), (N, 7) and a list of pin.SE3 with identity rotations score as the bare points."""
    M = np.tile(np.eye(4), (len(POINTS), 1, 1))
    M[:, :3, 3] = POINTS
    cands = {"matrices": M, "xyzw": np.hstack([POINTS, np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))]),
             "se3": [pin.SE3(np.eye(3), p) for p in POINTS]}[form]
    ev = mag.evaluate(arm, objects["rectangle"], paper_task, candidates=cands)
    np.testing.assert_array_equal(ev.MAG, rect_points.MAG)
    np.testing.assert_array_equal(ev.ids, rect_points.ids)


def test_rotated_pose_candidates_keep_their_orientation(objects):
    """An (N, 7) pose keeps its quaternion as R_g; an (N, 4, 4) pose its rotation block."""
    q = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3))
    row = np.r_[0.1, 0.2, 0.3, q.coeffs()]
    (c,) = as_candidates(row[None], objects["bar"], spatial=True)
    np.testing.assert_allclose(c.R_g, q.toRotationMatrix(), atol=1e-15)
    np.testing.assert_array_equal(c.r_p, [0.1, 0.2, 0.3])
    assert c.id == 1 and not c.is_com


def test_points_on_solids_get_the_surface_orientation():
    """Bare points on a box or cylinder get the default surface candidates' approach frames."""
    for name in ("box", "cylinder"):
        obj = mag.load_object(name)
        ref = surface_candidates(obj)
        got = as_candidates(np.array([c.r_p for c in ref]), obj, spatial=True)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a.R_g, b.R_g, atol=1e-12)
        planar = as_candidates(np.array([c.r_p for c in ref[:3]]), obj, spatial=False)
        assert all(np.array_equal(c.R_g, np.eye(3)) for c in planar)
    grid = grid_candidates(mag.load_object("rectangle"))
    got = as_candidates(np.array([c.r_p for c in grid]), mag.load_object("rectangle"), spatial=True)
    assert all(np.array_equal(c.R_g, np.eye(3)) for c in got)


@pytest.mark.parametrize("cands, message", [
    (np.zeros((3, 2)), r"shape \(3, 2\); expected \(N, 3\) grasp points, \(N, 4, 4\) or \(N, 7\)"),
    (np.zeros((2, 4, 3)), r"shape \(2, 4, 3\)"),
    (np.zeros((0, 3)), "empty candidate list"),
    ([], "empty candidate list"),
    ([pin.SE3.Identity(), mag.Candidate(id=1, r_p=np.zeros(3))], "mixed types"),
    (np.array([[0.0, 0.0, np.nan]]), "non-finite grasp point"),
    (np.array([[0, 0, 0, 0, 0, 0, 2.0]]), r"candidates\[0\]: quaternion norm 2"),
    (b"rx,ry", "expected a list of Candidate"),  # a str is a CSV path (tests/test_candidates.py)
    # a roll on a planar task: it was the robot URDF's error ("the EE target's z axis is not ..."; a helper)
    (np.array([[0.1, 0.1, 0.0, np.sin(0.5), 0.0, 0.0, np.cos(0.5)]]), "candidate 1: .* tilts the tool z axis 57.3 deg"),
])
def test_bad_candidates_are_usage_errors(arm, objects, paper_task, cands, message):
    """Wrong shapes, mixed lists, NaNs and non-unit quaternions are one-line UsageErrors."""
    with pytest.raises(UsageError, match=message):
        mag.evaluate(arm, objects["rectangle"], paper_task, candidates=cands)


def test_names_paths_and_loaded_objects(arm, objects, paper_task):
    """load_robot/load_object/load_task/evaluate take bundled names, paths and loaded records alike."""
    assert mag.load_robot("planar_3r").name == "planar_3r" and mag.load_robot(arm) is arm
    panda = mag.load_robot("panda")
    assert panda.name == "panda" and panda.ee_frame == "panda_hand_tcp"
    assert mag.load_robot_by_name_or_path("panda").ee_frame == "panda_hand_tcp"
    rect = mag.load_object("rectangle")
    assert rect.name == objects["rectangle"].name and mag.load_object(rect) is rect
    np.testing.assert_array_equal(rect.inertia, objects["rectangle"].inertia)
    line = mag.load_task("paper_line")
    assert line.source == paper_task.source and mag.load_task(line) is line
    ev = mag.evaluate("planar_3r", "rectangle", "paper_line", candidates=POINTS[:1])
    ref = mag.evaluate(arm, objects["rectangle"], paper_task, candidates=POINTS[:1])
    np.testing.assert_array_equal(ev.MAG, ref.MAG)


def test_unknown_names_list_the_bundled_ones():
    """An unknown object or task name says which names exist; options with a loaded Robot are refused."""
    with pytest.raises(InputFileError, match="expected a path or one of: bar, box, cylinder, l_shape"):
        mag.load_object("rectangel")
    with pytest.raises(InputFileError, match="paper_line, spatial_line"):
        mag.load_task("paper_lin")
    with pytest.raises(UsageError, match="unknown robot 'pandaa'"):
        mag.load_robot("pandaa")
    with pytest.raises(UsageError, match="already loaded Robot"):
        mag.load_robot(mag.load_robot("planar_3r"), mag.RobotOptions(ee_frame="ee"))


def test_ranking_gives_grasps_best_first(paper_results):
    """ranking() is Grasp records by decreasing MAG; best() is the first; feasible_only=False appends the rest."""
    ev = paper_results["l_shape"]
    ranked = ev.ranking()
    assert all(isinstance(g, mag.Grasp) for g in ranked) and len(ranked) == int(ev.feasible.sum())
    mags = [g.MAG for g in ranked]
    assert mags == sorted(mags, reverse=True)
    best = ev.best()
    assert best.index == ev.best_index() == ranked[0].index and best.is_com
    assert len(ev.ranking(feasible_only=False)) == len(ev)
    i = best.index
    assert (best.candidate_id, best.branch, best.MAG, best.C) == (ev.ids[i], ev.branches[i], ev.MAG[i], ev.C[i])
    np.testing.assert_array_equal(best.tau, ev.tau[i])
    np.testing.assert_array_equal(best.t, ev.t)
    assert not best.q.flags.writeable


def _fk(robot, q):
    pin.framesForwardKinematics(robot.model, robot.data, q)
    return robot.data.oMf[robot.ee_frame_id]


def test_grasp_poses_match_forward_kinematics_on_the_3r(arm, rect_points):
    """ee_in_world = object pose at t0 * grasp_in_object = FK of q[0] to 1e-9; grasp_in_object is (R_g, r_p)."""
    for g in rect_points.ranking():
        np.testing.assert_array_equal(g.grasp_in_object.translation, POINTS[g.candidate_id - 1])
        M = _fk(arm, g.q[0])
        assert np.abs(M.homogeneous - g.ee_in_world.homogeneous).max() < 1e-9


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_grasp_poses_match_forward_kinematics_on_arms(name):
    """For the Panda and the UR5, ee_in_world equals Pinocchio's FK of q[0] to 1e-9 (two box grasps)."""
    box = mag.load_object("box")
    cands = surface_candidates(box)
    points = np.array([[c.r_p for c in cands if c.R_g[2, 2] < -0.99][0], cands[2].r_p])
    robot = mag.load_robot(name)
    ev = mag.evaluate(robot, box, "spatial_line", candidates=points)
    grasps = ev.ranking()
    assert grasps
    for g in grasps:
        M = _fk(robot, g.q[0])
        assert np.abs(M.homogeneous - g.ee_in_world.homogeneous).max() < 1e-9
        assert np.abs(g.grasp_in_object.rotation - ev.R_g[g.index]).max() == 0.0


def test_grasp_to_dict_is_plain_json(rect_points):
    """Grasp.to_dict() holds plain values: poses as position + quaternion, arrays as lists."""
    d = rect_points.best().to_dict()
    text = json.dumps(d)
    back = json.loads(text)
    assert back["candidate_id"] == rect_points.best().candidate_id
    assert len(back["q"]) == 101 and len(back["q"][0]) == 3
    np.testing.assert_allclose(back["ee_in_world"]["position"], rect_points.best().ee_in_world.translation)
    assert back["grasp_in_object"]["quaternion"] == [0.0, 0.0, 0.0, 1.0]


def test_row_and_csv_carry_the_same_fields(paper_results, tmp_path):
    """row() has exactly the CSV columns (quaternion and is_com included) with the same values."""
    ev = paper_results["rectangle"]
    ev.to_csv(tmp_path / "r.csv")
    rows = list(csv.DictReader((tmp_path / "r.csv").open()))
    assert tuple(rows[0]) == RESULT_COLUMNS
    for i, r in enumerate(rows):
        row = ev.row(i)
        assert tuple(row) == RESULT_COLUMNS
        for k, v in row.items():
            if isinstance(v, bool):
                assert r[k] == ("true" if v else "false")
            elif isinstance(v, float) and r[k] == "":
                assert not np.isfinite(v)  # NaN (no q_start, an infeasible pair) is written empty
            elif isinstance(v, float):
                assert abs(float(r[k]) - v) < 1e-12
            else:
                assert r[k] == str(v)


def test_dataframe_json_and_parquet_round_trips(paper_results, tmp_path):
    """to_dataframe() has the CSV columns; JSON and Parquet files read back to the same table."""
    pd = pytest.importorskip("pandas")
    ev = paper_results["bar"]
    df = ev.to_dataframe()
    assert tuple(df.columns) == RESULT_COLUMNS and len(df) == len(ev)
    np.testing.assert_array_equal(df["MAG"].to_numpy(), ev.MAG)
    assert df["is_com"].sum() == 2 and df["feasible"].dtype == bool
    ev.to_json(tmp_path / "r.json")
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["robot"] == "planar_3r" and doc["columns"] == list(RESULT_COLUMNS)
    assert doc["weights"] == [0.33, 0.33, 0.34]
    back = pd.DataFrame(doc["rows"], columns=doc["columns"])
    pd.testing.assert_frame_equal(back.astype(df.dtypes.to_dict()), df)
    ev.to_parquet(tmp_path / "r.parquet")
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "r.parquet"), df)


def test_json_keeps_infeasible_rows_with_null_indices(arm, objects, paper_task, tmp_path):
    """An unreachable grasp is a JSON row with its reason and null indices (no NaN tokens)."""
    ev = mag.evaluate(arm, objects["rectangle"], paper_task, candidates=np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]))
    ev.to_json(tmp_path / "r.json")
    rows = json.loads((tmp_path / "r.json").read_text())["rows"]
    bad = [r for r in rows if not r["feasible"]]
    assert bad and all(r["MAG"] is None and r["reason"] for r in bad)


def test_missing_pandas_is_a_clear_error(paper_results, monkeypatch):
    """Without pandas, to_dataframe() raises a MagError naming the extra."""
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(MagError, match=r"pip install -e '\.\[pandas\]' in mag's folder"):
        paper_results["rectangle"].to_dataframe()


def test_cli_out_suffixes(tmp_path):
    """--out picks JSON or Parquet from the suffix; '-' with several objects is refused in one line."""
    pd = pytest.importorskip("pandas")
    rect = str(ROOT / "objects" / "rectangle.yaml")
    for name in ("r.json", "r.parquet"):
        result = run_cli("evaluate", "--object", rect, "--out", str(tmp_path / name))
        assert result.exit_code == 0, result.output
    rows = json.loads((tmp_path / "r.json").read_text())["rows"]
    df = pd.read_parquet(tmp_path / "r.parquet")
    assert len(rows) == len(df) == 170
    np.testing.assert_allclose(df["MAG"].to_numpy(), [r["MAG"] for r in rows])
    result = run_cli("evaluate", "--out", "-")
    assert result.exit_code == 2
    assert "expected one --object" in error_line(result)


def test_a_path_that_starts_moving_is_followed_from_its_first_step():
    """A planner's path that does not start at rest: the box held still at one point turning about world z at 3 rad/s,
    11 samples over 1 s, grasped from above (the tool's z is the spin axis). Every UR5 branch follows it, its last
    joint turning 0.3 rad a step (3 rad/s x 0.1 s, as the geometry says); the first step was predicted at rest, so
    the 0.3 rad of the first interval exceeded the 0.2 rad jump tolerance and lost every branch at t = 0.1 s (found
    by a helper)."""
    K, rate = 11, 3.0
    t = np.linspace(0.0, 1.0, K)
    yaw = rate * t
    poses = np.column_stack([np.full(K, 0.45), np.full(K, 0.1), np.full(K, 0.3), np.zeros(K), np.zeros(K),
                             np.sin(yaw / 2), np.cos(yaw / 2)])
    twists = np.zeros((K, 6))
    twists[:, 5] = rate
    task = mag.Task.from_samples(t, poses, twists, np.zeros((K, 6)), gravity=[0, 0, -9.81], name="spin")
    down = np.array([[0.0, 0.0, 0.02, 1.0, 0.0, 0.0, 0.0]])
    ev = mag.evaluate("ur5", "box", task, candidates=down, collisions=False, require_feasible=False)
    assert len(ev) == 8 and ev.feasible.all(), ev.reasons
    for i in range(len(ev)):
        steps = np.diff(ev.q[i], axis=0)
        np.testing.assert_allclose(np.abs(steps[:, 5]), 0.3, atol=1e-9)
        np.testing.assert_allclose(steps[:, :5], 0.0, atol=1e-9)
