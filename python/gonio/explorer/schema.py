"""The explorer's API as its OpenAPI schema states it: request models (each
field capped, so that one request's work is bounded), the answer of every
route and of every error, and the JSON schema of a BSDF dictionary, built from
the models' parameter declarations (`gonio.models()`), so that a client or a
schema-driven tester (schemathesis, tests/test_explorer_schema.py) knows what
each model takes without reading the code."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

import gonio

#: where the BSDF schema sits in the OpenAPI document (`install` puts it there)
BSDF_REF = "#/components/schemas/BSDF"
# a marker that `install` replaces by a reference to the BSDF schema (pydantic cannot refer to a schema it did not make)
_MARK = "x-gonio-bsdf"
BsdfDict = Annotated[dict[str, Any], WithJsonSchema({"type": "object", _MARK: True})]


# -------------------------------------------------------------- requests
class _Req(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)  # no true for 1, no "45" for 45
    bsdf: BsdfDict  # its description is the BSDF schema's (a $ref takes no siblings)


class Incident(_Req):
    theta_i: float = Field(45.0, ge=0.0, le=90.0, description="θi of the light, degrees")
    phi_i: float = Field(0.0, ge=-360.0, le=360.0, description="φi of the light, degrees")


class PolarReq(Incident):
    n: int = Field(361, ge=3, le=2049, description="angles in the plane of incidence")


class LobeReq(Incident):
    n_theta: int = Field(24, ge=3, le=91)
    n_phi: int = Field(49, ge=5, le=181)


class SliceReq(_Req):
    phi_d: float = Field(90.0, ge=0.0, le=180.0, description="φd of the slice, degrees")
    n: int = Field(64, ge=4, le=128)


class AlbedoReq(_Req):
    n_theta: int = Field(30, ge=2, le=91)
    spp: int = Field(1024, ge=16, le=16384, description="samples per angle")


class FresnelReq(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)  # no true for 1, no "45" for 45
    bsdf: Optional[BsdfDict] = None  # take the interface from this BSDF's parameters
    interface: Optional[dict[str, Any]] = Field(None, description="{'kind':'dielectric','eta':1.5,'inside':false} or {'kind':'conductor','material':'Au'} or {'kind':'conductor','eta':[..],'k':[..]}")
    inside: bool = False
    n: int = Field(181, ge=3, le=1001)


def _file_ref(what: str):
    """An optional file of the data folder or the uploads, for the rendered views."""
    return Field(None, max_length=300, pattern=r"^(data|upload):", description=f"{what} ('data:<name>' or 'upload:<id>')")


class Superseding(BaseModel):
    """A request the page may supersede: one that waits for a thread is skipped (409) once the page
    (`client`) sent a state with a larger `seq` (/api/state's numbering)."""
    client: str = Field("", max_length=64, description="an id of the page (random), for skipping its superseded requests")
    seq: int = Field(0, ge=0, le=2**53, description="the state's number on that page; older ones are skipped")


class SphereReq(Incident):
    mode: Literal["point", "env"] = "point"
    res: int = Field(96, ge=8, le=256)
    spp: int = Field(4, ge=1, le=64)
    seed: int = Field(0, ge=0, le=2**31)
    envmap: Optional[str] = _file_ref("env mode: a latitude-longitude EXR, HDR or PNG, rendered by gonio.render; none: the procedural studio")


class ObjectReq(Incident, Superseding):
    mesh: Optional[str] = _file_ref("an OBJ mesh; none: the default torus knot")
    mode: Literal["point", "env"] = "point"
    envmap: Optional[str] = _file_ref("env mode: a latitude-longitude EXR, HDR or PNG; none: the studio")
    width: int = Field(160, ge=8, le=320)
    height: int = Field(120, ge=8, le=240)
    spp: int = Field(2, ge=1, le=4, description="samples per pixel of this pass (the page averages passes of different seeds)")
    seed: int = Field(0, ge=0, le=2**31)


class CheckReq(_Req):
    pass


# ------------------------------------------------------------- responses
# Numbers that are not finite (outside a sphere, below the horizon) are sent as null.
Num = Optional[float]


class ErrorOut(BaseModel):
    detail: str = Field(description="what was wrong with the request, naming the field, file or parameter")


class DeltaAngle(BaseModel):
    angle: float = Field(description="signed angle in the plane of incidence, degrees")
    energy: list[float] = Field(description="RGB energy of the delta lobe")


class DeltaDir(BaseModel):
    wi: list[float] = Field(description="direction of the delta lobe")
    energy: list[float]


class PolarOut(BaseModel):
    angle: list[Num]
    f: list[list[Num]] = Field(description="RGB f per angle, sr⁻¹")
    full: bool = Field(description="the whole circle (the BSDF transmits)")
    deltas: list[DeltaAngle]


class LobeOut(BaseModel):
    theta: list[Num]
    phi: list[Num]
    f: list[list[list[Num]]] = Field(description="RGB f over (θ, φ) of the viewer")
    full: bool
    deltas: list[DeltaDir]


class SliceOut(BaseModel):
    theta_h: list[Num]
    theta_d: list[Num]
    f: list[list[list[Num]]] = Field(description="RGB f over (θh, θd); null below the horizon")


class AlbedoOut(BaseModel):
    theta: list[Num]
    reflection: list[list[Num]]
    transmission: list[list[Num]]
    total: list[list[Num]]
    spp: int


class Mark(BaseModel):
    label: str
    theta: float


class FresnelOut(BaseModel):
    available: bool
    message: Optional[str] = None
    theta: Optional[list[Num]] = None
    interface: Optional[dict[str, Any]] = None
    marks: Optional[list[Mark]] = None
    curves: Optional[dict[str, list[Num]]] = None
    f0: Optional[Union[float, list[float]]] = None


class _Rendered(BaseModel):
    """An image's lighting, samples and what made it."""
    mode: Literal["point", "env"]
    spp: int
    seed: int
    engine: str


class SphereOut(_Rendered):
    res: int
    rgb: str = Field(description="res × res × 3 float32, little endian, base64; NaN outside the sphere")


class ObjectOut(_Rendered):
    width: int
    height: int
    rgb: str = Field(description="height × width × 3 float32, little endian, base64, row-major from the top")


class CheckRow(BaseModel):
    name: str
    title: str
    verdict: str
    figure: str
    details: str


class CheckOut(BaseModel):
    available: bool
    message: Optional[str] = None
    rows: Optional[list[CheckRow]] = None
    text: Optional[str] = None


class FileEntry(BaseModel):
    ref: str
    name: str
    size: int


class FilesOut(BaseModel):
    data_dir: Optional[str]
    files: list[FileEntry]
    uploads: list[FileEntry]
    max_upload: int


class UploadOut(BaseModel):
    ref: str = Field(description="'upload:<id>', the value to give the model's file parameter")
    name: str
    size: int


class MaterialsOut(BaseModel):
    ior: dict[str, float]
    metals: list[str]


class ModelsOut(BaseModel):
    models: list[dict[str, Any]]
    version: str
    materials: MaterialsOut


def answers(model, *codes: int) -> dict:
    """The `responses=` of a route: its answer and the errors it may give."""
    why = {400: "a bad value, dictionary or file (the detail names it), or an unexpected Host header",
           403: "a file outside the data folder or the uploads, or a write sent by another site's page",
           413: "a body over the server's limit", 415: "a body that is not JSON (an upload: not application/octet-stream)",
           503: "too many loads and evaluations waiting (Retry-After says when to try again)"}
    out = {200: {"model": model}}
    for c in codes:
        out[c] = {"model": ErrorOut, "description": why[c]}
    return out


# --------------------------------------------------------- BSDF dictionaries
def _number(p) -> dict:
    return {"type": "integer" if p["kind"] == "int" else "number", "minimum": p["min"], "maximum": p["max"]}


def _param(p) -> dict:
    k = p["kind"]
    doc = {"description": p["doc"]}
    if k in ("float", "int"):
        s = _number(p)
        return {"anyOf": [s, {"type": "object", "description": "a texture"}], **doc} if p["texture"] else {**s, **doc}
    if k == "rgb":
        n = _number(p)
        alts = [n, {"type": "array", "items": n, "minItems": 3, "maxItems": 3},
                {"type": "object", "description": "{'type': 'rgb', 'value': ...}" + (" or a texture" if p["texture"] else "")}]
        return {"anyOf": alts, **doc}
    if k == "bool":
        return {"type": "boolean", **doc}
    if k == "enum":
        return {"type": "string", "description": f"one of {', '.join(p['options'])} (any case)"}
    if k == "ior":
        return {"anyOf": [_number(p), {"type": "string", "description": "a name of gonio.materials.IOR: " + ", ".join(gonio.materials.IOR)}], **doc}
    if k == "file":
        return {"type": "string", "pattern": "^(data|upload):", "description": "'data:<name in the data folder>' or 'upload:<id>'"}
    if k == "bsdf":
        return {"$ref": BSDF_REF}
    return {"type": "string", **doc}


def bsdf_schema() -> dict:
    """One variant per registered model, told apart by 'type'; nested BSDFs
    (blendbsdf, twosided) take further BSDF dictionaries under any name."""
    variants = []
    for m in gonio.models():
        props = {"type": {"type": "string", "enum": [m["name"]]}}
        props.update({p["name"]: _param(p) for p in m["params"]})
        v = {"type": "object", "title": m["name"], "description": m["summary"], "properties": props, "required": ["type"]}
        if m["nested"]:
            v["additionalProperties"] = {"$ref": BSDF_REF}
            v["maxProperties"] = len(props) + m["nested"]
        else:
            v["additionalProperties"] = False
        variants.append(v)
    return {"title": "BSDF", "description": "a BSDF dictionary as gonio.load takes it; files as 'data:<name>' or 'upload:<id>'", "oneOf": variants}


def install(app) -> None:
    """Put the BSDF schema into the app's OpenAPI document (routes refer to it)."""
    base = app.openapi

    def refer(x):
        if isinstance(x, dict):
            if x.get(_MARK):
                return {"$ref": BSDF_REF}
            return {k: refer(v) for k, v in x.items()}
        if isinstance(x, list):
            return [refer(v) for v in x]
        return x

    def openapi():
        if app.openapi_schema is None or "BSDF" not in app.openapi_schema.get("components", {}).get("schemas", {}):
            doc = refer(base())
            doc.setdefault("components", {}).setdefault("schemas", {})["BSDF"] = bsdf_schema()
            app.openapi_schema = doc
        return app.openapi_schema

    app.openapi = openapi
