"""Every task kind on every arm kind, through the CLI and the API, with peaks refined between samples.

The 3R's placeholder limits (10 000 N m) keep every torque peak below the refinement floor and so
hid a crash on every real arm (issue 19); here the 3R carries binding limits
(``tests/data/planar_3r_limited.urdf``, 1500 N m, 5 rad/s) and the tasks are chosen so that feasible
pairs have peak ratios between the floor (0.1) and 1. The CLI runs in process (``--jobs 1``) so the
refined points can be counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import DATA, run_cli

import mag
import mag.physics.peaks
from mag.inputs.candidates import default_candidates


@dataclass(frozen=True)
class Case:
    """A lift of an object by one arm: a line of the COM with quintic timing, turning about +z."""

    robot: str
    obj: str
    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    yaw_deg: tuple[float, float]
    duration: float
    samples: int
    planar: bool = False

    @property
    def gravity(self) -> list[float]:
        return [0.0, -9.81, 0.0] if self.planar else [0.0, 0.0, -9.81]

    def line(self) -> mag.Task:
        rz = [pin.rpy.rpyToMatrix(0, 0, np.deg2rad(y)) for y in self.yaw_deg]
        return mag.LineTask(name="lift", space=mag.TaskSpace("planar" if self.planar else "spatial"),
                            p0=np.array(self.p0), p1=np.array(self.p1), R0=rz[0], R1=rz[1],
                            duration=self.duration, samples=self.samples, gravity=np.array(self.gravity))


CASES = {
    "planar_3r": Case(str(DATA / "planar_3r_limited.urdf"), "rectangle", (0.0, 1.0, 0.0), (1.5, 1.0, 0.0), (10, 10),
                      2.0, 21, planar=True),
    "ur5": Case("ur5", "box", (0.45, 0.1, 0.1), (0.45, 0.1, 0.35), (0, 23), 1.5, 21),
    "panda": Case("panda", "box", (0.5, 0.0, 0.1), (0.5, 0.0, 0.35), (0, 23), 1.5, 21),
    "xarm7": Case("xarm7", "box", (0.5, 0.0, 0.2), (0.5, 0.0, 0.45), (0, 0), 1.5, 25),
}

FILE_KINDS = ("line", "waypoints", "trajectory", "csv_poses", "csv_twists", "csv_accels", "npz")
API_KINDS = FILE_KINDS + ("samples_poses", "samples_twists", "samples_accels")


def _samples(case: Case) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """t, (K, 7) poses x,y,z,qx,qy,qz,qw, (K, 6) twists and accelerations of the analytic line."""
    path = case.line().sample()
    quat = np.array([pin.Quaternion(R).coeffs() for R in path.R])
    return (path.t, np.hstack([path.p, quat]), np.hstack([path.v, path.omega]), np.hstack([path.a, path.alpha]))


def _header(case: Case) -> str:
    return (f"name: lift\nspace: {'planar' if case.planar else 'spatial'}\n"
            f"gravity: [{', '.join(repr(g) for g in case.gravity)}]\n")


def _csv(path: Path, columns: int, t, poses, twists, accels) -> Path:
    header = "t,x,y,z,qx,qy,qz,qw" + (",vx,vy,vz,wx,wy,wz" if columns > 8 else "") + \
        (",ax,ay,az,alphax,alphay,alphaz" if columns > 14 else "")
    data = np.hstack([t[:, None], poses, twists, accels])[:, :columns]
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in data) + "\n")
    return path


def make_task(case: Case, kind: str, folder: Path) -> mag.Task | Path:
    """The case's lift as a task of ``kind``: a file for the file kinds, a Task for the sample kinds."""
    t, poses, twists, accels = _samples(case)
    if kind == "line":
        f = folder / "line.yaml"
        yaw = case.yaw_deg
        f.write_text(_header(case) + f"start: {{position: {list(case.p0)}, rpy_deg: [0, 0, {yaw[0]}]}}\n"
                     f"end: {{position: {list(case.p1)}, rpy_deg: [0, 0, {yaw[1]}]}}\n"
                     f"duration: {case.duration}\nsamples: {case.samples}\n")
        return f
    if kind == "waypoints":
        f = folder / "waypoints.yaml"
        pick = np.linspace(0, len(t) - 1, 6).round().astype(int)
        rows = "".join(f"  - {{t: {float(t[k])!r}, position: [{', '.join(repr(float(v)) for v in poses[k, :3])}], "
                       f"quaternion: [{', '.join(repr(float(v)) for v in poses[k, 3:])}]}}\n" for k in pick)
        f.write_text(_header(case) + f"samples: {case.samples}\nwaypoints:\n" + rows)
        return f
    if kind == "trajectory":
        _csv(folder / "lift.csv", 14, t, poses, twists, accels)
        f = folder / "trajectory.yaml"
        f.write_text(_header(case) + "trajectory: lift.csv\n")
        return f
    if kind.startswith("csv_"):
        columns = {"csv_poses": 8, "csv_twists": 14, "csv_accels": 20}[kind]
        f = _csv(folder / f"{kind}.csv", columns, t, poses, twists, accels)
        if not case.planar:
            return f
        wrapper = folder / f"{kind}.yaml"  # a bare CSV is spatial: a planar one needs a task YAML around it
        wrapper.write_text(_header(case) + f"trajectory: {f.name}\n")
        return wrapper
    if kind == "npz":
        f = folder / "lift.npz"
        np.savez(f, t=t, poses=poses, twists=twists, accels=accels, gravity=np.array(case.gravity),
                 space=np.array("planar" if case.planar else "spatial"))
        return f
    space = "planar" if case.planar else "spatial"
    given = {"samples_poses": (None, None), "samples_twists": (twists, None), "samples_accels": (twists, accels)}[kind]
    return mag.Task.from_samples(t, poses, *given, gravity=case.gravity, space=space, name="lift")


def own_candidates(case: Case) -> np.ndarray:
    """A planner's own (N, 7) candidates x, y, z, qx, qy, qz, qw: every other default candidate."""
    cands = default_candidates(mag.load_object(case.obj), not case.planar)[::2]
    return np.array([list(c.r_p) + list(pin.Quaternion(c.R_g).coeffs()) for c in cands])


@pytest.fixture()
def refined(monkeypatch) -> list[int]:
    """The number of points evaluated between samples, per call (the real function, counted)."""
    counts: list[int] = []
    real = mag.physics.peaks.evaluate_points

    def counting(*args, **kwargs):
        counts.append(len(args[4]))
        return real(*args, **kwargs)

    monkeypatch.setattr(mag.physics.peaks, "evaluate_points", counting)
    return counts


def _fk_error(robot: mag.Robot, grasp: mag.Grasp) -> float:
    """Largest |FK(q_k) - ee_path_k| over the samples (homogeneous entries)."""
    worst = 0.0
    for qk, Mk in zip(grasp.q, grasp.ee_path, strict=True):
        pin.framesForwardKinematics(robot.model, robot.data, qk)
        worst = max(worst, float(np.abs(robot.data.oMf[robot.ee_frame_id].homogeneous - Mk).max()))
    return worst


@pytest.mark.parametrize("kind", API_KINDS)
@pytest.mark.parametrize("arm", list(CASES))
def test_api_every_task_kind_on_every_arm(arm, kind, tmp_path, refined):
    case = CASES[arm]
    robot = mag.load_robot(case.robot)
    ev = mag.evaluate(robot, case.obj, make_task(case, kind, tmp_path), candidates=own_candidates(case))
    assert ev.feasible.any()
    assert sum(refined) > 0, "no point was refined between samples"
    peak = np.fmax(ev.max_tau_ratio, ev.max_qd_ratio)[ev.feasible]
    assert np.any((peak > mag.physics.peaks.RATIO_FLOOR) & (peak < 1.0)), peak
    best = ev.best()
    assert best.ee_path.shape == (len(ev.t), 4, 4)
    assert _fk_error(robot, best) < 1e-9


@pytest.mark.parametrize("kind", FILE_KINDS)
@pytest.mark.parametrize("arm", list(CASES))
def test_cli_every_task_kind_on_every_arm(arm, kind, tmp_path, refined):
    case = CASES[arm]
    cand_file = tmp_path / "cands.csv"
    cand_file.write_text("rx,ry,rz,qx,qy,qz,qw\n" + "\n".join(",".join(repr(float(v)) for v in row)
                                                         for row in own_candidates(case)) + "\n")
    out = tmp_path / "results.csv"
    result = run_cli("evaluate", "--robot", case.robot, "--object", case.obj, "--task",
                     str(make_task(case, kind, tmp_path)), "--candidates", str(cand_file), "--jobs", "1",
                     "--out", str(out))
    assert result.exit_code == 0, result.output
    assert sum(refined) > 0, "no point was refined between samples"
    lines = out.read_text().splitlines()
    assert len(lines) > 1 and any(",true," in ln for ln in lines[1:])
