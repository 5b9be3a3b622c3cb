"""Sphinx configuration of the wfc3gwcs documentation.

Build: ``sphinx-build -W -b html docs docs/_build/html`` (``pip install ".[docs]"``).
The tutorials in ``tutorials/`` are Jupyter notebooks stored without outputs; they are
executed during the build (``nb_execution_mode = "auto"``, a failing cell fails the
build) and, separately, by ``python -m pytest`` through nbmake. Pass
``-D nb_execution_mode=off`` for a quick build that does not run them.
"""

from __future__ import annotations

import os
import sys

import matplotlib

matplotlib.use("Agg")

sys.path.insert(0, os.path.abspath(".."))

import wfc3gwcs

project = "wfc3gwcs"
author = "wfc3gwcs developers"
copyright = "2026, wfc3gwcs developers"
release = wfc3gwcs.__version__
version = release

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "matplotlib.sphinxext.plot_directive",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "jupyter_execute"]
root_doc = "index"

# MyST: $...$ maths, ::: fences, header anchors for cross-page links.
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# Notebooks: stored without outputs, executed at build time; an error fails the build.
nb_execution_mode = "auto"
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_merge_streams = True

# API reference: numpydoc docstrings, no per-member stub pages.
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"
autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# Figures drawn from the package itself when the documentation is built.
plot_include_source = True
plot_html_show_source_link = False
plot_html_show_formats = False
plot_formats = [("png", 90)]
plot_rcparams = {"figure.max_open_warning": 0}

intersphinx_mapping = {}  # offline builds: no remote inventories

html_theme = "furo"
html_title = f"wfc3gwcs {release}"
html_static_path = []
