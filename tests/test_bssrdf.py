"""The dipole BSSRDF (Jensen et al. 2001): closed forms, sampling, energy, inversion."""

import numpy as np
import pytest
from scipy import integrate, stats

import gonio.bssrdf as ss

PRESETS = list(ss.presets())


def test_presets_are_jensens_table():
    p = ss.presets()
    assert len(p) == 10 and set(p) >= {"apple", "ketchup", "marble", "skin1", "skin2", "wholemilk", "skimmilk"}
    assert np.allclose(p["marble"][0], [2.19, 2.62, 3.00]) and np.allclose(p["marble"][1], [0.0021, 0.0041, 0.0071])
    assert ss.Dipole.preset("whole milk").eta == pytest.approx(1.3)


@pytest.mark.parametrize("name", PRESETS)
def test_profile_integrates_to_closed_form(name):
    d = ss.Dipole.preset(name)
    for c in range(3):
        # ∫ R_d(r) 2πr dr by adaptive quadrature in log r.
        f = lambda t: d.rd(np.array([np.exp(t)]))[0, c] * 2 * np.pi * np.exp(t) ** 2
        val, _ = integrate.quad(f, -25, np.log(50 * d.r_max[c]), limit=400, epsabs=1e-12, epsrel=1e-9)
        assert val == pytest.approx(d.total_rd[c], rel=1e-6), (name, c)
        # Jensen's closed form, from α′ and η alone.
        a, A = d.alpha_p[c], (1 + (fdr := -1.44 / 1.69 + 0.71 / 1.3 + 0.668 + 0.0636 * 1.3)) / (1 - fdr)
        s = np.sqrt(3 * (1 - a))
        assert d.total_rd[c] == pytest.approx(a / 2 * (1 + np.exp(-4 / 3 * A * s)) * np.exp(-s), rel=1e-6)  # η = 1.3 in f32


@pytest.mark.parametrize("name", ["skin1", "marble", "ketchup"])
def test_radius_sampling_chi_square(name):
    d = ss.Dipole.preset(name)
    rng = np.random.default_rng(7)
    for c in range(3):
        n = 200_000
        r = d.sample_radius(c, rng.random(n))
        assert np.all(r >= 0) and np.all(r <= d.r_max[c])
        # 40 bins equal in expected mass-ish (log spacing), expected counts by quadrature of the pdf.
        edges = np.concatenate([[0.0], np.geomspace(1e-3 * d.mfp[c], d.r_max[c], 40)])
        expected = np.array([integrate.quad(lambda x: d.radius_pdf(c, np.array([x]))[0], a, b, limit=200)[0] for a, b in zip(edges[:-1], edges[1:])]) * n
        assert expected.sum() == pytest.approx(n, rel=1e-4)
        counts, _ = np.histogram(r, edges)
        keep = expected >= 5
        chi2 = ((counts[keep] - expected[keep]) ** 2 / expected[keep]).sum()
        p = stats.chi2.sf(chi2, keep.sum() - 1)
        assert p > 0.01 / 9, (name, c, chi2, p)


def test_energy_never_exceeds_fresnel_transmitted_input():
    rng = np.random.default_rng(3)
    cos = np.linspace(0.01, 1, 50)
    for _ in range(200):
        sa, ss_ = rng.uniform(0, 5, 3) * rng.choice([1e-3, 1, 1e2]), rng.uniform(0, 5, 3)
        eta = rng.uniform(1.0, 2.0)
        d = ss.Dipole(sa + 1e-6, ss_, eta)
        alb = d.albedo(cos)
        assert np.all(alb >= 0) and np.all(alb <= d.ft(cos)[:, None] + 1e-7)
        assert np.all(d.total_rd <= 1 + 1e-12)
    # A non-absorbing medium returns everything that is transmitted, to within the exit Fresnel loss.
    d = ss.Dipole([0, 0, 0], [1, 1, 1], 1.0)
    assert d.total_rd == pytest.approx([1, 1, 1])


@pytest.mark.parametrize("name", PRESETS)
def test_inversion_round_trips(name):
    d = ss.Dipole.preset(name)
    back = ss.Dipole.from_reflectance(d.total_rd, d.mfp, d.eta)
    assert back.sigma_a == pytest.approx(d.sigma_a, rel=1e-3, abs=1e-7)
    assert back.sigma_s == pytest.approx(d.sigma_s, rel=1e-3)
    assert back.total_rd == pytest.approx(d.total_rd, rel=1e-5)


def test_artist_parameters_give_the_requested_colour():
    d = ss.Dipole.from_reflectance([0.8, 0.5, 0.2], [2.0, 1.0, 0.5])
    assert d.total_rd == pytest.approx([0.8, 0.5, 0.2], rel=1e-5)
    assert d.mfp == pytest.approx([2.0, 1.0, 0.5], rel=1e-5)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="marble"):
        ss.Dipole.preset("marbel")
    with pytest.raises(ValueError, match="reflectance"):
        ss.Dipole.from_reflectance([1.0, 0.5, 0.5], [1, 1, 1])
    with pytest.raises(ValueError, match="mfp"):
        ss.Dipole.from_reflectance([0.5, 0.5, 0.5], [1, 0, 1])
    with pytest.raises(ValueError, match="sigma_a"):
        ss.Dipole([-1, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="eta"):
        ss.Dipole([0.1] * 3, [1] * 3, 5.0)
    with pytest.raises(ValueError, match="channel"):
        ss.Dipole.preset("apple").sample_radius(3, [0.5])
