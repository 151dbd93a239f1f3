"""The batch study notebook runs top to bottom (as tests/test_notebooks.py runs the others)."""

from __future__ import annotations

import re
from pathlib import Path

import nbclient
import nbformat
import pytest
from nbclient.exceptions import CellExecutionError

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "batch_study.ipynb"
ANSI = re.compile(r"\x1b\[[0-9;]*m")


@pytest.mark.slow
def test_batch_study_runs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=240,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK.parent)}},
    )
    error = None
    try:
        client.execute()
    except CellExecutionError as exc:
        error = ANSI.sub("", str(exc))
    if error is not None:
        pytest.fail(f"{NOTEBOOK.name}: a cell raised\n{error}", pytrace=False)
    printed = "".join(
        out.get("text", "")
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.get("outputs", [])
    )
    # The study printed its table for both cells and all three methods.
    for word in ("empty", "lamp and post", "resolve", "DP-120", "pseudo-inverse"):
        assert word in printed
