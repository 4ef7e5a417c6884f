"""The dense error of a reflectance model against a target, with its standard error.

    vs = gonio.metric.validation_set("paper_white_rgb.bsdf")   # 60,000 pairs
    vs.error(fitted_bsdf)             # Estimate(value=0.0123, stderr=0.0002), the 'rms' metric
    vs.errors(fitted_bsdf)            # {'rms': Estimate, 'log': Estimate, 'cbrt': Estimate}
    gonio.metric.dense_error(fitted_bsdf, target)   # the same in one call

The metrics are those `gonio.fit` fits (Ngan, Durand & Matusik 2005,
"Experimental Analysis of BRDF Models"; Forés et al. 2012 for the cube root):
means over direction pairs (wi, wo) with both polar angles ≤ 80°, uniform in
solid angle on that cap × cap, of the squared residual per RGB channel;

- ``rms``:  √mean(((ρ̂ − ρ) cos θi)²), Ngan et al.'s cosine-weighted RMS;
- ``log``:  √mean((log(1 + ρ̂ cos θi) − log(1 + ρ cos θi))²);
- ``cbrt``: √mean((∛(ρ̂ cos θi) − ∛(ρ cos θi))²).

A uniform grid of a few thousand pairs misses narrow peaks, so the mean is
estimated by Monte Carlo with importance sampling (Veach 1997, ch. 9, the
one-sample mixture estimator): wo is uniform on the cap; wi is drawn, in the
proportion `importance`, from the target's own sampler (`BSDF.sample`, which
puts directions where the target's energy is) and otherwise uniformly on the
cap; each pair is weighted by p_uniform(wi) / p_mixture(wi). Pairs whose wi
falls outside the cap count as zeros, so the estimate is unbiased whenever
the target's `pdf` is the density of its `sample`. A target without `sample`
and `pdf` gets a cosine-weighted mixture component instead. The standard error
is the sample standard deviation of the weighted terms over √n, carried
through the square root by the delta method (σ_√m = σ_m / (2√m)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

METRICS = ("rms", "log", "cbrt")
MAX_ANGLE_DEG = 80.0
#: Rec. 709 luminance weights of linear RGB (the in-plane peak ratio compares luminances).
_Y = np.array([0.2126, 0.7152, 0.0722])


class Estimate(NamedTuple):
    """A Monte Carlo estimate and its standard error."""

    value: float
    stderr: float

    def __format__(self, spec):
        spec = spec or ".4g"
        return f"{self.value:{spec}} ± {self.stderr:{spec}}"


def residual(metric: str, f: np.ndarray, t: np.ndarray, cos_i: np.ndarray) -> np.ndarray:
    """The per-pair, per-channel residual (n, 3) of prediction `f` against target `t` in `metric`."""
    a, b = f * cos_i[:, None], t * cos_i[:, None]
    if metric == "rms":
        return a - b
    if metric == "log":
        return np.log1p(np.maximum(a, 0)) - np.log1p(np.maximum(b, 0))
    if metric == "cbrt":
        return np.cbrt(a) - np.cbrt(b)
    raise ValueError(f"unknown metric '{metric}' (one of {', '.join(METRICS)})")


def _cap_uniform(u1, u2, cmax):
    """Directions uniform in solid angle on the cap θ ≤ acos(cmax)."""
    c = 1.0 - u1 * (1.0 - cmax)
    s = np.sqrt(np.maximum(0.0, 1.0 - c * c))
    p = 2.0 * np.pi * u2
    return np.stack([s * np.cos(p), s * np.sin(p), c], -1)


def _cosine(u1, u2):
    """Cosine-weighted directions on the hemisphere (pdf cos θ / π)."""
    r, p = np.sqrt(u1), 2.0 * np.pi * u2
    return np.stack([r * np.cos(p), r * np.sin(p), np.sqrt(np.maximum(0.0, 1.0 - u1))], -1)


def _eval(model, wi, wo) -> np.ndarray:
    f = np.asarray(model.eval(wi, wo), dtype=np.float64)
    if f.shape != (wi.shape[0], 3):
        f = np.broadcast_to(f.reshape(wi.shape[0], -1), (wi.shape[0], 3))
    return f


@dataclass
class ValidationSet:
    """Direction pairs, their importance weights and the target's values on them.

    wi, wo: (n, 3) float32; weight: (n,) float64, p_uniform / p_mixture (0 where
    wi lies outside the cap); target: (n, 3) float64, the target's f(wi, wo)."""

    wi: np.ndarray
    wo: np.ndarray
    weight: np.ndarray
    target: np.ndarray
    max_angle_deg: float
    seed: int

    @property
    def n(self) -> int:
        return int(self.wi.shape[0])

    @property
    def cos_i(self) -> np.ndarray:
        return self.wi[:, 2].astype(np.float64)

    def subset(self, index) -> "ValidationSet":
        """The pairs at `index` (a slice or index array), with their weights and target values."""
        c = np.ascontiguousarray
        return ValidationSet(c(self.wi[index]), c(self.wo[index]), c(self.weight[index]), c(self.target[index]),
                             self.max_angle_deg, self.seed)

    def values(self, model) -> np.ndarray:
        """`model`'s f on the set's pairs, (n, 3) float64."""
        return _eval(model, self.wi, self.wo)

    def error_of(self, f: np.ndarray, metric: str = "rms") -> Estimate:
        """The dense error of predicted values `f` (n, 3) in `metric`."""
        r = residual(metric, np.asarray(f, dtype=np.float64), self.target, self.cos_i)
        terms = self.weight * np.mean(r * r, axis=1)
        m = float(np.mean(terms))
        se_m = float(np.std(terms, ddof=1) / math.sqrt(terms.size)) if terms.size > 1 else float("inf")
        v = math.sqrt(max(m, 0.0))
        return Estimate(v, se_m / (2.0 * v) if v > 0 else se_m ** 0.5)

    def error(self, model, metric: str = "rms") -> Estimate:
        """The dense error of `model` (anything with `eval(wi, wo)`) in `metric`."""
        return self.error_of(self.values(model), metric)

    def errors(self, model) -> dict:
        """Every metric of `model`: {'rms': Estimate, 'log': ..., 'cbrt': ...}."""
        f = self.values(model)
        return {m: self.error_of(f, m) for m in METRICS}


def validation_set(target, n: int = 60000, seed: int = 0x5eed, max_angle_deg: float = MAX_ANGLE_DEG,
                   importance: float = 0.5) -> ValidationSet:
    """The dense validation set of `target` (a gonio BSDF, a file path, or anything
    with `eval(wi, wo)`; `sample`/`pdf` are used when present): `n` ≥ 50,000 pairs
    by default, a fraction `importance` of them drawn from the target's sampler."""
    if isinstance(target, (str, bytes)) or hasattr(target, "__fspath__"):
        from . import measured
        target = measured.load(target)
    if not callable(getattr(target, "eval", None)):
        raise TypeError(f"a validation target needs eval(wi, wo), got {type(target).__name__}")
    n = int(n)
    if n < 2:
        raise ValueError(f"validation_set: n must be at least 2, got {n}")
    if not 0.0 <= importance < 1.0:
        raise ValueError(f"validation_set: importance must be in [0, 1), got {importance}")
    if not 0.0 < max_angle_deg <= 90.0:
        raise ValueError(f"validation_set: max_angle_deg must be in (0, 90], got {max_angle_deg}")
    cmax = math.cos(math.radians(max_angle_deg))
    cap = 2.0 * np.pi * (1.0 - cmax)
    rng = np.random.default_rng(seed)
    # Stratified uniforms (n strata on the first dimension) keep the wo spread even.
    u = rng.random((n, 5))
    u[:, 0] = (np.arange(n) + u[:, 0]) / n
    rng.shuffle(u[:, 0])
    wo = _cap_uniform(u[:, 0], u[:, 1], cmax)
    n_imp = int(round(importance * n))
    own = callable(getattr(target, "sample", None)) and callable(getattr(target, "pdf", None))
    wi = _cap_uniform(u[:, 2], u[:, 3], cmax)
    wo32 = wo.astype(np.float32)
    if n_imp:
        if own:
            s = target.sample(wo32[:n_imp], np.ascontiguousarray(np.stack([u[:n_imp, 4], u[:n_imp, 2], u[:n_imp, 3]], -1),
                                                                  dtype=np.float32))
            ok = np.asarray(s.lobe) != 0
            wi[:n_imp] = np.where(ok[:, None], np.asarray(s.wi, dtype=np.float64), np.array([0.0, 0.0, -1.0]))
        else:
            wi[:n_imp] = _cosine(u[:n_imp, 2], u[:n_imp, 3])
    wi32 = wi.astype(np.float32)
    zi = wi32[:, 2].astype(np.float64)
    inside = zi >= np.float32(cmax)
    p_u = np.where(inside, 1.0 / cap, 0.0)
    if own:
        p_own = np.asarray(target.pdf(wi32, wo32), dtype=np.float64)
    else:
        p_own = np.maximum(zi, 0.0) / np.pi
    frac = n_imp / n
    p_mix = frac * p_own + (1.0 - frac) * p_u
    weight = np.where(inside & (p_mix > 0), p_u / np.where(p_mix > 0, p_mix, 1.0), 0.0)
    tv = _eval(target, wi32, wo32)
    bad = ~np.isfinite(tv)
    if bad.any():
        raise ValueError(f"validation_set: the target evaluates to non-finite values at {int(bad.any(1).sum())} pairs")
    return ValidationSet(wi32, wo32, weight, tv, float(max_angle_deg), int(seed))


def dense_error(model, target, metric: str = "rms", n: int = 60000, seed: int = 0x5eed) -> Estimate:
    """The dense error of `model` against `target` in `metric` (see `validation_set`)."""
    return validation_set(target, n=n, seed=seed).error(model, metric)


def peak_ratios(model, target, angles_deg=(0.0, 30.0, 60.0, 75.0)) -> dict:
    """In-plane peak ratio: the luminance of `model` over that of `target` at the
    mirror configuration wi = (−sin θo, 0, cos θo), wo = (sin θo, 0, cos θo),
    for each θo in `angles_deg` (keys like '30'); NaN where the target is 0."""
    t = np.radians(np.asarray(angles_deg, dtype=np.float64))
    wo = np.stack([np.sin(t), np.zeros_like(t), np.cos(t)], -1).astype(np.float32)
    wi = (wo * np.array([-1.0, 1.0, 1.0], dtype=np.float32)).astype(np.float32)
    ym, yt = _eval(model, wi, wo) @ _Y, _eval(target, wi, wo) @ _Y
    out = {}
    for a, m, tt in zip(angles_deg, ym, yt):
        out[f"{a:g}"] = float(m / tt) if tt > 0 else float("nan")
    return out
