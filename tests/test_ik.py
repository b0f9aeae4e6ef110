"""Analytic 3R IK and differential kinematics: poses reached, branch signs, rates vs finite differences."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from mag.inputs.candidates import Candidate
from mag.inputs.task import Task, TaskSpace
from mag.physics.angles import continuous_path, wrap_to_pi
from mag.physics.ik import Analytic3R
from mag.physics.kinematics import checked_pseudo_inverse, ee_trajectory, joint_motion, singular_value_ratio


def _ee_path(task, r_p=(0.2, -0.1, 0.0)):
    return ee_trajectory(task.sample(), Candidate(id=1, r_p=np.array(r_p)))


def test_both_branches_reach_the_pose(arm, paper_task):
    """Each branch's q puts the tool frame at the EE target to 1e-9 (FK round trip)."""
    ee = _ee_path(paper_task)
    data = arm.model.createData()
    for branch in Analytic3R().branches(arm, ee, TaskSpace.PLANAR):
        assert branch.feasible
        for k in range(0, len(ee.t), 10):
            pin.framesForwardKinematics(arm.model, data, branch.q[k])
            M = data.oMf[arm.ee_frame_id]
            np.testing.assert_allclose(M.translation, ee.p[k], atol=1e-9)
            np.testing.assert_allclose(M.rotation, ee.R[k], atol=1e-9)


def test_branch_signs(arm, paper_task):
    """The positive branch has theta2 <= 0, the negative theta2 >= 0 (docs/method.md#analytic-3r-ik)."""
    ee = _ee_path(paper_task)
    pos, neg = Analytic3R().branches(arm, ee, TaskSpace.PLANAR)
    assert (pos.name, neg.name) == ("positive", "negative")
    assert np.all(wrap_to_pi(pos.q[:, 1]) <= 0) and np.all(wrap_to_pi(neg.q[:, 1]) >= 0)


def test_first_sample_wrapped_and_path_continuous(arm, paper_task):
    """q(0) lies in (-pi, pi] and no joint jumps by more than pi between samples."""
    ee = _ee_path(paper_task)
    for branch in Analytic3R().branches(arm, ee, TaskSpace.PLANAR):
        assert np.all(branch.q[0] > -np.pi) and np.all(branch.q[0] <= np.pi)
        assert np.all(np.abs(np.diff(branch.q, axis=0)) < np.pi)


def test_continuous_path_unwraps():
    """A wrapped angle sequence crossing pi is made continuous from a wrapped start."""
    raw = np.array([[3.0], [3.1], [-3.1], [-3.0]])
    out = continuous_path(raw)
    assert np.all(np.diff(out[:, 0]) > 0)
    assert out[0, 0] == pytest.approx(3.0)
    assert wrap_to_pi(np.array([np.pi, -np.pi]))[1] == pytest.approx(np.pi)


def test_unreachable_sample_makes_branch_infeasible(arm, paper_task):
    """A grasp point that puts the wrist beyond L1 + L2 gives an 'unreachable' reason."""
    ee = _ee_path(paper_task, r_p=(-1.5, 0.8, 0.0))
    for branch in Analytic3R().branches(arm, ee, TaskSpace.PLANAR):
        assert not branch.feasible and branch.reason.text.startswith("unreachable at t =")


def test_rates_match_finite_differences_of_the_joint_path(arm, paper_task):
    """qd and qdd from J^-1 v and J^-1 (a - Jdot qd) match central differences of q(t) on a fine grid."""
    fine = dataclasses.replace(paper_task, samples=4001)
    ee = _ee_path(fine)
    dt = fine.duration / (fine.samples - 1)
    for branch in Analytic3R().branches(arm, ee, TaskSpace.PLANAR):
        motion = joint_motion(arm, branch.q, ee, TaskSpace.PLANAR)
        qd_fd = (branch.q[2:] - branch.q[:-2]) / (2 * dt)
        qdd_fd = (branch.q[2:] - 2 * branch.q[1:-1] + branch.q[:-2]) / dt**2
        np.testing.assert_allclose(motion.qd[1:-1], qd_fd, atol=1e-6)
        np.testing.assert_allclose(motion.qdd[1:-1], qdd_fd, atol=1e-4)


def test_task_jacobian_maps_qd_to_ee_twist(arm, paper_task):
    """J qd = v_ee on the planar rows (vx, vy, wz), and the arm is at rest at both path ends."""
    ee = _ee_path(paper_task)
    branch = Analytic3R().branches(arm, ee, TaskSpace.PLANAR)[0]
    motion = joint_motion(arm, branch.q, ee, TaskSpace.PLANAR)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", motion.J, motion.qd), ee.twist[:, [0, 1, 5]], atol=1e-12)
    assert np.all(motion.qd[[0, -1]] == pytest.approx(0.0, abs=1e-15))


def test_ee_trajectory_of_rotating_object():
    """v_ee = v + w x R r_p and a_ee adds alpha x R r_p + w x (w x R r_p) (docs/method.md#end-effector-path)."""
    task = Task(name="spin", space=TaskSpace.PLANAR, p0=np.array([1.0, 1.0, 0.0]), p1=np.array([1.0, 1.0, 0.0]),
                R0=np.eye(3), R1=pin.rpy.rpyToMatrix(0, 0, 1.0), duration=1.0, samples=11,
                gravity=np.array([0, -9.81, 0]))
    path = task.sample()
    ee = ee_trajectory(path, Candidate(id=1, r_p=np.array([0.5, 0.0, 0.0])))
    k = 5
    r = path.R[k] @ np.array([0.5, 0.0, 0.0])
    w = path.omega[k]
    np.testing.assert_allclose(ee.twist[k, :3], np.cross(w, r))
    np.testing.assert_allclose(ee.accel[k, :3], np.cross(path.alpha[k], r) + np.cross(w, np.cross(w, r)))
    # position by finite differences of the sampled rotation
    fine = dataclasses.replace(task, samples=20001).sample()
    dtf = 1.0 / 20000
    i = 10000
    Rdot = (fine.R[i + 1] - fine.R[i - 1]) / (2 * dtf)
    W = Rdot @ fine.R[i].T
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], fine.omega[i], atol=1e-6)


def test_checked_pseudo_inverse_flags_singular_matrices():
    """Regular, near-singular (ratio 1e-11) and exactly singular Jacobians are told apart, square and wide."""
    rng = np.random.default_rng(9)
    U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    regular = rng.normal(size=(3, 3))
    near = U @ np.diag([1.0, 0.5, 1e-11]) @ V.T
    exact = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]])
    J = np.stack([regular, near, exact])
    J_sharp, ratio, ok = checked_pseudo_inverse(J)
    np.testing.assert_array_equal(ok, [True, False, False])
    np.testing.assert_allclose(J_sharp[0], np.linalg.inv(regular))
    assert ratio[0] <= singular_value_ratio(regular[None])[0] + 1e-15
    assert ratio[1] == pytest.approx(1e-11, rel=1e-3)
    wide = rng.normal(size=(2, 3, 7))
    Jw, _, okw = checked_pseudo_inverse(wide)
    assert okw.all()
    np.testing.assert_allclose(Jw, np.linalg.pinv(wide), atol=1e-12)
