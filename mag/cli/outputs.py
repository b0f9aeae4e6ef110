"""Output safety of the command line: check every output path before any work.

A usage error (exit 2) for a device, FIFO, socket or directory given as an output file, a missing
or read-only directory, an output equal to an input or to another output, or ``-`` (standard
output) used twice. Writing itself is :mod:`mag._atomic` (atomic, umask permissions, all outputs of
a run committed together).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import overload

from mag._atomic import STDOUT, regular_target
from mag.exceptions import UsageError


def _identity(path: Path) -> tuple[str, tuple[int, int] | None]:
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
        return real, (st.st_dev, st.st_ino)
    except OSError:
        return real, None


@overload
def derived(path: Path, name: str, several: bool) -> Path: ...
@overload
def derived(path: None, name: str, several: bool) -> None: ...
def derived(path: Path | None, name: str, several: bool) -> Path | None:
    """``<stem>_<name><suffix>`` when one option writes one file per object; ``-`` stays ``-``."""
    if path is None or not several or str(path) == STDOUT:
        return path
    safe = "".join("_" if c in "/\\\x00" else c for c in name) or "object"
    return path.with_name(f"{path.stem}_{safe}{path.suffix}")


PARQUET_SUFFIXES = (".parquet", ".pq")
"""Output suffixes written as Parquet (they need the ``mag[pandas]`` extra)."""


def _require_parquet(path: Path, option: str) -> None:
    """Raise :class:`UsageError` before any work when a Parquet output cannot be written (extra missing)."""
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError:
        raise UsageError(f"{str(path)!r}: Parquet output needs pandas and pyarrow; expected "
                         "`pip install -e '.[pandas]' in mag's folder` or a .csv or .json path", field=option) from None


def check_outputs(outputs: Mapping[str, Iterable[Path | None]], inputs: Iterable[str | Path | None]) -> bool:
    """Raise :class:`UsageError` unless every output can be written safely; True when one is ``-``.

    Args:
        outputs: Option name (``--out``) -> the files it writes (None: not given).
        inputs: Every file the run reads (robots, sidecars, objects, tasks, candidates, scenes).
    """
    ins: dict[object, Path] = {}
    for p in inputs:
        if p is None or str(p) == STDOUT:
            continue
        real, ident = _identity(Path(p))
        ins[real] = Path(p)
        if ident is not None:
            ins[ident] = Path(p)
    seen: dict[object, str] = {}
    stdout_by: str | None = None
    for option, paths in outputs.items():
        for p in paths:
            if p is None:
                continue
            if str(p) == STDOUT:
                if stdout_by is not None:
                    raise UsageError(f"standard output is already written by {stdout_by}; expected - for one "
                                     "output only", field=option)
                stdout_by = option
                continue
            if Path(p).suffix.lower() in PARQUET_SUFFIXES:
                _require_parquet(p, option)
            target = regular_target(p)
            real, ident = _identity(target)
            for key in (real, ident):
                if key is None:
                    continue
                if key in ins:
                    raise UsageError(f"{str(p)!r} is the input file {str(ins[key])!r}; expected a different output "
                                     "path", field=option)
                if key in seen and seen[key] != f"{option}:{p}":
                    raise UsageError(f"{str(p)!r} is also written by {seen[key].split(':')[0]}; expected distinct "
                                     "output paths", field=option)
            for key in (real, ident):
                if key is not None:
                    seen[key] = f"{option}:{p}"
    return stdout_by is not None


def check_output_dir(path: Path, option: str = "--out") -> None:
    """Raise :class:`UsageError` unless ``path`` is an existing directory or can be created as one."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{str(path)!r} exists and is not a directory; expected a directory", field=option)
    parent = path if path.exists() else path.parent
    where = os.path.realpath(parent)
    if where.startswith(("/dev/", "/proc/")) or where in ("/dev", "/proc"):
        raise UsageError(f"{str(path)!r} is in a device or process folder ({where}); expected a directory for the "
                         "output files", field=option)
    try:
        regular_target(parent / ".mag-probe")  # the directory (or its parent) exists and is writable
    except UsageError as exc:  # named by the user's path, not the probe's
        raise UsageError(f"{str(path)!r}: {exc.detail}", field=option) from None
