"""Pinocchio dynamics of the 3R arm against closed forms derived here (not A.8 as printed)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mag.inputs.robot import clear_payload, set_payload

L = (1.04, 1.04, 0.92)
MASS = (17.4, 17.4, 6.1)
IZZ = (0.539, 0.539, 0.192)
ARMATURE = 2.0
G0 = 9.81


def mass_matrix_3r(q: np.ndarray) -> np.ndarray:
    """Planar 3R mass matrix from M = sum m_i Jc_i^T Jc_i + Izz_i Jw_i^T Jw_i, written out by hand.

    COM of link i at r_i = L_i / 2; C2 = cos q2, C3 = cos q3, C23 = cos(q2 + q3); armature on the diagonal.
    """
    L1, L2, _ = L
    m1, m2, m3 = MASS
    I1, I2, I3 = IZZ
    r1, r2, r3 = L[0] / 2, L[1] / 2, L[2] / 2
    C2, C3, C23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    M11 = (I1 + I2 + I3 + m1 * r1**2 + m2 * (L1**2 + r2**2 + 2 * L1 * r2 * C2)
           + m3 * (L1**2 + L2**2 + r3**2 + 2 * L1 * L2 * C2 + 2 * L1 * r3 * C23 + 2 * L2 * r3 * C3))
    M12 = (I2 + I3 + m2 * (r2**2 + L1 * r2 * C2)
           + m3 * (L2**2 + r3**2 + L1 * L2 * C2 + L1 * r3 * C23 + 2 * L2 * r3 * C3))
    M13 = I3 + m3 * (r3**2 + L1 * r3 * C23 + L2 * r3 * C3)
    M22 = I2 + I3 + m2 * r2**2 + m3 * (L2**2 + r3**2 + 2 * L2 * r3 * C3)
    M23 = I3 + m3 * (r3**2 + L2 * r3 * C3)
    M33 = I3 + m3 * r3**2
    M = np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])
    return M + ARMATURE * np.eye(3)


def gravity_torque_3r(q: np.ndarray) -> np.ndarray:
    """Gravity torque for g = (0, -9.81, 0): dV/dq of V = g sum m_i y_ci."""
    L1, L2, _ = L
    m1, m2, m3 = MASS
    r1, r2, r3 = L[0] / 2, L[1] / 2, L[2] / 2
    c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q.sum())
    t3 = m3 * r3 * c123
    t2 = (m2 * r2 + m3 * L2) * c12 + t3
    t1 = (m1 * r1 + (m2 + m3) * L1) * c1 + t2
    return G0 * np.array([t1, t2, t3])


def test_model_carries_table_2(arm):
    """The URDF + sidecar load as Table 2: masses, armature 2.0, tool frame at the tip of link 3."""
    np.testing.assert_allclose([arm.model.inertias[j].mass for j in (1, 2, 3)], MASS)
    np.testing.assert_allclose(arm.model.armature, [ARMATURE] * 3)
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, np.zeros(3))
    np.testing.assert_allclose(data.oMf[arm.ee_frame_id].translation, [sum(L), 0, 0], atol=1e-15)


@pytest.mark.parametrize("seed", range(5))
def test_crba_matches_closed_form_mass_matrix(arm, seed):
    """Pinocchio's CRBA with armature equals the hand-derived 3R mass matrix."""
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, 3)
    M = pin.crba(arm.model, arm.model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(M, mass_matrix_3r(q), atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_rnea_is_mass_matrix_times_qdd_plus_nonlinear_effects(arm, seed):
    """RNEA(q, qd, qdd) = M(q) qdd + nle(q, qd) under the paper's gravity."""
    rng = np.random.default_rng(100 + seed)
    q, qd, qdd = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.normal(size=3)
    model = arm.model
    data = model.createData()
    before = model.gravity.linear.copy()
    model.gravity.linear = np.array([0.0, -G0, 0.0])
    try:
        tau = pin.rnea(model, data, q, qd, qdd)
        nle = pin.nonLinearEffects(model, model.createData(), q, qd)
        g = pin.rnea(model, model.createData(), q, np.zeros(3), np.zeros(3))
    finally:
        model.gravity.linear = before
    np.testing.assert_allclose(tau, mass_matrix_3r(q) @ qdd + nle, atol=1e-10)
    np.testing.assert_allclose(g, gravity_torque_3r(q), atol=1e-10)


def test_fused_payload_equals_arm_plus_object_newton_euler(arm):
    """RNEA with the object fused at -r_p equals arm RNEA + J_c^T m (a_c - g) + J_w^T (I alpha + w x I w)."""
    rng = np.random.default_rng(42)
    q, qd, qdd = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.normal(size=3)
    mass, r_p = 22.27, np.array([0.3, -0.15, 0.0])
    I_c = np.diag([0.5651, 2.9035, 3.4611])
    model = arm.model
    before = model.gravity.linear.copy()
    model.gravity.linear = np.array([0.0, -G0, 0.0])
    try:
        data = model.createData()
        tau_arm = pin.rnea(model, data, q, qd, qdd)
        # object COM as a frame on link 3: tool frame then -r_p
        tool = model.frames[arm.ee_frame_id]
        com_frame = pin.Frame("object_com", tool.parentJoint, arm.ee_frame_id,
                              tool.placement * pin.SE3(np.eye(3), -r_p), pin.FrameType.OP_FRAME)
        m2 = pin.Model(model)
        fid = m2.addFrame(com_frame)
        d2 = m2.createData()
        pin.forwardKinematics(m2, d2, q, qd, qdd)
        pin.updateFramePlacements(m2, d2)
        Jc = pin.computeFrameJacobian(m2, d2, q, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(m2, d2, fid, pin.LOCAL_WORLD_ALIGNED)
        vel = pin.getFrameVelocity(m2, d2, fid, pin.LOCAL_WORLD_ALIGNED)
        R = d2.oMf[fid].rotation
        Iw = R @ I_c @ R.T
        w, alpha = vel.angular, acc.angular
        wrench = np.concatenate([mass * (acc.linear - model.gravity.linear), Iw @ alpha + np.cross(w, Iw @ w)])
        expected = tau_arm + Jc.T @ wrench
        set_payload(arm, mass, -r_p, I_c)
        tau_fused = pin.rnea(model, model.createData(), q, qd, qdd)
    finally:
        clear_payload(arm)
        model.gravity.linear = before
    np.testing.assert_allclose(tau_fused, expected, atol=1e-9)


def test_payload_is_undone(arm):
    """clear_payload restores the arm's own inertia of the last body."""
    before = arm.model.inertias[3].copy()
    set_payload(arm, 10.0, np.array([0.1, 0.0, 0.0]), np.eye(3))
    assert arm.model.inertias[3].mass == pytest.approx(before.mass + 10.0)
    clear_payload(arm)
    assert arm.model.inertias[3].isApprox(before)
