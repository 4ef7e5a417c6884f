"""The example notebooks run from top to bottom (nbclient, a fresh kernel) and
show their pictures inline: every notebook's outputs hold PNG images, and
none holds an error."""

import pytest

from conftest import REPO

NOTEBOOKS = sorted((REPO / "examples").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_and_shows_pictures(path, tmp_path):
    nbformat = pytest.importorskip("nbformat", reason="make test installs nbclient (the [test] extra)")
    nbclient = pytest.importorskip("nbclient", reason="make test installs nbclient (the [test] extra)")
    nb = nbformat.read(path, as_version=4)
    # outputs are not committed: the notebook is run here, in a scratch folder
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), f"{path.name}: clear its outputs before committing"
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    pngs = [o for o in outputs if "image/png" in o.get("data", {})]
    # load (the BSDF's lobes), plot, fit (the fitted BSDF), render: four pictures at least
    assert len(pngs) >= 4, f"{path.name}: {len(pngs)} inline pictures"


def test_there_are_notebooks():
    assert NOTEBOOKS, "examples/ has no notebook"
