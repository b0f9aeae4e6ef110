"""General arms from example-robot-data: numerical IK branches, spatial tasks, redundancy, dynamics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.inputs.candidates import surface_candidates
from mag.inputs.robot import clear_payload, load_robot_by_name_or_path, set_payload
from mag.inputs.task import TaskSpace
from mag.physics.ik import Analytic3R, solver_for
from mag.physics.ik.numerical import NumericalIK
from mag.physics.kinematics import LWA, ee_trajectory, jacobian_time_derivatives, joint_motion_held


@pytest.fixture(scope="module", params=["panda", "ur5"])
def arm_case(request, box, spatial_task):
    robot = load_robot_by_name_or_path(request.param)
    cands = surface_candidates(box)
    top = [c for c in cands if c.R_g[2, 2] < -0.99][:1] + [cands[2]]  # a top grasp and a side grasp
    ev = mag.evaluate(robot, box, spatial_task, candidates=top)
    return robot, top, ev


def test_named_arms_load_with_the_chain_only():
    """Named robots load offline; the Panda's fingers are locked, leaving its 7 arm joints."""
    panda = load_robot_by_name_or_path("panda")
    assert panda.nv == 7 and panda.ee_frame == "panda_hand_tcp"
    assert all("finger" not in n for n in panda.joint_names)
    for name, dof in (("ur3", 6), ("ur5", 6), ("ur10", 6), ("xarm7", 7), ("kinova", 6), ("z1", 6)):
        assert load_robot_by_name_or_path(name).nv == dof


def test_armature_survives_reduction():
    """An armature given for the reduced Panda is kept on its 7 joints."""
    panda = load_robot_by_name_or_path("panda", mag.RobotOptions(armature=0.25))
    np.testing.assert_array_equal(panda.model.armature, np.full(7, 0.25))


def test_numerical_ik_finds_the_analytic_3r_branches(arm, paper_task):
    """On the 3R arm the numerical solver finds the analytic solver's two branches, to 1e-8."""
    ee = ee_trajectory(paper_task.sample(), mag.Candidate(id=1, r_p=np.array([0.3, -0.1, 0.0])))
    analytic = Analytic3R().branches(arm, ee, TaskSpace.PLANAR)
    numerical = NumericalIK().branches(arm, ee, TaskSpace.PLANAR)
    assert len(numerical) == 2 and all(b.feasible for b in numerical)
    for nb in numerical:
        assert min(np.abs(nb.q - ab.q).max() for ab in analytic) < 1e-8


def test_ik_solutions_reach_the_targets(arm_case, spatial_task):
    """Every feasible branch's q puts the tool frame on the EE target to 1e-8 at every sample."""
    robot, cands, ev = arm_case
    path = spatial_task.sample()
    data = robot.model.createData()
    assert ev.feasible.sum() >= 2
    for i in np.flatnonzero(ev.feasible):
        ee = ee_trajectory(path, {c.id: c for c in cands}[int(ev.ids[i])])
        for k in range(0, len(path.t), 5):
            pin.framesForwardKinematics(robot.model, data, ev.q[i, k])
            M = data.oMf[robot.ee_frame_id]
            assert np.abs(M.translation - ee.p[k]).max() < 1e-8
            assert np.abs(pin.log3(M.rotation.T @ ee.R[k])).max() < 1e-8


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_branch_counts_do_not_depend_on_the_seed(name, box, spatial_task):
    """Two random seeds give the same number of branches (and the same starting postures)."""
    robot = load_robot_by_name_or_path(name)
    ee = ee_trajectory(spatial_task.sample(), surface_candidates(box)[7])
    target = pin.SE3(ee.R[0], ee.p[0])
    a = NumericalIK(seed=0).start_branches(robot, target, TaskSpace.SPATIAL)
    b = NumericalIK(seed=1).start_branches(robot, target, TaskSpace.SPATIAL)
    assert len(a) == len(b) >= 1
    np.testing.assert_allclose(np.array(a), np.array(b), atol=1e-3)


def test_D_for_a_redundant_arm_matches_an_independent_computation(box, spatial_task):
    """D of the Panda's 6x7 J* equals sqrt(det(J* J*^T)) from Pinocchio's Jacobian and an explicit inverse."""
    robot = load_robot_by_name_or_path("panda")
    cand = surface_candidates(box)[7]
    ev = mag.evaluate(robot, box, spatial_task, candidates=[cand])
    i = int(np.flatnonzero(ev.feasible)[0])
    path = spatial_task.sample()
    data = robot.model.createData()
    for k in (0, 17, 40):
        J = pin.computeFrameJacobian(robot.model, data, ev.q[i, k], robot.ee_frame_id, LWA)
        r = path.R[k] @ cand.r_p
        G = np.block([[np.eye(3), np.zeros((3, 3))], [pin.skew(r), np.eye(3)]])
        J_star = np.linalg.inv(G.T) @ J
        assert J_star.shape == (6, 7)
        assert ev.Dm[i, k] == pytest.approx(np.sqrt(np.linalg.det(J_star @ J_star.T)), rel=1e-9)


@pytest.mark.parametrize("solver", ["eaik", "numerical"])
def test_redundant_joint_path_is_consistent_with_rates(box, spatial_task, solver):
    """For the Panda (EAIK or numerical IK), central differences of q(t) match qd, and of qd match qdd;
    the held redundancy joint does not move and J qd is the EE twist."""
    robot = load_robot_by_name_or_path("panda")
    fine = dataclasses.replace(spatial_task, samples=801)
    cand = surface_candidates(box)[7]
    ee = ee_trajectory(fine.sample(), cand)
    ik = solver_for(robot) if solver == "eaik" else NumericalIK()
    branch = next(b for b in ik.branches(robot, ee, TaskSpace.SPATIAL) if b.feasible)
    assert len(branch.held_joints) == 1
    held = np.zeros(robot.nv, dtype=bool)
    held[list(branch.held_joints)] = True
    motion = joint_motion_held(robot, branch.q, ee.twist, ee.accel, TaskSpace.SPATIAL, held)
    dt = fine.duration / (fine.samples - 1)

    def d_dt(x):  # fourth-order central differences, O(dt^4)
        return (-x[4:] + 8 * x[3:-1] - 8 * x[1:-3] + x[:-4]) / (12 * dt)

    np.testing.assert_allclose(motion.qd[2:-2], d_dt(branch.q), atol=5e-6)
    np.testing.assert_allclose(motion.qdd[2:-2], d_dt(motion.qd), atol=5e-5)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", motion.J, motion.qd), ee.twist, atol=1e-10)
    assert np.ptp(branch.q[:, list(branch.held_joints)]) == 0.0


def test_jacobian_time_derivative_is_exact():
    """d/dt J_lwa matches a finite difference of the Jacobian, and Jdot qd is the classical bias."""
    robot = load_robot_by_name_or_path("panda")
    rng = np.random.default_rng(4)
    q = pin.neutral(robot.model) + rng.uniform(-0.4, 0.4, 7)
    qd = rng.normal(size=7)
    Jdot = jacobian_time_derivatives(robot, q[None], qd[None], TaskSpace.SPATIAL)[0]
    data = robot.model.createData()
    h = 1e-6

    def J(x):
        return pin.computeFrameJacobian(robot.model, data, x, robot.ee_frame_id, LWA).copy()

    fd = (J(pin.integrate(robot.model, q, h * qd)) - J(pin.integrate(robot.model, q, -h * qd))) / (2 * h)
    np.testing.assert_allclose(Jdot, fd, atol=1e-7)
    pin.forwardKinematics(robot.model, data, q, qd, np.zeros(7))
    bias = pin.getFrameClassicalAcceleration(robot.model, data, robot.ee_frame_id, LWA).vector
    np.testing.assert_allclose(Jdot @ qd, bias, atol=1e-12)


def test_torques_equal_crba_plus_nonlinear_effects(arm_case, box, spatial_task):
    """Trace torques equal M(q) qdd + nle(q, qd) of the arm with the box fused, under the task gravity."""
    robot, cands, ev = arm_case
    i = int(np.flatnonzero(ev.feasible)[0])
    cand = {c.id: c for c in cands}[int(ev.ids[i])]
    model = robot.model
    before = model.gravity.linear.copy()
    model.gravity.linear = np.array(spatial_task.gravity)
    set_payload(robot, box.mass, -cand.R_g.T @ cand.r_p, cand.R_g.T @ box.inertia @ cand.R_g)
    try:
        data = model.createData()
        for k in (5, 25, 45):
            q, qd, qdd = ev.q[i, k], ev.qd[i, k], ev.qdd[i, k]
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            nle = pin.nonLinearEffects(model, data, q, qd)
            np.testing.assert_allclose(ev.tau[i, k], M @ qdd + nle, atol=1e-9)
    finally:
        clear_payload(robot)
        model.gravity.linear = before


def test_saturation_columns(arm_case):
    """Peak |tau| / effort and |qd| / velocity are reported for feasible pairs."""
    _, _, ev = arm_case
    f = ev.feasible
    assert np.all(np.isfinite(ev.max_tau_ratio[f])) and np.all(ev.max_tau_ratio[f] > 0)
    assert np.all(ev.saturated[f] == ((ev.max_tau_ratio[f] > 1) | (ev.max_qd_ratio[f] > 1)))


def test_spatial_task_needs_six_joints(box, spatial_task, arm):
    """A spatial task on the 3-joint arm is refused with a message naming the joint count."""
    with pytest.raises(mag.MagError, match="6 task-space rows but planar_3r has 3 joints"):
        mag.evaluate(arm, box, spatial_task)
