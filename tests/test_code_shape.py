"""Code shape: no function in mag/ longer than 60 lines (issue 9).

A function's length is ``end_lineno - lineno + 1`` of its ``def`` (decorators excluded, signature and
docstring included), nested functions and methods counted on their own.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 60

ALLOWED = {("mag/evaluate.py", "evaluate"), ("mag/coop.py", "evaluate_scene"), ("mag/coop.py", "_score_tuples"),
           ("mag/ik/numerical.py", "posture_optimal_many")}
"""Temporary: functions still over the limit while they are being rewritten. Empty it as they are split;
the second test fails as soon as an entry is no longer needed."""


def long_functions() -> dict[tuple[str, str], int]:
    """(file relative to the repository, function name) -> length in lines, for every function over MAX_LINES."""
    out: dict[tuple[str, str], int] = {}
    for path in sorted((ROOT / "mag").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_LINES:
                    out[(path.relative_to(ROOT).as_posix(), node.name)] = length
    return out


def test_no_function_over_60_lines():
    """Every function of mag/ fits in 60 lines, except the allow-listed ones."""
    over = {key: n for key, n in long_functions().items() if key not in ALLOWED}
    assert not over, "functions over 60 lines (split them into named stages): " + ", ".join(
        f"{file}::{name} ({n} lines)" for (file, name), n in sorted(over.items()))


def test_allow_list_is_not_stale():
    """Each allow-listed function still exists and is still over 60 lines (else remove it from ALLOWED)."""
    stale = sorted(ALLOWED - set(long_functions()))
    assert not stale, "no longer over 60 lines (or gone), remove from ALLOWED: " + ", ".join(
        f"{file}::{name}" for file, name in stale)


def test_the_measure_counts_signature_and_docstring_not_decorators():
    """The length rule on a known snippet: a decorated 3-line function (def, docstring, return) is 3 lines."""
    node = ast.parse('@decorator\ndef f(x):\n    """Doc."""\n    return x\n').body[0]
    assert isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno + 1 == 3
