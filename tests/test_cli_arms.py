"""CLI over general arms: named robots, inspect, saturation, and bad robot input."""

from __future__ import annotations

import csv
import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, error_line, run_cli

import mag
from mag.inputs.robot import clear_payload, load_robot_by_name_or_path, set_payload

BOX = str(ROOT / "objects" / "box.yaml")
SPATIAL = str(ROOT / "tasks" / "spatial_line.yaml")
RECT = str(ROOT / "objects" / "rectangle.yaml")

run = run_cli


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_evaluate_named_arm_on_box(tmp_path, robot):
    """`mag evaluate --robot panda|ur5` ranks box grasps with branches, saturation and reasons."""
    out = tmp_path / "r.csv"
    result = run("evaluate", "--robot", robot, "--object", BOX, "--task", SPATIAL, "--out", str(out))
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    feasible = [r for r in rows if r["feasible"] == "true"]
    assert len(feasible) >= 5
    # posture labels (docs/method.md#branch-labels): several distinct postures among the feasible pairs
    assert len({r["branch"].split("@")[0] for r in feasible}) >= 2
    assert all(re.fullmatch(r"[LR][UD][NF](@[+-]\d+\.\d\d)?(#\d+)?", r["branch"]) for r in feasible)
    assert all(r["saturated"] in ("true", "false") and r["max_tau_ratio"] for r in feasible)
    assert all(r["reason"] for r in rows if r["feasible"] == "false")
    ranking = [ln for ln in result.output.splitlines() if ln[:4].strip().isdigit()]
    mags = [float(ln.split()[9]) for ln in ranking]
    assert mags == sorted(mags, reverse=True)


def test_reject_saturated(tmp_path):
    """With effort limits the paper case exceeds, pairs are flagged; --reject-saturated drops them."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((ROOT / "robots" / "planar_3r.urdf").read_text().replace('effort="10000"', 'effort="660"'))
    (tmp_path / "arm.yaml").write_text((ROOT / "robots" / "planar_3r.yaml").read_text())
    out = tmp_path / "r.csv"
    result = run("evaluate", "--robot", str(urdf), "--object", RECT, "--out", str(out))
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    saturated = [r for r in rows if r["saturated"] == "true"]
    assert saturated and all(float(r["max_tau_ratio"]) > 1 for r in saturated)
    result = run("evaluate", "--robot", str(urdf), "--object", RECT, "--out", str(out), "--reject-saturated")
    assert result.exit_code == 0, result.output
    rows2 = {(r["id"], r["branch"]): r for r in csv.DictReader(out.open())}
    for r in saturated:
        r2 = rows2[(r["id"], r["branch"])]
        assert r2["feasible"] == "false" and r2["reason"].startswith("saturated: joint")


def test_inspect_panda():
    """`mag inspect panda` lists joints with limits, the chain, the mass, DoF and warnings."""
    result = run("inspect", "panda")
    assert result.exit_code == 0, result.output
    for text in ("DoF: nq = 7, nv = 7", "panda_joint4", "chain to the tool frame: universe -> panda_joint1",
                 "total moving mass:", "locked joints: panda_finger_joint1", "mimics", "gripper: opening 0 .. 0.08 m"):
        assert text in result.output
    # The tool frame at q = 0 lies in the x-z plane: y prints as 0.0, not -0.0.
    assert "tool frame at the neutral configuration: [0.088, 0.0, 0.8226] m" in result.output


def test_inspect_kinova_warns_about_continuous_joints():
    """Continuous joints (nq = 2) are reported, their limits as none (not nan)."""
    result = run("inspect", "kinova")
    assert result.exit_code == 0
    assert "is continuous (nq = 2: cos, sin)" in result.output
    row = next(line for line in result.output.splitlines() if line.startswith("j2s6s200_joint_1 "))
    assert row.split()[2:4] == ["none", "none"] and "nan" not in result.output


def test_robots_lists_names():
    """`mag robots` lists the named arms."""
    result = run("robots")
    for name in ("panda", "ur3", "ur5", "ur10", "xarm7", "kinova", "z1"):
        assert name in result.output


def test_unknown_robot_name_lists_valid_names():
    """An unknown robot name is a usage error listing the valid names."""
    result = run("evaluate", "--robot", "pandas", "--object", BOX, "--task", SPATIAL)
    assert result.exit_code == 2
    line = error_line(result)
    assert "unknown robot 'pandas'" in line and "panda, ur3, ur5" in line


def test_unknown_ee_frame_option():
    """--ee-frame with an unknown name lists the valid frames."""
    result = run("evaluate", "--robot", "ur5", "--ee-frame", "flange", "--object", BOX, "--task", SPATIAL)
    assert result.exit_code == 1
    line = error_line(result)
    assert "unknown frame 'flange'" in line and "tool0" in line
    assert "--ee-frame" in line and ".yaml" not in line  # the option is named, not a sidecar the user did not write


def test_floating_base_rejected(tmp_path):
    """A model with a floating joint is refused naming the joint."""
    urdf = tmp_path / "float.urdf"
    urdf.write_text(
        '<robot name="f"><link name="world"/><link name="body"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="free" type="floating"><parent link="world"/><child link="body"/></joint></robot>')
    result = run("evaluate", "--robot", str(urdf), "--object", BOX, "--task", SPATIAL)
    assert result.exit_code == 1
    assert "floating base" in error_line(result)


def test_missing_and_malformed_urdf_inspect(tmp_path):
    """inspect on a missing or malformed URDF gives one line naming the file."""
    result = run("inspect", str(tmp_path / "none.urdf"))
    assert result.exit_code == 1 and "file not found" in error_line(result)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    result = run("inspect", str(bad))
    assert result.exit_code == 1 and "bad.urdf" in error_line(result)


def test_spatial_task_on_too_few_joints():
    """A spatial task on the 3R arm is an error, not D = 0 everywhere."""
    result = run("evaluate", "--robot", "planar_3r", "--object", BOX, "--task", SPATIAL)
    assert result.exit_code == 1
    assert "expected an arm with at least 6" in error_line(result)


def test_bad_tcp_and_lock_options():
    """Malformed --tcp and --lock values are usage errors."""
    result = run("evaluate", "--robot", "ur5", "--tcp", "0,0", "--object", BOX, "--task", SPATIAL)
    assert result.exit_code == 2 and "--tcp" in error_line(result)
    result = run("evaluate", "--robot", "panda", "--lock", "panda_joint7", "--object", BOX, "--task", SPATIAL)
    assert result.exit_code == 2 and "JOINT=VALUE" in error_line(result)


def test_trace_describes_its_own_dynamics(tmp_path):
    """From the trace alone (grasp point and orientation, q, qd, qdd) Pinocchio's RNEA with the box fused
    at -R_g^T r_p and the task gravity gives the traced torques."""
    trace = tmp_path / "t.csv"
    result = run("evaluate", "--robot", "ur5", "--object", BOX, "--task", SPATIAL, "--trace", str(trace))
    assert result.exit_code == 0, result.output
    rows = [r for r in csv.DictReader(trace.open()) if r["feasible"] == "true"][::97]
    assert rows
    robot = load_robot_by_name_or_path("ur5")
    box = mag.load_object(BOX)
    names = robot.joint_names
    robot.model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = robot.model.createData()
    try:
        for r in rows:
            r_p = np.array([float(r[k]) for k in ("rx", "ry", "rz")])
            qx, qy, qz, qw = (float(r[k]) for k in ("grasp_qx", "grasp_qy", "grasp_qz", "grasp_qw"))
            R_g = pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()
            set_payload(robot, box.mass, -R_g.T @ r_p, R_g.T @ box.inertia @ R_g)
            q, qd, qdd, tau = (np.array([float(r[f"{p}_{n}"]) for n in names]) for p in ("q", "qd", "qdd", "tau"))
            np.testing.assert_allclose(pin.rnea(robot.model, data, q, qd, qdd), tau, atol=1e-9)
    finally:
        clear_payload(robot)


def test_a_continuous_joints_trace_gives_its_angles(tmp_path):
    """The Kinova's continuous joints are (cos, sin) in Pinocchio's q: the trace writes one q_<joint> column per
    joint, the angle [rad] (it wrote the nq coordinates as q_0..q_8, values in [-1, 1]). Rebuilt into a
    configuration, the traced angles put the tool frame at the traced EE position."""
    trace = tmp_path / "t.csv"
    result = run("evaluate", "--robot", "kinova", "--object", BOX, "--task", SPATIAL, "--rolls", "1", "--trace",
                 str(trace), "--quiet")
    assert result.exit_code == 0, result.output
    robot = load_robot_by_name_or_path("kinova")
    model, names = robot.model, robot.joint_names
    assert model.nq > model.nv
    rows = [r for r in csv.DictReader(trace.open()) if r["feasible"] == "true"]
    assert rows and [c for c in rows[0] if c.startswith("q_")] == [f"q_{n}" for n in names]
    data = model.createData()
    for r in rows[::37]:
        angles = [float(r[f"q_{n}"]) for n in names]
        q = np.concatenate([[np.cos(a), np.sin(a)] if model.nqs[j] == 2 else [a]
                            for j, a in zip(range(1, model.njoints), angles, strict=True)])
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[robot.ee_frame_id].translation,
                                   [float(r[k]) for k in ("ee_x", "ee_y", "ee_z")], atol=1e-6)
