"""The walkthrough notebook runs from top to bottom, and is stored without outputs.

The notebook is executed with nbclient in a fresh kernel of the interpreter running the
tests; a failing cell fails the test with the cell's traceback.
"""

from __future__ import annotations

import re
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


#: A numbered item of the introduction's list: its number and its bold title.
INTRO_ITEM = re.compile(r"^(\d+)\. \*\*(.+?)\*\*", re.M)
#: A numbered section heading: its number and its title.
HEADING = re.compile(r"^## (\d+)\. (.+?)\s*$", re.M)
#: A gain stated in prose: "K = 0.091", "$K \approx 0.06$", "K > 0.045", "K ~ 0.06".
PROSE_GAIN = re.compile(r"\bK\s*(?:=|>|<|~|\\approx|≈)\s*(\d*\.\d+|\d+)")
#: A number written in a code cell.
CODE_NUMBER = re.compile(r"(?<![\w.])(\d*\.\d+|\d+)(?![\w.])")


def markdown(nb) -> list[str]:
    return [cell.source for cell in nb.cells if cell.cell_type == "markdown"]


def test_introduction_lists_every_section():
    """The introduction's numbered list names the numbered sections, in order.

    It once listed 9 of the 12.
    """
    nb = nbformat.read(NOTEBOOK, as_version=4)
    intro, *rest = markdown(nb)
    listed = [(int(n), title) for n, title in INTRO_ITEM.findall(intro)]
    sections = [(int(n), title) for text in rest for n, title in HEADING.findall(text)]
    assert sections, "no numbered section headings"
    assert [n for n, _ in sections] == list(range(1, len(sections) + 1))
    assert listed == sections


def test_story_prose_states_only_gains_the_code_sets():
    """Sections 6 and 7, on the instability, state no gain that the code computes.

    A computed gain (a threshold, an onset) is printed by a cell from the package's
    numbers; the prose may quote only the gains the cells set, and the tutorial's
    observed K ~ 0.06 (:data:`pinfivebar.tutorial.account.OBSERVED_K`). It once wrote a
    threshold of 0.045 by hand, "consistent with" the tutorial's 0.06.
    """
    from pinfivebar.tutorial.account import OBSERVED_K

    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = "\n".join(cell.source for cell in nb.cells if cell.cell_type == "code")
    set_by_code = {float(x) for x in CODE_NUMBER.findall(code)} | {OBSERVED_K}
    story, inside = [], False
    for text in markdown(nb):
        numbers = [int(n) for n, _ in HEADING.findall(text)]
        if numbers:
            inside = numbers[0] in (6, 7)
        if inside:
            story.append(text)
    assert len(story) > 5
    stated = [float(x) for text in story for x in PROSE_GAIN.findall(text)]
    assert stated, "no gain in the story's prose (the pattern is wrong?)"
    computed = sorted({x for x in stated if x not in set_by_code})
    assert computed == [], f"gains in the prose that no cell sets: {computed}"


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
