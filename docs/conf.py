"""Sphinx configuration: numpydoc API reference and executed notebooks (myst-nb)."""

import shutil
from pathlib import Path

import balsi

project = "balsi"
author = "balsi developers"
release = version = balsi.__version__
copyright = "2026, balsi developers"

extensions = [
    "myst_nb",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    # MathJax 3 bundled with the docs (no CDN): the mathematics renders offline.
    "sphinx-mathjax-offline",
]

# The notebooks live in ../notebooks (outputs cleared in git); they are copied here and
# executed during the build, so the rendered pages show their figures.
HERE = Path(__file__).parent
NOTEBOOKS = HERE.parent / "notebooks"
BUILT = HERE / "notebooks"


def _copy_notebooks(app):
    BUILT.mkdir(exist_ok=True)
    for nb in sorted(NOTEBOOKS.glob("*.ipynb")):
        shutil.copy2(nb, BUILT / nb.name)


def _escape_bars(app, what, name, obj, options, lines):
    """Docstrings write norms as |e|; reST would read those as substitutions."""
    in_doctest = False
    for k, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith(">>>"):
            in_doctest = True
        elif not stripped:
            in_doctest = False
        if not in_doctest and "|" in line:
            lines[k] = line.replace("|", "\\|")


def setup(app):
    app.connect("builder-inited", _copy_notebooks)
    app.connect("autodoc-process-docstring", _escape_bars, priority=400)


nb_execution_mode = "force"
nb_execution_raise_on_error = True
nb_execution_timeout = 600
nb_execution_show_tb = True
nb_merge_streams = True
myst_enable_extensions = ["dollarmath", "amsmath"]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}

autosummary_generate = True
autodoc_default_options = {"members": True, "inherited-members": False, "show-inheritance": True}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
numpydoc_xref_param_type = False

exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints"]
html_theme = "pydata_sphinx_theme"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    # The top bar holds two page links and a "More" menu, so it and the search stay one line at 1280 px.
    "header_links_before_dropdown": 2,
}
# The left sidebar shows the whole site (the theme's section navigation is empty on this
# site's top-level pages, which have no sub-pages).
templates_path = ["_templates"]
html_sidebars = {"**": ["sidebar-site-nav"]}
html_title = "balsi"
html_static_path = ["_static"]
html_css_files = ["wide.css"]  # room for code (the install command) and the notebooks' cells
suppress_warnings = ["mystnb.unknown_mime_type"]
