"""`gonio fit` on a file and on a folder (process pool), and fit_many on a
Dask LocalCluster."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

import gonio
from gonio import measured
from gonio.cli import main
from gonio.fit import fit_many, table

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = SHARED / "data" / "measured"
RGL_FILES = sorted(DATA.glob("*.bsdf")) if DATA.is_dir() else []
needs_data = pytest.mark.skipif(not RGL_FILES, reason=f"RGL test materials not found in {DATA} (../shared absent)")


@pytest.fixture(scope="module")
def merl_dir(tmp_path_factory):
    """Two MERL files with known content, made by the project (no ../shared needed)."""
    d = tmp_path_factory.mktemp("merl")
    measured.write_merl(gonio.load({"type": "diffuse", "reflectance": [0.6, 0.4, 0.2]}), d / "orange.binary")
    measured.write_merl(gonio.load({"type": "diffuse", "reflectance": 0.1}), d / "dark.binary")
    (d / "notes.txt").write_text("not a material")
    return d


def test_cli_one_file_writes_report(tmp_path, merl_dir, capsys):
    out = tmp_path / "rep"
    rc = main(["fit", str(merl_dir / "orange.binary"), "--model", "diffuse", "--samples", "800", "--starts", "1", "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "orange.binary" in text and "rms" in text
    rep = json.loads((out / "report.json").read_text())
    np.testing.assert_allclose(rep["params"]["reflectance"], [0.6, 0.4, 0.2], rtol=1e-3)
    assert (out / "lobes.png").stat().st_size > 10_000 and (out / "report.html").exists()
    assert "re-fitted" in _gltf_notes(out)[-1]


def _gltf_notes(report: Path) -> list:
    (gltf,) = (report / "exports").glob("*.gltf")
    return json.loads(gltf.read_text())["materials"][0]["extras"]["gonio"]["notes"]


def test_cli_no_refit_keeps_the_mapped_exports(tmp_path, merl_dir):
    """--no-refit reaches the reports of a folder fit: the glTF export is the mapping's, not re-fitted."""
    out = tmp_path / "plain"
    rc = main(["fit", str(merl_dir), "--model", "diffuse", "--samples", "600", "--starts", "1", "--workers", "1",
               "--no-png", "--no-refit", "-o", str(out)])
    assert rc == 0
    reports = [p for p in out.iterdir() if p.is_dir()]
    assert len(reports) == 2
    for rep in reports:
        assert not any("re-fitted" in n for n in _gltf_notes(rep))


def test_cli_folder_fits_every_file_and_model(tmp_path, merl_dir, capsys):
    out = tmp_path / "tab"
    rc = main(["fit", str(merl_dir), "--model", "diffuse", "--model", "oren_nayar" if "oren_nayar" in {m["name"] for m in gonio.models()} else "diffuse",
               "--samples", "600", "--starts", "1", "--workers", "2", "--no-png", "-o", str(out)])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    assert {Path(r["target"]).name for r in res} == {"orange.binary", "dark.binary"}
    assert all("failed" not in r for r in res)
    tab = (out / "table.md").read_text()
    assert tab.count("\n") >= 4 and "orange.binary" in tab and "dark.binary" in tab
    for r in res:
        if r["model"] == "diffuse":
            assert r["error"]["rms"] < 1e-4


def test_cli_errors(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "none.bsdf"), "--model", "diffuse"]) == 2
    assert "none.bsdf" in capsys.readouterr().err
    (tmp_path / "x.binary").write_bytes(b"\0" * 20)
    assert main(["fit", str(tmp_path / "x.binary"), "--model", "difuse"]) == 2
    assert "difuse" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["fit", str(empty), "--model", "diffuse"]) == 2


def test_fit_many_on_a_dask_local_cluster(merl_dir):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            res = fit_many(sorted(merl_dir.glob("*.binary")), ["diffuse"], samples=600, starts=1, scheduler=client, progress=False)
    assert len(res) == 2 and all("failed" not in r for r in res)
    by = {Path(r["target"]).name: r for r in res}
    np.testing.assert_allclose(by["dark.binary"]["params"]["reflectance"], [0.1] * 3, rtol=1e-3)
    assert "dark.binary" in table(res)


@needs_data
def test_cli_on_rgl_file(tmp_path, capsys):
    rc = main(["fit", str(RGL_FILES[0]), "--model", "diffuse", "--samples", "600", "--starts", "1", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)[0]
    assert r["model"] == "diffuse" and r["error"]["rms"] > 0
