"""File-system errors of the outputs, end to end through the real `mag` CLI on real file systems.

ENOSPC and EROFS on a small tmpfs mounted in a private mount namespace (``unshare``: as root a mount
namespace, otherwise a user namespace too), EACCES as a non-root user (``setpriv`` when run as root),
EISDIR and ENOTDIR on the test's own directory, and a commit that fails half way. Each one must be a
single line on stderr, exit 1 or 2, no temporary file, and the previous outputs byte-identical.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from conftest import ROOT

from mag._atomic import atomic_text, transaction
from mag.exceptions import OutputError, UsageError

RECT = str(ROOT / "objects" / "rectangle.yaml")
TASK = ROOT / "tasks" / "paper_line.yaml"
SANDBOX = Path(__file__).with_name("fs_sandbox.py")
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096
NOBODY = ["--reuid=65534", "--regid=65534", "--clear-groups"]


def _mag(*args: str) -> list[str]:
    return [sys.executable, "-m", "mag.cli", *args]


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _namespaces() -> list[list[str]] | str:
    """The ``unshare`` prefixes that may give a private mount namespace (best first), or why there is none."""
    unshare = shutil.which("unshare")
    if unshare is None:
        return "unshare (util-linux) is not installed"
    user = [unshare, "--user", "--map-root-user", "--mount", "--propagation", "private"]
    return [[unshare, "--mount", "--propagation", "private"], user] if os.geteuid() == 0 else [user]


Mounted = Callable[[list[dict], list[str]], dict]


def _runner(prefix: list[str], work: Path) -> Mounted:
    def run(mounts: list[dict], cmd: list[str]) -> dict:
        spec = json.dumps({"mounts": mounts, "cmd": cmd})
        r = subprocess.run([*prefix, sys.executable, str(SANDBOX), spec], capture_output=True, text=True,
                           env=ENV, cwd=work, timeout=180)
        if r.returncode != 0:
            raise RuntimeError(f"fs_sandbox failed: {r.stderr.strip()[-500:]}")
        return json.loads(r.stdout)

    return run


@pytest.fixture(scope="module")
def tmpfs() -> Iterator[Mounted]:
    """Run a command with tmpfs mounts (see tests/fs_sandbox.py); skip when no namespace can mount one."""
    prefixes = _namespaces()
    if isinstance(prefixes, str):
        pytest.skip(prefixes)
    work = Path(tempfile.mkdtemp(prefix="mag-fs-"))
    why: list[str] = []
    try:
        for prefix in prefixes:
            run = _runner(prefix, work)
            try:
                probe = run([{"dir": str(work / "probe"), "size": f"{PAGE}"}], [sys.executable, "-c", "import mag"])
            except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
                why.append(f"{' '.join(prefix[1:])}: {exc}")
                continue
            if probe["rc"] != 0:
                why.append(f"{' '.join(prefix[1:])}: mag cannot be imported: {probe['stderr'].strip()[-300:]}")
                continue
            yield run
            return
        pytest.skip(f"cannot mount a tmpfs in a private mount namespace here ({'; '.join(why)})")
    finally:
        shutil.rmtree(work, ignore_errors=True)


OLD = {"r.csv": "old results\n", "t.csv": "old trace\n"}


def test_enospc_on_the_second_output_replaces_neither(tmpfs, tmp_path, task11, few):
    """A 4-page tmpfs holding the old results and trace: the new results fit, the new trace does not."""
    m = str(tmp_path / "m")
    run = _mag("evaluate", "--quiet", "--object", RECT, "--task", task11, "--candidates", few,
               "--out", f"{m}/r.csv", "--trace", f"{m}/t.csv")
    roomy = tmpfs([{"dir": m, "size": "1m", "files": OLD}], run)  # control: the same run with room
    assert roomy["rc"] == 0, roomy["stderr"]
    assert sorted(roomy["files"][m]) == ["r.csv", "t.csv"] and roomy["files"][m]["r.csv"].startswith("id,rx,ry")
    new_r, new_t = (len(roomy["files"][m][n].encode()) for n in ("r.csv", "t.csv"))
    if not (new_r <= PAGE < new_t - PAGE):
        pytest.skip(f"page size {PAGE}: results {new_r} B, trace {new_t} B do not split across 2 free pages")

    full = tmpfs([{"dir": m, "size": f"{4 * PAGE}", "files": OLD}], run)
    assert full["rc"] == 1 and "Traceback" not in full["stderr"]
    assert _lines(full["stderr"]) == [f"error: {m}/t.csv: no space left on device; expected free space for the output"]
    assert full["files"][m] == OLD  # neither output replaced, no temporary file left


def test_enospc_through_the_api_is_an_output_error(tmpfs, tmp_path, few):
    """`Evaluation.write` on a full file system raises OutputError (a MagError, not OSError) naming the file."""
    m = str(tmp_path / "m")
    code = f"""
import mag
from mag.exceptions import MagError
ev = mag.evaluate(mag.load_robot({str(ROOT / 'robots' / 'planar_3r.urdf')!r}), mag.load_object({RECT!r}),
                  mag.load_task({str(TASK)!r}), candidates=mag.read_candidates_csv({few!r}))
try:
    ev.write({m + '/r.csv'!r})
except MagError as exc:
    print(type(exc).__name__, isinstance(exc, OSError), exc, sep="|")
"""
    res = tmpfs([{"dir": m, "size": f"{PAGE}", "files": {"r.csv": "old\n"}}], [sys.executable, "-c", code])
    assert res["rc"] == 0, res["stderr"]
    assert res["stdout"].strip() == (f"OutputError|False|{m}/r.csv: no space left on device; expected free space "
                                     "for the output")
    assert res["files"][m] == {"r.csv": "old\n"}


def test_read_only_file_system(tmpfs, tmp_path, task11, few):
    """--out on a writable tmpfs, --trace on a read-only one: a usage error before any work, both untouched."""
    a, b = str(tmp_path / "a"), str(tmp_path / "b")
    res = tmpfs([{"dir": a, "size": "1m", "files": {"r.csv": OLD["r.csv"]}},
                 {"dir": b, "size": "1m", "files": {"t.csv": OLD["t.csv"]}, "ro": True}],
                _mag("evaluate", "--quiet", "--object", RECT, "--task", task11, "--candidates", few,
                     "--out", f"{a}/r.csv", "--trace", f"{b}/t.csv"))
    assert res["rc"] == 2 and "Traceback" not in res["stderr"]
    assert _lines(res["stderr"]) == [f"error: {b}/t.csv: directory {b!r}: read-only file system; expected a "
                                     "writable directory"]
    assert res["files"] == {a: {"r.csv": OLD["r.csv"]}, b: {"t.csv": OLD["t.csv"]}}


def test_read_only_file_system_through_the_api(tmpfs, tmp_path):
    """The API's writers refuse a read-only file system with a UsageError naming the file."""
    m = str(tmp_path / "m")
    code = f"""
from mag._atomic import atomic_bytes
from mag.exceptions import MagError
try:
    atomic_bytes({m + '/x.bin'!r}, b"data")
except MagError as exc:
    print(type(exc).__name__, exc, sep="|")
"""
    res = tmpfs([{"dir": m, "size": "64k", "ro": True}], [sys.executable, "-c", code])
    assert res["stdout"].strip() == (f"UsageError|{m}/x.bin: directory {m!r}: read-only file system; expected a "
                                     "writable directory")
    assert res["files"][m] == {}


@pytest.mark.parametrize("case", ["EISDIR", "ENOTDIR"])
def test_second_output_a_directory_or_under_a_file(tmp_path, task11, few, case):
    """Through the real CLI: --trace an existing directory (EISDIR) or under a regular file (ENOTDIR)."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "r.csv").write_text(OLD["r.csv"])
    if case == "EISDIR":
        trace = out / "t.csv"
        trace.mkdir()
        expected = f"error: {trace}: is a directory; expected a regular file path (or - for standard output)"
    else:
        (out / "f").write_text("file\n")
        trace = out / "f" / "t.csv"
        expected = f"error: --trace: {str(out / 'f')!r} is not a directory; expected a path inside a directory"
    r = subprocess.run(_mag("evaluate", "--quiet", "--object", RECT, "--task", task11, "--candidates", few,
                            "--out", str(out / "r.csv"), "--trace", str(trace)),
                       capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert _lines(r.stderr) == [expected]
    assert (out / "r.csv").read_text() == OLD["r.csv"]
    assert sorted(p.name for p in out.iterdir()) == (["r.csv", "t.csv"] if case == "EISDIR" else ["f", "r.csv"])


@pytest.mark.parametrize("existed", [True, False])
def test_a_commit_that_fails_half_way_restores_the_first_output(tmp_path, existed):
    """The second target turns into a directory after its file was staged (another process): the rename
    fails with EISDIR at commit, after the first output was renamed; the first output must come back."""
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    if existed:
        a.write_text("old a\n")
    with pytest.raises(OutputError) as info, transaction():
        with atomic_text(a) as fh:
            fh.write("new a\n")
        with atomic_text(b) as fh:
            fh.write("new b\n")
        b.mkdir()
        (b / "inside").write_text("x")
    assert str(info.value) == f"{b}: is a directory; expected a file path"
    assert sorted(p.name for p in tmp_path.iterdir()) == (["a.csv", "b.csv"] if existed else ["b.csv"])
    if existed:
        assert a.read_text() == "old a\n"


def test_a_commit_of_several_outputs_keeps_no_backup(tmp_path):
    """The previous contents kept during a commit are removed once it succeeds."""
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("old a\n")
    b.write_text("old b\n")
    with transaction():
        for p in (a, b):
            with atomic_text(p) as fh:
                fh.write(f"new {p.stem}\n")
    assert (a.read_text(), b.read_text()) == ("new a\n", "new b\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv"]
    assert os.stat(a).st_nlink == 1 and os.stat(b).st_nlink == 1


def test_api_writers_raise_mag_errors_naming_the_path(tmp_path, task11, few):
    """A directory, a path under a file and a device given to the writers: UsageError, never OSError."""
    import mag

    ev = mag.evaluate(mag.load_robot(ROOT / "robots" / "planar_3r.urdf"), RECT, task11,
                      candidates=mag.read_candidates_csv(few))
    (tmp_path / "f").write_text("x")

    def text(path: Path) -> None:
        with atomic_text(path) as fh:
            fh.write("x")

    for write in (ev.write, ev.trace_to_csv, text):
        for path, needle in [(tmp_path, "is a directory"), (tmp_path / "f" / "x.csv", "is not a directory"),
                             (Path("/dev/full"), "is a device")]:
            with pytest.raises(UsageError) as info:
                write(path)
            assert str(info.value).startswith(f"{path}: ") and needle in str(info.value)
            assert not isinstance(info.value, OSError)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "fast.yaml", "few.csv"]


# ------------------------------------------------------------------ as a non-root user


@pytest.fixture(scope="module")
def as_user() -> Iterator[tuple[list[str], int | None]]:
    """The command prefix that runs `mag` as a non-root user, and the uid to give its directories."""
    if os.geteuid() != 0:
        yield [], None
        return
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: permissions are not enforced for root")
    prefix = [setpriv, *NOBODY]
    probe = subprocess.run([*prefix, sys.executable, "-c", "import mag"], capture_output=True, text=True, env=ENV,
                           cwd="/")
    if probe.returncode != 0:
        pytest.skip(f"user nobody cannot import mag here: {probe.stderr.strip()[-300:]}")
    yield prefix, 65534


@pytest.mark.parametrize("case", ["symlink", "fifo", "read-only dir", "symlink into a read-only dir",
                                  "dangling symlink"])
def test_out_as_a_non_root_user(as_user, task11, few, case):
    """`--out` on a symlink (its file is written), a FIFO and a read-only directory (usage errors, nothing
    touched) as a non-root user, through the real CLI."""
    prefix, uid = as_user
    base = Path(tempfile.mkdtemp(prefix="mag-user-"))  # pytest's tmp_path is under a 0700 directory
    w, ro = base / "w", base / "ro"
    try:
        os.chmod(base, 0o755)
        for f in (task11, few):
            shutil.copy(f, base)
        w.mkdir()
        ro.mkdir()
        if uid is not None:
            os.chown(w, uid, uid)
        ro.chmod(0o555)
        real = w / "real.csv"
        real.write_text("old\n")
        out = w / "out.csv"
        if case == "symlink":
            out.symlink_to(real)
        elif case == "fifo":
            os.mkfifo(out)
        elif case == "read-only dir":
            out = ro / "out.csv"
        elif case == "symlink into a read-only dir":
            out.symlink_to(ro / "x.csv")
        else:
            out.symlink_to(w / "new.csv")
        r = subprocess.run([*prefix, *_mag("evaluate", "--quiet", "--object", RECT, "--task", str(base / "fast.yaml"),
                                           "--candidates", str(base / "few.csv"), "--out", str(out))],
                           capture_output=True, text=True, env=ENV, cwd="/", timeout=120)
        assert "Traceback" not in r.stderr
        if case in ("symlink", "dangling symlink"):
            assert r.returncode == 0, r.stderr
            written = real if case == "symlink" else w / "new.csv"
            assert out.is_symlink() and written.read_text().startswith("id,rx,ry")
            assert sorted(p.name for p in w.iterdir()) == sorted({"out.csv", "real.csv", written.name})
            return
        assert r.returncode == 2
        if case == "fifo":
            assert _lines(r.stderr) == [f"error: {out}: is a FIFO; expected a regular file path (or - for standard "
                                        "output)"]
            assert stat.S_ISFIFO(os.lstat(out).st_mode)
        else:
            assert _lines(r.stderr) == [f"error: {out}: directory {str(ro)!r}: permission denied; expected a writable "
                                        "directory"]
        assert real.read_text() == "old\n" and sorted(p.name for p in ro.iterdir()) == []
        assert sorted(p.name for p in w.iterdir()) == (["real.csv"] if case == "read-only dir" else
                                                       ["out.csv", "real.csv"])
    finally:
        if ro.exists():
            ro.chmod(0o755)
        shutil.rmtree(base, ignore_errors=True)


def test_standard_output_on_a_full_device(tmp_path, task11, few):
    """`--out -` with standard output on /dev/full (ENOSPC on every write): one line naming standard output."""
    if not os.path.exists("/dev/full"):
        pytest.skip("/dev/full absent")
    with open("/dev/full", "w") as full:
        r = subprocess.run(_mag("evaluate", "--quiet", "--object", RECT, "--task", task11, "--candidates", few,
                                "--out", "-"), stdout=full, stderr=subprocess.PIPE, text=True, env=ENV, timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert _lines(r.stderr)[-1] == "error: standard output: no space left on device; expected free space for the output"
    assert not any(ln.startswith(("error", "Exception")) for ln in _lines(r.stderr)[:-1])  # the ranking, then one error


def test_another_users_file_in_a_sticky_directory(as_user, task11, few):
    """In a sticky directory (like /tmp) nobody may not replace root's file (rename gives EPERM): a usage
    error before any work, and nobody's own previous output is left as it was."""
    prefix, uid = as_user
    if uid is None:
        pytest.skip("needs a file owned by another user: run as root (with setpriv)")
    base = Path(tempfile.mkdtemp(prefix="mag-sticky-"))
    try:
        os.chmod(base, 0o755)
        for f in (task11, few):
            shutil.copy(f, base)
        s = base / "s"
        s.mkdir()
        s.chmod(0o1777)
        (s / "r.csv").write_text(OLD["r.csv"])
        os.chown(s / "r.csv", uid, uid)
        (s / "t.csv").write_text(OLD["t.csv"])  # root's
        r = subprocess.run([*prefix, *_mag("evaluate", "--quiet", "--object", RECT, "--task", str(base / "fast.yaml"),
                                           "--candidates", str(base / "few.csv"), "--out", str(s / "r.csv"),
                                           "--trace", str(s / "t.csv"))],
                           capture_output=True, text=True, env=ENV, cwd="/", timeout=120)
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert _lines(r.stderr) == [f"error: {s / 't.csv'}: belongs to another user in the sticky directory "
                                    f"{str(s)!r}; expected a file of yours or a new name"]
        assert {p.name: p.read_text() for p in s.iterdir()} == OLD
    finally:
        shutil.rmtree(base, ignore_errors=True)
