"""A fixed list of CLI commands gives the same outputs, timing columns and progress lines aside: the same text, and
numbers equal to :data:`RTOL` (a new Pinocchio or NumPy moves last digits: pin 4.1 and NumPy 2.4 moved the
paper's D and R by 2e-16).

Each command runs as ``python -m mag`` in a process of its own, as a user runs it (coal's queries used to
keep a GJK guess per pair that moved the last digits of later distances in the same process; mag's
GeometryData now start every query cold, ``convex_bounds.geometry_data``).

The expected outputs in ``tests/data/golden/`` were written by the commit just before mag's modules
moved into wings (issue 20): the move changed where code lives, not what it computes or prints.
Run ``MAG_WRITE_GOLDEN=1 python -m pytest tests/test_cli_golden.py`` to write them anew after a change
that is meant to change an output, and say so in the commit. They were written anew when the queries
started cold: four clearances of the Panda and the UR5 moved in their last digit (1e-17 m).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import DATA, ROOT

GOLDEN = DATA / "golden"

COMMANDS = {
    "paper": ["evaluate", "--quiet"],
    "paper_rectangle": ["evaluate", "--robot", "robots/planar_3r.urdf", "--object", "objects/rectangle.yaml",
                        "--task", "tasks/paper_line.yaml", "--weights", "default", "--lc", "1.0", "--out",
                        "{tmp}/results.csv", "--trace", "{tmp}/trace.csv", "--quiet"],
    "panda_box": ["evaluate", "--robot", "panda", "--object", "objects/box.yaml", "--task", "tasks/spatial_line.yaml",
                  "--out", "{tmp}/panda.csv", "--quiet", "--jobs", "1"],
    "ur5_box_json": ["evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--out",
                     "{tmp}/ur5.json", "--quiet", "--jobs", "1", "--top", "5"],
    "scene_two_3r": ["evaluate", "--scene", "scenes/two_3r_bar.yaml", "--out", "{tmp}/pairs.csv", "--quiet",
                     "--jobs", "1"],
    "scene_min_norm": ["evaluate", "--scene", "scenes/two_3r_bar.yaml", "--load-sharing", "min-norm", "--top", "5",
                       "--quiet", "--jobs", "1"],
    "inspect_panda": ["inspect", "panda"],
    "robots": ["robots"],
    "sweep": ["sweep", "sweeps/paper_arms.yaml", "--out", "{tmp}/sweep_out", "--jobs", "1", "--quiet"],
    "error_unknown_object": ["evaluate", "--object", "no_such_object"],
}
"""Name -> arguments of ``mag`` (``{tmp}``: a fresh folder); run from the repository root."""

TIMING = re.compile(r"\(\d+\.\d\d s\)")
"""A sweep job's wall time in its log line, ``(1.23 s)``; the summary's time[s] column is masked by column."""


def _normalised(text: str, tmp: Path) -> str:
    """Output with the temporary folder, the interpreter's prefix (where example-robot-data lives), the
    repository's folder, durations and progress lines taken out."""
    lines = []
    text = text.replace(str(tmp), "{tmp}").replace(sys.prefix, "{prefix}").replace(str(ROOT), "{root}")
    for line in text.splitlines():
        if "it/s" in line or line.lstrip().startswith(("progress", "\r")) or "elapsed" in line:
            continue
        lines.append(TIMING.sub("<t>", line).rstrip())
    return "\n".join(lines) + "\n"


def _files(tmp: Path) -> dict[str, str]:
    """The text files a command wrote (CSV, JSON), relative name -> content with timing columns masked."""
    out = {}
    for f in sorted(tmp.rglob("*")):
        if f.is_file() and f.suffix in (".csv", ".json"):
            out[str(f.relative_to(tmp))] = _normalised(f.read_text(), tmp)
    return out


LARGE = 50_000
"""Files longer than this [characters] are recorded by a fingerprint of each column (a trace is megabytes)."""

RTOL, ATOL = 1e-10, 1e-15
"""Relative and absolute tolerance of the numbers of an output against the golden one."""

NUMBER = re.compile(r"([-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?)")
"""A number in an output (split out of the text around it)."""


def _table(rel: str, text: str) -> tuple[list[str], list[list[str]], list[str]]:
    """A large output file as a header, rows of values as text ("" for none) and its other lines: a CSV as it is, a
    JSON result by its ``columns`` and ``rows`` (its other keys a line each)."""
    if not rel.endswith(".json"):
        rows = list(csv.reader(io.StringIO(text)))
        return (rows[0] if rows else []), rows[1:], []
    data = json.loads(text)
    header = list(data.get("columns", []))
    rows = [["" if r.get(c) is None else str(r.get(c)) for c in header] for r in data.get("rows", [])]
    return header, rows, [f"#   {k}: {json.dumps(v, sort_keys=True)}\n" for k, v in data.items() if k != "rows"]


def _fingerprint(rel: str, text: str) -> list[str]:
    """One line per column of a large file (:func:`_table`): for numbers, the sums of their positive and of their
    negative parts, each weighted by a weight of the row (1 + (i mod 7) / 7 + (i mod 11) / 11: a sign flipped or
    two rows swapped moves them; neither sum cancels, so both compare to RTOL) and which rows are empty; for text,
    the SHA-256 of its values."""
    header, rows, lines = _table(rel, text)
    for j, name in enumerate(header):
        values = [r[j] if j < len(r) else "" for r in rows]
        try:
            numbers = [(i, float(v)) for i, v in enumerate(values) if v != ""]
        except ValueError:
            lines.append(f"#   {name}: text sha256 {hashlib.sha256(chr(10).join(values).encode()).hexdigest()}\n")
            continue
        weight = [1.0 + (i % 7) / 7 + (i % 11) / 11 for i, _ in numbers]
        plus = math.fsum(w * v for w, (_, v) in zip(weight, numbers, strict=True) if v > 0)
        minus = math.fsum(-w * v for w, (_, v) in zip(weight, numbers, strict=True) if v < 0)
        empty = hashlib.sha256(bytes(v == "" for v in values)).hexdigest()[:16]
        lines.append(f"#   {name}: + {plus!r} - {minus!r} ({len(numbers)} numbers, empty {empty})\n")
    return lines


def _record(name: str, tmp: Path, output: str, code: int) -> str:
    parts = [f"# exit {code}\n", output]
    for rel, text in _files(tmp).items():
        if len(text) > LARGE:
            parts.append(f"# file {rel}: {text.count(chr(10))} lines\n")
            parts += _fingerprint(rel, text)
        else:
            parts += [f"# file {rel}\n", text]
    return "".join(parts)


def _differences(got: str, want: str) -> list[str]:
    """The lines where ``got`` differs from ``want``: in its text, or in a number beyond :data:`RTOL`."""
    a, b = got.splitlines(), want.splitlines()
    if len(a) != len(b):
        return [f"{len(a)} lines; expected {len(b)}"]
    out = []
    for n, (x, y) in enumerate(zip(a, b, strict=True), start=1):
        if x == y:
            continue
        xs, ys = NUMBER.split(x), NUMBER.split(y)
        same = len(xs) == len(ys) and all(
            u == v if k % 2 == 0 else math.isclose(float(u), float(v), rel_tol=RTOL, abs_tol=ATOL)
            for k, (u, v) in enumerate(zip(xs, ys, strict=True)))
        if not same:
            out.append(f"line {n}: {x!r}; expected {y!r}")
    return out


@pytest.mark.parametrize("name", list(COMMANDS))
def test_cli_output_is_unchanged(name, tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    args = [a.replace("{tmp}", str(tmp_path)) for a in COMMANDS[name]]
    if name == "sweep":
        pytest.importorskip("dask")
    done = subprocess.run([sys.executable, "-m", "mag", *args], cwd=ROOT, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=600, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    got = _record(name, tmp_path, _normalised(done.stdout, tmp_path), done.returncode)
    golden = GOLDEN / f"{name}.txt"
    if os.environ.get("MAG_WRITE_GOLDEN"):
        golden.parent.mkdir(parents=True, exist_ok=True)
        golden.write_text(got)
    assert golden.is_file(), f"no golden output {golden}; run with MAG_WRITE_GOLDEN=1"
    differences = _differences(got, golden.read_text())
    assert not differences, "\n".join(differences[:10])


def test_a_large_files_fingerprint_sees_a_sign_or_an_order_changed():
    """A sign flipped in a column, two rows swapped or a value emptied changes the fingerprint beyond RTOL; the
    last digits of every value do not."""
    rows = [f"{k},{0.1 * k - 2.0!r},{(-1) ** k * 1.5!r},x{k % 3}" for k in range(3000)]
    text = "k,a,b,c\n" + "\n".join(rows) + "\n"
    want = "".join(_fingerprint("t.csv", text))
    noisy = "k,a,b,c\n" + "\n".join(f"{k},{(0.1 * k - 2.0) * (1 + 1e-15)!r},{(-1) ** k * 1.5!r},x{k % 3}"
                                      for k in range(3000)) + "\n"
    assert _differences("".join(_fingerprint("t.csv", noisy)), want) == []
    flipped = text.replace("\n5,-1.5,", "\n5,1.5,")
    swapped = "k,a,b,c\n" + "\n".join([rows[1], rows[0]] + rows[2:]) + "\n"
    emptied = text.replace("\n7,", "\n,")
    for changed in (flipped, swapped, emptied):
        assert changed != text and _differences("".join(_fingerprint("t.csv", changed)), want)


def test_the_comparison_takes_last_digits_and_nothing_else():
    """Numbers equal to RTOL pass, a number beyond it, a word or a line more fails."""
    want = "1,0.7407538158760093,RUN,1e-17\n"
    assert _differences("1,0.7407538158760092,RUN,1.00000000001e-17\n", want) == []
    assert _differences("1,0.7407538158,RUN,1e-17\n", want)
    assert _differences("1,0.7407538158760093,LUN,1e-17\n", want)
    assert _differences("2,0.7407538158760093,RUN,1e-17\n", want)
    assert _differences(want + "x\n", want)
