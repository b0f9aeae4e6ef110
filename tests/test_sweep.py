"""Sweeps: the sweep file's schema, stable job ids, results and index, engines, resume and faults."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import ROOT, error_line, run_cli

import mag
from mag.exceptions import InputFileError, UsageError
from mag.sweep.job import run_job
from mag.sweep.run import Progress, run_sweep
from mag.sweep.spec import load_sweep

pq = pytest.importorskip("pyarrow.parquet")

ARM = str(ROOT / "robots" / "planar_3r.urdf")
OBJECTS = {n: str(ROOT / "objects" / f"{n}.yaml") for n in ("l_shape", "rectangle", "bar")}
TASK = ROOT / "tasks" / "paper_line.yaml"


def write_task(tmp: Path, name: str, samples: int, end_x: float = 1.5) -> str:
    """A copy of the paper's line with another sample count and end point."""
    data = yaml.safe_load(TASK.read_text())
    data.update(name=name, samples=samples)
    data["end"]["position"][0] = end_x
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def write_sweep(tmp: Path, body: dict, name: str = "sweep.yaml") -> Path:
    path = tmp / name
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    return path


def cube(tmp: Path) -> Path:
    """A 2 robots x 2 objects x 2 tasks sweep of the paper arm (the second robot with another armature)."""
    return write_sweep(tmp, {
        "name": "cube",
        "robots": [ARM, {"robot": ARM, "name": "3r_light", "armature": [0.5, 0.5, 0.5]}],
        "objects": [OBJECTS["l_shape"], OBJECTS["bar"]],
        "tasks": [str(TASK), write_task(tmp, "short_line", 41, end_x=1.0)],
        "weights": ["static"],
    })


def result_files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "results").glob("*.parquet"))}


def index(out: Path) -> list[dict]:
    return pq.read_table(out / "sweep.parquet").to_pylist()


# --- the sweep file ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(("body", "field"), [
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)], "colour": "red"}, "colour"),
    ({"robots": [{"robot": ARM, "colour": 1}], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)]},
     "robots[0].colour"),
    ({"robots": [{"robot": ARM, "armature": "heavy"}], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)]},
     "robots[0].armature"),
    ({"robots": [ARM], "objects": [{"path": OBJECTS["bar"], "mass": 2}], "tasks": [str(TASK)]}, "objects[0].mass"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)], "bases": [{"xyz": [0, 0]}]},
     "bases[0].xyz"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)], "bases": [{"xyz": [0, 0, 0], "z": 1}]},
     "bases[0].z"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)], "weights": ["0.5,0.5,0.5"]},
     "weights[0]"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)], "lc": [-1]}, "lc[0]"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]]}, "tasks"),
    ({"robots": [ARM], "objects": ["no_such_object.yaml"], "tasks": [str(TASK)]}, "objects[0]"),
    ({"robots": ["no_such_robot"], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)]}, "robots[0].robot"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"], OBJECTS["bar"]], "tasks": [str(TASK)]}, "objects[1]"),
    ({"robots": [{"robot": ARM, "locked_joints": {"nojoint": 0.1}}], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)]},
     "robots[0].locked_joints"),  # values the robot refuses: found when the file is read, not in each job
    ({"robots": [ARM, {"robot": "ur5", "locked_joints": {"shoulder_pan_joint": 10}}], "objects": [OBJECTS["bar"]],
      "tasks": [str(TASK)]}, "robots[1].locked_joints"),
    ({"robots": [{"robot": ARM, "ee_frame": "no_frame"}], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)]},
     "robots[0].ee_frame"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)], "reject_saturated": "yes"},
     "reject_saturated"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)],
      "combinations": [{"robot": "planar_3r", "object": "box"}]}, "combinations[0].object"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"]], "tasks": [str(TASK)],
      "combinations": [{"robot": "planar_3r", "speed": 2}]}, "combinations[0].speed"),
    ({"robots": [ARM], "objects": [OBJECTS["bar"], OBJECTS["l_shape"]], "tasks": [str(TASK)],
      "combinations": [{"robot": "planar_3r"}]}, "combinations[0].object"),
])
def test_bad_sweep_file_names_file_and_field(tmp_path, body, field):
    """Every schema violation (unknown keys included) raises an InputFileError naming the file and the field."""
    path = write_sweep(tmp_path, body)
    with pytest.raises(InputFileError) as info:
        load_sweep(path)
    assert str(info.value).startswith(f"{path}: {field}: "), str(info.value)


def test_product_and_explicit_combinations(tmp_path):
    """The default is the full product in file order; an explicit list picks entries by name."""
    jobs = load_sweep(cube(tmp_path)).jobs
    assert len(jobs) == 8
    assert [(j.robot, j.object, j.task) for j in jobs[:3]] == [
        ("planar_3r", "l_shape", "paper_line"), ("planar_3r", "l_shape", "short_line"),
        ("planar_3r", "bar", "paper_line")]
    assert {j.robot for j in jobs} == {"planar_3r", "3r_light"}
    assert jobs[-1].robot_options.armature == (0.5, 0.5, 0.5)
    path = write_sweep(tmp_path, {
        "robots": ["planar_3r"], "objects": ["l_shape", "bar"], "tasks": ["paper_line"],
        "weights": ["default", [0.5, 0.25, 0.25]], "lc": [1.0, "unit"],
        "bases": [{"name": "raised", "xyz": [0, 0.1, 0]}],
        "combinations": [{"object": "bar", "weights": "0.5,0.25,0.25", "lc": "unit"},
                         {"object": "l_shape", "weights": "default", "lc": 1.0}]}, "explicit.yaml")
    jobs = load_sweep(path).jobs
    assert [(j.object, j.weights, j.lc, j.base) for j in jobs] == [("bar", "0.5,0.25,0.25", "unit", "raised"),
                                                                    ("l_shape", "default", "1", "raised")]
    assert jobs[0].weights_value == (0.5, 0.25, 0.25) and jobs[0].lc_value == "unit"
    assert jobs[0].robot_options.base.position.tolist() == [0.0, 0.1, 0.0]


def test_job_ids_hash_inputs_file_contents_and_version(tmp_path, monkeypatch):
    """Ids are stable across loads and move with a file's bytes and with the mag version, not its path."""
    obj = tmp_path / "bar.yaml"
    obj.write_text(Path(OBJECTS["bar"]).read_text())
    body = {"robots": [ARM], "objects": [str(obj), OBJECTS["l_shape"]], "tasks": [str(TASK)]}
    first = [j.job_id for j in load_sweep(write_sweep(tmp_path, body)).jobs]
    assert first == [j.job_id for j in load_sweep(write_sweep(tmp_path, body)).jobs]
    assert len(set(first)) == 2 and all(len(i) == 16 for i in first)
    moved = tmp_path / "sub"
    moved.mkdir()
    (moved / "bar.yaml").write_text(obj.read_text())
    body_moved = {**body, "objects": [str(moved / "bar.yaml"), OBJECTS["l_shape"]]}
    assert [j.job_id for j in load_sweep(write_sweep(tmp_path, body_moved)).jobs] == first
    obj.write_text(obj.read_text() + "\n# edited\n")
    edited = [j.job_id for j in load_sweep(write_sweep(tmp_path, body)).jobs]
    assert edited[0] != first[0] and edited[1] == first[1]
    monkeypatch.setattr(mag, "__version__", "999.0")
    assert not set(j.job_id for j in load_sweep(write_sweep(tmp_path, body)).jobs) & set(edited)


# --- results, engines ----------------------------------------------------------------------------------------


def test_pool_and_local_cluster_give_identical_results(tmp_path):
    """A 2 x 2 x 2 sweep gives the same result files, byte for byte, on the pool and on a running 2-worker
    LocalCluster (--scheduler ADDRESS), and each file holds exactly what `mag.evaluate` gives."""
    distributed = pytest.importorskip("distributed")
    sweep = cube(tmp_path)
    pool = run_sweep(sweep, tmp_path / "pool", jobs=2)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    try:
        dask = run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address)
    finally:
        cluster.close()
    assert (pool.done, pool.failed, dask.done, dask.failed) == (8, 0, 8, 0)
    a, b = result_files(tmp_path / "pool"), result_files(tmp_path / "dask")
    assert len(a) == 8 and a == b
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in index(tmp_path / "pool")]
    assert strip == [{k: v for k, v in r.items() if k != "wall_time_s"} for r in index(tmp_path / "dask")]

    job = load_sweep(sweep).jobs[5]  # 3r_light, l_shape, short_line
    assert (job.robot, job.object, job.task) == ("3r_light", "l_shape", "short_line")
    robot = mag.load_robot(ARM, mag.RobotOptions(armature=(0.5, 0.5, 0.5)))
    ev = mag.evaluate(robot, OBJECTS["l_shape"], tmp_path / "short_line.yaml", weights="static")
    ev.to_csv(tmp_path / "direct.csv")
    with open(tmp_path / "direct.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    table = pq.read_table(tmp_path / "pool" / "results" / f"{job.job_id}.parquet").to_pylist()
    assert len(table) == len(rows) == len(ev)
    for got, want in zip(table, rows, strict=True):
        assert (got["job_id"], got["robot"], got["object"], got["task"], got["weights"]) == \
            (job.job_id, "3r_light", "l_shape", "short_line", "static")
        assert got["id"] == int(want["id"]) and got["branch"] == want["branch"] and got["reason"] == want["reason"]
        assert got["feasible"] == (want["feasible"] == "true")
        for col in ("rx", "ry", "rz", "grasp_qx", "grasp_qy", "grasp_qz", "grasp_qw", "C", "D", "R", "MAG",
                    "max_tau_ratio"):
            expected = float(want[col]) if want[col] else np.nan
            assert np.isclose(got[col], expected, rtol=0, atol=1e-12, equal_nan=True), col
    row = next(r for r in index(tmp_path / "pool") if r["job_id"] == job.job_id)
    best = int(np.nanargmax(np.where(ev.feasible, ev.MAG, np.nan)))  # first of the highest MAG
    assert (row["best_id"], row["best_branch"], row["MAG"]) == (int(ev.ids[best]), ev.branches[best],
                                                                float(ev.MAG[best]))
    heavy = next(r for r in index(tmp_path / "pool") if (r["robot"], r["object"], r["task"]) ==
                 ("planar_3r", "l_shape", "short_line"))
    assert heavy["R"] != row["R"]  # the armature override reached the model


def test_bad_combination_is_recorded_and_the_rest_done(tmp_path):
    """A planar arm on a spatial task fails with its error in the index; the other jobs finish; a rerun skips
    the failed job unless --retry-failed; the CLI exits 1 and the summary shows both."""
    sweep = write_sweep(tmp_path, {"robots": [ARM], "objects": [OBJECTS["bar"], OBJECTS["rectangle"]],
                                   "tasks": [str(TASK), str(ROOT / "tasks" / "spatial_line.yaml")]})
    out = tmp_path / "out"
    result = run_cli("sweep", str(sweep), "--out", str(out), "--jobs", "2")
    assert result.exit_code == 1, result.output
    assert "4 jobs: 2 done, 2 failed, 0 skipped, 0 pending" in result.output
    rows = index(out)
    failed = [r for r in rows if r["status"] == "failed"]
    assert [r["task"] for r in failed] == ["spatial_line", "spatial_line"]
    assert all("planar_3r has 3 joints" in r["error"] and r["MAG"] is None for r in failed)
    assert all(r["status"] == "done" and r["MAG"] > 0 and r["error"] == "" for r in rows if r["task"] == "paper_line")
    again = run_sweep(sweep, out, jobs=1)
    assert (again.skipped, again.done, again.failed, again.failed_before) == (4, 0, 0, 2)
    rerun = run_cli("sweep", str(sweep), "--out", str(out), "--jobs", "1")  # exited 0 with '0 failed' (a helper)
    assert rerun.exit_code == 1 and "2 of the skipped jobs failed in an earlier run (--retry-failed" in rerun.output
    retried = run_sweep(sweep, out, jobs=1, retry_failed=True)
    assert (retried.skipped, retried.failed) == (2, 2)
    summary = run_cli("sweep", "--summary", str(out))
    assert summary.exit_code == 0, summary.output
    assert "4 jobs: 2 done, 2 failed, 0 pending" in summary.output
    assert "bar: robot=planar_3r task=paper_line" in summary.output
    assert summary.output.count("failed") >= 3


def test_summary_of_a_missing_sweep_is_one_line_error(tmp_path):
    """`mag sweep --summary` on a directory with no index exits 1 with one line naming the file."""
    result = run_cli("sweep", "--summary", str(tmp_path))
    assert result.exit_code == 1
    assert error_line(result) == f"error: {tmp_path / 'sweep.parquet'}: no sweep index here; expected the --out " \
        "directory of a `mag sweep` run"
    assert run_cli("sweep", str(tmp_path / "x.yaml")).exit_code == 2


def test_missing_extra_is_a_usage_error(tmp_path, monkeypatch):
    """Without pyarrow the sweep stops with a UsageError naming the mag[sweep] extra."""
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(UsageError, match=r"pip install -e '\.\[sweep\]' in mag's folder"):
        run_sweep(cube(tmp_path), tmp_path / "out")


# --- interruption, killed workers ---------------------------------------------------------------------------


def slow_sweep(tmp: Path, n_objects: int = 2, samples: int = 601) -> Path:
    """Jobs long enough (~0.5 s each on an idle core) to be interrupted in the middle."""
    return write_sweep(tmp, {"robots": [ARM], "objects": list(OBJECTS.values())[:n_objects],
                             "tasks": [write_task(tmp, "slow_line", samples)], "weights": ["default", "dynamic"]})


def start_cli(sweep: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-m", "mag.cli", "sweep", str(sweep), "--out", str(out), "--jobs", "1"],
                            env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def wait_for_results(out: Path, n: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while len(list((out / "results").glob("*.parquet"))) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the sweep made no progress"
        time.sleep(0.02)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "killed"])
def test_interrupted_run_resumes_without_loss_or_rerun(tmp_path, sig):
    """Ctrl-C (SIGINT to the process group) or SIGKILL midway leaves only whole result files; a second run
    skips exactly those, runs the rest, and leaves the first files untouched."""
    sweep, out = slow_sweep(tmp_path), tmp_path / "out"
    proc = start_cli(sweep, out)
    wait_for_results(out, 1, proc)
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert proc.returncode == 130, err
        assert "interrupted" in err
        rows = index(out)
        assert {r["status"] for r in rows} == {"done", "pending"}
    first = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (out / "results").glob("*.parquet")}
    assert 1 <= len(first) < 4
    assert not list((out / "results").glob(".*.tmp")) or sig == signal.SIGKILL
    run = run_sweep(sweep, out, jobs=1)
    assert (run.total, run.skipped, run.done, run.failed, run.pending) == (4, len(first), 4 - len(first), 0, 0)
    for p, (data, mtime) in first.items():
        assert p.read_bytes() == data and p.stat().st_mtime_ns == mtime
    rows = index(out)
    assert [r["status"] for r in rows] == ["done"] * 4
    assert sorted(r["this_run"] for r in rows) == ["ran"] * (4 - len(first)) + ["skipped"] * len(first)


class KillWorkers(Progress):
    """After the first finished job, SIGKILL the worker running the next one, ``times`` times."""

    def __init__(self, times: int) -> None:
        self.times = times
        self.killed: list[int] = []
        self.finished: list[str] = []
        self.thread: threading.Thread | None = None

    def job(self, job, result) -> None:
        self.finished.append(result.status)
        if len(self.finished) == 1:
            self.thread = threading.Thread(target=self._kill, daemon=True)
            self.thread.start()

    def _kill(self) -> None:
        import multiprocessing

        seen: set[int] = set()
        while len(self.killed) < self.times:
            for child in multiprocessing.active_children():
                if child.pid in seen:
                    continue
                seen.add(child.pid)
                time.sleep(0.3)  # the next job is under way (or the retry worker is importing mag)
                os.kill(child.pid, signal.SIGKILL)
                self.killed.append(child.pid)
                break
            time.sleep(0.01)


def test_killed_worker_job_is_retried_once(tmp_path):
    """A worker SIGKILLed mid-job has its job retried (alone, in a new worker) and every job finishes."""
    sweep, out = slow_sweep(tmp_path, n_objects=1), tmp_path / "out"
    killer = KillWorkers(times=1)
    run = run_sweep(sweep, out, jobs=1, progress=killer)
    assert len(killer.killed) == 1
    assert (run.done, run.failed, run.pending) == (2, 0, 0)
    assert [r["status"] for r in index(out)] == ["done", "done"]


def test_job_whose_worker_dies_twice_is_recorded_failed(tmp_path):
    """A job whose worker dies on the retry too is recorded failed with the reason, keeps no result file, and
    runs again on the next sweep."""
    sweep, out = slow_sweep(tmp_path, n_objects=1), tmp_path / "out"
    killer = KillWorkers(times=2)
    run = run_sweep(sweep, out, jobs=1, progress=killer)
    assert len(killer.killed) == 2
    assert (run.done, run.failed) == (1, 1)
    rows = index(out)
    bad = [r for r in rows if r["status"] == "failed"]
    assert len(bad) == 1 and "worker died on both attempts" in bad[0]["error"] and bad[0]["result"] == ""
    assert not (out / "results" / f"{bad[0]['job_id']}.parquet").exists()
    again = run_sweep(sweep, out, jobs=1)
    assert (again.skipped, again.done) == (1, 1)


def test_dask_killed_worker_job_is_retried(tmp_path):
    """On a LocalCluster, a worker SIGKILLed mid-job is restarted by its nanny and the job rerun: all jobs done."""
    pytest.importorskip("distributed")
    sweep, out = slow_sweep(tmp_path, n_objects=1), tmp_path / "out"
    killer = KillWorkers(times=1)
    run = run_sweep(sweep, out, jobs=1, scheduler="local", progress=killer)
    assert len(killer.killed) == 1
    assert (run.done, run.failed, run.pending) == (2, 0, 0)
    assert result_files(out) == result_files_of(sweep, tmp_path / "pool")


def result_files_of(sweep: Path, out: Path) -> dict[str, bytes]:
    run_sweep(sweep, out, jobs=1)
    return result_files(out)


def test_shipped_sweep_file_loads_and_places_the_base():
    """sweeps/paper_arms.yaml (docs/cli.md's example) is 2 robots x 3 objects x 2 weights x 2 bases, and a
    shifted-base job scores what `mag.evaluate` gives for the arm loaded with that base."""
    sweep = load_sweep(ROOT / "sweeps" / "paper_arms.yaml")
    assert sweep.name == "paper_arms" and len(sweep.jobs) == 24
    assert {j.robot for j in sweep.jobs} == {"planar_3r", "3r_low_gear"}
    assert {j.base for j in sweep.jobs} == {"origin", "shifted"}
    assert {tuple(j.robot_options.base.position) for j in sweep.jobs} == {(0.0, 0.0, 0.0), (0.25, 0.0, 0.0)}
    job = next(j for j in sweep.jobs if (j.robot, j.object, j.weights, j.base) ==
               ("planar_3r", "rectangle", "default", "shifted"))
    result = run_job(job)
    robot = mag.load_robot(ARM, mag.RobotOptions(base=(0.25, 0.0, 0.0)))
    ev = mag.evaluate(robot, OBJECTS["rectangle"], TASK)
    assert result.status == "done"
    assert result.record["MAG"] == float(np.nanmax(np.where(ev.feasible, ev.MAG, np.nan)))
    origin = mag.evaluate(ARM, OBJECTS["rectangle"], TASK)
    assert result.record["MAG"] != float(np.nanmax(np.where(origin.feasible, origin.MAG, np.nan)))


def test_unreachable_scheduler_is_one_line_error(tmp_path):
    """--scheduler pointing at no scheduler exits 2 with one line naming the option and the address."""
    pytest.importorskip("distributed")
    result = run_cli("sweep", str(cube(tmp_path)), "--out", str(tmp_path / "out"), "--scheduler",
                     "tcp://127.0.0.1:9")
    assert result.exit_code == 2, result.output
    assert error_line(result).startswith("error: --scheduler: cannot reach the Dask scheduler 'tcp://127.0.0.1:9'")


@pytest.mark.parametrize("engine", [[], ["--scheduler", "local"]], ids=["pool", "dask"])
def test_zero_workers_is_a_usage_error(tmp_path, engine):
    """`--jobs 0` exits 2 with one line naming the option, on either engine (before any cluster starts)."""
    result = run_cli("sweep", str(cube(tmp_path)), "--out", str(tmp_path / "out"), "--jobs", "0", *engine)
    assert result.exit_code == 2
    assert error_line(result) == "error: --jobs: got 0; expected at least 1 worker"


def test_ctrl_c_on_a_local_dask_cluster_is_one_line(tmp_path):
    """Ctrl-C (SIGINT to the terminal's process group) while a LocalCluster runs the jobs: one line and exit 130.
    The cluster's worker processes got the SIGINT too and each printed its KeyboardInterrupt traceback (found by a
    helper); they now start with SIGINT ignored and mag closes them. Leaving at once after the line must not leave
    the cluster's semaphores for the resource tracker to warn of. Port 8787 is held busy (another cluster's, as
    another test's in the suite once was): the scheduler's HTTP server moves off it with a Dask warning, which is
    not mag's to print."""
    import contextlib
    import socket

    out = tmp_path / "out"
    busy = socket.socket()
    with contextlib.suppress(OSError):  # already in use: busy all the same
        busy.bind(("0.0.0.0", 8787))
        busy.listen(1)
    p = subprocess.Popen([sys.executable, "-m", "mag", "sweep", str(ROOT / "sweeps" / "paper_arms.yaml"), "--out",
                          str(out), "--jobs", "2", "--scheduler", "local", "--quiet"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=ROOT)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None and not list((out / "results").glob("*.parquet")):
        time.sleep(0.05)  # the first job done: the cluster's workers are up and busy
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    busy.close()
    if p.returncode == 0:
        pytest.skip("the sweep finished before the signal")
    assert p.returncode == 130 and err.strip().splitlines() == ["interrupted"], err


def test_a_sweep_starts_no_more_workers_than_jobs(tmp_path):
    """--jobs N above the jobs left to run starts one worker per job: a 1-job sweep with --jobs 200 started 200
    processes, and --jobs 100000 never reached its job (found by a helper)."""
    from mag.sweep.engines import make_engine

    sweep = tmp_path / "one.yaml"
    sweep.write_text("robots: [planar_3r]\nobjects: [rectangle]\ntasks: [paper_line]\n")
    asked = []

    def engine(jobs, scheduler):  # noqa: ANN001, ANN202 - records what the run asks for
        asked.append(jobs)
        return make_engine(jobs, scheduler)

    done = run_sweep(sweep, tmp_path / "out", jobs=200, engine_factory=engine)
    assert done.done == 1 and asked == [1]
    with pytest.raises(UsageError, match="expected at least 1 worker"):
        run_sweep(sweep, tmp_path / "zero", jobs=0)
