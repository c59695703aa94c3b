"""Sphinx configuration of the gearloss documentation (``make docs``; CI builds it with -W).

The validation table is generated at build time from :func:`gearloss_core.analysis.validation.validate`
(the same computation ``gearloss validate`` prints) into ``_generated/validation_table.rst``.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gearloss_core import __version__  # noqa: E402

project = "gearloss"
author = "gearloss maintainers"
copyright = "gearloss maintainers, Apache-2.0"
version = release = __version__

extensions = ["sphinx.ext.autodoc", "numpydoc"]
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_mock_imports: list[str] = []
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []
nitpicky = False

GENERATED = Path(__file__).resolve().parent / "_generated"


def _escape(text: str) -> str:
    """Plain text as reStructuredText (no markup, substitutions or references)."""
    for ch in "\\`*|_":
        text = text.replace(ch, "\\" + ch)
    return text


def _rst_table(header, rows) -> str:
    """A list-table directive (cells are literal text)."""
    out = [".. list-table::", "   :header-rows: 1", ""]
    for row in [header, *rows]:
        cells = [_escape(str(c).replace("\n", " ")) or " " for c in row]
        out.append(f"   * - {cells[0]}")
        out.extend(f"     - {c}" for c in cells[1:])
    return "\n".join(out) + "\n"


def write_validation_table(app=None) -> None:
    """``_generated/validation_table.rst``: every row ``gearloss validate`` prints."""
    from gearloss_core.analysis.validation import validate

    rep = validate()
    rows = []
    for item in rep.items:
        verdict = {True: "yes", False: "**miss**", None: "–"}[item.agrees]
        if item.calibrated:
            verdict += " (fitted)"
        rows.append((item.description, item.paper, item.ours, item.difference, verdict))
    GENERATED.mkdir(exist_ok=True)
    text = (f"Loss model ``{rep.model}``, loss allocation ``{rep.loss_allocation}``.\n\n"
            + _rst_table(("item", "paper", "ours", "difference", "agrees"), rows))
    (GENERATED / "validation_table.rst").write_text(text)


def escape_bars(app, what, name, obj, options, lines) -> None:
    """The docstrings write math as plain text, with |x| for absolute values; in reStructuredText
    |x| is a substitution. Escape the bars (not in table lines) before numpydoc parses them."""
    for k, line in enumerate(lines):
        stripped = line.strip()
        table_row = stripped.startswith("+") or (stripped.startswith("| ")
                                                  and stripped.endswith(" |"))
        if "|" in line and not table_row:
            lines[k] = line.replace("|", "\\|")


def setup(app):
    app.connect("builder-inited", write_validation_table)
    app.connect("autodoc-process-docstring", escape_bars, priority=400)  # before numpydoc
