"""The explorer's HTTP server: a FastAPI app (its OpenAPI schema at
/openapi.json) serving the page from this package and the numbers the page
plots. Hardening: request bodies are size-capped before they are read,
every request model caps its work, evaluations run a few at a time, files
come only from the data folder or the server's own uploads, and no CORS
header is sent (the browser keeps other sites' pages out)."""

from __future__ import annotations

import base64
import json
import math
import threading
from collections import OrderedDict
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import FastAPI, HTTPException, Query, Request
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool

import gonio

from . import fitting, state, views
from .files import Files, Forbidden
from .limits import Limits
from .schema import (AlbedoOut, AlbedoReq, CheckOut, CheckReq, FilesOut, FresnelOut, FresnelReq, LobeOut, LobeReq, ModelsOut,
                     PolarOut, PolarReq, SliceOut, SliceReq, SphereOut, SphereReq, UploadOut, answers, install)

STATIC = Path(__file__).with_name("static")


class _BodyLimit:
    """ASGI middleware: 413 for a body longer than the route's cap, checked on
    Content-Length and again while the body streams in (chunked uploads),
    before the app sees a byte of it."""

    def __init__(self, app, limits: Limits, hosts):
        self.app, self.limits, self.hosts = app, limits, hosts

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        if self.hosts is not None and _host_of(scope) not in self.hosts:
            # a page of another site that reached us by DNS rebinding names its own host
            return await _reject(send, 0, 400, "unexpected Host header: this server answers to " + ", ".join(sorted(self.hosts)))
        cap = self.limits.max_upload if scope["path"] == "/api/upload" else self.limits.max_body
        for k, v in scope.get("headers", []):
            if k == b"content-length":
                try:
                    too_big = int(v) > cap
                except ValueError:
                    too_big = True
                if too_big:
                    return await _reject(send, cap)
        body = bytearray()
        while True:
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            body += msg.get("body", b"")
            if len(body) > cap:
                return await _reject(send, cap)
            if not msg.get("more_body", False):
                break
        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": bytes(body), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def _host_of(scope) -> str:
    for k, v in scope.get("headers", []):
        if k == b"host":
            h = v.decode("latin-1").strip().lower()
            return h[: h.index("]") + 1] if h.startswith("[") and "]" in h else h.split(":")[0]
    return ""


async def _reject(send, cap, status=413, detail=None):
    body = json.dumps({"detail": detail or f"request body larger than the server's limit of {cap} bytes"}).encode()
    await send({"type": "http.response.start", "status": status, "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
# (model, parameter) of every file parameter: what an upload is for
_FILE_PARAMS = [(m["name"], p["name"]) for m in gonio.models() for p in m["params"] if p["kind"] == "file"]
# every evaluating route: bad input, a forbidden file, a body too large, no free slot
_ERRORS = (400, 403, 413, 503)
_UPLOAD_BODY = {"requestBody": {"required": True, "description": "the file's bytes",
                                "content": {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}}}


def create_app(data_dir=None, limits: Limits | None = None, hosts=LOOPBACK_NAMES) -> FastAPI:
    """The explorer app. `data_dir`: the folder measured files may be chosen
    from; `hosts`: the Host names it answers to (None: any, for a server
    bound to a public interface)."""
    limits = limits or Limits()
    files = Files(data_dir, limits)
    slots = threading.BoundedSemaphore(limits.max_concurrent)
    cache: OrderedDict[str, Any] = OrderedDict()
    cache_lock = threading.Lock()
    checks: dict[str, Any] = {}

    # no /docs or /redoc: their pages load scripts from a CDN; the schema stays at /openapi.json
    app = FastAPI(title="gonio explorer", version=gonio.__version__, docs_url=None, redoc_url=None,
                  description="Evaluate gonio's BSDFs for the explorer page: plane-of-incidence plots, lobes, (θh, θd) slices, albedo, Fresnel curves, a lit sphere, checks.")
    app.state.files = files
    app.state.limits = limits

    @contextmanager
    def slot():
        if not slots.acquire(timeout=limits.queue_timeout):
            raise HTTPException(503, "the server is busy; try again")
        try:
            yield
        finally:
            slots.release()

    def bsdf_of(d: dict):
        """Load (or reuse) the BSDF of a page dictionary; 400/403 name the problem."""
        try:
            resolved = files.resolve_bsdf(d)
        except Forbidden as e:
            raise HTTPException(403, str(e)) from None
        except (ValueError, TypeError) as e:
            raise HTTPException(400, str(e)) from None
        key = json.dumps(resolved, sort_keys=True, default=str)
        with cache_lock:
            if key in cache:
                cache.move_to_end(key)
                return cache[key], key
        try:
            b = gonio.load(resolved)
        except (ValueError, TypeError, OSError) as e:
            raise HTTPException(400, str(e)) from None
        with cache_lock:
            cache[key] = b
            while len(cache) > limits.cache_size:
                cache.popitem(last=False)
        return b, key

    def run(fn, *args):
        with slot():
            try:
                return fn(*args)
            except (ValueError, TypeError) as e:
                raise HTTPException(400, str(e)) from None

    @app.get("/", include_in_schema=False)
    def index():
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    @app.get("/api/models", summary="every model with its parameter declarations", responses=answers(ModelsOut, 400))
    def models():
        return {"models": gonio.models(), "version": gonio.__version__, "features": {"check": hasattr(gonio, "check")},
                "materials": {"ior": gonio.materials.IOR, "metals": sorted(gonio.materials.METALS)}}

    @app.get("/api/files", summary="measured files of the data folder and the uploads", responses=answers(FilesOut, 400))
    def list_files():
        return {"data_dir": str(files.root) if files.root else None, "files": files.listing(), "uploads": files.uploads(), "max_upload": limits.max_upload}

    @app.post("/api/upload", summary="upload a file for a model's file parameter; it is parsed before it is kept",
              responses=answers(UploadOut, 400, 413, 503), openapi_extra=_UPLOAD_BODY)
    async def upload(request: Request, name: str = Query(..., max_length=200, description="the file's name (its extension is kept)"),
                     model: str = Query(..., max_length=64, json_schema_extra={"enum": sorted({m for m, _ in _FILE_PARAMS})}, description="the model that reads it"),
                     param: str = Query("filename", max_length=64, json_schema_extra={"enum": sorted({p for _, p in _FILE_PARAMS})})):
        data = await request.body()
        if not data:
            raise HTTPException(400, "empty upload")
        try:
            decl = gonio.model(model)
        except ValueError as e:
            raise HTTPException(400, str(e)) from None
        if not any(p["name"] == param and p["kind"] == "file" for p in decl["params"]):
            raise HTTPException(400, f"model '{model}' has no file parameter '{param}'")
        def parse():
            # in a worker thread: waiting for a slot and parsing must not block the event loop
            with slot():
                gonio.load({"type": model, param: str(files.resolve_upload(uid))})

        uid = await run_in_threadpool(files.store_upload, data, name)
        try:
            await run_in_threadpool(parse)
        except (ValueError, TypeError, OSError) as e:
            files.drop_upload(uid)
            raise HTTPException(400, f"'{name}' is not a file '{model}' can read: {e}") from None
        return {"ref": "upload:" + uid, "name": name, "size": len(data)}

    @app.post("/api/polar", summary="f in the plane of incidence (signed viewer angle, degrees)", responses=answers(PolarOut, *_ERRORS))
    def polar(r: PolarReq):
        b, _ = bsdf_of(r.bsdf)
        return run(views.polar, b, math.radians(r.theta_i), math.radians(r.phi_i), r.n)

    @app.post("/api/lobe", summary="f over the viewer hemisphere (sphere for BSDFs that transmit)", responses=answers(LobeOut, *_ERRORS))
    def lobe(r: LobeReq):
        b, _ = bsdf_of(r.bsdf)
        return run(views.lobe, b, math.radians(r.theta_i), math.radians(r.phi_i), r.n_theta, r.n_phi)

    @app.post("/api/slice", summary="f over (θh, θd) at one φd", responses=answers(SliceOut, *_ERRORS))
    def slice_(r: SliceReq):
        b, _ = bsdf_of(r.bsdf)
        return run(views.half_diff_slice, b, math.radians(r.phi_d), r.n)

    @app.post("/api/albedo", summary="directional albedo against the viewer's θ", responses=answers(AlbedoOut, *_ERRORS))
    def albedo(r: AlbedoReq):
        b, _ = bsdf_of(r.bsdf)
        return run(views.albedo, b, r.n_theta, r.spp)

    @app.post("/api/fresnel", summary="Fresnel reflectance of an interface against θ", responses=answers(FresnelOut, *_ERRORS))
    def fresnel(r: FresnelReq):
        itf = None
        if r.interface is not None:
            itf = dict(r.interface)
            if itf.get("kind") == "conductor" and "material" in itf:
                try:
                    eta, k = gonio.materials.metal(str(itf["material"]))
                except ValueError as e:
                    raise HTTPException(400, str(e)) from None
                itf.update(eta=eta.tolist(), k=k.tolist(), name=str(itf["material"]))
            elif itf.get("kind") == "dielectric":
                try:
                    e = itf.get("eta", 1.5)
                    itf["eta"] = float(gonio.materials.ior(e)) if isinstance(e, str) else float(e)
                except (ValueError, TypeError) as e:
                    raise HTTPException(400, f"interface.eta: {e}") from None
                if not (1e-3 <= itf["eta"] <= 100):
                    raise HTTPException(400, "interface.eta must be in [0.001, 100]")
            elif itf.get("kind") == "conductor":
                try:
                    for key in ("eta", "k"):
                        v = np.broadcast_to(np.asarray(itf[key], dtype=np.float64), (3,))
                        if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > 100):
                            raise ValueError(f"interface.{key} must be in [0, 100]")
                        itf[key] = v.tolist()
                except (KeyError, ValueError, TypeError) as e:
                    raise HTTPException(400, f"a conductor interface needs 'material' or 'eta' and 'k' (RGB): {e}") from None
            else:
                raise HTTPException(400, "interface.kind must be 'dielectric' or 'conductor'")
        elif r.bsdf is not None:
            b, _ = bsdf_of(r.bsdf)
            itf = views.interface_of(b)
            if itf is None:
                return {"available": False, "message": f"'{b.type}' has no Fresnel interface parameters; choose one"}
        else:
            raise HTTPException(400, "give 'bsdf' or 'interface'")
        itf["inside"] = bool(r.inside or itf.get("inside"))
        out = run(views.fresnel_curve, itf, r.n)
        out["available"] = True
        return out

    @app.post("/api/sphere", summary="a lit sphere, linear RGB float32 (base64, row-major, NaN outside)", responses=answers(SphereOut, *_ERRORS))
    def sphere(r: SphereReq):
        b, _ = bsdf_of(r.bsdf)
        if r.mode == "point" and hasattr(gonio, "render"):
            engine, spp = "gonio.render (direct lighting)", max(r.spp, 4)
            img = run(views.sphere_rendered, b.params, math.radians(r.theta_i), math.radians(r.phi_i), r.res, spp, r.seed)
        else:
            engine, spp = "BSDF evaluation per pixel", r.spp if r.mode == "env" else 1
            img = run(views.sphere, b, math.radians(r.theta_i), math.radians(r.phi_i), r.res, r.spp, r.mode, r.seed)
        return {"res": r.res, "mode": r.mode, "spp": spp, "seed": r.seed, "engine": engine,
                "rgb": base64.b64encode(img.astype("<f4").tobytes()).decode()}

    @app.post("/api/check", summary="gonio.check's report of the BSDF (when this build has gonio.check)", responses=answers(CheckOut, *_ERRORS))
    def check(r: CheckReq):
        b, key = bsdf_of(r.bsdf)
        if not hasattr(gonio, "check"):
            return {"available": False, "message": "this build of gonio has no gonio.check"}
        if key not in checks:
            rep = run(_run_check, b)
            if len(checks) >= 4 * limits.cache_size:
                checks.pop(next(iter(checks)))
            checks[key] = {"available": True, "rows": _report_rows(rep), "text": str(rep)[:20000]}
        return checks[key]

    state.install(app, bsdf_of, run)
    fitting.install(app, bsdf_of, run)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    install(app)
    app.add_middleware(_BodyLimit, limits=limits, hosts=None if hosts is None else {h.lower() for h in hosts})
    return app


def _run_check(b):
    """gonio.check without its failure plots (the page shows the table)."""
    import inspect

    params = inspect.signature(gonio.check).parameters
    kw = {"plots": False} if "plots" in params else {}
    if "samples" in params:
        kw["samples"] = 250_000  # χ² keeps its meaning with fewer samples; a few seconds, not twenty
    return gonio.check(b, **kw)


def _report_rows(rep) -> list[dict]:
    """Rows {name, title, verdict, figure, details} of a check report, whatever its exact shape."""
    if hasattr(rep, "to_dict"):
        items = rep.to_dict()
        items = items.get("checks", items.get("rows", [])) if isinstance(items, dict) else items
    elif isinstance(rep, dict):
        items = rep.get("checks", rep)
    else:
        items = getattr(rep, "rows", None) or getattr(rep, "checks", None) or list(rep)
    if isinstance(items, dict):
        items = [{"name": k, **(v if isinstance(v, dict) else {"value": v})} for k, v in items.items()]
    rows = []
    for it in list(items)[:200]:
        d = it if isinstance(it, dict) else dict(getattr(it, "__dict__", {"value": it}))
        verdict = d.get("verdict")
        if verdict is None:
            p = d.get("passed", getattr(it, "passed", None))
            verdict = "—" if p is None else "pass" if p else "FAIL"
        fig = d.get("figure_text") or d.get("figure")
        rows.append({"name": str(d.get("name", "?")), "title": str(d.get("title", d.get("name", ""))), "verdict": str(verdict),
                     "figure": "" if fig is None else str(fig), "details": str(d.get("details", ""))[:2000]})
    return rows
