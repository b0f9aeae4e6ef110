"""Safe outputs: regular files only, atomic, umask permissions, all-or-nothing, clean on errors and signals."""

from __future__ import annotations

import csv
import io
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT
from strict_helpers import run_main

from mag.scoring import series

RECT = str(ROOT / "objects" / "rectangle.yaml")
BAR = str(ROOT / "objects" / "bar.yaml")
TASK = ROOT / "tasks" / "paper_line.yaml"


def _listing(d):
    return sorted(p.name for p in d.iterdir())


def test_out_symlink_writes_the_file_it_names(tmp_path, task11, few):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out", str(link))
    assert r.code == 0, r.err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text().startswith("id,rx,ry,rz,branch")


def test_out_fifo_is_a_usage_error_before_any_work(tmp_path, task11, few):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out", str(fifo))
    assert r.code == 2
    assert r.error_line() == f"error: {fifo}: is a FIFO; expected a regular file path (or - for standard output)"
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and r.out == ""  # untouched, nothing computed or printed


@pytest.mark.parametrize("device", ["/dev/full", "/dev/null", "/dev/stdout"])
def test_out_device_is_refused(device, task11, few):
    if not os.path.exists(device):
        pytest.skip(f"{device} absent")
    before = os.stat(device, follow_symlinks=True).st_mode
    r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out", device)
    assert r.code == 2 and "expected a regular file path" in r.error_line()
    assert os.stat(device).st_mode == before


@pytest.mark.parametrize("make,needle", [
    (lambda d: str(d), "is a directory"),
    (lambda d: str(d / "missing" / "x.csv"), "does not exist"),
    (lambda d: (d / "file").write_text("x") and str(d / "file" / "x.csv"), "is not a directory"),
])
def test_out_bad_places(tmp_path, task11, few, make, needle):
    r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out", make(tmp_path))
    assert r.code == 2 and needle in r.error_line()


def test_out_equal_to_an_input_or_another_output(tmp_path, task11, few):
    obj = tmp_path / "o.txt"  # a YAML object under a suffix --out writes (o.yaml is refused by its suffix)
    shutil.copy(RECT, obj)
    before = obj.read_bytes()
    r = run_main("evaluate", "--object", str(obj), "--task", task11, "--candidates", few, "--out", str(obj))
    assert r.code == 2 and "is the input file" in r.error_line() and obj.read_bytes() == before
    r = run_main("evaluate", "--object", str(obj), "--task", task11, "--candidates", few, "--out",
                 str(tmp_path / "o.yaml"))
    assert r.code == 2 and "expected a .csv, .txt, .json, .parquet or .pq file" in r.error_line()
    r = run_main("evaluate", "--object", str(obj), "--task", task11, "--candidates", few, "--out",
                 str(tmp_path / "a.csv"), "--trace", str(tmp_path / "." / "a.csv"))
    assert r.code == 2 and "also written by --out" in r.error_line()
    r = run_main("evaluate", "--object", str(obj), "--task", task11, "--candidates", few, "--out", few)
    assert r.code == 2 and "is the input file" in r.error_line()


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_outputs_get_the_umask_permissions(tmp_path, task11, few, mask):
    old = os.umask(mask)
    try:
        r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out",
                     str(tmp_path / "r.csv"), "--trace", str(tmp_path / "t.csv"))
    finally:
        os.umask(old)
    assert r.code == 0, r.err
    for name in ("r.csv", "t.csv"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o666 & ~mask


def test_all_outputs_or_none(tmp_path, task11, few):
    """The second object cannot be carried (every pair saturates): no CSV of the first one either."""
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(open(RECT).read().replace("mass: 22.27", "mass: 9000.0").replace("name: rectangle", "name: heavy"))
    out = tmp_path / "out"
    out.mkdir()
    (out / "r_rectangle.csv").write_text("previous\n")
    r = run_main("evaluate", "--object", RECT, "--object", str(heavy), "--task", task11, "--candidates", few,
                 "--reject-saturated", "--out", str(out / "r.csv"), "--trace", str(out / "t.csv"))
    assert r.code == 1 and "no (candidate, branch) pair is feasible" in r.error_line()
    assert _listing(out) == ["r_rectangle.csv"] and (out / "r_rectangle.csv").read_text() == "previous\n"


def test_dash_is_standard_output(tmp_path, task11, few):
    r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out", "-")
    assert r.code == 0, r.err
    rows = list(csv.DictReader(io.StringIO(r.out)))
    assert len(rows) == 6 and rows[0]["id"] == "1"  # 3 candidates x 2 branches; the ranking went to stderr
    assert "rank" in r.err
    r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out", "-",
                 "--trace", "-")
    assert r.code == 2 and "standard output is already written by --out" in r.error_line()


def test_paper_out_existing_file_is_a_usage_error(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    r = run_main("paper", "--out", str(f))
    assert r.code == 2 and "exists and is not a directory" in r.error_line()


@pytest.mark.parametrize("existed", [False, True])
def test_a_failed_paper_run_leaves_no_folder_it_created(tmp_path, monkeypatch, existed):
    """`mag paper --out DIR` that fails after making DIR (here: its first figure's write) removes DIR when the run
    created it, and keeps it when it was there before; the file it began is rolled back either way."""
    import mag.views.report as report
    from mag._atomic import atomic_text
    from mag.exceptions import OutputError

    def failing(out: Path, progress=None):
        out.mkdir(parents=True, exist_ok=True)
        with atomic_text(out / "report.md") as f:  # committed with the run's transaction, rolled back here
            f.write("begun")
        raise OutputError("disk full", source=out / "fig.png")

    monkeypatch.setattr(report, "write_paper", failing)
    out = tmp_path / "figures"
    if existed:
        out.mkdir()
    r = run_main("paper", "--out", str(out), "--quiet")
    assert r.code == 1 and "disk full" in r.error_line()
    assert out.exists() == existed
    if existed:
        assert list(out.iterdir()) == []


def _cli(*args, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT), **kw.pop("env", {})}
    return subprocess.run([sys.executable, "-m", "mag.cli", *args], capture_output=True, text=True, env=env,
                          cwd=kw.pop("cwd", None), **kw)


def test_read_only_directory_as_an_unprivileged_user(tmp_path, task11, few):
    """As `nobody` (via setpriv) a read-only directory is a one-line usage error; as root, EACCES cannot happen."""
    setpriv = shutil.which("setpriv")
    if os.geteuid() != 0 or setpriv is None:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        r = run_main("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out",
                     str(ro / "x.csv"))
        ro.chmod(0o755)
        if os.geteuid() == 0:
            pytest.skip("root without setpriv: permissions are not enforced")
        assert r.code == 2 and "permission denied" in r.error_line()
        return
    import tempfile

    base = Path(tempfile.mkdtemp(prefix="mag-ro-"))  # pytest's tmp_path is under a 0700 directory
    os.chmod(base, 0o755)
    for f in (task11, few):
        shutil.copy(f, base)
    ro = base / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    cmd = [setpriv, "--reuid=nobody", "--regid=nogroup", "--clear-groups", sys.executable, "-m", "mag.cli",
           "evaluate", "--object", RECT, "--task", str(base / "fast.yaml"), "--candidates", str(base / "few.csv"),
           "--out", str(ro / "x.csv")]
    probe = subprocess.run([setpriv, "--reuid=nobody", "--regid=nogroup", "--clear-groups", sys.executable, "-c",
                            "import mag"], capture_output=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    if probe.returncode != 0:
        pytest.skip(f"nobody cannot import mag here: {probe.stderr.decode()[-200:]}")
    r = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd="/")
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines == [f"error: {ro / 'x.csv'}: directory {str(ro)!r}: permission denied; expected a writable "
                     "directory"]
    assert _listing(ro) == []
    ro.chmod(0o755)
    shutil.rmtree(base)


def test_write_failure_is_one_line_and_leaves_no_temp_file(tmp_path, task11, few):
    """A real write failure (RLIMIT_FSIZE: EFBIG after 2 kB) while writing the trace."""
    out = tmp_path / "o"
    out.mkdir()

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048))

    # No bytecode written under the limit: a .pyc cut at 2 kB would be left in the run's shared cache
    # (tests/conftest.py), and the processes after it would fail to read it ("marshal data too short").
    r = _cli("evaluate", "--object", RECT, "--task", task11, "--candidates", few, "--out", str(out / "r.csv"),
             "--trace", str(out / "t.csv"), preexec_fn=limit, env={"PYTHONDONTWRITEBYTECODE": "1"})
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1 and len(lines) == 1 and "file too large" in lines[0], r.stderr
    assert _listing(out) == []


SIGNALLED_RUN = """
import os, signal, sys
import mag.cli
from mag.scoring import series
sig, to, log = int(sys.argv[1]), sys.argv[2], sys.argv[3]
unit = series.unit_series
def signalled(job, start, stop):
    with open(log, "a") as f:
        f.write(f"{start}\\n")
    out = unit(job, start, stop)
    if start == 0:  # the first unit done: the signal lands in the evaluation, the other units still to do
        os.kill(os.getppid() if to == "parent" else os.getpid(), sig)
    return out
series.unit_series = signalled
mag.cli.main(sys.argv[4:])
"""
"""``mag evaluate ARGS`` that signals itself (``self``, ``--jobs 1``) or its parent from a worker (``parent``)
once the first work unit is done, each unit's start logged."""


@pytest.mark.parametrize("sig,code,message", [(signal.SIGINT, 130, "interrupted"),
                                              (signal.SIGTERM, 143, "interrupted (signal 15)")])
@pytest.mark.parametrize("to,jobs", [("self", 1), ("parent", 2)])
def test_signals_leave_nothing_behind(tmp_path, sig, code, message, to, jobs):
    """A signal while the evaluation runs ends it at once with one line: no output, no worker left, no unit
    started after it but those already taken. ``parent``: the signal comes to the parent alone while its forked
    workers run (``kill PID``; Ctrl-C signals the whole group); the workers are stopped, not waited for (a worker
    killed while it sent its result once left the parent hanging at exit)."""
    out, log = tmp_path / "o", tmp_path / "units.log"
    out.mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["evaluate", "--quiet", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--rolls", "12",
            "--jobs", str(jobs), "--out", str(out / "r.csv")]  # 120 candidates: 8 units of 16
    p = subprocess.run([sys.executable, "-c", SIGNALLED_RUN, str(int(sig)), to, str(log), *args],
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, timeout=120)
    assert p.returncode == code and p.stderr.strip().splitlines() == [message], p.stderr
    assert _listing(out) == []
    started = log.read_text().split()
    assert "0" in started and len(started) <= 2 * jobs, started  # the first units of each worker, not all 8
    assert subprocess.run(["pgrep", "-f", str(log)], capture_output=True).returncode == 1  # no worker left


@pytest.mark.parametrize("sig,code,message", [(signal.SIGINT, 130, "interrupted"),
                                              (signal.SIGTERM, 143, "interrupted (signal 15)")])
def test_a_signal_while_mag_loads_is_one_line(sig, code, message):
    """The handlers come before the imports (Pinocchio, coal and the rest take about a second): a signal then
    ends the run with the same line and code, no traceback."""
    loading = ("import builtins, os, sys\n"
               "import mag.cli\n"
               "real = builtins.__import__\n"
               "def signalled(name, *args, **kwargs):\n"
               "    if name == 'mag.cli.commands':\n"
               f"        os.kill(os.getpid(), {int(sig)})\n"
               "    return real(name, *args, **kwargs)\n"
               "builtins.__import__ = signalled\n"
               "mag.cli.main(['evaluate', '--quiet'])\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", loading], capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == code and p.stderr.strip().splitlines() == [message] and not p.stdout, p.stderr


def test_the_early_handlers_cover_the_runs_signals():
    """mag.cli names the signals before any import; they are the ones the run's handlers take over."""
    import mag.cli
    from mag._atomic import SIGNALS

    assert mag.cli.EARLY_SIGNALS == SIGNALS == series.WORKER_SIGNALS


def test_the_package_loads_nothing_heavy_before_the_handlers():
    """``import mag.cli`` (the console script's first step) loads neither Pinocchio nor the commands: the early
    handlers of :func:`mag.cli.main` come first."""
    code = ("import sys, mag.cli; "
            "print(sorted(m for m in ('pinocchio', 'mag.cli.commands', 'numpy') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0 and p.stdout.strip() == "[]", p.stderr
    code = ("import mag; assert callable(mag.evaluate) and mag.budget.memory_limit and mag.exceptions.TaskError "
            "and mag.coop.evaluate_scene and mag.inputs.pose; import mag.evaluate; assert callable(mag.evaluate)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})  # the submodules after a plain import, as before
    assert p.returncode == 0, p.stderr


def _worker_signal_handlers(unit: tuple[int, int]) -> tuple[bool, ...]:
    """Stands in for a work unit in a forked worker: which signals have their default handler there."""
    return tuple(signal.getsignal(getattr(signal, name)) is signal.SIG_DFL for name in series.WORKER_SIGNALS)


def test_forked_workers_get_default_signal_handlers(monkeypatch):
    """`--jobs` workers are forked after guard.run installed its handlers: they must not inherit them
    (a worker would raise the parent's Interrupted instead of ending on Ctrl-C or SIGTERM)."""
    from types import SimpleNamespace

    from mag._atomic import install_signal_cleanup

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)}
    monkeypatch.setattr(series, "_unit_in_worker", _worker_signal_handlers)
    try:
        install_signal_cleanup()
        assert signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
        parts = series.run_units(SimpleNamespace(candidates=[0, 1]), [(0, 1), (1, 2)], jobs=2, progress=None)
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    assert parts == [(True,) * len(series.WORKER_SIGNALS)] * 2


def test_parquet_without_its_extra_is_refused_before_any_work(tmp_path, monkeypatch):
    """--out r.parquet without pandas/pyarrow: a usage error (exit 2) naming the extra, before the ranking
    is computed (nothing printed, nothing written)."""
    import sys

    from conftest import error_line, run_cli

    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as if the extra were not installed
    out = tmp_path / "r.parquet"
    result = run_cli("evaluate", "--object", "rectangle", "--out", str(out), "--quiet")
    assert result.exit_code == 2
    assert "pip install -e '.[pandas]' in mag's folder" in error_line(result) and "rank" not in result.output
    assert not out.exists() and not list(tmp_path.iterdir())


def test_special_out_with_several_objects_names_the_given_path(tmp_path):
    """With the three paper objects, --out on a device or a directory is refused naming that path, not the
    per-object names derived from it (/dev/full_l_shape), and nothing is written next to it."""
    from conftest import error_line, run_cli

    result = run_cli("evaluate", "--out", "/dev/full", "--quiet")
    assert result.exit_code == 2
    assert error_line(result).startswith("error: /dev/full: is a device")
    result = run_cli("evaluate", "--out", str(tmp_path), "--quiet")
    assert result.exit_code == 2
    assert error_line(result).startswith(f"error: {tmp_path}: is a directory")
    assert not list(tmp_path.parent.glob(f"{tmp_path.name}_*"))
