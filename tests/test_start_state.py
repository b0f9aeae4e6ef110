"""Start from where the arm is: q_start, start distances, the nearest branch (docs/method.md#start-state)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from conftest import error_line, run_cli

import mag
from mag.exceptions import MagError
from mag.physics.start_state import check_q_start, start_distances


@pytest.fixture(scope="module")
def ur5_eval() -> mag.Evaluation:
    return mag.evaluate("ur5", "box", "spatial_line")


def test_distance_wraps_revolute_angles(ur5_eval):
    """A start 2 pi - 0.1 rad away on one joint and 0.2 rad on another is 0.1^2 + 0.2^2 away, squared."""
    robot = mag.load_robot("ur5")
    q0 = ur5_eval.best().q[0]
    q_start = q0.copy()
    q_start[0] += 2 * np.pi - 0.1 if q0[0] < 0 else -(2 * np.pi - 0.1)
    q_start[2] += 0.2
    d = start_distances(robot, q_start, q0[None])
    assert d[0] == pytest.approx(np.hypot(0.1, 0.2), abs=1e-12)


def test_prismatic_joints_count_in_metres():
    """A chain of a prismatic and a revolute joint: 0.3 m and 3 pi / 2 rad (wrapped: pi / 2) apart."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    model.addJoint(j1, pin.JointModelRZ(), pin.SE3.Identity(), "turn")
    d = start_distances(SimpleNamespace(model=model), np.array([0.0, 0.0]), np.array([[0.3, 1.5 * np.pi]]))
    assert d[0] == pytest.approx(np.hypot(0.3, 0.5 * np.pi), abs=1e-12)


def test_continuous_joints_take_angles():
    """An arm with continuous joints (nq != nv) takes q_start as nv angles ((cos, sin) inside); two states
    0.1 rad apart on every joint are 0.1 sqrt(nv) apart, continuous joints across +-pi included."""
    robot = mag.load_robot("kinova")
    model = robot.model
    assert robot.nq != robot.nv
    angles = np.full(robot.nv, np.pi - 0.05)  # continuous joints: just below pi, the step crosses it
    for j in range(1, model.njoints):
        if model.nqs[j] == 1:  # bounded: the middle of the range
            i = model.idx_qs[j]
            angles[model.idx_vs[j]] = 0.5 * (model.lowerPositionLimit[i] + model.upperPositionLimit[i])
    a, b = check_q_start(robot, angles), check_q_start(robot, angles + 0.1)
    assert a.shape == (robot.nq,)
    assert start_distances(robot, a, b[None])[0] == pytest.approx(0.1 * np.sqrt(robot.nv), abs=1e-9)
    np.testing.assert_array_equal(check_q_start(robot, a), a)  # (nq,) coordinates as they are
    j = next(j for j in range(1, model.njoints) if model.nqs[j] == 2)
    off = a.copy()
    off[model.idx_qs[j]:model.idx_qs[j] + 2] = 0.0  # cos = sin = 0: no angle (it was taken, as pi / 2 away)
    with pytest.raises(mag.MagError, match=rf"q_start: joint {model.names[j]} \(continuous\) given as \(cos, sin\) "
                                           rf"= \(0, 0\); expected a unit pair, or {robot.nv} joint values"):
        check_q_start(robot, off)
    rounded = a.copy()
    rounded[model.idx_qs[j]:model.idx_qs[j] + 2] = (0.7071, 0.7071)  # written rounded: taken, normalised
    q = check_q_start(robot, rounded)
    np.testing.assert_allclose(q[model.idx_qs[j]:model.idx_qs[j] + 2], [np.sqrt(0.5)] * 2, atol=1e-12)
    assert rounded[model.idx_qs[j]] == 0.7071  # the caller's array left alone


def test_start_distance_is_reported_and_ranks(ur5_eval):
    q_start = ur5_eval.best().q[0] + 0.05
    ev = mag.evaluate("ur5", "box", "spatial_line", q_start=q_start)
    np.testing.assert_array_equal(ev.MAG, ur5_eval.MAG)  # reporting changes no score
    assert ev.best().start_distance == pytest.approx(0.05 * np.sqrt(6), abs=1e-12)
    by_distance = ev.ranking(by="start_distance")
    d = [g.start_distance for g in by_distance]
    assert d == sorted(d) and len(d) == int(ev.feasible.sum())
    assert ev.row(ev.best_index())["start_distance"] == ev.best().start_distance
    assert ev.best().to_dict()["start_distance"] == ev.best().start_distance
    assert np.isnan(ur5_eval.best().start_distance)


def test_nearest_branch_keeps_one_branch_per_candidate(ur5_eval):
    q_start = ur5_eval.best().q[0] + 0.05
    full = mag.evaluate("ur5", "box", "spatial_line", q_start=q_start)
    near = mag.evaluate("ur5", "box", "spatial_line", q_start=q_start, nearest_branch=True)
    for cid in np.unique(full.ids[full.feasible]):
        rows = np.flatnonzero((full.ids == cid) & full.feasible)
        kept = np.flatnonzero((near.ids == cid) & near.feasible)
        assert len(kept) == 1
        assert near.start_distance[kept[0]] == full.start_distance[rows].min()
    dropped = near.reasons[full.feasible & ~near.feasible]
    assert len(dropped) and all(r.startswith("not the branch nearest q_start") for r in dropped)


@pytest.mark.parametrize("q_start,match", [([0.0] * 5, "5 values; expected 6"),
                                           ([0, -90, 0, 0, 0, 0], "outside its limits"),
                                           ([0, np.nan, 0, 0, 0, 0], "non-finite")])
def test_bad_q_start_is_refused(q_start, match):
    with pytest.raises(MagError, match=match):
        mag.evaluate("ur5", "box", "spatial_line", q_start=q_start)


def test_nearest_branch_without_q_start_is_refused():
    with pytest.raises(MagError, match="expected q_start"):
        mag.evaluate("ur5", "box", "spatial_line", nearest_branch=True)


def test_cli_q_start(tmp_path):
    out = tmp_path / "r.csv"
    ok = run_cli("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--quiet", "--jobs", "1",
                 "--q-start", "0,-1.5,1.5,0,1.57,0", "--nearest-branch", "--rank-by", "start-distance", "--out",
                 str(out))
    assert ok.exit_code == 0, ok.output
    assert "dq0" in ok.output
    lines = out.read_text().splitlines()
    header = lines[0].split(",")
    assert "start_distance" in header
    column = header.index("start_distance")
    assert any(row.split(",")[column] for row in lines[1:])  # the feasible pairs have one
    bad = run_cli("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--q-start", "0,1")
    assert bad.exit_code == 2 and "--q-start" in error_line(bad)
    lonely = run_cli("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--nearest-branch")
    assert lonely.exit_code == 2 and "expected --q-start" in error_line(lonely)
