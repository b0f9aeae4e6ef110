"""`--ik`: the IK solver from the command line (the sidecar's ``ik:`` otherwise), and the hint a redundant arm's
held joint gives when no pair can be followed.

The Panda's EAIK holds joint 7 (its redundancy parameter) still along the task; a task that turns the held box
150 deg about the vertical loses every top grasp that way, because joint 7 is the one that would turn the tool about
its axis. The numerical IK holds the joint its start posture's Jacobian ranks last, another one at most starts: it
follows such grasps. The reference for "followed" is Pinocchio's forward kinematics on the joint paths mag reports.
"""

from __future__ import annotations

import csv

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, error_line, run_cli

import mag
from mag.inputs.robot import IKKind, load_robot_by_name_or_path

RECT = str(ROOT / "objects" / "rectangle.yaml")
BOX = str(ROOT / "objects" / "box.yaml")
TURN = 150.0  # [deg] about the world z along the task


def _turning_task(tmp_path) -> str:
    """The bundled spatial line (the box 0.3 m along y, 0.1 m up) turning TURN deg about z instead of 30."""
    text = (ROOT / "tasks" / "spatial_line.yaml").read_text()
    assert "rpy_deg: [0.0, 0.0, 30.0]" in text
    path = tmp_path / "turning.yaml"
    path.write_text(text.replace("name: spatial_line", "name: turning")
                    .replace("rpy_deg: [0.0, 0.0, 30.0]", f"rpy_deg: [0.0, 0.0, {TURN}]"))
    return str(path)


@pytest.mark.parametrize("args,code,needle", [
    (["--ik", "foo"], 2, "error: --ik: got 'foo'; expected one of auto, analytic_3r, eaik, numerical"),
    (["--ik", "eaik"], 1, "error: --ik: EAIK does not apply: 3 joints; EAIK needs 6"),
])
def test_bad_ik_options(args, code, needle):
    """An unknown solver and one the chain does not allow are the option's one-line errors (not the URDF's)."""
    result = run_cli("evaluate", "--object", RECT, *args)
    assert result.exit_code == code, result.output
    assert error_line(result).startswith(needle), error_line(result)


def test_ik_is_refused_with_a_scene():
    """A scene's arms take their IK from their own robots: --ik with --scene is refused, not ignored."""
    result = run_cli("evaluate", "--scene", str(ROOT / "scenes" / "two_3r_bar.yaml"), "--ik", "numerical")
    assert result.exit_code == 2, result.output
    assert error_line(result).startswith("error: --scene: --ik would be ignored"), error_line(result)


def test_numerical_ik_on_the_paper_arm_ranks_as_the_analytic_one(tmp_path):
    """--ik numerical on the paper's 3R (analytic by default) finds each candidate's two branches (named b1, b2
    instead of by elbow) with the same feasibility and MAG to 1e-9."""
    outs = {}
    for ik in ("auto", "numerical"):
        out = tmp_path / f"{ik}.csv"
        result = run_cli("evaluate", "--object", RECT, "--ik", ik, "--out", str(out), "--quiet")
        assert result.exit_code == 0, result.output
        per: dict[str, list[float]] = {}
        for r in csv.DictReader(out.open()):
            per.setdefault(r["id"], []).append(float(r["MAG"]) if r["feasible"] == "true" else -1.0)
        outs[ik] = {i: sorted(v) for i, v in per.items()}
    assert outs["auto"].keys() == outs["numerical"].keys()
    for i, mags in outs["auto"].items():
        assert len(mags) == 2
        assert outs["numerical"][i] == pytest.approx(mags, abs=1e-9), i


def test_a_turn_about_the_tool_axis_needs_the_numerical_ik_on_the_panda(tmp_path):
    """The Panda's EAIK holds joint 7 and follows no grasp of the turning task: the error says which joint is held
    and that the numerical IK holds another. With --ik numerical the ranking has feasible pairs, and Pinocchio's
    forward kinematics of the best one's joint path puts the tool on the task's poses within the joint limits."""
    task = _turning_task(tmp_path)
    held = run_cli("evaluate", "--robot", "panda", "--object", BOX, "--task", task, "--quiet", "--jobs", "1")
    assert held.exit_code == 1, held.output
    line = error_line(held)
    assert "no (candidate, branch) pair is feasible" in line
    assert "the branches lost were lost with panda_joint7 held still" in line and "--ik numerical" in line, line

    out = tmp_path / "numerical.csv"
    free = run_cli("evaluate", "--robot", "panda", "--object", BOX, "--task", task, "--ik", "numerical", "--quiet",
                   "--jobs", "1", "--out", str(out))
    assert free.exit_code == 0, free.output
    rows = [r for r in csv.DictReader(out.open()) if r["feasible"] == "true"]
    assert rows, "no feasible pair with the numerical IK"

    robot = load_robot_by_name_or_path("panda", mag.RobotOptions(ik=IKKind.NUMERICAL))
    ev = mag.evaluate(robot, mag.load_object(BOX), mag.load_task(task), ik=None, jobs=1)
    assert int(ev.feasible.sum()) == len(rows)
    best = ev.best_index()
    path = ev.object_path
    model, data, fid = robot.model, robot.data, robot.ee_frame_id
    for k in range(len(ev.t)):
        q = ev.q[best, k]
        assert np.all(q >= model.lowerPositionLimit - 1e-9) and np.all(q <= model.upperPositionLimit + 1e-9)
        pin.framesForwardKinematics(model, data, q)
        tool = data.oMf[fid]
        want_R = path.R[k] @ ev.R_g[best]
        want_p = path.p[k] + path.R[k] @ ev.r_p[best]
        assert np.allclose(tool.rotation, want_R, atol=1e-8) and np.allclose(tool.translation, want_p, atol=1e-8)
    turned = np.degrees(np.arctan2(path.R[-1][1, 0], path.R[-1][0, 0]))
    assert turned == pytest.approx(TURN)


def test_a_scene_arm_entry_chooses_its_ik(tmp_path):
    """A scene's arm entry takes ``ik:`` as a sidecar does (a named robot in a scene has no sidecar to edit): the
    paper's 3R bar scene with ``ik: numerical`` scores each tuple as the analytic one to 1e-9; ``ik: eaik``, which
    the 3-joint chain does not allow, is the scene file's arms[0].ik error before any work."""
    (tmp_path / "bar.csv").write_text("rx,ry\n0.1,0.0\n-0.1,0.0\n0.2,0.01\n-0.2,-0.01\n0.0,0.015\n")
    text = (ROOT / "scenes" / "one_3r_bar.yaml").read_text()
    text = (text.replace("../objects/", f"{ROOT / 'objects'}/").replace("../robots/", f"{ROOT / 'robots'}/")
            .replace("../tasks/", f"{ROOT / 'tasks'}/") + "candidates: bar.csv\n")
    scores = {}
    for ik in ("auto", "numerical"):
        path = tmp_path / f"{ik}.yaml"
        path.write_text(text.replace("    robot:", f"    ik: {ik}\n    robot:"))
        coop = mag.evaluate_scene(path)
        scores[ik] = sorted(coop.MAG.tolist())
    assert len(scores["auto"]) == 10 and np.all(np.isfinite(scores["auto"]))
    assert scores["numerical"] == pytest.approx(scores["auto"], abs=1e-9)
    bad = tmp_path / "eaik.yaml"
    bad.write_text(text.replace("    robot:", "    ik: eaik\n    robot:"))
    with pytest.raises(mag.MagError) as info:
        mag.evaluate_scene(bad)
    assert str(info.value).startswith(f"{bad}: arms[0].ik: EAIK does not apply: 3 joints"), str(info.value)
