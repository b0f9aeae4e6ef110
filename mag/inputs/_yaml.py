"""Small helpers to read YAML records with errors that name the file and field."""

from __future__ import annotations

import re
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from mag.budget import MAX_YAML_ALIASES, MAX_YAML_NODES, check_file_size
from mag.exceptions import InputFileError

E = TypeVar("E", bound=Enum)


class _LimitComposer(yaml.SafeLoader):
    """Composes (never constructs) a YAML document to check it before ``yaml.safe_load`` reads it:
    at most :data:`mag.budget.MAX_YAML_ALIASES` aliases, at most :data:`mag.budget.MAX_YAML_NODES` nodes
    once aliases are expanded (a shared node counts once per reference), and no duplicate keys."""

    aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D102 - PyYAML hook

        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_YAML_ALIASES:
                raise _Limit(f"more than {MAX_YAML_ALIASES} aliases; expected a file without alias expansion bombs")
        return super().compose_node(parent, index)

    def compose_mapping_node(self, anchor: Any) -> Any:  # noqa: D102 - PyYAML hook
        node = super().compose_mapping_node(anchor)
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if key is not None and key in seen and key_node.tag != "tag:yaml.org,2002:merge":
                raise _Limit(f"duplicate key {key!r} (line {key_node.start_mark.line + 1}); expected each key once")
            seen.add(key)
        return node


_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$")
"""Plain scalars YAML 1.2 reads as floats but PyYAML's 1.1 rules leave as strings (1e308, 5E-3)."""


def _yaml12_floats(node: Any, value: Any) -> Any:
    """``value`` (from ``yaml.safe_load``) with its unquoted exponent numbers (``mass: 2e1``) read as
    floats, walking the composed ``node`` tree alongside (quoted strings stay strings)."""
    if isinstance(node, yaml.ScalarNode):
        if node.style is None and isinstance(value, str) and _EXP_FLOAT.match(value):
            return float(value)
        return value
    if isinstance(node, yaml.SequenceNode) and isinstance(value, list) and len(value) == len(node.value):
        return [_yaml12_floats(n, v) for n, v in zip(node.value, value, strict=True)]
    if isinstance(node, yaml.MappingNode) and isinstance(value, dict):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if isinstance(key, str) and key in value:  # merged (<<) entries keep PyYAML's reading
                value[key] = _yaml12_floats(value_node, value[key])
    return value


class _Limit(Exception):
    """A limit of :class:`_LimitComposer` was hit."""


def _check_expanded_size(root: Any) -> None:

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


def load_yaml_document(path: Path) -> Any:
    """Read a YAML file, any value at the top level (``yaml.safe_load``, after the checks of
    :class:`_LimitComposer`: size, aliases, nodes, duplicate keys; UTF-8); None for an empty file."""

    if not path.is_file():
        raise InputFileError.missing(path, "an existing YAML file")
    check_file_size(path)
    try:
        text = path.read_text(encoding="utf-8")
        root = yaml.compose(text, Loader=_LimitComposer)  # checks only: builds nodes, no objects
        if root is None:
            return None
        _check_expanded_size(root)
        return _yaml12_floats(root, yaml.safe_load(text))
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


def load_yaml_mapping(path: Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping (:func:`load_yaml_document`)."""
    data = load_yaml_document(path)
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
        finite = (f"a finite {what[2:]}" if what.startswith("a ") else f"a finite {what[3:]}" if what.startswith("an ")
                  else f"finite {what}")
        raise InputFileError(f"got {value!r}; expected {finite}", source=path, field=field)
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
