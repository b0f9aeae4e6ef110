"""The per-thread cache of collision models (mag.scoring.series.collision_model) keys a model by everything it is
built from: two robots of one URDF with another mount, lock, gripper, SRDF or mesh folder get their own (a scene
evaluated after another in one process reused the first one's, found by a hunt helper)."""

from __future__ import annotations

import numpy as np

import mag
from mag.feasibility.path_check import MOUNT_NAME, path_collisions
from mag.inputs.robot import RobotOptions
from mag.scoring.series import collision_model


def test_a_robot_with_another_mount_gets_its_own_model_and_results():
    """The UR5 with and without its mount plane, in either order in one process: the plane's model names it, the
    other has none, and each evaluation is the same whatever ran before it."""
    box, task = mag.load_object("box"), mag.load_task("spatial_line")
    plane, none = mag.load_robot("ur5"), mag.load_robot("ur5", RobotOptions(mount="none"))
    assert MOUNT_NAME in collision_model(plane, box, ()).names
    assert MOUNT_NAME not in collision_model(none, box, ()).names
    first = mag.evaluate(plane, box, task)
    without = mag.evaluate(none, box, task)
    again = mag.evaluate(plane, box, task)
    assert any(MOUNT_NAME in r for r in first.reasons) and not any(MOUNT_NAME in r for r in without.reasons)
    assert without.feasible.sum() > first.feasible.sum()
    np.testing.assert_array_equal(first.reasons, again.reasons)
    np.testing.assert_array_equal(first.MAG, again.MAG)


def test_a_robot_locked_at_another_value_gets_its_own_model():
    """The Panda with joint 1 locked at 0 and at 2.5 rad: each cached model places the arm's geometries as a model
    built afresh for that lock does (the locked joint's links turn with it)."""
    box = mag.load_object("box")
    robots = [mag.load_robot("panda", RobotOptions(locked_joints={"panda_joint1": v})) for v in (0.0, 2.5)]
    models = [collision_model(r, box, ()) for r in robots]
    assert models[0] is not models[1]
    def placements(m):  # noqa: ANN001, ANN202 - a PathCollisions: its arm's joints and geometries on them
        arm = m.arm.model
        return [arm.jointPlacements[j].homogeneous for j in range(arm.njoints)] + \
            [go.placement.homogeneous for go in m.geom_model.geometryObjects]

    for robot, model in zip(robots, models, strict=True):
        fresh = path_collisions(robot, box)
        assert model.names == fresh.names
        for a, b in zip(placements(model), placements(fresh), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)
    moved = [np.abs(a - b).max() for a, b in zip(placements(models[0]), placements(models[1]), strict=True)]
    assert max(moved) > 0.1
