"""One test per feasibility check, each failing when its check is removed: joint limits (the path check
and check_limits itself), singularity (at a sample and between samples), reach (unreachable at t = 0;
analytic and numerical IK) and actuator saturation (flag, and --reject-saturated). The path-jump
check's test is in test_fast_ik.py.

All on the paper's planar 3R arm (a copy of robots/planar_3r.urdf with one attribute changed),
with expectations derived by hand from the arm's geometry, not from mag's output.
"""

import csv
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import run_cli

import mag
from mag.inputs.candidates import Candidate
from mag.inputs.space import TaskSpace
from mag.inputs.task import Task
from mag.physics.ik.base import LIMIT_TOLERANCE, check_limits
from mag.reasons import ReasonKind

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
L1, L2, L3 = 1.04, 1.04, 0.92  # Table 2 [m]
M3 = 6.1  # Table 2, link 3 [kg]
G = 9.81


def arm_copy(tmp_path: Path, joints: dict[str, dict[str, str]] | None = None,
             lengths: tuple[float, float, float] | None = None) -> Path:
    """A copy of the paper arm (URDF + sidecar) with joint <limit> attributes and/or link lengths changed."""
    tree = ET.parse(ROBOTS / "planar_3r.urdf")
    root = tree.getroot()
    for joint in root.iter("joint"):
        for key, value in (joints or {}).get(joint.get("name"), {}).items():
            joint.find("limit").set(key, value)
    if lengths is not None:
        offsets = {"joint2": lengths[0], "joint3": lengths[1], "ee_joint": lengths[2]}
        for joint in root.iter("joint"):
            if joint.get("name") in offsets:
                joint.find("origin").set("xyz", f"{offsets[joint.get('name')]!r} 0 0")
    urdf = tmp_path / "arm.urdf"
    tree.write(urdf)
    shutil.copy(ROBOTS / "planar_3r.yaml", tmp_path / "arm.yaml")
    return urdf


def line_task(x0: float, x1: float, y: float, phi_deg: float, samples: int = 21) -> Task:
    """The paper's kind of task: the object COM on a straight line, fixed orientation, at rest at both ends."""
    R = np.asarray(pin.rpy.rpyToMatrix(0.0, 0.0, np.deg2rad(phi_deg)))
    return Task(name="line", space=TaskSpace.PLANAR, p0=np.array([x0, y, 0.0]), p1=np.array([x1, y, 0.0]),
                R0=R, R1=R, duration=2.0, samples=samples, gravity=np.array([0.0, -G, 0.0]))


def point(i: int, rx: float, ry: float = 0.0) -> Candidate:
    """A grasp candidate at (rx, ry) [m] in the object frame, EE axes along the object's."""
    return Candidate(id=i, r_p=np.array([rx, ry, 0.0]), R_g=np.eye(3), is_com=(rx == 0.0 and ry == 0.0))


def rectangle() -> mag.GraspObject:
    """The paper's rectangle (Table 3)."""
    return mag.load_object("objects/rectangle.yaml")


def test_joint_limit_makes_the_branch_infeasible(tmp_path):
    """With joint2 limited to [0, 2 pi], the positive branch (theta2 < 0) is infeasible, naming joint2."""
    urdf = arm_copy(tmp_path, {"joint2": {"lower": "0", "upper": "6.283185307179586"}})
    ev = mag.evaluate(urdf, rectangle(), line_task(0.0, 1.5, 1.0, 10.0), candidates=[point(1, 0.0)])
    by_branch = dict(zip(ev.branches.tolist(), range(len(ev)), strict=True))
    pos, neg = by_branch["positive"], by_branch["negative"]
    assert not ev.feasible[pos]
    assert "joint2" in ev.reasons[pos] and "limit" in ev.reasons[pos] and "t = 0 s" in ev.reasons[pos]
    assert ev.feasible[neg] and ev.reasons[neg] == ""


def test_joint_limit_crossed_mid_path(tmp_path):
    """joint2's upper limit halfway between the negative branch's theta2(0) and theta2(T) (law of cosines,
    computed here) is crossed strictly inside the path; the positive branch (theta2 = -that) stays feasible."""
    phi = np.deg2rad(10.0)

    def theta2_negative(x: float) -> float:
        rw2 = (x - L3 * np.cos(phi)) ** 2 + (1.0 - L3 * np.sin(phi)) ** 2
        return float(np.arccos((rw2 - L1**2 - L2**2) / (2 * L1 * L2)))

    a, b = theta2_negative(0.0), theta2_negative(1.5)
    assert b - a > 0.1  # the elbow really opens along the path
    urdf = arm_copy(tmp_path, {"joint2": {"upper": repr((a + b) / 2)}})
    ev = mag.evaluate(urdf, rectangle(), line_task(0.0, 1.5, 1.0, 10.0), candidates=[point(1, 0.0)])
    neg, pos = ev.branches.tolist().index("negative"), ev.branches.tolist().index("positive")
    assert not ev.feasible[neg] and "joint2" in ev.reasons[neg]
    t_hit = float(ev.reasons[neg].split("t = ")[1].split(" s")[0])
    assert 0.0 < t_hit < 2.0
    assert ev.feasible[pos]


def test_singular_configuration_makes_the_pair_infeasible(tmp_path):
    """An arm with L1 = L2 = 1 m, L3 = 0.5 m carrying the COM to x = 2.5 m (phi = 0) ends fully stretched
    (theta2 = 0 exactly, det J = L1 L2 sin theta2 = 0): singular, infeasible. A grasp 0.5 m behind the
    COM never stretches the arm and stays feasible."""
    urdf = arm_copy(tmp_path, lengths=(1.0, 1.0, 0.5))
    ev = mag.evaluate(urdf, rectangle(), line_task(1.5, 2.5, 0.0, 0.0),
                      candidates=[point(1, 0.0), point(2, -0.5)])
    com = ev.ids == 1
    assert not ev.feasible[com].any()
    for reason in ev.reasons[com]:
        assert reason.startswith("singular task Jacobian at t = 2 s"), reason
    assert ev.feasible[ev.ids == 2].all()


def test_unreachable_at_start(tmp_path):
    """The COM grasp starting at x = 3.5 m (wrist 2.77 m from joint 1 > L1 + L2 = 2.08 m) is unreachable at
    t = 0; a grasp 2 m behind the COM is reachable along the whole path."""
    ev = mag.evaluate("robots/planar_3r.urdf", rectangle(), line_task(3.5, 1.5, 1.0, 0.0),
                      candidates=[point(1, 0.0), point(2, -2.0)])
    wrist = np.hypot(3.5 - L3, 1.0)
    assert wrist > L1 + L2
    for i in np.flatnonzero(ev.ids == 1):
        assert not ev.feasible[i]
        assert ev.reasons[i].startswith("unreachable at t = 0 s"), ev.reasons[i]
        assert f"{wrist:.4g} m" in ev.reasons[i]
    assert ev.feasible[ev.ids == 2].all()


def _saturation_case(tmp_path):
    """Joint 3 limited to 200 N m; grasps 0.6 m ahead of and behind the rectangle's COM."""
    urdf = arm_copy(tmp_path, {"joint3": {"effort": "200"}})
    cands = tmp_path / "cands.csv"
    cands.write_text("rx,ry\n0.6,0\n-0.6,0\n", encoding="utf-8")
    return urdf, cands


def test_saturation_flag_with_hand_computed_static_torque(tmp_path):
    """At rest (t = 0) joint 3 holds link 3 and the object against gravity: tau3 = g cos(phi) (m3 L3 / 2 +
    m (L3 - rx)), 354 N m for rx = -0.6 m, above the 200 N m effort limit: saturated, still feasible."""
    urdf, cands = _saturation_case(tmp_path)
    obj = rectangle()
    ev = mag.evaluate(urdf, obj, line_task(0.0, 1.5, 1.0, 10.0), candidates=mag.read_candidates_csv(cands))
    phi = np.deg2rad(10.0)
    for rx in (0.6, -0.6):
        tau3 = G * np.cos(phi) * (M3 * L3 / 2 + obj.mass * (L3 - rx))
        for i in np.flatnonzero(np.isclose(ev.r_p[:, 0], rx)):
            np.testing.assert_allclose(ev.tau[i, 0, 2], tau3, rtol=1e-9)
            assert ev.max_tau_ratio[i] >= tau3 / 200.0 - 1e-12
    behind = np.isclose(ev.r_p[:, 0], -0.6)
    assert ev.saturated[behind].all() and ev.feasible[behind].all()
    assert not ev.saturated[~behind].any()


def test_reject_saturated_makes_the_pair_infeasible(tmp_path):
    """`--reject-saturated` turns the saturated pairs into infeasible rows with the joint in the reason."""
    urdf, cands = _saturation_case(tmp_path)
    out = tmp_path / "r.csv"
    result = run_cli("evaluate", "--robot", str(urdf), "--object", "objects/rectangle.yaml", "--candidates",
                 str(cands), "--reject-saturated", "--out", str(out))
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open(encoding="utf-8")))
    behind = [r for r in rows if float(r["rx"]) == -0.6]
    ahead = [r for r in rows if float(r["rx"]) == 0.6]
    assert behind and ahead
    for r in behind:
        assert r["feasible"] == "false" and r["saturated"] == "true"
        assert r["reason"].startswith("saturated: joint joint3 peak |tau|")
    assert all(r["feasible"] == "true" for r in ahead)
    n_bad = sum(r["feasible"] == "false" for r in rows)
    n_rejected = sum(r["reason"].startswith("saturated") for r in rows)
    assert f"{n_bad} infeasible, {n_rejected} of them saturated (--out lists their reasons)" in result.output


@pytest.mark.parametrize("flag", [False, True])
def test_saturated_pairs_are_infeasible_only_when_rejected(tmp_path, flag):
    """The API's reject_saturated decides feasibility; the saturated flag is the same either way."""
    urdf, cands = _saturation_case(tmp_path)
    ev = mag.evaluate(urdf, rectangle(), line_task(0.0, 1.5, 1.0, 10.0), candidates=mag.read_candidates_csv(cands),
                      reject_saturated=flag)
    behind = np.isclose(ev.r_p[:, 0], -0.6)
    assert ev.saturated[behind].all()
    assert bool(ev.feasible[behind].all()) is (not flag)
    assert bool(ev.feasible[behind].any()) is not flag


def test_joint_limit_check_on_a_path_touching_both_limits(arm):
    """check_limits on the paper arm ([-2 pi, 2 pi] on every joint, URDF): a path that touches both limits
    exactly (and sits within the 1e-12 rad slack) is inside; 1e-9 rad beyond one is a violation at that
    sample, with the joint's name, the angle and the limits."""
    two_pi = 2 * np.pi
    t = np.array([0.0, 0.5, 1.0])
    q = np.array([[-two_pi, 0.0, two_pi], [0.0, two_pi + 0.5 * LIMIT_TOLERANCE, 0.0], [0.1, 0.2, 0.3]])
    assert check_limits(arm, q, t) is None
    for joint, sign in ((1, 1.0), (2, -1.0)):
        beyond = q.copy()
        beyond[2, joint] = sign * (two_pi + 1e-9)
        reason = check_limits(arm, beyond, t)
        assert reason is not None and reason.kind is ReasonKind.JOINT_LIMIT
        assert (reason.t, reason.joint, reason.value) == (1.0, f"joint{joint + 1}", sign * (two_pi + 1e-9))
        assert reason.limit == pytest.approx((-two_pi, two_pi), abs=1e-15)


def test_joint_limit_names_the_coordinate_when_nq_differs_from_nv(tmp_path):
    """joint1 continuous: q = (cos, sin, theta2, theta3), nq = 4 != nv = 3, so a violation in column 2
    (theta2) is joint2's: named by the joint whose coordinates hold that column (it was q[2])."""
    urdf = arm_copy(tmp_path)
    tree = ET.parse(urdf)
    for joint in tree.getroot().iter("joint"):
        if joint.get("name") == "joint1":
            joint.set("type", "continuous")
    tree.write(urdf)
    robot = mag.load_robot(urdf)
    assert (robot.nq, robot.nv) == (4, 3)
    q = np.array([[1.0, 0.0, 7.0, 0.0]])  # theta2 = 7 rad > 2 pi
    reason = check_limits(robot, q, np.array([0.0]))
    assert reason is not None and reason.joint == "joint2" and reason.value == 7.0


def test_singularity_between_samples_makes_the_pair_infeasible(tmp_path):
    """L1 = 1 m, L2 = L3 = 0.5 m: the wrist of the COM grasp (phi = 0, so wrist = COM - (0.5, 0)) runs along
    y = 0.5 m from x = -1 mm to +1 mm, tangent to the inner workspace circle |w| = L1 - L2 = 0.5 m at x = 0,
    reached at t = T/2 = 1 s (quintic timing, symmetric path): the arm is folded there (theta2 = pi,
    det J = L1 L2 sin theta2 = 0). With K = 20 samples t = 1 s is no sample (it lies halfway between
    samples 9 and 10, where |x| ~ 0.1 mm keeps sin theta2 ~ 1e-4 above the singular threshold): only the
    refinement between samples finds it. A grasp 0.3 m higher keeps the wrist 0.8 m from joint 1: feasible."""
    urdf = arm_copy(tmp_path, lengths=(1.0, 0.5, 0.5))
    task = line_task(0.5 - 1e-3, 0.5 + 1e-3, 0.5, 0.0, samples=20)
    t = np.linspace(0.0, 2.0, 20)
    assert np.min(np.abs(t - 1.0)) > 0.05  # t = 1 s is not a sample
    ev = mag.evaluate(urdf, rectangle(), task, candidates=[point(1, 0.0), point(2, 0.0, 0.3)])
    com = ev.ids == 1
    assert not ev.feasible[com].any()
    for reason in ev.reasons[com]:
        assert reason.startswith("singular task Jacobian at t = 1 s") and reason.endswith(", between samples)"), reason
    assert ev.feasible[~com].all()


def test_unreachable_with_numerical_ik(box, spatial_task):
    """Numerical IK (forced on the UR5): a grasp point 3 m beside the box COM, about 3.5 m from the base,
    is beyond the UR5's reach (a2 + a3 + d4 + d5 + d6 = 0.425 + 0.392 + 0.109 + 0.095 + 0.082 m, about
    1.1 m), so no seeded start converges: one infeasible row 'unreachable at t = 0 s'. A grasp on the
    box top stays reachable."""
    from mag.inputs.robot import IKKind, RobotOptions, load_robot_by_name_or_path

    robot = load_robot_by_name_or_path("ur5", RobotOptions(ik=IKKind.NUMERICAL))
    far = np.array([3.0, 0.0, 0.0])
    assert np.linalg.norm(spatial_task.sample().p[0] + far) > 3.4
    cands = [Candidate(id=1, r_p=np.array([0.0, 0.0, 0.05])), Candidate(id=2, r_p=far)]
    ev = mag.evaluate(robot, box, spatial_task, candidates=cands, collisions=False)  # reach alone is tested here
    assert (ev.ids == 2).sum() == 1
    (i,) = np.flatnonzero(ev.ids == 2)
    assert not ev.feasible[i] and ev.reasons[i].startswith("unreachable at t = 0 s (no IK solution"), ev.reasons[i]
    assert ev.feasible[ev.ids == 1].any()
