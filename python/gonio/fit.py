"""Fitting analytic BSDF models to measured (or any) reflectance data.

    r = gonio.fit("paper_white_rgb.bsdf", model="roughconductor")
    r.params        # a dictionary gonio.load accepts
    r.validation    # {'rms': {'value': ..., 'stderr': ...}, ...}: dense, on pairs the fit never saw
    r.error         # {'rms': ..., 'log': ..., 'cbrt': ...} on the fit's own pairs
    r.physical, r.warnings, r.check, r.peak_ratio, r.not_fitted
    r.save("report/")   # report.json, lobes.png, report.html

The fitter is generic: the free parameters of a model, their bounds and
starting values come from its declarations (`gonio.models()`, see
`parameters`), so any registered model (or a `UserModel` declared in
Python) can be fitted; every declared parameter left out is listed in
`FitResult.not_fitted` with the reason.

Metrics (Ngan, Durand & Matusik 2005, "Experimental Analysis of BRDF
Models"; Forés et al. 2012 for the cube root), means over direction pairs
with both angles ≤ 80°, uniform in solid angle (`gonio.metric`):

- ``rms``:  √mean(((ρ̂ − ρ) cos θi)²), the cosine-weighted RMS of Ngan et al.;
- ``log``:  √mean((log(1 + ρ̂ cos θi) − log(1 + ρ cos θi))²);
- ``cbrt``: √mean((∛(ρ̂ cos θi) − ∛(ρ cos θi))²).

The fitted pairs are importance-sampled like the validation set (half from
the target's own sampler, half uniform, weighted by p_uniform/p_mixture), so
the optimizer sees the narrow peaks it must fit.

``lobes=2`` fits the model plus a Lambertian lobe ("each plus Lambert", as
Ngan et al.), as the blend (1 − w)·model + w·diffuse(ρ); ``lobes=3`` the
two-specular-lobe form (1 − w)·((1 − v)·model + v·model′) + w·diffuse(ρ) for
coated materials. Results are Mitsuba dictionaries {"type": "blendbsdf", ...};
the sums are evaluated by the fitter, so it works whether or not `blendbsdf`
is registered.

Optimization: a bounded Levenberg-Marquardt (`_LM`) from several starts
(declared defaults, the Lambert-only fit, quasi-random points of the box;
each distribution), each a few steps, the best then to convergence; plus the penalty rows λ·max(0, ρ(θo) − 1)
on the fit's directional albedo. The Jacobian is analytic where the model
has a dual-number form in Rust (`gonio._core.fit_forms()`: cook_torrance,
ward, roughconductor, principled, roughplastic), by forward differences elsewhere.
"""

from __future__ import annotations

import json
import math
import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import _bsdf, _core
from . import metric as _metric

METRICS = ("rms", "log", "cbrt")
#: The analytic families Ngan et al. 2005 compared (and their Mitsuba relatives), where registered.
BUILTIN_FITS = ("ward", "blinn_phong", "phong", "lafortune", "ashikhmin_shirley", "cook_torrance", "roughconductor",
                "principled", "roughplastic")
#: roughplastic's Fresnel tables: Mitsuba's quadrature at each load (~0.6 s) or interpolated in
#: a precomputed grid (µs, smooth in α and η). The fit optimizes with the grid; its result
#: (and every figure of FitResult but `error`) uses the quadrature. The grid starts at η = 1.01.
_TABLES = ("tables", "interpolated")
_GRID_IOR_MIN = 1.02


def builtin_fits() -> list[str]:
    """The models of `BUILTIN_FITS` that are registered."""
    names = {m["name"] for m in _bsdf.models()}
    return [m for m in BUILTIN_FITS if m in names]
MAX_ANGLE_DEG = 80.0



# ----------------------------------------------------------------------------- models

@dataclass
class UserModel:
    """A model declared in Python: `params` as in `gonio.models()` (name, kind
    'float' or 'rgb', default, ui_min, ui_max), `build(dict) -> BSDF-like`
    (anything with a vectorized `eval(wi, wo)`)."""

    name: str
    params: list
    build: Callable[[dict], Any]
    summary: str = ""


@dataclass
class _Free:
    name: str
    size: int          # 1 (float) or 3 (rgb)
    lo: float
    hi: float
    default: Any
    log: bool


def _decls(model) -> tuple[str, list, Callable[[dict], Any]]:
    if isinstance(model, UserModel):
        return model.name, model.params, model.build
    if isinstance(model, str):
        m = _bsdf.model(model)
        return m["name"], m["params"], _bsdf.load
    raise TypeError(f"model must be a registered model name or a gonio.fit.UserModel, got {type(model).__name__}")


#: Parameters that only shape how a model is sampled, never its values.
_SAMPLING_ONLY = ("sampling_rate", "sample_visible")
#: Anisotropy parameters, held at 0 against isotropic data.
_ANISOTROPY = ("anisotropic", "anisotropy")
#: A conductor's complex IOR (free unless a `material` is fixed) and a dielectric's (free unless fixed).
_CONDUCTOR = ("eta", "k")
_IOR_BOUNDS = (1.0, 3.0)


def _bounds(p: dict) -> tuple[float, float]:
    """The fitting range of a parameter: its declared [min, max], with a
    maximum of at most twice the ui maximum (the ui range of a slope or an
    IOR is what real materials span; twice it does not bind on them)."""
    lo, hi = p.get("min"), p.get("max")
    ui_lo, ui_hi = float(p.get("ui_min", lo)), float(p.get("ui_max", hi))
    lo = float(lo) if lo is not None and math.isfinite(float(lo)) else ui_lo
    hi = float(hi) if hi is not None and math.isfinite(float(hi)) else ui_hi
    hi = min(hi, max(ui_hi, 2.0 * ui_hi))
    if p["kind"] == "ior":
        lo, hi = _IOR_BOUNDS
    if p["kind"] == "float" and lo == 0.0 and ui_lo > 0.0:
        lo = ui_lo / 10.0                      # a slope of exactly 0 is a delta lobe, not a fit
    return lo, hi


def parameters(model, fixed: Mapping[str, Any] | None = None, free: Sequence[str] | None = None,
               isotropic: bool = False) -> tuple[list[_Free], dict]:
    """(the parameters the fitter varies, {parameter: why it is not fitted}).

    Free by default: every float/rgb parameter with a default, a conductor's
    `eta`/`k` (unless a `material` is fixed), a dielectric's `int_ior`
    (`ext_ior` stays at its value: only their ratio is observable), minus
    those in `fixed`; plus any named in `free`. For an isotropic target,
    Mitsuba's optional `P` standing for `P_u` = `P_v` is fitted alone and
    anisotropy parameters are held at 0. Bounds: `_bounds`."""
    name, params, _ = _decls(model)
    fixed = dict(fixed or {})
    extra = set(free or ())
    names = {p["name"]: p for p in params}
    for n in list(fixed) + list(extra):
        if n not in names:
            raise ValueError(f"{name}: unknown parameter '{n}'{_core.did_you_mean(n, list(names))}")
    why: dict = {}
    pairs = {}
    for p in params:
        n = p["name"]
        if f"{n}_u" in names and f"{n}_v" in names:
            pairs[n] = (f"{n}_u", f"{n}_v")
    conductor = any(c in names for c in _CONDUCTOR) and "material" in names and "int_ior" not in fixed \
        and not (isinstance(fixed.get("material"), str) and fixed.get("material") != "none")
    out = []
    for p in params:
        n, kind = p["name"], p["kind"]
        if n in fixed:
            why[n] = "fixed by the caller"
            continue
        if any(s in n for s in _SAMPLING_ONLY):
            why[n] = "changes sampling only, not f"
            continue
        if isotropic and n in _ANISOTROPY:
            why[n] = "held at 0: the target is isotropic"
            continue
        if isotropic and any(n in uv for uv in pairs.values()) and n not in extra:
            why[n] = f"the target is isotropic: '{next(k for k, uv in pairs.items() if n in uv)}' sets both"
            continue
        if not isotropic and n in pairs and n not in extra:
            why[n] = f"the target may be anisotropic: '{pairs[n][0]}' and '{pairs[n][1]}' are fitted"
            continue
        if kind not in ("float", "rgb", "ior"):
            if n == "material":
                why[n] = "a named metal: the Fresnel term is fitted from its IOR parameters instead"
            elif n != "distribution":    # the distribution is fitted by trying each (FitResult.distribution)
                why[n] = f"a {kind} switch, held at its default {p.get('default')!r}"
            continue
        default = p.get("default")
        if n in _CONDUCTOR and kind == "rgb" and default is None:
            if not conductor and n not in extra:
                why[n] = "a fixed 'material' or dielectric IOR sets the Fresnel term"
                continue
            if "int_ior" in names and n not in extra:
                # cook_torrance: dielectric by default (int_ior); eta/k make it a conductor (fit it with free=['eta', 'k']).
                why[n] = "the dielectric Fresnel (int_ior) is fitted; pass free=['eta', 'k'] for a conductor"
                continue
        elif n == "ext_ior":
            why[n] = "only the ratio int_ior/ext_ior is observable: int_ior is fitted"
            continue
        elif default is None and n not in extra and not (isotropic and n in pairs) \
                and not (not isotropic and any(n in uv for uv in pairs.values())):
            why[n] = "optional, without a default"
            continue
        if n == "int_ior" and any(c in extra for c in _CONDUCTOR):
            why[n] = "a conductor (eta, k) is fitted instead"
            continue
        lo, hi = _bounds(p)
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
            why[n] = f"no finite range ({lo}, {hi})"
            continue
        d = default
        if d is None and n in pairs:                      # alpha for alpha_u = alpha_v
            d = names[pairs[n][0]].get("default")
        for k, uv in pairs.items():                       # alpha_u, alpha_v from alpha
            if d is None and n in uv:
                d = names[k].get("default")
        if isinstance(d, str) or d is None:
            d = _named_default(n, d, lo, hi)
        out.append(_Free(n, 3 if kind == "rgb" else 1, lo, hi, d, lo > 0 and hi / lo >= 100.0))
    return out, why


def _named_default(name: str, d, lo: float, hi: float):
    """A numeric starting value for a parameter whose default is a name or absent."""
    if name == "int_ior":
        return float(_core.material_tables()[0].get(d, 1.5)) if isinstance(d, str) else 1.5
    if name == "eta":
        return 1.0
    if name == "k":
        return 2.0
    return 0.5 * (lo + hi)


def free_parameters(model, fixed: Mapping[str, Any] | None = None, free: Sequence[str] | None = None,
                    isotropic: bool = False) -> list[_Free]:
    """The parameters the fitter varies (see `parameters`)."""
    return parameters(model, fixed, free, isotropic)[0]


_DIFFUSE_NAMES = ("diffuse_reflectance", "reflectance", "base_color")


class _Space:
    """The box [0, 1]^n of normalized parameters and its map to dictionaries.

    z = [model][second lobe (lobes=3)][w, ρ (lobes ≥ 2)][v (lobes=3)]: the
    model alone; (1 − w)·model + w·Lambert(ρ); or the two-specular-lobe form
    (1 − w)·((1 − v)·model + v·model′) + w·Lambert(ρ), model′ a second copy of
    the model without its own diffuse term (a coat over a base, as coated
    paints and vinyls are measured to be)."""

    def __init__(self, name, frees: list[_Free], fixed: Mapping[str, Any], lobes: int):
        self.name, self.frees, self.fixed, self.lobes = name, frees, dict(fixed), lobes
        self.frees_b = [f for f in frees if f.name not in _DIFFUSE_NAMES] if lobes == 3 else []
        self.fixed_b = dict(self.fixed, **{f.name: 0.0 for f in frees if f.name in _DIFFUSE_NAMES}) if lobes == 3 else {}
        self.n_a = sum(f.size for f in frees)
        self.n_model = self.n_a + sum(f.size for f in self.frees_b)
        self.n = self.n_model + (4 if lobes >= 2 else 0) + (1 if lobes == 3 else 0)

    @staticmethod
    def _to(z, f: _Free):
        z = np.clip(z, 0.0, 1.0)
        return f.lo * (f.hi / f.lo) ** z if f.log else f.lo + z * (f.hi - f.lo)

    @staticmethod
    def _dto(z, f: _Free):
        """d value / d z."""
        z = np.clip(z, 0.0, 1.0)
        return f.lo * (f.hi / f.lo) ** z * math.log(f.hi / f.lo) if f.log else np.full(np.shape(z), f.hi - f.lo)

    @staticmethod
    def _from(v, f: _Free):
        v = np.clip(np.asarray(v, dtype=float), f.lo, f.hi)
        return np.log(v / f.lo) / np.log(f.hi / f.lo) if f.log else (v - f.lo) / (f.hi - f.lo)

    def _dict(self, z, frees, fixed) -> dict:
        d = {"type": self.name}
        d.update(fixed)
        i = 0
        for f in frees:
            v = self._to(z[i:i + f.size], f)
            d[f.name] = float(v[0]) if f.size == 1 else [float(x) for x in v]
            i += f.size
        return d

    def model_dict(self, z) -> dict:
        return self._dict(z, self.frees, self.fixed)

    def lobe_dicts(self, z) -> list:
        """[(model dict, the slice of z it reads, its frees)] of each specular lobe."""
        out = [(self.model_dict(z), slice(0, self.n_a), self.frees)]
        if self.lobes == 3:
            zb = z[self.n_a:self.n_model]
            out.append((self._dict(zb, self.frees_b, self.fixed_b), slice(self.n_a, self.n_model), self.frees_b))
        return out

    def split(self, z):
        """(model dict, w, ρ) of a point; w = 0 and ρ = None for one lobe."""
        md = self.model_dict(z)
        if self.lobes == 1:
            return md, 0.0, None
        t = np.clip(z[self.n_model:self.n_model + 4], 0.0, 1.0)
        return md, float(t[0]), t[1:4].astype(float)

    def coat_weight(self, z) -> float:
        """v, the second lobe's share of the specular part (lobes=3)."""
        return float(np.clip(z[-1], 0.0, 1.0)) if self.lobes == 3 else 0.0

    def default_point(self):
        z = []
        for frees in (self.frees, self.frees_b):
            for f in frees:
                d = f.default
                d = [d] * f.size if np.ndim(d) == 0 else list(d)
                v = list(self._from(d, f))
                if frees is self.frees_b and f.name.startswith("alpha"):
                    v = [0.25 * x for x in v]            # the coat starts narrower than the base
                z += v
        if self.lobes >= 2:
            z += [0.5, 0.5, 0.5, 0.5]
        if self.lobes == 3:
            z += [0.3]
        return np.array(z, dtype=float)

    def result_dict(self, z) -> dict:
        md, w, rho = self.split(z)
        if self.lobes == 1:
            return md
        spec = md
        if self.lobes == 3:
            spec = {"type": "blendbsdf", "weight": self.coat_weight(z), "bsdf_0": md, "bsdf_1": self.lobe_dicts(z)[1][0]}
        return {"type": "blendbsdf", "weight": w, "bsdf_0": spec,
                "bsdf_1": {"type": "diffuse", "reflectance": [float(x) for x in rho]}}


# ----------------------------------------------------------------------------- sample set

def sample_directions(n: int = 8000, max_angle_deg: float = MAX_ANGLE_DEG, isotropic: bool = True, seed: int = 0):
    """(wi, wo) pairs, both within `max_angle_deg` of the normal, stratified
    uniformly in solid angle (so the metrics' sums are solid-angle integrals).
    Isotropic targets need wo only in the xz plane."""
    cmax = math.cos(math.radians(max_angle_deg))
    n_o = 8 if isotropic else 16
    m = max(16, n // n_o)
    n_t = max(4, int(round(math.sqrt(m / 2))))
    n_p = max(8, 2 * n_t)
    rng = np.random.default_rng(seed)
    # wo: cos θ midpoints of equal-solid-angle strata; φo = 0 (isotropic) or golden-angle spread.
    co = 1.0 - (np.arange(n_o) + 0.5) / n_o * (1.0 - cmax)
    po = np.zeros(n_o) if isotropic else (np.arange(n_o) * 2.399963229728653) % (2 * np.pi)
    wo = np.stack([np.sqrt(1 - co**2) * np.cos(po), np.sqrt(1 - co**2) * np.sin(po), co], -1)
    # wi: jittered strata in (cos θ, φ).
    jt = (np.arange(n_t)[:, None] + rng.random((n_t, n_p))) / n_t
    jp = (np.arange(n_p)[None, :] + rng.random((n_t, n_p))) / n_p
    ci = (1.0 - jt * (1.0 - cmax)).ravel()
    pi_ = (2 * np.pi * jp).ravel()
    wi = np.stack([np.sqrt(1 - ci**2) * np.cos(pi_), np.sqrt(1 - ci**2) * np.sin(pi_), ci], -1)
    WI = np.repeat(wi[None], n_o, 0).reshape(-1, 3)
    WO = np.repeat(wo[:, None], wi.shape[0], 1).reshape(-1, 3)
    return WI.astype(np.float32), WO.astype(np.float32)


def _residual(metric: str, f: np.ndarray, t: np.ndarray, cos_i: np.ndarray) -> np.ndarray:
    return _metric.residual(metric, f, t, cos_i).ravel()


def errors(f: np.ndarray, t: np.ndarray, cos_i: np.ndarray, weight: np.ndarray | None = None) -> dict:
    """Every metric of a prediction `f` against the target `t` (both (n, 3)),
    each pair weighted by `weight` (importance weights of `metric.ValidationSet`; default 1)."""
    w = np.ones(len(cos_i)) if weight is None else np.asarray(weight, dtype=np.float64)
    out = {}
    for m in METRICS:
        r = _metric.residual(m, f, t, cos_i)
        out[m] = float(np.sqrt(np.mean(w * np.mean(r * r, axis=1))))
    return out


# ----------------------------------------------------------------------------- composite BSDF

class Blend:
    """(1 − w)·a + w·b, evaluated and sampled like Mitsuba's blendbsdf
    (u[..., 0] chooses the component), for fits whose `blendbsdf` is not registered."""

    def __init__(self, a, b, weight: float):
        self.a, self.b, self.weight = a, b, float(weight)

    def eval(self, wi, wo):
        w = self.weight
        return (1 - w) * np.asarray(self.a.eval(wi, wo)) + w * np.asarray(self.b.eval(wi, wo))

    def pdf(self, wi, wo):
        w = self.weight
        return (1 - w) * np.asarray(self.a.pdf(wi, wo)) + w * np.asarray(self.b.pdf(wi, wo))

    def sample(self, wo, u):
        u = np.array(u, dtype=np.float32)
        wo = np.broadcast_to(np.asarray(wo, dtype=np.float32), u.shape)
        w = self.weight
        pick_b = u[..., 0] < w
        u2 = u.copy()
        u2[..., 0] = np.where(pick_b, u[..., 0] / max(w, 1e-12), (u[..., 0] - w) / max(1 - w, 1e-12))
        u2[..., 0] = np.clip(u2[..., 0], 0, 1 - 2**-24)
        sa, sb = self.a.sample(wo, u2), self.b.sample(wo, u2)
        wi = np.where(pick_b[..., None], sb.wi, sa.wi)
        lobe = np.where(pick_b, sb.lobe, sa.lobe)
        f = self.eval(wi, wo)
        pdf = self.pdf(wi, wo)
        ok = (lobe != 0) & (pdf > 0)
        weight = np.where(ok[..., None], f * np.abs(wi[..., 2:3]) / np.where(ok, pdf, 1)[..., None], 0).astype(np.float32)
        return _bsdf.SampleRecord(wi.astype(np.float32), weight, np.where(ok, pdf, 0).astype(np.float32),
                                  np.where(ok, lobe, 0).astype(np.uint32), np.ones(lobe.shape, np.float32))

    def __repr__(self):
        return f"Blend({self.a!r}, {self.b!r}, weight={self.weight:g})"


def _lambert_eval(wi, wo, rho):
    up = ((wi[:, 2] > 0) & (wo[:, 2] > 0)).astype(np.float64)
    return up[:, None] * (np.asarray(rho, dtype=np.float64)[None, :] / np.pi)


# ----------------------------------------------------------------------------- the result

@dataclass
class FitResult:
    """A fit.

    params: a dictionary gonio.load accepts. error: every metric on the fit's
    own pairs (what the optimizer minimized). validation: every metric on a
    dense validation set the optimizer never saw ({metric: {'value', 'stderr'}},
    `gonio.metric`), the honest figure. peak_ratio: fit/target luminance at the
    in-plane mirror direction for θo = 0°, 30°, 60°, 75° (keys '0', '30', ...).
    albedo_max: the fit's largest directional albedo over θo ∈ [0°, 89°] (and
    the angle, `albedo_theta`); physical: albedo ≤ 1 + 1e-2 and the gonio.check
    rows in `check` pass; warnings: why not, in words. free: the fitted
    parameters; not_fitted: {declared parameter: why it was not fitted};
    distribution: the microfacet distribution kept (when the model has one);
    jacobian: 'analytic' or 'finite differences'; target_notes: what the target's
    data hold that a model cannot (e.g. a negative channel). lambert_error/params: the best
    Lambert-only fit (the floor every fit must beat). `bsdf` is the fitted BSDF;
    `save(dir)` writes the report."""

    target: str
    model: str
    metric: str
    lobes: int
    params: dict
    error: dict
    lambert_error: dict
    lambert_params: dict
    time: float
    nfev: int
    starts: int
    success: bool
    message: str
    samples: int
    validation: dict = field(default_factory=dict)
    validation_samples: int = 0
    peak_ratio: dict = field(default_factory=dict)
    albedo_max: float = float("nan")
    albedo_theta: float = float("nan")
    physical: bool = True
    check: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    free: list = field(default_factory=list)
    not_fitted: dict = field(default_factory=dict)
    distribution: str | None = None
    jacobian: str = "finite differences"
    target_notes: list = field(default_factory=list)
    _target_obj: Any = field(default=None, repr=False, compare=False)
    _build: Any = field(default=None, repr=False, compare=False)

    _FIELDS = ("target", "model", "metric", "lobes", "params", "error", "lambert_error", "lambert_params", "time", "nfev",
               "starts", "success", "message", "samples", "validation", "validation_samples", "peak_ratio", "albedo_max",
               "albedo_theta", "physical", "check", "warnings", "free", "not_fitted", "distribution", "jacobian",
               "target_notes")

    @property
    def bsdf(self):
        """The fitted BSDF (a gonio.BSDF where loadable, else a `Blend` of its lobes)."""
        names = {m["name"] for m in _bsdf.models()}
        build = self._build or _bsdf.load
        if self.lobes == 1:
            return build(self.params)
        if "blendbsdf" in names and build is _bsdf.load:
            return _bsdf.load(self.params)
        spec = self.params["bsdf_0"]
        if self.lobes == 3:
            spec = Blend(build(spec["bsdf_0"]), build(spec["bsdf_1"]), spec["weight"])
        else:
            spec = build(spec)
        return Blend(spec, _bsdf.load(self.params["bsdf_1"]), self.params["weight"])

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self._FIELDS}

    def to_json(self, path=None) -> str:
        s = json.dumps(self.to_dict(), indent=2, default=_json_default)
        if path is not None:
            _atomic_text(path, s)
        return s

    def save(self, report_dir, html: bool = True, png: bool = True, refit: bool = True) -> dict:
        """Write report.json, lobes.png and report.html into `report_dir`; returns their paths.
        refit=False: the glTF and OpenPBR exports keep the mapped values (no re-fit to the data, ~2 s less)."""
        from . import fit_report
        return fit_report.save(self, report_dir, html=html, png=png, refit=refit)

    def __repr__(self):
        v = self.validation.get(self.metric)
        e = f"{self.metric}={v['value']:.4g}±{v['stderr']:.2g} (dense)" if v else \
            ", ".join(f"{k}={x:.4g}" for k, x in self.error.items())
        flag = "" if self.physical else "; NOT PHYSICAL"
        return f"FitResult({self.model} → {Path(self.target).name}: {e}; {self.time:.2f} s{flag})"


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def _atomic_text(path, s: str):
    from ._atomic import write_text

    write_text(path, s)


# ----------------------------------------------------------------------------- the target

#: A passive surface reflects at most what it receives; measured albedo above this is bad data (wrong units?).
MAX_TARGET_ALBEDO = 1.5


def _target(target):
    """(BSDF-like, name, isotropic) of a target: a file path or a BSDF."""
    if isinstance(target, (str, os.PathLike)):
        from . import measured
        p = Path(target)
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such file")
        b = measured.load(p)
        iso = True
        if b.type == "measured":
            info = measured.info(p)
            iso = len(info.get("phi_i", [0])) <= 2
        return b, os.fspath(p), iso
    if callable(getattr(target, "eval", None)):
        if isinstance(target, _bsdf.BSDF):
            p = target.params
            aniso = ("alpha_u" in p and p.get("alpha_u") != p.get("alpha_v")) or float(p.get("anisotropic", 0) or 0) != 0
            return target, repr(target), not aniso
        return target, repr(target), True
    raise TypeError(f"a fit target must be a file path or a BSDF, got {type(target).__name__}")


def _refuse_bad_target(vs: _metric.ValidationSet, name: str) -> list:
    """ValueError for values no reflectance can have: non-finite, negative
    luminance, all zero, or a mean directional albedo above `MAX_TARGET_ALBEDO`.
    A negative RGB channel with a positive luminance is a saturated colour
    outside the Rec. 709 gamut (RGL's yellows have a negative blue): kept, and
    returned as a note (no model can fit below 0)."""
    t = vs.target
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name}: the target has non-finite values at {int((~np.isfinite(t)).any(1).sum())} of {len(t)} pairs")
    y = t @ _metric._Y
    neg = y < -1e-3 * max(float(y.max()), 0.0) - 1e-12
    if neg.any():
        raise ValueError(f"{name}: the target has negative luminance at {int(neg.sum())} of {len(t)} pairs "
                         f"(min {float(y.min()):.3g} sr⁻¹); a BSDF is non-negative")
    notes = []
    for c in range(3):
        if (t[:, c] < 0).any():
            notes.append(f"channel {'RGB'[c]} is negative at {100 * float((t[:, c] < 0).mean()):.0f}% of pairs "
                         f"(min {float(t[:, c].min()):.3g}): a colour outside the Rec. 709 gamut, fitted as ≥ 0")
    if not (t > 0).any():
        raise ValueError(f"{name}: the target is zero everywhere: nothing to fit")
    cap = 2 * np.pi * (1 - math.cos(math.radians(vs.max_angle_deg)))
    albedo = cap * np.mean(vs.weight[:, None] * t * vs.cos_i[:, None], axis=0)
    if albedo.max() > MAX_TARGET_ALBEDO:
        raise ValueError(f"{name}: the target reflects {float(albedo.max()):.3g} times the light it receives "
                         f"(mean directional albedo over θ ≤ {vs.max_angle_deg:g}°, more than {MAX_TARGET_ALBEDO}): "
                         "absurd values (wrong units or scale?)")
    return notes


# ----------------------------------------------------------------------------- physical plausibility

#: θo (degrees) at which the fit's directional albedo is held ≤ 1 during the optimization.
PENALTY_THETA = (0.0, 30.0, 50.0, 65.0, 75.0, 85.0, 89.0)
ALBEDO_TOL = 1e-2
_PENALTY_WEIGHT = 3.0
#: The penalty starts below 1 by the noise of its 1024-sample estimate at grazing angles.
_PENALTY_CEILING = 0.99


class _Albedo:
    """Directional albedo ρ(θo) = E[f cos θi / pdf] with the BSDF's own sampler
    and fixed uniforms (common random numbers: a smooth function of the parameters)."""

    def __init__(self, thetas=PENALTY_THETA, n: int = 1024, seed: int = 7):
        t = np.radians(np.asarray(thetas, dtype=np.float64))
        wo = np.stack([np.sin(t), np.zeros_like(t), np.cos(t)], -1)
        self.thetas = tuple(thetas)
        self.wo = np.ascontiguousarray(np.repeat(wo, n, 0), dtype=np.float32)
        self.u = np.ascontiguousarray(np.random.default_rng(seed).random((len(thetas) * n, 3)), dtype=np.float32)
        self.n = n

    def sampled(self, b):
        """(sample record, pdf, valid, weight (n, 3)) of `b`'s sampler on the fixed uniforms."""
        s = b.sample(self.wo, self.u)
        pdf = np.asarray(s.pdf, dtype=np.float64)
        ok = (np.asarray(s.lobe) != 0) & (pdf > 0)
        w = np.where(ok[:, None], np.nan_to_num(np.asarray(s.weight, dtype=np.float64), nan=0.0, posinf=1e3), 0.0)
        return s, pdf, ok, w

    def channels(self, w) -> np.ndarray:
        """The albedo (θo, RGB) of sample weights `w`."""
        return w.reshape(len(self.thetas), self.n, 3).mean(1)

    def __call__(self, b) -> np.ndarray:
        """Max over RGB of the albedo at each θo (a BSDF without `sample`, e.g. a
        Python model: the cosine-weighted estimate π·E[f] instead)."""
        try:
            w = self.sampled(b)[3]
        except AttributeError:
            wi = _metric._cosine(self.u[:, 1].astype(np.float64), self.u[:, 2].astype(np.float64)).astype(np.float32)
            w = np.nan_to_num(np.pi * np.asarray(b.eval(wi, self.wo), dtype=np.float64), nan=0.0, posinf=1e3)
        return self.channels(w).max(1)


def _physical_rows(b, plausible_model: bool) -> tuple[list, list, float, float]:
    """(gonio.check rows as dicts, warnings, max albedo, its θo) of a fitted BSDF."""
    from .check import check as _check
    warnings_ = []
    rows = []
    parts = [b.a, b.b] if isinstance(b, Blend) else [b]
    try:
        if not all(isinstance(x, _bsdf.BSDF) for x in parts):
            raise TypeError(f"{type(parts[0]).__name__} is a Python model: gonio.check runs on gonio BSDFs only "
                            "(the albedo below is the cosine-weighted estimate)")
        # A light check (the fit's own albedo scan below is finer in θo): finite, reciprocal, energy at 5 angles.
        rep = _check(b, only=("finite", "reciprocity", "energy"), plots=False, energy_theta=(0, 30, 60, 75, 85),
                     albedo_samples=1 << 12)
        rows = [{"name": r.name, "verdict": r.verdict, "figure": r.figure, "figure_text": r.figure_text,
                 "details": r.details} for r in rep.rows]
        for r in rep.rows:
            if r.verdict == "FAIL":
                warnings_.append(f"gonio.check '{r.name}' fails: {r.figure_text} ({r.details})")
    except TypeError as e:   # a Python BSDF without pdf/sample: a skipped row, not a verdict
        rows = [{"name": "check", "verdict": "skip", "figure": None, "figure_text": "", "details": str(e)}]
    fine = _Albedo(thetas=tuple(np.linspace(0.0, 89.0, 18)), n=4096, seed=11)
    a = fine(b)
    i = int(np.argmax(a))
    amax, at = float(a[i]), float(fine.thetas[i])
    if amax > 1 + ALBEDO_TOL:
        warnings_.append(f"directional albedo {amax:.3f} > 1 at θo = {at:.0f}°: the fit reflects more light than it receives"
                         + ("" if plausible_model else " (the model is not energy conserving by construction)"))
    return rows, warnings_, amax, at


# ----------------------------------------------------------------------------- analytic derivatives

def _forms() -> dict:
    global _FORMS
    if _FORMS is None:
        _FORMS = {}
        for m, v, layout in getattr(_core, "fit_forms", lambda: [])():
            _FORMS.setdefault(m, {})[v] = [(n, int(s)) for n, s in layout]
    return _FORMS


_FORMS = None


class _Analytic:
    """f and ∂f/∂z of a model point through the Rust dual-number formulas
    (gonio._core.fit_eval_grad), where the model, its free parameters and its
    fixed values map onto one of the analytic forms; `get` returns None otherwise."""

    def __init__(self, model: str, variant: str, layout, space: _Space):
        self.model, self.variant, self.layout, self.space = model, variant, layout, space
        self.offsets, o = {}, 0
        for n, s in layout:
            self.offsets[n] = (o, s)
            o += s
        self.p = o

    @classmethod
    def get(cls, name: str, space: _Space, decls: list):
        forms = _forms().get(name)
        if not forms:
            return None
        if any(p["name"] == _TABLES[0] for p in decls) and space.fixed.get(_TABLES[0]) != _TABLES[1]:
            return None     # roughplastic's form runs its interpolated tables, not the quadrature
        names = ({f.name for f in space.frees} | set(space.fixed)) - {"type", _TABLES[0]}
        # A form's variant: its Fresnel (cook_torrance) or its distribution (roughconductor), else "".
        want = ("", "conductor" if names & set(_CONDUCTOR) else "dielectric", str(space.fixed.get("distribution", "beckmann")))
        for variant, layout in forms.items():
            if variant not in want:
                continue
            lay = {n for n, _ in layout}
            allowed = lay | ({"alpha"} if "alpha_u" in lay else set()) | {"distribution", "sample_visible"}
            allowed |= {n for n in ("height_correlated", "nonlinear") if space.fixed.get(n) is False}
            if not isinstance(space.fixed.get("ext_ior", 1.0), dict):
                allowed |= {"ext_ior"}
            named = any(isinstance(space.fixed.get(n), (str, dict)) for n in lay)
            if names <= allowed and not named:
                a = cls(name, variant, layout, space)
                a.defaults = {p["name"]: p.get("default") for p in decls}
                return a
        return None

    def theta(self, md: dict) -> np.ndarray:
        t = np.zeros(self.p, dtype=np.float32)
        for n, (o, s) in self.offsets.items():
            v = md.get(n)
            if v is None and n in ("alpha_u", "alpha_v"):
                v = md.get("alpha")
            if v is None and n == "int_ior":
                v = _named_default(n, self.defaults.get(n), 1.0, 3.0)
            if v is None:
                v = self.defaults.get(n)
            t[o:o + s] = np.broadcast_to(np.asarray(v, dtype=np.float32), (s,))
        if "int_ior" in self.offsets:
            t[self.offsets["int_ior"][0]] /= self.ext_ior(md)    # the form takes the relative IOR, as the model
        return t

    def ext_ior(self, md: dict) -> float:
        e = md.get("ext_ior", self.defaults.get("ext_ior", "air"))
        return float(_core.material_tables()[0][e]) if isinstance(e, str) else float(e)

    def eval_grad(self, md: dict, z, frees, wi, wo):
        """(f (n, 3), ∂f/∂z (n, 3, len(z))) of the lobe `md` whose free parameters `frees` read `z`."""
        sp = self.space
        f, j = _core.fit_eval_grad(self.model, self.variant, self.theta(md), wi, wo)
        n = wi.shape[0]
        f = f.reshape(n, 3).astype(np.float64)
        j = j.reshape(n, 3, self.p)
        # Chain rule θ ← z: each free parameter's columns, scaled by d value / d z.
        jz = np.zeros((n, 3, len(z)))
        i = 0
        for fr in frees:
            targets = [fr.name] if fr.name in self.offsets else ["alpha_u", "alpha_v"]
            dv = np.atleast_1d(sp._dto(z[i:i + fr.size], fr))
            if fr.name == "int_ior":
                dv = dv / self.ext_ior(md)
            for nm in targets:
                o, s = self.offsets[nm]
                if fr.size == s:
                    jz[:, :, i:i + s] += j[:, :, o:o + s] * dv[None, None, :]
                else:   # a float free parameter feeding an rgb slot
                    jz[:, :, i] += j[:, :, o:o + s].sum(-1) * dv[0]
            i += fr.size
        return f, jz


def _metric_slope(metric: str, f: np.ndarray, cos_i: np.ndarray) -> np.ndarray:
    """d residual / d f per pair and channel (the residuals of `metric.residual`)."""
    c = cos_i[:, None]
    if metric == "rms":
        return np.broadcast_to(c, f.shape)
    a = np.maximum(f * c, 0.0)
    if metric == "log":
        return c / (1.0 + a)
    return c / (3.0 * np.cbrt(np.maximum(a, 1e-6)) ** 2)


# ----------------------------------------------------------------------------- the fit

def fit(target, model="roughconductor", metric: str = "rms", lobes: int | None = None, fixed: Mapping[str, Any] | None = None,
        starts: int = 4, free: Sequence[str] | None = None, samples: int = 6000, max_nfev: int = 100,
        progress: bool | None = None, seed: int = 0, validation: int = 60000, analytic: bool = True) -> FitResult:
    """Fit `model` to `target` (a .bsdf / .binary path or any BSDF).

    metric: 'rms' (Ngan et al.'s cosine-weighted RMS), 'log' or 'cbrt'.
    lobes: 1 (the model alone), 2 (model + Lambert, the default except for
    `diffuse`; a model's own diffuse term stays free) or 3 (two specular lobes
    of the model + Lambert, for coated materials: see `_Space`). fixed: parameters held
    at given values (e.g. {'distribution': 'ggx'}). starts: number of starting
    points. free: extra parameters to fit (e.g. free=['eta', 'k'] makes
    cook_torrance a conductor). samples: fitting pairs, half drawn from the
    target's own sampler (where its energy is), half uniform (`gonio.metric`).
    validation: pairs of the dense validation set (never seen by the
    optimizer). analytic: use the Rust dual-number Jacobian where the model has
    one (else finite differences). progress: a tqdm bar over the starts.

    Raises ValueError for a target with negative, non-finite or absurd values.
    A fit whose albedo exceeds 1 or that fails gonio.check comes back with
    `physical=False` and its reasons in `warnings`, and a RuntimeWarning.
    """
    if metric not in METRICS:
        raise ValueError(f"unknown metric '{metric}' (one of {', '.join(METRICS)})")
    name, decls, build = _decls(model)
    lobes = (1 if name == "diffuse" else 2) if lobes is None else lobes
    if lobes not in (1, 2, 3):
        raise ValueError(f"lobes must be 1, 2 or 3 (two specular lobes + Lambert), got {lobes}")
    t0 = _time.perf_counter()
    tb, tname, iso = _target(target)
    fitset = _metric.validation_set(tb, n=max(200, int(samples)), seed=seed + 1)
    notes = _refuse_bad_target(fitset, tname)
    fixed = dict(fixed or {})
    gridded = _TABLES[0] not in fixed and any(p["name"] == _TABLES[0] for p in decls)
    if gridded:
        fixed[_TABLES[0]] = _TABLES[1]
    frees, not_fitted = parameters(model, fixed, free, isotropic=iso)
    if gridded:
        not_fitted[_TABLES[0]] = "interpolated while fitting (smooth in alpha and eta); the result uses the quadrature"
        frees = [_Free(f.name, f.size, max(f.lo, _GRID_IOR_MIN), f.hi, max(f.default, _GRID_IOR_MIN), f.log)
                 if f.name == "int_ior" else f for f in frees]
    reflection_only = not (int(getattr(tb, "flags", 0) or 0) & int(_bsdf.Lobe.TRANSMISSION))
    frees, dropped = _sensitive(frees, name, fixed, build, fitset.wi, fitset.wo, reflection_only)
    not_fitted.update(dropped)
    if not frees and lobes == 1:
        raise ValueError(f"{name}: no free parameters to fit (all fixed?)")
    lam_rho = _fit_lambert(fitset, metric)
    lam_err = errors(_lambert_eval(fitset.wi, fitset.wo, lam_rho), fitset.target, fitset.cos_i, fitset.weight)
    registered = {m["name"]: m for m in _bsdf.models()}
    plausible = bool(registered.get(name, {}).get("plausible", True))
    blend = "blendbsdf" in registered
    dists = _distributions(decls, fixed)
    coarse_set = fitset.subset(slice(None, None, COARSE_STRIDE))
    runs = []
    for dist in dists:
        fx = dict(fixed, distribution=dist) if dist is not None else fixed
        space = _Space(name, frees, fx, lobes)
        prob = _Problem(space, build, fitset, metric, decls, analytic, blend)
        coarse = _Problem(space, build, coarse_set, metric, decls, analytic, blend, albedo_samples=256)
        runs += [(space, prob, coarse, dist, x0) for x0 in _starts(space, frees, lam_rho, starts, seed)]
    opt, nfev, space, prob, dist = _solve(runs, max_nfev, progress, tname)
    nstarts = len(runs)
    res = FitResult(target=tname, model=name, metric=metric, lobes=lobes, params=_without(space.result_dict(opt.x), _TABLES[0]) if gridded else space.result_dict(opt.x),
                    error=errors(prob.predict(opt.x), fitset.target, fitset.cos_i, fitset.weight),
                    lambert_error=lam_err, lambert_params={"type": "diffuse", "reflectance": [float(x) for x in lam_rho]},
                    time=0.0, nfev=int(nfev), starts=nstarts, success=opt.status > 0, message=str(opt.message),
                    samples=fitset.n, free=[f.name for f in frees], not_fitted=not_fitted, distribution=dist,
                    jacobian="analytic" if prob.analytic is not None else "finite differences", target_notes=notes,
                    _target_obj=tb,
                    _build=None if build is _bsdf.load else build)
    if len(dists) > 1:
        res.free.append("distribution")
    elif dist is not None:
        res.not_fitted["distribution"] = "fixed by the caller"
    _validate(res, tb, validation, seed, plausible)
    res.time = _time.perf_counter() - t0
    return res


def _without(d: dict, key: str) -> dict:
    """`d` (and its nested BSDF dictionaries) without `key`."""
    return {k: _without(v, key) if isinstance(v, dict) else v for k, v in d.items() if k != key}


def _distributions(decls: list, fixed: Mapping) -> list:
    """The microfacet distributions to try (the better is kept), or [None] when the model has no choice."""
    d = next((p for p in decls if p["name"] == "distribution"), None)
    if d is None or "distribution" in fixed:
        return [None]
    return ["beckmann", "ggx"]


#: Steps (residual evaluations) every start takes, on every `COARSE_STRIDE`-th fitting pair, before the best goes on alone.
COARSE_NFEV = 12
COARSE_STRIDE = 4


def _solve(runs, max_nfev: int, progress, tname):
    """Every (space, problem, coarse problem, distribution, start) takes
    `COARSE_NFEV` steps of `_LM` on the coarse problem (a quarter of the pairs,
    a coarser albedo penalty); the one with the lowest cost then goes on to
    convergence on the whole problem (at most `max_nfev` evaluations).
    Returns (its _LM, evaluations of all, space, problem, distribution)."""
    import sys
    show = progress if progress is not None else bool(getattr(sys.stderr, "isatty", lambda: False)())
    bar = None
    if show:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(runs) + 1, desc=f"{runs[0][0].name} → {Path(tname).name}", unit="start", leave=False)
    with _one_blas_thread():
        lms = []
        for space, prob, coarse, dist, x0 in runs:
            lms.append((_LM(coarse, x0).run(min(COARSE_NFEV, max_nfev)), space, prob, dist))
            if bar is not None:
                bar.update(1)
        # the best start of each distribution goes on (a few coarse steps do not tell Beckmann from GGX)
        finals = []
        for d in dict.fromkeys(t[3] for t in lms):
            best, space, prob, dist = min((t for t in lms if t[3] == d), key=lambda t: t[0].cost)
            finals.append((_LM(prob, best.x).run(max_nfev), space, prob, dist))
        lm, space, prob, dist = min(finals, key=lambda t: t[0].cost)
    if bar is not None:
        bar.update(1)
        bar.close()
    return lm, sum(t[0].nfev for t in lms + finals), space, prob, dist


class _one_blas_thread:
    """Hold BLAS to one thread during the optimization: the small products of
    the normal equations only lose time to OpenBLAS's threads (most of all on
    a busy machine: a thread waiting on a descheduled one). A no-op without threadpoolctl."""

    def __enter__(self):
        try:
            from threadpoolctl import threadpool_limits
            self._c = threadpool_limits(1, user_api="blas")
        except Exception:
            self._c = None
        return self

    def __exit__(self, *exc):
        if self._c is not None:
            self._c.unregister()
        return False


def _validate(res: FitResult, tb, n: int, seed: int, plausible: bool):
    """The figures the optimizer never saw: dense validation error, peak ratios, albedo, gonio.check rows."""
    b = res.bsdf
    vs = _metric.validation_set(tb, n=n, seed=seed + 0x5eed) if n else None
    if vs is not None:
        res.validation = {m: {"value": e.value, "stderr": e.stderr} for m, e in vs.errors(b).items()}
        res.validation_samples = vs.n
    res.peak_ratio = _metric.peak_ratios(b, tb)
    res.check, res.warnings, res.albedo_max, res.albedo_theta = _physical_rows(b, plausible)
    res.physical = not res.warnings
    if not res.physical:
        import warnings
        warnings.warn(f"{res.model} fit to {Path(res.target).name} is not physical: " + "; ".join(res.warnings),
                      RuntimeWarning, stacklevel=3)


class _Problem:
    """The least-squares problem of one model, distribution and sample set:
    residuals √w·(metric residual)/√n on the fit pairs, plus the albedo penalty
    λ·max(0, ρ(θo) − 1) at `PENALTY_THETA`; its Jacobian analytic (Rust dual
    numbers) where the model has a form, else forward differences."""

    def __init__(self, space: _Space, build, fs: _metric.ValidationSet, metric: str, decls: list, analytic: bool,
                 blend_registered: bool, albedo_samples: int = 1024):
        self.space, self.build, self.fs, self.metric = space, build, fs, metric
        self.sw = np.sqrt(fs.weight)[:, None] / math.sqrt(fs.target.size)
        self.analytic = _Analytic.get(space.name, space, decls) if analytic and build is _bsdf.load else None
        self.albedo = _Albedo(n=albedo_samples)
        self.cache: dict = {}
        self._bsdf: tuple = (None, None)
        self._albedo_samples: tuple = (None, None)
        self._blend_registered = blend_registered
        self._n_residuals: int | None = None

    def bsdf(self, z):
        key = z.tobytes()
        if self._bsdf[0] == key:
            return self._bsdf[1]
        sp = self.space
        if self.build is _bsdf.load and (sp.lobes == 1 or self._blend_registered):
            # one Rust BSDF: its eval and sample are single calls
            try:
                b = _bsdf.load(sp.result_dict(z))
            except (ValueError, TypeError) as e:
                raise ValueError(f"{sp.name}: cannot evaluate {sp.model_dict(z)}: {e}") from None
            self._bsdf = (key, b)
            return b
        _, w, rho = sp.split(z)
        lobes = []
        for md, _, _ in sp.lobe_dicts(z):
            try:
                lobes.append(self.build(md))
            except (ValueError, TypeError) as e:
                raise ValueError(f"{sp.name}: cannot evaluate {md}: {e}") from None
        b = lobes[0] if sp.lobes < 3 else Blend(lobes[0], lobes[1], sp.coat_weight(z))
        if sp.lobes >= 2:
            b = Blend(b, _bsdf.load({"type": "diffuse", "reflectance": [float(x) for x in rho]}), w)
        self._bsdf = (key, b)
        return b

    def predict(self, z):
        key = z.tobytes()
        if key not in self.cache:
            if len(self.cache) > 64:
                self.cache.clear()
            self.cache[key] = np.nan_to_num(np.asarray(self.bsdf(z).eval(self.fs.wi, self.fs.wo), dtype=np.float64),
                                            nan=0.0, posinf=1e6)
        return self.cache[key]

    def albedo_samples(self, z):
        """`_Albedo.sampled` of the fit at z, kept for the Jacobian at the same point."""
        key = z.tobytes()
        if self._albedo_samples[0] != key:
            self._albedo_samples = (key, self.albedo.sampled(self.bsdf(z)))
        return self._albedo_samples[1]

    def penalty(self, z):
        try:
            a = self.albedo.channels(self.albedo_samples(z)[3]).max(1)
        except AttributeError:     # a Python model without `sample`: the cosine-weighted estimate
            a = self.albedo(self.bsdf(z))
        return _PENALTY_WEIGHT * np.maximum(0.0, a - _PENALTY_CEILING)

    def fun(self, z):
        try:
            f = self.predict(z)
        except ValueError:
            # A step into parameters the model refuses (e.g. a Lafortune lobe that
            # overflows f32) costs more than any real one: the trust region rejects it.
            if self._n_residuals is None:
                raise
            return np.full(self._n_residuals, 1e3)
        r = _metric.residual(self.metric, f, self.fs.target, self.fs.cos_i) * self.sw
        out = np.concatenate([r.ravel(), self.penalty(z)])
        self._n_residuals = out.size
        return out

    def composite(self, z, wi, wo):
        """(f (n, 3), ∂f/∂z (n, 3, n)) of the whole form (lobes, blend weights, Lambert) on pairs (wi, wo)."""
        sp = self.space
        parts = [(zs,) + self.analytic.eval_grad(md, z[zs], frees, wi, wo) for md, zs, frees in sp.lobe_dicts(z)]
        jz = np.zeros((wi.shape[0], 3, sp.n))
        if sp.lobes == 3:
            v = sp.coat_weight(z)
            (sa, fa, ja), (sb, fb, jb) = parts
            fm = (1 - v) * fa + v * fb
            jz[..., sa], jz[..., sb], jz[..., -1] = (1 - v) * ja, v * jb, fb - fa
        else:
            (sa, fm, ja), = parts
            jz[..., sa] = ja
        if sp.lobes == 1:
            return fm, jz
        _, w, rho = sp.split(z)
        lam = _lambert_eval(wi, wo, rho)
        jz[..., :sp.n_model] *= 1 - w
        if sp.lobes == 3:
            jz[..., -1] *= 1 - w
        jz[..., sp.n_model] = lam - fm
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        for c in range(3):
            jz[:, c, sp.n_model + 1 + c] = w * up / np.pi
        return (1 - w) * fm + w * lam, jz

    def jac(self, z):
        if self.analytic is None:
            return _fd_jac(self.fun, z)
        sp, fs = self.space, self.fs
        f, jz = self.composite(z, fs.wi, fs.wo)
        slope = _metric_slope(self.metric, f, fs.cos_i) * self.sw
        J = (jz * slope[..., None]).reshape(-1, sp.n)
        return np.vstack([J, self.penalty_jac(z)])

    def penalty_jac(self, z):
        """Rows of the albedo penalty: dρ/dz = ∫ ∂f/∂z cos θi dωi, estimated on the
        fit's own samples at z (E_pdf[∂f/∂z · cos θi / pdf]), for the channel that sets ρ."""
        al, sp = self.albedo, self.space
        Jp = np.zeros((len(al.thetas), sp.n))
        s, pdf, ok, w = self.albedo_samples(z)
        a = al.channels(w)
        active = a.max(1) > _PENALTY_CEILING
        if not active.any():
            return Jp
        wi = np.ascontiguousarray(np.where(ok[:, None], s.wi, np.float32([0, 0, 1])), dtype=np.float32)
        _, jz = self.composite(z, wi, al.wo)
        scale = np.where(ok, np.abs(wi[:, 2]) / np.where(ok, pdf, 1.0), 0.0)
        g = (jz * scale[:, None, None]).reshape(len(al.thetas), al.n, 3, sp.n).mean(1)
        for k in np.nonzero(active)[0]:
            Jp[k] = _PENALTY_WEIGHT * g[k, int(np.argmax(a[k]))]
        return Jp



class _LM:
    """Levenberg-Marquardt on the box [0, 1]^n (Moré 1978's scaled form,
    Nielsen 1999's damping update), resumable, so that many starts can take a
    few steps each and only the best goes on. Each step solves the n × n
    normal equations (JᵀJ + λ diag JᵀJ) s = −Jᵀr on the variables not held
    at a bound by the gradient, and clips the step to the box; a step is kept
    if it lowers the cost. It stops where the undamped model predicts a
    decrease below FTOL of the cost (not on one small step: a heavily damped
    step is small far from a minimum too). The n × n system makes a step cost one residual
    and (after a kept step) one Jacobian, where a trust-region solver's SVD
    of the whole (residuals × n) Jacobian costs more than both."""

    FTOL, XTOL, GTOL = 1e-6, 1e-6, 1e-10

    def __init__(self, prob: "_Problem", x0):
        self.prob = prob
        self.x = np.clip(np.asarray(x0, dtype=float), 0.0, 1.0)
        self.r = prob.fun(self.x)
        self.cost = 0.5 * float(self.r @ self.r)
        self.nfev, self.lam, self.nu = 1, None, 2.0
        self.A = self.g = None
        self.fresh = True
        self.status, self.message = 0, "iteration budget used up"

    @property
    def done(self) -> bool:
        return self.status != 0

    def run(self, max_nfev: int) -> "_LM":
        """Steps until converged or `max_nfev` residual evaluations in all."""
        while not self.done and self.nfev < max_nfev:
            if self.A is None:
                J = self.prob.jac(self.x)
                self.A, self.g = J.T @ J, J.T @ self.r
                if self.lam is None:
                    self.lam = 1.0     # damped first steps: a Gauss-Newton step from a poor start jumps to another basin
            d = np.maximum(np.diag(self.A), 1e-12 * max(float(np.max(np.diag(self.A))), 1e-300))
            held = ((self.x <= 0.0) & (self.g > 0)) | ((self.x >= 1.0) & (self.g < 0))
            free = ~held
            if not free.any() or float(np.max(np.abs(self.g[free]) / np.sqrt(d[free]))) <= self.GTOL * max(self.cost, 1e-300) ** 0.5:
                self.status, self.message = 1, "the gradient vanishes (a local minimum)"
                break
            if self.fresh:
                # The undamped (Gauss-Newton) model's decrease, ½ gᵀA⁻¹g: below ftol, no step can gain more.
                self.fresh = False
                Af = self.A[np.ix_(free, free)] + 1e-12 * np.diag(d[free])
                try:
                    gain = 0.5 * float(self.g[free] @ np.linalg.solve(Af, self.g[free]))
                except np.linalg.LinAlgError:
                    gain = np.inf
                if gain <= self.FTOL * self.cost:
                    self.status, self.message = 3, "the predicted decrease is below ftol"
                    break
            M = self.A[np.ix_(free, free)] + self.lam * np.diag(d[free])
            try:
                step = np.zeros_like(self.x)
                step[free] = np.linalg.solve(M, -self.g[free])
            except np.linalg.LinAlgError:
                self.lam *= self.nu
                self.nu *= 2.0
                continue
            xn = np.clip(self.x + step, 0.0, 1.0)
            s = xn - self.x
            if float(np.linalg.norm(s)) <= self.XTOL * (self.XTOL + float(np.linalg.norm(self.x))):
                self.status, self.message = 2, "the step is below xtol"
                break
            rn = self.prob.fun(xn)
            self.nfev += 1
            cn = 0.5 * float(rn @ rn)
            pred = -(float(self.g @ s) + 0.5 * float(s @ self.A @ s))
            if cn < self.cost:
                rho = (self.cost - cn) / pred if pred > 0 else 0.0
                self.x, self.r, self.cost, self.A, self.fresh = xn, rn, cn, None, True
                self.lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3) if rho > 0 else 1.0
                self.nu = 2.0
            else:
                self.lam *= self.nu
                self.nu *= 2.0
                if self.lam > 1e16:
                    self.status, self.message = 4, "no step lowers the cost"
        return self


def _fd_jac(fun, z, step: float = 1e-4):
    """Forward-difference Jacobian, its columns evaluated concurrently (eval releases the GIL)."""
    r0 = fun(z)
    pool = _pool()

    def col(j):
        zj = z.copy()
        h = step if zj[j] + step <= 1.0 else -step
        zj[j] += h
        return (fun(zj) - r0) / h
    cols = list(pool.map(col, range(z.size))) if pool is not None else [col(j) for j in range(z.size)]
    return np.stack(cols, axis=1)


def _starts(space: _Space, frees, lam_rho, starts: int, seed: int) -> list:
    """Starting points: the declared defaults, near the Lambert-only fit, then quasi-random points of the box."""
    x0s = [space.default_point()]
    diffuse_names = ("diffuse_reflectance", "reflectance")
    if space.lobes >= 2:
        # Near the Lambert-only fit: the model's colours low (its own diffuse off), w = 0.9.
        z, i = space.default_point(), 0
        for f in frees:
            if f.size == 3:
                z[i:i + 3] = 0.0 if f.name in diffuse_names else 0.1
            i += f.size
        z[space.n_model:space.n_model + 4] = [0.9, *np.clip(lam_rho / 0.9, 0, 1)]
        x0s.append(z)
    if any(f.name in diffuse_names for f in frees):
        # Start from the Lambert fit: diffuse colour = its ρ, other colours at a tenth of their range.
        z, i = space.default_point(), 0
        for f in frees:
            if f.size == 3:
                z[i:i + 3] = space._from(lam_rho, f) if f.name in diffuse_names else 0.1
            i += f.size
        if space.lobes >= 2:
            z[space.n_model:space.n_model + 4] = [0.05, *np.clip(lam_rho, 0, 1)]
        x0s.append(z)
    starts = max(1, int(starts))
    if starts > len(x0s):
        for p in _halton(starts - len(x0s), space.n, seed):
            x0s.append(0.05 + 0.9 * p)
    return x0s[:starts] if starts >= 2 else x0s[:1]


_POOL = None


def _pool():
    """A shared thread pool for Jacobian columns (None on one core, or inside pool workers)."""
    global _POOL
    n = int(os.environ.get("RAYON_NUM_THREADS", 0)) or (os.cpu_count() or 1)
    if n <= 1:
        return None
    if _POOL is None:
        import concurrent.futures as cf
        _POOL = cf.ThreadPoolExecutor(max_workers=n, thread_name_prefix="gonio-fit")
    return _POOL


def _sensitive(frees, name, fixed, build, wi, wo, reflection_only=True):
    """(the parameters that change f, {dropped: why}). For a reflection-only
    target, those that switch on a transmission lobe (e.g. principled's
    spec_trans) are held at their default. Each other parameter is probed at
    both ends of its range with the rest at mid-range (so that a gloss whose
    lobe is off by default, e.g. clearcoat_gloss with clearcoat 0, is seen)."""
    probe = slice(None, None, max(1, wi.shape[0] // 1500))
    why = {}

    def one(d, f, v):
        d = dict(d)
        d[f.name] = v if f.size == 1 else [v] * 3
        try:
            b = build(d)
            return np.asarray(b.eval(wi[probe], wo[probe]), dtype=np.float64), \
                bool(int(getattr(b, "flags", 0)) & int(_bsdf.Lobe.TRANSMISSION))
        except (ValueError, TypeError):
            return None, False

    defaults = {"type": name, **fixed, **{f.name: f.default for f in frees}}
    if reflection_only:
        for f in frees:
            if any(one(defaults, f, v)[1] for v in (f.lo, f.hi)):
                why[f.name] = "switches on transmission; the target reflects only"
    rest = [f for f in frees if f.name not in why]
    base = {"type": name, **fixed, **{f.name: f.default for f in frees if f.name in why},
            # (a coloured mid-range: a tint toward a grey colour changes nothing)
            **{f.name: 0.5 * (f.lo + f.hi) if f.size == 1 else [f.lo + t * (f.hi - f.lo) for t in (0.3, 0.5, 0.7)]
               for f in rest}}
    keep = []
    for f in rest:
        a, b = (one(base, f, v)[0] for v in (f.lo, f.hi))
        if a is None or b is None or not np.array_equal(a, b):
            keep.append(f)
        else:
            why[f.name] = "does not change f on the sample pairs"
    return keep, why


def _halton(n: int, dim: int, seed: int = 0) -> np.ndarray:
    """n points of the (randomly shifted) Halton sequence in [0, 1)^dim: spread-out starting points."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89, 97]
    while len(primes) < dim:
        primes.append(next(q for q in range(primes[-1] + 2, 10**6, 2) if all(q % p for p in primes)))
    out = np.zeros((n, dim))
    for j in range(dim):
        b = primes[j]
        for i in range(n):
            f, r, k = 1.0, 0.0, i + 1
            while k > 0:
                f /= b
                r += f * (k % b)
                k //= b
            out[i, j] = r
    shift = np.random.default_rng(seed).random(dim)
    return (out + shift) % 1.0


def _fit_lambert(fs: _metric.ValidationSet, metric: str):
    wi, wo, tv, cos_i, w = fs.wi, fs.wo, fs.target, fs.cos_i, fs.weight
    up = ((wi[:, 2] > 0) & (wo[:, 2] > 0)).astype(np.float64)
    c = up * cos_i
    # RMS: closed form ρ = π Σ w t c² / Σ w c²; other metrics refine from it.
    rho = np.clip(np.pi * (tv * (w * c**2)[:, None]).sum(0) / max((w * c**2).sum(), 1e-30), 0.0, 1.0)
    if metric != "rms":
        from scipy.optimize import least_squares
        sw = np.sqrt(w)[:, None]
        r = least_squares(lambda x: (_metric.residual(metric, _lambert_eval(wi, wo, x), tv, cos_i) * sw).ravel(), rho,
                          bounds=(0.0, 1.0))
        rho = r.x
    return rho


# ----------------------------------------------------------------------------- many fits

def _job(args: dict) -> dict:
    """One fit of a table (top level, so process pools and Dask can ship it)."""
    t0 = _time.perf_counter()
    try:
        r = fit(args["target"], model=args["model"], metric=args.get("metric", "rms"), lobes=args.get("lobes"),
                fixed=args.get("fixed"), starts=args.get("starts", 4), samples=args.get("samples", 6000), progress=False)
    except Exception as e:  # a failed fit is a row of the table, not a crash of the batch
        return {"target": os.fspath(args["target"]), "model": args["model"], "failed": f"{type(e).__name__}: {e}",
                "time": _time.perf_counter() - t0}
    out = r.to_dict()
    if args.get("report_dir"):
        # a report that cannot be written (a full disk) stops the batch: no half-written report folder
        d = Path(args["report_dir"]) / f"{Path(args['target']).stem}__{args['model']}"
        r.save(d, html=args.get("html", True), png=args.get("png", True), refit=args.get("refit", True))
        out["report"] = os.fspath(d)
    return out


def _init_worker():
    # One rayon thread per worker process: the pool already uses every core.
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    # Ctrl-C on a terminal reaches the whole process group: the parent stops the
    # workers (a worker's own KeyboardInterrupt would only print a traceback)
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_workers(ex) -> None:
    """Cancel what has not started and end the running fits now (Ctrl-C, an error):
    `shutdown` alone waits for every running fit to finish."""
    # the processes, before shutdown forgets them (Python < 3.14 has no terminate_workers())
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(5)


def fit_many(targets: Sequence, models: Sequence, metric: str = "rms", lobes: int | None = None, starts: int = 4,
             samples: int = 6000, fixed: Mapping | None = None, report_dir=None, workers: int | None = None,
             scheduler: Any = None, progress: bool = True, png: bool = True, refit: bool = True) -> list[dict]:
    """Fit every target × model on all cores (a process pool), or on a Dask
    cluster when `scheduler` is an address or a `dask.distributed.Client`.
    Returns one dict per fit (as `FitResult.to_dict()`, or with 'failed').
    `report_dir` is written whole or not at all (built aside, moved into place
    at the end); Ctrl-C stops the workers at once and leaves it as it was.
    refit=False: the reports' glTF and OpenPBR exports keep the mapped values (see `FitResult.save`)."""
    if report_dir is None:
        return _fit_all(targets, models, metric, lobes, starts, samples, fixed, None, workers, scheduler, progress, png, refit)
    from ._atomic import building_folder

    final = os.fspath(report_dir)
    os.makedirs(os.path.dirname(os.path.abspath(final)), exist_ok=True)
    with building_folder(final) as tmp:
        results = _fit_all(targets, models, metric, lobes, starts, samples, fixed, tmp, workers, scheduler, progress, png, refit)
    for r in results:
        if "report" in r:
            r["report"] = os.path.join(final, os.path.basename(r["report"]))
    return results


def _fit_all(targets, models, metric, lobes, starts, samples, fixed, report_dir, workers, scheduler, progress, png, refit) -> list[dict]:
    jobs = [{"target": os.fspath(t), "model": m, "metric": metric, "lobes": lobes, "starts": starts, "samples": samples,
             "fixed": dict(fixed or {}), "report_dir": report_dir, "png": png, "html": png, "refit": refit}
            for t in targets for m in models]
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(jobs), desc="fits", unit="fit")
    results: list = [None] * len(jobs)

    def done(i, r):
        results[i] = r
        if bar is not None:
            bar.update(1)

    try:
        if scheduler is not None:
            results = _on_dask(jobs, scheduler, bar)
        else:
            workers = workers or os.cpu_count() or 1
            if workers == 1 or len(jobs) == 1:
                for i, j in enumerate(jobs):
                    done(i, _job(j))
            else:
                _on_pool(jobs, workers, done)
    finally:
        if bar is not None:
            bar.close()
    return results


def _on_dask(jobs, scheduler, bar) -> list:
    from dask.distributed import Client
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        from .fit_jobs import run_on_dask   # ships each target's bytes; reports are written here
        return run_on_dask(client, jobs, bar)
    finally:
        if client is not scheduler:
            client.close()   # Ctrl-C included: closing our client cancels its futures


def _on_pool(jobs, workers, done) -> None:
    import concurrent.futures as cf
    import multiprocessing as mp
    ex = cf.ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn"), initializer=_init_worker)
    try:
        futs = {ex.submit(_job, j): i for i, j in enumerate(jobs)}
        for f in cf.as_completed(futs):
            done(futs[f], f.result())
    except BaseException:
        _stop_workers(ex)
        raise
    ex.shutdown()


def table(results: Sequence[dict], metric: str = "rms") -> str:
    """A Markdown table: one row per target, one column per model, the error in `metric`
    (the Lambert-only error in the last column), as Ngan et al.'s table."""
    targets = list(dict.fromkeys(Path(r["target"]).name for r in results))
    models = list(dict.fromkeys(r["model"] for r in results))
    cell = {(Path(r["target"]).name, r["model"]): r for r in results}
    lines = ["| material | " + " | ".join(models) + " | Lambert only |", "|---" * (len(models) + 2) + "|"]
    for t in targets:
        row, lam = [], None
        for m in models:
            r = cell.get((t, m))
            if r is None:
                row.append("")
            elif "failed" in r:
                row.append("failed")
            else:
                row.append(f"{r['error'][metric]:.4g}")
                lam = r["lambert_error"][metric]
        lines.append(f"| {t} | " + " | ".join(row) + f" | {'' if lam is None else f'{lam:.4g}'} |")
    return "\n".join(lines)
