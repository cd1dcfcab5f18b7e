"""Sphinx configuration of drifter's documentation site: ``python -m sphinx -W -b html docs site``.

The pages are the Markdown files of this folder (MyST); :file:`index.md` lists them, the
API reference (:file:`api.md`) is autodoc with numpydoc.
"""

from drifter import __version__

project = "drifter"
author = "drifter developers"
release = version = __version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "numpydoc", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "examples", "figures"]

myst_heading_anchors = 3
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()
html_theme = "alabaster"
html_static_path: list[str] = []
