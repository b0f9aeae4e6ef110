"""Small helpers to read YAML records with errors that name the file and field."""

from __future__ import annotations

import re
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from mag.exceptions import InputFileError

E = TypeVar("E", bound=Enum)


class LimitedSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` (same tags, no Python objects) that also refuses alias bombs and duplicate keys.

    At most :data:`mag.budget.MAX_YAML_ALIASES` aliases and :data:`mag.budget.MAX_YAML_NODES` nodes once
    aliases are expanded (a shared node counts once per reference).
    """

    aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D102 - PyYAML hook
        from mag.budget import MAX_YAML_ALIASES

        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_YAML_ALIASES:
                raise _Limit(f"more than {MAX_YAML_ALIASES} aliases; expected a file without alias expansion bombs")
        return super().compose_node(parent, index)

    def construct_document(self, node: Any) -> Any:  # noqa: D102 - PyYAML hook
        _check_expanded_size(node)
        return super().construct_document(node)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:  # noqa: D102 - PyYAML hook
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if key is not None and key in seen and key_node.tag != "tag:yaml.org,2002:merge":
                raise _Limit(f"duplicate key {key!r} (line {key_node.start_mark.line + 1}); expected each key once")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


LimitedSafeLoader.add_implicit_resolver(  # YAML 1.2 floats without a dot (1e308, 5E-3), strings in PyYAML's 1.1
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


class _Limit(Exception):
    """A limit of :class:`LimitedSafeLoader` was hit."""


def _check_expanded_size(root: Any) -> None:
    from mag.budget import MAX_YAML_NODES

    sizes: dict[int, int] = {}
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:  # iterative post-order walk: no recursion limit on deep files
        node, done = stack.pop()
        if id(node) in sizes:
            continue
        children = []
        if isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [n for kv in node.value for n in kv]
        if done:
            total = 1 + sum(sizes[id(c)] for c in children)
            sizes[id(node)] = total
            if total > MAX_YAML_NODES:
                raise _Limit(f"more than {MAX_YAML_NODES} nodes once aliases are expanded; expected a smaller file")
        else:
            stack.append((node, True))
            stack += [(c, False) for c in children if id(c) not in sizes]


def load_yaml_mapping(path: Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping (safe tags only, see :class:`LimitedSafeLoader`)."""
    from mag.budget import check_file_size

    if not path.is_file():
        raise InputFileError("file not found", source=path)
    check_file_size(path)
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=LimitedSafeLoader)  # noqa: S506 - safe subclass
    except _Limit as exc:
        raise InputFileError(str(exc), source=path) from None
    except RecursionError:
        raise InputFileError("nested too deeply; expected a flat YAML record", source=path) from None
    except UnicodeDecodeError as exc:
        raise InputFileError(f"not UTF-8 text (byte {exc.start}); expected a UTF-8 YAML file", source=path) from None
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" (line {line + 1})" if line is not None else ""
        raise InputFileError(f"malformed YAML{where}: {getattr(exc, 'problem', exc)}", source=path) from None
    except OSError as exc:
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
