"""The virtual gonio-reflectometer: slope statistics, single scattering vs the
analytic Beckmann and GGX BRDFs (ours and Mitsuba 3's roughconductor), energy."""

import numpy as np
import pytest
from scipy import stats

import gonio
import gonio.microsurface as ms
from conftest import mitsuba_scalar


@pytest.fixture(scope="module")
def beckmann05():
    return ms.heightfield("gaussian", 2048, alpha=0.5, corr=1.5, seed=11)


def test_slope_statistics_are_beckmann():
    for alpha in (0.2, 0.8):
        s = ms.slope_stats(ms.heightfield("gaussian", 1024, alpha=alpha, corr=1.5, seed=2))
        assert s["alpha"] == pytest.approx(alpha, rel=1e-6)
        # Gaussian, isotropic, uncorrelated slope components of variance α²/2.
        assert s["var_x"] == pytest.approx(alpha**2 / 2, rel=0.02) and s["var_y"] == pytest.approx(alpha**2 / 2, rel=0.02)
        assert abs(s["kurtosis_x"]) < 0.03 and abs(s["kurtosis_y"]) < 0.03 and abs(s["corr_xy"]) < 0.01


def _mitsuba_bins(alpha, wi, n, sub=6, distribution="beckmann"):
    """Bin averages of f from Mitsuba 3's roughconductor (F = 1)."""
    mi = mitsuba_scalar()
    b = mi.load_dict({"type": "roughconductor", "distribution": distribution, "alpha": alpha, "material": "none"})
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*wi)  # Mitsuba's si.wi is our wi here: f is reciprocal, the cosine is of Mitsuba's wo
    ctx = mi.BSDFContext()
    dirs = ms.bin_directions(n, sub)
    out = np.zeros(n * n)
    for c in range(n * n):
        acc = 0.0
        for w in dirs[c]:
            v = b.eval(ctx, si, mi.Vector3f(*w))
            acc += float(v[0]) / w[2]
        out[c] = acc / len(dirs[c])
    return out


@pytest.mark.parametrize("theta", [0.3, 0.9])
def test_single_scattering_matches_analytic_beckmann(beckmann05, theta):
    """Tolerance from the counts: each bin's count is binomial, σ = √(c(1 − c/N));
    allowed 4σ plus 4 % (the height field's true masking vs Smith's, largest
    for grazing exits), and the χ² of the bins with θo < 53° must be noise."""
    n, rays = 8, 200_000
    wi = np.array([np.sin(theta), 0, np.cos(theta)])
    m = ms.simulate(beckmann05, {"type": "mirror"}, wi, grid=n, rays=rays, seed=9)
    ours = ms.analytic_bins("beckmann", 0.5, wi, n)
    mits = _mitsuba_bins(0.5, wi, n)
    np.testing.assert_allclose(ours, mits, rtol=0.02, atol=1e-4)  # height-correlated vs separable G2, and f32
    scale = rays * np.pi / n**2
    expected = ours * scale
    sd = np.sqrt(expected * (1 - expected / rays))
    keep = expected >= 100
    dev = np.abs(m.count_single - expected)
    assert np.all(dev[keep] <= 4 * sd[keep] + 0.04 * expected[keep]), np.max((dev / sd)[keep])
    inner = keep & (ms.grid_centers(n)[:, 2] > 0.6)
    assert np.mean((dev[inner] / sd[inner]) ** 2) < 2.0
    assert m.energy_single[0] == pytest.approx(ours.sum() * np.pi / n**2, abs=0.015)


@pytest.fixture(scope="module")
def ggx04():
    return ms.heightfield("ggx", 1024, alpha=0.4, corr=1.5, seed=11)


def _slope_chi2(h, radial_cdf, nu=20, nphi=8):
    s = ms.slope_sample(h, 12).astype(np.float64)
    u = radial_cdf(np.hypot(s[:, 0], s[:, 1]))
    phi = np.arctan2(s[:, 1], s[:, 0])
    counts, _, _ = np.histogram2d(u, phi, [np.linspace(0, 1, nu + 1), np.linspace(-np.pi, np.pi, nphi + 1)])
    e = len(s) / (nu * nphi)
    chi2 = float(((counts - e) ** 2 / e).sum())
    return chi2, stats.chi2.sf(chi2, nu * nphi - 1)


def test_ggx_field_slopes_follow_ggx(ggx04):
    """Facet slopes of the 'ggx' field against GGX's slope density
    1/(π α² (1 + |s|²/α²)²) (radial CDF r²/(α² + r²), isotropic): χ² over
    20 magnitude × 8 azimuth bins of equal probability, on one facet every
    12 cells (nearly independent). A Gaussian (Beckmann) law of the same
    median slope is rejected by the same test."""
    a = 0.4
    assert ms.slope_stats(ggx04)["median_tan"] == pytest.approx(a, rel=1e-6)
    _, p = _slope_chi2(ggx04, lambda r: r * r / (a * a + r * r))
    assert p > 1e-3, p
    ab = a / np.sqrt(np.log(2))
    _, p_beckmann = _slope_chi2(ggx04, lambda r: 1 - np.exp(-r * r / ab**2))
    assert p_beckmann < 1e-12, p_beckmann


def test_analytic_ggx_matches_mitsuba():
    for theta in (0.0, 0.7):
        wi = np.array([np.sin(theta), 0, np.cos(theta)])
        ours = ms.analytic_bins("ggx", 0.4, wi, 6, height_correlated=False, sub=6)
        mits = _mitsuba_bins(0.4, wi, 6, sub=6, distribution="ggx")
        np.testing.assert_allclose(ours, mits, rtol=2e-4, atol=1e-6)  # same separable G2 (GGX's G1 is exact in both)


def test_ggx_single_scattering_matches_analytic_ggx(ggx04):
    """As the Rust test (crates/gonio/tests/microsurface.rs): per bin 4σ of
    the binomial count plus 3 % for θo < 53° (the realized surface and its
    true masking vs Smith's) and 8 % in the grazing ring, where the height
    field shadows less than Smith's GGX (here all bins are within 4σ but for
    0.2 % in the ring; relative deviations up to +10 %)."""
    n, rays = 8, 200_000
    wi = np.array([0.0, 0.0, 1.0])
    m = ms.simulate(ggx04, {"type": "mirror"}, wi, grid=n, rays=rays, seed=9)
    ours = ms.analytic_bins("ggx", 0.4, wi, n)
    expected = ours * rays * np.pi / n**2
    sd = np.sqrt(expected * (1 - expected / rays))
    keep = expected >= 100
    allowance = np.where(ms.grid_centers(n)[:, 2] > 0.6, 0.03, 0.08)
    dev = np.abs(m.count_single - expected)
    assert np.all(dev[keep] <= 4 * sd[keep] + allowance[keep] * expected[keep])
    assert m.energy_single[0] == pytest.approx(ours.sum() * np.pi / n**2, abs=0.025)
    assert m.energy_single[0] + m.energy_multi[0] == pytest.approx(1.0 - m.lost / m.rays, abs=1e-6)


def test_white_mirrors_conserve_energy():
    multi = []
    for alpha in (0.3, 1.0):
        h = ms.heightfield("gaussian", 512, alpha=alpha, corr=1.5, seed=4)
        m = ms.simulate(h, {"type": "mirror"}, [np.sin(1.0), 0, np.cos(1.0)], grid=8, rays=100_000)
        assert m.lost <= 10
        assert m.energy_single[0] + m.energy_multi[0] == pytest.approx(1.0 - m.lost / m.rays, abs=1e-6)
        multi.append(m.energy_multi[0])
    assert 0.03 < multi[0] < 0.1 and multi[1] > 2 * multi[0], multi  # rougher surfaces interreflect more (measured 0.064, 0.229)


def test_fresnel_and_base_bsdf_facets_lose_energy():
    h = ms.heightfield("gaussian", 512, alpha=0.6, corr=1.5, seed=4)
    wi = [0, 0, 1]
    gold = ms.simulate(h, {"type": "mirror", "material": "Au"}, wi, grid=8, rays=50_000)
    tot = gold.energy_single + gold.energy_multi
    assert np.all(tot < 1) and tot[0] > tot[2]  # gold reflects red more than blue
    diff = ms.simulate(h, {"type": "diffuse", "reflectance": 0.5}, wi, grid=8, rays=50_000)
    tot = diff.energy_single + diff.energy_multi
    assert 0.4 < tot[0] <= 0.5 + 0.01  # interreflection between diffuse facets absorbs a little


def test_tabulated_brdf_is_a_usable_bsdf(tmp_path):
    h = ms.heightfield("gaussian", 512, alpha=0.4, corr=1.5, seed=5)
    b = ms.measure_brdf(h, {"type": "mirror"}, tmp_path / "rough.gbtf", n=6, rays=40_000)
    assert b.type == "tabulated"
    rng = np.random.default_rng(1)
    v = rng.normal(size=(1000, 3))
    v[:, 2] = np.abs(v[:, 2])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    a, c = v[:500], v[500:]
    np.testing.assert_allclose(b.eval(a, c), b.eval(c, a), rtol=1e-5, atol=1e-6)  # symmetrized: reciprocal
    # Sampling: weight · pdf = f cos θi, and the pdf integrates to 1.
    wo = np.tile([0.3, 0.1, 0.95], (20000, 1))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    s = b.sample(wo, rng.random((20000, 3)))
    ok = s.valid
    f = b.eval(s.wi[ok], wo[ok])
    np.testing.assert_allclose(s.weight[ok] * s.pdf[ok, None], f * s.wi[ok, 2:3], rtol=1e-3, atol=1e-5)
    u = rng.normal(size=(200_000, 3))
    u[:, 2] = np.abs(u[:, 2])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    integral = np.mean(b.pdf(u, np.broadcast_to(wo[0], u.shape))) * 2 * np.pi
    assert integral == pytest.approx(1.0, abs=0.02)
    # The table's albedo at near-normal viewing is the white mirror's: ≈ 1 (bins + interpolation: 5 %).
    assert np.mean(s.weight[ok, 0]) * ok.mean() == pytest.approx(1.0, abs=0.05)


def test_bad_input_is_named():
    h = ms.heightfield("flat", 16)
    with pytest.raises(ValueError, match="facet"):
        ms.simulate(h, {"type": "mirror", "roughness": 1}, [0, 0, 1])
    with pytest.raises(ValueError, match="unknown BSDF type"):
        ms.simulate(h, {"type": "difuse"}, [0, 0, 1])
    with pytest.raises(ValueError, match="wi"):
        ms.simulate(h, {"type": "mirror"}, [0, 0, -1])
    with pytest.raises(ValueError, match="heights"):
        ms.simulate(np.zeros((15, 15)), {"type": "mirror"}, [0, 0, 1])
    with pytest.raises(ValueError, match="kind"):
        ms.heightfield("wobbly", 16)
    with pytest.raises(ValueError, match="alpha"):
        ms.heightfield("gaussian", 64, alpha=-1)
    with pytest.raises(ValueError, match="alpha"):
        ms.heightfield("ggx", 64, alpha=0)
    with pytest.raises(ValueError, match="stride"):
        ms.slope_sample(h, 1)


def test_a_roughplastic_facet_builds_its_tables_without_the_gil():
    # With a 30 s switch interval a thread waking from sleep gets the GIL only when the call releases
    # it: the facet's table build (~0.6 s, Mitsuba's quadrature) must, as gonio.load does.
    import sys
    import threading
    import time

    h = ms.heightfield("gaussian", 16, alpha=0.3, corr=1.5, seed=4)
    ticks, stop = [], threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.002)

    old = sys.getswitchinterval()
    sys.setswitchinterval(30.0)
    try:
        t = threading.Thread(target=tick)
        t.start()
        t0 = time.perf_counter()
        ms.simulate(h, {"type": "roughplastic", "alpha": 0.137, "int_ior": 1.61}, [0, 0, 1], grid=2, rays=1)
        t1 = time.perf_counter()
        stop.set()
        t.join()
    finally:
        sys.setswitchinterval(old)
    middle = [x for x in ticks if t0 + 0.25 * (t1 - t0) < x < t1 - 0.25 * (t1 - t0)]
    assert t1 - t0 > 0.05, "the facet's tables were cached: the test measures nothing"
    assert middle, f"no other thread ran during the {t1 - t0:.2f} s facet load: the GIL was held"
