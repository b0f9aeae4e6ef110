"""Obstacles overlapping the arm's base link (docs/method.md#collisions): the base is fixed, so an obstacle inside it
collides at every configuration; a table the base stands on does not count. Whether an obstacle is inside the base
comes from coal on the URDF's own base collision mesh, placed by Pinocchio on the full model (not mag's collision
model)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import error_line, run_cli

import mag
from mag.feasibility.path_check import path_collisions
from mag.inputs.environment import Obstacle
from mag.inputs.robot_library import example_robot_data_root, resolve_named_robot
from mag.reasons import ReasonKind


def _base_mesh(robot: str, link: str) -> tuple[coal.CollisionGeometry, coal.Transform3s]:
    """The collision mesh of ``link`` in the named robot's URDF and its world placement at the neutral pose."""
    urdf, _ = resolve_named_robot(robot)
    full = pin.buildModelFromUrdf(str(urdf))
    share = str(example_robot_data_root().parents[1])
    geom = pin.buildGeomFromUrdf(full, str(urdf), pin.COLLISION, package_dirs=[share])
    data, gdata = full.createData(), pin.GeometryData(geom)
    pin.forwardKinematics(full, data, pin.neutral(full))
    pin.updateGeometryPlacements(full, data, geom, gdata)
    g = next(g for g, go in enumerate(geom.geometryObjects) if full.frames[go.parentFrame].name == link)
    return geom.geometryObjects[g].geometry, coal.Transform3s(gdata.oMg[g].rotation, gdata.oMg[g].translation)


def _box(name: str, size: tuple[float, float, float], centre: list[float]) -> Obstacle:
    return Obstacle(name=name, shape="box", size=size, pose=pin.SE3(np.eye(3), np.array(centre)))


def _collide(mesh: coal.CollisionGeometry, at: coal.Transform3s, ob: Obstacle) -> bool:
    box = coal.Box(*ob.size)
    return bool(coal.collide(mesh, at, box, coal.Transform3s(ob.pose.rotation, ob.pose.translation),
                             coal.CollisionRequest(), coal.CollisionResult()))


def test_an_obstacle_inside_the_base_link_makes_every_pair_collide_at_the_start(tmp_path):
    """A 10 cm crate 3-13 cm above the Panda's mount plane, inside panda_link0 (coal on the URDF's mesh): every path
    collides at its first sample, panda_link0 and the crate named, a note says so, and the CLI's one-line error
    ends with it. The same crate 0.6 m to the side, clear of the base (coal), changes nothing."""
    panda, box, task = mag.load_robot("panda"), mag.load_object("box"), mag.load_task("spatial_line")
    mesh, at = _base_mesh("panda", "panda_link0")
    crate = _box("crate", (0.1, 0.1, 0.1), [0.0, 0.0, 0.08])
    aside = _box("crate", (0.1, 0.1, 0.1), [0.0, -0.6, 0.08])
    assert _collide(mesh, at, crate) and not _collide(mesh, at, aside)
    path = task.sample()
    q = np.tile(pin.neutral(panda.model), (len(path.t), 1))
    model = path_collisions(panda, box, [crate])
    reason = model.base_overlap
    assert reason is not None and reason.kind is ReasonKind.COLLISION
    assert reason.bodies == (("panda_link0", "obstacle crate"),) and reason.depth > 0
    assert any("obstacle crate overlaps the arm's base link panda_link0" in n for n in model.notes)
    for got in (model.first_collision(q, path.p, path.R, path.t),
                model.start_collisions(q[:2], path.t, path.p, path.R, [None, None])[1],
                model.check_path(q, np.zeros_like(q), path.t, path.p, path.R).reason):
        assert got is not None and got.bodies == reason.bodies and got.t == path.t[0]
    assert path_collisions(panda, box, [aside]).base_overlap is None
    env = tmp_path / "crate.yaml"
    env.write_text("environment:\n  - {name: crate, shape: box, size: [0.1, 0.1, 0.1], pose: {xyz: [0, 0, 0.08]}}\n")
    result = run_cli("evaluate", "--robot", "panda", "--object", "box", "--task", "spatial_line", "--environment",
                     str(env), "--out", str(tmp_path / "out.csv"))
    assert result.exit_code != 0
    line = error_line(result)
    assert "reasons: collision" in line and line.endswith(
        "obstacle crate overlaps the arm's base link panda_link0 (depth "
        f"{reason.depth * 1000:.3g} mm): every configuration collides with it; move the obstacle or the base "
        "(docs/method.md#collisions)")
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize(("robot", "link", "top"), [("ur5", "base_link", 0.0), ("ur5", "base_link", 0.01),
                                                   ("panda", "panda_link0", 0.0), ("xarm7", "link_base", 0.0)])
def test_a_table_the_base_stands_on_is_not_an_overlap_unless_the_base_sinks_into_it(robot, link, top):
    """The UR5's base mesh reaches 3 mm below its mount plane, so coal finds it in a table whose top is that plane:
    that table is what the base stands on, not an overlap, and the arm still has feasible grasps. A table 1 cm
    higher, with the base sunk into it, is an overlap naming base_link and the table. The Panda's and the xArm7's
    base meshes end on the plane (to 0.03 mm): touching a table there is no overlap either."""
    arm, box = mag.load_robot(robot), mag.load_object("box")
    mesh, at = _base_mesh(robot, link)
    table = _box("table", (1.0, 1.0, 0.1), [0.0, 0.0, top - 0.05])
    model = path_collisions(arm, box, [table])
    if top > 0:
        assert _collide(mesh, at, table)
        assert model.base_overlap is not None and model.base_overlap.bodies == ((link, "obstacle table"),)
        return
    assert model.base_overlap is None
    if robot == "ur5":
        assert _collide(mesh, at, table)  # the mesh is in the table by 3 mm
        assert mag.evaluate(arm, box, mag.load_task("spatial_line"), environment=[table]).feasible.any()
