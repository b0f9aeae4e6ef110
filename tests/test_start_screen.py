"""The start screen (docs/method.md#the-start-screen): with collisions on, a branch whose candidate does not fit the
gripper, or whose start collides, is not tracked; it keeps its start and that reason, and the feasible pairs are
the same as without the screen. Checked with geometry built here (the box's sides against the Franka hand's
opening, coal on the view's own meshes), and against mag run with the screen taken out."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT
from scene_geometry import gap_to_object

import mag
from mag.physics.ik import solver_for
from mag.reasons import ReasonKind
from mag.scoring import series
from mag.views.viewer import RED, grasp_scene, pair_reason


def _evaluate(name: str, screen: bool = True, ik: object = None) -> tuple[mag.Robot, mag.GraspObject, mag.Evaluation]:
    robot, box = mag.load_robot(name), mag.load_object(ROOT / "objects" / "box.yaml")
    task = mag.load_task(ROOT / "tasks" / "spatial_line.yaml")
    if screen:
        return robot, box, mag.evaluate(robot, box, task, ik=ik)
    with pytest.MonkeyPatch.context() as mp:  # the screen taken out: every branch is tracked, as before it
        mp.setattr(series, "start_screen", lambda *args: None)
        return robot, box, mag.evaluate(robot, box, task, ik=ik)


@pytest.fixture(scope="module")
def ur5():
    return _evaluate("ur5")


@pytest.fixture(scope="module")
def panda():
    return _evaluate("panda")


def _at_start(ev: mag.Evaluation) -> list[int]:
    """The pairs that fail by a collision at the first sample."""
    out = []
    for i in np.flatnonzero(~ev.feasible).tolist():
        why = pair_reason(ev, i)
        if why is not None and why.kind is ReasonKind.COLLISION and why.t == ev.t[0]:
            out.append(i)
    return out


def test_a_start_in_collision_is_not_tracked_and_is_shown_with_its_bodies_red(ur5):
    """The UR5 pairs colliding at t = 0 keep only their start; their view shows it, the bodies named red, and coal on
    the view's own meshes (not mag's collision model) finds a red link touching the box there."""
    robot, box, ev = ur5
    hits = _at_start(ev)
    assert len(hits) >= 20
    for i in hits:
        q = ev.joint_series(i).q[0]
        assert np.isfinite(q[0]).all() and np.isnan(q[1:]).all()
    assert all(np.isfinite(ev.joint_series(i).q[0]).all() for i in np.flatnonzero(ev.feasible).tolist())
    touching = 0
    for i in hits[:4]:
        scene = grasp_scene(robot, ev, i, box, geometry="collision", every=10)
        assert scene.start == 0 and len(scene.t) == 1 and scene.t[0] == ev.t[0]
        red = [g for g, p in enumerate(scene.parts[:-1]) if p.hit]
        assert red and all(scene.parts[g].shown_colour == RED for g in red)
        if "held object" in {b for pair in pair_reason(ev, i).bodies for b in pair}:
            assert gap_to_object(scene, red, box.size, 0) < 1e-4
            touching += 1
    assert touching


def test_rolls_the_hand_cannot_close_on_are_stopped_at_their_start_as_gripper(panda):
    """Every Panda pair whose closing axis lies along the box's 0.20 m side (wider than the Franka hand's 0.08 m) is
    `gripper`, whatever its tracking would have found, and keeps only its start."""
    robot, box, ev = panda
    closing = np.einsum("nij,j->ni", ev.R_g, robot.gripper.closing_axis)
    wide = np.abs(closing @ np.array([1.0, 0.0, 0.0])) > 0.99
    assert box.size[0] > robot.gripper.opening[1] >= max(box.size[1:]) and wide.sum() >= 20
    started = 0
    for i in np.flatnonzero(wide).tolist():
        if ev.reasons[i].startswith("unreachable at t = 0"):
            continue  # no start: nothing to screen
        assert ev.reasons[i].startswith("gripper"), ev.reasons[i]
        q = ev.joint_series(i).q[0]
        assert np.isfinite(q[0]).all() and np.isnan(q[1:]).all()
        started += 1
    assert started >= 20
    assert not any(r.startswith("gripper") for r in ev.reasons[~wide])


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_the_screen_changes_no_feasible_pair(name, ur5, panda):
    """With the screen taken out, the same pairs are feasible with the same MAG, clearance and joint paths; the pairs
    the screen stopped are infeasible there too."""
    _, _, ev = {"ur5": ur5, "panda": panda}[name]
    _, _, plain = _evaluate(name, screen=False)
    np.testing.assert_array_equal(ev.feasible, plain.feasible)
    np.testing.assert_array_equal(ev.MAG, plain.MAG)
    np.testing.assert_array_equal(ev.clearance, plain.clearance)
    f = np.flatnonzero(ev.feasible)
    np.testing.assert_array_equal(ev.q[f], plain.q[f])
    changed = [i for i in range(len(ev)) if ev.reasons[i] != plain.reasons[i]]
    assert all(ev.reasons[i].startswith(("gripper", "collision at t = 0 s")) for i in changed)


class _OldSolver:
    """A solver of one's own written before the screen: its ``branches_many`` takes no ``screen``."""

    def __init__(self, inner: object) -> None:
        self.inner = inner

    def branches(self, robot, ee, space):
        return self.inner.branches(robot, ee, space)

    def branches_many(self, robot, ees, space):
        return self.inner.branches_many(robot, ees, space)


def test_a_solver_without_a_screen_is_screened_after_it_tracks(ur5):
    """The UR5 through a solver that takes no screen gives the same feasible pairs and numbers; the branches it
    tracked to the end and that start in collision are cut back to their start with the same reason (those its
    tracking lost keep the tracking's reason: they have no start left to screen)."""
    robot, _, ev = ur5
    _, _, old = _evaluate("ur5", ik=_OldSolver(solver_for(robot)))
    np.testing.assert_array_equal(old.feasible, ev.feasible)
    np.testing.assert_array_equal(old.MAG, ev.MAG)
    same = [i for i in range(len(ev)) if old.reasons[i] == ev.reasons[i]]
    assert all(old.reasons[i].startswith("branch lost") for i in range(len(ev)) if i not in same)
    cut = [i for i in _at_start(ev) if i in same]
    assert len(cut) >= 20
    for i in cut:
        assert np.isnan(old.joint_series(i).q[0, 1:]).all()


class _KeywordSolver(_OldSolver):
    """A solver of one's own that takes the screen as a keyword only, after a parameter of its own."""

    def __init__(self, inner: object) -> None:
        super().__init__(inner)
        self.blocks: list[object] = []

    def branches_many(self, robot, ees, space, block=None, *, screen=None):
        self.blocks.append(block)
        return self.inner.branches_many(robot, ees, space, screen=screen)


def test_the_screen_is_passed_by_keyword(ur5):
    """The screen reaches a solver's ``screen`` keyword, not its third positional parameter; results as mag's own."""
    robot, _, ev = ur5
    solver = _KeywordSolver(solver_for(robot))
    _, _, kw = _evaluate("ur5", ik=solver)
    assert solver.blocks and all(b is None for b in solver.blocks)
    assert list(kw.reasons) == list(ev.reasons)
    np.testing.assert_array_equal(kw.MAG, ev.MAG)


def test_the_view_of_a_stopped_branch_says_it_was_not_followed(panda):
    """A Panda pair stopped for the gripper: its view is its start, with a note that says why nothing follows."""
    robot, box, ev = panda
    i = next(i for i, r in enumerate(ev.reasons) if r.startswith("gripper"))
    scene = grasp_scene(robot, ev, i, box, geometry="collision", every=10)
    assert len(scene.t) == 1 and scene.kind == "gripper"
    assert any("not followed past its start" in note for note in scene.notes), scene.notes
