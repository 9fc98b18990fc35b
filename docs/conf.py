"""Sphinx configuration of the spacemanip documentation (``make docs``).

The pages that hold numbers are generated at build time: the gallery runs
``examples/*.py`` (sphinx-gallery), the notation table and the key reference
are written from ``generated/MANIFEST.json`` and the packaged TOML files into
``docs/_autogen/`` (not tracked) before Sphinx reads the sources.

The site reads offline: MathJax comes from the npm registry at the version
``docs/package-lock.json`` pins (``npm ci --prefix docs``, which ``make docs``
runs) and is copied into the site's ``_static/mathjax/``; no page loads
anything from another host (``tests/test_docs_site.py`` checks the built site
in headless Chromium with the network off).
"""

from __future__ import annotations

import os
import shutil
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
exclude_patterns = [
    "_build",
    "node_modules",
    "_autogen/*.md",
    "performance/*.md",
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    # An earlier build's computation times (write_computation_times is off below: that page loads from CDNs).
    "sg_execution_times.rst",
    "auto_examples/sg_execution_times.rst",
]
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
    "within_subsection_order": "FileNameSortKey",  # plot_1 ... plot_5, in the order they build on each other
    "write_computation_times": False,  # its page loads jQuery and DataTables from CDNs: the site must read offline
}
os.environ.setdefault("SPACEMANIP_EXAMPLES_SHORT", os.environ.get("SPACEMANIP_DOCS_SHORT", "0"))

html_theme = "pydata_sphinx_theme"
html_title = f"spacemanip {release}"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
html_static_path = ["_static"]
html_css_files = ["spacemanip.css"]  # long code names wrap in their column

# MathJax 3 from docs/node_modules (npm ci --prefix docs), bundled into the site: no CDN.
MATHJAX = HERE / "node_modules" / "mathjax"
# Its combined TeX-to-HTML build, and what that build loads on demand: TeX extensions, fonts, the menu, the
# accessibility explorer and its speech rules.  The other combined builds are left out.
MATHJAX_PARTS = ("tex-chtml.js", "input", "output", "ui", "a11y", "sre", "adaptors")
if not (MATHJAX / "es5" / "tex-chtml.js").is_file():
    raise RuntimeError(f"{MATHJAX} is missing: run `npm ci --prefix docs` (make docs does) to fetch MathJax")
mathjax_path = "mathjax/tex-chtml.js"  # relative: inside the site's _static/


def _bundle_mathjax(app, exception) -> None:
    """Copy MathJax into the built site's ``_static/mathjax`` (with its licence) once the pages are written."""
    if exception is not None or app.builder.format != "html":
        return
    target = Path(app.outdir) / "_static" / "mathjax"
    shutil.rmtree(target, ignore_errors=True)
    target.mkdir(parents=True)
    for part in MATHJAX_PARTS:
        source = MATHJAX / "es5" / part
        (shutil.copytree if source.is_dir() else shutil.copy2)(source, target / part)
    shutil.copy2(MATHJAX / "LICENSE", target / "LICENSE")


def setup(app) -> None:
    app.connect("build-finished", _bundle_mathjax)
