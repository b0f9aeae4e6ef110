"""The collision stage checked a block of pairs at once (``PathCollisions.check_paths``) finds what checking them
one by one does, in any order and whatever the block size; and the shortcuts it takes are exact: a mesh's lowest
vertex over a plane from its convex hull's vertices, and a box against a sphere bounding the other geometry
below coal's distance (docs/method.md#between-samples-collisions). Results only, no timings."""

from __future__ import annotations

import dataclasses

import coal
import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.feasibility import path_check
from mag.feasibility.path_check import path_collisions
from mag.inputs.environment import Obstacle

POST = Obstacle(name="post", shape="box", size=(0.08, 0.08, 0.6), pose=pin.SE3(np.eye(3), np.array([0.6, 0.3, 0.2])))
BALL = Obstacle(name="ball", shape="sphere", size=(0.05,), pose=pin.SE3(np.eye(3), np.array([0.45, 0.0, 0.65])))


@pytest.fixture(scope="module", params=["ur5", "panda"])
def pairs(request):
    """An arm, its collision model among two obstacles, the box task's path and up to 12 pairs' paths."""
    robot, box = mag.load_robot(request.param), mag.load_object("box")
    task = dataclasses.replace(mag.load_task("spatial_line"), samples=31)
    free = mag.evaluate(robot, box, task, collisions=False)
    rows = np.flatnonzero(free.feasible)[:12]
    assert rows.size >= 6
    return robot, path_collisions(robot, box, [POST, BALL]), task.sample(), free.q[rows], free.qd[rows]


def _close(x: float | None, y: float | None) -> bool:
    """Equal to rounding: coal warm-starts each query from the last one's, so the same query asked after others
    may differ in its last bits (with one pair at a time as well)."""
    return x == y or (x is not None and y is not None and abs(x - y) <= 1e-12)


def _same(a: path_check.PathVerdict, b: path_check.PathVerdict) -> bool:
    """Two verdicts alike: the reason (kind, time, bodies, depth), the clearance, its time and bodies, the
    bisection points."""
    ra, rb = a.reason, b.reason
    reasons = (ra is None and rb is None) or (ra is not None and rb is not None and ra.kind == rb.kind and ra.t == rb.t
                                              and ra.bodies == rb.bodies and _close(ra.depth, rb.depth))
    return (reasons and _close(a.clearance, b.clearance) and a.t == b.t and a.bodies == b.bodies
            and a.subdivisions == b.subdivisions)


def test_a_block_of_pairs_is_checked_as_each_pair_alone(pairs, monkeypatch):
    robot, model, path, q, qd = pairs
    openings = [None if robot.gripper is None or n % 2 else float(robot.gripper.opening[1]) * 0.9
                for n in range(len(q))]
    monkeypatch.setattr(path_check, "BLOCK", 5)  # blocks of 5, 5 and the rest
    block = list(model.check_paths(q, qd, path.t, path.p, path.R, openings))
    alone = {n: model.check_path(q[n], qd[n], path.t, path.p, path.R, openings[n]) for n in reversed(range(len(q)))}
    assert len(block) == len(q)
    assert all(_same(block[n], alone[n]) for n in range(len(q)))
    assert any(v.reason is None and np.isfinite(v.clearance) for v in block)  # something measured


def test_no_pairs_no_verdicts(pairs):
    robot, model, path, q, qd = pairs
    assert list(model.check_paths(q[:0], qd[:0], path.t, path.p, path.R, [])) == []


def test_a_meshs_lowest_vertex_is_a_hull_vertex(pairs):
    robot, model, path, q, qd = pairs
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(3, 500))
    directions /= np.linalg.norm(directions, axis=0)
    meshes = {g: go.geometry for g, go in enumerate(model.geom_model.geometryObjects)
              if isinstance(go.geometry, coal.BVHModelBase) and g in model._points}
    assert meshes
    for g, mesh in meshes.items():
        vertices = np.asarray(mesh.vertices(), dtype=float)
        assert len(model._points[g]) <= len(vertices)
        assert np.array_equal((model._points[g] @ directions).min(axis=0), (vertices @ directions).min(axis=0))


def test_the_box_bound_is_below_coals_distance(pairs):
    robot, model, path, q, qd = pairs
    assert model._box_pairs  # the held box, the Panda's finger pads
    walk = model._start(q[0], qd[0], path.t, path.p, path.R, None)
    arm, gm, gd = model.arm, model.geom_model, model.geom_data
    for k in range(0, len(path.t), 5):
        pin.forwardKinematics(arm.model, arm.data, q[0, k])
        pin.updateGeometryPlacements(arm.model, arm.data, gm, gd)
        for pairs_of_box, _ in model._box_pairs.values():
            for c in pairs_of_box.tolist():
                pin.computeDistance(gm, gd, c)
                if walk.box_gap[k, c] > 0.0:  # apart: the box's distance to a sphere around the other is below theirs
                    assert walk.box_gap[k, c] <= gd.distanceResults[c].min_distance + 1e-9
    assert np.all(np.isneginf(np.delete(walk.box_gap, np.concatenate([p for p, _ in model._box_pairs.values()]),
                                        axis=1)))
