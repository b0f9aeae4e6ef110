"""A fixed list of CLI commands gives byte-identical outputs, timing columns and progress lines aside.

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

import hashlib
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
"""Files longer than this [characters] are recorded by their SHA-256 and line count (a trace is megabytes)."""


def _record(name: str, tmp: Path, output: str, code: int) -> str:
    parts = [f"# exit {code}\n", output]
    for rel, text in _files(tmp).items():
        if len(text) > LARGE:
            digest = hashlib.sha256(text.encode()).hexdigest()
            parts.append(f"# file {rel}: {text.count(chr(10))} lines, sha256 {digest}\n")
        else:
            parts += [f"# file {rel}\n", text]
    return "".join(parts)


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
    assert got == golden.read_text()
