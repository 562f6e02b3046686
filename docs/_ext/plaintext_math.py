"""Read the toolbox's plain-text-math docstrings as reStructuredText, unchanged at the source.

The docstrings write mathematics as plain text (docs/conventions.rst): ``|T(θ)|`` is a
modulus, displayed formulas are indented blocks aligned with spaces, and a few
docstrings group their extended summary under headings of their own. Read
literally as reST, ``|x|`` is a substitution reference, an aligned display is an
"unexpected indentation" and numpydoc drops a section it does not know. Rather
than edit every module for the documentation (and conflict with the engineers
working on them), this extension adapts the text when autodoc reads it, before
numpydoc:

1. a block indented deeper than the paragraph before it (after a blank line)
   becomes a literal block, so displays keep their alignment — unless the
   paragraph already ends with ``::``, is a directive, or the block is a list or
   a doctest;
2. a numpydoc-style heading that numpydoc does not know becomes a ``rubric``, so
   its text stays in the extended summary instead of being dropped;
3. every ``|`` outside literal blocks, directives and backquoted spans is escaped.

:func:`adapt` is a pure function on the docstring's lines; ``tests/test_docs.py``
exercises it through the build.
"""

from __future__ import annotations

import inspect
import re
import warnings
from typing import Any

#: Sections numpydoc parses (capitalised as numpydoc does).
NUMPYDOC_SECTIONS = frozenset(
    {
        "Parameters",
        "Returns",
        "Yields",
        "Receives",
        "Raises",
        "Warns",
        "Other Parameters",
        "Attributes",
        "Methods",
        "See Also",
        "Notes",
        "Warnings",
        "References",
        "Examples",
    }
)

_BLOCK_IS_MARKUP = re.compile(r"^\s*([-*+•]\s|\d+[.)]\s|#\.\s|\.\.\s|>>>|:[\w -]+:|=+\s)")
_UNDERLINE = re.compile(r"^\s*-{3,}\s*$")
_BACKQUOTED = re.compile(r"(``.+?``|:[\w:.-]+:`[^`]*`|`[^`]*`_{0,2})")
_BAR = re.compile(r"(?<!\\)\|")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def _numpydoc_title(line: str) -> str:
    return " ".join(word.capitalize() for word in line.strip().split(" "))


def _leading_unknown_headings(lines: list[str]) -> list[int]:
    """Line numbers of the numpydoc-style headings numpydoc does not know that come
    before its first known section (after one, they would fall into that section)."""
    found = []
    for i, (line, following) in enumerate(zip(lines, [*lines[1:], ""], strict=True)):
        if line.strip() and _UNDERLINE.match(following):
            if _numpydoc_title(line) in NUMPYDOC_SECTIONS:
                break
            found.append(i)
    return found


def _rubrics(lines: list[str]) -> list[str]:
    """Unknown leading headings → ``.. rubric::`` (their text stays in the summary)."""
    headings = set(_leading_unknown_headings(lines))
    out: list[str] = []
    skip = False
    for i, line in enumerate(lines):
        if skip:  # the underline
            skip = False
        elif i in headings:
            out += [" " * _indent(line) + ".. rubric:: " + line.strip(), ""]
            skip = True
        else:
            out.append(line)
    return out


def _literal_lines(lines: list[str]) -> tuple[list[str], set[int]]:
    """Turn deeper-indented displays into literal blocks; return the literal line numbers."""
    out: list[str] = []
    literal: set[int] = set()
    paragraph_indent: int | None = None  # indentation of the last non-blank line
    paragraph_first = ""  # first line of the current/last paragraph
    paragraph_last = ""
    block_indent: int | None = None  # inside a literal/directive block deeper than this
    previous_blank = True
    for line in lines:
        if not line.strip():
            out.append(line)
            if block_indent is not None:
                literal.add(len(out) - 1)
            previous_blank = True
            continue
        indent = _indent(line)
        if block_indent is not None:
            if indent > block_indent:
                out.append(line)
                literal.add(len(out) - 1)
                previous_blank = False
                continue
            block_indent = None
        deeper = paragraph_indent is not None and indent > paragraph_indent
        if previous_blank and deeper:
            opens_block = paragraph_last.rstrip().endswith("::")
            directive = paragraph_first.lstrip().startswith(".. ")
            if opens_block or directive or not _BLOCK_IS_MARKUP.match(line):
                if not (opens_block or directive):
                    out += [" " * paragraph_indent + "::", ""]
                block_indent = paragraph_indent
                out.append(line)
                literal.add(len(out) - 1)
                previous_blank = False
                continue
        if previous_blank:
            paragraph_first = line
        paragraph_last = line
        paragraph_indent = indent
        previous_blank = False
        out.append(line)
        if line.lstrip().startswith(".. ") and line.rstrip().endswith("::"):
            # A one-line directive whose content follows without a blank line.
            paragraph_first = line
    return out, literal


def _escape_bars(line: str) -> str:
    parts = _BACKQUOTED.split(line)
    # split() with one group alternates text, span, text, span, ...
    return "".join(part if k % 2 else _BAR.sub(r"\\|", part) for k, part in enumerate(parts))


def adapt(lines: list[str], numpydoc_object: bool = True) -> list[str]:
    """The docstring ``lines`` as reST that renders like the plain text reads."""
    if numpydoc_object:
        lines = _rubrics(lines)
    lines, literal = _literal_lines(lines)
    return [line if k in literal else _escape_bars(line) for k, line in enumerate(lines)]


def _process(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = adapt(lines, numpydoc_object=what != "module")


def _quiet_numpydoc(app: Any, what: str, name: str, obj: Any, *args: Any) -> None:
    """numpydoc's signature hook re-reads the raw ``__doc__`` and warns about the
    headings :func:`_rubrics` keeps as rubrics: silence exactly those warnings."""
    doc = inspect.getdoc(obj) if what != "module" else None
    if not doc:
        return
    lines = doc.splitlines()
    for i in _leading_unknown_headings(lines):
        message = f"Unknown section {_numpydoc_title(lines[i])} in the docstring of"
        warnings.filterwarnings("ignore", message=re.escape(message), category=UserWarning)


def setup(app: Any) -> dict[str, Any]:
    # Before numpydoc (priority 500), so that numpydoc sees the adapted text.
    app.connect("autodoc-process-docstring", _process, priority=400)
    app.connect("autodoc-process-signature", _quiet_numpydoc, priority=400)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
