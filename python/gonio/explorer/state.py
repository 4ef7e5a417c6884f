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
from typing import Literal

from fastapi.responses import Response
from pydantic import BaseModel, Field

from . import views
from .schema import ErrorOut, Incident, Superseding

VIEWS = ("polar", "lobe", "slice", "albedo", "sphere")
GRIDS = {
    # polar n, lobe (n_theta, n_phi), slice n, albedo (n_theta, spp), sphere res
    "preview": {"polar": 181, "lobe": (16, 33), "slice": 32, "albedo": (16, 256), "sphere": 64},
    "full": {"polar": 361, "lobe": (24, 49), "slice": 64, "albedo": (30, 1024), "sphere": 192},
}
class StateReq(Incident, Superseding):
    views: list[Literal["polar", "lobe", "slice", "albedo", "sphere"]] = Field(
        default_factory=lambda: list(VIEWS), max_length=5, description="the views to compute")
    quality: Literal["preview", "full"] = "full"
    phi_d: float = Field(90.0, ge=0.0, le=180.0, description="φd of the slice, degrees")


class StateOut(BaseModel):
    quality: Literal["preview", "full"]
    seq: int
    polar: dict | None = None
    lobe: dict | None = None
    slice: dict | None = None
    albedo: dict | None = None
    sphere: dict | None = Field(None, description="{res, rgb}: a point-lit sphere by per-pixel evaluation, float32 base64, NaN outside")


def install(app, srv):
    """Add /api/state to `app`; `srv` is the app's `Server`: its cached loader `bsdf_of` and
    `evaluate` (errors as 400/403) run on its quick-view threads (`srv.quick`), and its
    `newest` state numbers tell superseded states."""

    @app.post("/api/state", summary="every analytic view of one material for one view state (one request per state)",
              responses={200: {"model": StateOut}, 400: {"model": ErrorOut}, 403: {"model": ErrorOut},
                         409: {"model": ErrorOut, "description": "superseded: the page sent a newer state"},
                         413: {"model": ErrorOut}, 503: {"model": ErrorOut}})
    async def state(r: StateReq):
        srv.newest.see(r.client, r.seq)
        return await srv.quick.run(compute, r)

    def compute(r: StateReq):
        run = srv.evaluate
        g = GRIDS[r.quality]
        ti, pi = math.radians(r.theta_i), math.radians(r.phi_i)
        srv.newest.skip_if_stale(r.client, r.seq)
        b, _ = srv.bsdf_of(r.bsdf)
        out = {"quality": r.quality, "seq": r.seq}
        for v in dict.fromkeys(r.views):
            srv.newest.skip_if_stale(r.client, r.seq)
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
        return Response(json.dumps(out, separators=(",", ":")), media_type="application/json")
