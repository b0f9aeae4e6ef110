"""One Pose type for YAML, CLI and API poses; angle wrapping."""

import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.exceptions import InputFileError, UsageError
from mag.inputs.pose import Pose, parse_pose_option, read_pose
from mag.physics.angles import continuous_path, wrap_to_pi


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_three_formats_give_the_same_pose():
    """xyz+rpy, xyz+quaternion and a 4x4 matrix of a 30 deg turn about z are one pose."""
    a = np.deg2rad(30.0)
    by_rpy = Pose.from_xyz_rpy([1.0, 2.0, 3.0], [0.0, 0.0, a])
    by_quat = Pose.from_quaternion([1.0, 2.0, 3.0], [0.0, 0.0, np.sin(a / 2), np.cos(a / 2)])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = _rz(a), [1.0, 2.0, 3.0]
    by_matrix = Pose.from_matrix(T)
    for p in (by_rpy, by_quat, by_matrix):
        np.testing.assert_allclose(p.rotation, _rz(a), atol=1e-15)
        np.testing.assert_array_equal(p.position, [1.0, 2.0, 3.0])
    assert not by_rpy.position.flags.writeable and not by_rpy.rotation.flags.writeable


def test_rpy_is_the_urdf_convention():
    """R = Rz(yaw) Ry(pitch) Rx(roll), checked against the product of the elementary rotations."""
    r, p, y = 0.3, -0.4, 1.1
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    np.testing.assert_allclose(Pose.from_xyz_rpy(rpy=[r, p, y]).rotation, _rz(y) @ Ry @ Rx, atol=1e-15)


def test_yaml_keys(tmp_path):
    """rpy [rad] and rpy_deg [deg] agree; position/xyz are synonyms; a matrix is accepted alone."""
    f = tmp_path / "x.yaml"
    a = read_pose({"xyz": [0, 0, 1], "rpy": [0, 0, np.pi / 2]}, f, "base")
    b = read_pose({"position": [0, 0, 1], "rpy_deg": [0, 0, 90]}, f, "base")
    np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-15)
    c = read_pose({"matrix": a.as_matrix().tolist()}, f, "base")
    np.testing.assert_allclose(c.as_matrix(), a.as_matrix(), atol=1e-15)
    assert read_pose({}, f, "tcp") == read_pose({}, f, "tcp")
    np.testing.assert_array_equal(read_pose({}, f, "tcp").rotation, np.eye(3))


@pytest.mark.parametrize("raw,match", [
    ([1, 2, 3], "expected a pose"),
    ({"xyz": [0, 0, 0], "rpy": [0, 0, 0], "rpy_deg": [0, 0, 0]}, "expected one position and one orientation"),
    ({"xyz": [0, 0]}, r"base.xyz: got \[0, 0\]; expected a list of 3 numbers"),
    ({"xyz": [0, 0, 0], "rot": [0, 0, 0]}, "unknown keys"),
    ({"quaternion": [0, 0, 0, 2]}, "base.quaternion: expected a unit quaternion"),
    ({"matrix": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}, "expected a rotation matrix"),
])
def test_bad_yaml_pose_names_file_and_field(tmp_path, raw, match):
    """A bad pose gives one line naming the file and the field."""
    f = tmp_path / "scene.yaml"
    with pytest.raises(InputFileError, match=match) as info:
        read_pose(raw, f, "base")
    assert "scene.yaml" in str(info.value) and "base" in str(info.value)


def test_task_requires_a_position(tmp_path):
    """A task's start pose must carry its position."""
    with pytest.raises(InputFileError, match="start.position: missing"):
        read_pose({"rpy_deg": [0, 0, 10]}, tmp_path / "t.yaml", "start", require_position=True)


def test_cli_option_and_api_forms():
    """`--base 1,2,3,0,0,0.5`, an SE3, a 4x4 array and a 6-vector all give the same RobotOptions base."""
    ref = Pose.from_xyz_rpy([1, 2, 3], [0, 0, 0.5])
    forms = [parse_pose_option("1,2,3,0,0,0.5", "--base"), ref.to_se3(), ref.as_matrix(), [1, 2, 3, 0, 0, 0.5]]
    for form in forms:
        got = mag.RobotOptions(base=form).base
        np.testing.assert_allclose(got.as_matrix(), ref.as_matrix(), atol=1e-15)
    assert parse_pose_option(None, "--tcp") is None
    with pytest.raises(UsageError, match="--tcp: got '1,2'; expected 3 or 6"):
        parse_pose_option("1,2", "--tcp")
    with pytest.raises(UsageError, match="base"):
        mag.RobotOptions(base=np.zeros((2, 2)))


def test_base_pose_places_the_robot():
    """A base given as a Pose moves the tool frame by exactly that placement."""
    base = Pose.from_xyz_rpy([0.5, -0.2, 0.1], [0.0, 0.0, 0.7])
    plain = mag.load_robot_by_name_or_path("planar_3r")
    moved = mag.load_robot_by_name_or_path("planar_3r", mag.RobotOptions(base=base))
    q = np.array([0.3, -0.5, 0.2])
    for r in (plain, moved):
        pin.framesForwardKinematics(r.model, r.data, q)
    expected = base.to_se3() * plain.data.oMf[plain.ee_frame_id]
    np.testing.assert_allclose(moved.data.oMf[moved.ee_frame_id].homogeneous, expected.homogeneous, atol=1e-14)


def test_wrap_to_pi():
    """Angles land in (-pi, pi]: pi stays, -pi becomes pi, 3 pi / 2 becomes -pi / 2."""
    np.testing.assert_allclose(wrap_to_pi([np.pi, -np.pi, 1.5 * np.pi, -0.25, 7.0]),
                               [np.pi, np.pi, -0.5 * np.pi, -0.25, 7.0 - 2 * np.pi], atol=1e-15)


def test_continuous_path():
    """A path crossing pi keeps going (no 2 pi jump) and starts wrapped into (-pi, pi]."""
    raw = np.array([[3.0 + 2 * np.pi], [3.1], [-3.1], [-3.0]])  # wrapped samples of 3.0 .. 3.28
    out = continuous_path(raw)
    np.testing.assert_allclose(out[:, 0], [3.0, 3.1, 2 * np.pi - 3.1, 2 * np.pi - 3.0], atol=1e-12)

