"""gonio.acquire, the virtual gonio-reflectometer: against closed forms, brute-force
quadrature and the declared statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

import gonio
from gonio.acquire import Arms, Optics, Sensor, instrument
from gonio.acquire import schedule as S
from gonio.geometry import spherical

GGX = {"type": "roughconductor", "distribution": "ggx", "alpha": 0.3, "material": "Cu"}


def _pairs(n, seed, max_deg=75.0):
    rng = np.random.default_rng(seed)
    c = np.cos(np.radians(max_deg))
    def d():
        z = 1 - rng.random(n) * (1 - c)
        p = 2 * np.pi * rng.random(n)
        s = np.sqrt(1 - z * z)
        return np.stack([s * np.cos(p), s * np.sin(p), z], -1)
    return d(), d()


def test_noiseless_point_optics_dense_schedule_reproduces_the_truth_within_interpolation_error():
    """Zero noise, zero apertures: the measured table converges to the truth as the grid
    refines, as trilinear interpolation does (error ∝ h²: halving h divides it by ~4)."""
    truth = gonio.load(GGX)
    wi, wo = _pairs(20000, 1)
    t = np.asarray(truth.eval(wi, wo), np.float64)
    errs, ext = [], []
    for n in (12, 24, 48):
        m = gonio.acquire(truth, schedule="isotropic", schedule_options=dict(n_theta_h=n, n_theta_d=n, n_phi_d=n // 2),
                          noise=False)
        assert m.coverage.holes == 0
        ext.append(m.coverage.extrapolated)    # bins next to the horizon, whose stencil has unreachable nodes
        f = np.asarray(m.bsdf.eval(wi, wo), np.float64)
        errs.append(float(np.sqrt(np.mean((f - t) ** 2) / np.mean(t ** 2))))
        # the readings themselves are exact (no noise, no optics, no jitter)
        np.testing.assert_allclose(m.samples.value, truth.eval(m.samples.wi, m.samples.wo), rtol=2e-6, atol=1e-7)
    # measured: 0.028, 0.0065, 0.0018 (the MERL table written from the truth itself: 0.0006)
    assert errs[2] < 0.004, errs
    assert errs[0] / errs[1] > 3 and errs[1] / errs[2] > 3, errs   # second-order convergence
    assert ext[0] > ext[1] > ext[2] and ext[2] < 0.05, ext


def test_finite_aperture_leaves_a_lambertian_unchanged():
    b = gonio.load({"type": "diffuse", "reflectance": [0.6, 0.4, 0.2]})
    wi, wo = _pairs(500, 2, max_deg=70)
    m = gonio.acquire(b, schedule=(wi, wo), noise=False, detector_aperture=math.radians(5),
                      source_divergence=math.radians(3), optics_samples=32)
    np.testing.assert_allclose(m.samples.value, np.broadcast_to(np.array([0.6, 0.4, 0.2]) / np.pi, (500, 3)), rtol=1e-6)


def test_detector_aperture_blurs_a_gaussian_lobe_as_the_closed_form_predicts():
    """A narrow Beckmann mirror lobe at normal incidence is, in the small-angle limit, an
    isotropic Gaussian in the detector's offset x from the mirror direction: h is tilted
    by |x|/2, so f ∝ exp(−|x|²/(4α²)), variance σ² = 2α² per axis. A detector that
    averages over a disk of radius a reads at the peak
    f_peak · ∫_disk G / (π a²) = f_peak · (2σ²/a²) (1 − exp(−a²/(2σ²)))."""
    alpha, a = 0.02, math.radians(2.0)
    b = gonio.load({"type": "roughconductor", "distribution": "beckmann", "alpha": alpha})
    wi = np.array([[0.0, 0.0, 1.0]])
    peak = float(np.asarray(b.eval(wi, wi))[0, 0])
    m = gonio.acquire(b, schedule=(wi, wi), noise=False, detector_aperture=a, optics_samples=4096)
    s2 = 2 * alpha ** 2
    predicted = peak * (2 * s2 / a ** 2) * (1 - math.exp(-a ** 2 / (2 * s2)))
    assert predicted / peak < 0.75    # a real blur
    assert m.samples.value[0, 0] == pytest.approx(predicted, rel=0.015)


def _cone_quadrature(w, half, n_t=24, n_p=48):
    """Gauss-Legendre in cos θ × midpoint in φ over a cone about w: (directions (K, 3), weights (K,))."""
    x, wx = np.polynomial.legendre.leggauss(n_t)
    c = 1 - (x + 1) / 2 * (1 - math.cos(half))
    wc = wx / 2 * (1 - math.cos(half))
    p = (np.arange(n_p) + 0.5) / n_p * 2 * np.pi
    C, P = np.meshgrid(c, p, indexing="ij")
    W = np.repeat(wc[:, None], n_p, 1) * (2 * np.pi / n_p)
    s = np.sqrt(1 - C ** 2)
    sv, tv = instrument._frame(w[None])
    d = C[..., None] * w + (s * np.cos(P))[..., None] * sv[0] + (s * np.sin(P))[..., None] * tv[0]
    return d.reshape(-1, 3), W.ravel()


def test_finite_optics_blur_a_narrow_ggx_lobe_as_brute_force_quadrature_does():
    """The QMC ratio estimator against an independent tensor-product quadrature of
    ∫∫ f cos θ'i / (Ω_d ∫ cos θ'i) over both cones, across the specular peak."""
    b = gonio.load({"type": "roughconductor", "distribution": "ggx", "alpha": 0.03})
    a, s = math.radians(1.5), math.radians(1.0)
    wi = spherical(math.radians(30), 0.0)
    thetas = np.radians(np.linspace(24, 36, 7))
    wo = spherical(thetas, np.pi)
    m = gonio.acquire(b, schedule=(np.repeat(wi[None], len(wo), 0), wo), noise=False, detector_aperture=a,
                      source_divergence=s, optics_samples=2048, seed=3)
    di, ui = _cone_quadrature(wi, s, 12, 24)
    ref = []
    for o in wo:
        do, uo = _cone_quadrature(o, a)
        I = np.repeat(di, len(do), 0)
        O = np.tile(do, (len(di), 1))
        w = np.repeat(ui * di[:, 2], len(do)) * np.tile(uo, len(di))
        f = np.asarray(b.eval(I, O), np.float64)[:, 0]
        ref.append(np.sum(w * f) / (np.sum(ui * di[:, 2]) * np.sum(uo)))
    ref = np.array(ref)
    point = np.asarray(b.eval(np.repeat(wi[None], len(wo), 0), wo))[:, 0]
    assert ref[3] < 0.8 * point[3]           # the peak is lowered...
    assert ref[0] > point[0]                 # ...and the flanks raised
    np.testing.assert_allclose(m.samples.value[:, 0], ref, rtol=0.02)


def test_readings_whose_cones_cross_the_horizon_are_skipped_and_reported():
    a = math.radians(5)
    m = gonio.acquire({"type": "diffuse"}, detector_aperture=a, noise=False,
                      schedule_options=dict(n_theta_h=8, n_theta_d=8, n_phi_d=4))
    full = S.isotropic(8, 8, 4)
    expected = int(np.sum(full.wo[:, 2] <= math.sin(a)))
    assert expected > 0 and m.summary()["dropped_at_horizon"] == expected
    assert len(m.samples) == len(full) - expected and np.all(m.samples.wo[:, 2] > math.sin(a))
    assert m.coverage.holes == 0      # the skipped nodes are filled from their neighbours


def test_scattered_readings_leave_holes_unless_told_to_fill_them():
    b = gonio.load(GGX)
    m = gonio.acquire(b, schedule="inplane", noise=False)
    assert m.coverage.holes > 0.9 and m.coverage.measured < 0.01      # an in-plane scan sees a sliver of MERL's domain
    f = gonio.acquire(b, schedule="inplane", noise=False, fill_radius=None)
    assert f.coverage.holes == 0 and f.coverage.measured == m.coverage.measured
    assert np.all(f.table[f.coverage.state != 0] >= 0)
    # where both measured, the same bins hold the same values
    both = m.coverage.state == 1
    np.testing.assert_allclose(f.table[both], m.table[both], rtol=1e-6)


def test_positioning_error_is_gaussian_per_arm():
    sig = math.radians(0.5)
    wi, wo = _pairs(20000, 4, max_deg=60)
    m = instrument.measure(gonio.load({"type": "diffuse"}), S.from_directions(wi, wo), Optics(),
                           Arms(positioning_error=sig), Sensor(noise=False), np.random.default_rng(7))
    for nom, act in ((m.wi, m.wi_actual), (m.wo, m.wo_actual)):
        ang = np.arccos(np.clip(np.sum(nom * act, 1), -1, 1))
        # two independent N(0, σ²) tangent tilts: the angle is Rayleigh, E[angle²] = 2σ²
        assert np.mean(ang ** 2) == pytest.approx(2 * sig ** 2, rel=0.04)


def test_noise_has_the_declared_statistics():
    """Mean and variance over repeated readings of one configuration, for a faint
    signal (read-noise dominated), a bright one (shot-noise dominated) and one that
    saturates the first exposures (bracketing: the longest unsaturated one is kept)."""
    b = gonio.load({"type": "diffuse", "reflectance": 0.5})
    wi = spherical(math.radians(20), 0.0)
    wo = spherical(math.radians(40), np.pi)
    R = 20000
    f = 0.5 / np.pi
    cos_i = math.cos(math.radians(20))
    for sens, expected_t in ((2e4, 0.01), (2e6, 0.01), (2e8, 0.01 / 16)):
        sensor = Sensor(exposure=0.01, sensitivity=sens, read_noise=4.0, full_well=30000, gain=1.0, bracket_factor=4)
        m = instrument.measure(b, S.from_directions(np.repeat(wi[None], R, 0), np.repeat(wo[None], R, 0)), Optics(),
                               Arms(), sensor, np.random.default_rng(11))
        v = m.value[:, 1]
        t = m.exposure[:, 1]
        assert np.all(t == expected_t)
        k = expected_t * sens
        declared_var = (f * cos_i * k + 16 + 1 / 12) / k ** 2 / cos_i ** 2
        np.testing.assert_allclose(m.sigma[:, 1] ** 2, declared_var, rtol=1e-6)   # f is float32
        assert abs(v.mean() - f) < 4 * math.sqrt(declared_var / R)
        assert v.var(ddof=1) == pytest.approx(declared_var, rel=4 * math.sqrt(2 / R))
        assert not m.saturated.any()
    # the third case took three exposures per reading: its time says so
    per = 0.01 + 0.01 / 4 + 0.01 / 16 + 3 * sensor.readout
    moves = Arms().move_times(m.wi, m.wo)
    np.testing.assert_allclose(m.time - moves, per, rtol=1e-12)


def test_time_model_of_the_arms():
    arms = Arms(arm_speed=math.radians(10), settle=0.5)
    wi = spherical(np.radians([0, 30, 30]), 0.0)
    wo = spherical(np.radians([20, 20, 50]), np.pi)
    t = arms.move_times(wi, wo)
    # from the zenith rest: the detector arm moves 20°, then the light arm 30° (detector 0°), then the detector 30°
    np.testing.assert_allclose(t, [2.0 + 0.5, 3.0 + 0.5, 3.0 + 0.5], rtol=1e-9)
    m = gonio.acquire({"type": "diffuse"}, schedule=(wi, wo), arms=arms, sensor=Sensor(exposure=0.2, readout=0.1, noise=False))
    assert m.time == pytest.approx(t.sum() + 3 * 0.3)
    assert m.summary()["time_moving_s"] == pytest.approx(t.sum())


def test_full4d_schedule_writes_a_tabulated_table():
    truth = gonio.load(GGX)
    m = gonio.acquire(truth, schedule="full4d", schedule_options={"n": 6}, output="tabulated", noise=False)
    assert m.bsdf.type == "tabulated" and len(m.samples) == 6 ** 4
    # at the bin centres the (symmetrized) table returns what was measured
    f = np.asarray(m.bsdf.eval(m.samples.wi, m.samples.wo), np.float64)
    np.testing.assert_allclose(f, m.samples.value, rtol=1e-4, atol=1e-6)


def test_adaptive_schedule_beats_the_uniform_one_at_equal_count_on_a_sharp_lobe():
    """The NDF-driven grid, pilot scan included, against a uniform grid given at least as many readings."""
    truth = {"type": "roughconductor", "distribution": "ggx", "alpha": 0.05, "material": "Au"}
    a = gonio.acquire(truth, schedule="adaptive", schedule_options=dict(n_theta_h=14, n_theta_d=14, n_phi_d=7), seed=1)
    n_a = a.info["readings"]
    nh = next(n for n in range(14, 40) if len(S.isotropic(n, 14, 7)) >= n_a)
    u = gonio.acquire(truth, schedule="isotropic", schedule_options=dict(n_theta_h=nh, n_theta_d=14, n_phi_d=7), seed=1)
    assert u.info["readings"] >= n_a
    nodes = a.info["theta_h_nodes"]
    # the nodes moved into the lobe: the share below 10° more than doubles (measured 11 of 14 vs 6 of 17)
    assert np.mean(nodes < math.radians(10)) > 2 * np.mean(S.theta_h_nodes(nh) < math.radians(10))
    b = gonio.load(truth)
    eu, su = u.error(b)
    ea, sa = a.error(b)
    assert ea + 3 * sa < 0.7 * (eu - 3 * su), (ea, sa, eu, su)


def test_measurement_feeds_the_fitter():
    truth = {"type": "roughconductor", "distribution": "ggx", "alpha": 0.2, "material": "Cu"}
    m = gonio.acquire(truth, schedule="isotropic", schedule_options=dict(n_theta_h=20, n_theta_d=16, n_phi_d=8),
                      detector_aperture=math.radians(0.5), positioning_error=math.radians(0.05), seed=2)
    r = m.fit("roughconductor", lobes=1, starts=1, samples=3000, fixed={"material": "Cu", "distribution": "ggx"})
    assert r.params["alpha"] == pytest.approx(0.2, rel=0.08)


@pytest.mark.parametrize("call, words", [
    (lambda: S.from_directions([[0, 0, 1]], [[0.3, 0, -0.9]]), ("wo[0]", "outside the upper hemisphere")),
    (lambda: S.from_angles([0.1, 1.7], 0, 0.2, 0), ("theta_i[1]", "outside the upper hemisphere")),
    (lambda: S.inplane(theta_o=np.radians([10, 95])), ("theta_o",)),
    (lambda: gonio.acquire({"type": "diffuse"}, exposure=0), ("exposure", "> 0")),
    (lambda: gonio.acquire({"type": "diffuse"}, exposure=-1), ("exposure",)),
    (lambda: gonio.acquire({"type": "diffuse"}, detector_aperture=math.radians(60)), ("detector_aperture", "impossible")),
    (lambda: gonio.acquire({"type": "diffuse"}, source_divergence=-0.1), ("source_divergence", "≥ 0")),
    (lambda: gonio.acquire({"type": "diffuse"}, detector_aperture=float("nan")), ("detector_aperture",)),
    (lambda: gonio.acquire({"type": "diffuse"}, schedule=([[0.995, 0, 0.1]], [[0, 0, 1]]),
                           source_divergence=math.radians(10)), ("source_divergence", "crossing the horizon")),
    (lambda: gonio.acquire({"type": "diffuse"}, schedule="spiral"), ("unknown kind 'spiral'",)),
    (lambda: gonio.acquire({"type": "diffuse"}, output="tabulated"), ("full4d",)),
    (lambda: gonio.acquire({"type": "diffuse"}, exposur=1), ("unknown keyword", "exposur")),
    (lambda: gonio.acquire({"type": "diffuse"}, setup="sphere", lights=0), ("lights",)),
    (lambda: gonio.acquire({"type": "diffuse"}, setup="sphere", schedule="full4d"), ("no arm schedule",)),
    (lambda: gonio.acquire({"type": "diffuse"}, setup="sphere", output="tabulated"), ("output must be 'merl'",)),
])
def test_bad_input_names_the_parameter(call, words):
    with pytest.raises((ValueError, TypeError)) as e:
        call()
    for w in words:
        assert w in str(e.value)


def _cli(args):
    import contextlib
    import io

    from gonio.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["acquire", *args])
    return code, out.getvalue(), err.getvalue()


def test_cli_measures_writes_the_table_and_reports(tmp_path):
    import json

    path = tmp_path / "cu.binary"
    code, out, err = _cli([json.dumps(GGX), "--size", "10x10x5", "--aperture", "0.5", "--jitter", "0.05",
                           "-o", str(path), "--json", "-q"])
    assert code == 0, err
    rep = json.loads(out)
    assert path.exists() and rep["readings"] > 250 and 0 < rep["dense_error"] < 0.05 and rep["time_s"] > 0
    t = gonio.measured.read_merl(path)
    assert (t >= 0).any()
    assert not list(tmp_path.glob(".*tmp"))


@pytest.mark.parametrize("args, words", [
    (['{"type": "diffuse"}', "--aperture", "60"], ("detector_aperture", "impossible")),
    (['{"type": "diffuse"}', "--exposure", "0"], ("exposure",)),
    (['{"type": "diffuse"}', "-o", "x.txt"], (".binary",)),
    (['{"type": "diffuse"}', "--size", "8x8"], ("NHxNDxNP",)),
    (['{"type": "diffuse"}', "--fit", "wardd"], ("wardd",)),
    (["missing.bsdf"], ("missing.bsdf",)),
])
def test_cli_bad_input_exits_2_with_one_line(args, words):
    code, out, err = _cli([*args, "-q"])
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err
