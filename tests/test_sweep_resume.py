"""What a resumed sweep may trust: checksums of result files, changed inputs, the lock, the journal, and
runs that fail before their jobs leave nothing behind."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, error_line, run_cli

import mag
from mag._atomic import _HOST
from mag.exceptions import UsageError
from mag.sweep.run import Progress, run_sweep
from mag.sweep.spec import load_sweep

pq = pytest.importorskip("pyarrow.parquet")
pd = pytest.importorskip("pandas")

STALE = "inputs changed since the last run; use --fresh or another DIR"


def tiny_sweep(tmp: Path, samples: int = 11, objects: tuple[str, ...] = ("bar", "rectangle")) -> Path:
    """The paper's 3R on a short copy of its line: len(objects) x 2 weights jobs, a copy of each object."""
    task = yaml.safe_load((ROOT / "tasks" / "paper_line.yaml").read_text())
    task.update(name="line", samples=samples)
    (tmp / "line.yaml").write_text(yaml.safe_dump(task))
    for name in objects:
        (tmp / f"{name}.yaml").write_text((ROOT / "objects" / f"{name}.yaml").read_text())
    path = tmp / "sweep.yaml"
    path.write_text(yaml.safe_dump({"robots": ["planar_3r"], "objects": [f"{n}.yaml" for n in objects],
                                    "tasks": ["line.yaml"], "weights": ["default", "dynamic"]}))
    return path


def index(out: Path) -> list[dict]:
    return pq.read_table(out / "sweep.parquet").to_pylist()


def garble_middle(path: Path) -> None:
    """Overwrite bytes in the middle of a Parquet file, leaving its footer (and so its metadata) intact."""
    data = bytearray(path.read_bytes())
    mid = len(data) // 3
    data[mid:mid + 64] = bytes(64)
    path.write_bytes(bytes(data))


def test_a_garbled_result_is_run_again_not_skipped(tmp_path):
    """A result file garbled in its middle (footer intact) fails its checksum: --summary does not count it
    done, the next run redoes that job alone, and the results folder then reads whole."""
    sweep, out = tiny_sweep(tmp_path, objects=("bar",)), tmp_path / "out"
    first = run_sweep(sweep, out, jobs=1)
    assert (first.done, first.failed) == (2, 0)
    rows = index(out)
    for r in rows:
        assert r["sha256"] == hashlib.sha256((out / r["result"]).read_bytes()).hexdigest()
    victim = out / rows[1]["result"]
    garble_middle(victim)
    assert pq.read_schema(victim).metadata  # still looks like a finished job from its footer
    summary = run_cli("sweep", "--summary", str(out))
    assert summary.exit_code == 0, summary.output
    assert "2 jobs: 1 done, 0 failed, 1 pending" in summary.output
    again = run_sweep(sweep, out, jobs=1)
    assert (again.skipped, again.done, again.failed, again.pending) == (1, 1, 0, 0)
    assert [r["this_run"] for r in index(out)] == ["skipped", "ran"]
    assert len(pd.read_parquet(out / "results")) == sum(r["pairs"] for r in index(out))
    assert "2 jobs: 2 done" in run_cli("sweep", "--summary", str(out)).output


def test_changed_input_is_refused_until_fresh(tmp_path, monkeypatch):
    """After an input file (or the mag version) changes, the run is refused with one line and DIR untouched;
    --fresh removes the old results, so the folder holds only this run's rows."""
    sweep, out = tiny_sweep(tmp_path), tmp_path / "out"
    assert run_sweep(sweep, out, jobs=1).done == 4
    before = {p.name: p.read_bytes() for p in (out / "results").iterdir()}
    with (tmp_path / "bar.yaml").open("a") as fh:
        fh.write("# edited\n")
    result = run_cli("sweep", str(sweep), "--out", str(out), "--jobs", "1", "--quiet")
    assert result.exit_code == 2, result.output
    assert error_line(result).startswith(f"error: {out}: {STALE} (2 result file(s) in {out / 'results'}")
    assert {p.name: p.read_bytes() for p in (out / "results").iterdir()} == before
    result = run_cli("sweep", str(sweep), "--out", str(out), "--jobs", "1", "--quiet", "--fresh")
    assert result.exit_code == 0, result.output
    assert "4 jobs: 4 done, 0 failed, 0 skipped" in result.output
    ids = {j.job_id for j in load_sweep(sweep).jobs}
    assert {p.stem for p in (out / "results").glob("*.parquet")} == ids
    assert set(pd.read_parquet(out / "results")["job_id"]) == ids
    monkeypatch.setattr(mag, "__version__", "999.0")
    with pytest.raises(UsageError, match=re.escape(STALE)):
        run_sweep(sweep, out, jobs=1)


class Watch(Progress):
    """Records, as each job finishes, the index file's inode and the journal's line count."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.seen: list[tuple[int, int]] = []

    def job(self, job, result) -> None:
        journal = (self.out / ".sweep-journal.jsonl").read_text().splitlines()
        self.seen.append(((self.out / "sweep.parquet").stat().st_ino, len(journal)))


def test_jobs_are_journaled_as_they_finish_and_the_index_written_twice(tmp_path):
    """Each finished job adds one journal line; the index is written when the jobs start and when they end,
    never once per job; the journal is gone once folded."""
    sweep, out = tiny_sweep(tmp_path, objects=("bar",)), tmp_path / "out"
    watch = Watch(out)
    run_sweep(sweep, out, jobs=1, progress=watch)
    assert [n for _, n in watch.seen] == [1, 2]
    assert len({ino for ino, _ in watch.seen}) == 1
    assert not (out / ".sweep-journal.jsonl").exists()
    assert [r["status"] for r in index(out)] == ["done"] * 2


@pytest.mark.parametrize("content", [b"not parquet at all", "half"], ids=["garbage", "truncated"])
def test_summary_of_a_corrupt_index_is_one_line(tmp_path, content):
    """`mag sweep --summary` on a damaged sweep.parquet exits 1 with one line naming the file."""
    out = tmp_path / "out"
    if content == "half":
        run_sweep(tiny_sweep(tmp_path, objects=("bar",)), out, jobs=1)
        data = (out / "sweep.parquet").read_bytes()
        content = data[: len(data) // 2]
    else:
        out.mkdir()
    (out / "sweep.parquet").write_bytes(content)
    result = run_cli("sweep", "--summary", str(out))
    assert result.exit_code == 1
    assert error_line(result).startswith(f"error: {out / 'sweep.parquet'}: cannot read the sweep index (")


def test_killed_sweep_locks_journals_and_cleans_up(tmp_path):
    """While `mag sweep` runs (held by SIGSTOP after its first job), a second sweep on its DIR is refused;
    after a SIGKILL, --summary reports the jobs it finished, and the next run takes the lock, removes the dead
    run's temporary files and skips exactly those jobs."""
    sweep, out = tiny_sweep(tmp_path, samples=41), tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "mag.cli", "sweep", str(sweep), "--out", str(out), "--jobs", "1",
                             "--quiet"], env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "results").glob("*.parquet")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the sweep made no progress"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGSTOP)
        refused = run_cli("sweep", str(sweep), "--out", str(out), "--jobs", "1", "--quiet")
        assert refused.exit_code == 2, refused.output
        assert error_line(refused) == (f"error: {out}: another mag sweep (pid {proc.pid}) is running on this "
                                       "directory; expected one sweep per directory (wait for it to end, or use "
                                       "another DIR)")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    finished = sorted(p.name for p in (out / "results").glob("[0-9a-f]*.parquet"))
    assert 1 <= len(finished) < 4
    journal = [json.loads(line) for line in (out / ".sweep-journal.jsonl").read_text().splitlines()]
    assert {r["job_id"] for r in journal} >= {Path(n).stem for n in finished}
    summary = run_cli("sweep", "--summary", str(out))
    assert summary.exit_code == 0, summary.output
    assert f"4 jobs: {len(finished)} done, 0 failed, {4 - len(finished)} pending" in summary.output
    left = out / "results" / f".{finished[0]}.abcd1234.mag{proc.pid}-{_HOST}.tmp"
    left.write_bytes(b"partial")  # what a kill during a write leaves
    run = run_sweep(sweep, out, jobs=1)
    assert (run.skipped, run.done, run.failed) == (len(finished), 4 - len(finished), 0)
    assert not left.exists() and not list(out.rglob("*.tmp"))


def test_failed_scheduler_leaves_no_results_or_index(tmp_path):
    """An unreachable --scheduler exits 2 and leaves in DIR no results folder, index of pending rows or lock
    file."""
    pytest.importorskip("distributed")
    sweep = tiny_sweep(tmp_path, objects=("bar",))
    existing = tmp_path / "existing"
    existing.mkdir()
    result = run_cli("sweep", str(sweep), "--out", str(existing), "--scheduler", "tcp://127.0.0.1:9")
    assert result.exit_code == 2, result.output
    assert list(existing.iterdir()) == []


def test_run_failing_before_its_jobs_removes_the_directory_it_created(tmp_path):
    """--jobs 0 (refused before any job) on a missing nested DIR leaves no directory behind; an existing
    DIR's earlier results are kept."""
    sweep = tiny_sweep(tmp_path, objects=("bar",))
    result = run_cli("sweep", str(sweep), "--out", str(tmp_path / "a" / "b"), "--jobs", "0")
    assert result.exit_code == 2
    assert not (tmp_path / "a").exists()
    out = tmp_path / "out"
    run_sweep(sweep, out, jobs=1)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    assert run_cli("sweep", str(sweep), "--out", str(out), "--jobs", "0").exit_code == 2
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before


def test_a_file_an_input_names_moves_the_job_id(tmp_path):
    """A job id hashes the files the job reads through its inputs too: a mesh object's mesh, a task's trajectory
    file and mesh obstacles, the robot's collision meshes and SRDF. An edited mesh or trajectory kept the old id, so
    a resume skipped the job and kept its stale results (found by a helper); now each edit gives a new id."""
    import numpy as np
    import trimesh

    from mag.sweep.spec import load_sweep

    trimesh.creation.box(extents=[0.2, 0.06, 0.08]).export(tmp_path / "box.stl")
    trimesh.creation.box(extents=[0.1, 0.1, 0.1]).export(tmp_path / "block.stl")
    (tmp_path / "mbox.yaml").write_text("name: mbox\nshape: mesh\nfile: box.stl\nmass: 2.0\n")
    rows = [f"{a:.6g},0.5,0.0,{0.3 + 0.05 * a:.6g},0,0,0,1" for a in np.linspace(0.0, 2.0, 21)]
    (tmp_path / "tr.csv").write_text("t,x,y,z,qx,qy,qz,qw\n" + "\n".join(rows) + "\n")
    (tmp_path / "task.yaml").write_text("name: lift\ntrajectory: tr.csv\ngravity: [0, 0, -9.81]\nenvironment:\n"
                                        "  - {name: blk, shape: mesh, file: block.stl, pose: {xyz: [0.5, 0, 0.9]}}\n")
    sweep = tmp_path / "s.yaml"
    sweep.write_text("robots: [ur5]\nobjects: [mbox.yaml]\ntasks: [task.yaml]\n")
    first = load_sweep(sweep).jobs[0]
    assert {str(tmp_path / n) for n in ("box.stl", "tr.csv", "block.stl")} <= {f for f, _ in first.digests}
    assert any(f.endswith(".srdf") for f, _ in first.digests) and any(f.endswith((".stl", ".dae"))
                                                                       and "ur_description" in f
                                                                       for f, _ in first.digests)
    ids = {first.job_id}
    for name, edit in (("box.stl", lambda p: trimesh.creation.box(extents=[0.16, 0.06, 0.08]).export(p)),
                       ("tr.csv", lambda p: p.write_text(p.read_text().replace("0.5,0.0,", "0.45,0.0,"))),
                       ("block.stl", lambda p: trimesh.creation.box(extents=[0.6, 0.6, 0.5]).export(p))):
        edit(tmp_path / name)
        ids.add(load_sweep(sweep).jobs[0].job_id)
    assert len(ids) == 4
