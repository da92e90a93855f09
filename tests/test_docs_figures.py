"""The README's figures are what ``docs/make_figures.py`` draws from today's code.

``python docs/make_figures.py --check`` rebuilds every figure's description (its
artists' data and styles; see the script's docstring) and compares it with the one
stored in the committed PNG. This test runs that command, and checks that the check
fails, naming the figure, when a figure is stale, undescribed or unexpected.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "docs" / "make_figures.py"
FIGURES = REPO / "docs" / "figures"


def make_figures():
    """The script as a module (it is not part of the package)."""
    spec = importlib.util.spec_from_file_location("make_figures", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_check(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--check", "--out", str(folder)],
                          capture_output=True, text=True, timeout=600, cwd=REPO)


@pytest.mark.slow
@pytest.mark.usefixtures("backend")
def test_committed_figures_are_up_to_date():
    done = run_check(FIGURES)
    assert done.returncode == 0, f"{done.stderr}\n(run `python docs/make_figures.py`)"


def test_readme_shows_the_figures():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for name in make_figures().FIGURES:
        assert f"](docs/figures/{name}.png)" in readme, name
    for target in __import__("re").findall(r"\]\((docs/[^)]+\.png)\)", readme):
        assert (REPO / target).is_file(), target


@pytest.mark.slow
@pytest.mark.usefixtures("backend")
def test_check_names_stale_figures(tmp_path):
    from PIL import Image, PngImagePlugin

    module = make_figures()
    folder = tmp_path / "figures"
    shutil.copytree(FIGURES, folder)
    # A line of the gain sweep in another colour: the description no longer matches.
    png = folder / "gain_sweep.png"
    description = module.stored_description(png)
    description["axes"][0]["lines"][0]["color"] = "#ff0000ff"
    info = PngImagePlugin.PngInfo()
    info.add_text(module.KEY, json.dumps(description))
    with Image.open(png) as image:
        image.load()
        image.save(png, pnginfo=info)
    # A figure without a description, and a PNG the script does not draw.
    with Image.open(folder / "endpoint_path.png") as image:
        image.load()
        image.save(folder / "endpoint_path.png")
    shutil.copy(folder / "scene.png", folder / "extra.png")
    done = run_check(folder)
    assert done.returncode == 1
    assert f"{folder / 'gain_sweep.png'} is stale: .axes[0].lines[0].color: '#ff0000ff' != " \
           in done.stderr
    assert f"{folder / 'endpoint_path.png'}: has no 'pinfivebar-figure' description" \
           in done.stderr
    assert f"{folder / 'extra.png'}: not drawn by docs/make_figures.py" in done.stderr
    for fresh in ("joint_angles", "workspace_tutorial", "workspace_dextar", "scene"):
        assert fresh not in done.stderr


@pytest.mark.parametrize(("stored", "fresh", "same"), [
    (0.45215, 0.45215 * (1 + 1e-9), True),  # round-off
    (0.45215, 0.4567, False),  # a change of 1 %
    (1e-9, 2e-9, True),  # both nothing, within the absolute tolerance
    ("K = 0.0910", "K = 0.0911", True),  # a number printed one digit off
    ("K = 0.0910", "K = 0.0950", False),
    ("100 Hz loop", "1 kHz loop", False),
    ({"a": [1, 2]}, {"a": [1, 2, 3]}, False),
])
def test_tolerances(stored, fresh, same):
    assert (make_figures()._differences(stored, fresh) == []) is same
