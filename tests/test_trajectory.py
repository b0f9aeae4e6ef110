"""Tasks from a planner's samples: Task.from_samples, waypoints, trajectory CSV/NPZ, and their errors."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, run_cli

import mag
from mag.exceptions import InputFileError, UsageError
from mag.inputs.trajectory import CSV_ACCEL, CSV_POSE, CSV_TWIST


def _matrices(path: mag.inputs.task.ObjectTrajectory) -> np.ndarray:
    M = np.zeros((len(path.t), 4, 4))
    M[:, :3, :3], M[:, :3, 3], M[:, 3, 3] = path.R, path.p, 1.0
    return M


def _xyzw(path: mag.inputs.task.ObjectTrajectory) -> np.ndarray:
    return np.hstack([path.p, [pin.Quaternion(R).coeffs() for R in path.R]])


def _twists(path):
    return np.hstack([path.v, path.omega]), np.hstack([path.a, path.alpha])


def _rotating_line(samples: int) -> mag.LineTask:
    """A spatial quintic line whose orientation turns about a tilted axis from a tilted start."""
    return mag.LineTask(name="turn", space=mag.TaskSpace.SPATIAL, p0=np.array([0.5, -0.15, 0.35]),
                        p1=np.array([0.5, 0.15, 0.45]), R0=pin.rpy.rpyToMatrix(*np.deg2rad([20, 10, -15])),
                        R1=pin.rpy.rpyToMatrix(*np.deg2rad([-10, 40, 30])), duration=2.0, samples=samples,
                        gravity=np.array([0.0, 0.0, -9.81]))


@pytest.mark.parametrize("form", ["matrices", "se3", "xyzw"])
def test_exact_samples_score_as_the_line(arm, objects, paper_task, paper_results, form):
    """The paper line handed over as samples with the quintic's own rates scores as the line task to 1e-9."""
    path = paper_task.sample()
    poses = {"matrices": _matrices(path), "se3": [pin.SE3(R, p) for R, p in zip(path.R, path.p, strict=True)],
             "xyzw": _xyzw(path)}[form]
    twists, accels = _twists(path)
    task = mag.Task.from_samples(path.t, poses, twists, accels, gravity=paper_task.gravity, space="planar",
                                 name="paper_samples")
    assert isinstance(task, mag.Task) and task.fitted == ()
    ev, ref = mag.evaluate(arm, objects["rectangle"], task), paper_results["rectangle"]
    assert (ev.feasible == ref.feasible).all() and (ev.ids == ref.ids).all()
    for name in ("C", "D", "R", "MAG", "q", "qd", "qdd", "tau"):
        np.testing.assert_allclose(getattr(ev, name), getattr(ref, name), rtol=0, atol=1e-9, err_msg=name)
    assert [g.candidate_id for g in ev.ranking()] == [g.candidate_id for g in ref.ranking()]


@pytest.mark.parametrize("K, bounds", [(101, (1e-5, 2e-3, 4e-5, 7e-3)), (401, (2e-7, 1.3e-4, 6e-7, 4e-4))])
def test_spline_rates_against_the_quintic(K, bounds):
    """Spline-fitted v, a, omega, alpha match the analytic quintic (max errors stated in docs/python-api.md)."""
    line = _rotating_line(K)
    exact = line.sample()
    fitted = mag.Task.from_samples(exact.t, _matrices(exact), gravity=line.gravity).sample()
    assert mag.Task.from_samples(exact.t, _matrices(exact), gravity=line.gravity).fitted == ("twists", "accels")
    errors = [np.abs(getattr(fitted, n) - getattr(exact, n)).max() for n in ("v", "a", "omega", "alpha")]
    assert all(e <= b for e, b in zip(errors, bounds, strict=True)), errors
    np.testing.assert_array_equal(fitted.R, exact.R)  # poses are kept as given


def test_spline_orders_of_accuracy():
    """Four times the samples: rates 4^3 and accelerations 4^2 times more accurate (C2 fit, not-a-knot)."""
    err = {}
    for K in (101, 401):
        exact = _rotating_line(K).sample()
        fit = mag.Task.from_samples(exact.t, _xyzw(exact), gravity=np.zeros(3)).sample()
        err[K] = np.array([np.abs(getattr(fit, n) - getattr(exact, n)).max() for n in ("v", "omega", "a", "alpha")])
    ratio = err[101] / err[401]
    assert (ratio[:2] > 40).all() and (ratio[2:] > 12).all(), ratio


def test_angular_rates_of_a_two_axis_rotation():
    """R(t) = Rz(t) Rx(2t): omega = z + 2 Rz(t) x and alpha = 2 (-sin t, cos t, 0) (world axes)."""
    t = np.linspace(0.0, 2.0, 201)
    R = np.array([pin.rpy.rpyToMatrix(0, 0, s) @ pin.rpy.rpyToMatrix(2 * s, 0, 0) for s in t])
    fit = mag.Task.from_samples(t, np.hstack([np.zeros((len(t), 3)), [pin.Quaternion(r).coeffs() for r in R]]),
                                gravity=np.zeros(3)).sample()
    omega = np.array([[0.0, 0.0, 1.0] + 2 * np.array([np.cos(s), np.sin(s), 0.0]) for s in t])
    alpha = np.array([2 * np.array([-np.sin(s), np.cos(s), 0.0]) for s in t])
    np.testing.assert_allclose(fit.omega, omega, atol=2e-6)
    np.testing.assert_allclose(fit.alpha, alpha, atol=4e-4)


def test_given_twists_are_differentiated_when_accels_are_missing(paper_task):
    """Exact twists without accelerations: accelerations from a spline of the twists."""
    exact = paper_task.sample()
    twists, _ = _twists(exact)
    fit = mag.Task.from_samples(exact.t, _matrices(exact), twists, gravity=paper_task.gravity, space="planar")
    assert fit.fitted == ("accels",)
    np.testing.assert_array_equal(fit.sample().v, exact.v)
    assert np.abs(fit.sample().a - exact.a).max() < 2e-3


def _scaled(M, k, factor):
    M = M.copy()
    M[k, :3, :3] *= factor
    return M


@pytest.mark.parametrize("change, message", [
    (lambda t, M: (t[:3], M[:3]), "3 samples; expected at least 4"),
    (lambda t, M: (np.r_[t[:5], t[4], t[6:]], M), "expected strictly increasing times"),
    (lambda t, M: (t, _scaled(M, 7, 1.001)), r"poses\[7\]: not a rigid transform \(det R = 1.003"),
    (lambda t, M: (t, M @ np.diag([1.0, 1.0, -1.0, 1.0])), "det R = -1"),
    (lambda t, M: (t, M[:, :3]), r"shape \(101, 3, 4\); expected \(K, 4, 4\)"),
    (lambda t, M: (t, M[:-1]), "100 poses for 101 times"),
])
def test_bad_samples_are_clear_errors(paper_task, change, message):
    """Too few samples, non-increasing times, non-rigid poses and bad shapes are one-line UsageErrors."""
    exact = paper_task.sample()
    t, M = change(exact.t.copy(), _matrices(exact))
    with pytest.raises(UsageError, match=message):
        mag.Task.from_samples(t, M, gravity=paper_task.gravity, space="planar")


def test_bad_quaternion_twists_and_plane(paper_task):
    """A non-unit quaternion, (K, 5) twists and an out-of-plane sample of a planar task are refused."""
    exact = paper_task.sample()
    q = _xyzw(exact)
    q[3, 3:] *= 1.01
    with pytest.raises(UsageError, match=r"poses\[3\]: quaternion norm"):
        mag.Task.from_samples(exact.t, q, gravity=paper_task.gravity)
    with pytest.raises(UsageError, match=r"twists: shape \(101, 5\)"):
        mag.Task.from_samples(exact.t, _matrices(exact), np.zeros((101, 5)), gravity=paper_task.gravity)
    M = _matrices(exact)
    M[10, 2, 3] = 0.01
    with pytest.raises(UsageError, match="poses.z: out-of-plane value 0.01"):
        mag.Task.from_samples(exact.t, M, gravity=paper_task.gravity, space="planar")


def test_task_keeps_the_line_constructor(paper_task):
    """Task(...) with the line fields is a LineTask; dataclasses.replace(task, samples=K) still resamples."""
    task = mag.Task(name="spin", space=mag.TaskSpace.PLANAR, p0=np.array([1.0, 1.0, 0.0]), p1=np.array([1.0, 1.0, 0]),
                    R0=np.eye(3), R1=np.eye(3), duration=1.0, samples=5, gravity=np.zeros(3))
    assert type(task) is mag.LineTask and isinstance(task, mag.Task)
    assert dataclasses.replace(paper_task, samples=11).sample().t.shape == (11,)


def _write_csv(path, exact, columns):
    twists, accels = _twists(exact)
    data = np.hstack([exact.t[:, None], _xyzw(exact), twists, accels])[:, :len(columns)]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        w.writerows([[repr(float(v)) for v in row] for row in data])


def test_trajectory_csv_and_npz(tmp_path, paper_task):
    """Trajectory CSV (pose, + twists, + accels) and NPZ files load as the samples they hold."""
    exact = paper_task.sample()
    for n, cols in enumerate((CSV_POSE, CSV_POSE + CSV_TWIST, CSV_POSE + CSV_TWIST + CSV_ACCEL)):
        f = tmp_path / f"traj{n}.csv"
        _write_csv(f, exact, cols)
        task = mag.load_task(f)
        assert task.space is mag.TaskSpace.SPATIAL and tuple(task.gravity) == (0.0, 0.0, -9.81)
        assert task.fitted == (("twists", "accels"), ("accels",), ())[n]
        np.testing.assert_allclose(task.sample().R, exact.R, atol=1e-15)
        if n == 2:
            for name in ("p", "v", "omega", "a", "alpha"):
                np.testing.assert_array_equal(getattr(task.sample(), name), getattr(exact, name))
    twists, accels = _twists(exact)
    np.savez(tmp_path / "line.npz", t=exact.t, poses=_matrices(exact), twists=twists, accels=accels,
             gravity=paper_task.gravity, space="planar")
    task = mag.load_task(tmp_path / "line.npz")
    assert task.space is mag.TaskSpace.PLANAR and task.name == "line"
    np.testing.assert_array_equal(task.gravity, paper_task.gravity)
    np.testing.assert_array_equal(task.sample().alpha, exact.alpha)


def test_task_yaml_with_a_trajectory_file(tmp_path, paper_task, arm, objects, paper_results):
    """`trajectory: FILE` (relative to the YAML) takes the YAML's space and gravity; scores as the line."""
    _write_csv(tmp_path / "line.csv", paper_task.sample(), CSV_POSE + CSV_TWIST + CSV_ACCEL)
    y = tmp_path / "task.yaml"
    y.write_text("name: from_csv\nspace: planar\ngravity: [0.0, -9.81, 0.0]\ntrajectory: line.csv\n")
    task = mag.load_task(y)
    assert task.name == "from_csv" and task.space is mag.TaskSpace.PLANAR
    ev = mag.evaluate(arm, objects["bar"], task)
    np.testing.assert_allclose(ev.MAG, paper_results["bar"].MAG, rtol=0, atol=1e-9)


def test_waypoints_reproduce_a_cubic_path(tmp_path):
    """Waypoints on a cubic position path with a constant turn rate: resampled p, v, a, omega exact (not-a-knot)."""
    ts = [float(t) for t in np.linspace(0.0, 2.0, 6)]

    def p(t):
        return np.array([0.2 + 0.1 * t - 0.05 * t**3, 1.0 + 0.3 * t**2, 0.0])

    lines = ["name: wp", "space: planar", "gravity: [0.0, -9.81, 0.0]", "samples: 41", "waypoints:"]
    lines += [f"  - {{t: {t!r}, position: {p(t).tolist()}, rpy_deg: [0, 0, {10.0 + 15.0 * t!r}]}}" for t in ts]
    f = tmp_path / "wp.yaml"
    f.write_text("\n".join(lines) + "\n")
    task = mag.load_task(f)
    path = task.sample()
    assert isinstance(task, mag.SampledTask) and len(path.t) == 41 and path.t[-1] == 2.0
    np.testing.assert_allclose(path.p, np.array([p(t) for t in path.t]), atol=1e-12)
    np.testing.assert_allclose(path.v[:, :2], np.column_stack([0.1 - 0.15 * path.t**2, 0.6 * path.t]), atol=1e-12)
    np.testing.assert_allclose(path.a[:, :2], np.column_stack([-0.3 * path.t, np.full(41, 0.6)]), atol=1e-12)
    np.testing.assert_allclose(path.R[:, :2, 0], np.column_stack([np.cos(np.deg2rad(10 + 15 * path.t)),
                                                                  np.sin(np.deg2rad(10 + 15 * path.t))]), atol=1e-4)
    np.testing.assert_allclose(path.omega[:, 2], np.deg2rad(15.0), rtol=2e-3)


@pytest.mark.parametrize("name, text, message", [
    ("t.yaml", "gravity: [0, 0, -9.81]\nwaypoints: [{t: 0, position: [0, 0, 0]}]\n",
     "waypoints: expected a list of at least 4"),
    ("t.yaml", "gravity: [0, 0, -9.81]\nwaypoints:\n"
     + "".join(f"  - {{t: {t}, position: [0, 0, 0]}}\n" for t in (0, 1, 1, 2)),
     r"waypoints.t\[2\]: time 1.0 after 1.0"),
    ("t.yaml", "gravity: [0, 0, -9.81]\ntrajectory: missing.csv\n", "missing.csv: file not found"),
    ("t.yaml", "gravity: [0, 0, -9.81]\ntrajectory: x.csv\nwaypoints: []\n", "expected exactly one of start/end"),
    ("traj.csv", "t,x,y\n0,0,0\n", "header 't,x,y'; expected t,x,y,z,qx,qy,qz,qw"),
    ("traj.csv", "t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n1,0,0\n", "line 3: 3 values; expected 8"),
    ("traj.csv", "t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,one\n", "line 2: got"),
    ("traj.csv", "t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n1,0,0,0,0,0,0,1\n", "2 samples; expected at least 4"),
])
def test_bad_task_files(tmp_path, name, text, message):
    """Bad waypoints, a missing trajectory file, two path kinds, and a trajectory CSV with a bad header, a
    short row, a non-number or too few rows are InputFileErrors naming the file, field or line."""
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(InputFileError, match=message):
        mag.load_task(f)


def test_cli_task_npz_and_out_stdout(tmp_path, paper_task):
    """`--task line.npz --out -` prints the line task's results CSV on stdout."""
    exact = paper_task.sample()
    twists, accels = _twists(exact)
    np.savez(tmp_path / "line.npz", t=exact.t, poses=_xyzw(exact), twists=twists, accels=accels,
             gravity=paper_task.gravity, space="planar")
    ref = tmp_path / "ref.csv"
    assert run_cli("evaluate", "--object", "rectangle", "--out", str(ref)).exit_code == 0
    result = run_cli("evaluate", "--object", str(ROOT / "objects" / "rectangle.yaml"), "--task",
                     str(tmp_path / "line.npz"), "--out", "-")
    assert result.exit_code == 0, result.output
    got = list(csv.DictReader(result.stdout.splitlines()))
    want = list(csv.DictReader(ref.open()))
    assert len(got) == 170 and [r["id"] for r in got] == [r["id"] for r in want]
    for g, w in zip(got, want, strict=True):
        assert abs(float(g["MAG"]) - float(w["MAG"])) < 1e-9


def test_more_malformed_inputs(tmp_path, paper_task):
    """A 4x4 pose with a bad bottom row, a NaN time, an unknown NPZ array and a .txt trajectory are refused."""
    exact = paper_task.sample()
    M = _matrices(exact)
    M[4, 3, 0] = 0.5
    with pytest.raises(UsageError, match=r"poses\[4\]: bottom row is not \[0, 0, 0, 1\]"):
        mag.Task.from_samples(exact.t, M, gravity=paper_task.gravity)
    t = exact.t.copy()
    t[2] = np.nan
    with pytest.raises(UsageError, match="non-finite time"):
        mag.Task.from_samples(t, _matrices(exact), gravity=paper_task.gravity)
    np.savez(tmp_path / "x.npz", t=exact.t, poses=_matrices(exact), velocities=np.zeros((101, 6)))
    with pytest.raises(InputFileError, match="unknown arrays velocities"):
        mag.load_task(tmp_path / "x.npz")
    (tmp_path / "t.yaml").write_text("gravity: [0, 0, -9.81]\ntrajectory: path.txt\n")
    (tmp_path / "path.txt").write_text("t\n")
    with pytest.raises(InputFileError, match="suffix '.txt'; expected a trajectory .csv or .npz"):
        mag.load_task(tmp_path / "t.yaml")


def test_uneven_sample_times_do_not_lose_the_pandas_branches():
    """The README's Panda lift from a planner's samples (`Task.from_samples`, three grasps from above, a table):
    times jittered by up to 40 % of the step (81 samples), or an extra sample 1e-6 s after t = 1 s (41 samples),
    keep every branch's verdict of evenly spaced samples. A branch predicts its next sample by its last step
    scaled to the next time step (EAIKSolver, eaik_ik.step_ratios); predicted as if the times were uniform, the
    extra sample cost a feasible branch and the jitter one."""
    T = 2.0

    def lift(t):
        s = 10 * (t / T) ** 3 - 15 * (t / T) ** 4 + 6 * (t / T) ** 5
        yaw = np.deg2rad(30.0) * s
        zero = np.zeros(len(t))
        poses = np.column_stack([np.full(len(t), 0.5), zero, 0.04 + 0.25 * s, zero, zero, np.sin(yaw / 2),
                                 np.cos(yaw / 2)])
        return mag.Task.from_samples(t, poses, gravity=[0.0, 0.0, -9.81], name="lift")

    box = mag.load_object(ROOT / "objects" / "box.yaml")
    down = [1.0, 0.0, 0.0, 0.0]
    grasps = np.array([[0.0, 0.0, 0.02, *down], [0.06, 0.0, 0.02, *down], [-0.06, 0.0, 0.02, *down]])
    table = [{"name": "table", "shape": "plane"}]
    even, coarse = np.linspace(0.0, T, 81), np.linspace(0.0, T, 41)
    jitter = np.random.default_rng(3).uniform(-0.4, 0.4, 79) * (T / 80)
    times = {"even": even, "jittered": np.concatenate([[0.0], even[1:-1] + jitter, [T]]),
             "coarse": coarse, "coarse, extra": np.insert(coarse, 21, coarse[20] + 1e-6)}
    verdicts = {}
    for name, t in times.items():
        ev = mag.evaluate("panda", box, lift(t), candidates=grasps, environment=table)
        verdicts[name] = dict(zip(zip(ev.ids.tolist(), ev.branches.tolist(), strict=True), ev.feasible.tolist(),
                                  strict=True))
    assert sum(verdicts["even"].values()) >= 5
    assert verdicts["jittered"] == verdicts["even"]
    assert verdicts["coarse, extra"] == verdicts["coarse"]


@pytest.mark.parametrize(("start", "end", "said", "turn"), [
    ([0, 0, 0], [0, 0, 270], "by 270 deg in yaw", 90.0),
    ([0, 0, 0], [0, 0, 720], "by 720 deg in yaw", 0.0),
    ([0, 0, 170], [0, 0, -170], "by 340 deg in yaw", 20.0),
    ([0, 0, 0], [0, 0, 90], None, 90.0),
])
def test_a_line_given_more_than_half_a_turn_says_it_turns_the_short_way(tmp_path, start, end, said, turn):
    """A line turns along the shortest rotation between its orientations (the geodesic): an end given more than
    half a turn from the start (yaw 270: a quarter turn back; 720: none) gets a note saying so, which reaches the
    evaluation's notes; half a turn or less none. The turn is the task's own: the angle of R0^T R1."""
    path = tmp_path / "turn.yaml"
    path.write_text(f"name: turn\nspace: spatial\nstart: {{position: [0.5, 0.0, 0.3], rpy_deg: {start}}}\n"
                    f"end: {{position: [0.5, 0.0, 0.3], rpy_deg: {end}}}\nduration: 2.0\nsamples: 21\n"
                    "gravity: [0, 0, -9.81]\n")
    task = mag.load_task(path)
    angle = float(np.degrees(np.linalg.norm(pin.log3(task.R0.T @ task.R1))))
    assert angle == pytest.approx(turn, abs=1e-9)
    if said is None:
        assert task.notes == ()
        return
    (note,) = task.notes
    assert said in note and f"{turn:.4g} deg in all" in note and "needs waypoints" in note
    if turn == 90.0:
        assert note in mag.evaluate("ur5", "box", task, require_feasible=False).notes


@pytest.mark.parametrize(("start", "end"), [("", ", rpy_deg: [0, 0, 270]"),
                                            (", rpy: [0, 0, 0]", ", rpy: [0, 0, 4.712389]"),
                                            (", rpy_deg: [0, 0, 0]", ", rpy: [0, 0, 4.712389]")])
def test_the_half_turn_note_reads_each_pose_as_given(tmp_path, start, end):
    """The note compares each pose's angles as given: a start without an orientation is at zero angles, rpy [rad]
    and rpy_deg [deg] alike (it was said only when both poses gave rpy_deg; found by a helper)."""
    path = tmp_path / "turn.yaml"
    path.write_text(f"name: turn\nspace: spatial\nstart: {{position: [0.5, 0.0, 0.3]{start}}}\n"
                    f"end: {{position: [0.5, 0.0, 0.3]{end}}}\nduration: 2.0\nsamples: 21\ngravity: [0, 0, -9.81]\n")
    (note,) = mag.load_task(path).notes
    assert "by 270 deg in yaw" in note and "90 deg in all" in note
