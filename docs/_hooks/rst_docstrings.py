r"""Griffe extension: the reStructuredText bits of pinfivebar's docstrings, as Markdown.

The docstrings are Google style (``Args:``, ``Returns:``, ``Raises:``), read by
mkdocstrings as Markdown, but they cross-reference with Sphinx roles
(``:func:`~pinfivebar.simulate```) and write display maths as ``.. math::`` blocks, as
pink does. Before the docstrings are parsed this extension rewrites

- a role ``:func:`~a.b.c``` as the code ``c`` (``a.b.c`` without the ``~``, a leading
  ``.`` dropped), and ``:math:`x``` as inline maths ``\(x\)``;
- a ``.. math::`` block (on the directive's line or indented below it) as a ``$$`` block
  for ``pymdownx.arithmatex``;
- a paragraph ending in ``::`` (an indented literal block follows) as ending in ``:``;
  Markdown shows the indented block as code;
- the body of a numbered item, indented by 3 spaces under ``1. `` as reST has it, by 4
  as Python-Markdown needs it (else nested lists and blocks fall out of the item).

``help()`` and the source keep the docstrings as written.
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|mod|meth|attr|data|exc|obj|const):`(~?)([^`]+)`")
_MATH_ROLE = re.compile(r":math:`([^`]+)`")
_MATH_DIRECTIVE = re.compile(r"^(\s*)\.\. math::\s*(.*)$")
_LITERAL = re.compile(r"(?<=\S)::$", re.M)
_NUMBERED = re.compile(r"^(\s*)\d+\. ")


def _role(match: re.Match) -> str:
    tilde, target = match.groups()
    target = target.lstrip(".")
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _math_blocks(lines: list[str]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(lines):
        match = _MATH_DIRECTIVE.match(lines[i])
        if not match:
            out.append(lines[i])
            i += 1
            continue
        base, first = match.groups()
        body = [first] if first.strip() else []
        i += 1
        while i < len(lines) and (not lines[i].strip() or _indent(lines[i]) > len(base)):
            body.append(lines[i])
            i += 1
        while body and not body[-1].strip():
            body.pop()
        while body and not body[0].strip():
            body.pop(0)
        depth = min((_indent(line) for line in body[1 if first.strip() else 0:]
                     if line.strip()), default=0)
        text = [body[0].strip()] if first.strip() else []
        text += [line[depth:] for line in body[1 if first.strip() else 0:]]
        out += ["", f"{base}$$"] + [f"{base}{line}" if line else "" for line in text]
        out += [f"{base}$$", ""]
    return out


def _numbered_items(lines: list[str]) -> list[str]:
    out: list[str] = []
    base = None  # indentation of the current numbered item's number
    for line in lines:
        match = _NUMBERED.match(line)
        if match:
            base = len(match.group(1))
        elif base is not None and line.strip():
            if _indent(line) >= base + 3:
                line = " " + line
            else:
                base = None
        out.append(line)
    return out


def markdown_docstring(text: str) -> str:
    """The docstring ``text`` with its roles and math directives in Markdown."""
    text = _MATH_ROLE.sub(lambda m: f"\\({m.group(1)}\\)", text)
    text = _ROLE.sub(_role, text)
    lines = _numbered_items(text.split("\n"))
    if ".. math::" in text:
        lines = _math_blocks(lines)
    return _LITERAL.sub(":", "\n".join(lines))


class RstDocstrings(griffe.Extension):
    """Rewrite each object's docstring as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        """Rewrite ``obj``'s docstring, before anything parses it."""
        if obj.docstring is not None:
            obj.docstring.value = markdown_docstring(obj.docstring.value)
