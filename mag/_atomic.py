"""Write output files atomically: to a temporary file beside the target, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

from mag.exceptions import UsageError


@contextlib.contextmanager
def atomic_text(path: str | Path, newline: str = "") -> Iterator[TextIO]:
    """Open a temporary text file next to ``path``; on success rename it to ``path``, else remove it."""
    path = Path(path)
    if not path.parent.exists():
        raise UsageError(f"directory {str(path.parent)!r} does not exist; expected an existing directory",
                         source=path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline=newline, encoding="utf-8") as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file beside it and a rename (all or nothing)."""
    path = Path(path)
    if not path.parent.exists():
        raise UsageError(f"directory {str(path.parent)!r} does not exist; expected an existing directory",
                         source=path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)  # no fsync: the rename is atomic against a killed process, which is what resume
            # relies on; a file cut short by a power loss fails to read and its job is run again
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
