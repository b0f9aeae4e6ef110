"""Write output files atomically: to a temporary file beside the target, then rename.

Targets are regular files only (a symlink is followed to the file it names); ``-`` is standard
output. Files get the permissions of the umask (``0666 & ~umask``), like any file a shell creates.
Inside :func:`transaction` the renames are held back until the whole block succeeds, so that all
outputs of a run are committed together or not at all. Temporary files are removed on any error,
on ``KeyboardInterrupt``, on the signals :func:`install_signal_cleanup` catches, and at exit; a run
killed outright (SIGKILL) leaves its temporary files behind, and their names say whose they were
(``.NAME.XXXXXXXX.mag<pid>-<host>SUFFIX``), so the next write into that directory removes the ones
of processes of this host that are no longer alive (:func:`clean_stale_temps`).
Worker processes call :func:`die_with_parent` so that none outlives a killed run.
"""

from __future__ import annotations

import atexit
import contextlib
import contextvars
import ctypes
import errno
import hashlib
import io
import os
import re
import secrets
import signal
import socket
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from mag.exceptions import OutputError, UsageError

STDOUT = "-"
"""Output path meaning standard output."""

_LIVE: set[str] = set()
"""Temporary files not yet renamed or removed (cleaned on signals and at exit)."""

_HOST = hashlib.sha256(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8]
"""This host, as the temporary file names carry it (8 hex digits of a hash of the host name)."""
_TEMP_NAME = re.compile(r"^\..+\.[a-z0-9_]{8}\.mag(?P<pid>[0-9]+)-(?P<host>[0-9a-f]{8})(\.[A-Za-z0-9_-]+)?$")
"""A temporary file of :func:`atomic_path`: ``.NAME.XXXXXXXX.mag<pid>-<host>SUFFIX``."""
_CLEANED: set[str] = set()
"""Directories whose stale temporary files this process has already removed."""

_ERRNO_TEXT = {
    errno.EACCES: "permission denied; expected a writable directory",
    errno.EPERM: "operation not permitted; expected a writable directory",
    errno.EROFS: "read-only file system; expected a writable directory",
    errno.ENOSPC: "no space left on device; expected free space for the output",
    errno.EDQUOT: "disk quota exceeded; expected free space for the output",
    errno.EISDIR: "is a directory; expected a file path",
    errno.ENOTDIR: "a parent is not a directory; expected a path inside a directory",
    errno.ENOENT: "directory does not exist; expected an existing directory",
    errno.ENAMETOOLONG: "file name too long; expected a shorter path",
    errno.EFBIG: "file too large for the file system",
}


def os_error(exc: OSError, path: str | Path) -> OutputError:
    """A one-line :class:`OutputError` for a failed write of ``path``."""
    text = _ERRNO_TEXT.get(exc.errno or 0, f"{exc.strerror or exc}; expected a writable regular file")
    return OutputError(text, source=path)


def umask_mode() -> int:
    """``0o666 & ~umask``: the mode a new regular file gets (the umask is read, then restored)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def cleanup_all() -> None:
    """Remove every temporary file still in the making (at exit, and before an interrupted run leaves)."""
    for tmp in list(_LIVE):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        _LIVE.discard(tmp)


atexit.register(cleanup_all)


SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
"""The signals a run answers by cleaning up and reporting the interruption (:func:`install_signal_cleanup`)."""


class Interrupted(BaseException):  # noqa: N818 - mirrors KeyboardInterrupt
    """Raised by the handlers of :func:`install_signal_cleanup` so that every ``finally`` runs."""

    def __init__(self, signum: int) -> None:
        """Record the signal number."""
        super().__init__(signum)
        self.signum = signum


PENDING: list[int] = []
"""Signals the handlers of :func:`install_signal_cleanup` took, in order: the :class:`Interrupted` a handler raises
is lost where the signal lands in a finalizer or a weak-reference callback (Python prints "Exception ignored" and
goes on), so :func:`raise_pending` raises it again at the next safe point."""


def raise_pending() -> None:
    """Raise :class:`Interrupted` for the first signal taken and not yet raised through (see :data:`PENDING`)."""
    if PENDING:
        raise Interrupted(PENDING[0])


_DEFAULT_UNRAISABLE = sys.unraisablehook


def _quiet_interrupted(info: Any) -> None:  # noqa: ANN401 - sys.UnraisableHookArgs
    """``sys.unraisablehook`` of a run: an :class:`Interrupted` Python cannot raise (in a finalizer) prints nothing
    (:func:`raise_pending` raises it again); anything else goes to Python's own hook."""
    if not isinstance(info.exc_value, Interrupted):
        _DEFAULT_UNRAISABLE(info)


def install_signal_cleanup() -> None:
    """Turn SIGINT, SIGTERM, SIGHUP and SIGQUIT into :class:`Interrupted` (temporary files are then removed
    as the stack unwinds, and no library turns Ctrl-C into its own exit). Main thread only; a no-op elsewhere.
    An :class:`Interrupted` Python swallows (raised inside a finalizer) prints nothing: it stays in
    :data:`PENDING` for :func:`raise_pending`."""

    def handler(signum: int, frame: object) -> None:
        PENDING.append(signum)
        raise Interrupted(signum)

    PENDING.clear()  # a run's own signals only (a process may run several, as the tests do)
    sys.unraisablehook = _quiet_interrupted
    for name in SIGNALS:
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        with contextlib.suppress(ValueError, OSError):  # not the main thread
            signal.signal(sig, handler)


@dataclass
class Transaction:
    """Outputs written but not yet renamed into place (see :func:`transaction`)."""

    staged: list[tuple[str, Path]] = field(default_factory=list)
    stdout: list[str] = field(default_factory=list)

    def commit(self) -> None:
        """Rename every staged file into place, then write what goes to standard output (not after a signal
        whose interruption was lost: :func:`raise_pending`).

        With several files, the previous content of each target is kept under a hard link (or moved
        aside) until every rename succeeded: when one fails (the directory turned read-only, the
        target became a directory, ...), the targets already replaced get their previous content back.
        """
        raise_pending()
        several = len(self.staged) > 1
        kept: list[tuple[Path, str | None, bool]] = []  # target, its previous content, replaced
        try:
            for tmp, target in self.staged:
                try:
                    backup = _keep(target) if several else None
                    kept.append((target, backup, False))
                    os.replace(tmp, target)
                except OSError as exc:
                    raise os_error(exc, target) from None
                kept[-1] = (target, backup, True)
                _LIVE.discard(tmp)
        except BaseException:
            _restore(kept)
            raise
        finally:
            for _, backup, _ in kept:
                if backup is not None:
                    with contextlib.suppress(OSError):
                        os.unlink(backup)
            self.rollback()
        _to_stdout(self.stdout)

    def rollback(self) -> None:
        """Remove every staged temporary file."""
        for tmp, _ in self.staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            _LIVE.discard(tmp)
        self.staged.clear()


def _to_stdout(texts: list[str]) -> None:
    """Write ``texts`` to standard output; a full or failing stream is an :class:`OutputError`. A reader that
    closed the pipe (``mag evaluate --out - --trace t.csv | head -1``) ends what is written there: standard
    output goes to the null device from then on, and the run goes on (its files are committed already)."""
    try:
        for text in texts:
            sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        silence_stdout()
    except OSError as exc:
        raise os_error(exc, "standard output") from None


def silence_stdout() -> None:
    """The reader of standard output closed the pipe: the process's standard output (file descriptor 1) goes to
    the null device from now on, so that what is left to print, and the interpreter's last flush, are dropped."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)


def _keep(target: Path) -> str | None:
    """A name beside ``target`` that holds its current content during a commit (None: no such file).

    A hard link when the file system has them, else the file is moved aside (renamed back by
    :func:`_restore`, or replaced right after)."""
    if not os.path.isfile(target):
        return None
    for _ in range(100):
        backup = str(target.with_name(f".{target.name}.{secrets.token_hex(4)}.bak"))
        try:
            os.link(target, backup)
            return backup
        except FileExistsError:
            continue
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EMLINK, errno.ENOSYS):
                raise
        if os.path.lexists(backup):
            continue
        os.rename(target, backup)  # no hard links here: move aside
        return backup
    raise FileExistsError(errno.EEXIST, "no free backup name", str(target))


def _restore(kept: list[tuple[Path, str | None, bool]]) -> None:
    """Give every target touched by a failed commit its previous content back (best effort)."""
    for target, backup, replaced in reversed(kept):
        with contextlib.suppress(OSError):
            if backup is not None:
                os.replace(backup, target)  # a no-op when backup is a hard link of the untouched target
            elif replaced:
                os.unlink(target)  # it did not exist before the commit


_TX: contextvars.ContextVar[Transaction | None] = contextvars.ContextVar("mag_output_tx", default=None)


@contextlib.contextmanager
def transaction() -> Iterator[Transaction]:
    """All outputs written inside the block are committed together when it succeeds, or not at all."""
    outer = _TX.get()
    if outer is not None:  # nested: the outer block commits
        yield outer
        return
    tx = Transaction()
    token = _TX.set(tx)
    try:
        yield tx
    except BaseException:
        tx.rollback()
        raise
    finally:
        _TX.reset(token)
    tx.commit()


def regular_target(path: str | Path) -> Path:
    """The file to write for ``path``: a symlink is followed; raise :class:`UsageError` unless it is a
    regular file (or does not exist yet) in an existing, writable directory."""
    path = Path(path)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    for p in (os.path.abspath(path), os.path.realpath(path)):
        if p.startswith(("/dev/", "/proc/")) or p in ("/dev", "/proc"):
            raise UsageError(f"is a device or process file ({p}); expected a regular file path (or - for standard "
                             "output)", source=path)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise UsageError(_ERRNO_TEXT.get(exc.errno or 0, str(exc.strerror)), source=path) from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        what = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise UsageError(f"is {what}; expected a regular file path (or - for standard output)", source=path)
    parent = target.parent
    if st is not None and _foreign_in_sticky(parent, st):
        raise UsageError(f"belongs to another user in the sticky directory {str(parent)!r}; expected a file of "
                         "yours or a new name", source=path)
    if not parent.exists():
        raise UsageError(f"directory {str(parent)!r} does not exist; expected an existing directory", source=path)
    if not parent.is_dir():
        raise UsageError(f"{str(parent)!r} is not a directory; expected a path inside a directory", source=path)
    if not os.access(parent, os.W_OK | os.X_OK):
        reason = "read-only file system" if _read_only_fs(parent) else "permission denied"
        raise UsageError(f"directory {str(parent)!r}: {reason}; expected a writable directory", source=path)
    return target


def _foreign_in_sticky(directory: Path, st: os.stat_result) -> bool:
    """True when replacing the file ``st`` in ``directory`` would fail with EPERM: the directory is sticky
    (like /tmp) and neither the file nor the directory is ours (root may replace anything)."""
    euid = os.geteuid()
    if euid == 0 or st.st_uid == euid:
        return False
    try:
        d = os.stat(directory)
    except OSError:
        return False
    return bool(d.st_mode & stat.S_ISVTX) and d.st_uid != euid


def _read_only_fs(directory: Path) -> bool:
    try:
        return bool(os.statvfs(directory).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False


def pid_alive(pid: int) -> bool:
    """True when process ``pid`` of this host exists and is not a zombie (another user's counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            state = fh.read().rsplit(b")", 1)[-1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in (b"Z", b"X")


def clean_stale_temps(directory: str | Path, *, force: bool = False) -> list[str]:
    """Remove the temporary files that runs of this host left in ``directory`` when they were killed.

    A file is removed when its name (``.NAME.XXXXXXXX.mag<pid>-<host>SUFFIX``) names this host and a
    process that is no longer alive; files of live processes, of other hosts (a shared folder) and
    every other name are left alone. Done once per directory and process unless ``force``.

    Returns:
        The paths removed.
    """
    key = os.path.abspath(directory)
    if key in _CLEANED and not force:
        return []
    _CLEANED.add(key)
    removed: list[str] = []
    try:
        entries = list(os.scandir(key))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_NAME.match(entry.name)
        if m is None or m["host"] != _HOST or int(m["pid"]) == os.getpid() or pid_alive(int(m["pid"])):
            continue
        with contextlib.suppress(OSError):
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(entry.path)
    return removed


PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal the kernel sends this process when its parent dies (Linux)."""


def die_with_parent(parent_pid: int, *, pdeathsig: bool = True) -> None:
    """Make this worker process end when ``parent_pid`` (the process that started it) dies.

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``); elsewhere
    (or with ``pdeathsig=False``) a daemon thread checks the parent every 0.5 s. A parent already gone
    ends the worker at once.
    """
    armed = False
    if pdeathsig and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent_pid:
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent_pid,), name="mag-parent-watch", daemon=True).start()


def stop_pool(pool: Executor) -> None:
    """Shut a process pool down now: kill its workers (the running jobs' results are dropped, the queued jobs
    fail with the pool) instead of waiting for them: an interrupted run ends at once, workers included. The
    caller must not have cancelled the futures (Python 3.11's pool thread then raises setting their error)."""
    procs = list(getattr(pool, "_processes", None) or {})  # ProcessPoolExecutor has no public kill on 3.11
    results = getattr(pool, "_result_queue", None)
    pool.shutdown(wait=False)  # the queued jobs fail with the pool: cancelled, the pool's thread would trip on them
    for pid in procs:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, getattr(signal, "SIGKILL", signal.SIGTERM))  # Windows has no SIGKILL
    # A worker killed while it sent a result leaves the pool's thread waiting for the rest of the message, and
    # this process's exit waits for that thread: with this process's copy of the pipe's write end closed (the
    # workers' died with them), the wait ends at the end of the file.
    writer = getattr(results, "_writer", None)
    if writer is not None:
        with contextlib.suppress(OSError):
            writer.close()


def _watch_parent(parent_pid: int) -> None:
    """Exit the process (no cleanup: a worker writes no files) once its parent is gone."""
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os._exit(1)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[str]:
    """A temporary file name next to ``path`` to write to; renamed to ``path`` on success (or staged in
    the current :func:`transaction`), removed on failure."""
    target = regular_target(path)
    clean_stale_temps(target.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".mag{os.getpid()}-{_HOST}{suffix}",
                                   dir=target.parent)
    except OSError as exc:
        raise os_error(exc, path) from None
    _LIVE.add(tmp)
    try:
        try:
            os.fchmod(fd, umask_mode())
        finally:
            os.close(fd)
        try:
            yield tmp
        except OSError as exc:
            raise os_error(exc, path) from None
        tx = _TX.get()
        if tx is not None:
            tx.staged.append((tmp, target))
            return
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise os_error(exc, path) from None
        _LIVE.discard(tmp)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        _LIVE.discard(tmp)
        raise


@contextlib.contextmanager
def atomic_text(path: str | Path, newline: str = "") -> Iterator[TextIO]:
    """Open a temporary text file next to ``path`` (UTF-8); on success rename it to ``path``, else remove it.

    ``-`` writes to standard output (held back until the current :func:`transaction` commits).
    """
    if str(path) == STDOUT:
        buf = io.StringIO(newline=newline)
        yield buf
        tx = _TX.get()
        if tx is not None:
            tx.stdout.append(buf.getvalue())
        else:
            _to_stdout([buf.getvalue()])
        return
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline=newline, encoding="utf-8") as fh:
            yield fh


def atomic_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`): all or nothing, umask permissions."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
