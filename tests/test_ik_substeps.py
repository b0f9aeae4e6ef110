"""IK follows a coarsely sampled path as it follows the same path finely sampled (sub-steps).

The xArm7 has no EAIK decomposition (numerical IK). On the box task sampled 11 times, the first interval's
predictor (the rates at rest are zero) is 0.013 rad from the solution, beyond the 0.01 rad jump tolerance: every
branch used to be lost at t = 0.2 s. The sub-steps (docs/method.md#redundant-arms) carry a branch across such an
interval. The reference is the same task sampled 101 times (every 10th sample at the same time), where the
ordinary predictor follows each branch in steps of 0.02 s. The Panda (EAIK, joint 7 held) at 41 samples lost two
branches whose joint 1 moves 0.22-0.29 rad farther than the linear prediction in 0.05 s; at 101 samples it
follows them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.inputs.data import data_root
from mag.inputs.robot import IKKind, load_robot_by_name_or_path
from mag.physics.ik import solver_for
from mag.physics.ik.base import Targets
from mag.physics.ik.numerical import NumericalIK


def _box_task(name: str, *samples: int) -> tuple[mag.Robot, list[mag.Evaluation]]:
    """Robot ``name`` and its evaluations (kinematics only) on the box task sampled ``samples`` times each."""
    root = data_root()
    box = mag.load_object(root / "objects" / "box.yaml")
    robot = load_robot_by_name_or_path(name, mag.RobotOptions())
    task = mag.load_task(root / "tasks" / "spatial_line.yaml")
    return robot, [mag.evaluate(robot, box, dataclasses.replace(task, samples=n), jobs=1, collisions=False)
                   for n in samples]


@pytest.fixture(scope="module")
def xarm_runs() -> tuple[mag.Robot, mag.Evaluation, mag.Evaluation]:
    """The xArm7 on the box task, 11 and 101 samples, kinematics only."""
    robot, (coarse, fine) = _box_task("xarm7", 11, 101)
    return robot, coarse, fine


def test_coarse_samples_keep_the_fine_samples_branches(xarm_runs) -> None:
    """The same pairs are feasible at 11 samples as at 101, with the same joint values at the common times."""
    _, coarse, fine = xarm_runs
    assert np.array_equal(coarse.ids, fine.ids) and list(coarse.branches) == list(fine.branches)
    assert np.array_equal(coarse.feasible, fine.feasible)
    assert coarse.feasible.sum() > 40  # 43 of 59 pairs
    ok = coarse.feasible
    assert np.allclose(coarse.q[ok], fine.q[ok][:, ::10], atol=1e-7, rtol=0)
    lost = [r for r in coarse.reasons if r.startswith("branch lost")]
    assert len(lost) == sum(r.startswith("branch lost") for r in fine.reasons)


def test_coarse_paths_reach_their_poses(xarm_runs) -> None:
    """Forward kinematics of every feasible pair's coarse path puts the tool point on the task's ``p + R r_p`` at
    each sample, within the joint limits, with the tool turned the same way in the object's frame throughout."""
    robot, coarse, _ = xarm_runs
    model, data, fid = robot.model, robot.data, robot.ee_frame_id
    path = coarse.object_path
    for n in np.flatnonzero(coarse.feasible).tolist():
        turned = []
        for k, q in enumerate(coarse.q[n]):
            pin.framesForwardKinematics(model, data, q)
            assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
            tool = data.oMf[fid]
            assert np.allclose(tool.translation, path.p[k] + path.R[k] @ coarse.r_p[n], atol=1e-9, rtol=0)
            turned.append(path.R[k].T @ tool.rotation)
        assert np.allclose(turned, turned[0], atol=1e-9, rtol=0)


def test_substeps_refuse_a_configuration_off_the_branch() -> None:
    """Sub-steps carry a branch only where each sub-step's correction is within the jump tolerance: from a
    configuration 0.3 rad off the pose's solution on every joint, the sub-steps to that same pose (whose Newton
    corrector converges from there to some solution) are refused, not passed as the branch's next sample."""
    robot = load_robot_by_name_or_path("xarm7", mag.RobotOptions())
    rng = np.random.default_rng(3)
    q_a = 0.5 * (robot.model.lowerPositionLimit + robot.model.upperPositionLimit)
    pin.framesForwardKinematics(robot.model, robot.data, q_a)
    pose = robot.data.oMf[robot.ee_frame_id]
    start = Targets(pose.rotation[None].copy(), pose.translation[None].copy())
    q_b = q_a + 0.3 * rng.choice([-1.0, 1.0], robot.nv)
    free, rows = np.ones((1, robot.nv), dtype=bool), list(range(6))
    solver = NumericalIK()
    _, converged = solver.solve_many(robot, q_b[None], start, rows, free, max_iterations=20)
    assert converged[0]  # without the jump test, the sub-steps would pass it
    _, kept = solver._substeps(robot, q_b[None], free, start, start, rows)
    assert not kept[0]


def test_eaik_coarse_samples_keep_the_fine_samples_branches() -> None:
    """The Panda on the box task at 41 samples: the same feasible pairs as at 101, with the same joint values at
    the common times (every 0.1 s), and the branches the rules lose lost at 41 too."""
    robot, (coarse, fine) = _box_task("panda", 41, 101)
    assert np.array_equal(coarse.ids, fine.ids) and list(coarse.branches) == list(fine.branches)
    assert np.array_equal(coarse.feasible, fine.feasible) and coarse.feasible.sum() > 40
    ok = coarse.feasible
    assert np.allclose(coarse.q[ok][:, ::2], fine.q[ok][:, ::5], atol=1e-9, rtol=0)
    lost = [r.startswith("branch lost") for r in coarse.reasons]
    assert lost == [r.startswith("branch lost") for r in fine.reasons]


def _eaik_panda() -> tuple[mag.Robot, object]:
    """The Panda and its EAIK solver."""
    robot = load_robot_by_name_or_path("panda", mag.RobotOptions())
    return robot, solver_for(robot)


def _sub_steps(solutions) -> bool:  # noqa: ANN001
    """Whether the EAIK solver's sub-steps carry a 7-joint branch moving 0.1 rad per 0.1 s sample in every joint
    (it is at 0 at sample 0, 0.1 at sample 1) from sample 1 to sample 2, when the solutions at fraction f of the
    way are ``solutions(f)`` ((S, 7) each)."""
    _, solver = _eaik_panda()
    t = np.array([0.0, 0.1, 0.2])
    path = np.full((1, 3, 7), np.nan)
    path[0, 0], path[0, 1] = 0.0, 0.1

    def between(idx, k, fractions):  # noqa: ANN001, ANN202
        sols = np.array([solutions(float(f)) for f in fractions])[None]
        return sols, np.zeros(sols.shape[:2], dtype=bool)

    kept, _ = solver._substeps(path, np.array([0]), 2, between, t, path[:, 0], np.array([0.5]))
    return bool(kept[0])


def test_eaik_substeps_follow_a_smooth_branch_and_refuse_a_jump() -> None:
    """A branch whose only solution moves on smoothly is carried; one whose solution jumps by 0.5 rad halfway
    (more than the 0.2 rad tolerance however fine the steps) is not."""
    other = np.full(7, 3.0)  # a second solution far away
    assert _sub_steps(lambda f: np.stack([np.full(7, 0.1 + 0.1 * f), other]))
    assert not _sub_steps(lambda f: np.stack([np.full(7, 0.1 + 0.1 * f + (0.5 if f >= 0.5 else 0.0)), other]))


def test_eaik_substeps_refuse_two_solutions_meeting() -> None:
    """Two solutions that meet halfway (a singularity) stop the sub-steps, as they stop the tracking."""
    def curve(f: float) -> np.ndarray:  # curved: the linear predictions miss it a little (two solutions meet
        return np.full(7, 0.1 + 0.1 * f + 0.05 * f * f)  # only beyond 1e-6 rad of a prediction)

    assert not _sub_steps(lambda f: np.stack([curve(f), curve(f) + abs(f - 0.5) * 0.02 + 1e-5]))
    assert _sub_steps(lambda f: np.stack([curve(f), curve(f) + 0.3]))


def test_a_joint_limit_crossed_between_coarse_samples_is_caught() -> None:
    """The xArm7 on the box task at 6 samples (0.4 s apart): pair (8, RUN@-2.09) stays inside its limits at the
    samples, but its joint 4 passes its 3.927 rad limit between t = 0.4 and 0.8 s; the 101-sample run finds it at the
    sample t = 0.56 s (q = 3.92785). The refined points near a limit (docs/method.md#peaks-between-samples) find it
    at 6 samples too, between samples; every pair feasible at 6 samples is feasible at 101."""
    robot, (coarse, fine) = _box_task("xarm7", 6, 101)
    i = int(np.flatnonzero((coarse.ids == 8) & (coarse.branches == "RUN@-2.09"))[0])
    assert fine.reasons[i].startswith("joint joint4 limit [-0.19198, 3.927] rad violated at t = 0.56 s")
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    assert np.all(coarse.q[i] >= lo) and np.all(coarse.q[i] <= hi)  # inside at every one of the 6 samples
    said = coarse.reasons[i]
    assert said.startswith("joint joint4 limit [-0.19198, 3.927] rad violated at t = "), said
    t_out = float(said.split("at t = ")[1].split(" s")[0])
    assert 0.4 < t_out < 0.8 and not np.any(np.isclose(t_out, coarse.t))
    assert not np.any(coarse.feasible & ~fine.feasible)


def test_two_solutions_meeting_on_a_coarse_path_says_more_samples_may_follow_it() -> None:
    """The UR5 on the box task at 6 samples loses (8, RUN) at t = 2 s as two solutions meeting, 0.145 rad from its
    prediction: the reason says the samples may be too far apart (at 101 samples the pair is feasible). At 51
    samples its branches meet at t = 1.52 s within 0.06 rad of the prediction, a wrist singularity: no such hedge."""
    robot, (coarse, default, fine) = _box_task("ur5", 6, 51, 101)
    i = int(np.flatnonzero((coarse.ids == 8) & (coarse.branches == "RUN"))[0])
    assert fine.feasible[i]
    assert coarse.reasons[i].startswith("branch lost at t = 2 s (two IK solutions meet")
    assert "or samples too far apart to tell them apart (the nearest is 0.145 rad" in coarse.reasons[i]
    met = [r for r in default.reasons if "two IK solutions meet" in r]
    assert met and all("t = 1.52 s" in r and "too far apart" not in r for r in met)


def test_numerical_substeps_split_once_whatever_the_intervals_predictor_did() -> None:
    """The paper's 3R carrying the bar at 11 samples: the numerical IK, sub-steps and all, follows the candidates
    the analytic solver follows (both exact at the samples: the same MAG to 1e-9). It once lost three of them at
    t = 0.6 s: their interval's quadratic predictor was off by 0.02 rad, and the first split's first-order
    sub-steps, no better than that, were taken for a jump that does not shrink."""
    bar = mag.load_object("bar")
    task = dataclasses.replace(mag.load_task("paper_line"), samples=11)
    analytic = mag.load_robot(data_root() / "robots" / "planar_3r.urdf")
    full = mag.evaluate(analytic, bar, task, require_feasible=False, jobs=1)
    points = np.array([full.r_p[np.flatnonzero(full.ids == c)[0]] for c in (22, 64, 86)])
    numerical = mag.load_robot(data_root() / "robots" / "planar_3r.urdf", mag.RobotOptions(ik=IKKind.NUMERICAL))
    a = mag.evaluate(analytic, bar, task, candidates=points, jobs=1)
    n = mag.evaluate(numerical, bar, task, candidates=points, jobs=1)
    assert a.feasible.all() and n.feasible.all() and len(n) == len(a) == 6
    assert sorted(n.MAG.tolist()) == pytest.approx(sorted(a.MAG.tolist()), abs=1e-9)
