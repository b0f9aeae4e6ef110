"""Given twists checked against the poses (mag.inputs.task.twist_note): a planner's world-aligned twists pass
without a word; the same twists in the body frame, or in deg/s, get one note naming the task, the field and what
differs, through mag.evaluate and the CLI, and are used as given. The reference motion is built here in closed
form (a quintic lift with a quarter turn about z), not from mag's splines."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import error_line, run_cli

import mag
from mag.exceptions import TaskError
from mag.inputs.candidates import Candidate


def _lift(K: int, T: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K samples of a box lifted 0.25 m, moved 0.3 m along x and 0.1 m along y while it turns 90 deg about z, with
    its exact world-aligned twists (quintic time scaling): times [s], (K, 4, 4) poses, (K, 6) twists."""
    t = np.linspace(0.0, T, K)
    u = t / T
    s, ds = 10 * u**3 - 15 * u**4 + 6 * u**5, (30 * u**2 - 60 * u**3 + 30 * u**4) / T
    yaw = 0.5 * np.pi * s
    c, n = np.cos(yaw), np.sin(yaw)
    poses = np.zeros((K, 4, 4))
    poses[:, 0, 0], poses[:, 0, 1], poses[:, 1, 0], poses[:, 1, 1] = c, -n, n, c
    poses[:, 2, 2] = poses[:, 3, 3] = 1.0
    poses[:, :3, 3] = np.column_stack([0.45 + 0.3 * s, 0.1 * s, 0.04 + 0.25 * s])
    twists = np.column_stack([0.3 * ds, 0.1 * ds, 0.25 * ds, np.zeros(K), np.zeros(K), 0.5 * np.pi * ds])
    return t, poses, twists


def _body(poses: np.ndarray, twists: np.ndarray) -> np.ndarray:
    out = twists.copy()
    out[:, :3] = np.einsum("kji,kj->ki", poses[:, :3, :3], twists[:, :3])  # R^T v: the body frame
    return out


@pytest.mark.parametrize("K", [6, 9, 37, 101])
def test_world_aligned_twists_pass_without_a_note(K):
    t, poses, twists = _lift(K)
    assert mag.Task.from_samples(t, poses, twists, gravity=[0, 0, -9.81], name="lift").notes == ()


@pytest.mark.parametrize("K", [6, 37])
def test_body_frame_or_degree_twists_get_a_note_naming_what_differs(K):
    t, poses, twists = _lift(K)
    body = mag.Task.from_samples(t, poses, _body(poses, twists), gravity=[0, 0, -9.81], name="lift")
    assert len(body.notes) == 1 and body.notes[0].startswith("lift: twists: the given twists do not match")
    assert "velocity by" in body.notes[0] and "angular velocity" not in body.notes[0]
    np.testing.assert_array_equal(body.path.v, _body(poses, twists)[:, :3])  # used as given
    degrees = twists.copy()
    degrees[:, 3:] = np.rad2deg(twists[:, 3:])
    note = mag.Task.from_samples(t, poses, degrees, gravity=[0, 0, -9.81], name="lift").notes
    assert len(note) == 1 and "angular velocity by" in note[0] and "; velocity by" not in note[0]


def test_the_note_reaches_the_evaluation_and_the_cli(tmp_path):
    """Body-frame twists lose every UR5 branch of the lift (the joint rates do not match the joint path): the
    no-feasible error of mag.evaluate ends with the note, and so does `mag evaluate --task file.csv`'s one line,
    naming the file; with the world-aligned twists the same pairs are feasible and the evaluation has no note."""
    t, poses, twists = _lift(37)
    body = _body(poses, twists)
    robot, box = mag.load_robot("ur5"), mag.load_object("box")
    grasp = [Candidate(id=1, r_p=np.array([0.0, 0.0, 0.04]), R_g=np.diag([1.0, -1.0, -1.0]))]
    good = mag.evaluate(robot, box, mag.Task.from_samples(t, poses, twists, gravity=[0, 0, -9.81], name="lift"),
                        collisions=False, candidates=grasp)
    assert good.feasible.any() and not any("twists" in n for n in good.notes)
    task = mag.Task.from_samples(t, poses, body, gravity=[0, 0, -9.81], name="lift")
    with pytest.raises(TaskError, match="no .* pair is feasible") as info:
        mag.evaluate(robot, box, task, collisions=False, candidates=grasp)
    assert str(info.value).endswith(task.notes[0]) and "\n" not in str(info.value)
    quat = np.array([[0.0, 0.0, np.sin(a / 2), np.cos(a / 2)] for a in np.arctan2(poses[:, 1, 0], poses[:, 0, 0])])
    rows = np.column_stack([t, poses[:, :3, 3], quat, body])
    csv = tmp_path / "lift.csv"
    csv.write_text("t,x,y,z,qx,qy,qz,qw,vx,vy,vz,wx,wy,wz\n" + "\n".join(",".join(f"{v:.17g}" for v in r)
                                                                       for r in rows) + "\n")
    result = run_cli("evaluate", "--robot", "ur5", "--object", "box", "--task", str(csv), "--no-collisions",
                     "--out", str(tmp_path / "out.csv"))
    assert result.exit_code == 1, result.output
    line = error_line(result)
    assert f"{csv}: twists: the given twists do not match the poses' motion: velocity by" in line, line
    assert not (tmp_path / "out.csv").exists()
