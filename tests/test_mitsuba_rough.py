"""gonio's Mitsuba-compatible glossy models against Mitsuba 3 (scalar_rgb).

For each model, random parameters (isotropic and anisotropic, both
distributions, both sampling strategies, IORs on both sides of 1) and random
directions (grazing ones, near-specular pairs, from inside the dielectric):
`eval` against Mitsuba's eval / |cos θ| of our wi (Mitsuba's si.wi is our
wo), `pdf` against Mitsuba's pdf, and `sample` with the same uniforms against
Mitsuba's sample (same wi, weight, pdf, lobe kind, eta).

Also a histogram (chi-square style) check that each model's `sample` draws
the density its `pdf` reports.
"""

from __future__ import annotations

import os
import zlib

import numpy as np
import pytest

import gonio

mi = pytest.importorskip("mitsuba")
mi.set_variant("scalar_rgb")

# Single-precision agreement: relative, with an absolute floor for values near 0.
# eval and pdf agree to ~4e-5; sampled quantities of sharp lobes (α ≈ 0.02) are
# ill-conditioned (pdf ~ 1e3 varies on the scale of one f32 ulp of wi), hence
# the wider sample tolerance.
RTOL = 2e-4
RTOL_SAMPLE = 2e-3
ATOL = 1e-5


def rgb(c):
    return {"type": "rgb", "value": [float(x) for x in c]}


# ---------------------------------------------------------------------------
# directions


def _sphere(rng, n, lower):
    ct = rng.uniform(-1.0 if lower else 0.0, 1.0, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    st = np.sqrt(np.maximum(0, 1 - ct**2))
    return np.stack([st * np.cos(phi), st * np.sin(phi), ct], -1)


def directions(rng, n, lower=False):
    """(wi, wo) pairs: uniform, grazing, near-normal and near-specular ones."""
    wo = _sphere(rng, n, lower)
    wi = _sphere(rng, n, lower)
    k = n // 6
    # grazing: |cos θ| < 0.02
    g = rng.uniform(0.0005, 0.02, k) * (np.where(rng.random(k) < 0.5, -1, 1) if lower else 1)
    wo[:k, 2] = g
    wo[:k, :2] *= (np.sqrt(1 - g**2) / np.linalg.norm(wo[:k, :2], axis=-1))[:, None]
    # near-specular pairs (the peak of sharp lobes), and their refracted twins
    s = slice(k, 3 * k)
    mirror = wo[s] * np.array([-1, -1, 1])
    wi[s] = mirror + rng.normal(0, 0.05, mirror.shape)
    if lower:
        wi[2 * k : 3 * k] *= np.array([1, 1, -1])  # the other side: transmission
    # near-normal viewing
    side = np.where(rng.random((k, 1)) < 0.5, 1, -1) if lower else 1
    wo[3 * k : 4 * k] = np.array([0, 0, 1]) * side + rng.normal(0, 0.02, (k, 3))
    wo /= np.linalg.norm(wo, axis=-1, keepdims=True)
    wi /= np.linalg.norm(wi, axis=-1, keepdims=True)
    return wi.astype(np.float32), wo.astype(np.float32)


# ---------------------------------------------------------------------------
# Mitsuba reference, one call at a time (scalar_rgb)


def mitsuba_reference(d, wi, wo, u, importance=False):
    b = mi.load_dict(d)
    ctx = mi.BSDFContext(mi.TransportMode.Importance if importance else mi.TransportMode.Radiance)
    n = len(wi)
    f = np.zeros((n, 3))
    pdf = np.zeros(n)
    s_wi = np.zeros((n, 3))
    s_w = np.zeros((n, 3))
    s_pdf = np.zeros(n)
    s_delta = np.zeros(n, bool)
    s_trans = np.zeros(n, bool)
    s_eta = np.ones(n)
    for k in range(n):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*map(float, wo[k]))
        w = mi.Vector3f(*map(float, wi[k]))
        f[k] = np.array(b.eval(ctx, si, w)) / abs(float(wi[k, 2]))
        pdf[k] = b.pdf(ctx, si, w)
        bs, weight = b.sample(ctx, si, float(u[k, 0]), mi.Point2f(float(u[k, 1]), float(u[k, 2])))
        s_wi[k] = np.array(bs.wo)
        s_w[k] = np.array(weight)
        s_pdf[k] = bs.pdf
        s_delta[k] = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
        s_trans[k] = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Transmission)
        s_eta[k] = bs.eta
    return dict(f=f, pdf=pdf, wi=s_wi, w=s_w, spdf=s_pdf, delta=s_delta, trans=s_trans, eta=s_eta)


# Largest relative error seen per model and query (for reports: pytest -s).
WORST: dict = {}


def mitsuba_f_cos_over_pdf(d, wo, wi, pdf, importance):
    b = mi.load_dict(d)
    ctx = mi.BSDFContext(mi.TransportMode.Importance if importance else mi.TransportMode.Radiance)
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*map(float, wo))
    return np.array(b.eval(ctx, si, mi.Vector3f(*map(float, wi)))) / pdf


def close(a, b, what, d, rtol=RTOL, atol=ATOL):
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if a.size:
        key = (d["type"], what)
        err = np.max(np.abs(a - b) / (np.abs(b) + atol / rtol)) if rtol > 0 else np.max(np.abs(a - b))
        WORST[key] = max(WORST.get(key, 0.0), float(err))
    bad = ~(np.abs(a - b) <= rtol * np.abs(b) + atol)
    if bad.any():
        i = np.argwhere(bad)[0][0]
        raise AssertionError(f"{d}: {what} differs at {bad.sum()} of {bad.shape[0]} entries; first at {i}: gonio {a[i]} vs mitsuba {b[i]}")


def compare(d, n, rng, lower=False, importance=False, mixed_delta=False):
    """All three queries for one dictionary; returns the number of valid samples."""
    wi, wo = directions(rng, n, lower)
    u = rng.random((n, 3)).astype(np.float32)
    g = gonio.load(d)
    ref = mitsuba_reference(d, wi, wo, u, importance)

    close(g.eval(wi, wo, importance=importance), ref["f"], "eval", d)
    close(g.pdf(wi, wo, importance=importance), ref["pdf"], "pdf", d)

    s = g.sample(wo, u, importance=importance)
    m_valid = np.abs(ref["w"]).max(-1) > 0
    assert np.array_equal(s.valid, m_valid), f"{d}: sample validity differs at {np.argwhere(s.valid != m_valid).ravel()[:5]}"
    v = m_valid
    close(s.wi[v], ref["wi"][v], "sampled wi", d, rtol=0, atol=2e-4)
    assert np.array_equal(s.is_delta[v], ref["delta"][v]), f"{d}: sampled lobe kind (delta) differs"
    assert np.array_equal((s.lobe[v] & int(gonio.Lobe.TRANSMISSION)) != 0, ref["trans"][v]), f"{d}: sampled lobe (transmission) differs"
    close(s.eta[v], ref["eta"][v], "sample eta", d, rtol=1e-6, atol=1e-30)
    # blendbsdf: Mitsuba adds the other BSDF's density to a delta lobe's
    # discrete probability; gonio keeps the discrete one (see blendbsdf.rs).
    cmp = v & ~(s.is_delta if mixed_delta else np.zeros(n, bool))
    ref_w = ref["w"]
    if d["type"] == "roughdielectric" and not d.get("sample_visible", True):
        # Mitsuba's weight omits D/D_widened here (see roughdielectric.rs); the
        # reference is then Mitsuba's own f·|cos θi| / pdf at its sample.
        ref_w = np.array([mitsuba_f_cos_over_pdf(d, wo[k], ref["wi"][k], ref["spdf"][k], importance) if v[k] else np.zeros(3) for k in range(n)])
    close(s.weight[cmp], ref_w[cmp], "sample weight", d, rtol=RTOL_SAMPLE)
    close(s.pdf[cmp], ref["spdf"][cmp], "sample pdf", d, rtol=RTOL_SAMPLE)
    return int(v.sum())


# ---------------------------------------------------------------------------
# random parameters

METALS = ["none", "Au", "Ag", "Cu", "Al", "Cr"]


def rough_params(rng, aniso_ok=True):
    d = {"distribution": str(rng.choice(["beckmann", "ggx"])), "sample_visible": bool(rng.random() < 0.6)}
    if aniso_ok and rng.random() < 0.5:
        d["alpha_u"] = float(np.exp(rng.uniform(np.log(0.02), np.log(1.0))))
        d["alpha_v"] = float(np.exp(rng.uniform(np.log(0.02), np.log(1.0))))
    else:
        d["alpha"] = float(np.exp(rng.uniform(np.log(0.02), np.log(1.0))))
    return d


def roughconductor_dict(rng):
    d = {"type": "roughconductor", **rough_params(rng)}
    r = rng.random()
    if r < 0.6:
        d["material"] = str(rng.choice(METALS))
    else:
        d["eta"] = rgb(rng.uniform(0.1, 3.0, 3))
        d["k"] = rgb(rng.uniform(0.5, 6.0, 3))
    if rng.random() < 0.4:
        d["specular_reflectance"] = rgb(rng.uniform(0.2, 1.0, 3))
    return d


def ior_pair(rng):
    r = rng.random()
    if r < 0.3:
        return {"int_ior": str(rng.choice(["bk7", "water", "diamond", "acrylic glass"]))}
    if r < 0.5:  # denser outside: relative eta < 1
        return {"int_ior": float(rng.uniform(1.0, 1.3)), "ext_ior": float(rng.uniform(1.35, 1.8))}
    return {"int_ior": float(rng.uniform(1.05, 2.4))}


def roughdielectric_dict(rng):
    d = {"type": "roughdielectric", **rough_params(rng), **ior_pair(rng)}
    if rng.random() < 0.3:
        d["specular_reflectance"] = rgb(rng.uniform(0.2, 1.0, 3))
    if rng.random() < 0.3:
        d["specular_transmittance"] = rgb(rng.uniform(0.2, 1.0, 3))
    return d


def plastic_common(rng):
    d = {"diffuse_reflectance": rgb(rng.uniform(0.0, 1.0, 3)), "nonlinear": bool(rng.random() < 0.5)}
    if rng.random() < 0.5:
        d["specular_reflectance"] = rgb(rng.uniform(0.3, 1.0, 3))
    if rng.random() < 0.6:
        d["int_ior"] = float(rng.uniform(1.2, 2.0))
    return d


def plastic_dict(rng):
    return {"type": "plastic", **plastic_common(rng)}


def roughplastic_dict(rng):
    return {"type": "roughplastic", **plastic_common(rng), **rough_params(rng, aniso_ok=False)}


# ---------------------------------------------------------------------------
# the comparisons


@pytest.mark.parametrize("seed", range(12))
def test_roughconductor_matches_mitsuba(seed):
    rng = np.random.default_rng(100 + seed)
    assert compare(roughconductor_dict(rng), 150, rng) > 50


@pytest.mark.parametrize("seed", range(14))
def test_roughdielectric_matches_mitsuba(seed):
    rng = np.random.default_rng(200 + seed)
    d = roughdielectric_dict(rng)
    assert compare(d, 150, rng, lower=True, importance=(seed % 3 == 2)) > 50


@pytest.mark.parametrize("seed", range(6))
def test_plastic_matches_mitsuba(seed):
    rng = np.random.default_rng(300 + seed)
    assert compare(plastic_dict(rng), 150, rng) > 50


@pytest.mark.parametrize("seed", range(5))
def test_roughplastic_matches_mitsuba(seed):
    rng = np.random.default_rng(400 + seed)
    assert compare(roughplastic_dict(rng), 150, rng) > 50


def _nested(rng, kind):
    if kind == "diffuse":
        return {"type": "diffuse", "reflectance": rgb(rng.uniform(0, 1, 3))}
    if kind == "roughconductor":
        return roughconductor_dict(rng)
    if kind == "plastic":
        return plastic_dict(rng)
    return {"type": "roughplastic", "distribution": "ggx", "alpha": float(rng.uniform(0.05, 0.5))}


@pytest.mark.parametrize(
    "kinds", [("diffuse", "roughconductor"), ("roughconductor", "roughconductor"), ("roughplastic", "diffuse"), ("plastic", "roughconductor")]
)
def test_blendbsdf_matches_mitsuba(kinds):
    # Not hash(): str hashes are salted per process, which made this test random.
    rng = np.random.default_rng(zlib.crc32("-".join(kinds).encode()) % 1000 + int(os.environ.get("GONIO_TEST_SEED", "0")))
    d = {"type": "blendbsdf", "weight": float(rng.uniform(0.05, 0.95)), "a": _nested(rng, kinds[0]), "b": _nested(rng, kinds[1])}
    assert compare(d, 150, rng, mixed_delta=True) > 50


@pytest.mark.parametrize("kinds", [("roughconductor",), ("plastic",), ("diffuse", "roughconductor"), ("roughconductor", "roughplastic")])
def test_twosided_matches_mitsuba(kinds):
    rng = np.random.default_rng(len(kinds) * 17 + len(kinds[0]))
    d = {"type": "twosided"}
    for name, k in zip("ab", kinds):
        d[name] = _nested(rng, k)
    assert compare(d, 150, rng, lower=True) > 50


def test_defaults_match_mitsuba():
    rng = np.random.default_rng(5)
    for t in ["roughconductor", "roughdielectric", "plastic", "roughplastic"]:
        compare({"type": t}, 100, rng, lower=(t == "roughdielectric"))


def test_declarations():
    names = {m["name"]: m for m in gonio.models()}
    for n in ["roughconductor", "roughdielectric", "plastic", "roughplastic", "blendbsdf", "twosided"]:
        assert n in names and names[n]["mitsuba"] and names[n]["plausible"]
    assert names["roughconductor"]["anisotropic"] and not names["roughplastic"]["anisotropic"]
    decl = {p["name"]: p for p in names["roughconductor"]["params"]}
    assert decl["alpha"]["default"] == pytest.approx(0.1) and decl["distribution"]["default"] == "beckmann"
    assert decl["height_correlated"]["default"] is False
    assert {p["name"]: p for p in names["roughplastic"]["params"]}["int_ior"]["default"] == "polypropylene"


def test_bad_input_is_reported():
    with pytest.raises(ValueError, match="alpha_v"):
        gonio.load({"type": "roughconductor", "alpha_u": 0.2})
    with pytest.raises(ValueError, match="alpha"):
        gonio.load({"type": "roughconductor", "alpha": 0.2, "alpha_u": 0.1, "alpha_v": 0.3})
    with pytest.raises(ValueError, match="distribution"):
        gonio.load({"type": "roughdielectric", "distribution": "gxx"})
    with pytest.raises(ValueError, match="anisotropic"):
        gonio.load({"type": "roughplastic", "alpha_u": 0.1, "alpha_v": 0.3})
    with pytest.raises(ValueError, match="transmission"):
        gonio.load({"type": "twosided", "a": {"type": "roughdielectric"}})
    with pytest.raises(ValueError, match="differ"):
        gonio.load({"type": "roughdielectric", "int_ior": 1.5, "ext_ior": 1.5})


# ---------------------------------------------------------------------------
# sample() against pdf(): a histogram over the sphere


def histogram_check(b, wo, n=200_000, nt=24, nphi=48, seed=1):
    """Samples binned over (cos θ, φ) against the pdf integrated per cell.

    Returns (chi2, dof, fraction of samples drawn). Cells are equal-area
    (uniform in cos θ over [−1, 1]); expected counts come from a 4×4 midpoint
    rule of pdf per cell; cells with expected count < 5 are pooled.
    Delta samples are skipped (their pdf is a discrete probability)."""
    d = getattr(b, "params", b)
    rng = np.random.default_rng(seed)
    u = rng.random((n, 3)).astype(np.float32)
    s = b.sample(np.broadcast_to(np.asarray(wo, np.float32), (n, 3)), u)
    keep = s.valid & ~s.is_delta
    wi = s.wi[keep]
    it = np.clip(((wi[:, 2] + 1) * 0.5 * nt).astype(int), 0, nt - 1)
    ip = np.clip((np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2 * np.pi) / (2 * np.pi) * nphi).astype(int), 0, nphi - 1)
    hist = np.zeros((nt, nphi))
    np.add.at(hist, (it, ip), 1)
    sub = 6
    z = -1 + (np.arange(nt * sub) + 0.5) / (nt * sub) * 2
    phi = (np.arange(nphi * sub) + 0.5) / (nphi * sub) * 2 * np.pi
    Z, P = np.meshgrid(z, phi, indexing="ij")
    r = np.sqrt(np.maximum(0, 1 - Z**2))
    dirs = np.stack([r * np.cos(P), r * np.sin(P), Z], -1).reshape(-1, 3).astype(np.float32)
    pdf = b.pdf(dirs, np.broadcast_to(np.asarray(wo, np.float32), dirs.shape)).reshape(nt, sub, nphi, sub)
    cell = (2.0 / (nt * sub)) * (2 * np.pi / (nphi * sub))
    expected = pdf.sum(axis=(1, 3)) * cell * n
    assert expected.sum() <= n * 1.02, f"{d}: pdf integrates to {expected.sum() / n:.4f} > 1"
    assert not np.any((expected == 0) & (hist > 0)), f"{d}: samples in cells of zero pdf"
    e, o = expected.ravel(), hist.ravel()
    small = e < 5
    chi2 = np.sum((o[~small] - e[~small]) ** 2 / e[~small])
    dof = int((~small).sum())
    if e[small].sum() > 5:
        chi2 += (o[small].sum() - e[small].sum()) ** 2 / e[small].sum()
        dof += 1
    return chi2, dof, keep.mean()


@pytest.mark.parametrize(
    "d,wo",
    [
        ({"type": "roughconductor", "alpha": 0.3, "material": "Cu"}, [0.5, 0.1, 0.86]),
        ({"type": "roughconductor", "distribution": "ggx", "alpha_u": 0.2, "alpha_v": 0.6, "sample_visible": False}, [0.7, 0.0, 0.71]),
        ({"type": "roughdielectric", "distribution": "ggx", "alpha": 0.4}, [0.3, 0.4, 0.866]),
        ({"type": "roughdielectric", "alpha_u": 0.3, "alpha_v": 0.5, "int_ior": "water"}, [0.6, 0.0, -0.8]),
        ({"type": "roughdielectric", "distribution": "ggx", "alpha": 0.5, "sample_visible": False}, [0.0, 0.6, -0.8]),
        ({"type": "plastic", "diffuse_reflectance": 0.3}, [0.5, 0.5, 0.707]),
        ({"type": "roughplastic", "distribution": "ggx", "alpha": 0.3}, [0.6, 0.0, 0.8]),
        ({"type": "blendbsdf", "weight": 0.4, "a": {"type": "diffuse"}, "b": {"type": "roughconductor", "alpha": 0.3}}, [0.4, 0.0, 0.917]),
        ({"type": "twosided", "a": {"type": "roughconductor", "distribution": "ggx", "alpha": 0.4}}, [0.3, 0.0, -0.954]),
        ({"type": "roughconductor", "alpha": 0.4, "height_correlated": True}, [0.8, 0.0, 0.6]),
    ],
)
def test_sample_agrees_with_pdf(d, wo):
    wo = np.asarray(wo) / np.linalg.norm(wo)
    chi2, dof, _ = histogram_check(gonio.load(d), wo)
    # χ² has mean dof and sd √(2 dof); the per-cell midpoint rule adds a little.
    assert chi2 < dof + 6 * np.sqrt(2 * dof) + 50, f"{d}: χ² = {chi2:.0f} for {dof} cells"


def test_histogram_check_detects_a_wrong_pdf():
    """The check above can fail: a blend whose pdf claims the other weight."""
    d = {"type": "blendbsdf", "weight": 0.9, "a": {"type": "diffuse"}, "b": {"type": "roughconductor", "alpha": 0.1}}
    b = gonio.load(d)
    good, dof, _ = histogram_check(b, [0.0, 0.0, 1.0])
    b2 = gonio.load({**d, "weight": 0.1})

    class Mixed:
        def sample(self, wo, u):
            return b.sample(wo, u)

        def pdf(self, wi, wo):
            return b2.pdf(wi, wo)

    bad, _, _ = histogram_check(Mixed(), [0.0, 0.0, 1.0])
    assert good < dof + 6 * np.sqrt(2 * dof) + 50 < bad


def test_height_correlated_option():
    """Height-correlated Smith G2 ≥ G1·G1 (Heitz 2014), equal at normal incidence."""
    base = {"type": "roughconductor", "distribution": "ggx", "alpha": 0.5}
    sep = gonio.load(base)
    hc = gonio.load({**base, "height_correlated": True})
    rng = np.random.default_rng(3)
    wi, wo = directions(rng, 400)
    f_sep, f_hc = sep.eval(wi, wo)[:, 0], hc.eval(wi, wo)[:, 0]
    assert np.all(f_hc >= f_sep * (1 - 1e-5))
    assert np.mean(f_hc > f_sep * 1.01) > 0.3
    n = np.array([[0, 0, 1.0]], np.float32)
    assert np.allclose(sep.eval(n, n), hc.eval(n, n), rtol=1e-6)
    # sample weight = f cos / pdf holds with the extension too
    s = hc.sample(wo[wo[:, 2] > 0.05], rng.random((int((wo[:, 2] > 0.05).sum()), 3)))
    v = s.valid
    f = hc.eval(s.wi[v], wo[wo[:, 2] > 0.05][v])
    assert np.allclose(s.weight[v], f * np.abs(s.wi[v, 2:3]) / s.pdf[v, None], rtol=1e-4, atol=1e-6)
