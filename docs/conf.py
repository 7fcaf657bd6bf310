"""Sphinx configuration of the flexbase documentation (``make docs``; built with -W: a warning fails)."""

import flexbase

project = "flexbase"
author = "the flexbase developers"
release = version = flexbase.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.doctest",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinxarg.ext",
]

# docs/ also holds SPEC.md (the specification of record) and the figures the pages show.
exclude_patterns = ["_build", "SPEC.md"]
root_doc = "index"
html_theme = "alabaster"
html_static_path = []

autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types and units
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

# Examples in pages and docstrings run with `make docs` and tests/cli/test_docs.py.
doctest_global_setup = "import numpy as np\nimport flexbase"

smartquotes_action = "qe"  # quotes and ellipses only: "--at" in the CLI's help stays two hyphens
