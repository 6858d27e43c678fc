"""Sphinx configuration of the cobot7 documentation site (built by `python3 dev.py docs`).

Sphinx + MyST Markdown + Furo, the Farama projects' stack (Gymnasium, Gymnasium-Robotics): the
pages stay Markdown files that GitHub also renders, autodoc reads the public API's docstrings, and
the generated pages (docs/_ext/cobot7_docs.py) are written before the build reads them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

from cobot7_env import __version__  # noqa: E402  (after the path: the extension sits beside this file)

project = "cobot7"
author = "the cobot7 authors"
copyright = "the cobot7 authors, MIT licence"
release = version = __version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "cobot7_docs"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_ext", "results/**", "generated/reproduce/**"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 4
# The docs name repository files (`cobot7_env/data/cobot7.toml`) in code spans, not links; a link
# to a file that is not a page is a broken link (tests/test_docs_links.py checks them too).
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_inherit_docstrings = False  # the Gymnasium base docstrings are not this project's (nor valid reST)

html_theme = "furo"
html_title = f"cobot7 {release}"
html_static_path: list[str] = []
html_show_sourcelink = False

#: COBOT7_DOCS_MEDIA=0 (the quick build of the default suite): no GIFs, no reproduction run;
#: the image check is then the full build's (`python3 dev.py docs`).
cobot7_media = os.environ.get("COBOT7_DOCS_MEDIA", "1") != "0"
if not cobot7_media:
    suppress_warnings = ["image.not_readable"]
