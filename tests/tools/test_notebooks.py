"""Execute every study in ``notebooks/``: the design document promises they run under the tests.

Each notebook runs top to bottom in a fresh ``python3`` kernel, from its own folder (so that
relative paths behave as when a person opens it), and a cell that raises fails the test with
that cell's source and error. Nothing is written back: the notebooks stay without outputs.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

# Plain imports, not importorskip: without the dev extra this module errors instead of
# quietly skipping the notebooks.
import nbclient
import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from nbclient.exceptions import CellExecutionError

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"
CELL_TIMEOUT = 120  # s per cell; the studies are meant to take seconds in total
KERNEL = "python3"
ANSI = re.compile(r"\x1b\[[0-9;]*m")  # IPython colours its tracebacks; a log wants plain text

FOUND = sorted(NOTEBOOKS.glob("*.ipynb"))


def test_notebooks_exist():
    # An empty folder would make the parametrised test below vanish without a failure.
    assert FOUND, f"no notebooks in {NOTEBOOKS}"


def test_kernel_is_this_interpreter():
    # jupyter_client starts a spec whose argv[0] is a bare "python" with sys.executable; a
    # user-wide spec pointing at another interpreter would test another installation.
    argv0 = KernelSpecManager().get_kernel_spec(KERNEL).argv[0]
    bare = {"python", f"python{sys.version_info[0]}", "python{}.{}".format(*sys.version_info[:2])}
    assert argv0 in bare or Path(argv0).resolve() == Path(sys.executable).resolve(), (
        f"kernel {KERNEL!r} runs {argv0}, not this interpreter {sys.executable}"
    )


@pytest.mark.slow  # the studies take a minute or two each on 2 cores
@pytest.mark.parametrize("path", FOUND, ids=[p.name for p in FOUND])
def test_notebook_runs(path: Path):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name=KERNEL,
        resources={"metadata": {"path": str(path.parent)}},  # the kernel's working directory
    )
    error = None
    try:
        client.execute()
    except CellExecutionError as exc:
        error = ANSI.sub("", str(exc))  # the failing cell's source and its traceback
    # Failing outside the except block keeps nbclient's internal exception chain out of the log.
    if error is not None:
        pytest.fail(f"{path.name}: a cell raised\n{error}", pytrace=False)
