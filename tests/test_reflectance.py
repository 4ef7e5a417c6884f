"""gonio.albedo / bihemispherical_albedo / albedo_table / reflect against closed forms and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import gonio
import user_bsdfs as ub

NAMES = {m["name"] for m in gonio.models()}


def sph(theta_deg, phi_deg=0.0):
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def fresnel_dielectric(cos_i, eta):
    """Unpolarized Fresnel reflectance from the outside (Hecht §4.6), float64, written for this test."""
    sin_t2 = (1 - cos_i**2) / eta**2
    if sin_t2 >= 1:
        return 1.0
    cos_t = np.sqrt(1 - sin_t2)
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 0.5 * (rs * rs + rp * rp)


# ---------------------------------------------------------------------------
# directional albedo


def test_lambert_albedo_is_rho_everywhere():
    rho = np.array([0.2, 0.5, 0.9])
    b = gonio.load({"type": "diffuse", "reflectance": rho.tolist()})
    wo = np.stack([sph(t, 30) for t in (0, 30, 60, 85, 89)])
    a = gonio.albedo(b, wo)
    assert a.value.shape == (5, 3) and a.error.shape == (5, 3)
    assert np.all(np.abs(a.value - rho) < 1e-3)
    assert np.all(a.error < 1e-3)
    value, err = gonio.albedo(b, [0, 0, 1])           # unpacks; one direction gives (3,)
    assert value.shape == (3,) and np.allclose(value, rho, atol=1e-3)
    # Below the surface a one-sided BSDF reflects nothing.
    assert np.allclose(gonio.albedo(b, [0, 0.6, -0.8]).value, 0)


def test_smooth_dielectric_directional_albedo_is_fresnel():
    eta = 1.5046 / 1.000277
    b = gonio.load({"type": "dielectric"})
    for t in (0, 30, 60, 80, 89):
        a = gonio.albedo(b, sph(t, 10))
        assert abs(a.value[0] - fresnel_dielectric(np.cos(np.radians(t)), eta)) < 1e-3, (t, a)
        assert "delta" in a.method
        # Importance mode, all lobes: lossless glass scatters all that arrives (R + T = 1).
        total = gonio.albedo(b, sph(t, 10), component="all", importance=True).value
        assert np.allclose(total, 1.0, atol=1e-3)
        trans = gonio.albedo(b, sph(t, 10), component="transmission", importance=True).value
        assert abs(trans[1] - (1 - fresnel_dielectric(np.cos(np.radians(t)), eta))) < 1e-3


def test_smooth_dielectric_bihemispherical_albedo_is_one_minus_average_transmittance():
    eta = 1.5046 / 1.000277
    b = gonio.load({"type": "dielectric"})
    # Closed form, independently: 1 − 2 ∫ T(μ) μ dμ.
    avg_t = 2 * quad(lambda mu: (1 - fresnel_dielectric(mu, eta)) * mu, 0, 1, limit=200)[0]
    expected = 1 - avg_t
    a = gonio.bihemispherical_albedo(b)
    assert abs(a.value[0] - expected) < 1e-3, (a, expected)
    assert a.error.max() <= 5e-4
    # From inside, total internal reflection: ρhh_in = 1 − (1 − ρhh_out)/η² (étendue).
    inside = gonio.bihemispherical_albedo(b, side=-1)
    assert abs(inside.value[0] - (1 - avg_t / eta**2)) < 2e-3, inside


def test_lambert_plus_mirror_adds_up():
    b = ub.LambertPlusMirror(kd=0.3, ks=0.5, p_mirror=0.4)
    for t in (0, 45, 80):
        a = gonio.albedo(b, sph(t))
        assert np.allclose(a.value, 0.8, atol=1e-3), a
        assert a.method.endswith("+delta")
    assert np.allclose(gonio.bihemispherical_albedo(b).value, 0.8, atol=1e-3)


@pytest.mark.parametrize("alpha", [0.3, 0.03, 0.005])
def test_ggx_albedo_against_brute_force(alpha):
    b = ub.GGX(alpha)
    for t in (0, 70):
        wo = sph(t, 20)
        ref = ub.brute_force_albedo(b, wo)
        a = gonio.albedo(b, wo)
        assert abs(a.value[0] - ref[0]) < 1e-3, (alpha, t, a, ref)
        assert a.error[0] < 2e-3
    if alpha < 0.01:
        # Too sharp for the quadrature levels: sampling takes over.
        assert gonio.albedo(b, sph(0)).method == "sampling"


def test_builtin_roughconductor_against_brute_force():
    if "roughconductor" not in NAMES:
        pytest.skip("model 'roughconductor' is not registered on this branch")
    for alpha in (0.5, 0.05):
        b = gonio.load({"type": "roughconductor", "distribution": "ggx", "alpha": alpha})
        for t in (0, 60):
            wo = sph(t, 20)
            ref = ub.brute_force_albedo(b, wo)
            a = gonio.albedo(b, wo)
            assert np.all(np.abs(a.value - ref) < 1e-3), (alpha, t, a, ref)


def test_modified_phong_normal_incidence_albedo_is_rho_d_plus_rho_s():
    if "phong" not in NAMES:
        pytest.skip("model 'phong' is not registered on this branch")
    names = [p["name"] for p in gonio.model("phong")["params"]]
    kd = next((n for n in names if "diffuse" in n), None)
    ks = next((n for n in names if "specular" in n), None)
    if kd is None or ks is None:
        pytest.skip(f"cannot tell the albedo parameters of 'phong' among {names}")
    b = gonio.load({"type": "phong", kd: 0.3, ks: 0.4})
    # Lafortune & Willems 1994: at normal incidence the lobe cos^n α·(n+2)/2π integrates to 1.
    a = gonio.albedo(b, [0, 0, 1])
    assert np.allclose(a.value, 0.7, atol=1e-3), a


def test_beam_form_sees_phong_original_gain_energy():
    b = ub.PhongOriginal(kd=0.3, ks=0.3, n=10)
    w = sph(89)
    plain = gonio.albedo(b, w).value[0]
    beam = gonio.albedo(b, w, beam=True).value[0]
    assert plain < 1 < beam
    # Both forms agree for a reciprocal BSDF.
    g = ub.GGX(0.3)
    assert np.allclose(gonio.albedo(g, sph(60)).value, gonio.albedo(g, sph(60), beam=True).value, atol=1e-3)


def test_albedo_table():
    b = gonio.load({"type": "dielectric"})
    tab = gonio.albedo_table(b)
    assert tab.value.shape == (len(tab.theta), 3)
    eta = 1.5046 / 1.000277
    ref = np.array([fresnel_dielectric(np.cos(t), eta) for t in tab.theta])
    assert np.all(np.abs(tab.value[:, 0] - ref) < 1e-3)
    text = tab.to_text()
    assert "89.00°" in text and "theta_o" in text


# ---------------------------------------------------------------------------
# the reflection equation


def test_white_out_snow_under_overcast_sky():
    """Lo = ρd·Lsky whatever the orientation (the lecture's white-out)."""
    snow = gonio.load({"type": "diffuse", "reflectance": 0.8})
    rng = np.random.default_rng(1)
    for _ in range(4):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        wo = rng.normal(size=3)
        wo = wo / np.linalg.norm(wo)
        if wo @ n < 0:
            wo = -wo
        lo = gonio.reflect(snow, wo, 1.7, normal=n)
        assert np.allclose(lo.value, 0.8 * 1.7, atol=2e-3), lo


def test_reflect_sky_gradient_function_and_envmap():
    """L(ω) = a + b·ω_z on a Lambertian tilted by γ: Lo = ρ (a + (2b/3) cos γ)."""
    a_, b_, rho = 1.0, 0.6, 0.5
    lam = gonio.load({"type": "diffuse", "reflectance": rho})
    h, w = 128, 256
    th = (np.arange(h) + 0.5) / h * np.pi
    env = np.repeat((a_ + b_ * np.cos(th))[:, None, None], w, axis=1).repeat(3, axis=2)
    for gamma in (0, 40, 100):
        n = sph(gamma, 30)
        expected = rho * (a_ + 2 * b_ / 3 * np.cos(np.radians(gamma)))
        lo_f = gonio.reflect(lam, n, lambda d: a_ + b_ * d[:, 2], normal=n)
        assert np.allclose(lo_f.value, expected, atol=1e-3), (gamma, lo_f, expected)
        lo_e = gonio.reflect(lam, n, env, normal=n)
        assert np.allclose(lo_e.value, expected, atol=2e-3), (gamma, lo_e, expected)
    # A user BSDF under the same sky.
    lo_u = gonio.reflect(ub.Lambert(rho), [0, 0, 1], lambda d: a_ + b_ * d[:, 2])
    assert np.allclose(lo_u.value, rho * (a_ + 2 * b_ / 3), atol=1e-3)


def test_reflect_coloured_sky_and_mirror():
    """A mirror under an environment reflects the radiance of the mirror direction, times F."""
    mirror = gonio.load({"type": "conductor"})           # material 'none': F = 1
    sky = lambda d: np.stack([np.maximum(d[:, 0], 0), np.ones(len(d)), 1 + d[:, 2]], -1)
    wo = sph(50, 0)
    r = np.array([-wo[0], -wo[1], wo[2]])
    lo = gonio.reflect(mirror, wo, sky)
    assert np.allclose(lo.value, sky(r[None])[0], atol=1e-4), lo


def test_bad_input_names_the_parameter():
    b = gonio.load({"type": "diffuse"})
    with pytest.raises(ValueError, match="component"):
        gonio.albedo(b, [0, 0, 1], component="both")
    with pytest.raises(ValueError, match="wo"):
        gonio.albedo(b, [0, 0])
    with pytest.raises(ValueError, match="wo"):
        gonio.albedo(b, [0, 0, 0])
    with pytest.raises(ValueError, match="incident"):
        gonio.reflect(b, [0, 0, 1], np.ones((4, 3)))
    with pytest.raises(ValueError, match="normal"):
        gonio.reflect(b, [0, 0, 1], 1.0, normal=[0, 0, 0])
    with pytest.raises(TypeError, match="not a BSDF"):
        gonio.albedo("diffuse", [0, 0, 1])


def test_albedo_finds_a_near_delta_lobe_that_quadrature_misses():
    if "roughdielectric" not in NAMES:
        pytest.skip("model 'roughdielectric' is not registered on this branch")
    b = gonio.load({"type": "roughdielectric", "ext_ior": 1.5})     # η = 1.003: T ≈ 1, a spike at −wo
    a = gonio.albedo(b, [0, 0, 1], component="all", importance=True)
    assert a.value[0] > 0.99 and a.method == "sampling", a


def test_own_sobol_points_equal_scipys():
    # gonio's Sobol' points (Joe & Kuo's directions, Gray-code order) against an
    # independent implementation: scipy's unscrambled Sobol.
    from scipy.stats import qmc

    from gonio.reflectance import _sobol_base

    for m, d in [(0, 2), (5, 3), (12, 7), (10, 10)]:
        assert np.array_equal(_sobol_base(m, d), qmc.Sobol(d=d, scramble=False).random_base2(m)), (m, d)
    with pytest.raises(ValueError, match="dimensions"):
        _sobol_base(3, 11)
