"""The BSDF object of the Python API: numpy in, numpy out."""

from __future__ import annotations

import enum
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import _core


class Lobe(enum.IntFlag):
    """Lobe flags of a sample or a BSDF (pbrt-v4's BxDFFlags)."""

    NONE = 0
    REFLECTION = 1
    TRANSMISSION = 2
    DIFFUSE = 4
    GLOSSY = 8
    DELTA = 16
    DIFFUSE_REFLECTION = 1 | 4
    DIFFUSE_TRANSMISSION = 2 | 4
    GLOSSY_REFLECTION = 1 | 8
    GLOSSY_TRANSMISSION = 2 | 8
    DELTA_REFLECTION = 1 | 16
    DELTA_TRANSMISSION = 2 | 16


def as_directions(x: Any, name: str) -> np.ndarray:
    """`x` as a float32 array of shape (..., 3); TypeError / ValueError name `name`."""
    return _as_vectors(x, name, 3)


def _as_vectors(x: Any, name: str, k: int) -> np.ndarray:
    """`x` as a float32 array of shape (..., k), read in place by the core where it can be."""
    a = np.asarray(x)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"'{name}' must be a float32 or float64 array of shape (..., {k}), got dtype {a.dtype}")
    if a.ndim == 0 or a.shape[-1] != k:
        raise ValueError(f"'{name}' must have shape (..., {k}), got shape {a.shape}")
    # A Fortran-ordered (N, 3) array keeps its layout: the core reads its columns in place;
    # a misaligned view (numpy.frombuffer at an odd offset) is copied, as the core reads only aligned data.
    a = np.asarray(a, dtype=np.float32, order="K")
    if not a.flags.aligned:
        return np.array(a, order="C")
    return a if a.flags.c_contiguous or (a.ndim == 2 and a.flags.f_contiguous) else np.ascontiguousarray(a)


def _ready(x: Any) -> bool:
    """Already what the core takes, read in place: a float32 (N, 3) array in C order
    (rows) or Fortran order (columns, such as the transpose of a (3, N) array)."""
    return (type(x) is np.ndarray and x.ndim == 2 and x.dtype == np.float32 and x.shape[1] == 3
            and (x.flags.c_contiguous or x.flags.f_contiguous) and x.flags.aligned)


def _pair(a: np.ndarray, b: np.ndarray, na: str, nb: str):
    if a.shape == b.shape:
        return a.reshape(-1, 3), b.reshape(-1, 3), a.shape[:-1]
    try:
        shape = np.broadcast_shapes(a.shape, b.shape)
    except ValueError:
        raise ValueError(f"'{na}' of shape {a.shape} and '{nb}' of shape {b.shape} do not broadcast") from None
    a = np.ascontiguousarray(np.broadcast_to(a, shape)).reshape(-1, 3)
    b = np.ascontiguousarray(np.broadcast_to(b, shape)).reshape(-1, 3)
    return a, b, shape[:-1]


def _pair_uv(a: np.ndarray, b: np.ndarray, na: str, nb: str, uv: Any):
    """`_pair` with per-pair surface coordinates `uv` (..., 2) broadcast along:
    (a, b, uv (N, 2), lead shape). The core checks that uv is finite."""
    t = _as_vectors(uv, "uv", 2)
    try:
        lead = np.broadcast_shapes(a.shape[:-1], b.shape[:-1], t.shape[:-1])
    except ValueError:
        raise ValueError(f"'{na}' of shape {a.shape}, '{nb}' of shape {b.shape} and 'uv' of shape {t.shape} do not broadcast") from None

    def full(x, k):  # in place (rows or columns) when it is already whole
        return x.reshape(-1, k) if x.shape == lead + (k,) else np.ascontiguousarray(np.broadcast_to(x, lead + (k,))).reshape(-1, k)

    return full(a, 3), full(b, 3), full(t, 2), lead


@dataclass(frozen=True)
class SampleRecord:
    """What `BSDF.sample` returns (pbrt-v4's BSDFSample), one entry per input.

    wi: sampled direction toward the light (..., 3); weight: f·|cos θi|/pdf (..., 3);
    pdf: solid-angle density, or the discrete lobe probability for delta lobes (...);
    lobe: the sampled `Lobe` flags (..., uint32; 0 where no sample was drawn);
    eta: relative IOR along the path (1 for reflection).
    """

    wi: np.ndarray
    weight: np.ndarray
    pdf: np.ndarray
    lobe: np.ndarray
    eta: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """True where a direction was drawn."""
        return self.lobe != 0

    @property
    def is_delta(self) -> np.ndarray:
        """True where a delta lobe was sampled (its pdf is a discrete probability)."""
        return (self.lobe & int(Lobe.DELTA)) != 0


class BSDF:
    """A BSDF in its local frame (z = normal, x = tangent U, y = bitangent V).

    Directions point away from the surface; `wi` toward the light, `wo` toward
    the viewer. Build one with `gonio.load({...})`.
    """

    __slots__ = ("_core", "_dict")

    def __init__(self, core: _core.CoreBsdf, dict_: Mapping[str, Any]):
        self._core = core
        self._dict = dict(dict_)

    @property
    def type(self) -> str:
        """The model's `type` name."""
        return self._core.type

    @property
    def params(self) -> dict:
        """The parameters given at load time (a dictionary `gonio.load` accepts, with 'type')."""
        return dict(self._dict)

    @property
    def flags(self) -> Lobe:
        """The lobes this BSDF has."""
        return Lobe(self._core.flags)

    @property
    def spatially_varying(self) -> bool:
        """Whether f depends on the surface (u, v): textured parameters, a btf. Such a BSDF
        takes `uv` in eval, pdf and sample (without it, every pair is at (0, 0))."""
        return self._core.spatially_varying

    @property
    def model(self) -> dict:
        """The model's declaration (see `gonio.models()`)."""
        return model(self.type)

    def eval(self, wi, wo, uv=None, *, importance: bool = False) -> np.ndarray:
        """f(wi, wo) in sr⁻¹ without the cosine, RGB, shape (..., 3), float32.

        `uv` (..., 2): each pair's surface coordinates, for a spatially varying BSDF
        (textured parameters, a btf); a uniform BSDF ignores it."""
        if uv is None:
            if _ready(wi) and _ready(wo) and wi.shape == wo.shape:
                # The common case without the general path's checks (their cost at small batches: BENCHMARKS.md).
                return self._core.eval(wi, wo, importance)
            a, b, lead = _pair(as_directions(wi, "wi"), as_directions(wo, "wo"), "wi", "wo")
            return self._core.eval(a, b, importance).reshape(lead + (3,))
        a, b, t, lead = _pair_uv(as_directions(wi, "wi"), as_directions(wo, "wo"), "wi", "wo", uv)
        return self._core.eval(a, b, importance, t).reshape(lead + (3,))

    def pdf(self, wi, wo, uv=None, *, importance: bool = False) -> np.ndarray:
        """Solid-angle density with which `sample(wo)` draws `wi`, shape (...); `uv` as in `eval`."""
        if uv is None:
            if _ready(wi) and _ready(wo) and wi.shape == wo.shape:
                return self._core.pdf(wi, wo, importance)
            a, b, lead = _pair(as_directions(wi, "wi"), as_directions(wo, "wo"), "wi", "wo")
            return self._core.pdf(a, b, importance).reshape(lead)
        a, b, t, lead = _pair_uv(as_directions(wi, "wi"), as_directions(wo, "wo"), "wi", "wo", uv)
        return self._core.pdf(a, b, importance, t).reshape(lead)

    def sample(self, wo, u, uv=None, *, importance: bool = False) -> SampleRecord:
        """Draw `wi` for each `wo` from uniforms `u` (..., 3) in [0, 1); `uv` as in `eval`.

        u[..., 0] chooses a lobe, u[..., 1:] place the direction (Mitsuba 3's
        sample1 and sample2), so the same uniforms give the same directions as Mitsuba.
        """
        if uv is None:
            if _ready(wo) and _ready(u) and wo.shape == u.shape:
                return SampleRecord(*self._core.sample(wo, u, importance))
            a, b, lead = _pair(as_directions(wo, "wo"), as_directions(u, "u"), "wo", "u")
            rec = self._core.sample(a, b, importance)
        else:
            a, b, t, lead = _pair_uv(as_directions(wo, "wo"), as_directions(u, "u"), "wo", "u", uv)
            rec = self._core.sample(a, b, importance, t)
        wi, weight, pdf, lobe, eta = rec
        return SampleRecord(wi.reshape(lead + (3,)), weight.reshape(lead + (3,)), pdf.reshape(lead), lobe.reshape(lead), eta.reshape(lead))

    def __repr__(self) -> str:
        rest = ", ".join(f"{k}={_short(v)}" for k, v in self._dict.items() if k != "type")
        return f"BSDF({self.type}{', ' if rest else ''}{rest})"

    def _repr_png_(self) -> bytes:
        """The lobe picture a notebook shows for a BSDF value (four viewing directions)."""
        from . import plot

        fig = plot.lobe(self, size=(900, 260))
        try:
            return plot.png_bytes(fig)
        finally:
            plot.close(fig)

    def __eq__(self, other) -> bool:
        return isinstance(other, BSDF) and json.dumps(self._dict, sort_keys=True, default=str) == json.dumps(other._dict, sort_keys=True, default=str)

    def __hash__(self) -> int:
        return hash(json.dumps(self._dict, sort_keys=True, default=str))


def _short(v: Any) -> str:
    if isinstance(v, dict):
        return "{" + str(v.get("type", "...")) + "}"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return repr(v)


def bsdf_dict(arg: str | os.PathLike, where: str = "the BSDF argument") -> dict:
    """The BSDF dictionary a text argument gives, the one parser of `gonio.load`, `gonio check`
    and `gonio plot`: JSON text ('{"type": "diffuse"}'), or the path of a JSON file holding a
    dictionary or a saved fit (`report.json`, a one-fit `results.json`, a material JSON).

    ValueError for JSON that does not parse or holds no dictionary (naming `where` or the
    file, and the line), FileNotFoundError for a missing file; the dictionary itself is not
    checked here (`load` does that, naming the parameter)."""
    if isinstance(arg, str) and arg.strip().startswith(("{", "[")):
        try:
            d = json.loads(arg)
        except json.JSONDecodeError as e:
            raise ValueError(f"{where} is not valid JSON: {e}") from None
        if not isinstance(d, dict):
            raise ValueError(f"{where} must be a JSON dictionary such as {{\"type\": \"diffuse\"}}, got a {type(d).__name__}")
        return d
    path = os.fspath(arg).strip() if isinstance(arg, str) else os.fspath(arg)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file (give a JSON dictionary such as '{{\"type\": \"diffuse\"}}' or a .json file)") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not valid JSON: {e}") from None
    except OSError as e:
        raise OSError(f"{path}: {e.strerror or e}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON: {e}") from None
    from .fit_export import fit_params

    return fit_params(data, where=path)


def load(d: Mapping[str, Any] | str | os.PathLike) -> BSDF:
    """Build a BSDF from a Mitsuba-3-style dictionary, its JSON text, or a JSON
    file of one (or of a saved fit: see `bsdf_dict`).

    >>> b = load({"type": "diffuse", "reflectance": 0.3})
    >>> b = load("fit/report.json")
    Raises ValueError (unknown type or parameter, value out of range, JSON that
    does not parse) or TypeError (a value of the wrong kind), each naming the
    parameter or the file.
    """
    if isinstance(d, (str, os.PathLike)):
        d = bsdf_dict(d, where="gonio.load's text")
    if not isinstance(d, Mapping):
        raise TypeError(f"gonio.load takes a dictionary such as {{'type': 'diffuse'}}, got {type(d).__name__}")
    d = dict(d)
    return BSDF(_core.load(d), d)


_MODELS: list | None = None


def models() -> list[dict]:
    """Every model: name, summary, paper, flags, and its parameter declarations."""
    global _MODELS
    if _MODELS is None:
        _MODELS = _core.models()
    import copy

    return copy.deepcopy(_MODELS)


def plugins(kind: str | None = None) -> list[dict]:
    """Every plugin of the core's catalogue (BSDFs, textures, shapes, emitters,
    sensors, films, rfilters, samplers, integrators), or those of one `kind`
    (the XML tag: "bsdf", "texture", "shape"...): name, kind, parameter declarations."""
    every = _core.plugins()
    if kind is None:
        return every
    kinds = sorted({p["kind"] for p in every})
    if kind not in kinds:
        raise ValueError(f"plugins: parameter 'kind': unknown plugin kind {kind!r}"
                         f"{_core.did_you_mean(str(kind), kinds)} (kinds: {', '.join(kinds)})")
    return [p for p in every if p["kind"] == kind]


def model(name: str) -> dict:
    """One model's declaration; ValueError with suggestions for an unknown name."""
    for m in models():
        if m["name"] == name:
            return m
    raise ValueError(f"unknown BSDF type '{name}'{_core.did_you_mean(name, [m['name'] for m in models()])}")


def describe(name: str) -> str:
    """A model's declaration as text (what `gonio models NAME` prints)."""
    m = model(name)
    lines = [f"{m['name']}: {m['summary']}", f"  paper: {m['paper']}",
             f"  {'anisotropic' if m['anisotropic'] else 'isotropic'}, {'physically plausible' if m['plausible'] else 'NOT physically plausible'}"
             + (", Mitsuba 3 compatible" if m["mitsuba"] else "")]
    for p in m["params"]:
        rng = ""
        if p["kind"] in ("float", "rgb", "int"):
            rng = f" in [{p['min']:g}, {p['max']:g}]"
        elif p["kind"] == "enum":
            rng = " one of " + "|".join(p["options"])
        default = "" if p["default"] is None else f" = {p['default']}"
        lines.append(f"  {p['name']} ({p['kind']}{rng}){default}: {p['doc']}")
    return "\n".join(lines)
