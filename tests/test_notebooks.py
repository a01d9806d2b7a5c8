"""The notebooks under notebooks/ run top to bottom on short settings, and git holds no outputs.

Each notebook is executed with nbclient in a fresh kernel of this Python (a kernelspec
written for the test, so a stray system-wide ``python3`` kernel cannot be picked up), with
``TWIN_NOTEBOOK_QUICK=1`` (short runs) and ``TWIN_NOTEBOOK_OUT`` in the test's temporary
folder, the kernel's working directory there too: nothing is written into the repository.
``MUJOCO_GL`` and ``TWIN_CACHE`` (the conftest's per-session cache) pass through to the kernel.
One test per notebook, so ``pytest -n 2`` spreads them over the workers.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
CELL_TIMEOUT_S = 300
KERNEL_NAME = "twin-notebook-test"


def test_the_four_notebooks_are_there():
    names = [p.name for p in NOTEBOOKS]
    for stem in ("01_quick_start", "02_dissertation_reproduced", "03_direct_sensing_vs_encoder", "04_analyses"):
        assert f"{stem}.ipynb" in names, f"notebooks/{stem}.ipynb is missing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_no_outputs_stored(path):
    """Committed notebooks carry no outputs, execution counts or execution metadata (plain JSON:
    this check needs nothing beyond the standard library)."""
    nb = json.loads(path.read_text())
    assert nb.get("nbformat") == 4, f"{path.name}: not an nbformat 4 notebook"
    dirty = []
    for i, cell in enumerate(nb["cells"]):
        if cell.get("cell_type") != "code":
            continue
        if cell.get("outputs"):
            dirty.append(f"cell {i}: outputs")
        if cell.get("execution_count") is not None:
            dirty.append(f"cell {i}: execution_count")
        if "execution" in cell.get("metadata", {}):
            dirty.append(f"cell {i}: execution timing metadata")
    assert not dirty, (f"{path.name} stores outputs ({', '.join(dirty[:5])}); clear it before committing "
                       "(notebooks/README.md, 'Keeping outputs out of git')")


@pytest.fixture(scope="session")
def kernel_name(tmp_path_factory):
    """A kernelspec running this interpreter, put first on JUPYTER_PATH."""
    pytest.importorskip("ipykernel", reason="ipykernel comes with the test extras")
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL_NAME
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "twin notebook test", "language": "python"}))
    old = os.environ.get("JUPYTER_PATH")
    os.environ["JUPYTER_PATH"] = os.pathsep.join([str(root)] + ([old] if old else []))
    yield KERNEL_NAME
    if old is None:
        os.environ.pop("JUPYTER_PATH", None)
    else:
        os.environ["JUPYTER_PATH"] = old


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, kernel_name, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat", reason="nbformat comes with the test extras")
    nbclient = pytest.importorskip("nbclient", reason="nbclient comes with the test extras")
    nbformat.validate(nbformat.read(path, as_version=4))
    monkeypatch.setenv("TWIN_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("TWIN_NOTEBOOK_OUT", str(tmp_path / "out"))
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name=kernel_name,
                                     resources={"metadata": {"path": str(tmp_path)}})
    t0 = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name} failed after {time.perf_counter() - t0:.0f} s:\n{exc}", pytrace=False)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, f"{path.name}: error outputs {[e.get('ename') for e in errors]}"
    # every notebook writes something under TWIN_NOTEBOOK_OUT and shows a figure (or, for a
    # notebook whose sections are all guarded, says that it skipped them)
    assert any((tmp_path / "out").rglob("*")), f"{path.name} wrote nothing under TWIN_NOTEBOOK_OUT"
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    skipped = [o for o in outputs if "skipped" in str(o.get("data", {}).get("text/markdown", "")).lower()]
    assert images or skipped, f"{path.name} displayed no figure"
    # the committed file is untouched (nbclient executed a copy in memory)
    assert not any(c.get("outputs") for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code")
