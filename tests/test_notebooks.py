"""The notebooks run clean, top to bottom, on a fresh kernel (outputs are not kept in git)."""

from __future__ import annotations

import base64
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
    """The five notebooks are in the repository."""
    assert [p.name for p in NOTEBOOKS] == ["01_paper_case_study.ipynb", "02_planner_api.ipynb",
                                           "03_redundant_arm.ipynb", "04_cooperative.ipynb", "05_measures.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path, kernel_path):
    """Every cell executes without error and every figure cell shows a PNG; stored outputs are cleared in git."""
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "clear outputs before committing"
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    assert any(o.output_type in ("stream", "execute_result", "display_data")
               for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    figure_cells = [c for c in nb.cells if c.cell_type == "code" and _shows_figure(c)]
    for cell in figure_cells:
        images = [o for o in cell.outputs if "image/png" in o.get("data", {})]
        assert images, f"figure cell shows no image: {cell.source[:80]!r}"
        assert all(base64.b64decode(o["data"]["image/png"])[:8] == b"\x89PNG\r\n\x1a\n" for o in images)
    if path.name != "02_planner_api.ipynb":
        assert figure_cells, "no figure shown"


def _shows_figure(cell) -> bool:
    """A cell that ends on a figure (a Figure repr in its text output) or calls a plotting function last."""
    last = [ln for ln in cell.source.strip().splitlines() if ln.strip()][-1:]
    calls_plot = bool(last) and ("plots." in last[0] or last[0].startswith("figs"))
    text = " ".join(str(o.get("data", {}).get("text/plain", "")) for o in cell.outputs)
    return calls_plot or "Figure size" in text
