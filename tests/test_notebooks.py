"""The notebooks run clean, top to bottom, on a fresh kernel (outputs are not kept in git)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import ROOT
from nbclient import NotebookClient

NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


@pytest.fixture
def kernel_path(monkeypatch):
    """Put this interpreter first on PATH so that the 'python3' kernel runs in the test environment."""
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    monkeypatch.setenv("MPLBACKEND", "Agg")


def test_notebooks_found():
    """The four notebooks are in the repository."""
    assert [p.name for p in NOTEBOOKS] == ["01_paper_case_study.ipynb", "02_planner_api.ipynb",
                                           "03_redundant_arm.ipynb", "04_cooperative.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path, kernel_path):
    """Every cell executes without error; stored outputs are cleared in git."""
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "clear outputs before committing"
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    assert any(o.output_type in ("stream", "execute_result", "display_data")
               for c in nb.cells if c.cell_type == "code" for o in c.outputs)
