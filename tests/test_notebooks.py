"""Every notebook in notebooks/ runs top to bottom, and is committed without outputs.

Notebooks are found by glob, so a new one (e.g. 06_closed_loop.ipynb) is
picked up without editing this file. Each runs in a fresh python3 kernel from
this environment, in the notebooks/ folder, with MPLBACKEND=Agg and a
per-cell timeout; a failing cell fails the test with that cell's error.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

NOTEBOOKS_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))

#: Seconds any one cell may take; whole notebooks are meant to take well under a minute.
CELL_TIMEOUT = 120


def test_notebooks_exist():
    names = [p.name for p in NOTEBOOKS]
    for prefix in ("01_", "02_", "03_", "04_", "05_"):
        assert any(n.startswith(prefix) for n in names), f"no notebook {prefix}*.ipynb in {names}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path):
    book = nbformat.read(path, as_version=4)
    for k, cell in enumerate(book.cells):
        if cell.cell_type == "code":
            assert not cell.get("outputs"), f"{path.name}: cell {k} has outputs"
            assert cell.get("execution_count") is None, f"{path.name}: cell {k} has an execution count"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, monkeypatch):
    # The kernel inherits this environment: the venv's python first on PATH,
    # and Agg so nothing tries to open a window.
    monkeypatch.setenv("MPLBACKEND", "Agg")
    # A notebook whose studies repeat runs over seeds may take fewer (06_closed_loop:
    # 2 seeds, not 10); its code and its assertions are the same.
    monkeypatch.setenv("PLANNER_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    nbclient = pytest.importorskip("nbclient")  # here: importing it costs every process collecting ~0.5 s
    book = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(book, timeout=CELL_TIMEOUT, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOKS_DIR)}})
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name}: a cell raised\n{exc}", pytrace=False)
    except nbclient.exceptions.CellTimeoutError as exc:
        pytest.fail(f"{path.name}: a cell ran longer than {CELL_TIMEOUT} s\n{exc}", pytrace=False)
