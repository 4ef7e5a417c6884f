"""The dense validation error (gonio.metric) against a brute-force midpoint-grid
integral of the same metric over the cap × cap of both angles ≤ 80°."""

import math

import numpy as np
import pytest

import gonio
from gonio import metric

from conftest import shared_path


def brute_force(model, target, name="rms", n_o=24, n_t=320, n_p=320):
    """Midpoint rule in (cos θ, φ) for wi and cos θ for wo (φo = 0: both BSDFs
    are isotropic, so the inner integral does not depend on φo)."""
    cmax = math.cos(math.radians(metric.MAX_ANGLE_DEG))
    co = 1.0 - (np.arange(n_o) + 0.5) / n_o * (1.0 - cmax)
    ct = 1.0 - (np.arange(n_t) + 0.5) / n_t * (1.0 - cmax)
    ph = (np.arange(n_p) + 0.5) / n_p * 2 * np.pi
    C, P = np.meshgrid(ct, ph, indexing="ij")
    S = np.sqrt(1 - C**2)
    wi = np.stack([S * np.cos(P), S * np.sin(P), C], -1).reshape(-1, 3).astype(np.float32)
    total = 0.0
    for c in co:
        wo = np.broadcast_to(np.float32([math.sqrt(1 - c * c), 0.0, c]), wi.shape).copy()
        f = np.asarray(model.eval(wi, wo), np.float64)
        t = np.asarray(target.eval(wi, wo), np.float64)
        r = metric.residual(name, f, t, wi[:, 2].astype(np.float64))
        total += np.mean(r * r)
    return math.sqrt(total / n_o)


GLOSSY = {"type": "roughconductor", "alpha": 0.12, "material": "Au"}


@pytest.mark.parametrize("name", ["rms", "cbrt"])
def test_dense_error_matches_brute_force(name):
    target = gonio.load(GLOSSY)
    model = gonio.load({"type": "roughconductor", "alpha": 0.2, "material": "Au"})
    vs = metric.validation_set(target, n=60000)
    est = vs.error(model, name)
    ref = brute_force(model, target, name)
    assert est.stderr > 0 and est.stderr < 0.05 * est.value
    assert abs(est.value - ref) < 4 * est.stderr, (est, ref)


def test_importance_sampling_lowers_the_variance():
    # The mixture beats uniform-only sampling on a narrow peak (same n): that is why it is used.
    target = gonio.load({"type": "roughconductor", "alpha": 0.05, "material": "Al"})
    model = gonio.load({"type": "diffuse", "reflectance": 0.3})
    mix = metric.validation_set(target, n=50000).error(model)
    uni = metric.validation_set(target, n=50000, importance=0.0).error(model)
    assert mix.stderr < 0.5 * uni.stderr
    assert abs(mix.value - uni.value) < 4 * math.hypot(mix.stderr, uni.stderr)


def test_dense_error_of_the_target_itself_is_zero_and_errors_has_every_metric():
    target = gonio.load(GLOSSY)
    e = metric.validation_set(target, n=2000).errors(target)
    assert set(e) == set(metric.METRICS) and all(v.value == 0 for v in e.values())


def test_measured_target_matches_brute_force():
    p = shared_path("data", "measured", "paper_white_rgb.bsdf")
    from gonio import measured
    target = measured.load(p)
    model = gonio.load({"type": "diffuse", "reflectance": 0.6})
    est = metric.dense_error(model, p, n=60000)
    ref = brute_force(model, target, n_o=16, n_t=160, n_p=160)
    assert abs(est.value - ref) < 4 * est.stderr + 0.01 * ref, (est, ref)


def test_peak_ratios_closed_form():
    a = gonio.load({"type": "diffuse", "reflectance": 0.2})
    b = gonio.load({"type": "diffuse", "reflectance": 0.5})
    r = metric.peak_ratios(a, b)
    assert list(r) == ["0", "30", "60", "75"]
    np.testing.assert_allclose(list(r.values()), 0.4, rtol=1e-6)


def test_bad_arguments_are_named():
    t = gonio.load(GLOSSY)
    with pytest.raises(ValueError, match="importance"):
        metric.validation_set(t, importance=1.0)
    with pytest.raises(ValueError, match="unknown metric 'l2'"):
        metric.validation_set(t, n=100).error(t, "l2")
    with pytest.raises(TypeError, match="eval"):
        metric.validation_set(3.0)
