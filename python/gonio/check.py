"""`gonio.check`: is this BSDF right?

Runs property checks on a `gonio.BSDF` or any object of the BSDF protocol
(`help(gonio.protocol)`) and returns a `Report`:

=============  ==============================================================
finite         f, pdf and sample records are finite and non-negative on a
               dense set of direction pairs, grazing ones included
reciprocity    Helmholtz reciprocity f(wi, wo) = f(wo, wi) for reflection;
               for transmission its generalized form f(wi, wo)·η(wi)²
               symmetric (Veach 1997, §5.2); figure: worst relative error
               beyond float32 noise (each value's change under ulp-sized
               moves of its directions, `_f32_noise`)
energy         directional albedo ρ(wo) ≤ 1 (adjoint, all lobes) over a grid
               of wo; figure: the largest albedo and where
weight         sample weight·pdf = f·|cos θi| for non-delta samples
pdf            pdf(wi, wo) equals the pdf that sample() reported
chi2           Pearson χ² goodness of fit of sample() against pdf() on a
               (φ, cos θ) grid of the sphere (the test of Mitsuba 3 and
               pbrt-v4); figure: the smallest p-value; a PNG of observed vs
               expected counts on failure
furnace        white furnace: the mean sample weight against the albedo
               integrated from eval (quadrature)
=============  ==============================================================

Delta lobes (ideal mirror/refraction) have eval = pdf = 0: their samples are
left out of weight/pdf/chi2 (chi2 is skipped with a reason when all lobes are
delta), and the energy check integrates them from the sample weights.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .protocol import as_bsdf
from .reflectance import _integrate_parts

CHECKS = ("finite", "reciprocity", "energy", "weight", "pdf", "chi2", "furnace")

TITLES = {
    "finite": "finite and non-negative",
    "reciprocity": "Helmholtz reciprocity",
    "energy": "energy conservation",
    "weight": "sample weight = f·|cos θi|/pdf",
    "pdf": "pdf() = sample pdf",
    "chi2": "χ² fit of sample to pdf",
    "furnace": "white furnace",
}


@dataclass
class Row:
    """One check: name, verdict ('pass', 'FAIL', 'skip'), measured figure, details."""

    name: str
    verdict: str
    figure: float | None
    figure_text: str
    details: str
    data: dict = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def title(self) -> str:
        return TITLES.get(self.name, self.name)

    @property
    def passed(self) -> bool:
        return self.verdict != "FAIL"

    def __repr__(self) -> str:
        return f"Row({self.name!r}, {self.verdict!r}, {self.figure_text!r})"


@dataclass
class Report:
    """The result of `gonio.check`: `.passed`, `.rows`, `report['chi2']`, `.to_text()`, `.to_json()`."""

    bsdf: str
    rows: list

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.rows)

    @property
    def failed(self) -> list:
        """Names of the failed checks."""
        return [r.name for r in self.rows if r.verdict == "FAIL"]

    def __getitem__(self, name: str) -> Row:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(f"no check named {name!r} in this report (have {', '.join(r.name for r in self.rows)})")

    def __contains__(self, name) -> bool:
        return any(r.name == name for r in self.rows)

    def to_text(self) -> str:
        w_fig = max([len(r.figure_text) for r in self.rows] + [6])
        lines = [f"gonio check: {self.bsdf}",
                 f"  {'check':<12} {'verdict':<8} {'figure':<{w_fig}}  details"]
        for r in self.rows:
            lines.append(f"  {r.name:<12} {r.verdict:<8} {r.figure_text:<{w_fig}}  {r.details}")
        n_fail = len(self.failed)
        n_skip = sum(r.verdict == "skip" for r in self.rows)
        lines.append(f"{'PASSED' if self.passed else 'FAILED'}: {len(self.rows) - n_fail - n_skip} passed, "
                     f"{n_fail} failed, {n_skip} skipped" + (f" (failed: {', '.join(self.failed)})" if n_fail else ""))
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.to_text()

    def __repr__(self) -> str:
        return self.to_text()

    def to_dict(self) -> dict:
        return {"bsdf": self.bsdf, "passed": self.passed, "failed": self.failed,
                "checks": [{**asdict(r), "title": r.title} for r in self.rows]}

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), default=_json_default, **kw)


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


# ---------------------------------------------------------------------------
# directions


def _sph(theta, phi) -> np.ndarray:
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    s = np.sin(theta)
    z = np.cos(theta)
    z = np.where(np.isclose(theta, np.pi / 2, atol=1e-12, rtol=0), 0.0, z)   # exactly on the horizon
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)


def _direction_set() -> np.ndarray:
    """Directions over both hemispheres, denser toward the horizon, horizon included."""
    th = np.radians([0, 0.5, 5, 15, 30, 45, 60, 75, 85, 89, 89.9, 90])
    ph = np.radians([0, 37, 90, 143, 180, 217, 270, 323])
    t, p = np.meshgrid(th, ph, indexing="ij")
    up = _sph(t.ravel(), p.ravel())
    up = np.unique(np.round(up, 12), axis=0)
    down = up[up[:, 2] > 0] * np.array([1, 1, -1])
    return np.concatenate([up, down])


def _random_dirs(rng, n) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _deg(w) -> str:
    t = np.degrees(np.arccos(np.clip(w[2], -1, 1)))
    p = np.degrees(np.arctan2(w[1], w[0])) % 360
    return f"θ={t:.4g}°, φ={p:.4g}°"


def _rel(a, b, floor):
    return np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)


# ---------------------------------------------------------------------------
# the checks


class _Ctx:
    def __init__(self, ad, opts):
        self.ad = ad
        self.o = opts
        self.rng = np.random.default_rng(opts["seed"])
        self._two_sided = None
        self._albedo = {}

    def albedo_parts(self, wo, beam=False):
        """The adjoint albedo integral over all lobes at wo (cached: energy and furnace share it);
        beam=True: over the second argument, ∫ f(wo, x) |cos θx| dωx."""
        key = (tuple(np.round(wo, 9)), beam)
        if key not in self._albedo:
            self._albedo[key] = _integrate_parts(self.ad, wo, None, "all", self.o["albedo_tol"], True,
                                                 self.o["albedo_samples"], seed=self.o["seed"] + 3, beam=beam)
        return self._albedo[key]

    def below_active(self) -> bool:
        """Whether the BSDF does anything for wo below the surface (transmissive or two-sided)."""
        if self._two_sided is None:
            rng = np.random.default_rng(11)
            wo = _random_dirs(rng, 4096)
            wo[:, 2] = -np.abs(wo[:, 2]) - 1e-3
            wo /= np.linalg.norm(wo, axis=1, keepdims=True)
            wi = _random_dirs(rng, 4096)
            f = self.ad.eval(wi, wo)
            s = self.ad.sample(wo, rng.random((4096, 3)))
            self._two_sided = bool(np.nanmax(np.abs(f), initial=0) > 0 or s.valid.any())
        return self._two_sided

    def wo_grid(self, thetas_deg) -> np.ndarray:
        iso = self.ad.is_isotropic()
        phis = [0.0] if iso else [0.0, 45.0, 90.0, 135.0]
        t, p = np.meshgrid(np.radians(thetas_deg), np.radians(phis), indexing="ij")
        up = _sph(t.ravel(), p.ravel())
        up = np.unique(np.round(up, 12), axis=0)
        if self.below_active():
            up = np.concatenate([up, up * np.array([1, 1, -1])])
        return up


def _check_finite(c: _Ctx) -> Row:
    ad = c.ad
    d = _direction_set()
    i, j = np.meshgrid(np.arange(len(d)), np.arange(len(d)), indexing="ij")
    wi = np.concatenate([d[i.ravel()], _random_dirs(c.rng, 20000)])
    wo = np.concatenate([d[j.ravel()], _random_dirs(c.rng, 20000)])
    problems = []
    f = ad.eval(wi, wo)
    p = ad.pdf(wi, wo)
    bad_f = ~np.all(np.isfinite(f), axis=1) | np.any(f < 0, axis=1)
    bad_p = ~np.isfinite(p) | (p < 0)
    if bad_f.any():
        k = np.flatnonzero(bad_f)[0]
        problems.append(f"eval: {bad_f.sum()} bad, e.g. f={f[k].tolist()} at wi {_deg(wi[k])}, wo {_deg(wo[k])}")
    if bad_p.any():
        k = np.flatnonzero(bad_p)[0]
        problems.append(f"pdf: {bad_p.sum()} bad, e.g. pdf={p[k]} at wi {_deg(wi[k])}, wo {_deg(wo[k])}")
    # Sample records, with the corners of the unit cube among the uniforms.
    corners = np.array([[a, b, e] for a in (0.0, 1 - 2**-24) for b in (0.0, 1 - 2**-24) for e in (0.0, 1 - 2**-24)])
    m = 64
    wos = np.repeat(d, m + len(corners), axis=0)
    u = np.concatenate([np.concatenate([c.rng.random((m, 3)), corners]) for _ in range(len(d))])
    s = ad.sample(wos, u)
    v = s.valid
    norm = np.linalg.norm(s.wi, axis=1)
    bad_s = v & (~np.all(np.isfinite(s.weight), axis=1) | np.any(s.weight < 0, axis=1) | ~np.isfinite(s.pdf)
                 | (s.pdf <= 0) | ~(np.abs(norm - 1) < 1e-3))
    if bad_s.any():
        k = np.flatnonzero(bad_s)[0]
        problems.append(f"sample: {bad_s.sum()} bad records, e.g. wi={np.round(s.wi[k], 5).tolist()} weight={s.weight[k].tolist()} "
                        f"pdf={s.pdf[k]} for wo {_deg(wos[k])}")
    n_bad = int(bad_f.sum() + bad_p.sum() + bad_s.sum())
    n = len(wi) * 2 + int(v.sum())
    fmin = float(np.nanmin(f)) if np.isfinite(f).any() else float("nan")
    details = "; ".join(problems) if problems else (
        f"{len(wi):,} direction pairs (grazing to 90°) and {int(v.sum()):,} samples; min f = {fmin:.3g}")
    return Row("finite", "FAIL" if n_bad else "pass", float(n_bad), f"{n_bad} bad of {n:,}", details,
               {"bad_eval": int(bad_f.sum()), "bad_pdf": int(bad_p.sum()), "bad_samples": int(bad_s.sum())})


def _robust_verdict(err, rtol):
    """Fail if the worst error exceeds 50·rtol or the 99th percentile exceeds rtol (float32 noise allowance)."""
    if len(err) == 0:
        return True, 0.0, 0.0
    worst = float(np.max(err))
    p99 = float(np.quantile(err, 0.99))
    return (worst <= 50 * rtol and p99 <= rtol), worst, p99


# Jitter of the directions for the float32 noise floor of reciprocity: 4 ulps of a unit vector's
# components in float32 (2^-21), small enough that a real asymmetry of the formula does not move.
_ULP_JITTER = 2.0 ** -21
_NOISE_DRAWS = 3
_NOISE_K = 4.0


def _f32_noise(ad, a, b, f, rng):
    """|f(a', b') − f(a, b)| at its largest over a few copies of (a, b) moved by float32 ulps:
    how much f changes under rounding alone (inputs and, through them, every intermediate). A
    difference f(a, b) − f(b, a) within a few times this is float32 noise, not an asymmetry: where f
    is tiny (e.g. far in a rough dielectric's tail, where h = −(η wi + wo) nearly cancels) it is
    large relative to f; where the formula is not reciprocal the difference is that of the formula,
    orders of magnitude above it."""
    dev = np.zeros_like(f)
    for _ in range(_NOISE_DRAWS):
        a2 = a + _ULP_JITTER * rng.standard_normal(a.shape)
        b2 = b + _ULP_JITTER * rng.standard_normal(b.shape)
        a2 /= np.linalg.norm(a2, axis=1, keepdims=True)
        b2 /= np.linalg.norm(b2, axis=1, keepdims=True)
        g = np.asarray(ad.eval(a2, b2), np.float64)
        dev = np.maximum(dev, np.abs(np.nan_to_num(g, nan=np.inf, posinf=np.inf) - f))
    return dev


def _beyond_noise(x, y, nx, ny, floor):
    """Relative asymmetry |x − y| / max(|x|, |y|) with the float32 noise of both sides taken off."""
    d = np.maximum(np.abs(x - y) - _NOISE_K * (nx + ny), 0.0)
    return d / np.maximum(np.maximum(np.abs(x), np.abs(y)), floor)


def _check_reciprocity(c: _Ctx) -> Row:
    """f(wi, wo) = f(wo, wi) (reflection), f·η(wi)² symmetric (transmission), compared beyond the
    float32 noise of each value (`_f32_noise`): the figure is the worst relative asymmetry that
    rounding cannot explain; the raw worst relative difference is in the details."""
    ad = c.ad
    rtol = c.o["rtol"]
    d = _direction_set()
    d = d[np.abs(d[:, 2]) >= np.cos(np.radians(88))]          # grazing pairs are the finite check's job
    i, j = np.meshgrid(np.arange(len(d)), np.arange(len(d)), indexing="ij")
    a = np.concatenate([d[i.ravel()], _random_dirs(c.rng, 20000)])
    b = np.concatenate([d[j.ravel()], _random_dirs(c.rng, 20000)])
    keep = (np.abs(a[:, 2]) > 1e-3) & (np.abs(b[:, 2]) > 1e-3)
    a, b = a[keep], b[keep]
    fab = np.asarray(ad.eval(a, b), np.float64)
    fba = np.asarray(ad.eval(b, a), np.float64)
    ok = np.all(np.isfinite(fab), 1) & np.all(np.isfinite(fba), 1)
    a, b, fab, fba = a[ok], b[ok], fab[ok], fba[ok]
    refl = a[:, 2] * b[:, 2] > 0
    scale = max(float(np.max(np.abs(fab), initial=0)), float(np.max(np.abs(fba), initial=0)))
    if scale == 0:
        return Row("reciprocity", "skip", None, "—", "eval is 0 everywhere (delta lobes only): nothing to compare")
    floor = 1e-6 * scale + 1e-30
    nab = _f32_noise(ad, a, b, fab, c.rng)
    nba = _f32_noise(ad, b, a, fba, c.rng)
    parts, data = [], {}
    worst_at = None
    # Reflection.
    e_r = _beyond_noise(fab[refl], fba[refl], nab[refl], nba[refl], floor).max(axis=1) if refl.any() else np.zeros(0)
    raw_r = _rel(fab[refl], fba[refl], floor).max(axis=1) if refl.any() else np.zeros(0)
    ok_r, w_r, p_r = _robust_verdict(e_r, rtol)
    parts.append(f"reflection: worst {w_r:.2g} beyond float32 noise over {int(refl.sum()):,} pairs "
                 f"(raw worst {float(np.max(raw_r, initial=0)):.2g})")
    data["reflection_worst"] = w_r
    data["reflection_raw_worst"] = float(np.max(raw_r, initial=0))
    if len(e_r):
        k = int(np.argmax(e_r))
        worst_at = (w_r, a[refl][k], b[refl][k], fab[refl][k], fba[refl][k])
    passed = ok_r
    worst = w_r
    # Transmission: f(wi, wo)·η(wi)² is symmetric.
    tr = ~refl
    has_t = tr.any() and (np.max(np.abs(fab[tr]), initial=0) > 0 or np.max(np.abs(fba[tr]), initial=0) > 0)
    if has_t:
        eta = ad.relative_ior()
        if eta is None:
            parts.append("transmission: skipped (η unknown: give the BSDF an 'eta' attribute or sample(...).eta)")
        else:
            ea = (np.where(a[tr, 2] < 0, eta, 1.0) ** 2)[:, None]
            eb = (np.where(b[tr, 2] < 0, eta, 1.0) ** 2)[:, None]
            ga, gb = fab[tr] * ea, fba[tr] * eb
            e_t = _beyond_noise(ga, gb, nab[tr] * ea, nba[tr] * eb, floor * eta * eta).max(axis=1)
            raw_t = float(np.max(_rel(ga, gb, floor * eta * eta), initial=0))
            ok_t, w_t, p_t = _robust_verdict(e_t, rtol)
            parts.append(f"transmission (f·η², η = {eta:.4g}): worst {w_t:.2g} beyond float32 noise over {int(tr.sum()):,} pairs "
                         f"(raw worst {raw_t:.2g})")
            data["transmission_worst"] = w_t
            data["transmission_raw_worst"] = raw_t
            passed = passed and ok_t
            if w_t > worst:
                k = int(np.argmax(e_t))
                worst_at = (w_t, a[tr][k], b[tr][k], ga[k], gb[k])
            worst = max(worst, w_t)
    details = "; ".join(parts)
    if not passed and worst_at is not None:
        w, x, y, f1, f2 = worst_at
        details += f"; worst at wi {_deg(x)}, wo {_deg(y)}: f(wi,wo)={np.round(f1, 6).tolist()} vs f(wo,wi)={np.round(f2, 6).tolist()}"
    return Row("reciprocity", "pass" if passed else "FAIL", worst, f"worst rel. err {worst:.2g}", details, data)


# Measured, known excesses of Mitsuba-compatible models, named in the verdict so that a FAIL is not
# taken for a gonio bug (the verdict stays FAIL: the model does reflect more than it receives).
_KNOWN_EXCESS = {
    "plastic": ("known: with diffuse_reflectance near 1, Mitsuba 3's plastic reflects 1.0011–1.0013 (Mitsuba 3.9.1 "
                "gives the same): the d'Eon & Irving fit of the internal diffuse Fresnel reflectance F_dr is about "
                "1e-3 off; gonio keeps Mitsuba's formula"),
}


def _check_energy(c: _Ctx) -> Row:
    """Both forms: ρ(wo) = ∫ f(wi, wo)|cos θi| dωi (what sampling wi integrates; a white furnace
    gets no brighter) and E(wi) = ∫ f(wi, wo)|cos θo| dωo (a beam from wi loses energy). They agree
    for reciprocal BSDFs; a non-reciprocal one (e.g. Phong's original 1/cos θi) can break one only."""
    wos = c.wo_grid(c.o["energy_theta"])
    best = None
    parts, failed, data = [], False, {"wo": wos}
    for beam, label in ((False, "ρ(wo) = ∫ f |cos θi| dωi"), (True, "∫ f(wi, ·) |cos θo| dωo")):
        vals, errs, methods = [], [], []
        for w in wos:
            v, e, dv, de, m = c.albedo_parts(w, beam)
            vals.append(v + dv)
            errs.append(e + de)
            methods.append(m)
        vals, errs = np.array(vals), np.array(errs)
        vals_ok = np.where(np.isfinite(vals), vals, np.inf)
        k, ch = np.unravel_index(np.argmax(vals_ok), vals.shape)
        rho, err = float(vals[k, ch]), float(errs[k, ch])
        bad = bool(np.any(vals - errs - 1.0 > c.o["energy_tol"])) or not np.all(np.isfinite(vals))
        failed |= bad
        where = "wo" if not beam else "wi"
        parts.append(f"{label}: max {rho:.4f} at {where} {_deg(wos[k])} ({'RGB'[ch]}){' > 1' if bad else ''}")
        data["beam" if beam else "albedo"] = vals
        data["beam_error" if beam else "error"] = errs
        data["methods" if not beam else "beam_methods"] = methods
        if best is None or not (rho <= best[0]):
            best = (rho, err)
    rho, err = best
    details = "; ".join(parts) + f"; {len(wos)} directions"
    model = (c.ad.declaration or {}).get("name")
    if failed and model in _KNOWN_EXCESS and rho - 1 < 2e-3:
        details += "; " + _KNOWN_EXCESS[model]
    return Row("energy", "FAIL" if failed else "pass", rho, f"max ρ = {rho:.4f} ± {err:.1g}", details, data)


def _consistency_samples(c: _Ctx):
    if "_cons" in c.o:
        return c.o["_cons"]
    ad = c.ad
    th = [5, 30, 60, 85]
    ph = [0, 70, 200]
    t, p = np.meshgrid(np.radians(th), np.radians(ph), indexing="ij")
    wo = _sph(t.ravel(), p.ravel())
    if c.below_active():
        wo = np.concatenate([wo, wo * np.array([1, 1, -1])])
    n = max(c.o["consistency_samples"] // len(wo), 16)
    wos = np.repeat(wo, n, axis=0)
    s = ad.sample(wos, c.rng.random((len(wos), 3)))
    m = s.valid & ~s.delta & np.all(np.isfinite(s.weight), 1) & np.isfinite(s.pdf) & (s.pdf > 0)
    wi, wo_m = s.wi[m], wos[m]
    f = ad.eval(wi, wo_m)
    pdf = ad.pdf(wi, wo_m)
    c.o["_cons"] = (s, m, wi, wo_m, f, pdf, int(s.valid.sum()), int((s.valid & s.delta).sum()))
    return c.o["_cons"]


def _check_weight(c: _Ctx) -> Row:
    s, m, wi, wo, f, pdf, n_valid, n_delta = _consistency_samples(c)
    if not m.any():
        why = "all samples are from delta lobes (their weights are checked by energy)" if n_delta else "no samples drawn"
        return Row("weight", "skip", None, "—", why)
    lhs = s.weight[m] * s.pdf[m][:, None]
    rhs = f * np.abs(wi[:, 2:3])
    floor = 1e-6 * max(float(np.max(rhs)), float(np.max(lhs))) + 1e-30
    e = _rel(lhs, rhs, floor).max(axis=1)
    ok, worst, p99 = _robust_verdict(e, c.o["rtol"])
    details = f"weight·pdf vs f·|cos θi| on {int(m.sum()):,} non-delta samples; 99th percentile {p99:.2g}"
    if not ok:
        k = int(np.argmax(e))
        details += (f"; worst at wo {_deg(wo[k])}, wi {_deg(wi[k])}: weight·pdf={np.round(lhs[k], 6).tolist()} "
                    f"vs f·|cos θi|={np.round(rhs[k], 6).tolist()}")
    return Row("weight", "pass" if ok else "FAIL", worst, f"worst rel. err {worst:.2g}", details, {"p99": p99})


def _check_pdf(c: _Ctx) -> Row:
    s, m, wi, wo, f, pdf, n_valid, n_delta = _consistency_samples(c)
    if not m.any():
        why = "all samples are from delta lobes (discrete probabilities)" if n_delta else "no samples drawn"
        return Row("pdf", "skip", None, "—", why)
    sp = s.pdf[m]
    floor = 1e-6 * float(np.max(sp)) + 1e-30
    e = _rel(pdf, sp, floor)
    ok, worst, p99 = _robust_verdict(e, c.o["rtol"])
    details = f"pdf(wi, wo) vs sample().pdf on {int(m.sum()):,} non-delta samples; 99th percentile {p99:.2g}"
    if not ok:
        k = int(np.argmax(e))
        details += f"; worst at wo {_deg(wo[k])}, wi {_deg(wi[k])}: pdf()={pdf[k]:.6g} vs sample {sp[k]:.6g}"
    return Row("pdf", "pass" if ok else "FAIL", worst, f"worst rel. err {worst:.2g}", details, {"p99": p99})


# ---- chi-square -------------------------------------------------------------


def _cell_integrals(ad, wo, cells, res, k):
    """∫ pdf over the (φ, cos θ) cells `cells` (flat indices) by the k×k trapezoid rule."""
    nx, ny = res
    cx, cy = cells % nx, cells // nx
    dx, dy = 2 * np.pi / nx, 2.0 / ny
    t = (np.arange(k) + 1e-4) * (1 - 2e-4) / (k - 1)          # Mitsuba's nudge off the cell borders
    wt = np.where((np.arange(k) == 0) | (np.arange(k) == k - 1), 0.5, 1.0) / (k - 1)
    phi = -np.pi + (cx[:, None, None] + t[None, :, None]) * dx
    z = -1.0 + (cy[:, None, None] + t[None, None, :]) * dy
    phi, z = np.broadcast_arrays(phi, z)
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1).reshape(-1, 3)
    out = np.empty(len(cells))
    pmin = np.inf
    step = max(1, 400_000 // (k * k))
    for s in range(0, len(cells), step):
        sl = slice(s * k * k, (s + step) * k * k)
        p = ad.pdf(d[sl], np.broadcast_to(wo, d[sl].shape)).reshape(-1, k, k)
        pmin = min(pmin, float(np.min(p)) if p.size else np.inf)
        out[s:s + step] = np.einsum("cij,i,j->c", np.where(np.isfinite(p), p, np.nan), wt, wt) * dx * dy
    return out, pmin


def _expected(ad, wo, res, ires, n, obs, max_k=385):
    """Cell integrals of pdf by the nested k → 2k−1 trapezoid rule (from k = `ires`, every cell
    to at least 13 points a side), refined per cell until two consecutive level pairs each
    differ by less than 0.05 standard deviations of the cell's count among n samples (a
    peaked integrand can agree across one pair by accident).

    The (at most 16) cells whose observed count disagrees most (> 5σ) are refined as well,
    so that a failure is not an artifact of the integration; where to refine does not bias
    the integral."""
    cells = np.arange(res[0] * res[1])
    k = ires
    cur, pmin = _cell_integrals(ad, wo, cells, res, k)
    calm = np.zeros(len(cells), int)          # consecutive levels at which the cell did not move
    todo = cells
    while k < max_k and len(todo):
        k2 = 2 * k - 1
        fine, pm = _cell_integrals(ad, wo, todo, res, k2)
        pmin = min(pmin, pm)
        moved = n * np.abs(fine - cur[todo]) > 0.05 * np.sqrt(np.maximum(n * np.abs(fine), 1.0))
        cur[todo] = fine
        calm[todo] = np.where(moved, 0, calm[todo] + 1)
        k = k2
        keep = (calm[todo] < 2) | (k < 13)
        z = np.abs(obs - n * cur) / np.sqrt(np.maximum(n * cur, 1.0))
        z[todo[keep]] = 0
        suspects = np.argsort(z)[::-1][:16]
        suspects = suspects[z[suspects] > 5]
        todo = np.union1d(todo[keep], suspects)
    unresolved = np.zeros(len(cells), bool)
    unresolved[todo] = True          # still moving at the finest level
    return cur, pmin, k, unresolved


def _chi2_pooled(obs, exp, threshold=5.0):
    """Pearson χ² with cells of expected count < threshold pooled (Mitsuba's rule)."""
    order = np.argsort(exp, kind="stable")
    obs, exp = obs[order], exp[order]
    chsq, dof = 0.0, 0
    pool_o = pool_e = 0.0
    n_in = n_out = 0
    small = exp < threshold
    for o, e in zip(obs[small], exp[small]):
        if e == 0:
            continue
        pool_o += o
        pool_e += e
        n_in += 1
        if pool_e > threshold:
            chsq += (pool_o - pool_e) ** 2 / pool_e
            pool_o = pool_e = 0.0
            n_out += 1
            dof += 1
    big_o, big_e = obs[~small], exp[~small]
    chsq += float(np.sum((big_o - big_e) ** 2 / big_e))
    dof += len(big_e)
    return chsq, dof - 1, n_in, n_out


def _plot_chi2(path, obs, exp, res, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nx, ny = res
    o = obs.reshape(ny, nx)[::-1]
    e = exp.reshape(ny, nx)[::-1]
    diff = o - e
    lim = max(float(np.abs(diff).max()), 1e-9)
    fig, axs = plt.subplots(1, 3, figsize=(15, 5))
    ext = (-180, 180, -1, 1)
    vmax = max(float(o.max()), float(e.max()))
    for ax, img, t, kw in ((axs[0], o, "observed (sample)", dict(vmin=0, vmax=vmax)),
                           (axs[1], e, "expected (∫ pdf)", dict(vmin=0, vmax=vmax)),
                           (axs[2], diff, "observed − expected", dict(vmin=-lim, vmax=lim, cmap="coolwarm"))):
        im = ax.imshow(img, extent=ext, aspect="auto", interpolation="nearest", **kw)
        ax.set_title(t)
        ax.set_xlabel("φi (degrees)")
        ax.set_ylabel("cos θi")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    fig.suptitle(title)
    fig.tight_layout()
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    from ._atomic import opened

    try:
        with opened(path) as fh:
            fig.savefig(fh, format="png", dpi=80)
    finally:
        plt.close(fig)


def _chi2_one(c: _Ctx, wo, alpha, index):
    """One χ² test for one wo: dict with p, verdict, reason."""
    ad = c.ad
    res = tuple(c.o["grid"])
    nx, ny = res
    n = int(c.o["samples"])
    obs = np.zeros(nx * ny)
    n_nondelta = n_delta = 0
    chunk = 1 << 18
    rng = np.random.default_rng(c.o["seed"] * 7919 + index)
    for s0 in range(0, n, chunk):
        m = min(chunk, n - s0)
        s = ad.sample(np.broadcast_to(wo, (m, 3)), rng.random((m, 3)))
        keep = s.valid & ~s.delta
        n_delta += int((s.valid & s.delta).sum())
        wi = s.wi[keep]
        wi = wi[np.all(np.isfinite(wi), 1)]
        n_nondelta += len(wi)
        phi = np.arctan2(wi[:, 1], wi[:, 0])
        ix = np.clip(((phi + np.pi) / (2 * np.pi) * nx).astype(int), 0, nx - 1)
        iy = np.clip(((np.clip(wi[:, 2], -1, 1) + 1) / 2 * ny).astype(int), 0, ny - 1)
        obs += np.bincount(ix + iy * nx, minlength=nx * ny)
    integ, pmin, k, unresolved = _expected(ad, wo, res, c.o["ires"], n, obs)
    exp = integ * n
    out = {"wo": wo, "p": None, "samples": n_nondelta, "delta_samples": n_delta, "ires": k}
    fails = []
    if n_nondelta == 0 and not np.any(exp > 0):
        out.update(verdict="skip", reason="no non-delta samples and pdf = 0 for this wo")
        return out, None
    if not np.all(np.isfinite(exp)):
        fails.append("pdf is not finite in some cell")
    if pmin < 0:
        fails.append(f"negative pdf value {pmin:.3g}")
    pdf_sum = float(np.nansum(integ))
    out["pdf_integral"] = pdf_sum
    out["histogram_integral"] = n_nondelta / n
    chsq, dof, n_in, n_out = _chi2_pooled(obs, np.nan_to_num(exp))
    # A lobe narrower than a few cells (e.g. rough refraction at η ≈ 1) cannot be tested on this
    # grid, and its cell integrals are not to be trusted: say so instead of failing.
    too_sharp = dof < 10
    if pdf_sum > 1 + c.o["integral_tol"] and not too_sharp:
        fails.append(f"pdf integrates to {pdf_sum:.4f} > 1")
    if n_nondelta / n > 1 + c.o["integral_tol"]:
        fails.append(f"histogram integrates to {n_nondelta / n:.4f} > 1")
    zero = (exp == 0) & (obs > 0)
    if zero.any() and not too_sharp:
        fails.append(f"{int(obs[zero].sum())} samples in {int(zero.sum())} cells where pdf = 0")
    if too_sharp and not fails:
        out.update(verdict="skip", reason=f"the lobe covers too few of the {nx}×{ny} cells "
                   f"({max(dof + 1, 1)} after pooling) for a χ² test: use a finer grid")
        return out, None
    if dof < 1:
        fails.append("too few degrees of freedom")
        p = 0.0
    else:
        from scipy.special import gammaincc

        p = float(gammaincc(dof / 2.0, chsq / 2.0))
    out.update(p=p, chi2=chsq, dof=dof, pooled=(n_in, n_out))
    if fails:
        out.update(verdict="FAIL", reason="; ".join(fails))
    elif not (p >= alpha):
        out.update(verdict="FAIL", reason=f"p = {p:.3g} < {alpha:.3g}")
    else:
        out.update(verdict="pass", reason="")
    return out, (obs, exp)


def _check_chi2(c: _Ctx) -> Row:
    ad = c.ad
    # Which wo: a few off-axis directions (φ off any symmetry axis), and below if the BSDF is active there.
    th = c.o["chi2_theta"]
    wos = _sph(np.radians(th), np.full(len(th), 0.7))
    if c.below_active():
        wos = np.concatenate([wos, _sph(np.pi - np.radians(th[len(th) // 2]), 0.7)[None]])
    # Do all samples come from delta lobes?
    probe = ad.sample(np.repeat(wos, 2048, axis=0), c.rng.random((2048 * len(wos), 3)))
    if probe.valid.any() and not (probe.valid & ~probe.delta).any():
        return Row("chi2", "skip", None, "—", "all lobes are delta (ideal mirror/refraction): nothing to histogram")
    n_tests = c.o["n_tests"] or len(wos)
    alpha = 1.0 - (1.0 - c.o["significance"]) ** (1.0 / n_tests)
    results, plots = [], []
    for idx, wo in enumerate(wos):
        r, tables = _chi2_one(c, wo, alpha, idx)
        results.append(r)
        if r["verdict"] == "FAIL" and tables is not None and c.o["plots"]:
            name = re.sub(r"[^A-Za-z0-9_.-]+", "_", ad.name)[:60].strip("_") or "bsdf"
            path = os.path.join(c.o["plot_dir"], f"chi2_{name}_{idx}.png")
            try:
                _plot_chi2(path, tables[0], tables[1], tuple(c.o["grid"]),
                           f"{ad.name}: wo {_deg(wo)}, {r['reason']}")
                plots.append(path)
                r["plot"] = path
            except Exception as e:       # a plot is a courtesy; the verdict stands without it
                r["plot_error"] = str(e)
    ran = [r for r in results if r["verdict"] != "skip"]
    skipped = [r for r in results if r["verdict"] == "skip"]
    if not ran:
        why = "; ".join(sorted({r["reason"] for r in skipped})) or "no test direction had samples"
        return Row("chi2", "skip", None, "—", why, {"tests": results})
    failed = [r for r in ran if r["verdict"] == "FAIL"]
    pmin = min((r["p"] if r["p"] is not None else 0.0) for r in ran)
    gx, gy = c.o["grid"]
    details = (f"{len(ran)} directions × {c.o['samples']:,} samples on {gx}×{gy} (φ, cos θ) cells, "
               f"α = {alpha:.3g} (0.01, Šidák over {n_tests})")
    if failed:
        details = "; ".join(f"wo {_deg(r['wo'])}: {r['reason']}" for r in failed) + "; " + details
        if plots:
            details += "; plots: " + ", ".join(plots)
    if skipped:
        details += "; not testable: " + "; ".join(f"wo {_deg(r['wo'])}: {r['reason']}" for r in skipped)
    return Row("chi2", "FAIL" if failed else "pass", pmin, f"min p = {pmin:.3g}", details, {"tests": results})


def _check_furnace(c: _Ctx) -> Row:
    ad = c.ad
    wos = c.wo_grid(c.o["furnace_theta"])
    n = int(c.o["furnace_samples"])
    worst, worst_at, failed = 0.0, None, False
    n_smooth = 0
    rows = []
    for idx, wo in enumerate(wos):
        rng = np.random.default_rng(c.o["seed"] * 31 + idx)
        s = ad.sample(np.broadcast_to(wo, (n, 3)), rng.random((n, 3)), importance=True)
        keep = s.valid & ~s.delta & np.all(np.isfinite(s.weight), 1)
        n_smooth += int(keep.sum())
        w = np.where(keep[:, None], s.weight, 0.0)
        w = np.where(np.isfinite(w), w, 0.0)
        mean = w.mean(0)
        sem = w.std(0, ddof=1) / np.sqrt(n)
        q, qe, _, _, m = c.albedo_parts(wo)
        diff = np.abs(mean - q)
        tol = 4 * sem + qe + c.o["furnace_tol"]
        rows.append({"wo": wo, "sampled": mean, "integrated": q, "diff": diff, "tol": tol, "method": m})
        j = int(np.argmax(diff))
        if diff[j] > worst:
            worst, worst_at = float(diff[j]), (wo, mean[j], q[j], "RGB"[j])
        if np.any(diff > tol) or not np.all(np.isfinite(mean)):
            failed = True
    if n_smooth == 0:
        return Row("furnace", "skip", None, "—", "all samples are from delta lobes: the energy check integrates their weights")
    details = f"mean sample weight vs ∫ f |cos θi| over {len(wos)} directions × {n:,} samples"
    if worst_at is not None:
        wo, ms, qv, ch = worst_at
        details += f"; worst at wo {_deg(wo)} ({ch}): sampled {ms:.5f} vs integrated {qv:.5f}"
    return Row("furnace", "FAIL" if failed else "pass", worst, f"worst |Δρ| = {worst:.2g}", details, {"directions": rows})


_RUN = {"finite": _check_finite, "reciprocity": _check_reciprocity, "energy": _check_energy,
        "weight": _check_weight, "pdf": _check_pdf, "chi2": _check_chi2, "furnace": _check_furnace}


def check(bsdf, *, only=None, samples: int = 1_000_000, grid=(50, 101), ires: int = 4,
          chi2_theta=(10.0, 45.0, 80.0), significance: float = 0.01, n_tests: int | None = None,
          consistency_samples: int = 100_000, furnace_samples: int = 200_000,
          energy_theta=(0, 15, 30, 45, 60, 75, 85, 89, 89.9), furnace_theta=(0, 30, 60, 85),
          rtol: float = 1e-3, energy_tol: float = 1e-3, furnace_tol: float = 2e-3,
          albedo_tol: float = 1e-3, albedo_samples: int = 1 << 16, integral_tol: float = 1e-2,
          seed: int = 0, plots: bool = True, plot_dir: str | None = None) -> Report:
    """Check a BSDF (a `gonio.BSDF` or any object of the BSDF protocol) and return a `Report`.

    only: names of the checks to run (default all: finite, reciprocity, energy,
    weight, pdf, chi2, furnace).
    chi2: `samples` per direction (10⁶) on a `grid` of (φ, cos θ) cells
    (50 × 101), each cell's pdf integrated by the `ires`-point trapezoid rule
    and refined until it converges; directions at θo = `chi2_theta` (degrees,
    φo = 0.7 rad), plus one below the surface for BSDFs active there;
    significance 0.01 Šidák-corrected over `n_tests` (default: this call's
    directions); a failed test writes a PNG into `plot_dir` (default: a
    `gonio-check` folder in the system's temp directory).
    Tolerances: `rtol` for reciprocity/weight/pdf (the 99th percentile of the
    relative error must be below it, the worst below 50·rtol: float32 noise);
    energy fails where ρ − error > 1 + `energy_tol`; furnace fails where the
    difference exceeds 4 standard errors + the integration error + `furnace_tol`.
    """
    ad = as_bsdf(bsdf)
    names = list(CHECKS) if only is None else [only] if isinstance(only, str) else list(only)
    for nm in names:
        if nm not in _RUN:
            raise ValueError(f"'only': unknown check {nm!r} (known: {', '.join(CHECKS)})")
    if samples < 1000:
        raise ValueError(f"'samples' must be at least 1000 for a meaningful χ² test, got {samples}")
    if len(grid) != 2 or min(grid) < 2:
        raise ValueError(f"'grid' must be two cell counts (φ, cos θ) of at least 2, got {grid}")
    if ires < 2:
        raise ValueError(f"'ires' must be at least 2, got {ires}")
    if not 0 < significance < 1:
        raise ValueError(f"'significance' must be in (0, 1), got {significance}")
    opts = dict(samples=int(samples), grid=tuple(int(g) for g in grid), ires=int(ires), chi2_theta=list(chi2_theta),
                significance=significance, n_tests=n_tests, consistency_samples=int(consistency_samples),
                furnace_samples=int(furnace_samples), energy_theta=list(energy_theta), furnace_theta=list(furnace_theta),
                rtol=rtol, energy_tol=energy_tol, furnace_tol=furnace_tol, albedo_tol=albedo_tol,
                albedo_samples=int(albedo_samples), integral_tol=integral_tol, seed=int(seed), plots=plots,
                plot_dir=plot_dir or os.path.join(tempfile.gettempdir(), "gonio-check"))
    ctx = _Ctx(ad, opts)
    rows = []
    for nm in names:
        t0 = time.perf_counter()
        try:
            row = _RUN[nm](ctx)
        except (KeyboardInterrupt, MemoryError):
            raise
        except Exception as e:   # a BSDF that raises fails the check it was asked for
            row = Row(nm, "FAIL", None, "raised", f"{type(e).__name__}: {e}")
        row.seconds = time.perf_counter() - t0
        rows.append(row)
    return Report(ad.name, rows)
