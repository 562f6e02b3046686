"""Sphinx configuration of the casadi-oed documentation (built by tests/test_docs.py)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

# Import the packages from this source tree even when it is not installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import casadi_oed

project = "casadi-oed"
author = "casadi-oed developers"
copyright = "casadi-oed developers, MIT licence"
release = casadi_oed.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "plaintext_math",  # docs/_ext: the docstrings' plain-text math read as reST
]
# No intersphinx: the build runs offline in CI.

root_doc = "index"
exclude_patterns = ["_build"]
templates_path: list[str] = []
html_theme = "alabaster"
html_static_path: list[str] = []
html_theme_options = {"description": "Least costly experiment design for control"}
html_title = f"casadi-oed {release}"

# Unresolved cross-references stay plain text (no intersphinx for numpy, control, ...).
nitpicky = False
default_role = "code"

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_class_signature = "mixed"
autodoc_preserve_defaults = True

# numpydoc renders the Parameters/Returns sections; the members are listed by
# autodoc's own ``:members:`` option in the API pages, so no member tables here.
numpydoc_show_class_members = False
numpydoc_show_inherited_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

math_number_all = False
highlight_language = "text"  # literal blocks in docstrings are plain-text math
