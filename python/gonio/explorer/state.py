"""`/api/state`: every analytic view of one material for one view state, in one request.

The page sends one request per material and state (not one per view) and gets
the polar curve, the lobe, the (θh, θd) slice, the albedo and a first image of
the lit sphere back together, as JSON written by `json.dumps` (FastAPI's
generic encoder costs more than the evaluation for grids of thousands of
numbers). A drag is coalesced by the page (one state in flight, the latest
queued) and superseded work is skipped here: each request names its page
(`client`) and the state's number (`seq`); a request whose `seq` is older
than the newest one seen from that page stops before its next view and answers
409, so stale states queued behind a drag cost nothing.

`quality`: "preview" (coarse grids: the first answer while the input moves) or
"full" (the grids of the single-view routes' defaults)."""

from __future__ import annotations

import base64
import json
import math
import threading
from collections import OrderedDict
from typing import Literal

from fastapi import HTTPException
from fastapi.responses import Response
from pydantic import BaseModel, Field

from . import views
from .schema import ErrorOut, Incident

VIEWS = ("polar", "lobe", "slice", "albedo", "sphere")
GRIDS = {
    # polar n, lobe (n_theta, n_phi), slice n, albedo (n_theta, spp), sphere res
    "preview": {"polar": 181, "lobe": (16, 33), "slice": 32, "albedo": (16, 256), "sphere": 64},
    "full": {"polar": 361, "lobe": (24, 49), "slice": 64, "albedo": (30, 1024), "sphere": 192},
}
_CLIENTS = 256  # pages remembered for stale-request skipping


class StateReq(Incident):
    views: list[Literal["polar", "lobe", "slice", "albedo", "sphere"]] = Field(
        default_factory=lambda: list(VIEWS), max_length=5, description="the views to compute")
    quality: Literal["preview", "full"] = "full"
    phi_d: float = Field(90.0, ge=0.0, le=180.0, description="φd of the slice, degrees")
    client: str = Field("", max_length=64, description="an id of the page (random), for skipping its superseded states")
    seq: int = Field(0, ge=0, le=2**53, description="the state's number on that page; older ones are skipped")


class StateOut(BaseModel):
    quality: Literal["preview", "full"]
    seq: int
    polar: dict | None = None
    lobe: dict | None = None
    slice: dict | None = None
    albedo: dict | None = None
    sphere: dict | None = Field(None, description="{res, rgb}: a point-lit sphere by per-pixel evaluation, float32 base64, NaN outside")


class Superseded(Exception):
    pass


def install(app, srv):
    """Add /api/state to `app`; `srv` is the app's `Server`: its cached loader `bsdf_of` and
    `evaluate` (errors as 400/403) run on its quick-view threads (`srv.quick`)."""
    newest: OrderedDict[str, int] = OrderedDict()
    lock = threading.Lock()

    def see(client, seq):
        if not client:
            return
        with lock:
            if seq > newest.get(client, -1):
                newest[client] = seq
            newest.move_to_end(client)
            while len(newest) > _CLIENTS:
                newest.popitem(last=False)

    def stale(client, seq) -> bool:
        if not client:
            return False
        with lock:
            return newest.get(client, -1) > seq

    @app.post("/api/state", summary="every analytic view of one material for one view state (one request per state)",
              responses={200: {"model": StateOut}, 400: {"model": ErrorOut}, 403: {"model": ErrorOut},
                         409: {"model": ErrorOut, "description": "superseded: the page sent a newer state"},
                         413: {"model": ErrorOut}, 503: {"model": ErrorOut}})
    async def state(r: StateReq):
        see(r.client, r.seq)
        return await srv.quick.run(compute, r)

    def compute(r: StateReq):
        run = srv.evaluate
        g = GRIDS[r.quality]
        ti, pi = math.radians(r.theta_i), math.radians(r.phi_i)
        try:
            if stale(r.client, r.seq):
                raise Superseded
            b, _ = srv.bsdf_of(r.bsdf)
            out = {"quality": r.quality, "seq": r.seq}
            for v in dict.fromkeys(r.views):
                if stale(r.client, r.seq):
                    raise Superseded
                if v == "polar":
                    out[v] = run(views.polar, b, ti, pi, g["polar"])
                elif v == "lobe":
                    out[v] = run(views.lobe, b, ti, pi, *g["lobe"])
                elif v == "slice":
                    out[v] = run(views.half_diff_slice, b, math.radians(r.phi_d), g["slice"])
                elif v == "albedo":
                    out[v] = run(views.albedo, b, *g["albedo"])
                else:
                    img = run(views.sphere, b, ti, pi, g["sphere"], 1, "point", 0)
                    out[v] = {"res": g["sphere"], "rgb": base64.b64encode(img.astype("<f4").tobytes()).decode()}
        except Superseded:
            raise HTTPException(409, f"superseded: page '{r.client}' sent a newer state than {r.seq}") from None
        return Response(json.dumps(out, separators=(",", ":")), media_type="application/json")
