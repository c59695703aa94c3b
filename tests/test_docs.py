"""The documentation builds with warnings as errors, its validation table is the one
``gearloss validate`` computes, and no file of the project points at a document outside it."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ros_helpers import REPO_ROOT

import numpydoc  # noqa: F401,E402  (extra installed by make setup: missing is a failure)
import sphinx  # noqa: F401,E402


def test_docs_build_without_warnings(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", str(REPO_ROOT / "docs"), str(tmp_path / "html")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-5000:]
    for page in ("index", "getting_started", "guide_node", "guide_bags", "guide_library",
                 "transmission_file", "model", "ros_setup", "api", "development"):
        assert (tmp_path / "html" / f"{page}.html").is_file(), page
    # the validation table: one row per item of the report, generated at build time
    from gearloss_core.analysis.validation import validate

    report = validate()
    html = (tmp_path / "html" / "model.html").read_text()
    generated = (REPO_ROOT / "docs" / "_generated" / "validation_table.rst").read_text()
    assert generated.count("\n   * - ") == len(report.items) + 1    # + header row
    for item in report.items:
        assert item.ours.split()[0] in html, item.key
    # API reference from the docstrings
    api = (tmp_path / "html" / "api.html").read_text()
    assert "TransmissionModel" in api and "decode" in api


OUTSIDE = ("DESIGN.md", "README_NODE.md", "published-formulas.md", "zf8hp.md", "shared/")


def test_no_reference_to_documents_outside_the_repository():
    files = subprocess.run(["git", "ls-files"], cwd=REPO_ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    hits = []
    for name in files:
        path = REPO_ROOT / name
        if name == "tests/test_docs.py" or path.suffix in (".mcap", ".png", ".npz", ".csv"):
            continue
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        hits += [f"{name}: {needle}" for needle in OUTSIDE if needle in text]
    assert not hits, hits
