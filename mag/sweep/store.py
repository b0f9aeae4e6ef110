"""What a sweep keeps in its directory, and how it is checked: the lock, the journal, the index, checksums.

- ``DIR/.sweep.lock``: held (``flock``) by the one ``mag sweep`` running on ``DIR``; the kernel releases it
  when that process dies, so a second sweep on ``DIR`` is refused and a dead one's lock is free.
- ``DIR/.sweep-journal.jsonl``: one JSON line per finished job (its index row with the result file's
  SHA-256), appended before the result file is renamed into place, so that every result file has its
  checksum on disk; folded into the index at the end of a run (and read by ``--summary`` before that).
- ``DIR/sweep.parquet``: the index, written when the jobs start (finished rows from before, the rest
  pending) and when they end; never once per job.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mag._atomic import atomic_bytes, os_error
from mag.exceptions import InputFileError, UsageError
from mag.sweep.job import KEY_COLUMNS

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock
    fcntl = None  # type: ignore[assignment]

INDEX_NAME = "sweep.parquet"
RESULTS_DIR = "results"
LOCK_NAME = ".sweep.lock"
JOURNAL_NAME = ".sweep-journal.jsonl"
INDEX_COLUMNS = (*KEY_COLUMNS, "status", "this_run", "attempted", "best_id", "best_branch", "best_rx", "best_ry",
                 "best_rz", "MAG", "C", "D", "R", "pairs", "feasible_pairs", "wall_time_s", "error", "result",
                 "sha256")
"""Index columns. status: done, failed or pending; this_run: ran, skipped or pending; sha256: of the result file."""
_OWN_TEMP = re.compile(r"^\.(sweep\.parquet|[0-9a-f]{16}\.parquet)\..+\.(tmp|bak)$")
"""Temporary files of the sweep's own writes (``mag._atomic`` names), in ``DIR`` and ``DIR/results``."""


def sha256_file(path: Path) -> str | None:
    """SHA-256 (hex) of a file's bytes; None when it cannot be read."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def verified(out: Path, row: dict[str, Any], readable_without_checksum: bool = False) -> bool:
    """True when ``row``'s result file is on disk with the checksum the row records.

    Args:
        out: The sweep directory. row: An index or journal row.
        readable_without_checksum: For rows written before checksums were kept: accept a file that
            Parquet reads whole (used by ``--summary`` only; a resumed sweep runs such jobs again).
    """
    name = row.get("result") or ""
    if not name:
        return False
    path = out / name
    if row.get("sha256"):
        return sha256_file(path) == row["sha256"]
    if not readable_without_checksum:
        return False
    import pyarrow.parquet as pq

    try:
        pq.read_table(path)
    except (OSError, ValueError):
        return False
    return True


_HELD: set[str] = set()
"""Sweep directories locked by this process (POSIX locks do not exclude the process itself)."""


def _busy(out: Path, pid: str) -> UsageError:
    return UsageError(f"another mag sweep (pid {pid}) is running on this directory; expected one sweep per "
                      "directory (wait for it to end, or use another DIR)", source=out)


@contextlib.contextmanager
def sweep_lock(out: Path) -> Iterator[None]:
    """Hold ``DIR/.sweep.lock`` for the block; raise :class:`UsageError` when another live sweep holds it.

    A POSIX record lock (``lockf``): the kernel drops it when the process dies, and forked workers do
    not inherit it (a ``flock`` would stay held by them)."""
    path = out / LOCK_NAME
    key = os.path.realpath(out)
    if key in _HELD:  # checked before opening: closing any descriptor of the file would drop this process's lock
        raise _busy(out, str(os.getpid()))
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
    except OSError as exc:
        raise os_error(exc, path) from None
    try:
        try:
            if fcntl is not None:
                fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise os_error(exc, path) from None
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "?"
            raise _busy(out, holder) from None
        _HELD.add(key)
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
            yield
        finally:
            _HELD.discard(key)
    finally:
        os.close(fd)


def clean_own_temps(out: Path) -> None:
    """Remove the temporary files that killed runs of this sweep left (the lock says none is alive)."""
    for folder in (out, out / RESULTS_DIR):
        with contextlib.suppress(OSError):
            for entry in os.scandir(folder):
                if _OWN_TEMP.match(entry.name) and entry.is_file(follow_symlinks=False):
                    with contextlib.suppress(OSError):
                        os.unlink(entry.path)


def read_index(path: Path, strict: bool) -> list[dict[str, Any]] | None:
    """The index rows (None when there is no index; a damaged one: None, or an :class:`InputFileError` when
    ``strict``)."""
    import pyarrow.parquet as pq

    if not path.is_file():
        return None
    try:
        rows = pq.read_table(path).to_pylist()
        missing = [c for c in ("job_id", "status", "result") if rows and c not in rows[0]]
        if missing:
            raise ValueError(f"no column {missing[0]!r}")
    except (OSError, ValueError) as exc:
        if not strict:
            return None
        detail = " ".join(str(exc).split())[:200]
        raise InputFileError(f"cannot read the sweep index ({detail}); expected a sweep.parquet written by "
                             "`mag sweep` (run the sweep again to rebuild it)", source=path) from None
    return rows


def read_journal(out: Path) -> list[dict[str, Any]]:
    """The journal's rows, in order; a line cut short by a kill (or otherwise unreadable) is left out."""
    try:
        data = (out / JOURNAL_NAME).read_bytes()
    except OSError:
        return []
    rows = []
    for line in data.splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and isinstance(row.get("job_id"), str):
            rows.append(row)
    return rows


def known_rows(out: Path, strict: bool = False) -> tuple[list[dict[str, Any]] | None, dict[str, dict[str, Any]]]:
    """The index rows, and job id -> its latest row (the index, then the journal's later entries)."""
    rows = read_index(out / INDEX_NAME, strict)
    latest = {r["job_id"]: r for r in rows or []}
    for r in read_journal(out):
        latest[r["job_id"]] = r
    return rows, latest


class Journal:
    """The append-only log of finished jobs (one JSON line each, written with a single ``write``)."""

    def __init__(self, out: Path) -> None:
        """Start an empty journal (what an earlier one held is in the index written just before)."""
        self.path = out / JOURNAL_NAME
        try:
            self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o666)
        except OSError as exc:
            raise os_error(exc, self.path) from None

    def append(self, row: dict[str, Any]) -> None:
        """Record one finished job."""
        line = (json.dumps(row, sort_keys=True, default=str) + "\n").encode("utf-8")
        try:
            os.write(self.fd, line)
        except OSError as exc:
            raise os_error(exc, self.path) from None

    def close(self, folded: bool) -> None:
        """Close; remove the file once its rows are ``folded`` into the index."""
        os.close(self.fd)
        if folded:
            with contextlib.suppress(OSError):
                os.unlink(self.path)


def write_index(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write the index Parquet (atomic)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    types = {"best_id": pa.int64(), "pairs": pa.int64(), "feasible_pairs": pa.int64(), "attempted": pa.bool_(),
             "best_branch": pa.string(), "error": pa.string(), "result": pa.string()}
    floats = {"best_rx", "best_ry", "best_rz", "MAG", "C", "D", "R", "wall_time_s"}
    schema = pa.schema([(c, pa.float64() if c in floats else types.get(c, pa.string())) for c in INDEX_COLUMNS])
    table = pa.table({c: [r.get(c) for r in rows] for c in INDEX_COLUMNS}, schema=schema)
    buf = io.BytesIO()
    pq.write_table(table, buf)
    atomic_bytes(path, buf.getvalue())
