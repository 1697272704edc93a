"""Sphinx configuration of the dosctl site (builds offline: no intersphinx).

Build from the repository root::

    uv run --group docs sphinx-build -W --keep-going -n -b html docs docs/_build/html

Before Sphinx reads the sources, :func:`dosctl_docs.generate` writes ``docs/_generated/``:
the API pages from ``__all__``, the paper's label index (checked: the build fails on a label
without an entry or an entry naming something that does not exist), and the tables computed
from runs of the code.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path[:0] = [str(ROOT), str(DOCS), str(DOCS / "_ext")]
os.environ.setdefault("MPLBACKEND", "Agg")

import dosctl_docs  # noqa: E402

import dosctl  # noqa: E402

dosctl_docs.generate(DOCS)

project = "dosctl"
author = "dosctl developers"
release = version = dosctl.__version__
copyright = "dosctl developers"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
    "dosctl_docs",
]
templates_path = ["_templates"]
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints", "_templates"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# API: autosummary stubs from the generated module pages; types from the annotations
autosummary_generate = True
autosummary_imported_members = True
autodoc_typehints = "none"
autodoc_default_options = {"member-order": "bysource"}
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()
add_module_names = False

# notebooks: rendered with their committed outputs, never executed here
nb_execution_mode = "off"
nb_output_stderr = "remove"
myst_enable_extensions = ["colon_fence", "dollarmath", "amsmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

nitpicky = True
# names of other projects (no intersphinx inventory is fetched: the site builds offline)
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|pandas|pd|matplotlib|control|scipy|qpsolvers|proxsuite)(\..*)?"),
    (r"py:.*", r"(enum|concurrent|collections|typing|pathlib|os|io)\..*"),
    (r"py:.*", r"(ndarray|array_like|DataFrame|Figure|Axes|StateSpace|Path|callable)"),
]

html_theme = "alabaster"
html_title = f"dosctl {release}"
html_static_path: list[str] = []
