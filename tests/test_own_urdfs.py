"""A user's own URDF loaded by path, with no sidecar: the tool frame picked, limits, warnings, messages."""

from __future__ import annotations

import shutil

import pytest
from conftest import error_line, run_cli

import mag
from mag.cli.inspect import inspect_robot, urdf_warnings
from mag.exceptions import InputFileError, ModelError
from mag.inputs.robot_library import NAMED_ROBOTS, resolve_named_robot

INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>'
            '</inertial>')


@pytest.fixture()
def panda_copy(tmp_path):
    """example-robot-data's panda.urdf copied alone (no sidecar, meshes left behind: package:// paths)."""
    target = tmp_path / "panda.urdf"
    shutil.copy(resolve_named_robot("panda")[0], target)
    return target


def two_joint_urdf(tmp_path, joint1: str, joint2: str, name: str = "arm") -> str:
    """A two-link arm whose joints' type and <limit> are given as ``type="..." ...><limit .../>`` text."""
    f = tmp_path / f"{name}.urdf"
    f.write_text(
        f'<robot name="{name}"><link name="base"/><link name="l1">{INERTIAL}</link><link name="l2">{INERTIAL}</link>'
        f'<joint name="j1" {joint1}<parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>'
        f'<joint name="j2" {joint2}<parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>'
        '</joint></robot>')
    return str(f)


OK_JOINT = 'type="revolute"><limit lower="-1" upper="1" effort="10" velocity="1"/>'


def test_panda_copy_takes_the_hand_tcp_and_says_so(panda_copy):
    """The Panda's deepest joint is a prismatic finger; the tool frame is the end of the 7R chain, named in a
    warning (it used to be panda_rightfinger, with a finger joint in the chain)."""
    robot = mag.load_robot(panda_copy)
    assert robot.ee_frame == "panda_hand_tcp"
    assert robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert robot.warnings[0] == ("tool frame not given: using panda_hand_tcp (deepest frame fixed to panda_joint7, "
                                 "the end of the longest revolute chain); set ee_frame in a sidecar to choose")
    assert not any("prismatic" in w for w in robot.warnings)


@pytest.mark.parametrize("given", ["option", "sidecar"])
def test_a_prismatic_joint_on_the_chain_to_the_tool_frame_is_warned(panda_copy, given):
    """A tool frame on a finger (given by option or sidecar) moves with the finger joint: a warning names it."""
    if given == "sidecar":
        panda_copy.with_suffix(".yaml").write_text("ee_frame: panda_rightfinger\n")
        robot = mag.load_robot(panda_copy)
    else:
        robot = mag.load_robot(panda_copy, mag.RobotOptions(ee_frame="panda_rightfinger"))
    assert robot.ee_frame == "panda_rightfinger" and robot.joint_names[-1] == "panda_finger_joint2"
    assert not any(w.startswith("tool frame not given") for w in robot.warnings)
    assert ("the chain to the tool frame panda_rightfinger has prismatic joint panda_finger_joint2 (a gripper "
            "finger?)") in " ".join(robot.warnings)


def test_a_prismatic_joint_locked_at_a_value_is_not_warned(panda_copy):
    """Locking the finger joint on the chain takes it off the chain: no prismatic warning."""
    robot = mag.load_robot(panda_copy, mag.RobotOptions(ee_frame="panda_rightfinger",
                                                        locked_joints={"panda_finger_joint2": 0.02}))
    assert robot.nv == 7 and not any("prismatic" in w for w in robot.warnings)


@pytest.mark.parametrize("name,frame", [("ur5", "tool0"), ("panda", "panda_hand_tcp"), ("xarm7", "link_eef"),
                                        ("kinova", "j2s6s200_end_effector")])
def test_named_arms_keep_their_tool_frames(name, frame):
    """Robots given by name keep their own tool frame, with no default-frame warning."""
    assert NAMED_ROBOTS[name].ee_frame == frame
    robot = mag.load_robot(name)
    assert robot.ee_frame == frame
    assert not any(w.startswith("tool frame not given") or "prismatic" in w for w in robot.warnings)


def test_default_frame_of_a_plain_chain_is_its_last_link(tmp_path):
    """A chain with no fixed frame beyond its last joint takes that joint's link (the old rule's answer)."""
    robot = mag.load_robot(two_joint_urdf(tmp_path, OK_JOINT, OK_JOINT))
    assert robot.ee_frame == "l2" and robot.warnings == [
        "tool frame not given: using l2 (deepest frame fixed to j2, the end of the longest revolute chain); set "
        "ee_frame in a sidecar to choose"]


@pytest.mark.parametrize("limit,missing,unit", [
    ('<limit effort="10" velocity="1"/>', "lower and upper", "rad, or type continuous"),
    ('<limit lower="-1" effort="10" velocity="1"/>', "upper", "rad, or type continuous"),
])
def test_revolute_joint_without_lower_upper_is_refused(tmp_path, limit, missing, unit):
    """URDF reads a missing lower/upper as 0 (the joint could not move): refused, naming file and joint."""
    urdf = two_joint_urdf(tmp_path, OK_JOINT, f'type="revolute">{limit}')
    expected = (f"{urdf}: joint 'j2': <limit> without {missing} (URDF reads it as 0); expected lower and upper in "
                f"{unit}")
    with pytest.raises(ModelError) as info:
        mag.load_robot(urdf)
    assert str(info.value) == expected
    result = run_cli("inspect", urdf)
    assert result.exit_code == 1 and error_line(result) == f"error: {expected}"


def test_prismatic_joint_without_lower_upper_is_refused(tmp_path):
    """The same for a prismatic joint, in metres."""
    urdf = two_joint_urdf(tmp_path, OK_JOINT, 'type="prismatic"><limit effort="10" velocity="1"/>')
    with pytest.raises(ModelError, match="joint 'j2': <limit> without lower and upper .*; expected lower and upper "
                       "in m$"):
        mag.load_robot(urdf)


def test_continuous_joint_needs_no_lower_upper(tmp_path):
    """A continuous joint with only effort and velocity loads (nq = 2)."""
    robot = mag.load_robot(two_joint_urdf(tmp_path, 'type="continuous"><limit effort="10" velocity="1"/>',
                                          OK_JOINT))
    assert (robot.nq, robot.nv) == (3, 2)


def test_zero_effort_is_one_warning_naming_the_joints(tmp_path):
    """effort="0" turns the saturation check off for a joint: the robot carries one warning naming them all,
    and `mag inspect` prints it once (no second per-joint line)."""
    zero = 'type="revolute"><limit lower="-1" upper="1" effort="0" velocity="1"/>'
    urdf = two_joint_urdf(tmp_path, zero, zero)
    robot = mag.load_robot(urdf)
    effort = [w for w in robot.warnings if "effort" in w]
    assert effort == ["effort limit 0 in the URDF for j1, j2: saturation (peak |tau| / effort) is not checked for "
                      "them"]
    lines = inspect_robot(urdf).splitlines()
    warned = lines[lines.index("warnings:") + 1:]
    assert [w for w in warned if "effort" in w] == [f"  - {effort[0]}"]


def test_zero_effort_off_the_chain_is_not_warned(panda_copy):
    """A locked joint's zero effort does not matter: only the kept chain is checked."""
    text = panda_copy.read_text()
    panda_copy.write_text(text.replace('<limit effort="100" lower="0.0" upper="0.04" velocity="0.2"/>',
                                       '<limit effort="0" lower="0.0" upper="0.04" velocity="0.2"/>'))
    assert panda_copy.read_text() != text
    assert not any("effort" in w for w in mag.load_robot(panda_copy).warnings)


def test_yourdfpy_problems_are_quoted(tmp_path):
    """yourdfpy's validation problems are shown in the warning (they used to point to a log never shown)."""
    urdf = two_joint_urdf(tmp_path, OK_JOINT, 'type="revolute"><limit effort="10" velocity="1"/>')
    warnings = urdf_warnings(tmp_path / "arm.urdf")
    assert warnings == ["yourdfpy validation reported problems: Tag <limit> of joint is missing attribute 'upper'; "
                        "Tag <limit> of joint is missing attribute 'lower'"], urdf


def test_inspect_prints_each_warning_once(tmp_path):
    """A continuous joint is reported once by `mag inspect`, as is every other warning."""
    urdf = two_joint_urdf(tmp_path, 'type="continuous"><limit effort="10" velocity="1"/>', OK_JOINT)
    result = run_cli("inspect", urdf)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    warnings = lines[lines.index("warnings:") + 1:]
    assert len(warnings) == len(set(warnings))
    assert sum("is continuous" in w for w in warnings) == 1


def test_sidecar_tcp_as_a_list_names_the_pose_form(panda_copy):
    """`tcp: [0, 0, 0.1]` is refused with the form a pose takes, never a class name."""
    sidecar = panda_copy.with_suffix(".yaml")
    sidecar.write_text("tcp: [0, 0, 0.1]\n")
    with pytest.raises(InputFileError) as info:
        mag.load_robot(panda_copy)
    assert str(info.value) == (f"{sidecar}: tcp: got [0, 0, 0.1]; expected a pose mapping {{xyz: [x, y, z], rpy: "
                               "[r, p, y]} [m, rad] (or position for xyz; rpy_deg [deg] or quaternion [x, y, z, w] "
                               "for rpy; or matrix: a 4x4 transform)")
    assert "Schema" not in str(info.value)
    sidecar.write_text("tcp: {xyz: [0, 0, 0.1], rpy: [0, 0, 0]}\n")
    assert mag.load_robot(panda_copy).ee_frame == "mag_tool"


def test_evaluate_says_the_robot_warnings_once(tmp_path):
    """`mag evaluate` on an own planar 3R URDF without a tool frame and with effort="0" on joint 1 prints
    the tool frame it picked and the unchecked saturation once each, and still ranks."""
    links = "".join(f'<link name="l{i}">{INERTIAL}</link>' for i in (1, 2, 3))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="{p}"/><child link="l{i}"/><origin xyz="{x} 0 0"/>'
        f'<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="{e}" velocity="5"/></joint>'
        for i, p, x, e in ((1, "base", 0, 0), (2, "l1", 0.5, 10), (3, "l2", 0.5, 10)))
    urdf = tmp_path / "z.urdf"
    urdf.write_text(f'<robot name="z"><link name="base"/>{links}<link name="tip"/>{joints}'
                    '<joint name="jt" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.3 0 0"/>'
                    '</joint></robot>')
    (tmp_path / "z.yaml").write_text("task_space: planar\n")
    task = tmp_path / "t.yaml"
    task.write_text("name: t\nspace: planar\ngravity: [0, -9.81, 0]\nstart: {position: [0.6, 0.3, 0]}\n"
                    "end: {position: [0.7, 0.4, 0]}\nduration: 2.0\nsamples: 11\n")
    result = run_cli("evaluate", "--robot", str(urdf), "--object", "rectangle", "--task", str(task), "--quiet")
    assert result.exit_code == 0, result.output
    assert result.output.count("effort limit 0 in the URDF for j1") == 1, result.output
    assert result.output.count("tool frame not given: using tip") == 1, result.output


def test_a_joint_limit_reason_names_the_joint_and_its_unit(tmp_path):
    """With a continuous joint before it (two coordinates, cos and sin), a joint's q index is not its own: the reason
    names the joint (it said q[1]); a prismatic joint's limit is in metres (it said rad)."""
    import numpy as np

    from mag.physics.ik.base import check_limits

    t = np.array([0.0, 1.0])
    wheel = mag.load_robot(two_joint_urdf(tmp_path, 'type="continuous"><limit effort="10" velocity="1"/>', OK_JOINT,
                                          name="wheel"))
    q = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 1.5]])  # j1 at 0 then pi/2 (cos, sin); j2 past its upper limit 1
    assert wheel.model.nq == 3
    assert check_limits(wheel, q, t).text == "joint j2 limit [-1, 1] rad violated at t = 1 s (q = 1.5)"
    rail = mag.load_robot(two_joint_urdf(tmp_path, 'type="prismatic"><limit lower="-0.5" upper="0.5" effort="10" '
                                         'velocity="1"/>', OK_JOINT, name="rail"))
    assert check_limits(rail, np.array([[0.0, 0.0], [0.6, 0.0]]), t).text == \
        "joint j1 limit [-0.5, 0.5] m violated at t = 1 s (q = 0.6)"


def test_a_continuous_joint_is_locked_at_an_angle(tmp_path):
    """locked_joints on a continuous joint (nq = 2) takes an angle [rad], as (cos, sin): the tool frame on l2 is
    turned by it about z (it was refused: 'only 1-DoF joints can be locked')."""
    import numpy as np
    import pinocchio as pin

    urdf = two_joint_urdf(tmp_path, OK_JOINT, 'type="continuous"><limit effort="10" velocity="1"/>')
    robot = mag.load_robot(urdf, mag.RobotOptions(ee_frame="l2", locked_joints={"j2": 0.3}))
    assert robot.nv == 1
    pin.framesForwardKinematics(robot.model, robot.data, np.zeros(1))
    np.testing.assert_allclose(robot.data.oMf[robot.ee_frame_id].rotation, pin.rpy.rpyToMatrix(0, 0, 0.3), atol=1e-12)
