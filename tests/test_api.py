"""The public Python API: exports, result ranking, filtering and export."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

import mag
from mag.exceptions import TaskError, UsageError


def test_all_names_exist():
    """Every name in __all__ is importable and __all__ is sorted."""
    for name in mag.__all__:
        assert hasattr(mag, name), name
    assert list(mag.__all__) == sorted(mag.__all__)


def test_evaluate_accepts_paths(root):
    """evaluate() takes file paths as well as loaded records."""
    ev = mag.evaluate(root / "robots/planar_3r.urdf", root / "objects/rectangle.yaml", root / "tasks/paper_line.yaml",
                      candidates=[mag.Candidate(id=1, r_p=np.zeros(3), is_com=True)])
    assert len(ev) == 2 and ev.feasible.all()


def test_ranking_filter_reweight_arrays(paper_results, tmp_path):
    """ranking() is best-first, filter() and reweight() keep C, D, R, to_arrays() is plain numpy."""
    ev = paper_results["rectangle"]
    order = ev.ranking_indices()
    assert np.all(np.diff(ev.MAG[order]) <= 0)
    assert ev.best_index() == order[0] and ev.is_com[ev.best_index()]
    neg = ev.filter(branch="negative")
    assert set(neg.branches) == {"negative"} and len(neg) == 85
    kin = ev.reweight("kinematic")
    np.testing.assert_allclose(kin.MAG, 0.25 * ev.C + 0.5 * ev.D + 0.25 * ev.R)
    arrays = ev.to_arrays()
    assert arrays["q"].shape == (170, 101, 3) and isinstance(arrays["MAG"], np.ndarray)
    ev.to_csv(tmp_path / "r.csv")
    assert len(list(csv.DictReader((tmp_path / "r.csv").open()))) == 170


def test_kinematic_weights_usually_beat_the_com(paper_results):
    """With kinematic weights the COM no longer ranks first (docs/method.md#checks-against-the-paper)."""
    ev = paper_results["rectangle"].reweight("kinematic")
    assert not ev.is_com[ev.best_index()]


def test_empty_candidates_and_bad_lc(arm, objects, paper_task):
    """An empty candidate list and a bad Lc are usage errors."""
    with pytest.raises(UsageError, match="empty candidate list"):
        mag.evaluate(arm, objects["rectangle"], paper_task, candidates=[])
    with pytest.raises(UsageError, match="positive length"):
        mag.evaluate(arm, objects["rectangle"], paper_task, lc=0.0)


def test_spatial_task_on_planar_arm_is_refused(arm, objects, paper_task):
    """A spatial task on a 3-joint arm says so instead of returning D = 0."""
    spatial = dataclasses.replace(paper_task, space=mag.TaskSpace.SPATIAL)
    with pytest.raises(TaskError, match="constrains 6 task-space rows but planar_3r has 3 joints"):
        mag.evaluate(arm, objects["rectangle"], spatial)


def test_unit_lc_changes_only_c(arm, objects, paper_task, paper_results):
    """lc='unit' changes C but not D or R."""
    ev = mag.evaluate(arm, objects["rectangle"], paper_task, lc="unit")
    ref = paper_results["rectangle"]
    np.testing.assert_allclose(ev.D, ref.D)
    np.testing.assert_allclose(ev.R, ref.R)
    assert not np.allclose(ev.C, ref.C)


def test_planar_sidecar_refuses_spatial_tasks():
    """An arm declared planar (sidecar task_space: planar) refuses a spatial task, naming the reason."""
    xarm = mag.load_robot_by_name_or_path("xarm7", mag.RobotOptions(task_space=mag.TaskSpace.PLANAR))
    with pytest.raises(TaskError, match="works in the x-y plane"):
        mag.evaluate(xarm, "objects/box.yaml", "tasks/spatial_line.yaml")


def test_results_print_as_one_line(paper_results):
    """repr of a result names the case and the best pair in one short line, not 80 kB of arrays."""
    ev = paper_results["rectangle"]
    text = repr(ev)
    best = ev.best()
    assert "\n" not in text and len(text) < 200
    assert f"best id {best.candidate_id} {best.branch} MAG {best.MAG:.4f}" in text
    assert f"pairs={len(ev)}" in text and "rectangle" in text


def test_ranking_top_and_row_range_are_checked(paper_results):
    """ranking(top=) takes a count >= 0 (a UsageError otherwise); joint rows beyond the result are an
    IndexError, negative ones count from the end as in numpy."""
    from mag.exceptions import UsageError

    ev = paper_results["rectangle"]
    assert [g.index for g in ev.ranking(top=2)] == list(ev.ranking_indices()[:2])
    for bad in (-1, 1.5, True):
        with pytest.raises(UsageError, match="top"):
            ev.ranking(top=bad)
    with pytest.raises(IndexError):
        ev.joint_rows([len(ev)])
    with pytest.raises(IndexError):
        ev.joint_rows([-len(ev) - 1])
    np.testing.assert_array_equal(ev.joint_rows([-1]).q[0], ev.q[len(ev) - 1])


def test_the_package_exports_its_errors_and_nothing_of_its_own_machinery():
    """docs/python-api.md says mag.evaluate raises a TaskError: every error of mag.exceptions is a name of mag
    (mag.TaskError did not exist), and the package shows no helper of its own file (Any, sys, types, importlib,
    TYPE_CHECKING, annotations were among its names)."""
    import inspect

    import mag.exceptions as errors

    for name, cls in inspect.getmembers(errors, inspect.isclass):
        if issubclass(cls, errors.MagError):
            assert getattr(mag, name) is cls and name in mag.__all__
    for helper in ("Any", "sys", "types", "importlib", "TYPE_CHECKING", "annotations"):
        assert helper not in dir(mag) and not hasattr(mag, helper)
