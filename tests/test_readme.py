"""The README's examples print what the README shows.

Every Python block of ``README.md`` that is followed by an "Output" paragraph and a code
block runs, in order, in one namespace, on each backend, and must print exactly that
block. (The account of the tutorial's instability and the onset table, which take a
whole tutorial run to compute, are checked in ``tests/tutorial/test_app.py``.)
"""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
#: A Python block, then "Output ...:" and the block of what it prints.
EXAMPLE = re.compile(r"```python\n((?:(?!```).)*?)```\s*\nOutput[^\n]*:\s*\n```\n((?:(?!```).)*?)```",
                     re.S)


def examples() -> list[tuple[str, str]]:
    return EXAMPLE.findall(README.read_text(encoding="utf-8"))


def test_the_readme_has_examples_with_output():
    """The pattern finds the short example and the worked solution's replay."""
    codes = [code for code, _ in examples()]
    assert len(codes) >= 2
    assert any("pf.simulate(robot, controller)" in code for code in codes)
    assert any("instability_onset" in code for code in codes)


@pytest.mark.usefixtures("backend")
def test_readme_examples_print_what_the_readme_shows(tmp_path, monkeypatch):
    """Each example prints its output block exactly (a closure residual, say, is not
    printed as a number of round-off that changes with the backend)."""
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__main__"}
    for number, (code, expected) in enumerate(examples()):
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            exec(compile(code, f"README.md, example {number}", "exec"), namespace)
        assert printed.getvalue() == expected, f"README.md, example {number}"
