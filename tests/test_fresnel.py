"""The lecture's statements about Fresnel's equations, as measured by gonio."""

import numpy as np
import pytest

import gonio
from gonio import fresnel, materials


def test_water_from_above_and_grazing():
    eta = materials.ior("water")
    assert fresnel.dielectric(1.0, eta) == pytest.approx(0.0204, abs=5e-4)
    # Closed form at normal incidence.
    assert fresnel.dielectric(1.0, eta) == pytest.approx(fresnel.f0(eta), rel=1e-5)
    theta = np.radians([0, 30, 60, 80, 89, 89.99])
    r = fresnel.dielectric(np.cos(theta), eta)
    assert np.all(np.diff(r) > 0), "reflectance grows toward grazing"
    assert r[-1] > 0.99


def test_brewster_angle_zeroes_rp():
    for eta in (1.333, 1.5, 2.419):
        tb = fresnel.brewster_angle(1.0, eta)
        rs, rp = fresnel.dielectric_polarized(np.cos(tb), eta)
        assert rp < 1e-10 and rs > 0.05
        # Slightly off Brewster, Rp is not zero.
        _, rp2 = fresnel.dielectric_polarized(np.cos(tb + 0.05), eta)
        assert rp2 > 1e-5


def test_total_internal_reflection_beyond_critical_angle():
    for name in ("water", "diamond", "bk7"):
        eta = materials.ior(name)
        tc = fresnel.critical_angle(eta, 1.0)
        assert tc == pytest.approx(np.arcsin(1 / eta), rel=1e-9)
        inside_past = -np.cos(np.linspace(tc + 1e-3, np.pi / 2 - 1e-3, 50))
        assert np.all(fresnel.dielectric(inside_past, eta) == 1.0)
        inside_before = -np.cos(np.linspace(0, tc - 1e-3, 50))
        assert np.all(fresnel.dielectric(inside_before, eta) < 1.0)
    assert fresnel.critical_angle(1.0, 1.5) is None


def test_snell_law_for_every_refracted_direction(rng):
    eta = 1.5
    w = rng.normal(size=(10000, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    wt, valid = fresnel.refract(w, eta)
    n_from = np.where(w[:, 2] > 0, 1.0, eta)
    n_to = np.where(w[:, 2] > 0, eta, 1.0)
    s_in = np.hypot(w[:, 0], w[:, 1])
    s_out = np.hypot(wt[:, 0], wt[:, 1])
    np.testing.assert_allclose((n_from * s_in)[valid], (n_to * s_out)[valid], atol=1e-9)
    assert np.all(wt[valid, 2] * w[valid, 2] < 0)
    # TIR exactly where sin θ > 1/η from inside.
    expect_tir = (w[:, 2] < 0) & (s_in > 1 / eta)
    np.testing.assert_array_equal(~valid, expect_tir)


def test_r_plus_t_is_one_and_sides_agree():
    eta = 1.5
    c = np.linspace(0.01, 1, 100)
    r_out = fresnel.dielectric(c, eta)
    np.testing.assert_allclose(r_out + fresnel.transmittance(c, eta), 1.0)
    # Reciprocity of the interface: R from outside at θ equals R from inside at the refracted angle.
    ct = -fresnel.cos_theta_t(c, eta)
    np.testing.assert_allclose(fresnel.dielectric(-ct, eta), r_out, rtol=1e-4, atol=1e-6)


def test_radiance_scales_by_eta_squared():
    b = gonio.load({"type": "dielectric", "eta": 1.5})
    wo = gonio.geometry.spherical(0.3, 0.0)
    s = b.sample(wo, [0.999, 0.5, 0.5])  # u.x > R: transmission
    assert s.lobe == gonio.Lobe.DELTA_TRANSMISSION
    assert s.weight[0] == pytest.approx((1 / 1.5) ** 2, rel=1e-5)
    s = b.sample(wo, [0.999, 0.5, 0.5], importance=True)
    assert s.weight[0] == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("metal,f0", [("Au", (0.967, 0.802, 0.324)), ("Ag", (0.975, 0.958, 0.906)), ("Cu", (0.952, 0.620, 0.511)), ("Al", (0.928, 0.918, 0.919)), ("Cr", (0.688, 0.649, 0.687))])
def test_metal_f0(metal, f0):
    np.testing.assert_allclose(materials.metal_f0(metal), f0, atol=2e-3)


def test_lecture_gold_and_silver_luminance():
    lum = lambda c: float(np.dot(c, [0.212671, 0.715160, 0.072169]))
    assert lum(materials.metal_f0("Au")) == pytest.approx(0.82, abs=0.02)
    assert lum(materials.metal_f0("Ag")) == pytest.approx(0.95, abs=0.015)


def test_conductor_exact_vs_schlick_and_limits():
    eta, k = materials.metal("Au")
    c = np.linspace(0, 1, 50)
    f = fresnel.conductor(c, eta, k)
    assert f.shape == (50, 3)
    np.testing.assert_allclose(f[0], 1.0, atol=1e-6)  # grazing
    s = fresnel.schlick(c, f[-1])
    assert np.max(np.abs(s - f)) < 0.1  # Schlick is close, not exact
    assert np.max(np.abs(s - f)) > 1e-3


def test_bad_fresnel_input():
    with pytest.raises(ValueError, match="eta"):
        fresnel.dielectric(0.5, -1.0)
    with pytest.raises(ValueError, match="cos_theta_i"):
        fresnel.dielectric(np.nan, 1.5)
    with pytest.raises(ValueError, match="IOR name"):
        materials.ior("unobtainium")
