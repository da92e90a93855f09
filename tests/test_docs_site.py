"""The documentation site builds, strictly, and its pages say what the code does.

``mkdocs build --strict`` runs as a subprocess of this interpreter from the repository
root (it fails on any warning: a broken link or cross-reference, a docstring mkdocstrings
cannot read, a notebook cell that raises). The walkthrough notebook is executed by the
build, in a ``python3`` kernel of this interpreter. The site does not depend on the
backend, so it is built once, in the compiled half of the suite, with the backend left
to ``"auto"`` as for anyone who builds it.

Every Python block of the pages runs too, in order, one namespace per page, on each
backend; a block followed by a ``text`` block must print exactly that text.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pinfivebar

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
#: A Python block, and the ``text`` block of its output when one follows it directly.
BLOCK = re.compile(r"```python\n((?:(?!```).)*?)```(?:\s*\n```text\n((?:(?!```).)*?)```)?", re.S)
PAGES_WITH_CODE = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")
                         if "```python" in p.read_text(encoding="utf-8"))


def nav_pages(nav) -> list[str]:
    """The source files of every page in the ``nav`` of mkdocs.yml, in order."""
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, dict):
        return [page for value in nav.values() for page in nav_pages(value)]
    return [page for item in nav for page in nav_pages(item)]


def built_page(site: Path, source: str) -> Path:
    """The HTML file built from a page source (directory URLs: ``a/b.md`` -> ``a/b/``)."""
    stem = source.rsplit(".", 1)[0]
    if stem == "index" or stem.endswith("/index"):
        return site / stem.removesuffix("index") / "index.html"
    return site / stem / "index.html"


@pytest.fixture(scope="module")
def site(backend, tmp_path_factory) -> Path:
    """The site built by ``mkdocs build --strict`` into a temporary folder."""
    if backend != "compiled":
        pytest.skip("the site does not depend on the backend: built once, in the compiled "
                    "half of the suite")
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocs_jupyter")
    from ipykernel.kernelspec import install

    prefix = tmp_path_factory.mktemp("kernel")
    install(kernel_name="python3", prefix=str(prefix))
    env = dict(os.environ, JUPYTER_PATH=str(prefix / "share" / "jupyter"),
               NO_MKDOCS_2_WARNING="1")
    env.pop("PINFIVEBAR_BACKEND", None)
    out = tmp_path_factory.mktemp("site")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(out)], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, (
        f"mkdocs build --strict failed ({time.perf_counter() - start:.0f} s):\n"
        f"{done.stderr[-6000:]}")
    return out


@pytest.mark.slow
def test_every_page_is_built(site):
    """Each page of the nav is in the site, and each Markdown file of docs/ is in the nav."""
    import yaml

    config = yaml.safe_load((REPO / "mkdocs.yml").read_text(encoding="utf-8"))
    pages = nav_pages(config["nav"])
    missing = [page for page in pages if not built_page(site, page).is_file()]
    assert missing == []
    sources = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md"))
    assert sorted(set(sources) - set(pages)) == []
    assert not (site / "make_figures").exists() and not (site / "make_figures.py").exists()


@pytest.mark.slow
def test_walkthrough_is_rendered_with_its_outputs(site):
    """The notebook page shows the executed notebook: its text, outputs and figures."""
    html = built_page(site, "walkthrough.ipynb").read_text(encoding="utf-8")
    assert "Question 1" in html and "minimum-jerk" in html
    figures = len(re.findall(r'<img[^>]+src="data:image/png;base64,', html))
    assert figures >= 10, f"expected the notebook's figures as PNG outputs, got {figures}"
    assert "pinfivebar 0.1.0 on Pinocchio" in html  # the first cell's printed output
    assert "Traceback" not in html


@pytest.mark.slow
def test_api_reference_documents_the_public_names(site):
    """The API page has an entry for every name in ``pinfivebar.__all__``."""
    html = built_page(site, "reference/index.md").read_text(encoding="utf-8")
    assert 'id="pinfivebar.simulate"' in html
    missing = [name for name in pinfivebar.__all__ if f'id="pinfivebar.{name}"' not in html]
    assert missing == [], f"no API entry (a docstring?) for {missing}"
    control = built_page(site, "reference/control.md").read_text(encoding="utf-8")
    assert 'id="pinfivebar.control.stability.critical_gain"' in control


@pytest.mark.slow
def test_figures_are_on_the_site(site):
    """The committed figures the pages show are copied to the site."""
    html = built_page(site, "index.md").read_text(encoding="utf-8")
    shown = re.findall(r'<img[^>]+src="(figures/[^"]+\.png)"', html)
    assert "figures/endpoint_path.png" in shown
    assert all((site / path).is_file() for path in shown)


@pytest.mark.usefixtures("backend")
@pytest.mark.parametrize("page", PAGES_WITH_CODE)
def test_page_code_runs_and_prints_what_the_page_shows(page, tmp_path, monkeypatch):
    """Each Python block of a page runs, in order, and prints the output shown under it."""
    text = (DOCS / page).read_text(encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__main__"}
    for number, match in enumerate(BLOCK.finditer(text)):
        code, expected = match.groups()
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            exec(compile(code, f"{page}, block {number}", "exec"), namespace)
        if expected is not None:
            assert printed.getvalue() == expected, f"{page}, block {number}"
