"""The documentation: every public name has a numpydoc docstring with examples, every
public name is in the API reference, and the Sphinx site builds with warnings as errors."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

import railstoch
from railstoch import report

DOCS = Path(__file__).resolve().parent.parent / "docs"
EXAMPLES = re.compile(r"^Examples\n--------\n", re.MULTILINE)


def public_objects():
    for module in (railstoch, report):
        for name in module.__all__:
            yield f"{module.__name__}.{name}", getattr(module, name)


PUBLIC_CALLABLES = [(name, obj) for name, obj in public_objects() if callable(obj)]


def test_public_api_is_not_empty():
    # guards the parametrisation below against an import that silently exports nothing
    assert len(PUBLIC_CALLABLES) > 40


@pytest.mark.parametrize("name, obj", PUBLIC_CALLABLES, ids=[n for n, _ in PUBLIC_CALLABLES])
def test_public_callable_has_a_docstring_with_examples(name, obj):
    """Each public function and class documents itself with a runnable Examples section.

    The examples are run by pytest's ``--doctest-modules`` over railstoch/; this test
    makes sure that there is one to run.
    """
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    assert doc.splitlines()[0].strip(), f"{name}: the docstring must start with a one-line summary"
    assert EXAMPLES.search(doc), f"{name}: the docstring has no numpydoc 'Examples' section"
    section = doc[EXAMPLES.search(doc).end():]
    assert ">>> " in section, f"{name}: the Examples section has no doctest"


def documented_names():
    """Names given to autodoc directives in the API reference, fully qualified."""
    text = (DOCS / "api.md").read_text(encoding="utf-8")
    names, module = set(), "railstoch"
    for line in text.splitlines():
        current = re.match(r"\s*\.\. currentmodule:: (\S+)", line)
        if current:
            module = current.group(1)
            continue
        directive = re.match(r"\s*\.\. auto(?:function|class|exception|data):: (\S+)", line)
        if directive:
            names.add(f"{module}.{directive.group(1)}")
    return names


def test_api_reference_names_only_public_objects():
    """The hand-grouped directives of docs/api.md name public objects only.

    Public names that api.md does not mention are appended by docs/conf.py; the
    build test below checks that the built page documents every one.
    """
    public = {name for name, _ in public_objects()}
    assert documented_names() - public == set(), "docs/api.md documents names that are not public"


def test_docs_build_without_warnings(tmp_path):
    """Sphinx builds the site with warnings as errors (-W --keep-going), offline."""
    out, doctrees = tmp_path / "html", tmp_path / "doctrees"
    result = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
         "-d", str(doctrees), str(DOCS), str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, f"sphinx-build failed:\n{result.stderr}\n{result.stdout}"
    api = (out / "api.html").read_text(encoding="utf-8")
    # every public name has its rendered entry (an anchor autodoc gives each object)
    missing = [name for name, _ in public_objects() if f'id="{name}"' not in api]
    assert not missing, f"public names without an entry in the built API reference: {missing}"
    for page in ("index", "installation", "quickstart"):
        assert (out / f"{page}.html").exists(), page


def test_python_blocks_of_the_quick_start_run(tmp_path, monkeypatch):
    """The Python snippets of the quick start run as written (in a temp dir)."""
    page = "quickstart.md"
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
    text = (DOCS / page).read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, re.MULTILINE | re.DOTALL)
    assert len(blocks) >= 2, "the quick start lost its Python examples"
    namespace = {}
    for block in blocks:
        exec(compile(block, f"{page}:python", "exec"), namespace)  # noqa: S102 - our own docs
