"""Small helpers to read YAML records with errors that name the file and field."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from mag.exceptions import InputFileError

E = TypeVar("E", bound=Enum)


def load_yaml_mapping(path: Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping (``yaml.safe_load`` only)."""
    if not path.is_file():
        raise InputFileError("file not found", source=path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" (line {line + 1})" if line is not None else ""
        raise InputFileError(f"malformed YAML{where}: {getattr(exc, 'problem', exc)}", source=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot read: {exc}", source=path) from None
    if not isinstance(data, dict):
        raise InputFileError("expected a YAML mapping at the top level", source=path)
    return data


def require(data: dict[str, Any], key: str, path: Path, what: str) -> Any:
    """Return ``data[key]`` or raise naming the missing field and what it should be."""
    if key not in data or data[key] is None:
        raise InputFileError(f"missing; expected {what}", source=path, field=key)
    return data[key]


def as_float(value: Any, path: Path, field: str, what: str = "a number") -> float:
    """Convert to a finite float or raise naming the field."""
    if isinstance(value, bool):
        raise InputFileError(f"got {value!r}; expected {what}", source=path, field=field)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputFileError(f"got {value!r}; expected {what}", source=path, field=field) from None
    if not np.isfinite(out):
        raise InputFileError(f"got {value!r}; expected a finite {what}", source=path, field=field)
    return out


def as_choice(value: Any, choices: type[E], path: Path, field: str) -> E:
    """Convert to a member of the str Enum ``choices`` or raise listing the accepted values."""
    try:
        return choices(value)
    except ValueError:
        accepted = ", ".join(repr(c.value) for c in choices)
        raise InputFileError(f"got {value!r}; expected one of {accepted}", source=path, field=field) from None


def as_vector(value: Any, size: int, path: Path, field: str) -> np.ndarray:
    """Convert to a finite float vector of the given size or raise naming the field."""
    what = f"a list of {size} numbers"
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise InputFileError(f"got {value!r}; expected {what}", source=path, field=field)
    return np.array([as_float(v, path, f"{field}[{i}]") for i, v in enumerate(value)], dtype=float)
