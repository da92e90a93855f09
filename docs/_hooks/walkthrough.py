"""MkDocs hook: put ``notebooks/walkthrough.ipynb`` on the site as ``walkthrough.ipynb``.

The notebook stays where the tests and the README expect it (``notebooks/``, outside
``docs_dir``); this hook adds it to the site's files before mkdocs-jupyter turns
notebooks into pages (which it does in its own ``on_files``, at the default priority).
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "walkthrough.ipynb"


@event_priority(100)
def on_files(files: Files, config) -> Files:
    """Add the walkthrough notebook to the documentation files."""
    files.append(File(NOTEBOOK.name, src_dir=str(NOTEBOOK.parent), dest_dir=config.site_dir,
                      use_directory_urls=config.use_directory_urls))
    return files
