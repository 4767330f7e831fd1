"""Sphinx configuration of harness's documentation (MyST Markdown pages and the docstrings).

Build: ``.venv/bin/sphinx-build -W -b html docs docs/_build/html`` (CI builds it with warnings as
errors). The reference pages in ``reference/`` (options, columns, commands) are generated from
the code before each build (:mod:`harness.cli.reference`), so they cannot drift."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness._version import __version__  # noqa: E402

project = "harness"
author = "the harness authors"
copyright = "2026, the harness authors"  # noqa: A001 (Sphinx's name)
release = version = __version__

extensions = ["myst_parser", "sphinx.ext.autodoc"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3
# The committed results folders hold reports made by the harness, read as files, not pages.
exclude_patterns = ["_build"]
# Three committed result files (tables made by scripts/) open without a heading; they are
# reached from the results pages' links, not from a table of contents.
suppress_warnings = ["toc.no_title"]
html_theme = "alabaster"
# The committed reports are reached from the results pages, not listed in the sidebar.
html_theme_options = {"sidebar_includehidden": False}
html_title = f"harness {release}"
autodoc_member_order = "bysource"
autodoc_typehints = "description"


def _reference(app):
    from harness.cli.reference import write_reference

    write_reference(Path(app.srcdir) / "reference")


def setup(app):
    app.connect("builder-inited", _reference)
