"""The explorer's HTTP server: a FastAPI app (its OpenAPI schema at
/openapi.json) serving the page from this package and the numbers the page
plots. Hardening: every request passes `guard.Guard` first (Host allow-list,
no cross-origin writes, JSON or upload content types, size-capped bodies,
finite numbers only); every request model caps its work; loads and
evaluations run on a few threads of their own with a bounded queue
(`work.Work`), so light routes never wait behind them; loaded BSDFs are kept
in a cache bounded by bytes; files come only from the data folder or the
server's own uploads, and error texts name them relative to the data folder;
no CORS header is sent (the browser keeps other sites' pages out)."""

from __future__ import annotations

import base64
import functools
import json
import math
import os
import shutil
import tempfile
import threading
import weakref
from pathlib import Path
from typing import Any, Iterable, Literal, Optional

import numpy as np
from fastapi import FastAPI, HTTPException, Query, Request
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool

import gonio

from . import fitting, scene, state, views
from .files import Files, Forbidden
from .guard import Guard
from .limits import Limits
from .schema import (AlbedoOut, AlbedoReq, CheckOut, CheckReq, FilesOut, FresnelOut, FresnelReq, LobeOut, LobeReq, ModelsOut,
                     ErrorOut, ObjectOut, ObjectReq, PolarOut, PolarReq, SliceOut, SliceReq, SphereOut, SphereReq, UploadOut, answers, install)
from .work import BsdfCache, Newest, Work, cost_of

STATIC = Path(__file__).with_name("static")


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
# (model, parameter) of every file parameter: what an upload is for
_FILE_PARAMS = [(m["name"], p["name"]) for m in gonio.models() for p in m["params"] if p["kind"] == "file"]
# every evaluating route: bad input, a forbidden file or cross-origin write, a body too large or of the wrong type, no free slot
_ERRORS = (400, 403, 413, 415, 503)
# uploads for the rendered views, by kind: the extensions the core's readers take
SCENE_FILES = {"mesh": (".obj",), "envmap": (".exr", ".hdr", ".png")}
_SUPERSEDED = {409: {"model": ErrorOut, "description": "superseded: the page sent a newer state"}}
_UPLOAD_BODY = {"requestBody": {"required": True, "description": "the file's bytes",
                                "content": {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}}}


class Server:
    """What the routes share: the files, the work threads, the BSDF cache,
    the checks already run. Its methods that load or evaluate run on a work
    thread (`Work.run`)."""

    def __init__(self, data_dir, limits: Limits):
        self.limits = limits
        self.files = Files(data_dir, limits)
        self.heavy = Work(limits, limits.max_concurrent, "heavy work")
        self.quick = Work(limits, limits.max_concurrent_views, "quick views")
        self.cache = BsdfCache(limits)
        self.checks: dict[str, Any] = {}  # reports of gonio.check by cache key (small: kept 4 × cache_size)
        self.checks_lock = threading.Lock()
        self.newest = Newest()
        self._assets: tuple[Path, Path] | None = None  # (torus knot, studio envmap): written on first use
        self._assets_lock = threading.Lock()
        # (centre, radius) of a mesh by (path, size, mtime), once the core has read it (a file of the
        # data folder was never checked): framing costs one pass over its lines per version of the file
        self._bounds = functools.lru_cache(maxsize=64)(lambda path, size, mtime: (scene.check_mesh(path), scene.bounds(path))[1])

    def bsdf_of(self, d: dict):
        """Load (or reuse) the BSDF of a page dictionary: (BSDF, cache key); 400/403 name the problem."""
        try:
            resolved = self.files.resolve_bsdf(d)
        except Forbidden as e:
            raise HTTPException(403, self.files.public(str(e))) from None
        except (ValueError, TypeError) as e:
            raise HTTPException(400, self.files.public(str(e))) from None
        key = json.dumps(resolved, sort_keys=True, default=str)
        b = self.cache.get(key)
        if b is None:
            try:
                b = gonio.load(resolved)
            except (ValueError, TypeError, OSError) as e:
                raise HTTPException(400, self.files.public(str(e))) from None
            self.cache.put(key, b, cost_of(resolved))
        return b, key

    def assets(self) -> tuple[Path, Path]:
        """The rendered views' defaults, written once, when first rendered: the torus knot (OBJ) and the studio (EXR)."""
        with self._assets_lock:
            if self._assets is None:
                folder = Path(tempfile.mkdtemp(prefix="gonio-explore-assets-"))
                weakref.finalize(self, shutil.rmtree, str(folder), True)
                mesh, studio = folder / "torus_knot.obj", folder / "studio.exr"
                mesh.write_text(scene.torus_knot())
                scene.studio_envmap(studio)
                self._assets = (mesh, studio)
            return self._assets

    def scene_file(self, ref: str | None, kind: str) -> str:
        """The path of a mesh or envmap reference ('data:…', 'upload:…'), or of the default; 403 names it."""
        if ref is None:
            return str(self.assets()[0 if kind == "mesh" else 1])
        try:
            return self.files.resolve_ref(ref, kind)
        except Forbidden as e:
            raise HTTPException(403, self.files.public(str(e))) from None

    def fit_of(self, mesh: str):
        st = os.stat(mesh)
        return self._bounds(mesh, st.st_size, st.st_mtime_ns)

    def evaluate(self, fn, *args):
        """fn(*args); a ValueError / TypeError of the view is a 400."""
        try:
            return fn(*args)
        except (ValueError, TypeError) as e:
            raise HTTPException(400, self.files.public(str(e))) from None

    def view(self, bsdf: dict, fn, *args):
        """Load `bsdf` and evaluate fn(BSDF, *args), on a quick-view thread."""
        return self.quick.run(lambda: self.evaluate(fn, self.bsdf_of(bsdf)[0], *args))


def create_app(data_dir=None, limits: Limits | None = None, hosts: Iterable[str] = LOOPBACK_NAMES) -> FastAPI:
    """The explorer app. `data_dir`: the folder measured files may be chosen
    from; `hosts`: the Host names it answers to (the check never turns off:
    a server reachable from other machines names them, `--allow-host`)."""
    if hosts is None or isinstance(hosts, str):
        raise TypeError("'hosts' must be a list of the names the server answers to, e.g. ['127.0.0.1', 'localhost']")
    limits = limits or Limits()
    srv = Server(data_dir, limits)
    # no /docs or /redoc: their pages load scripts from a CDN; the schema stays at /openapi.json
    app = FastAPI(title="gonio explorer", version=gonio.__version__, docs_url=None, redoc_url=None,
                  description="Evaluate gonio's BSDFs for the explorer page: plane-of-incidence plots, lobes, (θh, θd) slices, albedo, Fresnel curves, a lit sphere, checks.")
    app.state.files = srv.files
    app.state.limits = limits
    app.state.server = srv
    _info_routes(app, srv)
    _upload_route(app, srv)
    _view_routes(app, srv)
    _fresnel_route(app, srv)
    _check_route(app, srv)
    state.install(app, srv)
    fitting.install(app, srv)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    install(app)
    app.add_middleware(Guard, limits=limits, hosts=hosts)
    return app


def _info_routes(app: FastAPI, srv: Server) -> None:
    """The page and what it lists: light routes, never queued behind evaluations."""
    files, limits = srv.files, srv.limits

    @app.get("/", include_in_schema=False)
    def index():
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    @app.get("/api/models", summary="every model with its parameter declarations", responses=answers(ModelsOut, 400))
    def models():
        return {"models": gonio.models(), "version": gonio.__version__,
                "materials": {"ior": gonio.materials.IOR, "metals": sorted(gonio.materials.METALS)}}

    @app.get("/api/files", summary="measured files of the data folder and the uploads", responses=answers(FilesOut, 400))
    def list_files():
        return {"data_dir": files.root.name if files.root else None, "files": files.listing(), "uploads": files.uploads(), "max_upload": limits.max_upload}


def _upload_route(app: FastAPI, srv: Server) -> None:
    files = srv.files

    @app.post("/api/upload", summary="upload a file for a model's file parameter, or a mesh or envmap for the rendered views; "
              "it is read by the core's parser before it is kept", responses=answers(UploadOut, 400, 403, 413, 415, 503), openapi_extra=_UPLOAD_BODY)
    async def upload(request: Request, name: str = Query(..., max_length=200, description="the file's name (its extension is kept)"),
                     kind: Literal["bsdf", "mesh", "envmap"] = Query("bsdf", description="bsdf: a file a model reads (give 'model'); "
                                                                     "mesh: an OBJ for the lit object; envmap: a latitude-longitude EXR, HDR or PNG"),
                     model: Optional[str] = Query(None, max_length=64, json_schema_extra={"enum": sorted({m for m, _ in _FILE_PARAMS})}, description="the model that reads it (kind bsdf)"),
                     param: str = Query("filename", max_length=64, json_schema_extra={"enum": sorted({p for _, p in _FILE_PARAMS})})):
        data = await request.body()
        if not data:
            raise HTTPException(400, "empty upload")
        if kind == "bsdf":
            parse, what = _bsdf_upload_parser(model, param, files)
        elif not name.lower().endswith(SCENE_FILES[kind]):
            raise HTTPException(400, f"'{name}': a {kind} upload is a {' or '.join(SCENE_FILES[kind])} file")
        else:
            check = scene.check_mesh if kind == "mesh" else scene.check_envmap
            what = "an OBJ mesh gonio can read" if kind == "mesh" else "an environment map gonio can read (EXR, Radiance HDR or PNG)"

            def parse(uid):
                check(str(files.resolve_upload(uid)))

        uid = await run_in_threadpool(files.store_upload, data, name)
        try:
            await srv.heavy.run(parse, uid)  # parsing is a load: it takes a thread like any other
        except (ValueError, TypeError, OSError) as e:
            files.drop_upload(uid)
            # the core names the stored file: name the one the user chose
            raise HTTPException(400, f"'{name}' is not {what}: {files.public(str(e)).replace('upload:' + uid, name)}") from None
        except HTTPException:
            files.drop_upload(uid)
            raise
        return {"ref": "upload:" + uid, "name": name, "size": len(data)}


def _bsdf_upload_parser(model: str | None, param: str, files: Files):
    """(parse(uid), what it must be) of an upload for `model`'s file parameter `param`; 400 for a bad pair."""
    if model is None:
        raise HTTPException(400, "an upload of kind 'bsdf' names the model that reads it ('model')")
    try:
        decl = gonio.model(model)
    except ValueError as e:
        raise HTTPException(400, str(e)) from None
    if not any(p["name"] == param and p["kind"] == "file" for p in decl["params"]):
        raise HTTPException(400, f"model '{model}' has no file parameter '{param}'")

    def parse(uid):
        gonio.load({"type": model, param: str(files.resolve_upload(uid))})

    return parse, f"a file '{model}' can read"


def _view_routes(app: FastAPI, srv: Server) -> None:
    """The plots of one BSDF: each loads it (or takes it from the cache) and evaluates on a thread of
    its kind (quick views or heavy work)."""

    @app.post("/api/polar", summary="f in the plane of incidence (signed viewer angle, degrees)", responses=answers(PolarOut, *_ERRORS))
    async def polar(r: PolarReq):
        return await srv.view(r.bsdf, views.polar, math.radians(r.theta_i), math.radians(r.phi_i), r.n)

    @app.post("/api/lobe", summary="f over the viewer hemisphere (sphere for BSDFs that transmit)", responses=answers(LobeOut, *_ERRORS))
    async def lobe(r: LobeReq):
        return await srv.view(r.bsdf, views.lobe, math.radians(r.theta_i), math.radians(r.phi_i), r.n_theta, r.n_phi)

    @app.post("/api/slice", summary="f over (θh, θd) at one φd", responses=answers(SliceOut, *_ERRORS))
    async def slice_(r: SliceReq):
        return await srv.view(r.bsdf, views.half_diff_slice, math.radians(r.phi_d), r.n)

    @app.post("/api/albedo", summary="directional albedo against the viewer's θ", responses=answers(AlbedoOut, *_ERRORS))
    async def albedo(r: AlbedoReq):
        return await srv.heavy.run(lambda: srv.evaluate(views.albedo, srv.bsdf_of(r.bsdf)[0], r.n_theta, r.spp))

    @app.post("/api/sphere", summary="a lit sphere, linear RGB float32 (base64, row-major, NaN outside)", responses=answers(SphereOut, *_ERRORS))
    async def sphere(r: SphereReq):
        def draw():
            b, _ = srv.bsdf_of(r.bsdf)
            if r.mode == "point":
                engine, spp = "gonio.render (direct lighting)", max(r.spp, 4)
                img = srv.evaluate(views.sphere_rendered, b.params, math.radians(r.theta_i), math.radians(r.phi_i), r.res, spp, r.seed)
            elif r.envmap is not None:
                engine, spp = "gonio.render (path tracing, your environment map)", r.spp
                env = srv.scene_file(r.envmap, "envmap")
                img = srv.evaluate(scene.render_sphere_env, b.params, env, r.res, spp, r.seed)
            else:
                engine, spp = "BSDF evaluation per pixel", r.spp
                img = srv.evaluate(views.sphere, b, math.radians(r.theta_i), math.radians(r.phi_i), r.res, r.spp, r.mode, r.seed)
            return {"res": r.res, "mode": r.mode, "spp": spp, "seed": r.seed, "engine": engine,
                    "rgb": base64.b64encode(img.astype("<f4").tobytes()).decode()}

        return await srv.heavy.run(draw)

    @app.post("/api/object", summary="a lit object: an OBJ mesh with the material, rendered by gonio.render (linear RGB float32, base64)",
              responses=answers(ObjectOut, *_ERRORS) | _SUPERSEDED)
    async def lit_object(r: ObjectReq):
        def draw():
            srv.newest.skip_if_stale(r.client, r.seq)
            b, _ = srv.bsdf_of(r.bsdf)
            mesh = srv.scene_file(r.mesh, "mesh")
            env = srv.scene_file(r.envmap, "envmap") if r.mode == "env" else None
            img = srv.evaluate(lambda: scene.render_object(b.params, mesh, srv.fit_of(mesh), r.mode, math.radians(r.theta_i),
                                                           math.radians(r.phi_i), env, r.width, r.height, r.spp, r.seed))
            return {"width": r.width, "height": r.height, "mode": r.mode, "spp": r.spp, "seed": r.seed,
                    "engine": f"gonio.render ({'path tracing' if r.mode == 'env' else 'direct lighting'}, {r.spp} spp per pass)",
                    "rgb": base64.b64encode(img.astype("<f4").tobytes()).decode()}

        srv.newest.see(r.client, r.seq)
        return await srv.heavy.run(draw)


def _fresnel_route(app: FastAPI, srv: Server) -> None:
    @app.post("/api/fresnel", summary="Fresnel reflectance of an interface against θ", responses=answers(FresnelOut, *_ERRORS))
    async def fresnel(r: FresnelReq):
        return await srv.quick.run(_fresnel, srv, r)


def _fresnel(srv: Server, r: FresnelReq) -> dict:
    itf = None
    if r.interface is not None:
        itf = _interface(dict(r.interface))
    elif r.bsdf is not None:
        b, _ = srv.bsdf_of(r.bsdf)
        itf = views.interface_of(b)
        if itf is None:
            return {"available": False, "message": f"'{b.type}' has no Fresnel interface parameters; choose one"}
    else:
        raise HTTPException(400, "give 'bsdf' or 'interface'")
    itf["inside"] = bool(r.inside or itf.get("inside"))
    out = srv.evaluate(views.fresnel_curve, itf, r.n)
    out["available"] = True
    return out


def _interface(itf: dict) -> dict:
    """The request's interface with its η (and k) checked and resolved; 400 names the field."""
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
    return itf


def _check_route(app: FastAPI, srv: Server) -> None:
    @app.post("/api/check", summary="gonio.check's report of the BSDF", responses=answers(CheckOut, *_ERRORS))
    async def check(r: CheckReq):
        def run():
            b, key = srv.bsdf_of(r.bsdf)
            with srv.checks_lock:
                done = srv.checks.get(key)
            if done is None:
                rep = srv.evaluate(_run_check, b)
                done = {"available": True, "rows": _report_rows(rep), "text": str(rep)[:20000]}
                with srv.checks_lock:
                    if len(srv.checks) >= 4 * srv.limits.cache_size:
                        srv.checks.pop(next(iter(srv.checks)))
                    srv.checks[key] = done
            return done

        return await srv.heavy.run(run)


def _run_check(b):
    """gonio.check without its failure plots (the page shows the table); χ² keeps its meaning with
    250,000 samples per direction: a few seconds, not twenty."""
    return gonio.check(b, plots=False, samples=250_000)


def _report_rows(rep) -> list[dict]:
    """Rows {name, title, verdict, figure, details} of a check report."""
    return [{"name": r.name, "title": r.title, "verdict": r.verdict, "figure": r.figure_text, "details": r.details[:2000]}
            for r in rep.rows]
