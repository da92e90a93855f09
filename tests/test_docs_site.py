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
import shutil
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


#: Pages whose code takes seconds (time-optimal planning, collocation, on both backends):
#: slow half.
SLOW_PAGES = {"how-to/fastest-cycle.md", "how-to/haptics.md", "how-to/crossing.md"}


@pytest.mark.usefixtures("backend")
@pytest.mark.parametrize("page", [
    pytest.param(page, marks=pytest.mark.slow) if page in SLOW_PAGES else page
    for page in PAGES_WITH_CODE])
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


def mkdocs_config() -> dict:
    """mkdocs.yml as a dict."""
    import yaml

    return yaml.safe_load((REPO / "mkdocs.yml").read_text(encoding="utf-8"))


def test_no_link_to_a_repository_that_does_not_exist():
    """The site links to no repository: the project has none public (it once linked to
    github.com/pinfivebar/pinfivebar, which does not exist)."""
    config = mkdocs_config()
    assert "repo_url" not in config and "repo_name" not in config and "edit_uri" not in config


#: A remote address: what an offline page cannot load.
REMOTE = re.compile(r"^(?:[a-z][a-z0-9+.-]*:)?//", re.I)


def test_the_maths_renderer_is_bundled():
    """Every script and stylesheet of the site is a file of docs/, the MathJax bundle with
    every font it loads, and the theme asks for no web fonts: the maths renders offline.

    The pages once loaded MathJax from a CDN, so that offline they showed raw TeX.
    """
    config = mkdocs_config()
    assets = [*config.get("extra_javascript", []), *config.get("extra_css", [])]
    assets = [a if isinstance(a, str) else a["path"] for a in assets]
    assert [a for a in assets if REMOTE.match(a)] == []
    assert [a for a in assets if not (DOCS / a).is_file()] == []
    bundle = DOCS / "javascripts" / "mathjax" / "tex-mml-chtml.js"
    assert "javascripts/mathjax/tex-mml-chtml.js" in assets
    fonts = sorted(set(re.findall(r"MathJax_[A-Za-z0-9-]+\.woff", bundle.read_text(
        encoding="utf-8"))))
    assert len(fonts) > 10
    folder = bundle.parent / "output" / "chtml" / "fonts" / "woff-v2"
    assert [f for f in fonts if not (folder / f).is_file()] == []
    assert (bundle.parent / "LICENSE").is_file()
    assert config["theme"].get("font") is False
    jupyter = next(p["mkdocs-jupyter"] for p in config["plugins"]
                   if isinstance(p, dict) and "mkdocs-jupyter" in p)
    assert not REMOTE.match(jupyter.get("custom_mathjax_url", ""))


@pytest.mark.slow
def test_pages_load_nothing_from_the_network(site):
    """No built page has a script, stylesheet or font from another host."""
    remote = re.compile(r"<(?:script|link|img)\b[^>]*\b(?:src|href)=\"((?:https?:)?//[^\"]+)\"")
    found = {}
    for page in site.rglob("*.html"):
        text = page.read_text(encoding="utf-8")
        # Links to other sites are fine (<a href>); resources the page loads are not.
        loads = [url for url in remote.findall(text)
                 if not re.search(r"rel=\"(?:canonical|alternate)\"", text[
                     max(0, text.find(url) - 200):text.find(url)])]
        if loads:
            found[page.relative_to(site).as_posix()] = sorted(set(loads))
    assert found == {}


@pytest.mark.slow
def test_maths_renders_without_a_network(site, tmp_path):
    """In headless Chromium with every host unreachable, MathJax typesets a page's maths."""
    chromium = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                     if shutil.which(n)), None)
    if chromium is None:
        pytest.skip("no Chromium")
    for source in ("explanations/sampled-loop-stability.md", "walkthrough.ipynb"):
        page = built_page(site, source)
        done = subprocess.run(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu",
             "--disable-background-networking", "--host-resolver-rules=MAP * ~NOTFOUND",
             f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=15000",
             "--dump-dom", page.resolve().as_uri()],
            capture_output=True, text=True, timeout=180)
        dom = done.stdout
        typeset = dom.count("<mjx-container")
        assert typeset >= 5, f"{source}: {typeset} formulas typeset\n{done.stderr[-2000:]}"
