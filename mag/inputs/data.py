"""Where the bundled data (robots/, objects/, tasks/) lives, and the built-in paper case."""

from __future__ import annotations

import os
from pathlib import Path

from mag.exceptions import InputFileError, UsageError

PAPER_ROBOT = "robots/planar_3r.urdf"
PAPER_TASK = "tasks/paper_line.yaml"
PAPER_OBJECTS = ("l_shape", "rectangle", "bar")


def data_root() -> Path:
    """Directory holding ``robots/``, ``objects/`` and ``tasks/``.

    Installed wheels carry them in ``mag/_data``; a source checkout (editable install) has them
    at the repository top level, next to the package.
    """
    here = Path(__file__).resolve().parents[1]  # the mag package (this file is mag/inputs/data.py)
    bundled = here / "_data"
    if (bundled / "robots").is_dir():
        return bundled
    return here.parent


def resolve(path: str | Path) -> Path:
    """A user path as given if it exists (relative to the working directory), else relative to
    :func:`data_root` (so ``robots/planar_3r.urdf`` works from anywhere)."""
    if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes):

        raise UsageError(f"got {type(path).__name__} {str(path)[:60]!r}; expected a file path", field="path")
    p = Path(path)
    try:
        if p.exists() or p.is_absolute():
            return p
        candidate = data_root() / p
        return candidate if candidate.exists() else p
    except OSError as exc:  # e.g. a directory on the way that cannot be searched

        raise InputFileError(f"cannot access: {exc.strerror}; expected a readable file", source=p) from None


def bundled_names(folder: str) -> list[str]:
    """Names (file stems) of the bundled YAML files in ``objects/``, ``tasks/``, ... (sorted)."""
    return sorted(p.stem for p in (data_root() / folder).glob("*.yaml"))


def resolve_data(spec: str | Path, folder: str) -> Path:
    """A path (as :func:`resolve`), or a bundled name such as ``"rectangle"`` in ``objects/``.

    A spec that is no existing file, has no suffix and no ``/`` is looked up as ``<folder>/<spec>.yaml``.

    Raises:
        InputFileError: such a name is not bundled (the message lists the bundled names).
    """

    path = resolve(spec)
    text = str(spec)
    if path.exists() or Path(text).suffix or "/" in text or "\\" in text:
        return path
    named = data_root() / folder / f"{text}.yaml"
    if named.is_file():
        return named
    raise InputFileError(f"no such file or bundled name; expected a path or one of: "
                         f"{', '.join(bundled_names(folder))}", source=text)


def paper_object(name: str) -> Path:
    """Path of one of the paper's objects (``l_shape``, ``rectangle``, ``bar``)."""
    return data_root() / "objects" / f"{name}.yaml"


def paper_robot() -> Path:
    """Path of the paper's planar 3R arm URDF."""
    return data_root() / PAPER_ROBOT


def paper_task() -> Path:
    """Path of the paper's task file."""
    return data_root() / PAPER_TASK
