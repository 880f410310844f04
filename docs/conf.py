"""Sphinx configuration of the railstoch documentation.

Build (warnings are errors, as in the test suite)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

No network is used at build time: there is no intersphinx inventory to fetch, and
MathJax is only referenced by URL in the generated HTML.
"""

from __future__ import annotations

import re

import railstoch

project = "railstoch"
author = "the railstoch developers"
copyright = "railstoch developers"
release = railstoch.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["README.md", "_build", "**/.ipynb_checkpoints"]

# MyST Markdown: $...$ and $$...$$ math, amsmath environments, anchors for ## headings.
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# autodoc + numpydoc: the docstrings are numpydoc with reST math.
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc Parameters sections carry the types and units
numpydoc_show_class_members = False  # members are listed by autoclass :members: where wanted
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_title = f"railstoch {release}"
html_static_path: list[str] = []
html_theme_options = {
    "description": "Random dynamic loads in railway traction drives",
    "fixed_sidebar": True,
    "page_width": "1180px",  # room for the 100-column code and tables
}

# -- API reference: every name of railstoch.__all__, even one added after api.md was written ----
#
# api.md groups the public names by topic. A public name that it does not mention is
# appended to the page, in a section per defining module, so that the reference is
# always complete (tests/test_docs.py checks the built page against ``__all__``).
_AUTODOC = re.compile(r"^\s*\.\. auto(?:function|class|exception|data|module):: (\S+)", re.MULTILINE)


def _directive(name, obj):
    if isinstance(obj, type) and issubclass(obj, BaseException):
        return f".. autoexception:: {name}"
    if isinstance(obj, type):
        return f".. autoclass:: {name}\n   :members:"
    if callable(obj):
        return f".. autofunction:: {name}"
    return f".. autodata:: {name}\n   :no-value:"


def _complete_api(app, docname, source):
    if docname != "api":
        return
    mentioned = {name.rsplit(".", 1)[-1] for name in _AUTODOC.findall(source[0])}
    by_module = {}
    for name in railstoch.__all__:
        if name not in mentioned:
            obj = getattr(railstoch, name)
            module = getattr(obj, "__module__", None) or "railstoch"
            by_module.setdefault(module if module.startswith("railstoch") else "railstoch", []).append((name, obj))
    parts = []
    for module, members in sorted(by_module.items()):
        directives = "\n".join(_directive(name, obj) for name, obj in members)
        parts.append(f"\n## `{module}`\n\n```{{eval-rst}}\n.. currentmodule:: railstoch\n\n{directives}\n```\n")
    source[0] += "".join(parts)


def setup(app):
    app.connect("source-read", _complete_api)
