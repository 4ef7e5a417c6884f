"""`principled` against Mitsuba 3's `principled` (scalar_rgb): eval, pdf and sample.

Random parameter sets (each lobe switched on or off, `eta` or `specular`,
sampling rates), random directions on the whole sphere with grazing ones
included, both sides of the surface. Conventions: Mitsuba's si.wi is gonio's
wo, its wo is gonio's wi, and its eval includes |cos θ| of its wo.
"""

from __future__ import annotations

import numpy as np
import pytest

import gonio

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")
mi.set_variant("scalar_rgb")

LOBES = ["metallic", "spec_trans", "spec_tint", "sheen", "sheen_tint", "flatness", "clearcoat", "anisotropic"]


def random_params(rng):
    p = {"base_color": [float(x) for x in rng.uniform(0.05, 1.0, 3)], "roughness": float(rng.uniform(0.05, 1.0))}
    for name in LOBES:
        if rng.random() < 0.5:
            p[name] = float(rng.uniform(0.05, 1.0))
    if "clearcoat" in p:
        p["clearcoat_gloss"] = float(rng.uniform(0.0, 1.0))
    if rng.random() < 0.4:
        p["eta"] = float(rng.uniform(1.05, 2.5))
    elif rng.random() < 0.5:
        p["specular"] = float(rng.uniform(0.0, 1.0))
    if rng.random() < 0.3:
        p["main_specular_sampling_rate"] = float(rng.uniform(0.2, 3.0))
        p["clearcoat_sampling_rate"] = float(rng.uniform(0.2, 3.0))
        p["diffuse_reflectance_sampling_rate"] = float(rng.uniform(0.2, 3.0))
    return p


def to_mitsuba(p):
    d = {"type": "principled", **p}
    if "base_color" in p:
        d["base_color"] = {"type": "rgb", "value": p["base_color"]}
    return d


def directions(rng, n):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    # A tenth grazing: |cos θ| ~ 1e-3.
    g = rng.random(n) < 0.1
    v[g, 2] = np.sign(v[g, 2]) * rng.uniform(1e-4, 2e-2, g.sum())
    v[g, :2] /= np.linalg.norm(v[g, :2], axis=1, keepdims=True) / np.sqrt(1 - v[g, 2:3] ** 2).ravel()[:, None]
    return v.astype(np.float32)


CONFIGS = [{}, {"roughness": 0.2, "anisotropic": 0.9, "metallic": 1.0}, {"spec_trans": 1.0, "roughness": 0.3, "eta": 1.5}]
RNG = np.random.default_rng(2024)
CONFIGS += [random_params(RNG) for _ in range(12)]


def rel_err(a, b, floor):
    return np.abs(a - b) / np.maximum(np.abs(b), floor)


@pytest.mark.parametrize("k", range(len(CONFIGS)))
def test_eval_and_pdf_agree_with_mitsuba(k):
    p = CONFIGS[k]
    g = gonio.load({"type": "principled", **p})
    m = mi.load_dict(to_mitsuba(p))
    rng = np.random.default_rng(k)
    n = 600
    wo, wi = directions(rng, n), directions(rng, n)
    # Half the pairs in the reflection configuration (same side), where the specular peaks are.
    same = rng.random(n) < 0.5
    wi[same, 2] = np.abs(wi[same, 2]) * np.sign(wo[same, 2])
    ctx = mi.BSDFContext()
    si = dr.zeros(mi.SurfaceInteraction3f)
    me, mp = np.zeros((n, 3)), np.zeros(n)
    for j in range(n):
        si.wi = mi.Vector3f(*map(float, wo[j]))
        v = mi.Vector3f(*map(float, wi[j]))
        e = m.eval(ctx, si, v)
        me[j] = [e[0], e[1], e[2]]
        mp[j] = m.pdf(ctx, si, v)
    ge = g.eval(wi, wo) * np.abs(wi[:, 2:3])
    gp = g.pdf(wi, wo)
    floor = 1e-3 * max(1.0, me.max())
    assert rel_err(ge, me, floor).max() < 5e-4, p
    # The documented deviation: from below with a zero transmission weight, gonio's pdf is 0 (nothing is sampled there).
    dev = (wo[:, 2] < 0) & ((1 - p.get("metallic", 0.0)) * p.get("spec_trans", 0.0) == 0)
    assert np.all(gp[dev] == 0) and np.all(me[dev] == 0)
    pf = 1e-3 * max(1.0, mp[~dev].max())
    assert rel_err(gp[~dev], mp[~dev], pf).max() < 5e-4, p
    if "spec_trans" in p:
        # Importance transport: no radiance scaling of the transmission.
        ctx_i = mi.BSDFContext(mi.TransportMode.Importance)
        mi_imp = np.zeros((n, 3))
        for j in range(n):
            si.wi = mi.Vector3f(*map(float, wo[j]))
            e = m.eval(ctx_i, si, mi.Vector3f(*map(float, wi[j])))
            mi_imp[j] = [e[0], e[1], e[2]]
        gi = g.eval(wi, wo, importance=True) * np.abs(wi[:, 2:3])
        assert rel_err(gi, mi_imp, 1e-3 * max(1.0, mi_imp.max())).max() < 5e-4, p
        assert np.abs(mi_imp - me).max() > 1e-3  # the two modes differ here


@pytest.mark.parametrize("k", range(len(CONFIGS)))
def test_sample_agrees_with_mitsuba(k):
    p = CONFIGS[k]
    g = gonio.load({"type": "principled", **p})
    m = mi.load_dict(to_mitsuba(p))
    rng = np.random.default_rng(100 + k)
    n = 600
    wo = directions(rng, n)
    u = rng.random((n, 3), dtype=np.float32)
    s = g.sample(wo, u)
    ctx = mi.BSDFContext()
    si = dr.zeros(mi.SurfaceInteraction3f)
    checked = 0
    for j in range(n):
        si.wi = mi.Vector3f(*map(float, wo[j]))
        bs, w = m.sample(ctx, si, float(u[j, 0]), mi.Point2f(float(u[j, 1]), float(u[j, 2])))
        w = np.array([w[0], w[1], w[2]])
        # Mitsuba marks a failed sample by a zero weight (its pdf may still be set).
        m_valid = bs.pdf > 0 and w.max() > 0
        if not m_valid:
            assert not s.valid[j] or s.weight[j].max() == 0, (p, j)
            continue
        assert s.valid[j], (p, j, wo[j])
        checked += 1
        mw = np.array([bs.wo[0], bs.wo[1], bs.wo[2]], np.float32)
        assert np.abs(mw - s.wi[j]).max() < 1e-4, (p, j, mw, s.wi[j])
        # Sharp lobes (α = roughness² down to 0.006) amplify f32 rounding of the direction into the pdf.
        assert bs.pdf == pytest.approx(s.pdf[j], rel=2e-3, abs=1e-6), (p, j)
        assert np.abs(w - s.weight[j]).max() <= 1e-3 * max(1e-2, w.max()), (p, j, w, s.weight[j])
        assert bs.eta == pytest.approx(s.eta[j], rel=1e-6)
    assert checked > n // 3
