"""Sphinx configuration of the gearpipe API reference (``make docs``)."""
import os
import sys
from pathlib import Path

import gearpipe

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the page generators (_cli_page.py, _constants_page.py) beside this file

project = "gearpipe"
author = "gearpipe developers"
copyright = "gearpipe developers"
release = version = gearpipe.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
]

root_doc = "index"
exclude_patterns = ["_build", "api/_constants"]  # the latter are included by the stage pages
templates_path = []
html_theme = "alabaster"
html_static_path = []
html_theme_options = {"page_width": "1100px", "sidebar_width": "230px"}

# Members in each sub-package's ``__all__`` order (the signal flow, not the alphabet).
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_typehints = "none"  # the numpydoc sections give the types; signatures stay readable
autoclass_content = "class"

# The class page lists its methods through autodoc; numpydoc's own member tables would need
# autosummary stub pages for every method.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
# Types stay plain text: cross-referencing them would need the numpy and Python inventories
# (intersphinx), which an offline build cannot fetch.
numpydoc_xref_param_type = False

# The walk-through notebook, executed at build time so its figures are in the page. It runs at
# the notebook's small size, which keeps the whole build within a few minutes on 2 cores.
os.environ.setdefault("GEARPIPE_NOTEBOOK_SMALL", "1")
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True


def _skip_foreign(app, what, name, obj, skip, options):
    """Leave out what scikit-learn's base classes add (``set_fit_request`` and the like)."""
    if callable(obj) and what == "class":
        module = getattr(obj, "__module__", "") or ""
        if not module.startswith("gearpipe"):
            return True
    return None


def _write_generated_pages(app):
    from _cli_page import write_cli_page
    from _constants_page import constants, write_constants_pages
    from sphinx.util import logging

    write_cli_page(HERE / "cli.rst")
    write_constants_pages(HERE / "api" / "_constants", STAGES_WITH_CONSTANTS)
    for page in sorted((HERE / "api").glob("*.rst")):  # a stage that gains constants must show them
        if constants(page.stem) and page.stem not in STAGES_WITH_CONSTANTS:
            logging.getLogger(__name__).warning(
                "gearpipe.%s exports constants: add it to STAGES_WITH_CONSTANTS in conf.py and include "
                "_constants/%s.rst in api/%s.rst", page.stem, page.stem, page.stem)


#: The stage pages that include a generated list of their constants.
STAGES_WITH_CONSTANTS = ("simulate", "io", "decompose", "features", "project", "models", "transfer", "gap")


def setup(app):
    app.connect("autodoc-skip-member", _skip_foreign)
    app.connect("builder-inited", _write_generated_pages)
