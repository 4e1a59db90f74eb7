"""Sphinx configuration of the avc documentation (``python -m sphinx -W -b html docs docs/_build``)."""
from importlib.metadata import PackageNotFoundError, version

project = "avc"
author = "the avc developers"
copyright = "2026, the avc developers"
try:
    release = version("avc")
except PackageNotFoundError:          # building from a tree that was never installed
    release = "0+unknown"
version = release

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]
# numpydoc-style docstrings (Parameters / Returns / Examples) through napoleon
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True             # an Attributes section lists fields; a documented property stays one entry
autodoc_member_order = "bysource"
autodoc_typehints = "none"            # the docstrings state the types and units
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path = []
