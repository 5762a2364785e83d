"""The tutorial notebook (python/examples/tutorial.ipynb) runs, and is
committed without outputs.

It is executed headless with nbclient on a fresh ``python3`` kernel (the
interpreter running pytest, so the installed wheel), with the current
directory set to a temporary directory that holds symlinks ``configs``,
``weights``, ``examples``, ``docs`` and ``python`` to the repository's: the
notebook's relative paths resolve, and the file it writes (``run.mcap``)
lands there, not in the repository. A cell that raises fails the test with
that cell's source and traceback.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest

# python/tests/test_notebook.py -> the repository root.
ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK = ROOT / "python" / "examples" / "tutorial.ipynb"

#: The repository directories the notebook sees in its working directory.
LINKED = ("configs", "weights", "examples", "docs", "python")

#: Seconds a cell may run (the whole notebook takes a few seconds).
CELL_TIMEOUT = 120

INSTALL = "pip install nbclient ipykernel nbformat matplotlib"


def _require(module: str):
    """``module``, imported; a failure (not a skip) naming the install line
    when it is missing: scripts/test.sh installs these, so a missing one is
    a broken environment, not an optional test."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        missing = str(e)
    pytest.fail(f"the notebook test needs {module} ({missing}): {INSTALL}", pytrace=False)


def _raw() -> dict:
    return json.loads(NOTEBOOK.read_text(encoding="utf-8"))


def test_notebook_is_committed_without_outputs():
    nb = _raw()
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code, "the notebook has no code cells"
    dirty = [
        (i, c.get("execution_count"), len(c.get("outputs", [])))
        for i, c in enumerate(nb["cells"])
        if c["cell_type"] == "code" and (c.get("execution_count") is not None or c.get("outputs"))
    ]
    assert not dirty, (
        "code cells (index, execution_count, outputs) carry results; clear them before "
        f"committing (jupyter nbconvert --clear-output --inplace {NOTEBOOK.name}): {dirty}"
    )
    assert nb["metadata"]["kernelspec"]["name"] == "python3"


def test_notebook_is_valid_nbformat():
    nbformat = _require("nbformat")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)


def test_notebook_runs(tmp_path, monkeypatch):
    nbformat = _require("nbformat")
    nbclient = _require("nbclient")
    _require("ipykernel")
    _require("matplotlib")
    from nbclient.exceptions import CellExecutionError

    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    # The kernel's IPython profile and connection file stay out of $HOME.
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / ".ipython"))
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path / ".jupyter-runtime"))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    start = time.monotonic()
    failure = None
    try:
        client.execute()
    except CellExecutionError as e:
        # The message holds the failing cell's source and its traceback
        # (IPython's colours removed).
        failure = re.sub(r"\x1b\[[0-9;]*m", "", str(e))
    if failure is not None:
        pytest.fail(f"{NOTEBOOK.relative_to(ROOT)}: a cell raised:\n{failure}", pytrace=False)
    elapsed = time.monotonic() - start
    print(f"tutorial.ipynb ran in {elapsed:.1f} s")

    code = [c for c in nb.cells if c.cell_type == "code"]
    # Every code cell ran, in order, and none printed an error.
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    # The plots were drawn (the inline backend: PNG outputs, no display).
    images = [o for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 2, f"expected the notebook's two figures, got {len(images)} images"
    # Its file went to the working directory given, not the repository.
    assert (tmp_path / "run.mcap").is_file()
