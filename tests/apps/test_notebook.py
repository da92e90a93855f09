"""The walkthrough notebook runs from top to bottom, and is stored without outputs.

The notebook is executed with nbclient in a fresh kernel of the interpreter running the
tests; a failing cell fails the test with the cell's traceback.
"""

from __future__ import annotations

from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "walkthrough.ipynb"
KERNEL = "python3"


@pytest.fixture
def kernel_name(tmp_path_factory, monkeypatch) -> str:
    """A ``python3`` kernelspec for this interpreter, first on the kernel search path.

    A fresh virtual environment may have no kernelspec registered, and a ``python3`` found
    elsewhere (a user-wide one) may start another interpreter; the notebook must run on the
    interpreter, and the installed pinfivebar, of the tests. The spec goes to a temporary
    prefix put first on ``JUPYTER_PATH``, so nothing outside the test changes.
    """
    from ipykernel.kernelspec import install

    prefix = tmp_path_factory.mktemp("kernel")
    install(kernel_name=KERNEL, prefix=str(prefix))
    monkeypatch.setenv("JUPYTER_PATH", str(prefix / "share" / "jupyter"))
    return KERNEL


def test_notebook_is_stored_without_outputs():
    """No cell carries outputs or an execution count (outputs are stripped in git)."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code, "the notebook has no code cells"
    dirty = [i for i, cell in enumerate(nb.cells) if cell.cell_type == "code"
             and (cell.outputs or cell.execution_count is not None)]
    assert dirty == [], f"cells {dirty} have outputs or execution counts; strip them"


def test_notebook_only_calls_the_package():
    """The notebook imports pinfivebar and defines no functions or classes of its own."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    sources = [cell.source for cell in nb.cells if cell.cell_type == "code"]
    assert any("import pinfivebar" in s for s in sources)
    defining = [s.splitlines()[0] for s in sources
                if any(line.lstrip().startswith(("def ", "class ")) for line in s.splitlines())]
    assert defining == []


@pytest.mark.slow
@pytest.mark.usefixtures("backend")
def test_notebook_executes(tmp_path, kernel_name):
    """Every cell runs without error in a fresh kernel."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name=kernel_name,
                                     resources={"metadata": {"path": str(tmp_path)}})
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"the walkthrough notebook failed:\n{exc}")
    errors = [out for cell in nb.cells if cell.cell_type == "code"
              for out in cell.outputs if out.output_type == "error"]
    assert errors == []
    images = sum("image/png" in out.get("data", {}) for cell in nb.cells
                 if cell.cell_type == "code" for out in cell.outputs)
    assert images >= 10, f"expected the notebook's figures, got {images} images"
