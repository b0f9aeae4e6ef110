"""The approach (docs/method.md#the-approach): the Panda with the Franka hand walks back from a feasible grasp
of the bundled box to the pre-grasp pose; reach and collisions checked against independent geometry
(forward kinematics, and the hand's own mesh ray-cast with trimesh)."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh  # reads the hand's mesh independently of coal
from scene_geometry import coal_contacts

import mag
from mag.feasibility import approach
from mag.feasibility.approach import STEP, approach_check, approach_path, first_contact, pre_grasp_pose
from mag.feasibility.path_check import RESOLUTION
from mag.inputs.environment import Obstacle
from mag.reasons import ReasonKind
from mag.scoring.series import collision_model

ROBOTS = Path(__file__).resolve().parents[1] / "robots"

DISTANCE = 0.10
"""[m] The pre-grasp offset of the MoveIt Task Constructor demo."""

GAP = 0.05
"""[m] How far behind the hand's back face the blocking box stands."""

BLOCK = 0.016
"""[m] Edge of the blocking box."""


@pytest.fixture(scope="module")
def panda():
    """The Panda, the box, its collision model without obstacles, and the spatial_line evaluation."""
    robot, box = mag.load_robot("panda"), mag.load_object("box")
    ev = mag.evaluate(robot, box, "spatial_line")
    return robot, box, collision_model(robot, box, ()), ev


def _free_pair(panda):
    """The first feasible pair whose approach is free, its first-sample configuration and object pose."""
    robot, _, model, ev = panda
    path = ev.object_path
    for i in np.flatnonzero(ev.feasible):
        q = ev.q[i, 0]
        if approach_check(robot, model, q, path.p[0], path.R[0], DISTANCE) is None:
            return int(i), q, path.p[0], path.R[0]
    pytest.fail("no feasible Panda pair has a free approach")


def _tool(robot: mag.Robot, q: np.ndarray) -> pin.SE3:
    """The tool pose at ``q`` by forward kinematics."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.ee_frame_id].copy()


def _in_tool(robot: mag.Robot, model, q: np.ndarray, link: str) -> trimesh.Trimesh:
    """``link``'s collision meshes (joined) in the tool frame at ``q``."""
    geom, data = model.geom_model, model.geom_data
    pin.forwardKinematics(model.arm.model, model.arm.data, q)
    pin.updateGeometryPlacements(model.arm.model, model.arm.data, geom, data)
    tool = _tool(robot, q)
    parts = []
    for g in [g for g, name in enumerate(model.names) if name == link and geom.geometryObjects[g].meshPath]:
        go = geom.geometryObjects[g]
        mesh = trimesh.load(go.meshPath, force="mesh")
        in_tool = tool.inverse() * data.oMg[g]
        vertices = np.asarray(mesh.vertices) * np.asarray(go.meshScale)
        parts.append(trimesh.Trimesh(vertices @ in_tool.rotation.T + in_tool.translation, mesh.faces, process=False))
    return trimesh.util.concatenate(parts)


RIGID = ("panda_hand", "panda_link7")
"""Links fixed to the tool (they translate with it along the approach)."""


def _blocker(robot: mag.Robot, model, q: np.ndarray) -> tuple[Obstacle, str, float]:
    """A small box GAP behind the back face of one of the hand's wings (tool -z, off the arm's axis along the
    closing axis y: the side farther from link 6), the link fixed to the tool that touches it first and the
    distance [m] it travels back before that, by ray-casting those links' meshes from a grid on the box's
    front face along +z (they translate along -z with the tool's orientation kept)."""
    meshes = {link: _in_tool(robot, model, q, link) for link in RIGID}
    hand = meshes["panda_hand"].vertices
    link6 = _in_tool(robot, model, q, "panda_link6").vertices
    best = None
    for side in (-1.0, 1.0):
        wing = hand[side * hand[:, 1] > 0.08]
        y = side * (float(np.max(side * wing[:, 1])) - BLOCK / 2 - 0.004)  # under the wing's tip
        front = float(wing[:, 2].min()) - GAP
        centre = np.array([0.0, y, front - BLOCK / 2])
        clear = float(np.min(np.linalg.norm(link6 - centre, axis=1)))
        if best is None or clear > best[0]:
            best = (clear, centre, front)
    _, centre, front = best
    u = np.linspace(-BLOCK / 2, BLOCK / 2, 17)
    origins = np.array([[centre[0] + x, centre[1] + v, front] for x in u for v in u])
    travel = {}
    for link, mesh in meshes.items():
        hits, rays, _ = mesh.ray.intersects_location(origins, np.tile([0.0, 0.0, 1.0], (len(origins), 1)))
        travel[link] = float(np.min(hits[:, 2] - origins[rays, 2])) if len(hits) else np.inf
    first = min(travel, key=travel.__getitem__)
    assert np.isfinite(travel[first]), "no link fixed to the tool is above the box"
    tool = _tool(robot, q)
    pose = pin.SE3(tool.rotation, tool.act(centre))
    return Obstacle(name="blocker", shape="box", size=(BLOCK, BLOCK, BLOCK), pose=pose), first, travel[first]


def test_free_approach_ends_at_the_pre_grasp_pose(panda):
    """The walked-back approach's last configuration puts the tool at the pre-grasp pose (FK, 1e-6)."""
    robot, *_ = panda
    _, q, _, _ = _free_pair(panda)
    walk = approach_path(robot, q, DISTANCE)
    assert walk.failure == "" and walk.s[-1] == pytest.approx(DISTANCE)
    grasp, end = _tool(robot, q), _tool(robot, walk.q[-1])
    expected = pin.SE3(grasp.rotation, grasp.translation - DISTANCE * grasp.rotation[:, 2])
    assert np.allclose(end.translation, expected.translation, atol=1e-6)
    assert np.allclose(end.rotation, expected.rotation, atol=1e-6)
    assert np.allclose(pre_grasp_pose(grasp, DISTANCE).homogeneous, expected.homogeneous, atol=1e-12)
    assert len(walk.q) == round(DISTANCE / STEP) + 1
    assert np.max(np.abs(np.diff(walk.q, axis=0))) < 0.2  # small joint steps: one branch, followed


def test_every_step_is_on_the_line_and_within_limits(panda):
    """Each configuration of the walk is on the straight line at its distance and inside the joint limits."""
    robot, *_ = panda
    _, q, _, _ = _free_pair(panda)
    walk = approach_path(robot, q, DISTANCE)
    grasp = _tool(robot, q)
    for qk, s in zip(walk.q, walk.s, strict=True):
        T = _tool(robot, qk)
        assert np.allclose(T.translation, grasp.translation - s * grasp.rotation[:, 2], atol=1e-8)
        assert np.all(qk >= robot.model.lowerPositionLimit - 1e-12)
        assert np.all(qk <= robot.model.upperPositionLimit + 1e-12)


def test_an_obstacle_behind_the_hand_blocks_the_approach(panda):
    """A box 5 cm behind the hand, clear of the grasp, stops the approach at the distance the hand's meshes
    travel to it (within one step), naming the link that reaches it and the box."""
    robot, box, _, _ = panda
    _, q, p, R = _free_pair(panda)
    blocker, link, travel = _blocker(robot, collision_model(robot, box, ()), q)
    model = collision_model(robot, box, (blocker,))
    assert first_contact(model, q[None], p, R, robot.gripper.opening[1]) is None  # the grasp is clear of it
    why = approach_check(robot, model, q, p, R, DISTANCE, t0=0.25)
    assert why is not None and why.kind is ReasonKind.APPROACH and why.t == 0.25
    assert why.bodies == ((link, "obstacle blocker"),)
    # within a step after the straight line's contact, or a few micrometres before it: the joints move linearly
    # between the steps, and the contact is the first the bisection finds on that path
    assert travel - RESOLUTION <= why.value < travel + STEP + 1e-9
    assert why.text == f"approach at t = 0.25 s ({link} with obstacle blocker at {why.value:.3g} m from the grasp)"
    assert 0.0 < travel <= GAP + 1e-9


def test_without_the_collision_check_the_blocked_approach_would_pass(panda, monkeypatch):
    """The blocked approach fails because of the collision check: with it removed the answer is None."""
    robot, box, _, _ = panda
    _, q, p, R = _free_pair(panda)
    blocker, _, _ = _blocker(robot, collision_model(robot, box, ()), q)
    model = collision_model(robot, box, (blocker,))
    monkeypatch.setattr(approach, "first_contact", lambda *args: None)
    assert approach_check(robot, model, q, p, R, DISTANCE) is None


def test_a_pre_grasp_pose_out_of_the_workspace_is_out_of_reach(panda):
    """Two metres back leaves the Panda's workspace (its reach is 0.855 m): out of reach on this branch."""
    robot, _, model, _ = panda
    _, q, p, R = _free_pair(panda)
    why = approach_check(robot, model, q, p, R, 2.0, t0=0.0)
    assert why is not None and why.kind is ReasonKind.APPROACH and why.bodies == ()
    assert why.text.startswith("approach at t = 0 s (pre-grasp pose 2 m back is out of reach on this branch (")
    walk = approach_path(robot, q, 2.0)
    assert walk.failure and walk.s[-1] < 2.0
    base = robot.model.jointPlacements[1].translation
    assert np.linalg.norm(_tool(robot, walk.q[-1]).translation - base) < 1.2  # stopped inside the reach


def test_without_the_limits_the_walk_would_leave_them(panda, monkeypatch):
    """The reach check respects the limits: with them removed, two metres back ends outside the limits or
    unconverged, and the reason still says out of reach only because the walk cannot follow the line."""
    robot, _, _, _ = panda
    _, q, _, _ = _free_pair(panda)
    wide = approach._Limits(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
    monkeypatch.setattr(approach, "_limits", lambda model: wide)
    loose = approach_path(robot, q, DISTANCE * 3)
    monkeypatch.undo()
    strict = approach_path(robot, q, DISTANCE * 3)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    outside = np.any((loose.q < lo - 1e-9) | (loose.q > hi + 1e-9), axis=1)
    assert outside.any()  # the unconstrained walk leaves the limits
    assert strict.failure and "limit" in strict.failure
    assert np.all((strict.q >= lo - 1e-12) & (strict.q <= hi + 1e-12))


def test_an_arm_without_geometry_checks_the_reach_only(panda):
    """The paper's 3R has no collision geometry: a free approach is None, a far one out of reach."""
    robot = mag.load_robot(ROBOTS / "planar_3r.urdf")
    _, box, _, _ = panda
    model = collision_model(robot, box, ())
    assert not model.checked
    q = np.array([0.3, 0.6, 0.4])[: robot.nq]
    far = approach_check(robot, model, q, np.zeros(3), np.eye(3), 5.0)
    assert far is not None and "out of reach" in far.detail


def test_an_evaluation_checks_the_approach_of_an_arm_without_geometry(tmp_path):
    """An evaluation with an approach on an arm whose URDF has no collision geometry (the UR5's, stripped) still
    checks its reach: a pair whose pre-grasp point, 2 m back along the tool's z from its start, is farther from
    the shoulder joint than the arm is long (its joints' and tool frame's offsets summed; forward kinematics here)
    is infeasible with an approach reason, and a pair left feasible has its point within that length; 10 cm back
    keeps pairs. A planar task has no approach (the tool backs off out of its plane): refused."""
    import re

    src = mag.load_robot("ur5").source
    text = re.sub(r"<collision>.*?</collision>|<visual>.*?</visual>", "", Path(src).read_text(), flags=re.S)
    bare = tmp_path / "ur5_bare.urdf"
    bare.write_text(text)
    robot = mag.load_robot(bare, mag.RobotOptions(ee_frame="tool0"))
    assert not collision_model(robot, mag.load_object("box"), ()).checked
    box, task = mag.load_object("box"), mag.load_task("spatial_line")
    model, data = robot.model, robot.data
    length = sum(np.linalg.norm(model.jointPlacements[j].translation) for j in range(3, model.njoints))
    length += np.linalg.norm(model.frames[robot.ee_frame_id].placement.translation)
    free = mag.evaluate(robot, box, task, require_feasible=False, jobs=1)
    far = mag.evaluate(robot, box, task, approach=2.0, require_feasible=False, jobs=1)
    beyond = 0
    for i in np.flatnonzero(free.feasible):
        pin.framesForwardKinematics(model, data, free.q[i, 0])
        tool, shoulder = data.oMf[robot.ee_frame_id], data.oMi[2].translation
        out = np.linalg.norm(tool.translation - 2.0 * tool.rotation[:, 2] - shoulder) > length
        beyond += out
        if out or not far.feasible[i]:
            assert far.reasons[i].startswith("approach at t = 0 s (pre-grasp pose 2 m back is out of reach"), \
                far.reasons[i]
    assert beyond > 0 and far.feasible.sum() < free.feasible.sum()
    near = mag.evaluate(robot, box, task, approach=0.1, jobs=1)
    assert near.feasible.any()
    with pytest.raises(mag.MagError, match="approach: backs the tool off along its z axis, out of a planar task"):
        mag.evaluate(mag.load_robot(ROBOTS / "planar_3r.urdf"), "rectangle", "paper_line", approach=0.1)


def test_an_obstacle_smaller_than_a_step_is_caught_between_steps(monkeypatch):
    """A ball of 1.5 mm radius 12 mm behind the Franka hand's back (a top grasp of the box lowered 0.15 m): at the
    approach's steps 10 mm and 15 mm back it is outside the hand and then wholly inside it, clear of its
    triangles both times (trimesh on the hand's mesh moved back along the tool's z, here), so only a check
    between the steps finds it: the approach is blocked by the hand and the ball between 10 and 15 mm back.
    Without that check the pair would pass."""
    robot, box = mag.load_robot("panda"), mag.load_object("box")
    K, T = 21, 2.0
    t = np.linspace(0.0, T, K)
    s = 10 * (t / T) ** 3 - 15 * (t / T) ** 4 + 6 * (t / T) ** 5
    zero = np.zeros(K)
    poses = np.column_stack([np.full(K, 0.5), zero, 0.45 - 0.15 * s, zero, zero, zero, np.ones(K)])
    task = mag.Task.from_samples(t, poses, gravity=[0.0, 0.0, -9.81], name="lower")
    grasp = np.array([[0.0, 0.0, 0.02, 1.0, 0.0, 0.0, 0.0]])
    free = mag.evaluate(robot, box, task, candidates=grasp)
    q = free.q[0, 0]
    radius, centre = 0.0015, np.array([0.5, 0.08, 0.6117])
    hand = _in_tool(robot, collision_model(robot, box, ()), q, "panda_hand")
    in_tool = _tool(robot, q).actInv(centre)

    def seen(back: float) -> tuple[bool, float]:
        x = (in_tool + np.array([0.0, 0.0, back]))[None]  # the ball in the tool frame once it backed off
        return bool(hand.contains(x)[0]), float(trimesh.proximity.closest_point(hand, x)[1][0])

    assert STEP == 0.005 and hand.is_watertight
    assert seen(0.010)[0] is False and seen(0.010)[1] > radius  # outside, clear, at one step
    assert seen(0.015)[0] is True and seen(0.015)[1] > radius  # inside, clear of every triangle, at the next
    assert seen(0.012)[1] < radius  # the surface passes through it between them
    env = [{"name": "ball", "shape": "sphere", "radius": radius, "pose": {"xyz": centre.tolist()}}]
    ev = mag.evaluate(robot, box, task, candidates=grasp, environment=env, approach=DISTANCE, require_feasible=False)
    assert not ev.feasible.any()
    for reason in ev.reasons:
        assert reason.startswith("approach at t = 0 s (panda_hand with obstacle ball at "), reason
        assert 0.010 < float(reason.split(" at ")[2].split(" m")[0]) <= 0.015
    monkeypatch.setattr(approach, "_between_steps", lambda *args, **kwargs: None)
    unchecked = mag.evaluate(robot, box, task, candidates=grasp, environment=env, approach=DISTANCE)
    assert unchecked.feasible.all()


def _coal_hits(model, q: np.ndarray, p: np.ndarray, R: np.ndarray, opening: float | None) -> set[tuple[str, str]]:
    """The pairs coal finds in collision at ``q`` with the object resting at (p, R) and the fingers at ``opening``
    (:func:`scene_geometry.coal_contacts`), but the object's with the obstacles."""
    model.hold(q, p, R, opening)  # the object re-attached where it rests, as the approach places it
    return coal_contacts(model, q, skip=model.world_pairs)


@pytest.mark.parametrize(("name", "pairs", "inside"), [("ur5", 6, 24), ("panda", 6, 24), ("xarm7", 2, 8)])
def test_the_first_contact_agrees_with_coal_sampled_densely(name, pairs, inside):
    """On the box task's first feasible pairs of each arm (the Panda's fingers slide on the box, the UR5's forearm
    holds it in its hollow, the xArm7's link 4 passes near it), the approach's first contact against coal at 24
    configurations inside every interval between its steps (8 for the xArm7, whose meshes cost most; the joints
    interpolated as the check takes them, a fresh GeometryData): nothing collides before the contact it reports
    (none: nowhere), and the bodies it names collide within a step after it (a contact between the samples may be
    shallower than they see)."""
    robot, box = mag.load_robot(name), mag.load_object("box")
    ev = mag.evaluate(robot, box, "spatial_line", jobs=1)
    model, path = collision_model(robot, box, ()), ev.object_path
    opening = None if robot.gripper is None else float(robot.gripper.opening[1])
    u = np.linspace(0.0, 1.0, inside + 2)[1:-1]
    for i in np.flatnonzero(ev.feasible)[:pairs].tolist():
        walk = approach_path(robot, ev.q[i, 0], DISTANCE)
        hit = first_contact(model, walk.q, path.p[0], path.R[0], opening)
        upto = len(walk.q) - 1 if hit is None else hit[0]
        for k in range(len(walk.q) - 1):
            for x in u:
                if k + x < upto - 1e-9:
                    q = pin.interpolate(robot.model, walk.q[k], walk.q[k + 1], float(x))
                    assert not _coal_hits(model, q, path.p[0], path.R[0], opening), (i, k, x, hit)
        if hit is not None:
            k = int(np.floor(hit[0]))
            near = [pin.interpolate(robot.model, walk.q[k], walk.q[min(k + 1, len(walk.q) - 1)], float(x))
                    for x in np.linspace(hit[0] - k, 1.0, 12)]
            assert any(hit[1] in _coal_hits(model, q, path.p[0], path.R[0], opening) for q in near), (i, hit)


def _geometry_points(model, g: int) -> np.ndarray:
    """(V, 3) points of geometry ``g`` in its own frame: a mesh's vertices (trimesh, scaled) or a box's corners."""
    go = model.geom_model.geometryObjects[g]
    if isinstance(go.geometry, coal.Box):
        half = np.asarray(go.geometry.halfSide)
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    return np.asarray(trimesh.load(go.meshPath, force="mesh").vertices) * np.asarray(go.meshScale)


def test_the_hand_and_fingers_are_bounded_against_the_resting_object():
    """Between two steps of a Panda approach the hand and the fingers move against the object, which rests: their
    pairs are among those the intervals bound (they are on the object's joint while it is held), and each pair's
    bound covers how far the points of the hand's mesh and the fingers' boxes move between the steps (Pinocchio's
    placements at 20 points of the interval, the mesh read by trimesh)."""
    robot, box = mag.load_robot("panda"), mag.load_object("box")
    ev = mag.evaluate(robot, box, "spatial_line", jobs=1)
    model, path = collision_model(robot, box, ()), ev.object_path
    walk = approach_path(robot, ev.q[int(np.flatnonzero(ev.feasible)[0]), 0], DISTANCE)
    opening = float(robot.gripper.opening[1])
    model.hold(walk.q[0], path.p[0], path.R[0], opening)
    bounds, pairs = approach._step_bounds(model, walk.q)
    hand = {"panda_hand", "panda_leftfinger", "panda_rightfinger"}
    checked = set()
    for n, c in enumerate(pairs.tolist()):
        a, b = (int(x) for x in model._pairs[c])
        g = a if b == model.object_index else b if a == model.object_index else None
        if g is None or model.names[g] not in hand:
            continue
        points = _geometry_points(model, g)
        for k in (0, len(walk.q) // 2, len(walk.q) - 2):
            placed = []
            for x in np.linspace(0.0, 1.0, 20):
                q = pin.interpolate(robot.model, walk.q[k], walk.q[k + 1], float(x))
                model.hold(walk.q[0], path.p[0], path.R[0], opening)  # the fingers at the opening
                pin.forwardKinematics(robot.model, robot.data, q)
                pin.updateGeometryPlacements(robot.model, robot.data, model.geom_model, model.geom_data)
                M = model.geom_data.oMg[g]
                placed.append(points @ M.rotation.T + M.translation)
            moved = max(float(np.max(np.linalg.norm(p - placed[0], axis=1))) for p in placed)
            assert 0.0 < moved <= bounds[k, n], (model.names[g], k, moved, bounds[k, n])
        checked.add(model.names[g])
    assert checked == hand
