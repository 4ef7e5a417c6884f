"""Folder fits on a Dask cluster: each target's bytes travel with its jobs.

A worker of a real cluster cannot read the client's files, and a local one
runs in another working folder (a relative path names nothing there). So the
client reads each measured file once, scatters its bytes to the cluster, and
each job writes them to a private temporary file on its worker, fits it and
deletes it. The worker returns the fit as a dictionary; reports (JSON, PNG,
HTML, exports) are written by the client, into the client's folder.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path


def read_target(path) -> bytes:
    """The bytes of a measured file, read on the client (errors name the file)."""
    p = Path(path)
    try:
        return p.read_bytes()
    except OSError as e:
        raise OSError(e.errno, f"cannot read the fit target: {e.strerror}", os.fspath(p)) from None


def remote_job(job: dict, data: bytes) -> dict:
    """One fit on a worker, of `data` (the target file's bytes); the result names the client's path."""
    from .fit import _job

    with tempfile.TemporaryDirectory(prefix="gonio-fit-") as d:
        local = Path(d) / Path(job["target"]).name
        local.write_bytes(data)
        out = _job({**job, "target": os.fspath(local), "report_dir": None})
    out["target"] = job["target"]
    out.pop("report", None)
    return out


def result_from_dict(d: dict):
    """A FitResult rebuilt from its `to_dict()` (keys it does not declare are ignored)."""
    from .fit import FitResult

    names = {f.name for f in dataclasses.fields(FitResult) if not f.name.startswith("_")}
    return FitResult(**{k: v for k, v in d.items() if k in names})


def save_report(job: dict, out: dict) -> dict:
    """Write the report of a fit that ran elsewhere, into the job's report folder (on the client)."""
    if not job.get("report_dir") or "failed" in out:
        return out
    d = Path(job["report_dir"]) / f"{Path(job['target']).stem}__{job['model']}"
    result_from_dict(out).save(d, html=job.get("html", True), png=job.get("png", True), refit=job.get("refit", True))
    return {**out, "report": os.fspath(d)}


def run_on_dask(client, jobs: list, bar=None) -> list:
    """Every job on the cluster of `client`, in order; one result dict per job."""
    from dask.distributed import as_completed

    blobs = {t: client.scatter(read_target(t), hash=False) for t in dict.fromkeys(j["target"] for j in jobs)}
    futs = [client.submit(remote_job, {**j, "report_dir": None}, blobs[j["target"]], pure=False) for j in jobs]
    index = {f.key: i for i, f in enumerate(futs)}
    results: list = [None] * len(jobs)
    for f in as_completed(futs):
        i = index[f.key]
        results[i] = save_report(jobs[i], f.result())
        if bar is not None:
            bar.update(1)
    return results
