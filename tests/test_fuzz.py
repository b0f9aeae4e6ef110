"""Fuzzed contract of the command line: valid inputs of every kind, then corrupted.

Each example runs `mag evaluate` in-process (mag.cli.commands.main) on the paper's 3R arm with three
candidates and five samples, and checks: exit code in {0, 1, 2}; no traceback and no "internal
error"; exactly one line on stderr when it fails; no file left behind but the result; C, D, R and
MAG in [0, 1] on success. Corruptions: drop, rename (misspell), retype, out of range, non-finite,
wrong encoding, truncation. Examples per kind: 50 by default (deterministic), 4000 with
``HYPOTHESIS_PROFILE=nightly`` (random).
"""

from __future__ import annotations

import copy
import csv
import io
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strict_helpers import run_main

NIGHTLY = os.environ.get("HYPOTHESIS_PROFILE") == "nightly"
EXAMPLES = 4000 if NIGHTLY else 50
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=not NIGHTLY, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
COUNTS: dict[str, dict[int, int]] = {}
"""Exit codes seen per kind (printed at the end of the session by test_report_counts)."""

OPS = ("none", "drop", "rename", "retype", "range", "nonfinite", "encoding", "truncate")
FEW = "rx,ry\n0.0,0.0\n0.3,0.1\n-0.3,-0.1\n"


def _base(name: str) -> dict[str, Any]:
    return yaml.safe_load((ROOT / name).read_text())


BASES = {
    "object": [_base("objects/rectangle.yaml"), _base("objects/box.yaml"), _base("objects/cylinder.yaml")],
    "task": [{**_base("tasks/paper_line.yaml"), "samples": 5}],
    "sidecar": [_base("robots/planar_3r.yaml")],
}


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*prefix, i))
    return out


def _get(node: Any, path: tuple) -> Any:
    for step in path:
        node = node[step]
    return node


def _set(node: Any, path: tuple, value: Any) -> None:
    _get(node, path[:-1])[path[-1]] = value


def _misspell(data: st.DataObject, key: str) -> str:
    if len(key) < 2:
        return key + "x"
    i = data.draw(st.integers(0, len(key) - 1))
    kind = data.draw(st.sampled_from(("swap", "drop", "double", "case")))
    if kind == "swap" and i < len(key) - 1:
        return key[:i] + key[i + 1] + key[i] + key[i + 2:]
    if kind == "drop":
        return key[:i] + key[i + 1:] or "k"
    if kind == "double":
        return key[:i] + key[i] * 2 + key[i + 1:]
    return key.upper() if key != key.upper() else key + "_"


RETYPES = st.sampled_from(["text", None, True, [], {}, [1, 2], {"a": 1}, 7, -3.5, "1e3", [[1, 2, 3]]])
RANGES = st.sampled_from([1e308, -1e308, 1e12, -1e12, 0, -1, 1e-300, 2**63, 10**7])
NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])


def corrupt_mapping(data: st.DataObject, value: dict[str, Any]) -> tuple[str, bytes]:
    """(operation, file bytes) of a YAML mapping corrupted once (or not at all)."""
    value = copy.deepcopy(value)
    op = data.draw(st.sampled_from(OPS), label="op")
    paths = _paths(value)
    if op in ("drop", "rename", "retype", "range", "nonfinite") and paths:
        path = data.draw(st.sampled_from(paths), label="path")
        parent = _get(value, path[:-1])
        if op == "drop":
            del parent[path[-1]]
        elif op == "rename" and isinstance(path[-1], str):
            parent[_misspell(data, path[-1])] = parent.pop(path[-1])
        elif op == "retype":
            _set(value, path, data.draw(RETYPES))
        elif op == "range":
            _set(value, path, data.draw(RANGES))
        elif op == "nonfinite":
            _set(value, path, data.draw(NONFINITE))
    text = yaml.safe_dump(value, sort_keys=False)
    raw = text.encode("utf-8")
    if op == "encoding":
        how = data.draw(st.sampled_from(("utf16", "latin1", "garbage")))
        raw = (text.encode("utf-16") if how == "utf16" else (text + "note: caf\xe9\n").encode("latin-1")
               if how == "latin1" else raw[: len(raw) // 2] + b"\xff\xfe\x00" + raw[len(raw) // 2:])
    elif op == "truncate":
        raw = raw[: data.draw(st.integers(0, max(0, len(raw) - 1)))]
    return op, raw


def corrupt_csv(data: st.DataObject) -> tuple[str, bytes]:
    """(operation, file bytes) of a candidates CSV, valid then corrupted once (or not at all)."""
    header = data.draw(st.sampled_from([["rx", "ry"], ["rx", "ry", "rz"], ["rx", "ry", "rz", "roll", "pitch", "yaw"]]))
    coord = st.floats(-0.6, 0.6, allow_nan=False)
    n = data.draw(st.integers(1, 4))
    rows = [[data.draw(coord) if c in ("rx", "ry") else 0.0 if c == "rz" else data.draw(st.floats(-3, 3))
             for c in header] for _ in range(n)]
    cells: list[list[Any]] = [list(header)] + [[repr(v) for v in r] for r in rows]
    op = data.draw(st.sampled_from(OPS + ("blank",)), label="op")
    i = data.draw(st.integers(0, len(cells) - 1))
    j = data.draw(st.integers(0, len(header) - 1))
    if op == "drop":
        del cells[i][j]
    elif op == "rename":
        cells[0][j] = _misspell(data, cells[0][j])
    elif op == "retype":
        cells[i][j] = data.draw(st.sampled_from(["x", "", "[1]", "true", "0x10", "1,2"]))
    elif op == "range":
        cells[max(i, 1) if len(cells) > 1 else 0][j] = repr(data.draw(RANGES))
    elif op == "nonfinite":
        cells[max(i, 1)][j] = data.draw(st.sampled_from(["nan", "inf", "-inf"]))
    elif op == "blank":
        cells.insert(i, [])
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(cells)
    raw = buf.getvalue().encode("utf-8")
    if op == "encoding":
        raw = buf.getvalue().encode("utf-16")
    elif op == "truncate":
        raw = raw[: data.draw(st.integers(0, max(0, len(raw) - 1)))]
    return op, raw


def check_run(kind: str, workdir: Path, inputs: set[str], args: list[str]) -> None:
    """Run mag evaluate ARGS and check the contract."""
    out = workdir / "out.csv"
    r = run_main("evaluate", "--quiet", "--top", "1", "--out", str(out), *args)
    COUNTS.setdefault(kind, {}).setdefault(r.code, 0)
    COUNTS[kind][r.code] += 1
    assert r.code in (0, 1, 2), (r.code, r.err)
    assert "Traceback" not in r.out + r.err and "internal error" not in r.err, r.err
    left = {p.name for p in workdir.iterdir()}
    if r.code != 0:
        lines = [ln for ln in r.err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), r.err
        assert left == inputs, left - inputs
        return
    assert left == inputs | {"out.csv"}, left - inputs
    with out.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    for row in rows:
        if row["feasible"] == "true":
            for col in ("C", "D", "R", "MAG"):
                assert -1e-9 <= float(row[col]) <= 1 + 1e-9, (col, row)


@pytest.fixture(scope="module")
def stock(tmp_path_factory):
    """Valid files every example reuses: the fast task, three candidates, the arm URDF + sidecar."""
    d = tmp_path_factory.mktemp("stock")
    (d / "fast.yaml").write_text(yaml.safe_dump(BASES["task"][0], sort_keys=False))
    (d / "few.csv").write_text(FEW)
    (d / "few_bar.csv").write_text("rx,ry\n-0.8,0.0\n0.0,0.0\n0.8,0.1\n")
    return d


def _work() -> tempfile.TemporaryDirectory:
    return tempfile.TemporaryDirectory(prefix="mag-fuzz-")


@FUZZ
@given(data=st.data())
def test_fuzz_object(stock, data):
    base = data.draw(st.sampled_from(BASES["object"]))
    op, raw = corrupt_mapping(data, base)
    with _work() as w:
        w = Path(w)
        (w / "obj.yaml").write_bytes(raw)
        check_run("object", w, {"obj.yaml"}, ["--object", str(w / "obj.yaml"), "--task", str(stock / "fast.yaml"),
                                              "--candidates", str(stock / "few.csv")])


@FUZZ
@given(data=st.data())
def test_fuzz_task(stock, data):
    op, raw = corrupt_mapping(data, BASES["task"][0])
    with _work() as w:
        w = Path(w)
        (w / "task.yaml").write_bytes(raw)
        check_run("task", w, {"task.yaml"}, ["--object", str(ROOT / "objects" / "rectangle.yaml"), "--task",
                                             str(w / "task.yaml"), "--candidates", str(stock / "few.csv")])


@FUZZ
@given(data=st.data())
def test_fuzz_sidecar(stock, data):
    op, raw = corrupt_mapping(data, BASES["sidecar"][0])
    with _work() as w:
        w = Path(w)
        shutil.copy(ROOT / "robots" / "planar_3r.urdf", w / "arm.urdf")
        (w / "arm.yaml").write_bytes(raw)
        check_run("sidecar", w, {"arm.urdf", "arm.yaml"},
                  ["--robot", str(w / "arm.urdf"), "--object", str(ROOT / "objects" / "rectangle.yaml"),
                   "--task", str(stock / "fast.yaml"), "--candidates", str(stock / "few.csv")])


@FUZZ
@given(data=st.data())
def test_fuzz_candidates(stock, data):
    op, raw = corrupt_csv(data)
    with _work() as w:
        w = Path(w)
        (w / "c.csv").write_bytes(raw)
        check_run("candidates", w, {"c.csv"}, ["--object", str(ROOT / "objects" / "rectangle.yaml"), "--task",
                                               str(stock / "fast.yaml"), "--candidates", str(w / "c.csv")])


def _scene(stock: Path) -> dict[str, Any]:
    return {"name": "fuzz", "object": str(ROOT / "objects" / "bar.yaml"), "task": str(stock / "fast.yaml"),
            "weights": "default", "load_sharing": "equal", "candidates": str(stock / "few_bar.csv"),
            "min_distance": 0.1, "max_tuples": 10,
            "arms": [{"name": "left", "robot": str(ROOT / "robots" / "planar_3r.urdf"),
                      "base": {"xyz": [0.0, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]}},
                     {"name": "right", "robot": str(ROOT / "robots" / "planar_3r.urdf"),
                      "base": {"xyz": [1.5, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]}}]}


@FUZZ
@given(data=st.data())
def test_fuzz_scene(stock, data):
    op, raw = corrupt_mapping(data, _scene(stock))
    with _work() as w:
        w = Path(w)
        (w / "scene.yaml").write_bytes(raw)
        check_run("scene", w, {"scene.yaml"}, ["--scene", str(w / "scene.yaml")])


def test_report_counts(capsys):
    """Print the exit codes seen per kind (the closing note of issue 10 quotes them)."""
    with capsys.disabled():
        for kind, codes in sorted(COUNTS.items()):
            print(f"\nfuzz {kind}: {sum(codes.values())} examples, exit codes {dict(sorted(codes.items()))}")
