"""The fitting core (#18): synthetic targets recover their parameters, every
declared parameter is fitted or listed with a reason, isotropic data get
isotropic parameters, the albedo penalty keeps fits physical and a
non-physical fit is flagged, bad targets are refused, the dense validation
error is reported, and the analytic Jacobian equals finite differences."""

import importlib
import warnings

import numpy as np
import pytest

import gonio
F = importlib.import_module("gonio.fit")   # gonio.fit is also the function
from gonio import metric

FAST = dict(samples=2000, validation=4000, starts=2)


def _close(a, b, rtol, name):
    np.testing.assert_allclose(np.atleast_1d(a), np.atleast_1d(b), rtol=rtol, atol=1e-3, err_msg=name)


@pytest.mark.parametrize("truth,rtol", [
    ({"type": "cook_torrance", "diffuse_reflectance": [0.3, 0.2, 0.1], "specular_reflectance": [0.6, 0.5, 0.7],
      "alpha": 0.2, "int_ior": 1.8}, 0.03),
    ({"type": "ward", "alpha": 0.15, "diffuse_reflectance": [0.3, 0.2, 0.1], "specular_reflectance": [0.1, 0.15, 0.2]},
     0.02),
    ({"type": "roughconductor", "distribution": "ggx", "alpha": 0.25, "eta": [0.2, 0.9, 1.3], "k": [3.9, 2.5, 1.9]}, 0.05),
    ({"type": "roughplastic", "distribution": "ggx", "alpha": 0.15, "int_ior": 1.7, "diffuse_reflectance": [0.5, 0.3, 0.1],
      "specular_reflectance": [0.8, 0.9, 0.7]}, 0.03),
])
def test_synthetic_targets_recover_their_parameters(truth, rtol):
    r = F.fit(gonio.load(truth), model=truth["type"], lobes=1, **FAST)
    for k, v in truth.items():
        if k == "type":
            continue
        if k == "distribution":
            assert r.distribution == v
            continue
        _close(r.params[k], v, rtol, k)
    assert r.validation["rms"]["value"] < 1e-3 and r.physical, r
    assert "tables" not in r.params          # roughplastic: fitted on the grid, returned as Mitsuba's quadrature
    declared = {p["name"] for p in gonio.model(truth["type"])["params"]}
    assert declared == set(r.free) | set(r.not_fitted), declared ^ (set(r.free) | set(r.not_fitted))


def test_principled_recovers_and_keeps_every_parameter_accounted_for():
    truth = {"type": "principled", "base_color": [0.6, 0.3, 0.2], "roughness": 0.35, "metallic": 0.3, "specular": 0.6}
    r = F.fit(gonio.load(truth), model="principled", lobes=1, samples=3000, validation=4000, starts=3)
    assert r.validation["rms"]["value"] < 0.1 * r.lambert_error["rms"], r
    declared = {p["name"] for p in gonio.model("principled")["params"]}
    assert declared == set(r.free) | set(r.not_fitted), declared ^ (set(r.free) | set(r.not_fitted))
    # The two parameters the old probe dropped silently are fitted now; anisotropy is held for isotropic data.
    assert {"clearcoat_gloss", "sheen_tint"} <= set(r.free)
    assert "anisotropic" not in r.params and "isotropic" in r.not_fitted["anisotropic"]


def test_isotropic_data_get_isotropic_parameters_only():
    iso = gonio.load({"type": "roughconductor", "alpha": 0.2, "material": "Cu"})
    r = F.fit(iso, model="ward", lobes=1, **FAST)
    assert "alpha" in r.params and "alpha_u" not in r.params and "alpha_v" not in r.params
    free, why = F.parameters("roughconductor", isotropic=True)
    assert "alpha" in [f.name for f in free] and {"alpha_u", "alpha_v"} <= set(why)
    free, why = F.parameters("roughconductor", isotropic=False)
    assert {"alpha_u", "alpha_v"} <= {f.name for f in free} and "alpha" in why
    assert {"eta", "k"} <= {f.name for f in free}          # the Fresnel rise is fitted by default


class Bright:
    """A constant BRDF of albedo 1.3 (bad but not absurd data): an unconstrained fit reflects more than it receives."""

    def eval(self, wi, wo):
        wi, wo = np.asarray(wi), np.asarray(wo)
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        return np.repeat((up * 1.3 / np.pi)[:, None], 3, 1)


def test_albedo_penalty_keeps_the_fit_physical(monkeypatch):
    r = F.fit(Bright(), model="ward", lobes=1, **FAST)
    assert r.physical and r.albedo_max <= 1 + F.ALBEDO_TOL, (r.albedo_max, r.params)
    assert [c["verdict"] for c in r.check] == ["pass"] * 3
    # Without the penalty the same fit is not physical, and says so.
    monkeypatch.setattr(F, "_PENALTY_WEIGHT", 0.0)
    with pytest.warns(RuntimeWarning, match="not physical"):
        r = F.fit(Bright(), model="ward", lobes=1, **FAST)
    assert not r.physical and r.albedo_max > 1.1 and "albedo" in " ".join(r.warnings)


class Scaled:
    def __init__(self, s, add=0.0):
        self.b, self.s, self.add = gonio.load({"type": "diffuse", "reflectance": 0.5}), s, add

    def eval(self, wi, wo):
        return self.s * np.asarray(self.b.eval(wi, wo), np.float64) + self.add


@pytest.mark.parametrize("target,match", [
    (Scaled(-1.0), "negative luminance"),
    (Scaled(1.0, np.nan), "non-finite"),
    (Scaled(1000.0), "absurd"),
    (Scaled(0.0), "zero everywhere"),
])
def test_bad_targets_are_refused(target, match):
    with pytest.raises(ValueError, match=match):
        F.fit(target, model="diffuse", samples=500, validation=0)


@pytest.mark.parametrize("model,lobes,metric_name,free", [
    ("cook_torrance", 2, "rms", None),
    ("cook_torrance", 1, "log", ["eta", "k"]),
    ("ward", 1, "cbrt", None),
    ("roughconductor", 3, "rms", None),
])
def test_analytic_jacobian_matches_finite_differences(model, lobes, metric_name, free):
    target = gonio.load({"type": "roughconductor", "alpha": 0.3, "material": "Au"})
    fs = metric.validation_set(target, n=1500, seed=3)
    frees, _ = F.parameters(model, free=free, isotropic=True)
    space = F._Space(model, frees, {"distribution": "ggx"} if model == "roughconductor" else {}, lobes)
    decls = gonio.model(model)["params"]
    prob = F._Problem(space, gonio.load, fs, metric_name, decls, analytic=True, blend_registered=True)
    assert prob.analytic is not None
    z = np.random.default_rng(1).uniform(0.2, 0.8, space.n)
    ja = prob.jac(z)
    h = 1e-3                          # central differences of the float32 model: O(h²) + roundoff ~1e-7·f/h
    jf = np.stack([(prob.fun(z + h * e) - prob.fun(z - h * e)) / (2 * h) for e in np.eye(space.n)], 1)
    n = fs.target.size
    scale = np.abs(jf[:n]).max(0) + 1e-9
    err = np.abs(ja[:n] - jf[:n]).max(0) / scale
    assert err.max() < 1e-2, err
    corr = [np.corrcoef(ja[:n, j], jf[:n, j])[0, 1] for j in range(space.n) if scale[j] > 1e-6]
    assert min(corr) > 0.999, corr


def test_result_carries_validation_peak_ratios_and_record():
    r = F.fit(gonio.load({"type": "ward", "alpha": 0.1, "specular_reflectance": 0.3}), model="cook_torrance", **FAST)
    d = r.to_dict()
    for k in ("validation", "peak_ratio", "albedo_max", "physical", "check", "free", "not_fitted", "jacobian"):
        assert k in d
    assert set(r.peak_ratio) == {"0", "30", "60", "75"} and all(np.isfinite(list(r.peak_ratio.values())))
    assert r.validation_samples == 4000 and r.validation["rms"]["stderr"] > 0
    assert r.jacobian == "analytic"
    assert "int_ior" in r.free and "ext_ior" in r.not_fitted
    assert "dense" in repr(r)


def two_lobes():
    """A coat over a base: a narrow and a wide Ward lobe over a diffuse term (no single lobe fits it);
    a `Blend`, so it samples (the fit's pairs go where its energy is)."""
    base = gonio.load({"type": "ward", "alpha": 0.3, "diffuse_reflectance": [0.4, 0.3, 0.2], "specular_reflectance": 0.25})
    coat = gonio.load({"type": "ward", "alpha": 0.04, "diffuse_reflectance": 0.0, "specular_reflectance": 0.3})
    return F.Blend(base, coat, 0.4)


def test_two_specular_lobes_fit_a_coated_target():
    one = F.fit(two_lobes(), model="ward", lobes=2, **FAST)
    two = F.fit(two_lobes(), model="ward", lobes=3, samples=3000, validation=4000, starts=3)
    assert two.lobes == 3 and two.params["bsdf_0"]["type"] == "blendbsdf"
    assert two.validation["rms"]["value"] < 0.3 * one.validation["rms"]["value"], (one.validation, two.validation)
    alphas = sorted([two.params["bsdf_0"]["bsdf_0"]["alpha"], two.params["bsdf_0"]["bsdf_1"]["alpha"]])
    np.testing.assert_allclose(alphas, [0.04, 0.3], rtol=0.1)
    b = two.bsdf                                   # loadable and evaluable as one BSDF
    wi, wo = np.float32([[0.1, 0, 0.995]]), np.float32([[-0.1, 0, 0.995]])
    np.testing.assert_allclose(b.eval(wi, wo), two_lobes().eval(wi, wo), rtol=0.05)
