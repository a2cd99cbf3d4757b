"""Sphinx configuration: the Markdown pages of docs/ and an API reference from the docstrings.

Built by ``make docs`` with warnings as errors (and by ``make test``).
"""

import shoal

project = "shoal"
author = "the shoal developers"
release = version = shoal.__version__
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",  # numpydoc-style sections
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
master_doc = "index"
exclude_patterns = ["_build"]
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True  # Attributes sections as fields: no second description of a field
autodoc_typehints = "none"  # the docstrings say the types, in words
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False}
myst_heading_anchors = 3
# links to source files outside the docs tree; re-exports (shoal.Design is shoal.design.Design)
suppress_warnings = ["myst.xref_missing", "ref.python"]
html_theme = "alabaster"


def _plain_bars(app, what, name, obj, options, lines):
    """|x| in a docstring is a norm, not a reST substitution: escape the bars."""
    lines[:] = [line.replace("|", "\\|") for line in lines]


def setup(app):
    """Connect the docstring filter."""
    app.connect("autodoc-process-docstring", _plain_bars)
