"""Folder fits on a Dask cluster whose worker runs in another folder: the
targets' bytes travel with the jobs, and the reports are written by the client."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import gonio
from gonio import fit as F
from gonio import measured

distributed = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """One worker process, its working folder moved away from the client's."""
    elsewhere = tmp_path_factory.mktemp("worker-cwd")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        with distributed.Client(c) as client:
            client.run(os.chdir, str(elsewhere))
            yield client


@pytest.fixture
def relative_targets(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("data").mkdir()
    measured.write_merl(gonio.load({"type": "diffuse", "reflectance": [0.6, 0.4, 0.2]}), "data/orange.binary")
    measured.write_merl(gonio.load({"type": "diffuse", "reflectance": 0.1}), "data/dark.binary")
    return [Path("data/dark.binary"), Path("data/orange.binary")]


def test_relative_targets_fail_without_shipping(cluster, relative_targets):
    """The situation of the bug: the worker cannot see the client's relative path."""
    job = {"target": os.fspath(relative_targets[0]), "model": "diffuse", "samples": 400, "starts": 1}
    out = cluster.submit(F._job, job, pure=False).result()
    assert "FileNotFoundError" in out["failed"]


def test_folder_fit_on_dask_ships_the_files_and_reports_here(cluster, relative_targets, tmp_path):
    res = F.fit_many(relative_targets, ["diffuse"], samples=600, starts=1, scheduler=cluster, progress=False,
                     report_dir="reports", png=False)
    assert all("failed" not in r for r in res), res
    assert [r["target"] for r in res] == [os.fspath(t) for t in relative_targets]
    np.testing.assert_allclose(res[0]["params"]["reflectance"], [0.1] * 3, rtol=1e-3)
    np.testing.assert_allclose(res[1]["params"]["reflectance"], [0.6, 0.4, 0.2], rtol=1e-3)
    rep = tmp_path / "reports" / "orange__diffuse" / "report.json"
    assert json.loads(rep.read_text())["target"] == "data/orange.binary"
    assert gonio.load_fit(rep).params == res[1]["params"]
    assert {e["format"] for e in json.loads(rep.read_text())["exports"]} >= {"json", "xml", "gltf", "openpbr"}


def test_cli_relative_folder_on_dask(cluster, relative_targets, capsys):
    from gonio.cli import main

    addr = cluster.scheduler.address
    assert main(["fit", "data", "--model", "diffuse", "--samples", "400", "--starts", "1", "--scheduler", addr, "--no-png", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert {Path(r["target"]).name for r in res} == {"dark.binary", "orange.binary"} and all("failed" not in r for r in res)


def test_unreadable_target_is_named(cluster, tmp_path):
    with pytest.raises(OSError, match="missing.binary"):
        F.fit_many([tmp_path / "missing.binary"], ["diffuse"], scheduler=cluster, progress=False)
