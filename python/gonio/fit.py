"""Fitting analytic BSDF models to measured (or any) reflectance data.

    r = gonio.fit("paper_white_rgb.bsdf", model="roughconductor")
    r.params        # a dictionary gonio.load accepts
    r.error         # {'rms': ..., 'log': ..., 'cbrt': ...} on the fit's sample set
    r.save("report/")   # report.json, lobes.png, report.html

The fitter is generic: the free parameters of a model, their bounds and
starting values come from its declarations (`gonio.models()`: float and rgb
parameters with a default, bounded by their `ui_min`/`ui_max`), so any
registered model (or a `UserModel` declared in Python) can be fitted.

Metrics (Ngan, Durand & Matusik 2005, "Experimental Analysis of BRDF
Models"; Forés et al. 2012 for the cube root), over direction pairs with
both angles ≤ 80°, uniformly spread in solid angle:

- ``rms``:  √mean(((ρ̂ − ρ) cos θi)²), the cosine-weighted RMS of Ngan et al.;
- ``log``:  √mean((log(1 + ρ̂ cos θi) − log(1 + ρ cos θi))²);
- ``cbrt``: √mean((∛(ρ̂ cos θi) − ∛(ρ cos θi))²).

``lobes=2`` fits the model plus a Lambertian lobe ("each plus Lambert", as
Ngan et al.), as the blend (1 − w)·model + w·diffuse(ρ): the result is the
Mitsuba dictionary {"type": "blendbsdf", "weight": w, ...}; the sum itself is
evaluated by the fitter, so it works whether or not `blendbsdf` is registered.
Optimization: `scipy.optimize.least_squares` (trust-region reflective,
bounded, finite-difference Jacobian) from several starts: the declared
defaults, the Lambert-only fit and quasi-random points of the box.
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

from . import _bsdf

METRICS = ("rms", "log", "cbrt")
#: The analytic families Ngan et al. 2005 compared (and their Mitsuba relatives), where registered.
# (roughplastic is left out: each load precomputes its Fresnel tables, ~0.6 s, too slow for a fit.)
BUILTIN_FITS = ("ward", "blinn_phong", "phong", "lafortune", "ashikhmin_shirley", "cook_torrance", "roughconductor",
                "principled")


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


def free_parameters(model, fixed: Mapping[str, Any] | None = None, free: Sequence[str] | None = None,
                    isotropic: bool = False) -> list[_Free]:
    """The parameters the fitter varies: float/rgb parameters with a default
    (plus any named in `free`), minus those in `fixed`; bounds from the ui range.
    For an isotropic target, Mitsuba's convention of an optional `P` standing
    for `P_u` = `P_v` (e.g. alpha for alpha_u, alpha_v) fits `P` alone."""
    name, params, _ = _decls(model)
    fixed = dict(fixed or {})
    extra = set(free or ())
    if isotropic:
        names = {p["name"]: p for p in params}
        for p in params:
            n = p["name"]
            if p.get("default") is None and f"{n}_u" in names and f"{n}_v" in names \
                    and f"{n}_u" not in fixed and f"{n}_v" not in fixed and f"{n}_u" not in extra and f"{n}_v" not in extra:
                extra.add(n)
                params = [q for q in params if q["name"] not in (f"{n}_u", f"{n}_v")]
    known = {p["name"] for p in params}
    for n in list(fixed) + list(extra):
        if n not in known:
            import difflib
            close = difflib.get_close_matches(n, known, n=2)
            raise ValueError(f"{name}: unknown parameter '{n}'" + (f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""))
    out = []
    for p in params:
        if p["name"] in fixed:
            continue
        kind = p["kind"]
        if kind not in ("float", "rgb", "ior") or (p.get("default") is None and p["name"] not in extra):
            continue
        if kind == "ior" and p["name"] not in extra:
            continue
        lo, hi = float(p.get("ui_min", p.get("min"))), float(p.get("ui_max", p.get("max")))
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
            continue
        d = p.get("default")
        if isinstance(d, str) or d is None:
            d = 0.5 * (lo + hi)
        out.append(_Free(p["name"], 3 if kind == "rgb" else 1, lo, hi, d, lo > 0 and hi / lo >= 100.0))
    return out


class _Space:
    """The box [0, 1]^n of normalized parameters and its map to dictionaries."""

    def __init__(self, name, frees: list[_Free], fixed: Mapping[str, Any], lobes: int):
        self.name, self.frees, self.fixed, self.lobes = name, frees, dict(fixed), lobes
        self.n_model = sum(f.size for f in frees)
        self.n = self.n_model + (4 if lobes == 2 else 0)   # + weight w and diffuse ρ (rgb)

    @staticmethod
    def _to(z, f: _Free):
        z = np.clip(z, 0.0, 1.0)
        return f.lo * (f.hi / f.lo) ** z if f.log else f.lo + z * (f.hi - f.lo)

    @staticmethod
    def _from(v, f: _Free):
        v = np.clip(np.asarray(v, dtype=float), f.lo, f.hi)
        return np.log(v / f.lo) / np.log(f.hi / f.lo) if f.log else (v - f.lo) / (f.hi - f.lo)

    def model_dict(self, z) -> dict:
        d = {"type": self.name}
        d.update(self.fixed)
        i = 0
        for f in self.frees:
            v = self._to(z[i:i + f.size], f)
            d[f.name] = float(v[0]) if f.size == 1 else [float(x) for x in v]
            i += f.size
        return d

    def split(self, z):
        """(model dict, w, ρ) of a point; w = 0 and ρ = None for one lobe."""
        md = self.model_dict(z)
        if self.lobes == 1:
            return md, 0.0, None
        t = np.clip(z[self.n_model:], 0.0, 1.0)
        return md, float(t[0]), t[1:4].astype(float)

    def default_point(self):
        z = []
        for f in self.frees:
            d = f.default
            d = [d] * f.size if np.ndim(d) == 0 else list(d)
            z += list(self._from(d, f))
        if self.lobes == 2:
            z += [0.5, 0.5, 0.5, 0.5]
        return np.array(z, dtype=float)

    def result_dict(self, z) -> dict:
        md, w, rho = self.split(z)
        if self.lobes == 1:
            return md
        return {"type": "blendbsdf", "weight": w, "bsdf_0": md,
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
    a, b = f * cos_i[:, None], t * cos_i[:, None]
    if metric == "rms":
        r = a - b
    elif metric == "log":
        r = np.log1p(np.maximum(a, 0)) - np.log1p(np.maximum(b, 0))
    elif metric == "cbrt":
        r = np.cbrt(a) - np.cbrt(b)
    else:
        raise ValueError(f"unknown metric '{metric}' (one of {', '.join(METRICS)})")
    return r.ravel()


def errors(f: np.ndarray, t: np.ndarray, cos_i: np.ndarray) -> dict:
    """Every metric of a prediction `f` against the target `t` (both (n, 3))."""
    return {m: float(np.sqrt(np.mean(_residual(m, f, t, cos_i) ** 2))) for m in METRICS}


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


_LAMBERT = None


def _lambert_eval(wi, wo, rho):
    up = ((wi[:, 2] > 0) & (wo[:, 2] > 0)).astype(np.float64)
    return up[:, None] * (np.asarray(rho, dtype=np.float64)[None, :] / np.pi)


# ----------------------------------------------------------------------------- the fit

@dataclass
class FitResult:
    """A fit: `params` (a dictionary gonio.load accepts), `error` (every metric),
    `lambert_error` (the same for the best Lambert-only fit), timing and the
    optimizer's record. `bsdf` is the fitted BSDF; `save(dir)` writes the report."""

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
    _target_obj: Any = field(default=None, repr=False, compare=False)
    _build: Any = field(default=None, repr=False, compare=False)

    @property
    def bsdf(self):
        """The fitted BSDF (a gonio.BSDF where loadable, else a `Blend` of its lobes)."""
        names = {m["name"] for m in _bsdf.models()}
        build = self._build or _bsdf.load
        if self.lobes == 1:
            return build(self.params)
        if "blendbsdf" in names and build is _bsdf.load:
            return _bsdf.load(self.params)
        return Blend(build(self.params["bsdf_0"]), _bsdf.load(self.params["bsdf_1"]), self.params["weight"])

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("target", "model", "metric", "lobes", "params", "error", "lambert_error",
                                              "lambert_params", "time", "nfev", "starts", "success", "message", "samples")}

    def to_json(self, path=None) -> str:
        s = json.dumps(self.to_dict(), indent=2)
        if path is not None:
            _atomic_text(path, s)
        return s

    def save(self, report_dir, html: bool = True, png: bool = True) -> dict:
        """Write report.json, lobes.png and report.html into `report_dir`; returns their paths."""
        from . import fit_report
        return fit_report.save(self, report_dir, html=html, png=png)

    def __repr__(self):
        e = ", ".join(f"{k}={v:.4g}" for k, v in self.error.items())
        return f"FitResult({self.model} → {Path(self.target).name}: {e}; {self.time:.2f} s)"


def _atomic_text(path, s: str):
    from ._atomic import write_text

    write_text(path, s)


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
        return target, repr(target), not bool(getattr(target, "model", {}).get("anisotropic", False)) if isinstance(target, _bsdf.BSDF) else True
    raise TypeError(f"a fit target must be a file path or a BSDF, got {type(target).__name__}")


def fit(target, model="roughconductor", metric: str = "rms", lobes: int | None = None, fixed: Mapping[str, Any] | None = None,
        starts: int = 4, free: Sequence[str] | None = None, samples: int = 6000, max_nfev: int = 100,
        progress: bool | None = None, seed: int = 0) -> FitResult:
    """Fit `model` to `target` (a .bsdf / .binary path or any BSDF).

    metric: 'rms' (Ngan et al.'s cosine-weighted RMS), 'log' or 'cbrt'.
    lobes: 1 (the model alone) or 2 (model + Lambert, the default except for
    `diffuse`; a model's own diffuse term stays free). fixed: parameters held at given values. starts:
    number of starting points. free: extra parameters to fit (e.g. optional
    or IOR ones). samples: about how many direction pairs to compare.
    progress: a tqdm bar over the starts (default: when stderr is a terminal).
    """
    from scipy.optimize import least_squares

    if metric not in METRICS:
        raise ValueError(f"unknown metric '{metric}' (one of {', '.join(METRICS)})")
    name, params, build = _decls(model)
    if lobes is None:
        lobes = 1 if name == "diffuse" else 2
    if lobes not in (1, 2):
        raise ValueError(f"lobes must be 1 or 2, got {lobes}")
    fixed = dict(fixed or {})
    starts = max(1, int(starts))
    t0 = _time.perf_counter()
    tb, tname, iso = _target(target)
    wi, wo = sample_directions(samples, isotropic=iso, seed=seed)
    tv = np.asarray(tb.eval(wi, wo), dtype=np.float64)
    if not np.all(np.isfinite(tv)):
        raise ValueError(f"{tname}: the target evaluates to non-finite values")
    cos_i = wi[:, 2].astype(np.float64)
    frees = free_parameters(model, fixed, free, isotropic=iso)
    frees = _sensitive(frees, name, fixed, build, wi, wo,
                       reflection_only=not (int(getattr(tb, "flags", 0) or 0) & int(_bsdf.Lobe.TRANSMISSION)))
    space = _Space(name, frees, fixed or {}, lobes)
    if space.n == 0:
        raise ValueError(f"{name}: no free parameters to fit (all fixed?)")
    scale = 1.0 / math.sqrt(tv.size)
    cache: dict = {}

    def predict(z):
        key = z.tobytes()
        if key in cache:
            return cache[key]
        md, w, rho = space.split(z)
        try:
            f = np.asarray(build(md).eval(wi, wo), dtype=np.float64)
        except (ValueError, TypeError) as e:
            raise ValueError(f"{name}: cannot evaluate {md}: {e}") from None
        f = np.nan_to_num(f, nan=0.0, posinf=1e6)
        if lobes == 2:
            f = (1 - w) * f + w * _lambert_eval(wi, wo, rho)
        if len(cache) > 64:
            cache.clear()
        cache[key] = f
        return f

    def fun(z):
        return _residual(metric, predict(z), tv, cos_i) * scale

    # Forward-difference Jacobian, its columns evaluated concurrently (eval releases the GIL).
    step = 1e-4
    pool = _pool()

    def jac(z):
        r0 = fun(z)
        def col(j):
            zj = z.copy()
            h = step if zj[j] + step <= 1.0 else -step
            zj[j] += h
            return (_residual(metric, _predict_nocache(zj), tv, cos_i) * scale - r0) / h
        cols = list(pool.map(col, range(z.size))) if pool is not None else [col(j) for j in range(z.size)]
        return np.stack(cols, axis=1)

    def _predict_nocache(z):
        md, w, rho = space.split(z)
        f = np.nan_to_num(np.asarray(build(md).eval(wi, wo), dtype=np.float64), nan=0.0, posinf=1e6)
        if lobes == 2:
            f = (1 - w) * f + w * _lambert_eval(wi, wo, rho)
        return f

    # Lambert-only fit: the floor every fit must beat, and a starting point.
    lam_rho = _fit_lambert(tv, wi, wo, cos_i, metric)
    lam_err = errors(_lambert_eval(wi, wo, lam_rho), tv, cos_i)

    x0s = [space.default_point()]
    diffuse_names = ("diffuse_reflectance", "reflectance")
    if lobes == 2:
        # Near the Lambert-only fit: the model's colours low (its own diffuse off), w = 0.9.
        z, i = space.default_point(), 0
        for f in frees:
            if f.size == 3:
                z[i:i + 3] = 0.0 if f.name in diffuse_names else 0.1
            i += f.size
        z[space.n_model:] = [0.9, *np.clip(lam_rho / 0.9, 0, 1)]
        x0s.append(z)
    if any(f.name in diffuse_names for f in frees):
        # Start from the Lambert fit: diffuse colour = its ρ, other colours at a tenth of their range.
        z, i = space.default_point(), 0
        for f in frees:
            if f.size == 3:
                z[i:i + 3] = space._from(lam_rho, f) if f.name in diffuse_names else 0.1
            i += f.size
        if lobes == 2:
            z[space.n_model:] = [0.05, *np.clip(lam_rho, 0, 1)]
        x0s.append(z)
    if starts > len(x0s):
        for p in _halton(starts - len(x0s), space.n, seed):
            x0s.append(0.05 + 0.9 * p)
    x0s = x0s[:starts] if starts >= 2 else x0s[:1]

    import sys
    show = progress if progress is not None else bool(getattr(sys.stderr, "isatty", lambda: False)())
    it = x0s
    bar = None
    if show:
        from tqdm.auto import tqdm
        bar = tqdm(x0s, desc=f"{name} → {Path(tname).name}", unit="start", leave=False)
        it = bar
    best, nfev, msgs = None, 0, []
    with _one_blas_thread():
        best, nfev, msgs = _run_starts(least_squares, fun, jac, it, max_nfev, bar)
    if bar is not None:
        bar.close()
    fv = predict(best.x)
    err = errors(fv, tv, cos_i)
    res = FitResult(target=tname, model=name, metric=metric, lobes=lobes, params=space.result_dict(best.x), error=err,
                    lambert_error=lam_err, lambert_params={"type": "diffuse", "reflectance": [float(x) for x in lam_rho]},
                    time=_time.perf_counter() - t0, nfev=int(nfev), starts=len(x0s), success=bool(best.status > 0),
                    message=str(best.message), samples=int(wi.shape[0]), _target_obj=tb,
                    _build=None if build is _bsdf.load else build)
    return res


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


class _one_blas_thread:
    """Hold BLAS to one thread during the optimization: the SVDs of the small
    trust-region problems only lose time to OpenBLAS's threads (most of all on
    a busy machine). A no-op without threadpoolctl."""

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


def _run_starts(least_squares, fun, jac, starts, max_nfev, bar):
    best, nfev, msgs = None, 0, []
    for x0 in starts:
        r = least_squares(fun, x0, jac=jac, bounds=(0.0, 1.0), method="trf", x_scale="jac",
                          max_nfev=max_nfev, ftol=1e-6, xtol=1e-6, gtol=1e-8)
        nfev += r.nfev
        if best is None or r.cost < best.cost:
            best = r
        msgs.append(r.message)
        if bar is not None:
            bar.set_postfix(error=f"{math.sqrt(2 * best.cost):.4g}")
    return best, nfev, msgs


def _sensitive(frees, name, fixed, build, wi, wo, reflection_only=True):
    """Probe each parameter at both ends of its range (the rest at defaults):
    drop those that do not change eval on the sample set (e.g. sampling
    rates), and, for a reflection-only target, hold those that switch on a
    transmission lobe (e.g. principled's spec_trans) at their default."""
    probe = slice(None, None, max(1, wi.shape[0] // 1500))
    base = {"type": name, **fixed}
    for f in frees:
        base[f.name] = f.default
    keep = []
    for f in frees:
        vals, trans = [], []
        for v in (f.lo, f.hi):
            d = dict(base)
            d[f.name] = v if f.size == 1 else [v] * 3
            try:
                b = build(d)
                vals.append(np.asarray(b.eval(wi[probe], wo[probe]), dtype=np.float64))
                trans.append(bool(int(getattr(b, "flags", 0)) & int(_bsdf.Lobe.TRANSMISSION)))
            except (ValueError, TypeError):
                vals.append(None)
                trans.append(False)
        if reflection_only and any(trans):
            continue
        if vals[0] is None or vals[1] is None or not np.array_equal(vals[0], vals[1]):
            keep.append(f)
    return keep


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


def _fit_lambert(tv, wi, wo, cos_i, metric):
    up = ((wi[:, 2] > 0) & (wo[:, 2] > 0)).astype(np.float64)
    c = up * cos_i
    # RMS: closed form ρ = π Σ t c² / Σ c²; other metrics refine from it.
    rho = np.clip(np.pi * (tv * (c**2)[:, None]).sum(0) / max((c**2).sum(), 1e-30), 0.0, 1.0)
    if metric != "rms":
        from scipy.optimize import least_squares
        r = least_squares(lambda x: _residual(metric, _lambert_eval(wi, wo, x), tv, cos_i), rho, bounds=(0.0, 1.0))
        rho = r.x
    return rho


# ----------------------------------------------------------------------------- many fits

def _job(args: dict) -> dict:
    """One fit of a table (top level, so process pools and Dask can ship it)."""
    t0 = _time.perf_counter()
    try:
        r = fit(args["target"], model=args["model"], metric=args.get("metric", "rms"), lobes=args.get("lobes"),
                fixed=args.get("fixed"), starts=args.get("starts", 4), samples=args.get("samples", 6000), progress=False)
        out = r.to_dict()
        if args.get("report_dir"):
            d = Path(args["report_dir"]) / f"{Path(args['target']).stem}__{args['model']}"
            r.save(d, html=args.get("html", True), png=args.get("png", True))
            out["report"] = os.fspath(d)
        return out
    except Exception as e:  # a failed fit is a row of the table, not a crash of the batch
        return {"target": os.fspath(args["target"]), "model": args["model"], "failed": f"{type(e).__name__}: {e}",
                "time": _time.perf_counter() - t0}


def _init_worker():
    # One rayon thread per worker process: the pool already uses every core.
    os.environ.setdefault("RAYON_NUM_THREADS", "1")


def fit_many(targets: Sequence, models: Sequence, metric: str = "rms", lobes: int | None = None, starts: int = 4,
             samples: int = 6000, fixed: Mapping | None = None, report_dir=None, workers: int | None = None,
             scheduler: Any = None, progress: bool = True, png: bool = True) -> list[dict]:
    """Fit every target × model on all cores (a process pool), or on a Dask
    cluster when `scheduler` is an address or a `dask.distributed.Client`.
    Returns one dict per fit (as `FitResult.to_dict()`, or with 'failed')."""
    jobs = [{"target": os.fspath(t), "model": m, "metric": metric, "lobes": lobes, "starts": starts, "samples": samples,
             "fixed": dict(fixed or {}), "report_dir": os.fspath(report_dir) if report_dir else None, "png": png, "html": png}
            for t in targets for m in models]
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(jobs), desc="fits", unit="fit")
    results: list = [None] * len(jobs)
    if scheduler is not None:
        from dask.distributed import Client
        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            from .fit_jobs import run_on_dask   # ships each target's bytes; reports are written here
            results = run_on_dask(client, jobs, bar)
        finally:
            if client is not scheduler:
                client.close()
    else:
        import concurrent.futures as cf
        import multiprocessing as mp
        workers = workers or os.cpu_count() or 1
        if workers == 1 or len(jobs) == 1:
            for i, j in enumerate(jobs):
                results[i] = _job(j)
                if bar is not None:
                    bar.update(1)
        else:
            with cf.ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn"),
                                        initializer=_init_worker) as ex:
                futs = {ex.submit(_job, j): i for i, j in enumerate(jobs)}
                for f in cf.as_completed(futs):
                    results[futs[f]] = f.result()
                    if bar is not None:
                        bar.update(1)
    if bar is not None:
        bar.close()
    return results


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
