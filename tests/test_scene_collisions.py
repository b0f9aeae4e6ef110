"""Arms of a scene against each other (docs/method.md#arms-against-each-other): two UR5s facing each other,
checked against an independent collision model of both arms built here from the URDF (Pinocchio + coal)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT

import mag
from mag.coop import BETWEEN_ARMS, evaluate_scene
from mag.feasibility.between_arms import arm_shapes, between_arms, boxes_apart
from mag.feasibility.collisions import arm_collisions
from mag.inputs.candidates import default_candidates
from mag.inputs.pose import rotation_from_rpy
from mag.inputs.robot_library import example_robot_data_root
from mag.inputs.scene import Arm, LoadSharing, Scene, load_scene
from mag.reasons import ReasonKind

CLOSE = (((0.5, -0.15, 0.0), np.pi / 2), ((0.5, 0.15, 0.0), -np.pi / 2))
"""Bases 0.3 m apart across the box's path, facing each other: the arms' links cross in many tuples."""
FAR = (((0.5, -0.55, 0.0), np.pi / 2), ((0.5, 0.55, 0.0), -np.pi / 2))
"""Bases 1.1 m apart, each arm holding its own end of the box (grasp points at least 0.4 m apart)."""
CLOSE_POINTS = [(0.3, -0.05, 0.0), (-0.3, -0.05, 0.0), (-0.25, 0.1, 0.0), (-0.15, 0.1, 0.0), (0.05, 0.1, 0.0),
                (0.15, 0.1, 0.0), (0.25, 0.1, 0.0), (-0.25, -0.1, 0.0), (0.15, -0.1, 0.0), (0.25, -0.1, 0.0),
                (0.25, 0.05, 0.05), (0.15, 0.05, -0.05)]
FAR_POINTS = [(0.3, 0.05, 0.0), (-0.3, -0.05, 0.0), (-0.3, 0.05, 0.0), (-0.25, -0.1, 0.0), (0.15, 0.1, 0.0),
              (0.25, 0.1, 0.0), (0.25, -0.05, 0.05), (0.25, 0.05, -0.05)]
"""Grasp points [m] (object frame) of the default grid kept, for speed (their nearest grid candidates)."""


def _scene(bases, points, min_distance: float) -> Scene:
    box = mag.load_object("long_box")
    task = dataclasses.replace(mag.load_task("spatial_line"), samples=21)
    grid = default_candidates(box, True, 0.1)
    nearest = {int(np.argmin([np.linalg.norm(c.r_p - p) for c in grid])) for p in points}
    cands = tuple(grid[i] for i in sorted(nearest))
    arms = tuple(Arm(name, mag.load_robot("ur5", mag.RobotOptions(base=pin.SE3(rotation_from_rpy([0, 0, yaw]),
                                                                                 np.array(xyz)))), np.eye(3))
                 for name, (xyz, yaw) in zip(("left", "right"), bases, strict=True))
    return Scene(name="two_ur5", arms=arms, object=box, task=task, candidates=cands,
                 weights=mag.parse_weights("default"), load_sharing=LoadSharing.EQUAL, min_distance=min_distance)


class TwoArms:
    """Both UR5s' collision geometry from the URDF (pin.buildModelsFromUrdf), placed at the bases by hand, in
    one GeometryModel with every pair of geometries of different arms but base against base."""

    def __init__(self, scene: Scene):
        root = example_robot_data_root()
        assert root is not None
        self.arms = []
        for arm in scene.arms:
            model, geom, _ = pin.buildModelsFromUrdf(str(arm.robot.source), package_dirs=[str(root.parents[1])])
            self.arms.append((arm.name, model, model.createData(), geom, pin.GeometryData(geom),
                              arm.robot.base_in_world))
        self.world = pin.GeometryModel()
        self.names = []
        for name, model, _, geom, _, _ in self.arms:
            for go in geom.geometryObjects:
                self.world.addGeometryObject(pin.GeometryObject(go.name, 0, 0, pin.SE3.Identity(), go.geometry))
                self.names.append((name, str(model.frames[go.parentFrame].name), go.parentJoint == 0))
        n0 = self.arms[0][3].ngeoms
        for i in range(n0):
            for j in range(n0, self.world.ngeoms):
                if not (self.names[i][2] and self.names[j][2]):
                    self.world.addCollisionPair(pin.CollisionPair(i, j))
        self.data = pin.GeometryData(self.world)

    def touching(self, qs: list[np.ndarray]) -> set[tuple[str, str]]:
        """``("link of arm", "link of arm")`` pairs intersecting at the configurations ``qs`` (one per arm)."""
        g = 0
        for (_, model, data, geom, gdata, base), q in zip(self.arms, qs, strict=True):
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, geom, gdata)
            for M in gdata.oMg:
                self.data.oMg[g] = base * M
                g += 1
        pin.computeCollisions(self.world, self.data, False)
        out = set()
        for k, pair in enumerate(self.world.collisionPairs):
            if self.data.collisionResults[k].isCollision():
                (a, la, _), (b, lb, _) = self.names[pair.first], self.names[pair.second]
                out.add((f"{la} of {a}", f"{lb} of {b}"))
        return out

    def first_contact(self, ev, i: int) -> tuple[int, set[tuple[str, str]]] | None:
        """The first sample of tuple ``i`` of ``ev`` where the two arms touch, and the link pairs touching."""
        q = [s.q[ev.pair_index[i, a]] for a, s in enumerate(ev.series)]
        for k in range(len(ev.t)):
            hits = self.touching([qa[k] for qa in q])
            if hits:
                return k, hits
        return None


def _alone_feasible(ev) -> np.ndarray:
    """(T,) tuples whose every arm's pair is feasible on its own."""
    return np.all([s.feasible[ev.pair_index[:, a]] for a, s in enumerate(ev.series)], axis=0)


@pytest.fixture(scope="module")
def close():
    scene = _scene(CLOSE, CLOSE_POINTS, 0.2)
    return scene, evaluate_scene(scene)


@pytest.fixture(scope="module")
def close_world(close):
    return TwoArms(close[0])


def _hermite_at(ev, i: int, time: float) -> list[np.ndarray]:
    """Each arm's configuration of tuple ``i`` at ``time`` [s]: the cubic Hermite through the samples' q and qd
    around it, in its basis-function form (h00 q0 + h10 dt qd0 + h01 q1 + h11 dt qd1), written here."""
    k = min(int(np.searchsorted(ev.t, time, side="right")) - 1, len(ev.t) - 2)
    dt = float(ev.t[k + 1] - ev.t[k])
    s = (time - float(ev.t[k])) / dt
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    out = []
    for a, series in enumerate(ev.series):
        q, qd = series.q[ev.pair_index[i, a]], series.qd[ev.pair_index[i, a]]
        out.append(h00 * q[k] + h10 * dt * qd[k] + h01 * q[k + 1] + h11 * dt * qd[k + 1])
    return out


def test_crossing_arms_make_the_tuple_infeasible_at_the_first_contact(close, close_world):
    """Every tuple feasible for each arm alone and kept feasible has its arms apart at every sample by the
    independent model; every tuple dropped has its arms touching, by the independent model, at the time and
    between the links its reason gives: at the first touching sample or before it, inside an interval (a
    contact only between two samples is found: some tuples have one)."""
    _, ev = close
    world = close_world
    rows = np.flatnonzero(_alone_feasible(ev))
    touching = inside = 0
    for i in rows.tolist():
        first = world.first_contact(ev, i)
        if ev.feasible[i]:
            assert first is None, (i, first)
            assert ev.reason(i) is None
            continue
        touching += 1
        why = ev.reason(i)
        assert why is not None and why.kind is ReasonKind.COLLISION
        assert str(ev.reasons[i]).startswith(BETWEEN_ARMS + "collision at t = ")
        assert np.isnan(ev.MAG[i]) and np.isnan(ev.C[i])
        assert all(a.endswith(" of left") and b.endswith(" of right") for a, b in why.bodies)
        assert why.depth is not None and why.depth >= 0.0
        if first is not None and why.t == pytest.approx(float(ev.t[first[0]]), abs=1e-12):
            assert set(why.bodies) == first[1]
            continue
        inside += 1
        assert first is None or why.t < float(ev.t[first[0]]), (i, why.t, first)
        assert not np.any(np.isclose(ev.t, why.t, atol=1e-9, rtol=0))  # strictly inside an interval
        touched = world.touching(_hermite_at(ev, i, why.t))
        assert set(why.bodies) and set(why.bodies) <= touched, (i, why.bodies, touched)
    assert touching >= 5 and len(rows) - touching >= 5  # both outcomes are exercised
    assert inside >= 1  # the between-samples check finds what the samples miss
    assert any(n.startswith(f"arms against each other: {touching} of {len(rows)}") for n in ev.notes)


def test_the_best_tuples_keep_their_arms_apart(close, close_world):
    """The five best tuples' arms stay apart at every sample (a check removed would rank touching ones)."""
    _, ev = close
    for i in ev.ranking()[:5].tolist():
        assert close_world.first_contact(ev, i) is None


def _best_apart(ev, n: int) -> list[tuple[int, ...]]:
    """The pair indices of the best ``n`` tuples of ``ev`` whose arms stay apart (best MAG first)."""
    return [tuple(ev.pair_index[i].tolist()) for i in ev.ranking()[:n].tolist()]


def test_a_cap_is_filled_with_tuples_whose_arms_stay_apart(close):
    """With max_tuples, the tuples kept are the best N whose arms stay apart: those of the run without a cap (which
    checks every tuple feasible for each arm alone). Tuples whose arms touch were once checked after the cap and
    dropped from it, so fewer than N were listed though more were apart."""
    scene, ev = close
    apart, alone = int(ev.feasible.sum()), int(_alone_feasible(ev).sum())
    assert 10 < apart < alone
    for cap in (apart // 2, apart + (alone - apart) // 2):
        capped = evaluate_scene(scene, max_tuples=cap)
        want = min(cap, apart)
        assert capped.feasible.all() and len(capped.feasible) == want
        assert _best_apart(capped, want) == _best_apart(ev, want)
        np.testing.assert_array_equal(np.sort(capped.MAG)[::-1], np.sort(ev.MAG[ev.feasible])[::-1][:want])
        note = next(n for n in capped.notes if n.startswith("cap: "))
        assert f"cap: kept the best {want} of {alone} feasible tuples" in note and "touch, left out" in note


def test_arms_far_apart_never_touch():
    """Bases 1.1 m apart, each arm at its own end of the box: no tuple is dropped for the arms touching, and the
    independent model agrees on every tuple feasible for both arms alone."""
    scene = _scene(FAR, FAR_POINTS, 0.4)
    ev = evaluate_scene(scene)
    rows = np.flatnonzero(_alone_feasible(ev))
    assert len(rows) >= 5
    assert ev.arm_contacts == ()
    assert not any(str(r).startswith(BETWEEN_ARMS) for r in ev.reasons)
    np.testing.assert_array_equal(ev.feasible[rows], True)
    world = TwoArms(scene)
    assert all(world.first_contact(ev, i) is None for i in rows[::3].tolist())


def test_no_collisions_turns_the_check_off(close):
    """``collisions=False``: no arm-against-arm reason, and the tuples the check dropped are feasible again."""
    scene, ev = close
    off = evaluate_scene(scene, collisions=False)
    assert off.arm_contacts == () and "collisions and the gripper's opening are not checked (turned off)" in off.notes
    dropped = {(tuple(ev.ids[i]), tuple(ev.branches[i])) for i, _ in ev.arm_contacts}
    listed = {(tuple(off.ids[i]), tuple(off.branches[i])): bool(off.feasible[i]) for i in range(len(off))}
    assert dropped and all(listed[key] for key in dropped)


def test_an_arm_without_geometry_is_skipped():
    """The paper's 3R has no collision geometry: a check with it and one UR5 checks nothing."""
    three_r = arm_collisions(load_scene(ROOT / "scenes" / "two_3r_bar.yaml").arms[0].robot)
    ur5 = arm_collisions(mag.load_robot("ur5"))
    check = between_arms([("a", three_r), ("b", ur5)])
    assert not check.checked
    assert check.contacts(np.zeros((3, 2), dtype=np.int64), [], np.zeros(4)) == {}


def test_boxes_apart_is_the_separating_axis_test():
    """Two unit cubes: apart when their centres are 1.01 apart along x, touching at 0.99, and a cube turned by
    45 deg about z reaches sqrt(2)/2 from its centre (apart at 1.22, touching at 1.19)."""
    I = np.eye(4)[None]
    turned = np.eye(4)
    turned[:3, :3] = rotation_from_rpy([0.0, 0.0, np.pi / 4])
    half, zero = np.full((1, 3), 0.5), np.zeros((1, 3))
    for dx, M, apart in ((1.01, I, True), (0.99, I, False), (1.22, turned[None], True), (1.19, turned[None], False)):
        Mb = M.copy()
        Mb[0, 0, 3] = dx
        assert bool(boxes_apart(I, zero, half, Mb, zero, half)[0]) is apart, (dx, apart)


def test_a_contact_only_between_two_samples_is_found():
    """Two UR5s 1.2 m apart, facing each other, stretched out; the second turns its base joint from -100 deg to
    +50 deg between two samples at rest (the Hermite is then the smoothstep 3 s^2 - 2 s^3). The independent model
    finds them apart at both samples and touching in between: the check finds that contact, inside the interval,
    where the independent model also finds those links touching."""
    scene = _scene((((0.0, 0.0, 0.0), 0.0), ((1.2, 0.0, 0.0), np.pi)), FAR_POINTS, 0.4)  # its arms only
    world = TwoArms(scene)
    check = between_arms([(arm.name, arm_collisions(arm.robot)) for arm in scene.arms])
    t = np.array([0.0, 1.0])
    qa, qb, rest = np.zeros((1, 2, 6)), np.zeros((1, 2, 6)), np.zeros((1, 2, 6))
    qb[0, :, 0] = np.radians([-100.0, 50.0])
    assert not world.touching([qa[0, 0], qb[0, 0]]) and not world.touching([qa[0, 1], qb[0, 1]])
    def turned(s: float) -> np.ndarray:
        return qb[0, 0] + (3 * s**2 - 2 * s**3) * (qb[0, 1] - qb[0, 0])

    touching = [s for s in np.linspace(0.0, 1.0, 401) if world.touching([qa[0, 0], turned(s)])]
    assert touching
    found = check.contacts(np.zeros((1, 2), dtype=np.int64),
                           [lambda p: (qa[p], rest[p]), lambda p: (qb[p], rest[p])], t)
    why = found[0]
    assert why.kind is ReasonKind.COLLISION and 0.0 < why.t < 1.0
    assert why.t >= touching[0] - 1.0 / 400  # not before the first contact (to the dense step)
    at = world.touching([qa[0, 0], turned(why.t)])
    assert set(why.bodies) and set(why.bodies) <= at, (why.bodies, at)


def test_fingers_between_arms_open_to_the_pairs_opening():
    """Two Pandas (scenes/two_panda_box.yaml): the finger geometries the check places for a pair holding with
    the fingers open 0.06 m are where Pinocchio puts them in the full URDF model (hand and finger joints, each
    finger joint at half the opening), and closed (no opening) where both finger joints are at zero; the
    placements of the other geometries do not depend on the opening."""
    scene = load_scene(ROOT / "scenes" / "two_panda_box.yaml")
    arm = scene.arms[0]
    collisions = arm_collisions(arm.robot)
    check = between_arms([(a.name, arm_collisions(a.robot)) for a in scene.arms])
    shapes = check.arms[0]
    assert shapes.fingers  # the Franka hand's finger geometries
    root = example_robot_data_root()
    assert root is not None
    full, geom, _ = pin.buildModelsFromUrdf(str(arm.robot.source), package_dirs=[str(root.parents[1])])
    data, gdata = full.createData(), pin.GeometryData(geom)
    np.random.seed(5)
    q = pin.randomConfiguration(arm.robot.model)
    names = [str(go.name) for go in collisions.geom_model.geometryObjects]
    for opening in (None, 0.06):
        placed, _ = shapes.place(q[None], opening)
        q_full = pin.neutral(full)
        q_full[:7] = q
        for joint in arm.robot.gripper.finger_joints:
            q_full[full.joints[full.getJointId(joint)].idx_q] = 0.0 if opening is None else opening / 2
        pin.forwardKinematics(full, data, q_full)
        pin.updateGeometryPlacements(full, data, geom, gdata)
        for g in shapes.fingers:
            ref = arm.robot.base_in_world * gdata.oMg[geom.getGeometryId(names[g])]
            np.testing.assert_allclose(placed[0, g], ref.homogeneous, atol=1e-12)
    closed, _ = shapes.place(q[None])
    opened, _ = shapes.place(q[None], 0.06)
    others = [g for g in range(len(names)) if g not in shapes.fingers]
    np.testing.assert_array_equal(closed[0, others], opened[0, others])
    assert not np.allclose(closed[0, list(shapes.fingers)], opened[0, list(shapes.fingers)])


def test_the_scene_passes_each_pairs_opening_to_the_check(monkeypatch):
    """evaluate_scene hands the arms-against-each-other check every pair's opening while holding: for the
    Pandas of scenes/two_panda_box.yaml (five of its candidates, 21 samples; the second arm grasping turned
    by 90 deg about its approach axis, grasp_rpy) the grasp fit's opening of the pair's candidate as that arm
    grasps it (R_g c.R_g @ arm.R_g, which changes the chord along the closing axis), within the Franka hand's
    0 .. 0.08 m (recorded on the way; the real check runs)."""
    from mag.feasibility.between_arms import BetweenArms
    from mag.feasibility.grasp_fit import grasp_fit

    scene = load_scene(ROOT / "scenes" / "two_panda_box.yaml")
    turned = dataclasses.replace(scene.arms[1], R_g=rotation_from_rpy([0.0, 0.0, np.pi / 2]))
    scene = dataclasses.replace(scene, candidates=tuple(c for c in scene.candidates if c.id in (5, 7, 12, 14, 16)),
                                task=dataclasses.replace(scene.task, samples=21), arms=(scene.arms[0], turned))
    seen = []
    real = BetweenArms.contacts

    def recording(self, tuples, paths, t, openings=None):
        seen.append(openings)
        return real(self, tuples, paths, t, openings)

    monkeypatch.setattr(BetweenArms, "contacts", recording)
    ev = evaluate_scene(scene)
    assert ev.feasible.any() and len(seen) == 1 and seen[0] is not None
    for arm, series, widths in zip(scene.arms, ev.series, seen[0], strict=True):
        held = tuple(dataclasses.replace(c, R_g=c.R_g @ arm.R_g) for c in scene.candidates)
        fit = grasp_fit(arm.robot.gripper, scene.object, held)
        np.testing.assert_array_equal(widths, fit.opening[series.candidate_index])
        ok = np.isfinite(widths)
        assert ok.any() and np.all((widths[ok] > 0.0) & (widths[ok] <= 0.08))
    unturned = grasp_fit(turned.robot.gripper, scene.object, scene.candidates).opening
    assert not np.array_equal(seen[0][1], unturned[ev.series[1].candidate_index], equal_nan=True)


def test_a_full_memo_is_cleared_between_blocks(monkeypatch):
    """Three UR5s (two facing each other 0.3 m apart, a third 0.5 m further), 9 samples: with a memo of four
    entries and blocks of three tuples the check gives, on 40 tuples, the contacts the scene's evaluation
    found with the default sizes. The memo
    is cleared before a block, not inside it: rows whose arm pairs an earlier block answered are answered
    again, never looked up after a clear (which raised a KeyError once two arms' pairs recur across tuples)."""
    from mag.feasibility import between_arms as module

    box = mag.load_object("long_box")
    grid = default_candidates(box, True, 0.1)
    kept = sorted({int(np.argmin([np.linalg.norm(c.r_p - p) for c in grid])) for p in CLOSE_POINTS[:6]})
    bases = (*CLOSE, ((0.5, 0.65, 0.0), -np.pi / 2))
    arms = tuple(Arm(name, mag.load_robot("ur5", mag.RobotOptions(base=pin.SE3(rotation_from_rpy([0, 0, yaw]),
                                                                                 np.array(xyz)))), np.eye(3))
                 for name, (xyz, yaw) in zip(("a", "b", "c"), bases, strict=True))
    scene = Scene(name="three_ur5", arms=arms, object=box, task=dataclasses.replace(mag.load_task("spatial_line"),
                  samples=9), candidates=tuple(grid[i] for i in kept), weights=mag.parse_weights("default"),
                  load_sharing=LoadSharing.EQUAL, min_distance=0.2)
    ev = evaluate_scene(scene)
    rows = np.flatnonzero(_alone_feasible(ev))[:40]  # arms a and b's pairs recur across these tuples
    expected = sorted((i, str(why)) for i, why in ev.arm_contacts if i in set(rows.tolist()))
    assert len(expected) >= 5 and len(rows) > len(expected)
    monkeypatch.setattr(module, "MEMO_ENTRIES", 4)
    monkeypatch.setattr(module, "BLOCK_ENTRIES", 3 * len(ev.t) * 12 * 12)
    check = between_arms([(arm.name, arm_collisions(arm.robot)) for arm in scene.arms])
    found = check.contacts(ev.pair_index[rows], [lambda p, s=s: (s.q[p], s.qd[p]) for s in ev.series], ev.t)
    assert sorted((int(rows[i]), str(why)) for i, why in found.items()) == expected


def test_placed_paths_are_fetched_once():
    """An arm's pair paths are fetched once each when first placed (the cache had started again after its first
    fetch and fetched them a second time), and again only when another task's samples come."""
    robot = mag.load_robot("ur5")
    shapes = arm_shapes(0, "ur5", arm_collisions(robot))
    rng = np.random.default_rng(2)
    q = rng.uniform(-1.0, 1.0, size=(4, 5, robot.model.nq))
    asked: list[list[int]] = []

    def paths(pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        asked.append(pairs.tolist())
        return q[pairs], np.zeros_like(q[pairs])

    t = np.linspace(0.0, 1.0, 5)
    shapes.ensure(np.array([0, 2]), paths, 1 << 30, t)
    shapes.ensure(np.array([2, 3]), paths, 1 << 30, t)
    assert asked == [[0, 2], [3]]
    shapes.ensure(np.array([0]), lambda p: (q[p][:, :4], np.zeros_like(q[p][:, :4])), 1 << 30, t[:4])
    assert len(shapes._slot) == 1  # another task: started again


def test_a_scenes_default_candidates_straddle_the_object_as_a_single_arms_do():
    """scenes/two_panda_box.yaml asks for the default grid: evaluate_scene moves each tool point along the Franka
    hands' closing axis (both arms: R_g = I, closing axis y of the tool) to the middle of its chord through the
    long box (0.60 x 0.20 x 0.06 m, slab clipping here), keeping coinciding poses once; candidates put in their
    place (a copy), or arms whose closing axes differ (one turned 90 deg about its approach), keep them as given.
    The ranked tuples hold the box at centred points."""
    from mag.coop import centred_scene

    scene = load_scene(ROOT / "scenes" / "two_panda_box.yaml")
    half = np.array([0.30, 0.10, 0.03])
    centred = centred_scene(scene)
    assert 0 < len(centred.candidates) < len(scene.candidates)
    assert [c.id for c in centred.candidates] == list(range(1, len(centred.candidates) + 1))
    for c in centred.candidates:
        u = c.R_g @ np.array([0.0, 1.0, 0.0])
        with np.errstate(divide="ignore"):
            ends = np.sort(np.stack([(-half - c.r_p) / u, (half - c.r_p) / u]), axis=0)
        lo, hi = np.max(np.where(np.abs(u) > 1e-12, ends[0], -np.inf)), np.min(np.where(np.abs(u) > 1e-12, ends[1],
                                                                                           np.inf))
        assert lo < hi and abs(lo + hi) < 1e-9, (c.id, c.r_p, lo, hi)  # the point is the chord's middle
    poses = {tuple(np.round(np.concatenate([c.r_p, c.R_g.ravel()]), 9)) for c in centred.candidates}
    assert len(poses) == len(centred.candidates)
    given = dataclasses.replace(scene, candidates=tuple(list(scene.candidates)))
    assert centred_scene(given).candidates is given.candidates
    turned = dataclasses.replace(scene, arms=(scene.arms[0], dataclasses.replace(
        scene.arms[1], R_g=rotation_from_rpy([0.0, 0.0, np.pi / 2]))))
    assert centred_scene(turned).candidates is scene.candidates
    short = dataclasses.replace(scene, task=dataclasses.replace(scene.task, samples=21), max_tuples=None)
    ev = evaluate_scene(short)
    points = np.array([c.r_p for c in centred.candidates])
    assert ev.feasible.any()
    for row in np.flatnonzero(ev.feasible):
        for r in ev.r_p[row]:
            assert np.min(np.linalg.norm(points - r, axis=1)) < 1e-12


def test_a_scenes_grid_is_built_for_the_hands_when_the_tool_frames_move(tmp_path):
    """Both Pandas of two_panda_box with ee_frame: panda_hand (their tool frames 0.1034 m behind the pads): the
    default grid is built for the hands, as a single arm's is, and the same tuples are feasible with the same
    branches (the tool points sat on the hands' grid: 'no candidate is reachable', 467 pairs refused by the
    gripper; found by a helper)."""
    text = (ROOT / "scenes" / "two_panda_box.yaml").read_text()
    text = text.replace("../objects/", f"{ROOT}/objects/").replace("../tasks/", f"{ROOT}/tasks/")
    moved = tmp_path / "hands.yaml"
    moved.write_text(text.replace("    robot: panda\n", "    robot: panda\n    ee_frame: panda_hand\n"))
    results = []
    for path in (ROOT / "scenes" / "two_panda_box.yaml", moved):
        scene = load_scene(path)
        scene = dataclasses.replace(scene, task=dataclasses.replace(scene.task, samples=21), max_tuples=None)
        ev = evaluate_scene(scene)
        results.append(sorted(ev.label(i) for i in np.flatnonzero(ev.feasible)))
    assert results[0] and results[1] == results[0]


def _dual_3r(tmp_path):
    """A dual-arm robot in one URDF: a torso carrying two Table 2 arms (l_*, r_*) 1.5 m apart, each link with a
    collision cylinder; and a scene of its two chains (ee_frame l_ee, r_ee) carrying the bar."""
    import re

    src = (ROOT / "robots" / "planar_3r.urdf").read_text()
    body = src[src.index(">", src.index("<robot")) + 1: src.rindex("</robot>")]
    names = r"(base_link|link1|link2|link3|ee|joint1|joint2|joint3|ee_joint)"

    def side(p: str) -> str:
        text = re.sub(rf'(name|link)="{names}"', lambda m: f'{m.group(1)}="{p}{m.group(2)}"', body)
        for link, length in (("link1", 1.04), ("link2", 1.04), ("link3", 0.92)):
            text = text.replace(f'<link name="{p}{link}">', f'<link name="{p}{link}"><collision><origin xyz="'
                                f'{length / 2} 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.04" length="'
                                f'{0.8 * length}"/></geometry></collision>')
        return text

    (tmp_path / "dual_3r.urdf").write_text(
        '<?xml version="1.0"?>\n<robot name="dual_3r">\n<link name="torso"/>\n' + side("l_") + side("r_")
        + '<joint name="l_mount" type="fixed"><parent link="torso"/><child link="l_base_link"/></joint>\n'
        '<joint name="r_mount" type="fixed"><parent link="torso"/><child link="r_base_link"/>'
        '<origin xyz="1.5 0 0"/></joint>\n</robot>\n')
    scene = tmp_path / "dual.yaml"
    scene.write_text(f"name: dual\nobject: {ROOT / 'objects' / 'bar.yaml'}\n"
                     f"task: {ROOT / 'tasks' / 'paper_line.yaml'}\n"
                     "candidates: {pitch: 0.4}\narms:\n  - {name: left, robot: dual_3r.urdf, ee_frame: l_ee}\n"
                     "  - {name: right, robot: dual_3r.urdf, ee_frame: r_ee}\n")
    return scene


def test_two_chains_of_one_urdf_are_refused_with_collisions_on(tmp_path):
    """Each chain's collision model holds the whole URDF, the other arm parked where it is locked: every tuple
    'collided' with a parked copy of the other arm and the error blamed the bases (found by a helper). With the
    collisions on that is refused, naming the arms and the URDF; with them off the chains are two arms."""
    scene = _dual_3r(tmp_path)
    with pytest.raises(mag.MagError) as err:
        evaluate_scene(scene)
    assert err.value.field == "arms[1].robot" and "'left' and 'right' are two chains of one URDF (dual_3r.urdf)" \
        in str(err.value)
    ev = evaluate_scene(scene, collisions=False)
    assert ev.feasible.any()
