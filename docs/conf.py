"""Sphinx configuration of the rrins-mj documentation site.

Build: ``python3 -m sphinx -W --keep-going -b html docs docs/_build/html`` (the ``docs`` extra).
"""

from __future__ import annotations

import warnings

import rrins_mj

# The Gymnasium environments' docstrings follow Gymnasium's own sections (Action Space,
# Observation Space, Rewards, ...), which numpydoc does not know: it warns and leaves them out
# of the API page (the README and docs/method.md describe the environments).
warnings.filterwarnings("ignore", message="Unknown section", category=UserWarning,
                        module="numpydoc")

project = "rrins-mj"
author = "rrins-mj maintainers"
release = rrins_mj.__version__
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
]

# The scenario TOML reference (docs/guide/simulate.md) is generated at build time from the
# loader's field table (rrins_mj.io.scenario_fields) by the local extension docs/_ext/.
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent / "_ext"))
extensions.append("scenario_reference")
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
exclude_patterns = ["_build", "CHANGELOG.md", "*.json"]
numpydoc_show_class_members = False
autosummary_generate = False
autodoc_typehints = "none"

html_theme = "pydata_sphinx_theme"
html_title = f"rrins-mj {release}"
html_theme_options = {
    "navigation_depth": 2, "show_toc_level": 2,
    # the gallery's pages are code and its output, as wide as the script's lines: they get the
    # whole width instead of a column of section links beside them
    "secondary_sidebar_items": {**{d: ["page-toc", "sourcelink"]
                                   for d in ("*", "guide/*", "results/*", "api/*")},
                                "auto_examples/*": []},
}
autodoc_inherit_docstrings = False

# --- Example gallery (sphinx-gallery) ----------------------------------------------------------
# Every script in docs/gallery/ runs at each build; its page, figure, notebook and script go to
# docs/auto_examples/ (generated: ignored by git, left out of the wheel). An example that raises
# fails the build, and the run times land in sg_execution_times.rst.
extensions.append("sphinx_gallery.gen_gallery")
sphinx_gallery_conf = {
    "examples_dirs": ["gallery"],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"\.py$",
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("matplotlib",),
    "abort_on_example_error": True,
    "run_stale_examples": True,        # run every example at every build, changed or not
    "remove_config_comments": True,
    "write_computation_times": True,
}
# the gallery's sources are scripts; only the generated pages are read
exclude_patterns += ["gallery", "auto_examples/*.ipynb", "auto_examples/*.py",
                     "auto_examples/*.zip"]
