"""Nothing of mag outlives a killed run: pool workers die with their parent, temporary files of dead runs go.

Real processes and real SIGKILL; liveness from /proc (a zombie counts as dead), no psutil.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, run_cli

from mag._atomic import _HOST, pid_alive

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")

ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def children(pid: int) -> set[int]:
    """The pids whose parent is ``pid`` (from /proc/*/stat)."""
    out = set()
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            out.add(int(entry.name))
    return out


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


def kill(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)


def kill_and_check_workers(proc: subprocess.Popen, workers: int) -> None:
    """Wait for ``workers`` children of ``proc``, SIGKILL ``proc`` alone, and require every child to end."""
    pids: set[int] = set()
    try:
        wait_for(lambda: len(children(proc.pid)) >= workers or proc.poll() is not None, 120, "no workers started")
        assert proc.poll() is None, "the run ended before it could be killed"
        pids = children(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        wait_for(lambda: not any(pid_alive(p) for p in pids), 10,
                 f"workers {sorted(p for p in pids if pid_alive(p))} outlived their killed parent")
    finally:
        for p in (proc.pid, *pids):
            kill(p)
        proc.wait(timeout=30)


def long_task(tmp: Path, samples: int) -> Path:
    data = yaml.safe_load((ROOT / "tasks" / "paper_line.yaml").read_text())
    data.update(name="long_line", samples=samples)
    path = tmp / "long_line.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mag.cli", *args], env=ENV, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_evaluate_pool_workers_die_with_a_killed_parent(tmp_path):
    """SIGKILL of `mag evaluate --jobs 2` (the parent alone, not its group) ends both pool workers."""
    proc = start("evaluate", "--object", "rectangle", "--task", str(long_task(tmp_path, 2001)), "--jobs", "2",
                 "--quiet")
    kill_and_check_workers(proc, 2)


def test_sweep_pool_workers_die_with_a_killed_parent(tmp_path):
    """SIGKILL of `mag sweep --jobs 2` ends its pool workers (idle or busy)."""
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"robots": ["planar_3r"], "objects": ["bar", "rectangle"],
                                     "tasks": [str(long_task(tmp_path, 2001))]}))
    proc = start("sweep", str(sweep), "--out", str(tmp_path / "out"), "--jobs", "2", "--quiet")
    kill_and_check_workers(proc, 2)


WATCHED = """
import os, sys, time
from mag._atomic import die_with_parent
parent = os.getpid()
child = os.fork()
if child == 0:
    die_with_parent(parent, pdeathsig=False)
    time.sleep(60)
    os._exit(0)
print(child, flush=True)
time.sleep(60)
"""


def test_the_parent_watch_ends_a_worker_without_pdeathsig():
    """Where PR_SET_PDEATHSIG is not used, the watch thread ends the worker once its parent is killed."""
    proc = subprocess.Popen([sys.executable, "-c", WATCHED], env=ENV, stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        child = int(proc.stdout.readline())
        time.sleep(0.2)
        assert pid_alive(child)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        wait_for(lambda: not pid_alive(child), 5, "the watched worker outlived its parent")
    finally:
        kill(proc.pid)


def test_the_next_run_removes_temporary_files_of_dead_runs_only(tmp_path):
    """A temporary file named after a dead process of this host is removed by the next write into its
    directory; those of a live process, of another host, or not of mag stay."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = os.getppid()
    other_host = "0123abcd" if _HOST != "0123abcd" else "fedc9876"
    names = {"dead": f".out.csv.abcd1234.mag{dead.pid}-{_HOST}.tmp",
             "dead_png": f".map.png.zz_9yx8w.mag{dead.pid}-{_HOST}.png",
             "live": f".out.csv.abcd1234.mag{live}-{_HOST}.tmp",
             "other_host": f".out.csv.abcd1234.mag{dead.pid}-{other_host}.tmp",
             "not_mag": ".out.csv.abcd1234.tmp", "user": "notes.tmp"}
    for name in names.values():
        (tmp_path / name).write_text("partial")
    result = run_cli("evaluate", "--object", "rectangle", "--out", str(tmp_path / "other.csv"), "--quiet",
                     "--top", "1")
    assert result.exit_code == 0, result.output
    left = {p.name for p in tmp_path.iterdir()}
    assert names["dead"] not in left and names["dead_png"] not in left
    assert {names[k] for k in ("live", "other_host", "not_mag", "user")} <= left
    assert "other.csv" in left


SWALLOWED = """
import os, signal, sys
import typer
from mag._atomic import atomic_text, transaction
from mag.cli import guard

app = typer.Typer()


@app.command()
def go(out: str) -> None:
    class Finalized:
        def __del__(self) -> None:  # Ctrl-C lands in a finalizer: Python swallows what the handler raises there
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                pass

    f = Finalized()
    del f
    with transaction(), atomic_text(out) as f:
        f.write("results\\n")
    print("finished")


@app.command()
def other() -> None:
    pass


guard.run(app, ["go", sys.argv[1]])
"""


def test_ctrl_c_in_a_finalizer_still_interrupts_the_run(tmp_path):
    """A SIGINT that lands in a finalizer or weak-reference callback raised its Interrupted where Python swallows
    it ("Exception ignored in ..." and a traceback): the run went on, wrote its outputs and exited 0 (found by a
    helper, 2 of ~80 Ctrl-Cs). The signal is kept and raised again before any output is committed: one line,
    exit 130, nothing written."""
    out = tmp_path / "r.csv"
    done = subprocess.run([sys.executable, "-c", SWALLOWED, str(out)], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 130, (done.returncode, done.stderr)
    assert done.stderr.splitlines() == ["interrupted"], done.stderr
    assert not out.exists() and "finished" not in done.stdout
