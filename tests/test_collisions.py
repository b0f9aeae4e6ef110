"""Self-collisions of the real arms (mag.feasibility.collisions) and collision shapes of objects
(mag.feasibility.shapes): example-robot-data's URDFs, meshes and SRDFs, no mocks."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from mag.exceptions import InputFileError, ModelError, UsageError
from mag.feasibility import ArmCollisions, arm_collisions, object_shape
from mag.feasibility.shapes import HULL_VOLUME_TOLERANCE, LAMINA_THICKNESS, polygon_area
from mag.inputs.objects import load_object
from mag.inputs.robot import Robot, RobotOptions, load_robot
from mag.inputs.robot_library import example_robot_data_root, resolve_named_robot

PANDA_READY = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
"""The Panda's SRDF group state ``default`` [rad]."""
PANDA_FOLDED = [0.0, 1.5, 0.0, -3.0718, 0.0, 0.0, 0.0]
"""Joint 4 at its lower limit, joint 2 folded forward: link 5 and the hand swing into links 0 and 1 [rad]."""
UR5_UP = [0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]
UR5_FOLDED = [0.0, 0.0, 3.0, 0.0, 0.0, 0.0]
"""Elbow at +3.0 rad: the forearm folds back over the upper arm, the wrist into the shoulder [rad]."""
KINOVA_ARM_UP = [1.5707, 2.618, -1.5707, 3.1415, 2.618, 0.0]
"""kinova.srdf's group state ``arm_up`` [rad] (the kinova's neutral, all zeros, is outside its limits)."""
PANDA_FINGERS = {"panda_finger_joint1": 0.035, "panda_finger_joint2": 0.01}
"""Finger joints locked away from their neutral 0 [m]: the collision model must lock them at the same values."""


def erd_share() -> str:
    """The folder that resolves example-robot-data's ``package://example-robot-data/...`` paths."""
    root = example_robot_data_root()
    assert root is not None
    return str(root.parents[1])


@pytest.fixture(scope="module")
def panda() -> tuple[Robot, ArmCollisions]:
    robot = load_robot("panda")
    return robot, arm_collisions(robot)


@pytest.fixture(scope="module")
def ur5() -> tuple[Robot, ArmCollisions]:
    robot = load_robot("ur5")
    return robot, arm_collisions(robot)


def link_names(robot: Robot) -> set[str]:
    """Names of the links (body frames) of a robot's model."""
    return {str(f.name) for f in robot.model.frames if f.type == pin.FrameType.BODY}


def pair_geometries(coll: ArmCollisions, pair: tuple[str, str]) -> list[tuple[int, int]]:
    """Geometry indices (a, b) of the checked pairs between the two links of ``pair``."""
    return [(p.first, p.second) for p in coll.geom_model.collisionPairs
            if (coll.link_of(p.first), coll.link_of(p.second)) == pair]


def world_mesh(coll: ArmCollisions, g: int) -> trimesh.Trimesh:
    """Geometry ``g``'s mesh file placed where the last query put it (geom_data.oMg) [m]."""
    go = coll.geom_model.geometryObjects[g]
    mesh = trimesh.load(go.meshPath, force="mesh")
    mesh.apply_scale(np.asarray(go.meshScale))
    mesh.apply_transform(coll.geom_data.oMg[g].homogeneous)
    return mesh


def meshes_interpenetrate(coll: ArmCollisions, q: list[float], pair: tuple[str, str]) -> bool:
    """Independent of coal: some vertex of one link's (closed) mesh lies inside the other's at ``q``."""
    coll.colliding_pairs(q)  # places the geometries at q
    for a, b in pair_geometries(coll, pair):
        ma, mb = world_mesh(coll, a), world_mesh(coll, b)
        assert ma.is_watertight and mb.is_watertight
        if ma.contains(mb.vertices).any() or mb.contains(ma.vertices).any():
            return True
    return False


# --- (a) home configurations are free ------------------------------------------------------------------------


def test_panda_and_ur5_home_configurations_are_free(panda, ur5):
    """Neutral and home poses of the Panda and the UR5 collide nowhere once the SRDF's pairs are removed."""
    for (robot, coll), name, homes in ((panda, "panda.srdf", [PANDA_READY]), (ur5, "ur5.srdf", [UR5_UP])):
        assert coll.has_geometry and coll.srdf is not None and coll.srdf.name == name and not coll.warnings
        for q in [pin.neutral(robot.model), *homes]:
            assert not coll.in_collision(q), (robot.name, q, coll.colliding_pairs(q))
            assert coll.colliding_pairs(q) == []


def test_xarm7_and_kinova_home_configurations_are_free():
    """The other bundled arms: xarm7 with its SRDF; kinova, whose SRDF disables no pair, with adjacent pairs
    removed instead (said in a warning)."""
    xarm = arm_collisions(load_robot("xarm7"))
    assert xarm.srdf is not None and not xarm.in_collision(np.zeros(7))
    kinova = arm_collisions(load_robot("kinova"))
    assert kinova.srdf is None and "disables no pair" in kinova.warnings[0] and "adjacent" in kinova.note
    q = pin.integrate(kinova.model, pin.neutral(kinova.model), np.array(KINOVA_ARM_UP))
    assert not kinova.in_collision(q), kinova.colliding_pairs(q)


# --- (b) a folded arm collides -----------------------------------------------------------------------------


@pytest.mark.parametrize("which, q_folded", [("panda", PANDA_FOLDED), ("ur5", UR5_FOLDED)])
def test_folded_arm_collides_with_itself(which, q_folded, panda, ur5):
    """Folded into itself, the arm collides; the pairs are links of the arm, and the deepest-looking pair's
    meshes really interpenetrate (a vertex inside the other mesh, by trimesh), unlike at home."""
    robot, coll = panda if which == "panda" else ur5
    assert np.all(q_folded >= robot.model.lowerPositionLimit) and np.all(q_folded <= robot.model.upperPositionLimit)
    assert coll.in_collision(q_folded)
    pairs = coll.colliding_pairs(q_folded)
    assert pairs and all(a in link_names(robot) and b in link_names(robot) for a, b in pairs), pairs
    assert all(a != b for a, b in pairs)
    pair = ("panda_link1", "panda_link5") if which == "panda" else ("upper_arm_link", "wrist_3_link")
    assert pair in pairs
    assert meshes_interpenetrate(coll, q_folded, pair)
    assert not meshes_interpenetrate(coll, PANDA_READY if which == "panda" else UR5_UP, pair)


# --- (c) the reduced model agrees with the full URDF model ----------------------------------------------------


def full_model(robot: Robot, srdf: str) -> tuple[pin.Model, pin.GeometryModel]:
    """The whole URDF (no joint locked) with its collision geometry, all pairs minus the SRDF's."""
    model = pin.buildModelFromUrdf(str(robot.source))
    geom = pin.buildGeomFromUrdf(model, str(robot.source), pin.GeometryType.COLLISION, package_dirs=[erd_share()])
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geom, srdf)
    return model, geom


def full_configuration(model: pin.Model, robot: Robot, q: np.ndarray, locked: dict[str, float]) -> np.ndarray:
    """The full model's configuration equal to the Robot's ``q`` with the locked joints at their values."""
    q_full = pin.neutral(model)
    for name, value in [*zip(robot.joint_names, q, strict=True), *locked.items()]:
        q_full[model.idx_qs[model.getJointId(name)]] = value
    return q_full


def full_link_pairs(model: pin.Model, geom: pin.GeometryModel, which: list[int] | None = None) -> set[tuple[str, str]]:
    """Link names of the full model's pairs (all, or the indices ``which``)."""
    def link(g: int) -> str:
        return str(model.frames[geom.geometryObjects[g].parentFrame].name)

    pairs = geom.collisionPairs
    return {(link(pairs[k].first), link(pairs[k].second)) for k in (range(len(pairs)) if which is None else which)}


@pytest.mark.parametrize("name, locked", [("panda", PANDA_FINGERS), ("ur5", {})])
def test_reduced_model_agrees_with_the_full_urdf_model(name, locked):
    """Random configurations within the limits (and the folded one): the reduced collision model's verdict and
    colliding pairs are pin.computeCollisions' on the whole URDF at the equivalent configuration (locked
    fingers at their non-neutral values), with the same pairs checked."""
    robot = load_robot(name, RobotOptions(locked_joints=locked) if locked else None)
    coll = arm_collisions(robot)
    model, geom = full_model(robot, str(coll.srdf))
    data, gdata = model.createData(), pin.GeometryData(geom)
    assert set(coll.checked_pairs()) == full_link_pairs(model, geom)
    rng = np.random.default_rng(7)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    samples = [rng.uniform(lo, hi) for _ in range(30)] + [np.array(PANDA_FOLDED if name == "panda" else UR5_FOLDED)]
    verdicts = []
    for q in samples:
        hit = pin.computeCollisions(model, data, geom, gdata, full_configuration(model, robot, q, locked), False)
        colliding = [k for k in range(len(geom.collisionPairs)) if gdata.collisionResults[k].isCollision()]
        assert coll.in_collision(q) == bool(hit), q
        assert set(coll.colliding_pairs(q)) == full_link_pairs(model, geom, colliding), q
        verdicts.append(bool(hit))
    assert any(verdicts) and not all(verdicts), verdicts


def test_base_placement_moves_the_geometry_not_the_verdicts(panda):
    """With a base pose, every geometry is placed at base * its unplaced placement; self-collisions stay. The
    locked finger values move the fingers' geometry."""
    _, plain = panda
    base = [0.3, -0.2, 0.5, 0.1, -0.2, 0.7]
    robot = load_robot("panda", RobotOptions(base=base, locked_joints=PANDA_FINGERS))
    placed = arm_collisions(robot)
    fingers = arm_collisions(load_robot("panda", RobotOptions(locked_joints=PANDA_FINGERS)))
    for q in (PANDA_READY, PANDA_FOLDED):
        assert placed.colliding_pairs(q) == fingers.colliding_pairs(q)
        for g in range(placed.geom_model.ngeoms):
            expected = robot.base_in_world * fingers.geom_data.oMg[g]
            assert placed.geom_data.oMg[g].isApprox(expected, 1e-9)
    # the locked values count: the left finger, opened 35 mm, reaches link 2 in the fold; closed it does not
    extra = set(fingers.colliding_pairs(PANDA_FOLDED)) - set(plain.colliding_pairs(PANDA_FOLDED))
    assert extra == {("panda_link2", "panda_leftfinger")}


def test_a_robot_of_another_urdf_is_refused(ur5):
    """A Robot whose model does not come from its source URDF: a ModelError naming the joints."""
    robot, _ = ur5
    wrong = dataclasses.replace(robot, source=resolve_named_robot("panda")[0])
    with pytest.raises(ModelError, match="shoulder_pan_joint"):
        arm_collisions(wrong)


# --- (d) the paper's 3R has no geometry ------------------------------------------------------------------------


def test_planar_3r_has_no_collision_geometry():
    robot = load_robot("planar_3r")
    coll = arm_collisions(robot)
    assert not coll.has_geometry
    assert coll.note == f"{robot.name}: no collision geometry in {robot.source.name}: collisions are not checked"
    assert not coll.in_collision(np.zeros(3)) and coll.colliding_pairs(np.zeros(3)) == []
    assert coll.first_collisions(np.zeros((4, 3))) == (-1, [])


# --- (e) the SRDF step matters -----------------------------------------------------------------------------------


def test_without_the_srdf_the_panda_collides_at_neutral(panda):
    """All pairs kept, the Panda collides at neutral (adjacent links touch at their joints; link 5's mesh reaches
    link 7's): the SRDF step is what makes (a) pass."""
    robot, coll = panda
    geom = coll.geom_model.copy()
    geom.removeAllCollisionPairs()
    geom.addAllCollisionPairs()
    gdata = pin.GeometryData(geom)
    q = pin.neutral(robot.model)
    assert pin.computeCollisions(coll.model, coll.model.createData(), geom, gdata, q, False)
    hits = {(coll.link_of(p.first), coll.link_of(p.second)) for k, p in enumerate(geom.collisionPairs)
            if gdata.collisionResults[k].isCollision()}
    assert {("panda_link1", "panda_link2"), ("panda_link5", "panda_link7")} <= hits, hits


def test_a_user_copy_of_the_panda_needs_its_meshes_and_srdf(tmp_path, monkeypatch):
    """panda.urdf copied alone: its meshes are not found (InputFileError naming the folders searched); with
    package_dirs and no SRDF, adjacent pairs are left out but link 5 and 7 still touch at neutral; with the
    SRDF given, it is the bundled Panda."""
    for var in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
        monkeypatch.delenv(var, raising=False)
    urdf = tmp_path / "panda.urdf"
    shutil.copy(resolve_named_robot("panda")[0], urdf)
    robot = load_robot(urdf, RobotOptions(ee_frame="panda_hand_tcp"))
    with pytest.raises(InputFileError, match="link0.stl could not be found.*package_dirs"):
        arm_collisions(robot)
    no_srdf = arm_collisions(robot, package_dirs=[erd_share()])
    assert no_srdf.srdf is None and "no SRDF" in no_srdf.warnings[0]
    assert ("panda_link5", "panda_link7") in no_srdf.colliding_pairs(np.zeros(7))
    assert not no_srdf.in_collision(PANDA_READY)
    srdf = resolve_named_robot("panda")[0].parents[1] / "srdf" / "panda.srdf"
    given = arm_collisions(robot, srdf=srdf, package_dirs=[erd_share()])
    assert given.srdf == srdf and not given.in_collision(np.zeros(7))
    with pytest.raises(InputFileError, match="expected an SRDF"):
        arm_collisions(robot, srdf=tmp_path / "none.srdf", package_dirs=[erd_share()])


def test_the_sidecar_names_the_srdf_and_the_mesh_folders(tmp_path, monkeypatch):
    """A user copy of the Panda with a sidecar `srdf:` and `package_dirs:` (relative to it): the collision
    model takes them (free at neutral, as the bundled Panda); a missing SRDF is a one-line sidecar error."""
    for var in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
        monkeypatch.delenv(var, raising=False)
    urdf = tmp_path / "panda.urdf"
    shutil.copy(resolve_named_robot("panda")[0], urdf)
    shutil.copy(resolve_named_robot("panda")[0].parents[1] / "srdf" / "panda.srdf", tmp_path / "arm.srdf")
    (tmp_path / "panda.yaml").write_text(f"ee_frame: panda_hand_tcp\nsrdf: arm.srdf\npackage_dirs: ['{erd_share()}']\n")
    robot = load_robot(urdf)
    assert robot.srdf == tmp_path / "arm.srdf"
    coll = arm_collisions(robot)
    assert coll.srdf == tmp_path / "arm.srdf" and not coll.in_collision(np.zeros(7))
    (tmp_path / "panda.yaml").write_text("ee_frame: panda_hand_tcp\nsrdf: missing.srdf\n")
    with pytest.raises(InputFileError, match="srdf: 'missing.srdf' not found; expected an existing file"):
        load_robot(urdf)


# --- (f) object shapes ----------------------------------------------------------------------------------------------


def test_box_and_cylinder_shapes():
    box = load_object("box")
    geom, warnings = object_shape(box)
    assert warnings == [] and np.isclose(geom.computeVolume(), np.prod(box.size))
    assert np.allclose(2 * np.asarray(geom.halfSide), box.size)
    cyl = load_object("cylinder")
    geom, warnings = object_shape(cyl)
    radius, length = cyl.size
    assert warnings == [] and geom.radius == radius and np.isclose(2 * geom.halfLength, length)
    geom.computeLocalAABB()  # the axis is z, as in mag.inputs.objects
    assert np.allclose(np.asarray(geom.aabb_local.max_), [radius, radius, length / 2])


def test_polygon_shapes():
    """A convex outline is extruded as is (volume area x thickness); the L-shape is not convex: warned, hull used."""
    rect = load_object("rectangle")
    geom, warnings = object_shape(rect, thickness=0.05)
    assert warnings == [] and np.isclose(geom.computeVolume(), polygon_area(np.asarray(rect.outline)) * 0.05)
    geom.computeLocalAABB()
    assert np.isclose(geom.aabb_local.max_[2], 0.025) and np.isclose(geom.aabb_local.min_[2], -0.025)
    l_shape = load_object("l_shape")
    geom, warnings = object_shape(l_shape)
    assert len(warnings) == 1 and "not convex" in warnings[0] and "l_shape" in warnings[0]
    assert np.isclose(geom.computeVolume(), 0.99 * LAMINA_THICKNESS)  # hull of the 1.5 x 0.9 L: 1.35 - 0.6 * 0.6
    with pytest.raises(UsageError, match="thickness"):
        object_shape(rect, thickness=0.0)


def test_mesh_shapes(tmp_path):
    """A box mesh off its origin and scaled: its hull, centred on the COM, without warning; a ring (a hole): warned."""
    trimesh.creation.box(extents=(0.3, 0.2, 0.1)).apply_translation((1.0, 2.0, 3.0)).export(tmp_path / "b.stl")
    (tmp_path / "b.yaml").write_text("name: meshbox\nshape: mesh\nfile: b.stl\ndensity: 1000\nscale: 2\n")
    geom, warnings = object_shape(load_object(tmp_path / "b.yaml"))
    assert warnings == [] and np.isclose(geom.computeVolume(), 0.6 * 0.4 * 0.2, rtol=1e-5)
    points = np.asarray(geom.points())
    assert np.allclose(points.max(axis=0), [0.3, 0.2, 0.1], atol=1e-6)
    assert np.allclose(points.min(axis=0), [-0.3, -0.2, -0.1], atol=1e-6)
    trimesh.creation.annulus(r_min=0.05, r_max=0.1, height=0.1).export(tmp_path / "ring.stl")
    (tmp_path / "r.yaml").write_text("name: ring\nshape: mesh\nfile: ring.stl\ndensity: 1000\n")
    geom, warnings = object_shape(load_object(tmp_path / "r.yaml"))
    assert len(warnings) == 1 and "ring.stl" in warnings[0] and f"{100 * HULL_VOLUME_TOLERANCE:g} %" in warnings[0]


# --- (g) the first collision on a path --------------------------------------------------------------------------------


def test_first_collision_on_a_path_into_the_fold(panda):
    """From the ready pose to the fold: the first colliding sample, free just before, and its pairs."""
    _, coll = panda
    qs = np.linspace(PANDA_READY, PANDA_FOLDED, 60)
    k, pairs = coll.first_collisions(qs)
    assert 0 < k < len(qs) - 1
    assert not any(coll.in_collision(q) for q in qs[:k]) and coll.in_collision(qs[k])
    assert pairs == coll.colliding_pairs(qs[k]) and pairs
    assert coll.first_collisions(qs[:k]) == (-1, [])
    assert coll.first_collisions(qs[k:])[0] == 0
    with pytest.raises(UsageError, match=r"expected \(K, 7\)"):
        coll.first_collisions(qs[:, :6])
    with pytest.raises(UsageError, match="expected 7 finite values"):
        coll.in_collision([0.0] * 6)

