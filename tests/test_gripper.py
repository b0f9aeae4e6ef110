"""The gripper (docs/method.md#the-gripper): chords against the opening, the fingers opened and allowed to touch,
default candidates at finger depth with rolls, the mount plane; checked with geometry built here (Pinocchio's
full Panda model with its fingers moved, brute-force chords), not with mag's own output."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh
from conftest import ROOT, run_cli

import mag
from mag.feasibility.grasp_fit import chords, grasp_fit
from mag.feasibility.path_check import MOUNT_NAME, TOUCH_DEPTH, path_collisions
from mag.inputs.candidates import Candidate
from mag.inputs.gripper import Gripper
from mag.inputs.objects import GraspObject, box_inertia
from mag.inputs.robot_library import example_robot_data_root, resolve_named_robot
from mag.reasons import ReasonKind


def _brute_chord(inside, p, u, reach=1.0, n=200_001) -> float:
    """Length of the line p + s u inside a body, by sampling s on [-reach, reach]."""
    s = np.linspace(-reach, reach, n)
    return float(inside(p[None] + s[:, None] * u[None]).sum() * (s[1] - s[0]))


def test_chords_agree_with_brute_force_sampling():
    rng = np.random.default_rng(5)
    box = mag.load_object("box")
    cyl = mag.load_object("cylinder")
    half = np.asarray(box.size) / 2
    r, length = cyl.size
    bodies = [(box, lambda x: np.all(np.abs(x) <= half, axis=1)),
              (cyl, lambda x: (np.hypot(x[:, 0], x[:, 1]) <= r) & (np.abs(x[:, 2]) <= length / 2))]
    for obj, inside in bodies:
        for _ in range(20):
            p = rng.uniform(-0.03, 0.03, 3)
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            assert chords(obj, p[None], u[None])[0] == pytest.approx(_brute_chord(inside, p, u), abs=2e-5)
    assert chords(box, np.array([[0.5, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))[0] == 0.0  # the line misses


def test_a_box_wider_than_the_opening_is_refused_with_chord_and_opening():
    panda = mag.load_robot("panda")
    assert panda.gripper is not None and panda.gripper.opening == (0.0, 0.08)
    down = np.diag([1.0, -1.0, -1.0])  # approach along the object's -z, fingers closing along the object's y
    wide, exact, over = (GraspObject(name="b", mass=1.0, inertia=box_inertia(1.0, (0.2, w, 0.06)), shape="box",
                                     size=(0.2, w, 0.06)) for w in (0.1, 0.08, 0.08 + 1e-6))
    cand = [Candidate(id=1, r_p=np.array([0.0, 0.0, 0.01]), R_g=down)]
    why = grasp_fit(panda.gripper, wide, cand).why[0]
    assert why is not None and why.kind is ReasonKind.GRIPPER
    assert "chord 0.1 m" in why.text and "opening 0 .. 0.08 m" in why.text
    fit = grasp_fit(panda.gripper, exact, cand)  # the boundary: a chord equal to the full opening fits
    assert fit.why[0] is None and fit.opening[0] == pytest.approx(0.08)
    assert grasp_fit(panda.gripper, over, cand).why[0] is not None
    assert grasp_fit(mag.load_robot("ur5").gripper, wide, cand).why[0] is None  # a bare flange: no opening check


def _full_panda_geometry():
    """example-robot-data's whole Panda (fingers included) with its collision geometry."""
    urdf, _ = resolve_named_robot("panda")
    model = pin.buildModelFromUrdf(str(urdf))
    share = str(example_robot_data_root().parents[1])
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, package_dirs=[share])
    return model, geom


@pytest.fixture(scope="module")
def panda_box():
    panda, box = mag.load_robot("panda"), mag.load_object("box")
    return panda, box, mag.evaluate(panda, box, "spatial_line")


def test_the_panda_ranks_grasps_its_fingers_straddle(panda_box):
    """Every feasible pair of the bundled task, rebuilt on the full Panda with both fingers at half the holding
    opening: the object lies between the finger pads, 5 mm (half the margin) from each, and the palm is off it."""
    panda, box, ev = panda_box
    assert ev.feasible.sum() >= 5
    _hands_straddle(panda, box, ev)


def _hands_straddle(panda, box, ev, pairs=6):
    """The first ``pairs`` feasible pairs of ``ev`` rebuilt on the full Panda (test above)."""
    model, geom = _full_panda_geometry()
    obj_index = geom.addGeometryObject(pin.GeometryObject("box", 0, pin.SE3.Identity(), coal.Box(*box.size)))
    hand = [g for g, go in enumerate(geom.geometryObjects) if go.name.startswith(("panda_leftfinger",
                                                                                   "panda_rightfinger", "panda_hand"))]
    for g in hand:
        geom.addCollisionPair(pin.CollisionPair(g, obj_index))
    data, gdata = model.createData(), pin.GeometryData(geom)
    fit = grasp_fit(panda.gripper, box, [Candidate(id=0, r_p=ev.r_p[i], R_g=ev.R_g[i]) for i in range(len(ev))])
    for i in np.flatnonzero(ev.feasible)[:pairs]:
        q = pin.neutral(model)
        for name in panda.joint_names:
            q[model.idx_qs[model.getJointId(name)]] = ev.q[i, 0, panda.joint_names.index(name)]
        for finger in panda.gripper.finger_joints:
            q[model.idx_qs[model.getJointId(finger)]] = fit.opening[i] / 2
        geom.geometryObjects[obj_index].placement = pin.SE3(ev.object_path.R[0], ev.object_path.p[0])
        pin.computeDistances(model, data, geom, gdata, q)
        gaps = {geom.geometryObjects[p.first].name: gdata.distanceResults[k].min_distance
                for k, p in enumerate(geom.collisionPairs)}
        assert min(gaps.values()) > -TOUCH_DEPTH, gaps  # nothing of the hand inside the box
        # half the opening beyond the chord each side: 5 mm with the 10 mm margin, 0 at the full opening (the
        # URDF's closed pads overlap by 0.02 mm)
        expected = (fit.opening[i] - fit.chord[i]) / 2
        assert min(v for n, v in gaps.items() if "finger" in n) == pytest.approx(expected - 2e-5, abs=2e-6)
        pads = [gdata.oMg[g].translation for g, go in enumerate(geom.geometryObjects) if go.name.endswith("finger_3")]
        closing = ev.object_path.R[0] @ ev.R_g[i] @ panda.gripper.tool_axis
        centre = ev.object_path.p[0] + ev.object_path.R[0] @ (ev.r_p[i] + ev.R_g[i] @ panda.gripper.frame_p)
        sides = [float((p - centre) @ closing) for p in pads]
        assert min(sides) < 0 < max(sides)  # one pad each side of the tool point along the closing axis


def test_a_moved_tool_frame_keeps_the_gripper_on_the_hand():
    """The Franka hand's values are given in panda_hand_tcp; a --tcp or --ee-frame of the caller's moves the tool
    frame from it, not the fingers. A tool frame turned 90 deg about the approach ranks the same hand poses (the
    default rolls turn with it): the same 38 feasible pairs with the same MAG values. A tool point 0.05 m beyond
    the pads, or on panda_hand (0.1034 m behind them), puts the default candidates' hands where they were, and
    every feasible pair rebuilt on the full Panda holds the box between its pads. A grasp given at a tool point
    whose hand is off the box is refused as gripper (the fingers close on nothing), the same hand pose given in
    the turned tool frame is feasible as in the hand's."""
    turned = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, np.pi / 2), np.zeros(3))
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    own = mag.evaluate("panda", box, "spatial_line")
    mags = np.sort(own.MAG[own.feasible])
    rot = mag.evaluate(mag.load_robot("panda", mag.RobotOptions(tcp=turned)), box, "spatial_line")
    np.testing.assert_allclose(np.sort(rot.MAG[rot.feasible]), mags, rtol=0, atol=1e-9)
    for opts, offset in ((mag.RobotOptions(tcp=pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05]))), [0, 0, -0.05]),
                         (mag.RobotOptions(ee_frame="panda_hand"), [0, 0, 0.1034])):
        panda = mag.load_robot("panda", opts)
        np.testing.assert_allclose(panda.gripper.frame_p, offset, atol=1e-12)
        ev = mag.evaluate(panda, box, "spatial_line")
        hands = np.array([r + R @ panda.gripper.frame_p for r, R in zip(ev.r_p, ev.R_g, strict=True)])
        np.testing.assert_allclose(np.unique(hands.round(9), axis=0), np.unique(own.r_p.round(9), axis=0), atol=1e-9)
        assert ev.feasible.sum() == own.feasible.sum()
        _hands_straddle(panda, box, ev, pairs=3)
    down = pin.Quaternion(0.0, 1.0, 0.0, 0.0).toRotationMatrix()  # the approach down onto the top face (z = 0.04)
    far = mag.evaluate(mag.load_robot("panda", mag.RobotOptions(tcp=pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])))),
                       box, "spatial_line", candidates=[Candidate(id=1, r_p=np.array([0.0, 0.0, 0.02]), R_g=down)],
                       require_feasible=False)
    assert len(far) and all("gripper" in str(w) and "they close on nothing" in str(w) for w in far.reasons)
    same = [mag.evaluate(mag.load_robot("panda", o), box, "spatial_line", require_feasible=False,
                         candidates=[Candidate(id=1, r_p=np.array([0.0, 0.0, 0.02]), R_g=R)])
            for o, R in ((None, down), (mag.RobotOptions(tcp=turned), down @ turned.rotation))]
    assert same[0].feasible.sum() == same[1].feasible.sum() > 0


def test_fingers_may_touch_the_object_but_not_sink_into_it(panda_box):
    panda, box, ev = panda_box
    i = int(np.flatnonzero(ev.feasible)[0])
    model = path_collisions(panda, box)
    fit = grasp_fit(panda.gripper, box, [Candidate(id=0, r_p=ev.r_p[i], R_g=ev.R_g[i])])
    q, p, R, t = ev.q[i, :1], ev.object_path.p[:1], ev.object_path.R[:1], ev.t[:1]
    chord = float(fit.chord[0])
    assert model.first_collision(q, p, R, t, chord + 0.01) is None  # the holding opening
    assert model.first_collision(q, p, R, t, chord - 0.4 * TOUCH_DEPTH) is None  # resting on it: allowed
    inside = model.first_collision(q, p, R, t, chord - 0.01)  # each finger 5 mm inside the box
    assert inside is not None and inside.kind is ReasonKind.COLLISION
    assert any("finger" in a + b and "held object" in a + b for a, b in inside.bodies)


def test_a_touch_link_with_a_mesh_may_touch_the_object_but_not_sink_into_it():
    """A gripper whose touch link has a collision mesh (the UR5's wrist_3_link): coal refuses a negative security
    margin on a mesh, so that link is its convex hull; the box placed against the hull by coal's own distance, 0.4
    of the allowance deep is free, 4 times it deep collides and names the two bodies."""
    ur5 = mag.load_robot("ur5")
    flange = Gripper(opening=(0.0, 0.085), closing_axis=np.array([0.0, 1.0, 0.0]), finger_depth=0.0,
                         touch_links=("wrist_3_link",))
    robot = dataclasses.replace(ur5, gripper=flange)
    box = dataclasses.replace(mag.load_object("box"), size=(0.06, 0.05, 0.04))
    model = path_collisions(robot, box)
    link = model.names.index("wrist_3_link")
    hull = model.geom_model.geometryObjects[link].geometry
    assert isinstance(hull, coal.ConvexBase)
    q = pin.neutral(robot.model)
    q[1], q[2] = -1.2, 1.0  # the wrist well above the mount plane, away from the other links
    pin.forwardKinematics(robot.model, robot.data, q)
    pin.updateGeometryPlacements(robot.model, robot.data, model.geom_model, model.geom_data)
    at = model.geom_data.oMg[link]
    toward = at.rotation @ np.array([0.0, 0.0, 1.0])  # the box beside the flange, along the tool axis
    far = at.translation + 0.2 * toward
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    placed = coal.Transform3s(np.eye(3), far)
    gap = coal.distance(hull, coal.Transform3s(at.rotation, at.translation), coal.Box(*box.size), placed, request,
                        result)
    normal = np.asarray(result.normal, dtype=float)  # from the hull to the box
    t = np.zeros(1)
    for depth, free in ((0.4 * TOUCH_DEPTH, True), (4 * TOUCH_DEPTH, False)):
        p = far - (gap + depth) * normal
        reason = model.first_collision(q[None], p[None], np.eye(3)[None], t)
        assert (reason is None) is free, (depth, reason)
        if not free:
            assert ("wrist_3_link", "held object") in reason.bodies
    ev = mag.evaluate(robot, box, "spatial_line", candidates=None, require_feasible=False)
    assert ev.feasible.any()  # it ranks (a mesh with a negative margin raised inside coal)


def test_default_candidates_sit_at_finger_depth_with_rolls(panda_box):
    panda, box, ev = panda_box
    half = np.asarray(box.size) / 2
    depth = np.min(half[None] - np.abs(ev.r_p), axis=1)
    assert np.allclose(depth, panda.gripper.finger_depth)
    ids = np.unique(ev.ids)
    # 10 surface points of the box, 4 rolls each; on the 4 long faces the two points rolled to close along the
    # box's length are one pose once centred on their chord (2 rolls each): 8 fewer
    assert len(ids) == 4 * 10 - 4 * 2
    ur5 = mag.evaluate("ur5", box, "spatial_line", collisions=False)
    assert len(np.unique(ur5.ids)) == 10 and np.allclose(np.min(half[None] - np.abs(ur5.r_p), axis=1), 0.0)
    two = mag.evaluate("ur5", box, "spatial_line", rolls=2, collisions=False)
    assert len(np.unique(two.ids)) == 20
    with pytest.raises(mag.MagError, match=r"^rolls: got 0; expected a whole number of rolls from 1 to 72$"):
        mag.evaluate("ur5", box, "spatial_line", rolls=0)


def test_rolls_option_on_the_cli():
    bad = run_cli("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--rolls", "0")
    assert bad.exit_code != 0 and "rolls" in bad.output and "Traceback" not in bad.output


def test_the_mount_plane_is_an_obstacle_unless_turned_off(tmp_path: Path):
    ur5 = mag.load_robot("ur5")
    model = path_collisions(ur5, mag.load_object("box"))
    q = np.zeros((1, ur5.nq))
    q[0, 1] = 1.2  # shoulder lift down past the horizontal: the upper arm goes below the base plane
    pin.forwardKinematics(model.arm.model, model.arm.data, q[0])
    assert model.arm.data.oMi[3].translation[2] < -0.1  # the elbow is below z = 0 (computed here)
    p = np.array([[2.0, 2.0, 2.0]])  # the object far away
    hit = model.first_collision(q, p, np.eye(3)[None], np.zeros(1))
    assert hit is not None and any(MOUNT_NAME in b for pair in hit.bodies for b in pair)
    urdf, _ = resolve_named_robot("ur5")
    (tmp_path / "ur5.urdf").write_text(urdf.read_text())
    share = example_robot_data_root().parents[1]
    (tmp_path / "ur5.yaml").write_text(f"mount: none\nee_frame: tool0\npackage_dirs: [{share}]\n")
    free = mag.load_robot(tmp_path / "ur5.urdf")
    assert free.mount == "none"
    hit = path_collisions(free, mag.load_object("box")).first_collision(q, p, np.eye(3)[None], np.zeros(1))
    assert hit is None or all(MOUNT_NAME not in b for pair in hit.bodies for b in pair)


def test_a_bad_gripper_block_names_the_field(tmp_path: Path):
    urdf, _ = resolve_named_robot("panda")
    (tmp_path / "panda.urdf").write_text(urdf.read_text())
    side = tmp_path / "panda.yaml"
    side.write_text("ee_frame: panda_hand_tcp\ngripper:\n  opening: [0.08, 0.0]\n  closing_axis: [0, 1, 0]\n")
    with pytest.raises(mag.MagError, match="opening"):
        mag.load_robot(tmp_path / "panda.urdf")
    side.write_text("ee_frame: panda_hand_tcp\ngripper:\n  opening: [0.0, 0.08]\n  closing_axis: [0, 1, 0]\n"
                    "  finger_joints: [panda_joint7]\n")
    with pytest.raises(mag.MagError, match=r"gripper.finger_joints\[0\]"):
        mag.load_robot(tmp_path / "panda.urdf")
    side.write_text("ee_frame: panda_hand_tcp\ngripper:\n  opening: [0.0, 0.08]\n  closing_axis: [0, 1, 0]\n"
                    "  touch_links: [no_such_link]\n")
    with pytest.raises(mag.MagError, match="no_such_link"):
        mag.load_robot(tmp_path / "panda.urdf")
    side.write_text("ee_frame: panda_hand_tcp\ngripper:\n  opening: [0.0, 0.08]\n  closing_axis: [0, 1, 0]\n"
                    "  finger_joints: [panda_finger_joint1, panda_finger_joint1]\n")  # the other finger left shut
    with pytest.raises(mag.MagError, match=r"panda.yaml: gripper: finger_joints names 'panda_finger_joint1' twice; "
                                           r"expected each finger joint once"):
        mag.load_robot(tmp_path / "panda.urdf")
    assert ROOT.is_dir()


def test_an_opening_beyond_the_finger_joints_travel_is_refused():
    """Each finger moves half the opening: an opening of 0.5 m puts the Panda's finger joints at 0.25 m, past their
    0.04 m limit (the fingers' geometry would be placed where the URDF cannot move them)."""
    from mag.scoring.series import collision_model

    panda = mag.load_robot("panda")
    hand = panda.gripper
    assert hand is not None and hand.opening == (0.0, 0.08)  # its full travel: accepted
    wide = dataclasses.replace(hand, opening=(0.0, 0.5))
    refused = (r"gripper.opening: the fingers open to 0.5 m: finger joint 'panda_finger_joint1' would move from 0 to "
               r"0.25 m, outside its limits \[0, 0.04\] \[m\]; expected an opening of at most 0.08 m")
    with pytest.raises(mag.MagError, match=r"panda.urdf: " + refused):  # when the robot is loaded
        mag.load_robot("panda", mag.RobotOptions(gripper=wide))
    with pytest.raises(mag.MagError, match=refused):  # a Robot put together by hand: by its collision model
        collision_model(dataclasses.replace(panda, gripper=wide), mag.load_object("box"), ())
    with pytest.raises(mag.MagError, match=r"'panda_finger_joint1' named twice; expected each finger joint once"):
        dataclasses.replace(hand, finger_joints=("panda_finger_joint1",) * 2)  # the API's gripper too


@pytest.mark.parametrize("wrist", [0.0, 0.7])
def test_fingers_on_a_locked_wrist_open_where_the_urdf_puts_them(wrist):
    """The Panda with its joint 7 locked (the fingers then ride on joint 6; a lock of the last joint was refused
    with 'finger joint hangs from joint panda_joint7'): at an opening of 6 cm, mag's finger geometries sit where
    Pinocchio places them on the full URDF with joint 7 at its lock and each finger joint at 3 cm."""
    from scene_geometry import placed_urdf_geometry

    from mag.inputs.robot import RobotOptions

    robot = mag.load_robot("panda", RobotOptions(locked_joints={"panda_joint7": wrist}))
    assert robot.nv == 6
    model = path_collisions(robot, mag.load_object("box"))
    q = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.6])
    model.set_opening(0.06)
    arm, geom = model.arm, model.geom_model
    data = pin.GeometryData(geom)
    pin.forwardKinematics(arm.model, arm.data, q)
    pin.updateGeometryPlacements(arm.model, arm.data, geom, data)
    _, full_geom, full_gdata = placed_urdf_geometry("panda", {
        **dict(zip(robot.joint_names, q.tolist(), strict=True)), "panda_joint7": wrist, "panda_finger_joint1": 0.03,
        "panda_finger_joint2": 0.03})
    fingers = [g for g in model.arm.fingers]
    assert len(fingers) >= 2
    for g in fingers:
        name = geom.geometryObjects[g].name
        f = full_geom.getGeometryId(name)
        np.testing.assert_allclose(data.oMg[g].homogeneous, full_gdata.oMg[f].homogeneous, atol=1e-9)


def test_no_feasible_pair_for_the_gripper_says_so():
    """A 15 cm cube is wider than the Franka hand's 8 cm opening every way: every pair is refused for the gripper,
    and the no-feasible error says the candidates, not the base or the task, are what to change."""
    cube = GraspObject(name="cube", shape="box", size=(0.15, 0.15, 0.15), mass=1.0,
                       inertia=box_inertia(1.0, (0.15, 0.15, 0.15)))
    with pytest.raises(mag.MagError) as err:
        mag.evaluate("panda", cube, "spatial_line")
    text = str(err.value)
    assert "reasons: gripper" in text and "most candidates do not fit the gripper's opening" in text
    assert "grippers differ" not in text


def test_a_gripper_share_short_of_most_is_told_as_its_count():
    """The Panda turning the box half a turn about x: the gripper is the most common reason but refuses fewer than
    half the pairs; the error counts them instead of saying most, and shows one such reason."""
    turn = mag.Task(name="half turn", space=mag.TaskSpace.SPATIAL, p0=[0.5, 0.0, 0.3], p1=[0.5, 0.0, 0.3],
                    R0=np.eye(3), R1=pin.rpy.rpyToMatrix(np.pi, 0.0, 0.0), duration=2.0, samples=31,
                    gravity=[0.0, 0.0, -9.81])
    ev = mag.evaluate("panda", "box", turn, require_feasible=False)
    assert not ev.feasible.any()
    gripper = sum(r.startswith(ReasonKind.GRIPPER.value) for r in ev.reasons)
    assert gripper == max(Counter(r.split(" ")[0] for r in ev.reasons).values()) and 2 * gripper < len(ev)
    with pytest.raises(mag.MagError) as err:
        mag.evaluate("panda", "box", turn)
    text = str(err.value)
    assert f"the candidates of {gripper} of {len(ev)} pairs do not fit the gripper's opening" in text
    assert "most candidates" not in text and "the most common: gripper (chord " in text


def test_a_scene_with_a_bare_flange_says_its_default_candidates_take_one_roll(tmp_path):
    """A UR5 (no gripper) and a Panda holding the long box: the scene's default candidates are on the surface with
    one roll, so the Panda's closing axis never lies along the box's thin side; the Panda's no-feasible error says
    why (docs/method.md#the-gripper), not only to move its base."""
    task = (ROOT / "tasks" / "spatial_line.yaml").read_text().replace("samples: 51", "samples: 21")
    assert "samples: 21" in task
    (tmp_path / "line.yaml").write_text(task)
    (tmp_path / "mixed.yaml").write_text(f"""name: mixed
object: {ROOT / "objects" / "long_box.yaml"}
task: line.yaml
candidates: {{pitch: 0.2}}
arms:
  - {{name: ur, robot: ur5, base: {{xyz: [0.0, -0.3, 0.0], rpy: [0.0, 0.0, 0.3]}}}}
  - {{name: pa, robot: panda, base: {{xyz: [0.5, 0.5, 0.1], rpy: [0.0, 0.0, -1.5707963267948966]}},
     grasp_rpy: [0.0, 0.0, 1.5707963267948966]}}
""")
    result = run_cli("evaluate", "--scene", str(tmp_path / "mixed.yaml"), "--out", str(tmp_path / "o.csv"))
    assert result.exit_code == 1
    line = result.output.strip().splitlines()[-1]
    assert "arm 'pa'" in line and "reasons: gripper" in line
    assert "an arm has no gripper: a scene's default candidates then take one roll, on the surface" in line


def test_default_candidates_sit_on_the_middle_of_their_chord(tmp_path):
    """The Panda's default candidates on an STL copy of the box (evenly sampled surface points): each tool point is
    the middle of its chord along the closing axis, checked by slab clipping against the box's faces here, so
    the fingers straddle it; no two are one pose; pairs are feasible (none were: one finger sank into the box)."""
    from mag.evaluate import chosen_candidates

    box = mag.load_object("box")
    trimesh.creation.box(extents=box.size).export(tmp_path / "box.stl")
    (tmp_path / "m.yaml").write_text("name: meshbox\nshape: mesh\nfile: box.stl\nmass: 2.0\n")
    mesh_box = mag.load_object(tmp_path / "m.yaml")
    robot, task = mag.load_robot("panda"), mag.load_task("spatial_line")
    cands = chosen_candidates(robot, mesh_box, task, None, None)
    assert robot.gripper is not None and len(cands) > 20
    half = np.asarray(box.size) / 2
    for c in cands:
        u = c.R_g @ robot.gripper.closing_axis
        with np.errstate(divide="ignore"):
            ends = np.sort(np.stack([(-half - c.r_p) / u, (half - c.r_p) / u]), axis=0)  # per axis, where it crosses
        lo, hi = ends[0][np.abs(u) > 1e-12].max(), ends[1][np.abs(u) > 1e-12].min()
        if lo <= hi:  # the line meets the box: the tool point halfway
            assert abs(lo + hi) < 1e-8, (c.id, lo, hi)
    poses = {(np.round(np.concatenate([c.r_p, c.R_g.ravel()]), 9) + 0.0).tobytes() for c in cands}
    assert len(poses) == len(cands) and [c.id for c in cands] == list(range(1, len(cands) + 1))
    assert mag.evaluate(robot, mesh_box, task).feasible.any()


def test_a_sidecar_without_a_tool_frame_gives_its_gripper_in_the_default_one(tmp_path):
    """A Panda sidecar with the Franka hand but no ee_frame: its gripper is given in the default tool frame
    (panda_hand_tcp, the deepest of the 7R chain); an --ee-frame panda_hand of the caller's moves the tool frame
    0.1034 m behind it, and the gripper stays on the hand (it was taken in the caller's frame: no pair feasible;
    found by a helper)."""
    from mag.inputs.robot_library import urdf_for

    side = tmp_path / "side.yaml"
    side.write_text("\n".join(line for line in (ROOT / "robots" / "named" / "panda.yaml").read_text().splitlines()
                              if not line.startswith("ee_frame")) + "\n")
    urdf, _ = urdf_for("panda")
    own = mag.load_robot(urdf, sidecar=side)
    assert own.ee_frame == "panda_hand_tcp" and not own.gripper.moved
    hand = mag.load_robot(urdf, mag.RobotOptions(ee_frame="panda_hand"), sidecar=side)
    np.testing.assert_allclose(hand.gripper.frame_p, [0.0, 0.0, 0.1034], atol=1e-12)
    box = mag.load_object(ROOT / "objects" / "box.yaml")
    counts = [int(mag.evaluate(r, box, "spatial_line").feasible.sum()) for r in (hand, own)]
    assert counts[0] == counts[1] > 0
