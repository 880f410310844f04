"""Every notebook in notebooks/ runs headless from top to bottom without an error.

The notebooks are stored without outputs; each is executed with nbclient in a fresh
temporary working directory, on a kernel of the interpreter that runs the tests
(a kernelspec written for the test, so that no other installed "python3" kernel
is picked up), with a fixed hash seed. A notebook that draws random numbers does so
through an explicit, seeded ``rng``. New notebooks are picked up automatically.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import nbclient  # the dev extra installs nbclient, nbformat and ipykernel: a missing one is an error
import nbclient.exceptions
import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
KERNEL = "railstoch-tests"
#: Per-cell limit [s]: far above what any cell needs (each notebook runs in well
#: under 30 s), it only turns a hung kernel into a failure instead of a stalled suite.
CELL_TIMEOUT = 300


@pytest.fixture(scope="module")
def jupyter_env(tmp_path_factory):
    """Kernelspec for this interpreter and private Jupyter/IPython directories."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "data" / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "railstoch tests",
        "language": "python",
    }), encoding="utf-8")
    return {
        "JUPYTER_PATH": str(root / "data"),
        "JUPYTER_DATA_DIR": str(root / "data"),
        "JUPYTER_RUNTIME_DIR": str(root / "runtime"),
        "JUPYTER_CONFIG_DIR": str(root / "config"),
        "IPYTHONDIR": str(root / "ipython"),
        "PYTHONHASHSEED": "0",
        "MPLBACKEND": "module://matplotlib_inline.backend_inline",
    }


def test_there_are_notebooks():
    assert NOTEBOOKS, "notebooks/ holds no notebook"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, cell in enumerate(nb.cells)
             if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)]
    assert not dirty, f"{path.name}: cells {dirty} have stored outputs; clear them before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_headless(path, tmp_path, monkeypatch, jupyter_env):
    for key, value in jupyter_env.items():
        monkeypatch.setenv(key, value)
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name=KERNEL,
        timeout=CELL_TIMEOUT,
        allow_errors=False,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name} failed:\n{exc}", pytrace=False)
    errors = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs
              if o.output_type == "error"]
    assert not errors
