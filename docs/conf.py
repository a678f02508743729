"""Sphinx configuration of the fracctl documentation.

Build (warnings are errors)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

Environment: ``FRACCTL_DOCS_NOTEBOOKS=off`` skips executing the notebooks (they are rendered
without outputs); ``FRACCTL_DOCS_EXECUTED_NOTEBOOKS=DIR`` renders the executed copies in DIR
(with their outputs; the test suite passes those its notebook tests executed) instead of
executing the notebooks again; ``FRACCTL_DOCS_EXAMPLES=reuse`` keeps the command outputs of an
earlier build in ``docs/_generated/examples`` instead of running the commands again;
``FRACCTL_DOCS_GENERATE=off`` skips every generated part (for builds of other sources).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

import fracctl  # noqa: E402

project = "fracctl"
author = "fracctl developers"
copyright = "fracctl developers"  # noqa: A001
release = fracctl.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
    "fracctl_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "_generated/examples/**/summary.md", "**/.ipynb_checkpoints"]
nitpicky = False

# --- API reference: pages written by fracctl_docs from fracctl.__all__ and the submodules ----
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# a public name without a docstring fails the build (GL08), as does a malformed docstring
numpydoc_validation_checks = {"GL08"}
numpydoc_validation_exclude = {r"\.__init__$", r"\.__post_init__$"}

# --- Markdown and notebooks ----------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "off" if os.environ.get("FRACCTL_DOCS_NOTEBOOKS") == "off" else "force"
# notebooks executed already (their outputs kept) are rendered as they are; the guide pages'
# code cells are executed in every case
if os.environ.get("FRACCTL_DOCS_EXECUTED_NOTEBOOKS"):
    nb_execution_excludepatterns = ["_generated/notebooks/*"]
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_execution_in_temp = True
nb_merge_streams = True
# the notebooks' quick mode (shorter horizons, budgets and sample counts) for the rendered pages
os.environ["FRACCTL_NOTEBOOK_QUICK"] = "1"
os.environ.setdefault("MPLBACKEND", "Agg")

# --- HTML ----------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"fracctl {release}"
html_static_path: list[str] = []
