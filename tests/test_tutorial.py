"""The tutorial: ``examples/tutorial.ipynb`` runs end to end and matches its script.

``examples/tutorial.py`` (jupytext percent format) is the source of truth; the notebook is
generated from it (``jupytext --to ipynb examples/tutorial.py``) and committed without
outputs. The run executes the committed notebook in a fresh ``python3`` kernel, which
inherits ``MIRROR_ANALYSIS_CACHE`` from the session fixture of ``conftest.py``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "tutorial.py"
NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"


def _cells(notebook: Any) -> list[tuple[str, str]]:
    return [(cell.cell_type, cell.source) for cell in notebook.cells]


def _text(cell: Any) -> str:
    """Everything a code cell printed or displayed as text."""
    parts = []
    for out in cell.get("outputs", []):
        if out["output_type"] == "stream":
            parts.append(out["text"])
        elif "data" in out:
            parts.append(out["data"].get("text/plain", ""))
    return "".join(parts)


def test_notebook_is_the_script() -> None:
    import jupytext
    import nbformat

    script = jupytext.read(SCRIPT)
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    assert _cells(notebook) == _cells(script), (
        "examples/tutorial.ipynb differs from examples/tutorial.py: edit the .py and run "
        "`jupytext --to ipynb examples/tutorial.py`"
    )
    kinds = [kind for kind, _ in _cells(script)]
    assert kinds.count("code") >= 10 and kinds.count("markdown") >= 8
    assert notebook.metadata["kernelspec"]["name"] == "python3"


def test_committed_notebook_has_no_outputs() -> None:
    import nbformat

    notebook = nbformat.read(NOTEBOOK, as_version=4)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code
    assert all(cell.outputs == [] and cell.execution_count is None for cell in code)


@pytest.fixture(scope="module")
def executed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    """The notebook executed once in a fresh kernel whose working folder is empty."""
    import nbformat
    from nbclient import NotebookClient

    workdir = tmp_path_factory.mktemp("tutorial-run")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": workdir}}
    )
    client.execute()  # raises CellExecutionError at the first cell that fails
    return notebook, workdir


def test_tutorial_runs_end_to_end(executed: tuple[Any, Path]) -> None:
    notebook, workdir = executed
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert all(cell.execution_count is not None for cell in code)
    errors = [o for cell in code for o in cell.outputs if o["output_type"] == "error"]
    assert errors == []
    text = "\n".join(_text(cell) for cell in code)
    # the tuning curve of pynapple over the NWB file equals the toolkit's
    assert "pynapple equals the toolkit: True" in text
    assert "read back exactly: True" in text
    # the stimulation drove some units and measured a fraction of changed actions
    found = re.search(r"(\d+) (\w+) units driven; the action changes on ([\d.]+)% of steps", text)
    assert found is not None
    assert int(found.group(1)) > 0 and 0.0 <= float(found.group(3)) <= 100.0
    # pynapple's warning about touching intervals is silenced (and explained in a comment)
    assert "Removing 1 microsecond" not in text
    # the time course and the tuning curve are drawn inline
    images = [o for cell in code for o in cell.outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 2
    # it used the cache folder of the environment and wrote nothing where it ran
    cache = Path(os.environ["MIRROR_ANALYSIS_CACHE"])
    assert f"cache folder: {cache}" in text
    assert any(p.is_file() for p in cache.rglob("*"))
    assert list(workdir.iterdir()) == []
    assert not list(SCRIPT.parent.rglob("*.nwb"))
