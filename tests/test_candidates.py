"""Default candidate grids and CSV candidate lists (docs/method.md#candidate-grid)."""

from __future__ import annotations

import numpy as np
import pytest

import mag
from mag.exceptions import InputFileError
from mag.inputs.candidates import grid_candidates, inside_polygon, read_candidates_csv


@pytest.mark.parametrize("name,count", [("l_shape", 89), ("rectangle", 85), ("bar", 105)])
def test_grid_counts_and_com_last(objects, name, count):
    """Counts 89, 85, 105 with the COM as the last id."""
    cands = grid_candidates(objects[name])
    assert len(cands) == count
    assert cands[-1].is_com and cands[-1].id == count
    np.testing.assert_array_equal(cands[-1].r_p, 0.0)
    assert [c.id for c in cands] == list(range(1, count + 1))


def test_grid_is_row_major(objects):
    """Ids go by increasing y, then x, with pitch at most 0.1 m."""
    cands = grid_candidates(objects["rectangle"])[:-1]
    r = np.array([c.r_p for c in cands])
    order = np.lexsort((r[:, 0], r[:, 1]))
    np.testing.assert_array_equal(order, np.arange(len(cands)))
    assert r[0, 0] == pytest.approx(-0.625) and r[1, 0] - r[0, 0] == pytest.approx(1.25 / 13)


def test_l_shape_centroid_and_notch(objects):
    """The L-shape COM is its centroid (0.578571, 0.278571) and no candidate lies in the notch."""
    obj = objects["l_shape"]
    np.testing.assert_allclose(obj.com_in_drawing, [0.5785714285714286, 0.2785714285714286])
    drawing = np.array([c.r_p[:2] for c in grid_candidates(obj)]) + obj.com_in_drawing
    in_notch = (drawing[:, 0] > 0.3 + 1e-9) & (drawing[:, 1] > 0.3 + 1e-9)
    assert not in_notch.any()


def test_bar_grid_skips_grid_point_on_com(objects):
    """The bar's grid has a point on the COM: it is dropped and the COM appended once."""
    cands = grid_candidates(objects["bar"])
    assert sum(np.linalg.norm(c.r_p) < 1e-9 for c in cands) == 1


def test_inside_polygon_edge_tolerance():
    """Points on the edge count as inside; points beyond 1e-9 m do not."""
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert inside_polygon(np.array([1.0, 0.5]), square)
    assert inside_polygon(np.array([1.0 + 5e-10, 0.5]), square)
    assert not inside_polygon(np.array([1.0 + 1e-6, 0.5]), square)


def test_csv_candidates_follow_file_order(tmp_path):
    """Explicit lists keep file order as ids; rz defaults to 0; the COM is recognised."""
    f = tmp_path / "c.csv"
    f.write_text("rx,ry\n0.1,0.2\n0,0\n-0.3,0.1\n")
    cands = read_candidates_csv(f)
    assert [c.id for c in cands] == [1, 2, 3]
    assert cands[1].is_com and not cands[0].is_com
    np.testing.assert_array_equal(cands[2].r_p, [-0.3, 0.1, 0.0])


@pytest.mark.parametrize("text,match", [
    ("x,y\n0,0\n", "expected 'rx,ry' or 'rx,ry,rz'"),
    ("rx,ry\n", "empty candidate list"),
    ("", "empty candidate list"),
    ("rx,ry\n0.1,abc\n", "expected numbers"),
    ("rx,ry,rz\n0.1,0.2\n", "expected 3"),
])
def test_bad_candidate_csv(tmp_path, text, match):
    """A wrong header, an empty list or a bad value names the file and what was expected."""
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(InputFileError, match=match) as info:
        read_candidates_csv(f)
    assert str(f) in str(info.value)


def test_a_results_csv_is_read_back_as_its_grasps(tmp_path):
    """A planner keeps some rows of `mag evaluate --out` and ranks them again: the results CSV read as candidates
    gives each candidate id's grasp pose once (rx, ry, rz and the grasp quaternion; a candidate has a row per
    branch), with its id; their verdicts are the rows' own (feasibility does not depend on the other candidates)."""
    from mag.inputs.candidates import read_candidates_csv

    ev = mag.evaluate("ur5", "box", "spatial_line")
    out = tmp_path / "r.csv"
    ev.to_csv(out)
    cands = read_candidates_csv(out)
    first = {int(i): k for k, i in reversed(list(enumerate(ev.ids)))}
    assert [c.id for c in cands] == list(dict.fromkeys(int(i) for i in ev.ids))
    for c in cands:
        np.testing.assert_allclose(c.r_p, ev.r_p[first[c.id]], atol=1e-15)
        np.testing.assert_allclose(c.R_g, ev.R_g[first[c.id]], atol=1e-12)
    again = mag.evaluate("ur5", "box", "spatial_line", candidates=cands)
    assert sorted(zip(again.ids.tolist(), again.branches.tolist(), again.feasible.tolist(), strict=True)) == \
        sorted(zip(ev.ids.tolist(), ev.branches.tolist(), ev.feasible.tolist(), strict=True))


@pytest.mark.parametrize("text", ["rx,ry,rz\n0.05,0.0,0.04\n-0.05,0.0,0.04\n",
                                  "rx,ry,rz,qx,qy,qz,qw\n0.05,0.0,0.04,1,0,0,0\n-0.05,0.0,0.04,1,0,0,0\n"])
def test_the_api_takes_a_candidates_csv_as_the_cli_does(tmp_path, text):
    """mag.evaluate(candidates=PATH) reads the file as --candidates does (points alone: the default orientation at
    them; it was refused, 'candidates: got str', though robot, object and task take paths): the same grasps and
    results as the points or Candidates read from it; a missing file names itself."""
    from mag.inputs.candidates import read_candidate_points_or_poses

    csv = tmp_path / "c.csv"
    csv.write_text(text)
    by_path = mag.evaluate("ur5", "box", "spatial_line", candidates=str(csv), require_feasible=False)
    given = mag.evaluate("ur5", "box", "spatial_line", candidates=read_candidate_points_or_poses(csv),
                         require_feasible=False)
    assert np.array_equal(by_path.ids, given.ids) and list(by_path.branches) == list(given.branches)
    np.testing.assert_array_equal(by_path.R_g, given.R_g)
    np.testing.assert_array_equal(by_path.MAG, given.MAG)
    with pytest.raises(InputFileError, match="missing.csv"):
        mag.evaluate("ur5", "box", "spatial_line", candidates=tmp_path / "missing.csv")


def test_candidates_off_the_object_are_said(tmp_path):
    """A grasp point outside its object (a planar outline, a box's surface) is scored as given, but the evaluation's
    notes say so with its id and how far (a bare flange there holds nothing: it ranked as feasible silently; found by
    a helper); points on the surface, inside it at a finger depth, or at an outline's corner are not."""
    from mag.inputs.candidates import Candidate

    rect = mag.evaluate("planar_3r", "rectangle", "paper_line",
                        candidates=np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 0.0], [-0.7, 0.0, 0.0], [0.625, 0.25, 0.0]]),
                        require_feasible=False)
    assert "candidates 2, 3 lie outside the object" in " ".join(rect.notes)
    # tool z down onto the box's top face (z = +0.04 m): on it, 2 cm into it, 6 cm above it
    cands = [Candidate(id=i + 1, r_p=np.array(p), R_g=np.diag([1.0, -1.0, -1.0]))
             for i, p in enumerate([(0.05, 0.0, 0.04), (0.05, 0.0, 0.02), (0.05, 0.0, 0.10)])]
    box = mag.evaluate("ur5", "box", "spatial_line", candidates=cands, require_feasible=False)
    (note,) = [n for n in box.notes if "outside the object" in n]
    assert note.startswith("candidate 3 lies outside the object, up to 60 mm")
