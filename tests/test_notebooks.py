"""Every notebook in notebooks/ runs top to bottom (nbclient, fresh kernel) in its quick
mode (JAXCLUNK_QUICK=1: small grids, short horizon) and shows at least one figure."""

import os
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


#: Notebooks whose quick run is long enough (minutes: several compiled gradient programs)
#: to leave them to `-m slow` and keep the default run within the CI budget.
SLOW = {"sensitivity.ipynb": "≈ 7.5 min: six compiled gradient, sweep and exact programs"}


@pytest.mark.timeout(900)
@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW else p
                                  for p in NOTEBOOKS], ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_quick(path, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("JAXCLUNK_QUICK", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend shows figures
    nb = nbformat.read(path, as_version=4)
    # run in a scratch directory: figures the notebook writes (out/...) land there
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors, errors
    images = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
        if o.output_type in ("display_data", "execute_result") and "image/png" in o.get("data", {})
    ]
    assert images, f"{path.name} produced no image output"


def test_notebooks_found():
    assert NOTEBOOKS, "no notebooks in notebooks/"
