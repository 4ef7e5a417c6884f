"""Folder fits on a Dask cluster whose worker runs in another folder: the
targets' bytes travel with the jobs, and the reports are written by the client."""

from __future__ import annotations

import importlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

import gonio
from gonio import measured

F = importlib.import_module("gonio.fit")   # the module (gonio.fit is the function)

distributed = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """One worker process, its working folder moved away from the client's."""
    elsewhere = tmp_path_factory.mktemp("worker-cwd")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        with distributed.Client(c) as client:
            client.run(os.chdir, str(elsewhere))
            yield client


@pytest.fixture(scope="module")
def client_dir(tmp_path_factory):
    """The client's folder, holding data/orange.binary (a MERL table of a known diffuse colour)."""
    d = tmp_path_factory.mktemp("client")
    (d / "data").mkdir()
    measured.write_merl(gonio.load({"type": "diffuse", "reflectance": [0.6, 0.4, 0.2]}), d / "data" / "orange.binary")
    return d


@pytest.fixture
def relative_targets(client_dir, monkeypatch):
    monkeypatch.chdir(client_dir)
    return [Path("data/orange.binary")]


def test_relative_targets_fail_without_shipping(cluster, relative_targets):
    """The situation of the bug: the worker cannot see the client's relative path."""
    job = {"target": os.fspath(relative_targets[0]), "model": "diffuse", "samples": 400, "starts": 1}
    out = cluster.submit(F._job, job, pure=False).result()
    assert "FileNotFoundError" in out["failed"]


def test_folder_fit_on_dask_ships_the_files_and_reports_here(cluster, relative_targets, client_dir):
    res = F.fit_many(relative_targets, ["diffuse", "diffuse"], samples=600, starts=1, scheduler=cluster, progress=False,
                     report_dir="reports", png=False)
    assert all("failed" not in r for r in res), res
    assert [r["target"] for r in res] == ["data/orange.binary"] * 2
    np.testing.assert_allclose(res[0]["params"]["reflectance"], [0.6, 0.4, 0.2], rtol=1e-3)
    rep = client_dir / "reports" / "orange__diffuse" / "report.json"
    assert json.loads(rep.read_text())["target"] == "data/orange.binary"
    assert gonio.load_fit(rep).params == res[0]["params"]
    assert {e["format"] for e in json.loads(rep.read_text())["exports"]} >= {"json", "xml", "gltf", "openpbr"}


def test_cli_relative_folder_on_dask(cluster, relative_targets, capsys):
    from gonio.cli import main

    addr = cluster.scheduler.address
    assert main(["fit", "data", "--model", "diffuse", "--samples", "400", "--starts", "1", "--scheduler", addr, "--no-png", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert [Path(r["target"]).name for r in res] == ["orange.binary"] and "failed" not in res[0]


def test_unreadable_target_is_named(cluster, tmp_path):
    with pytest.raises(OSError, match="missing.binary"):
        F.fit_many([tmp_path / "missing.binary"], ["diffuse"], scheduler=cluster, progress=False)
