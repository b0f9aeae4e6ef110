"""The compiled joint-space inertia and gravity torques of a chain (mag.physics.chain_inertia) against
Pinocchio's crba, rnea and computeGeneralizedGravity, on the bundled arms and on hand-built models of
unaligned, prismatic and continuous joints, a branch included."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mag.inputs.robot import load_robot_by_name_or_path
from mag.physics.chain_inertia import ChainModel, chain_dynamics


def _payloads(rng: np.random.Generator, S: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S random payloads: masses [kg], COMs [m] and positive-definite inertias about them [kg m^2]."""
    A = rng.normal(size=(S, 3, 3))
    return rng.uniform(0.1, 2.0, S), 0.1 * rng.normal(size=(S, 3)), 0.01 * A @ np.swapaxes(A, 1, 2)


def _reference(model: pin.Model, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M by columns of RNEA (``rnea(q, 0, e_j) - g``: no triangle to fill in) and g, from Pinocchio."""
    data = model.createData()
    zero = np.zeros(model.nv)
    g = pin.computeGeneralizedGravity(model, data, q)
    M = np.array([pin.rnea(model, data, q, zero, e) - g for e in np.eye(model.nv)]).T
    return M, g


def _check(model: pin.Model, payload_joint: int, seed: int = 0, S: int = 20) -> None:
    """Every output at S random states equals Pinocchio's, alone and with the payload appended to the joint."""
    rng = np.random.default_rng(seed)
    chain = ChainModel.of(model)
    assert chain is not None
    q = np.array([pin.randomConfiguration(model) for _ in range(S)])
    mass, com, inertia = _payloads(rng, S)
    M, g, M_f, g_f = chain_dynamics(chain, q, payload_joint, mass, com, inertia)
    for k in range(S):
        fused = pin.Model(model)
        fused.inertias[payload_joint] = fused.inertias[payload_joint] + pin.Inertia(mass[k], com[k], inertia[k])
        for got_M, got_g, ref_model in ((M, g, model), (M_f, g_f, fused)):
            ref_M, ref_g = _reference(ref_model, q[k])
            assert np.abs(got_M[k] - ref_M).max() <= 1e-12 * np.abs(ref_M).max()
            assert np.abs(got_g[k] - ref_g).max() <= 1e-12 * max(np.abs(ref_g).max(), 1.0)
        crba = pin.crba(model, model.createData(), q[k])
        if all(model.parents[j] == j - 1 for j in range(1, model.njoints)):  # a chain: crba's upper triangle
            assert np.abs(M[k] - (np.triu(crba) + np.triu(crba, 1).T)).max() <= 1e-12 * np.abs(crba).max()


@pytest.mark.parametrize("name", ["ur5", "panda", "xarm7", "planar_3r"])
def test_bundled_arms(name):
    """The arms mag evaluates, their own payload joint, against RNEA's columns and (a chain) crba."""
    robot = load_robot_by_name_or_path(name)
    _check(robot.model, robot.payload_joint)


def _tree(armature: bool) -> pin.Model:
    """An unaligned revolute joint, an unaligned prismatic one, a continuous joint (q holds cos, sin), a
    prismatic branch off the first joint and a revolute joint after the continuous one, random placements and
    bodies, limits of +-1 so that random configurations are finite."""
    pin.seed(3)
    model = pin.Model()
    joints = [(0, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8]))),
              (1, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8]))),
              (2, pin.JointModelRUBZ()), (1, pin.JointModelPY()), (3, pin.JointModelRX())]
    for k, (parent, joint) in enumerate(joints):
        j = model.addJoint(parent, joint, pin.SE3.Random(), f"j{k}")
        model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    model.lowerPositionLimit[:] = -1.0
    model.upperPositionLimit[:] = 1.0
    if armature:
        model.armature = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    return model


@pytest.mark.parametrize("payload_joint", [3, 4, 5])
@pytest.mark.parametrize("armature", [False, True])
def test_tree_of_every_joint_kind(payload_joint, armature):
    """Unaligned, prismatic and continuous joints, a branch (entries of unrelated joints zero) and armature."""
    model = _tree(armature)
    assert model.nq == model.nv + 1
    _check(model, payload_joint, seed=payload_joint)


def test_other_joints_are_left_to_pinocchio():
    """A spherical joint (nv = 3) is not a 1-DoF chain: ChainModel.of declines it (mag then loops crba)."""
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert ChainModel.of(model) is None
    assert ChainModel.of(load_robot_by_name_or_path("ur5").model) is not None
