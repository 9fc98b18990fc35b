"""Sphinx configuration of the spacemanip documentation (``make docs``).

The pages that hold numbers are generated at build time: the gallery runs
``examples/*.py`` (sphinx-gallery), the notation table and the key reference
are written from ``generated/MANIFEST.json`` and the packaged TOML files into
``docs/_autogen/`` (not tracked) before Sphinx reads the sources.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # autogen.py
sys.path.insert(0, str(HERE.parent))  # the checkout first (spacemanip, and gain_design/ as spacemanip.gain_design)

import autogen  # noqa: E402

from spacemanip import __version__  # noqa: E402

autogen.write_all(HERE / "_autogen")

project = "spacemanip"
author = "the spacemanip authors"
copyright = "the spacemanip authors, MIT licence"
version = release = __version__

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.intersphinx",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
# Included by other pages, not pages themselves: the generated tables and the committed bench table.
exclude_patterns = ["_build", "_autogen/*.md", "performance/*.md", "auto_examples/*.ipynb", "auto_examples/*.py"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

# numpydoc: the docstrings are the reference; no auto-generated member tables (autodoc lists the members).
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc sections give the types, with their units
intersphinx_mapping = {}

sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # every gallery script runs at build time
    "ignore_pattern": r"/paper_case/",  # examples/paper_case/ is C (make example)
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "matplotlib_animations": False,
    "show_memory": False,
    "min_reported_time": 1,
}
os.environ.setdefault("SPACEMANIP_EXAMPLES_SHORT", os.environ.get("SPACEMANIP_DOCS_SHORT", "0"))

html_theme = "pydata_sphinx_theme"
html_title = f"spacemanip {release}"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
html_static_path: list[str] = []
