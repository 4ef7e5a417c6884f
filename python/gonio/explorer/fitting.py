"""The explorer's fitting routes: open a saved fit (the JSON `gonio fit` writes,
read by fit-io's `fit_params`) and fit a measured material from the page
(`gonio.fit`, few starts and pairs: a preview fit of tens of seconds, not the
CLI's full one). Both answer a BSDF dictionary the page adds as a material
beside the data, so that every view, the Difference view included, compares
them."""

from __future__ import annotations

import math
from typing import Any, Literal, Optional

from fastapi import HTTPException
from pydantic import BaseModel, ConfigDict, Field

import gonio

from .schema import BsdfDict, ErrorOut

# the analytic models a measurement can be fitted with from the page
FIT_MODELS = ("roughconductor", "principled", "cook_torrance", "ward", "blinn_phong", "phong", "ashikhmin_shirley", "diffuse")


class FitJsonReq(BaseModel):
    model_config = ConfigDict(extra="forbid")
    data: Any = Field(description="the content of a saved fit: report.json, a one-fit results.json, or a material JSON")
    name: str = Field("fit.json", max_length=200, description="the file's name, for messages")


class FitReq(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    bsdf: BsdfDict
    model: Literal[FIT_MODELS] = "roughconductor"  # type: ignore[valid-type]
    lobes: int = Field(2, ge=1, le=2, description="1: the model alone; 2: model + Lambert")


class FitOut(BaseModel):
    bsdf: dict
    model: Optional[str] = None
    validation_rms: Optional[float] = Field(None, description="cosine-weighted RMS error on pairs the fit did not use")
    validation_stderr: Optional[float] = None
    seconds: Optional[float] = None
    warnings: list[str] = []


def install(app, srv):
    """Add the fitting routes to `app`; `srv` is the app's `Server` (loader, evaluation, work threads)."""
    @app.post("/api/fit-json", summary="the material dictionary of a saved fit JSON", responses={200: {"model": FitOut}, 400: {"model": ErrorOut}, 413: {"model": ErrorOut}})
    def fit_json(r: FitJsonReq):
        from gonio.fit_export import fit_params

        try:
            d = fit_params(r.data, where=r.name)
            gonio.load(d)
        except (ValueError, TypeError, KeyError) as e:
            raise HTTPException(400, f"{r.name}: {e}") from None
        return {"bsdf": d, "model": d.get("type"), "warnings": []}

    @app.post("/api/fit", summary="fit an analytic model to a (measured) material: a preview fit, tens of seconds",
              responses={200: {"model": FitOut}, 400: {"model": ErrorOut}, 403: {"model": ErrorOut}, 413: {"model": ErrorOut}, 503: {"model": ErrorOut}})
    async def fit(r: FitReq):
        def go():
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return gonio.fit(srv.bsdf_of(r.bsdf)[0], model=r.model, lobes=r.lobes, starts=1, samples=2000, validation=20000, progress=False)

        res = await srv.heavy.run(srv.evaluate, go)
        v = (res.validation or {}).get("rms", {})
        val = v.get("value")
        return {"bsdf": res.params, "model": r.model, "validation_rms": val if val is None or math.isfinite(val) else None,
                "validation_stderr": v.get("stderr"), "seconds": round(float(res.time), 2), "warnings": list(getattr(res, "warnings", []) or [])}
