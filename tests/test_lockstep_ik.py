"""Lockstep numerical IK: stacked log6 errors, the reach test, null-space bases, posture-optimal branches."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mag.inputs.candidates import surface_candidates
from mag.inputs.robot import load_robot_by_name_or_path
from mag.inputs.task import TaskSpace
from mag.physics.ik.numerical import NumericalIK, Targets, null_basis
from mag.physics.ik.reach import out_of_reach
from mag.physics.ik.se3_log import log6_world
from mag.physics.kinematics import LWA, ee_trajectory


def _pinocchio_errors(H, Rt, pt):
    """blkdiag(R, R) log6(M^-1 T) one pose at a time with Pinocchio."""
    out = []
    for h, r, p in zip(H, Rt, pt, strict=True):
        M = pin.SE3(h[:3, :3], h[:3, 3])
        nu = pin.log6(M.actInv(pin.SE3(r, p))).vector
        out.append(np.r_[M.rotation @ nu[:3], M.rotation @ nu[3:]])
    return np.array(out)


@pytest.mark.parametrize(("scale", "atol"), [(2.0, 1e-9), (0.3, 1e-12), (1e-3, 1e-14), (1e-7, 1e-14), (0.0, 1e-14)])
def test_stacked_log6_matches_pinocchio(scale, atol):
    """The stacked world-aligned log6 equals Pinocchio's, from large errors down to none."""
    rng = np.random.default_rng(3)
    M = 300
    H = np.array([pin.SE3.Random().homogeneous for _ in range(M)])
    Rt = np.array([h[:3, :3] @ pin.exp3(rng.normal(size=3) * scale) for h in H])
    pt = H[:, :3, 3] + rng.normal(size=(M, 3)) * scale
    np.testing.assert_allclose(log6_world(H, Rt, pt), _pinocchio_errors(H, Rt, pt), rtol=0, atol=atol)


def test_stacked_log6_near_a_half_turn():
    """Rotation errors within 0.01 rad of pi (where the axis comes from Pinocchio's log3) agree too."""
    rng = np.random.default_rng(4)
    M = 100
    H = np.array([pin.SE3.Random().homogeneous for _ in range(M)])
    axes = rng.normal(size=(M, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.pi - rng.uniform(0.0, 1e-2, M)
    Rt = np.array([h[:3, :3] @ pin.exp3(a * t) for h, a, t in zip(H, axes, angles, strict=True)])
    pt = H[:, :3, 3] + rng.normal(size=(M, 3))
    np.testing.assert_allclose(log6_world(H, Rt, pt), _pinocchio_errors(H, Rt, pt), rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["xarm7", "panda", "ur5", "kinova"])
def test_reach_test_never_refuses_a_reached_pose(name):
    """Poses reached by random configurations (limits ignored) are never out of reach; the same
    orientations 0.5 m beyond the arm's span (sum of all link offsets) from its first joint always are."""
    robot = load_robot_by_name_or_path(name)
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    rng = np.random.default_rng(5)
    R, p = [], []
    for _ in range(300):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
        pin.framesForwardKinematics(model, data, q)
        R.append(data.oMf[fid].rotation.copy())
        p.append(data.oMf[fid].translation.copy())
    R, p = np.array(R), np.array(p)
    assert not out_of_reach(robot, R, p).any()
    span = sum(np.linalg.norm(model.jointPlacements[j].translation) for j in range(1, model.njoints))
    span += np.linalg.norm(model.frames[fid].placement.translation)
    pin.forwardKinematics(model, data, pin.neutral(model))
    direction = rng.normal(size=(len(p), 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    assert out_of_reach(robot, R, data.oMi[1].translation + (span + 0.5) * direction).all()


class CountingIK(NumericalIK):
    """The numerical IK, counting the seeded problems it evaluates (the computation is the real one)."""

    evaluated: int = 0

    def _errors_exact(self, robot, q, targets, rows):  # noqa: ANN001, ANN202
        self.evaluated += len(q)
        return super()._errors_exact(robot, q, targets, rows)


def test_poses_out_of_reach_get_no_seeded_starts(box, spatial_task):
    """A box face the xarm7 cannot reach: the reach test flags it, its 48 seeded starts indeed all fail
    when run, and the solver skips them (no start evaluated, no branch)."""
    robot = load_robot_by_name_or_path("xarm7")
    far = [c for c in surface_candidates(box, 0.1) if c.r_p[0] > 0.09][:1]  # the +x face, grasped from beyond
    assert far
    ee = ee_trajectory(spatial_task.sample(), far[0])
    target = Targets(ee.R[:1], ee.p[:1])
    assert out_of_reach(robot, target.R, target.p).all()
    ik = CountingIK()
    seeds = ik._seeds(robot)
    _, ok = ik.solve_many(robot, seeds, target.take(np.zeros(len(seeds), dtype=int)), list(range(6)), exact=True)
    assert not ok.any()
    ik.evaluated = 0
    assert ik.start_branches_many(robot, target, TaskSpace.SPATIAL) == [[]]
    assert ik.evaluated == 0


def test_null_basis_spans_the_null_space():
    """J N = 0 with N orthonormal: one-dimensional (solve, and QR where the first block is singular) and wider."""
    rng = np.random.default_rng(6)
    J = rng.normal(size=(50, 6, 7))
    J[:5, :, 5] = J[:5, :, 0]  # the first six columns rank-deficient: the QR fallback
    J2 = rng.normal(size=(20, 5, 7))
    for A in (J, J2):
        N = null_basis(A)
        assert N.shape == (len(A), 7, 7 - A.shape[1])
        assert np.abs(A @ N).max() < 1e-12
        k = N.shape[2]
        np.testing.assert_allclose(np.swapaxes(N, 1, 2) @ N, np.broadcast_to(np.eye(k), (len(A), k, k)), atol=1e-12)


DOWN_AT = pin.SE3(np.diag([1.0, -1.0, -1.0]), np.array([0.4, -0.1, 0.32]))
"""The Panda's tool pointing down at (0.4, -0.1, 0.32) m: a seed's solution there has joint 1 slide past pi."""


@pytest.mark.parametrize(("name", "at"), [("xarm7", None), ("panda", DOWN_AT)], ids=["xarm7", "panda"])
def test_redundant_branches_are_distinct_posture_minima(box, spatial_task, name, at):
    """Every branch of a 7R arm under the numerical IK (the xArm7, the Panda) at t = 0 reaches the pose (1e-10),
    lies at a minimum of the joint-centring cost
    along its self-motion (zero slope, and higher cost a little way along either side), and the
    branches are distinct. The cost is the branch's own, on its angles as reported (moved into the limits by
    whole turns, joint 4 of xarm7 here: 3.8 rad, not -2.5); the slide measured it on angles wrapped into
    (-pi, pi] and left branches mid-slope on their own angles, two of them on one curve (found by a helper)."""
    robot = load_robot_by_name_or_path(name)
    ik = NumericalIK()
    ee = ee_trajectory(spatial_task.sample(), surface_candidates(box)[7])
    target = pin.SE3(ee.R[0], ee.p[0]) if at is None else at
    branches = ik.start_branches(robot, target, TaskSpace.SPATIAL)
    assert len(branches) >= 2
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    posture, scale = ik._centring(robot)

    def cost(q):
        return float(np.sum(((ik._canonical(robot, q[None])[0][0] - posture) / scale) ** 2))

    for q in branches:
        pin.framesForwardKinematics(model, data, q)
        assert np.linalg.norm(pin.log6(data.oMf[fid].actInv(target)).vector) < 1e-10
        J = pin.computeFrameJacobian(model, data, q, fid, LWA)
        n = np.linalg.svd(J)[2][-1]
        slope = 2.0 * np.sum(n * (q - posture) / scale**2)
        assert abs(slope) < 1e-5
        for side in (-1.0, 1.0):
            moved, ok = ik.solve_many(robot, (q + side * 0.02 * n)[None], [target], list(range(6)))
            assert ok[0] and cost(moved[0]) > cost(q)
    gaps = [np.abs(a - b).max() for i, a in enumerate(branches) for b in branches[i + 1:]]
    assert min(gaps) > ik.branch_tolerance


@pytest.mark.parametrize("base", [[0.0, 0.0, 0.4], [0.2, 0.1, 0.4, 0.0, 0.0, 1.0]])
def test_planar_tasks_are_not_refused_by_the_spatial_reach_test(base):
    """A planar 3R raised 0.4 m above the task plane (planar tasks leave the height free) reaches targets
    made by its own forward kinematics: numerical IK finds both elbow branches of every one (the 6D
    reach bound, which sees the 0.4 m, must not refuse them)."""
    from mag.inputs.pose import Pose
    from mag.inputs.robot import RobotOptions

    robot = load_robot_by_name_or_path("planar_3r", RobotOptions(base=Pose.of(base)))
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    rng = np.random.default_rng(3)
    targets = []
    for _ in range(10):
        pin.framesForwardKinematics(model, data, rng.uniform(-0.3, 0.3, 3))
        M = data.oMf[fid]
        yaw = np.arctan2(M.rotation[1, 0], M.rotation[0, 0])
        targets.append(pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, yaw), M.translation * [1.0, 1.0, 0.0]))
    branches = NumericalIK().start_branches_many(robot, targets, TaskSpace.PLANAR)
    assert [len(b) for b in branches] == [2] * len(targets)
