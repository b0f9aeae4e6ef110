"""The held object against the world (docs/method.md#collisions): it may rest on a support at the first and last
sample, not run into an obstacle on the way; and ``min_clearance``. Expected contacts come from the box's own
geometry placed along the task here (a sphere against a box in closed form), not from mag's output."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.feasibility.path_check import path_collisions
from mag.inputs.environment import Obstacle
from mag.inputs.task import TaskSpace
from mag.reasons import ReasonKind


def _sphere_box_gap(centre: np.ndarray, radius: float, p: np.ndarray, R: np.ndarray, half: np.ndarray) -> float:
    """Distance [m] from a sphere to a box at pose (p, R) with half sizes ``half`` (negative: they overlap)."""
    local = R.T @ (centre - p)
    outside = np.maximum(np.abs(local) - half, 0.0)
    return float(np.linalg.norm(outside) - radius) if outside.any() else -radius


@pytest.fixture(scope="module")
def ur5_box():
    robot, box, task = mag.load_robot("ur5"), mag.load_object("box"), mag.load_task("spatial_line")
    return robot, box, task, mag.evaluate(robot, box, task)


def test_an_obstacle_on_the_objects_way_is_hit_by_the_held_object(ur5_box):
    robot, box, task, free = ur5_box
    path, half = task.sample(), np.asarray(box.size) / 2
    k = len(path.t) // 2
    far_end = path.p[k] + path.R[k] @ np.array([half[0] + 0.01, 0.0, 0.0])  # 1 cm beyond the box's +x face
    ball = Obstacle(name="ball", shape="sphere", size=(0.02,), pose=pin.SE3(np.eye(3), far_end))
    gaps = [_sphere_box_gap(far_end, 0.02, path.p[j], path.R[j], half) for j in range(len(path.t))]
    assert gaps[0] > 0.05 and gaps[-1] > 0.05 and min(gaps) < -0.005  # only on the way
    with pytest.raises(mag.MagError, match=r"pairs; reasons: collision [0-9]+[,)]"):  # every pair's object path
        mag.evaluate(robot, box, task, environment=[ball])
    model = path_collisions(robot, box, [ball])
    inside = [j for j, g in enumerate(gaps) if g < 0]
    far_side = free.feasible & (free.r_p[:, 0] < 0)  # grasped away from the ball: the box meets it first
    assert far_side.any()
    for i in np.flatnonzero(far_side)[:5]:
        verdict = model.check_path(free.q[i], free.qd[i], path.t, path.p, path.R)
        assert verdict.reason is not None and ("held object", "obstacle ball") in verdict.reason.bodies
        assert path.t[inside[0] - 1] < verdict.reason.t <= path.t[inside[0]] + 1e-9  # where the box first meets it


def test_the_object_may_rest_on_its_support_at_the_ends(ur5_box):
    """A table whose top is the box's bottom face at t = 0 (touching): no pair gets a reason naming the held object
    and the table. A table 2 cm higher, through the box at the start, is no support: every pair collides with it
    at t = 0, at its depth (it was once exempt there as a support, being "within 1 mm", and hit only at the next
    sample). An object less than 1 mm inside its support may leave it: the ledge of the next test."""
    import coal

    robot, box, task, free = ur5_box
    path, half = task.sample(), np.asarray(box.size) / 2
    top = path.p[0][2] - half[2]

    def table(rise: float) -> Obstacle:
        return Obstacle(name="table", shape="box", size=(0.3, 0.3, 0.1),
                        pose=pin.SE3(np.eye(3), np.array([path.p[0][0], path.p[0][1], top - 0.05 + rise])))

    def depth(obstacle: Obstacle) -> float:  # how deep the box is in it at t = 0 (coal, the box as placed)
        return -coal.distance(coal.Box(*box.size), coal.Transform3s(path.R[0], path.p[0]), coal.Box(*obstacle.size),
                              coal.Transform3s(np.eye(3), obstacle.pose.translation), coal.DistanceRequest(),
                              coal.DistanceResult())

    rest = mag.evaluate(robot, box, task, environment=[table(0.0)])
    assert not any("held object with obstacle table" in r for r in rest.reasons)
    assert rest.feasible.any()
    sunk = table(0.02)
    assert depth(sunk) == pytest.approx(0.02, abs=1e-9)
    with pytest.raises(mag.MagError, match=r"reasons: collision .*; the held object is 20 mm inside obstacle table "
                       r"at the task's first pose \(t = 0 s\), expected on it \(within 1 mm\) or clear of it"):
        mag.evaluate(robot, box, task, environment=[sunk])
    model = path_collisions(robot, box, [sunk])
    assert model.inside_at_ends(path.t, path.p, path.R) == [
        "the held object is 20 mm inside obstacle table at the task's first pose (t = 0 s), expected on it (within "
        "1 mm) or clear of it"]
    assert path_collisions(robot, box, [table(0.0)]).inside_at_ends(path.t, path.p, path.R) == []
    for i in np.flatnonzero(free.feasible)[:5]:
        verdict = model.check_path(free.q[i], free.qd[i], path.t, path.p, path.R)
        assert verdict.reason is not None and ("held object", "obstacle table") in verdict.reason.bodies
        assert verdict.reason.t == path.t[0] and verdict.reason.depth == pytest.approx(0.02, abs=2e-3)


def test_an_obstacle_crossed_inside_the_first_interval_is_hit_unless_the_object_rests_on_it():
    """A planner's path that does not start at rest (the box slides 0.6 m along y at constant speed, 9 samples): a
    2 mm plate 1.3 cm past the box's front face at t = 0 is clear of it at every sample (coal on the box and the
    plate placed along the path) but crossed inside the first interval; every pair that reaches the plate is
    infeasible with the held object and the plate named, inside that interval. Only an obstacle the object
    rests on at the first sample (within path_check.SUPPORT_GAP) may touch it there."""
    import coal

    from mag.feasibility.path_check import SUPPORT_GAP

    box = mag.load_object("box")
    K, T = 9, 2.0
    t, y = np.linspace(0.0, T, K), np.linspace(-0.3, 0.3, K)
    zero = np.zeros(K)
    poses = np.column_stack([np.full(K, 0.5), y, np.full(K, 0.4), zero, zero, zero, np.ones(K)])
    task = mag.Task.from_samples(t, poses, gravity=[0.0, 0.0, -9.81], name="slide")
    down = [1.0, 0.0, 0.0, 0.0]
    grasps = np.array([[0.0, 0.0, 0.04, *down], [0.05, 0.0, 0.04, *down], [-0.05, 0.0, 0.04, *down]])
    at = np.array([0.5, -0.262, 0.4])
    shape, plate = coal.Box(*box.size), coal.Box(0.1, 0.002, 0.04)

    def gap(yy: float) -> float:
        return coal.distance(shape, coal.Transform3s(np.eye(3), np.array([0.5, yy, 0.4])), plate,
                             coal.Transform3s(np.eye(3), at), coal.DistanceRequest(), coal.DistanceResult())

    assert min(gap(v) for v in y) > SUPPORT_GAP  # clear at every sample, not a support
    inside = [tt for tt in np.linspace(0.0, t[1], 201) if gap(float(np.interp(tt, t, y))) < 0.0]
    assert inside and max(inside) < t[1]  # crossed inside the first interval only
    free = mag.evaluate("ur5", box, task, candidates=grasps)
    assert free.feasible.any()
    env = [{"name": "plate", "shape": "box", "size": [0.1, 0.002, 0.04], "pose": {"xyz": at.tolist()}}]
    with pytest.raises(mag.MagError, match=r"reasons: collision"):
        mag.evaluate("ur5", box, task, candidates=grasps, environment=env)
    model = path_collisions(mag.load_robot("ur5"), box, [Obstacle(name="plate", shape="box", size=(0.1, 0.002, 0.04),
                                                                    pose=pin.SE3(np.eye(3), at))])
    path = task.sample()
    for i in np.flatnonzero(free.feasible)[:4]:
        verdict = model.check_path(free.q[i], free.qd[i], path.t, path.p, path.R)
        assert verdict.reason is not None and ("held object", "obstacle plate") in verdict.reason.bodies
        assert 0.0 < verdict.reason.t < t[1]
    mirrored = path_collisions(mag.load_robot("ur5"), box, [Obstacle(name="plate", shape="box", size=(0.1, 0.002, 0.04),
                                                                       pose=pin.SE3(np.eye(3), at * [1, -1, 1]))])
    for i in np.flatnonzero(free.feasible)[:4]:  # the same plate crossed inside the last interval
        verdict = mirrored.check_path(free.q[i], free.qd[i], path.t, path.p, path.R)
        assert verdict.reason is not None and ("held object", "obstacle plate") in verdict.reason.bodies
        assert t[-2] < verdict.reason.t < t[-1]
    ledge = Obstacle(name="ledge", shape="box", size=(0.3, 0.08, 0.1),  # the box's end rests on it, 0.5 mm deep
                     pose=pin.SE3(np.eye(3), np.array([0.5, 0.3, 0.4 - box.size[2] / 2 + 5e-4 - 0.05])))
    slab = coal.Box(*ledge.size)

    def on_ledge(yy: float) -> float:
        return coal.distance(shape, coal.Transform3s(np.eye(3), np.array([0.5, yy, 0.4])), slab,
                             coal.Transform3s(np.eye(3), ledge.pose.translation), coal.DistanceRequest(),
                             coal.DistanceResult())

    assert on_ledge(y[-1]) < 0.0 < min(on_ledge(v) for v in y[:-1])  # into it at the end only, from the side
    landing = path_collisions(mag.load_robot("ur5"), box, [ledge])
    for i in np.flatnonzero(free.feasible)[:4]:  # slid onto it in the last interval: allowed (it rests on it)
        verdict = landing.check_path(free.q[i], free.qd[i], path.t, path.p, path.R)
        assert verdict.reason is None, verdict.reason
    with pytest.raises(mag.MagError, match=r"object poses of shapes \(1, 3\) and \(1, 3, 3\); expected \(9, 3\)"):
        model.check_path(free.q[i], free.qd[i], path.t, path.p[:1], path.R[:1])  # the last pose says what it rests on


def test_min_clearance_drops_the_pairs_that_pass_too_close(ur5_box):
    """Pairs closer than min_clearance become infeasible with a CLEARANCE reason and keep their clearance (the
    column of a path checked free of collisions); a colliding path's clearance is NaN (checked to its contact)."""
    robot, box, task, free = ur5_box
    clear = free.clearances()
    colliding = np.array([r.startswith(ReasonKind.COLLISION.value) for r in free.reasons])
    assert colliding.any() and np.all(np.isnan(clear[colliding])) and np.all(np.isfinite(clear[free.feasible]))
    limit = float(np.median(clear[free.feasible]))
    kept = mag.evaluate(robot, box, task, min_clearance=limit)
    assert np.array_equal(kept.feasible, free.feasible & (clear >= limit))
    dropped = free.feasible & ~kept.feasible
    assert dropped.any()
    assert all(r.startswith(ReasonKind.CLEARANCE.value) for r in kept.reasons[dropped])
    np.testing.assert_array_equal(kept.clearances()[dropped], clear[dropped])
    with pytest.raises(mag.MagError, match="min_clearance"):
        mag.evaluate(robot, box, task, min_clearance=-1.0)


def test_a_clearance_reason_names_the_bodies_and_time_of_the_least_distance(ur5_box):
    """A pair refused for its clearance says when and between which bodies: coal's distance of those two bodies
    at that sample (the object held as from the first) is the clearance; with the limit above every pair's, the
    no-feasible error shows the pair nearest to passing (the largest clearance)."""
    robot, box, task, free = ur5_box
    clear = free.clearances()
    limit = float(np.median(clear[free.feasible]))
    kept = mag.evaluate(robot, box, task, min_clearance=limit)
    model, path = path_collisions(robot, box), free.object_path
    pattern = re.compile(r"clearance at t = ([0-9.e+-]+) s \(clearance [0-9.]+ mm < [0-9.]+ mm between (.+) and (.+)\)")
    dropped = np.flatnonzero(free.feasible & ~kept.feasible)
    assert dropped.size
    for i in dropped.tolist():
        found = pattern.fullmatch(str(kept.reasons[i]))
        assert found, kept.reasons[i]
        k = int(np.argmin(np.abs(free.t - float(found.group(1)))))
        assert abs(free.t[k] - float(found.group(1))) < 1e-3 * free.t[-1]  # a sample's time, to the text's digits
        model.hold(free.q[i, 0], path.p[0], path.R[0])
        pin.forwardKinematics(robot.model, robot.data, free.q[i, k])
        pin.updateGeometryPlacements(robot.model, robot.data, model.geom_model, model.geom_data)
        named = {found.group(2), found.group(3)}
        between = [c for c, pair in enumerate(model.geom_model.collisionPairs)
                   if {model.names[pair.first], model.names[pair.second]} == named]
        d = min(pin.computeDistance(model.geom_model, model.geom_data, c).min_distance for c in between)
        assert d == pytest.approx(clear[i], abs=1e-9)
    with pytest.raises(mag.MagError) as err:
        mag.evaluate(robot, box, task, min_clearance=float(np.max(clear[free.feasible])) + 1e-3)
    best = float(np.max(clear[free.feasible]))
    assert "the most common: clearance at t = " in str(err.value)
    assert f"(clearance {best * 1000:.3g} mm < " in str(err.value)


def _rod_task(x0: float, x1: float, z: float) -> mag.Task:
    """A 0.6 m rod carried along x from x0 to x1 [m] at height z [m], towards the Panda's base (21 samples, 2 s)."""
    return mag.Task(name=f"rod from {x0} to {x1}", space=TaskSpace.SPATIAL, p0=[x0, 0.0, z], p1=[x1, 0.0, z],
                    R0=np.eye(3), R1=np.eye(3), duration=2.0, samples=21, gravity=[0.0, 0.0, -9.81])


def test_the_held_object_is_checked_against_the_arms_base_link():
    """The Panda holds a 0.6 m rod 0.1 m from its middle and pulls it, low, towards its base: the rod's far end
    goes into panda_link0. coal on the URDF's own link0 collision mesh (placed by Pinocchio on the full model, not mag's
    collision model) finds the rod clear of it at the start and inside it from some sample on; mag names
    panda_link0 with the held object, no later than that sample. Carried high, coal finds the rod clear of link0
    everywhere and mag's link0 pair does not fire."""
    import coal
    from scene_geometry import link_geometry, placed_urdf_geometry

    from mag.feasibility.grasp_fit import grasp_fit
    from mag.inputs.candidates import Candidate
    from mag.inputs.objects import GraspObject, box_inertia

    panda = mag.load_robot("panda")
    rod = GraspObject(name="rod", shape="box", size=(0.6, 0.05, 0.05), mass=1.0,
                      inertia=box_inertia(1.0, (0.6, 0.05, 0.05)))
    grasp = [Candidate(id=1, r_p=np.array([0.1, 0.0, 0.005]), R_g=np.diag([1.0, -1.0, -1.0]))]
    full, geom, gdata = placed_urdf_geometry("panda")
    link0 = link_geometry(full, geom, "panda_link0")
    M0 = gdata.oMg[link0]
    model = path_collisions(panda, rod)
    opening = float(grasp_fit(panda.gripper, rod, grasp).opening[0])
    checked = 0
    for (x0, x1, z), into in (((0.45, 0.25, 0.07), True), ((0.45, 0.25, 0.6), False)):
        ev = mag.evaluate(panda, rod, _rod_task(x0, x1, z), candidates=grasp, collisions=False)
        path = ev.object_path
        base = coal.Transform3s(M0.rotation, M0.translation)
        gap = np.array([coal.distance(geom.geometryObjects[link0].geometry, base, coal.Box(0.6, 0.05, 0.05),
                                      coal.Transform3s(path.R[k], path.p[k]), coal.DistanceRequest(),
                                      coal.DistanceResult()) for k in range(len(ev.t))])
        inside = np.flatnonzero(gap < 0.0)
        assert (inside.size > 0 and inside[0] < len(ev.t) - 2 and gap[0] > 0.01) if into else gap.min() > 0.01
        for i in np.flatnonzero(ev.feasible).tolist():
            rows = ev.joint_series(i)
            verdict = model.check_path(rows.q[0], rows.qd[0], ev.t, path.p, path.R, opening)
            hit = verdict.reason is not None and ("panda_link0", "held object") in verdict.reason.bodies
            assert hit == into, verdict.reason
            if into:
                assert verdict.reason.kind is ReasonKind.COLLISION and verdict.reason.t <= ev.t[inside[0]]
            checked += 1
    assert checked >= 2


def test_the_clearance_counts_the_held_object_against_an_obstacle_it_passes(ur5_box):
    """A sphere 1.5 cm beyond the box's +x face at mid-path, far from the arm: the held object passes it at the
    least gap of the box and the sphere along the task (closed form here), so every pair's clearance is at most that
    gap, the pairs whose arm stays farther have exactly it, and --min-clearance just above it refuses every pair
    (the object's distance to the obstacles was left out of the clearance, so a pair 8 mm from an obstacle passed a
    2 cm minimum; found by a helper). The table the box rests on at t = 0 stays out of it (near 0 by design)."""
    robot, box, task, free = ur5_box
    path, half = task.sample(), np.asarray(box.size) / 2
    k = len(path.t) // 2
    centre = path.p[k] + path.R[k] @ np.array([half[0] + 0.015 + 0.02, 0.0, 0.0])
    ball = Obstacle(name="ball", shape="sphere", size=(0.02,), pose=pin.SE3(np.eye(3), centre))
    least = min(_sphere_box_gap(centre, 0.02, path.p[j], path.R[j], half) for j in range(len(path.t)))
    assert 0.0 < least <= 0.015 + 1e-9
    ev = mag.evaluate(robot, box, task, environment=[ball])
    clear = ev.clearances()[ev.feasible]
    fine = dataclasses.replace(task, samples=2001).sample()  # the task's path between the samples too
    dense = min(_sphere_box_gap(centre, 0.02, fine.p[j], fine.R[j], half) for j in range(len(fine.t)))
    assert clear.size and np.all(clear <= least + 1e-9)  # the box turns: its least gap falls between two samples
    assert np.any(np.abs(clear - dense) < 2e-5)  # the pairs whose arm stays farther: the object's gap itself
    refused = mag.evaluate(robot, box, task, environment=[ball], min_clearance=least + 1e-4, require_feasible=False)
    assert not refused.feasible.any()
    assert all(r.startswith("clearance") for r, f in zip(refused.reasons, ev.feasible, strict=True) if f)
    top = path.p[0][2] - half[2]
    table = Obstacle(name="table", shape="box", size=(0.3, 0.3, 0.1),
                     pose=pin.SE3(np.eye(3), np.array([path.p[0][0], path.p[0][1], top - 0.05])))
    rest = mag.evaluate(robot, box, task, environment=[table])
    resting = rest.clearances()[rest.feasible]
    assert resting.size and np.min(resting) > 0.0 and np.max(resting) > 0.02  # counted, the table would make all 0


def test_an_object_lifted_from_inside_its_support_may_leave_it():
    """The README's lift (minimum-jerk, 41 samples) from a table whose top is 0.5 mm above the box's bottom face:
    the box is inside the table (coal on the box and the half-space placed along the task, here) at the first
    two samples, within path_check.SUPPORT_GAP, so it rests on it until it has left it: the same pairs are
    feasible as on a table it touches, and so for the same move reversed (set down 0.5 mm into it). A slab under
    the box only, 2 mm into it at the start, is no support: every pair collides with it at t = 0."""
    import coal

    from mag.feasibility.path_check import SUPPORT_GAP

    K, T = 41, 2.0
    t = np.linspace(0.0, T, K)
    s = 10 * (t / T) ** 3 - 15 * (t / T) ** 4 + 6 * (t / T) ** 5
    yaw = np.deg2rad(30.0) * s
    zero = np.zeros(K)
    poses = np.column_stack([np.full(K, 0.5), zero, 0.04 + 0.25 * s, zero, zero, np.sin(yaw / 2), np.cos(yaw / 2)])
    lift = mag.Task.from_samples(t, poses, gravity=[0.0, 0.0, -9.81], name="lift")
    place = mag.Task.from_samples(t, poses[::-1].copy(), gravity=[0.0, 0.0, -9.81], name="place")
    down = [1.0, 0.0, 0.0, 0.0]
    grasps = np.array([[0.0, 0.0, 0.02, *down], [0.06, 0.0, 0.02, *down], [-0.06, 0.0, 0.02, *down]])
    box, robot = mag.load_object("box"), mag.load_robot("panda")
    top = 5e-4
    shape, half_space = coal.Box(*box.size), coal.Halfspace(np.array([0.0, 0.0, 1.0]), top)
    path = lift.sample()

    def into_table(k: int) -> float:
        return coal.distance(shape, coal.Transform3s(path.R[k], path.p[k]), half_space, coal.Transform3s(),
                             coal.DistanceRequest(), coal.DistanceResult())

    assert -SUPPORT_GAP < into_table(0) < 0.0 and into_table(1) < 0.0  # still inside at the second sample
    for task in (lift, place):
        touching = mag.evaluate(robot, box, task, candidates=grasps, require_feasible=False,
                                environment=[{"name": "table", "shape": "plane"}])
        inside = mag.evaluate(robot, box, task, candidates=grasps, require_feasible=False,
                              environment=[{"name": "table", "shape": "plane", "pose": {"xyz": [0.0, 0.0, top]}}])
        assert touching.feasible.any()
        assert np.array_equal(inside.feasible, touching.feasible), task.name
    slab = [{"name": "slab", "shape": "box", "size": [0.3, 0.2, 0.1], "pose": {"xyz": [0.5, 0.0, -0.05 + 0.002]}}]
    deep = mag.evaluate(robot, box, lift, candidates=grasps, require_feasible=False, environment=slab)
    reached = [r for r in deep.reasons if not r.startswith(("unreachable", "gripper"))]
    assert reached and all(r.startswith("collision at t = 0 s (held object with obstacle slab") for r in reached)


def test_a_support_span_ends_where_the_object_first_leaves_it():
    """The box 0.5 mm into a table for three samples, 1 cm above it for five, back 0.5 mm into it for two (a dip),
    then up: its span on the table (coal on the box and the half-space, here) is the first three samples only, so
    the dip is checked; the last samples are clear of it (no span there). An obstacle given mag's own body's name
    is refused however it reaches the collision model."""
    import coal

    from mag.exceptions import UsageError
    from mag.feasibility.path_check import SUPPORT_GAP

    box = mag.load_object("box")
    half = box.size[2] / 2
    z = np.array([-5e-4] * 3 + [0.01] * 5 + [-5e-4] * 2 + [0.05] * 11) + half
    K = len(z)
    p = np.column_stack([np.full(K, 0.5), np.zeros(K), z])
    R = np.repeat(np.eye(3)[None], K, axis=0)
    table = Obstacle(name="table", shape="plane", size=())
    model = path_collisions(mag.load_robot("ur5"), box, [table])
    pair = next(c for c in range(len(model.geom_model.collisionPairs))
                if set(model._pair_names(c)) == {"held object", "obstacle table"})
    shape, plane = coal.Box(*box.size), coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    gaps = [coal.distance(shape, coal.Transform3s(R[k], p[k]), plane, coal.Transform3s(), coal.DistanceRequest(),
                          coal.DistanceResult()) for k in range(K)]
    on = [abs(g) <= SUPPORT_GAP for g in gaps]
    first_off = on.index(False)
    assert first_off == 3 and on[8] and on[9] and not on[-1]
    spans = model._resting(p, R)
    assert spans[0, pair] == first_off and spans[1, pair] == 0
    checked = model._mask("check", K, spans)[:, pair]
    assert not checked[:first_off].any() and checked[first_off:].all()  # the dip at samples 8 and 9 is checked
    for name in ("mount plane", "held object"):
        with pytest.raises(UsageError, match=f"obstacle named '{name}', the name of mag's own {name}"):
            path_collisions(mag.load_robot("ur5"), box, [Obstacle(name=name, shape="sphere", size=(0.05,))])
