"""The Jacobian's time derivative and the classical bias from the Jacobian's columns (mag/physics/chain_rates.py).

Checked against Pinocchio (``forwardKinematics(q, qd, 0)`` + ``getFrameClassicalAcceleration``,
``computeJointJacobiansTimeVariation``) and against a central difference of Pinocchio's Jacobian.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mag.inputs.robot import Robot, load_robot_by_name_or_path
from mag.inputs.task import TaskSpace
from mag.physics.chain_rates import chain_bias, chain_jacobian_rate, is_one_dof_chain
from mag.physics.kinematics import (
    LWA,
    classical_bias,
    frame_jacobians,
    jacobian_time_derivatives,
    pinocchio_classical_bias,
    pinocchio_jacobian_time_derivatives,
)


def _states(model: pin.Model, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random configurations (within +-pi on bounded joints) and velocities."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.lowerPositionLimit), -np.pi, -1.0)
    hi = np.where(np.isfinite(model.upperPositionLimit), np.pi, 1.0)
    q = np.array([pin.randomConfiguration(model, lo, hi) for _ in range(count)])
    return q, rng.normal(size=(count, model.nv))


def _jacobians(model: pin.Model, fid: int, q: np.ndarray) -> np.ndarray:
    data = model.createData()
    return np.array([pin.computeFrameJacobian(model, data, x, fid, LWA) for x in q])


def _pinocchio_bias(model: pin.Model, fid: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    data = model.createData()
    out = []
    for x, v in zip(q, qd, strict=True):
        pin.forwardKinematics(model, data, x, v, np.zeros(model.nv))
        out.append(pin.getFrameClassicalAcceleration(model, data, fid, LWA).vector)
    return np.array(out)


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova", "xarm7"])
def test_bias_and_jacobian_rate_match_pinocchio_on_the_named_arms(name):
    """On real arms (kinova: continuous joints, nq != nv) both identities give Pinocchio's values to 1e-12."""
    robot = load_robot_by_name_or_path(name)
    assert is_one_dof_chain(robot.model)
    q, qd = _states(robot.model, 300, seed=3)
    J6 = frame_jacobians(robot, q)
    bias = pinocchio_classical_bias(robot, q, qd, TaskSpace.SPATIAL)
    scale = np.abs(bias).max()
    np.testing.assert_allclose(chain_bias(J6, qd), bias, rtol=0, atol=1e-13 * scale)
    rate = pinocchio_jacobian_time_derivatives(robot, q, qd, TaskSpace.SPATIAL)
    np.testing.assert_allclose(chain_jacobian_rate(J6, qd), rate, rtol=0, atol=1e-13 * np.abs(rate).max())
    # the dispatching entry points take the column route here, task rows included
    np.testing.assert_allclose(classical_bias(robot, q, qd, TaskSpace.PLANAR, J6), bias[:, [0, 1, 5]],
                               rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(jacobian_time_derivatives(robot, q, qd, TaskSpace.PLANAR, J6), rate[:, [0, 1, 5]],
                               rtol=0, atol=1e-13 * np.abs(rate).max())


def _mixed_chain() -> tuple[pin.Model, int]:
    """R(unaligned) - P(unaligned) - side branch off joint 1 - R(z) - P(x) - R(unaligned), tool frame offset."""
    rng = np.random.default_rng(11)
    model = pin.Model()

    def placement() -> pin.SE3:
        return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.3, size=3))

    def unit() -> np.ndarray:
        a = rng.normal(size=3)
        return a / np.linalg.norm(a)

    def add(parent: int, joint: pin.JointModel, name: str) -> int:
        j = model.addJoint(parent, joint, placement(), name)
        model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
        return j

    j1 = add(0, pin.JointModelRevoluteUnaligned(unit()), "r1")
    j2 = add(j1, pin.JointModelPrismaticUnaligned(unit()), "p2")
    add(j1, pin.JointModelRY(), "side")  # not an ancestor of the tool frame: a zero column
    j4 = add(j2, pin.JointModelRZ(), "r4")
    j5 = add(j4, pin.JointModelPX(), "p5")
    j6 = add(j5, pin.JointModelRevoluteUnaligned(unit()), "r6")
    fid = model.addFrame(pin.Frame("tool", j6, 0, placement(), pin.FrameType.OP_FRAME))
    return model, fid


def test_identities_hold_with_prismatic_joints_and_a_side_branch():
    """Unaligned revolute and prismatic joints, and a joint off the tool's chain, to 1e-12."""
    model, fid = _mixed_chain()
    assert is_one_dof_chain(model)
    q, qd = _states(model, 200, seed=5)
    J6 = _jacobians(model, fid, q)
    assert np.all(J6[:, :, 2] == 0.0)  # the side joint
    bias = _pinocchio_bias(model, fid, q, qd)
    np.testing.assert_allclose(chain_bias(J6, qd), bias, rtol=0, atol=1e-12 * np.abs(bias).max())
    rate = chain_jacobian_rate(J6, qd)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", rate, qd), bias, rtol=0, atol=1e-12 * np.abs(bias).max())


def test_jacobian_rate_is_the_central_difference_of_the_jacobian():
    """d/dt J along q + t qd, by a central difference of Pinocchio's Jacobian (independent of its time variation)."""
    model, fid = _mixed_chain()
    q, qd = _states(model, 20, seed=9)
    h = 1e-6
    fd = np.array([(_jacobians(model, fid, [pin.integrate(model, x, h * v)])[0]
                    - _jacobians(model, fid, [pin.integrate(model, x, -h * v)])[0]) / (2 * h)
                   for x, v in zip(q, qd, strict=True)])
    np.testing.assert_allclose(chain_jacobian_rate(_jacobians(model, fid, q), qd), fd, rtol=0, atol=2e-8)


def _with_joint(kind: str) -> tuple[Robot, int]:
    """A two-joint arm whose first joint is a ball (spherical) or a composite of two revolute axes."""
    model = pin.Model()
    first = pin.JointModelSpherical() if kind == "ball" else pin.JointModelComposite()
    if kind == "composite":
        first.addJoint(pin.JointModelRX())
        first.addJoint(pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, 0.1, 0.0])))
    j1 = model.addJoint(0, first, pin.SE3.Identity(), kind)
    model.appendBodyToJoint(j1, pin.Inertia.Random(), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.4])), "elbow")
    model.appendBodyToJoint(j2, pin.Inertia.Random(), pin.SE3.Identity())
    fid = model.addFrame(pin.Frame("tool", j2, 0, pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.0])),
                                   pin.FrameType.OP_FRAME))
    robot = Robot(name=kind, model=model, data=model.createData(), ee_frame="tool", ee_frame_id=fid,
                  payload_joint=j2, arm_inertia=model.inertias[j2].copy())
    return robot, fid


@pytest.mark.parametrize("kind", ["ball", "composite"])
def test_other_joint_kinds_take_pinocchio(kind):
    """Joint kinds outside the list (a ball joint breaks the column identities) go through Pinocchio's loops."""
    robot, fid = _with_joint(kind)
    model = robot.model
    assert not is_one_dof_chain(model)
    q, qd = _states(model, 50, seed=2)
    J6 = frame_jacobians(robot, q)
    bias = _pinocchio_bias(model, fid, q, qd)
    if kind == "ball":
        assert np.abs(chain_bias(J6, qd) - bias).max() > 1e-3  # the identities do not apply here
    np.testing.assert_allclose(classical_bias(robot, q, qd, TaskSpace.SPATIAL, J6), bias, rtol=0, atol=1e-12)
    np.testing.assert_allclose(jacobian_time_derivatives(robot, q, qd, TaskSpace.SPATIAL, J6),
                               pinocchio_jacobian_time_derivatives(robot, q, qd, TaskSpace.SPATIAL),
                               rtol=0, atol=1e-12)


def test_joint_motion_takes_the_column_route_on_urdf_arms(monkeypatch):
    """Square, held-joint and minimum-norm rates on URDF arms never call the per-state Pinocchio loops."""
    import mag.physics.kinematics as kinematics

    def refuse(*args, **kwargs):
        raise AssertionError("per-state Pinocchio loop called")

    monkeypatch.setattr(kinematics, "pinocchio_classical_bias", refuse)
    monkeypatch.setattr(kinematics, "pinocchio_jacobian_time_derivatives", refuse)
    rng = np.random.default_rng(8)
    for name in ("ur5", "panda", "xarm7"):
        robot = load_robot_by_name_or_path(name)
        q, _ = _states(robot.model, 20, seed=4)
        twist, accel = rng.normal(size=(20, 6)), rng.normal(size=(20, 6))
        if robot.nv == 6:
            motion = kinematics.joint_motion_stacked(robot, q, twist, accel, TaskSpace.SPATIAL)
        else:
            held = np.zeros(robot.nv, dtype=bool)
            held[-1] = True
            motion = kinematics.joint_motion_held(robot, q, twist, accel, TaskSpace.SPATIAL, held)
            wide = kinematics.joint_motion_stacked(robot, q, twist, accel, TaskSpace.SPATIAL, q[::-1].copy())
            assert np.isfinite(wide.qdd).any()
        assert np.isfinite(motion.qdd).any()


def test_shapes_are_checked():
    """Jacobians without their six rows, or rates of another size, are refused."""
    with pytest.raises(ValueError, match=r"expected \(M, 6, n\) Jacobians"):
        chain_bias(np.zeros((4, 3, 6)), np.zeros((4, 6)))
    with pytest.raises(ValueError, match=r"expected \(M, 6, n\) Jacobians"):
        chain_jacobian_rate(np.zeros((4, 6, 6)), np.zeros((4, 7)))
