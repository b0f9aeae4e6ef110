"""Shared fixtures: the repository's paper data, loaded once per session."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

import mag
from mag.cli.commands import app
from mag.inputs.robot import Robot

_COMPILER: list[subprocess.Popen[bytes]] = []
_BYTECODE: list[str] = []


def _share_bytecode() -> None:
    """Give the run's Python processes (the workers and the ~300 `mag` processes the tests start) one bytecode
    cache in a temporary directory, removed at the end. Where PYTHONDONTWRITEBYTECODE is set (this machine
    sets it), every process would otherwise compile mag's sources again (0.2 s each in a fresh clone);
    the source tree gets no __pycache__ either way. A PYTHONPYCACHEPREFIX of the caller's own is kept. A test that
    starts a process under a file-size limit must not let it write bytecode (a cut .pyc would stay in the cache:
    tests/test_outputs.py::test_write_failure_is_one_line_and_leaves_no_temp_file)."""
    if os.environ.get("PYTHONPYCACHEPREFIX"):
        return
    _BYTECODE.append(tempfile.mkdtemp(prefix="mag-test-bytecode-"))
    os.environ["PYTHONPYCACHEPREFIX"] = _BYTECODE[0]
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


def pytest_configure(config: pytest.Config) -> None:
    """Share one bytecode cache among the run's processes (:func:`_share_bytecode`). Compile the measure
    kernels (numba, ~25 s on a fresh clone) in a separate process while the tests start, from the controlling
    process only: by the time a worker reaches a test of the measures it loads them from
    the cache instead of compiling them itself (a worker that gets there first compiles them: the same result)."""
    if hasattr(config, "workerinput"):
        return
    _share_bytecode()
    code = "from mag.scoring.measures import compile_kernels; compile_kernels()"
    _COMPILER.append(subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL))


SLOW_FIRST = ("test_browser_view.py", "test_fuzz.py", "test_notebooks.py", "test_plots.py", "test_doc_snippets.py",
              "test_sweep.py")
"""Files of the longest tests (20-40 s each), handed out to the workers first: the two workers then finish
together instead of one waiting on the other's last long test (pytest-xdist hands tests out in order)."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Run the files of :data:`SLOW_FIRST` first, in that order, the rest as collected."""
    def rank(item: pytest.Item) -> int:
        name = item.path.name
        return SLOW_FIRST.index(name) if name in SLOW_FIRST else len(SLOW_FIRST)

    items.sort(key=rank)


def pytest_unconfigure(config: pytest.Config) -> None:
    """Wait for the compiling process (its exit code is not the suite's verdict: the tests are)."""
    for proc in _COMPILER:
        proc.wait()
    for cache in _BYTECODE:
        shutil.rmtree(cache, ignore_errors=True)


ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
PAPER_OBJECTS = ("l_shape", "rectangle", "bar")


def run_cli(*args: str):
    """Invoke the `mag` CLI in-process (typer's CliRunner) with these arguments."""
    return CliRunner().invoke(app, list(args))


def error_line(result) -> str:
    """The single non-empty line a failed CLI run printed (asserting there is exactly one, no traceback)."""
    text = (result.stderr if hasattr(result, "stderr") else result.output).strip()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1, text
    assert "Traceback" not in result.output
    return lines[0]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def arm() -> Robot:
    return mag.load_robot(ROOT / "robots" / "planar_3r.urdf")


@pytest.fixture(scope="session")
def paper_task() -> mag.Task:
    return mag.load_task(ROOT / "tasks" / "paper_line.yaml")


@pytest.fixture(scope="session")
def box() -> mag.GraspObject:
    return mag.load_object(ROOT / "objects" / "box.yaml")


@pytest.fixture(scope="session")
def spatial_task() -> mag.Task:
    return mag.load_task(ROOT / "tasks" / "spatial_line.yaml")


@pytest.fixture(scope="session")
def objects() -> dict[str, mag.GraspObject]:
    return {name: mag.load_object(ROOT / "objects" / f"{name}.yaml") for name in PAPER_OBJECTS}


@pytest.fixture(scope="session")
def paper_results(arm, paper_task, objects) -> dict[str, mag.Evaluation]:
    return {name: mag.evaluate(arm, obj, paper_task) for name, obj in objects.items()}


@pytest.fixture()
def task11(tmp_path) -> str:
    """A copy of tasks/paper_line.yaml with 11 samples (same path, faster), as a file path."""
    f = tmp_path / "fast.yaml"
    f.write_text((ROOT / "tasks" / "paper_line.yaml").read_text().replace("samples: 101", "samples: 11"))
    return str(f)


@pytest.fixture()
def few(tmp_path) -> str:
    """A candidates CSV of three grasp points on the rectangle."""
    f = tmp_path / "few.csv"
    f.write_text("rx,ry\n0.0,0.0\n0.3,0.1\n-0.3,-0.1\n")
    return str(f)
