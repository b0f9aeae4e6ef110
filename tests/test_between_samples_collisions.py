"""Collisions between samples and the clearance (docs/method.md#between-samples-collisions).

On example-robot-data's UR5 and Panda, against geometry built here from their URDFs and SRDFs with Pinocchio
and coal (not from mag's model), and against a cubic Hermite written out here."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.exceptions import UsageError
from mag.feasibility import motion_bound, path_check
from mag.feasibility.path_check import PathCollisions, path_collisions
from mag.inputs.environment import Obstacle
from mag.inputs.robot_library import example_robot_data_root
from mag.reasons import ReasonKind

ROOT = example_robot_data_root()
URDF = {"ur5": "ur_description/urdf/ur5_robot.urdf", "panda": "panda_description/urdf/panda.urdf"}
Q_A = np.array([0.0, -1.0, 1.2, -1.7, -1.57, 0.0])
"""[rad] Start of the UR5's sweep about its base (joint 1 turns by SWEEP over T)."""
SWEEP, T, K = 1.2, 1.5, 4
RATE_SCALE = np.array([1.0, 1.3, 0.7, 1.0])
"""The rates at the samples, as multiples of the chord's: the Hermite between them is not the chord."""
PLATE = 0.002
"""[m] Thickness of the plate."""


def hermite(q0, q1, v0, v1, dt, s):
    """The cubic Hermite through (q0, v0) at s = 0 and (q1, v1) at s = 1 (revolute joints, times dt)."""
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * q0 + h10 * dt * v0 + h01 * q1 + h11 * dt * v1


def own_model(name: str):
    """The arm's model and collision geometry from its URDF, with the SRDF's pairs (built here)."""
    urdf = ROOT / URDF[name]
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(ROOT.parents[1])])
    return model, geom


def sweep():
    """(q, qd, t) of the UR5's sweep: K samples, rates not along the chord."""
    t = np.linspace(0.0, T, K)
    q = np.tile(Q_A, (K, 1))
    q[:, 0] += SWEEP * t / T
    qd = np.zeros((K, 6))
    qd[:, 0] = SWEEP / T * RATE_SCALE
    return q, qd, t


def held_pose(model, q0):
    """The box's pose (p, R) in the world at q0: 5 cm beyond the UR5's flange, its thin side along the tool."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    M = data.oMf[model.getFrameId("tool0")] * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05]))
    return M.translation.copy(), M.rotation.copy()


@pytest.fixture(scope="module")
def ur5():
    return mag.load_robot("ur5"), mag.load_object("box")


@pytest.fixture(scope="module")
def plate_case(ur5):
    """A thin plate across the wrist_1 link's position at the middle of the second interval, normal to the
    link's motion there, and the collision model with it."""
    robot, box = ur5
    model, _ = own_model("ur5")
    data = model.createData()
    q, qd, t = sweep()
    q_mid = hermite(q[1], q[2], qd[1], qd[2], t[2] - t[1], 0.5)
    pin.forwardKinematics(model, data, q_mid)
    link = data.oMi[model.getJointId("wrist_1_joint")]
    centre = link.translation.copy()
    normal = np.cross([0.0, 0.0, 1.0], centre)  # the sweep about the base's z
    normal /= np.linalg.norm(normal)
    R = np.column_stack([np.cross([0.0, 0.0, 1.0], normal), [0.0, 0.0, 1.0], normal])
    plate = Obstacle(name="plate", shape="box", size=(0.06, 0.06, PLATE), pose=pin.SE3(R, centre))
    p0, R0 = held_pose(model, q[0])
    collisions = path_collisions(robot, box, [plate])
    return collisions, plate, (q, qd, t), (np.tile(p0, (K, 1)), np.tile(R0, (K, 1, 1)))


def _plate_hits(q: np.ndarray, plate: Obstacle) -> set[str]:
    """Links whose URDF collision meshes meet the plate at q (coal on geometry built here)."""
    model, geom = own_model("ur5")
    data, box = model.createData(), coal.Box(*plate.size)
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geom, geom.createData())
    gdata = pin.GeometryData(geom)
    pin.updateGeometryPlacements(model, data, geom, gdata)
    hits = set()
    for g, go in enumerate(geom.geometryObjects):
        M = gdata.oMg[g]
        request, result = coal.CollisionRequest(), coal.CollisionResult()
        if coal.collide(go.geometry, coal.Transform3s(M.rotation, M.translation), box,
                        coal.Transform3s(plate.pose.rotation, plate.pose.translation), request, result):
            hits.add(str(model.frames[go.parentFrame].name))
    return hits


def test_a_plate_crossed_between_two_samples_is_caught_there(plate_case):
    """The plate crossed only inside the second interval: check_path names the link and the plate, at a time
    strictly inside, where the Hermite written here puts that link through the plate."""
    collisions, plate, (q, qd, t), (p, R) = plate_case
    assert all(not _plate_hits(qk, plate) for qk in q)  # no sample touches it
    verdict = collisions.check_path(q, qd, t, p, R)
    reason = verdict.reason
    assert reason is not None and reason.kind is ReasonKind.COLLISION, verdict
    assert t[1] < reason.t < t[2]
    links = {a for a, b in reason.bodies if b == "obstacle plate"}
    assert links and all(b == "obstacle plate" for _, b in reason.bodies), reason.bodies
    s = (reason.t - t[1]) / (t[2] - t[1])
    q_hit = hermite(q[1], q[2], qd[1], qd[2], t[2] - t[1], s)
    assert links <= _plate_hits(q_hit, plate) and "wrist_1_link" in _plate_hits(q_hit, plate)
    assert verdict.clearance <= 0.0 and verdict.subdivisions > 0


def test_the_samples_alone_miss_the_plate(plate_case):
    """The sample-only check finds nothing on the same path: the catch above needs the interval check."""
    collisions, _, (q, _, t), (p, R) = plate_case
    assert collisions.first_collision(q, p, R, t) is None


def test_without_subdivision_the_plate_is_missed(plate_case, monkeypatch):
    """With no bisection the certification alone cannot place the collision: the plate goes unseen, so the test
    above depends on the subdivision."""
    collisions, _, (q, qd, t), (p, R) = plate_case
    monkeypatch.setattr(path_check, "MAX_BISECTIONS", 0)
    assert collisions.check_path(q, qd, t, p, R).reason is None


def _vertices(geom: pin.GeometryModel, gdata: pin.GeometryData, g: int) -> np.ndarray:
    """World vertices of geometry g (meshes: their vertices; others: none)."""
    shape = geom.geometryObjects[g].geometry
    if not isinstance(shape, coal.BVHModelBase):
        return np.zeros((0, 3))
    M = gdata.oMg[g]
    return np.asarray(shape.vertices()) @ M.rotation.T + M.translation


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_the_motion_bound_is_a_true_bound(name):
    """On random intervals (random ends, rates and duration), no vertex of any geometry moves further from its
    place at the interval's start than the bound, and no two geometries move further relative to each
    other (in their common support's frame) than the pair bound: forward kinematics at 41 points of the
    Hermite written here."""
    model, geom = own_model(name)
    data, gdata = model.createData(), pin.GeometryData(geom)
    chain = motion_bound.chain_motion(model)
    joint = np.array([go.parentJoint for go in geom.geometryObjects], dtype=np.int64)
    centre, radius = [], []
    for go in geom.geometryObjects:
        go.geometry.computeLocalAABB()
        centre.append(go.placement.act(np.asarray(go.geometry.aabb_center)))
        radius.append(go.geometry.aabb_radius)
    weights = motion_bound.geometry_weights(chain, joint, np.array(centre), np.array(radius), np.zeros(model.njoints))
    moving = np.flatnonzero(joint > 0)
    pairs = np.array([(a, b) for a in moving for b in moving if joint[a] < joint[b]], dtype=np.int64)
    pair_w = motion_bound.pair_weights(chain, weights, joint, pairs)
    rng = np.random.default_rng(11)
    s_all = np.linspace(0.0, 1.0, 41)
    worst, worst_pair = 0.0, 0.0
    for _ in range(12):
        q0, q1 = pin.randomConfiguration(model), pin.randomConfiguration(model)
        q1 = q0 + 0.3 * (q1 - q0)
        dt = rng.uniform(0.05, 0.5)
        v0, v1 = rng.normal(0.0, 1.0, model.nv), rng.normal(0.0, 1.0, model.nv)
        coef = motion_bound.hermite_coefficients(q1 - q0, dt * v0, dt * v1)
        lo, hi = motion_bound.hermite_range(coef, 0.0, 1.0)
        bound = weights.T @ np.array([(hi - lo)[chain.idx_v[j]] if j else 0.0 for j in range(model.njoints)])
        bound_pair = pair_w @ (hi - lo)
        points, frames = [], []
        for s in s_all:
            qs = hermite(q0, q1, v0, v1, dt, s)
            pin.forwardKinematics(model, data, qs)
            pin.updateGeometryPlacements(model, data, geom, gdata)
            points.append([_vertices(geom, gdata, g) for g in range(geom.ngeoms)])
            frames.append([data.oMi[j].copy() for j in range(model.njoints)])
        for g in moving:
            moved = max(np.linalg.norm(points[n][g] - points[0][g], axis=1).max(initial=0.0) for n in range(len(s_all)))
            assert moved <= bound[g] + 1e-12, (name, g, moved, bound[g])
            worst = max(worst, moved / bound[g])
        for c, (a, b) in enumerate(pairs):
            common = max(set(model.supports[int(joint[a])]) & set(model.supports[int(joint[b])]))
            rel = [[(points[n][g] - frames[n][common].translation) @ frames[n][common].rotation for g in (a, b)]
                   for n in range(len(s_all))]
            moved = sum(max(np.linalg.norm(rel[n][i] - rel[0][i], axis=1).max(initial=0.0) for n in range(len(s_all)))
                        for i in (0, 1))
            assert moved <= bound_pair[c] + 1e-12, (name, pairs[c], moved, bound_pair[c])
            worst_pair = max(worst_pair, moved / max(bound_pair[c], 1e-300))
    assert worst > 0.2 and worst_pair > 0.1  # the bound is not vacuous


def test_the_hermite_range_brackets_the_cubic():
    """hermite_range's least and largest values equal those of the cubic on a fine grid of sub-intervals."""
    rng = np.random.default_rng(5)
    coef = motion_bound.hermite_coefficients(rng.normal(size=200), rng.normal(size=200), rng.normal(size=200))
    for s0, s1 in [(0.0, 1.0), (0.2, 0.3), (0.55, 0.9)]:
        lo, hi = motion_bound.hermite_range(coef, s0, s1)
        grid = motion_bound.hermite_at(coef[:, :, None], np.linspace(s0, s1, 20001))
        np.testing.assert_allclose(lo, grid.min(axis=1), atol=1e-7)
        np.testing.assert_allclose(hi, grid.max(axis=1), atol=1e-7)
        assert np.all(lo <= grid.min(axis=1) + 1e-15) and np.all(hi >= grid.max(axis=1) - 1e-15)


def _assert_placements_are_pinocchios(model: pin.Model, count: int) -> None:
    """joint_placements at ``count`` random configurations of ``model`` equals Pinocchio's oMi (1e-12)."""
    data = model.createData()
    q = np.array([pin.randomConfiguration(model) for _ in range(count)])
    got = motion_bound.joint_placements(motion_bound.chain_motion(model), q)
    for k in range(len(q)):
        pin.forwardKinematics(model, data, q[k])
        for j in range(model.njoints):
            np.testing.assert_allclose(got[k, j], data.oMi[j].homogeneous, atol=1e-12)


def test_batched_joint_placements_equal_pinocchio():
    """joint_placements gives Pinocchio's oMi at every sample (UR5 and Panda)."""
    for name in ("ur5", "panda"):
        _assert_placements_are_pinocchios(own_model(name)[0], 5)


def test_batched_joint_placements_equal_pinocchio_on_every_joint_kind():
    """A chain built here of a revolute, a continuous (nq = 2), a prismatic and an unaligned revolute and prismatic
    joint at random placements: joint_placements gives Pinocchio's oMi (Rodrigues' three products per revolute joint,
    the axis times q for a prismatic one)."""
    rng = np.random.default_rng(3)
    model, parent = pin.Model(), 0
    kinds = [pin.JointModelRZ(), pin.JointModelRUBY(), pin.JointModelPX(),
             pin.JointModelRevoluteUnaligned(np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])),
             pin.JointModelPrismaticUnaligned(np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5]))]
    for n, kind in enumerate(kinds):
        parent = model.addJoint(parent, kind, pin.SE3(pin.exp3(rng.normal(size=3)), 0.2 * rng.normal(size=3)), f"j{n}")
    model.lowerPositionLimit[:], model.upperPositionLimit[:] = -2.0, 2.0
    _assert_placements_are_pinocchios(model, 7)


def _brute_clearance(q: np.ndarray, object_pose: pin.SE3, extra: np.ndarray | None = None) -> float:
    """The least pin.computeDistances over the pairs that count, at the samples (and at the configurations
    ``extra``, inside intervals), on geometry built here: the SRDF's self pairs, every moving link against the
    mount plane (z = 0) and against the box (held 5 cm beyond the flange), except the links on the holding joint
    (wrist_3) and the pairs on adjacent joints (the shoulder and the plane); the box against the plane only off
    the first and last interval."""
    model, geom = own_model("ur5")
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geom, str(ROOT / "ur_description/srdf/ur5.srdf"))
    for pair in list(geom.collisionPairs):
        ja, jb = geom.geometryObjects[pair.first].parentJoint, geom.geometryObjects[pair.second].parentJoint
        if model.parents[ja] == jb or model.parents[jb] == ja:
            geom.removeCollisionPair(pair)
    self_pairs = len(geom.collisionPairs)
    data = model.createData()
    holder = model.getJointId("wrist_3_joint")
    pin.forwardKinematics(model, data, q[0])
    offset = data.oMi[holder].actInv(object_pose)
    size = np.asarray(mag.load_object("box").size, dtype=float)
    obj = geom.addGeometryObject(pin.GeometryObject("box", holder, offset, coal.Box(*size)))
    plane = geom.addGeometryObject(pin.GeometryObject("plane", 0, pin.SE3.Identity(),
                                                      coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)))
    for g, go in enumerate(geom.geometryObjects[:obj]):
        if go.parentJoint != 0:
            if model.parents[go.parentJoint] != 0:
                geom.addCollisionPair(pin.CollisionPair(g, plane))
            if go.parentJoint != holder:
                geom.addCollisionPair(pin.CollisionPair(g, obj))
    geom.addCollisionPair(pin.CollisionPair(obj, plane))
    box_plane = len(geom.collisionPairs) - 1
    assert self_pairs > 0
    gdata = pin.GeometryData(geom)
    best = np.inf
    configurations = list(q) + ([] if extra is None else list(extra))
    for k, qk in enumerate(configurations):
        pin.computeDistances(model, data, geom, gdata, qk)
        d = np.array([r.min_distance for r in gdata.distanceResults])
        if k in (0, 1, len(q) - 2, len(q) - 1):
            d[box_plane] = np.inf
        best = min(best, float(d.min()))
    return best


def _hermite(q: np.ndarray, qd: np.ndarray, t: np.ndarray, at: float) -> np.ndarray:
    """The cubic Hermite through the samples' (q, qd) at time ``at`` (the textbook basis, written here)."""
    k = min(int(np.searchsorted(t, at, side="right")) - 1, len(t) - 2)
    h = t[k + 1] - t[k]
    s = (at - t[k]) / h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * q[k] + h10 * h * qd[k] + h01 * q[k + 1] + h11 * h * qd[k + 1]


def test_the_clearance_is_the_least_distance_at_the_samples(ur5):
    """On a free UR5 path (the sweep, 12 samples) the clearance equals the brute-force least distance over
    the pairs that count at the samples and where it was found (a sample or a point between), to 1e-9."""
    robot, box = ur5
    model, _ = own_model("ur5")
    t = np.linspace(0.0, T, 12)
    q = np.tile(Q_A, (len(t), 1))
    q[:, 0] += SWEEP * t / T
    q[:, 1] -= 0.3 * np.sin(np.pi * t / T)
    qd = np.zeros_like(q)
    qd[:, 0] = SWEEP / T
    qd[:, 1] = -0.3 * np.pi / T * np.cos(np.pi * t / T)
    p0, R0 = held_pose(model, q[0])
    collisions = path_collisions(robot, box, [])
    verdict = collisions.check_path(q, qd, t, np.tile(p0, (len(t), 1)), np.tile(R0, (len(t), 1, 1)))
    assert verdict.reason is None and verdict.t is not None
    extra = None if verdict.t in set(t.tolist()) else _hermite(q, qd, t, verdict.t)[None]
    assert abs(verdict.clearance - _brute_clearance(q, pin.SE3(R0, p0), extra)) < 1e-9, verdict


def test_the_clearance_is_nan_without_geometry(arm, objects):
    """The paper's 3R has no collision geometry: nothing is checked and the clearance is NaN."""
    collisions = path_collisions(arm, objects["rectangle"], [])
    q = np.zeros((3, arm.model.nq))
    verdict = collisions.check_path(q, np.zeros((3, arm.model.nv)), np.arange(3.0), np.zeros((3, 3)),
                                    np.tile(np.eye(3), (3, 1, 1)))
    assert verdict.reason is None and np.isnan(verdict.clearance)


def test_rates_of_the_wrong_shape_are_refused(plate_case):
    """qd must be (K, nv): a transposed array is a UsageError naming the expected shape."""
    collisions, _, (q, qd, t), (p, R) = plate_case
    with pytest.raises(UsageError, match=r"expected \(4, 6\)"):
        collisions.check_path(q, qd[:, :3], t, p, R)


def test_the_module_path_is_in_the_docs():
    """docs/method.md documents the between-samples check where check_path points."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "method.md").read_text(encoding="utf-8")
    assert "### Between samples" in text.split("## Collisions", 1)[1].split("\n## ", 1)[0]
    assert isinstance(PathCollisions.check_path.__doc__, str)
