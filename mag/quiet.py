"""Silence third-party C/C++ code writing to the process's standard error (file descriptor 2)."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator


class Captured:
    """What was written to fd 2 inside :func:`quiet_stderr` (available once the block exits)."""

    def __init__(self) -> None:
        """Empty until the block exits."""
        self._text = ""

    def text(self) -> str:
        """The captured bytes, decoded leniently."""
        return self._text


@contextlib.contextmanager
def quiet_stderr() -> Iterator[Captured]:
    """Redirect file descriptor 2 to a temporary file for the block (urdfdom prints ``Error: ...`` there).

    Python's ``sys.stderr`` is flushed first; the captured text is kept in the returned object so the
    caller can fold it into a one-line error.
    """
    captured = Captured()
    try:
        sys.stderr.flush()
    except (AttributeError, ValueError, OSError):
        pass
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (embedded interpreters): nothing to silence
        yield captured
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured._text = sink.read(65536).decode("utf-8", "replace")
