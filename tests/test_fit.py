"""Fitting: recovery of known parameters (also through MERL files), every
built-in fit on the real RGL materials against a Lambert-only fit, the
metrics, the result object and its report."""

import json
from pathlib import Path

import numpy as np
import pytest

import gonio
from gonio import measured
from gonio.fit import Blend, UserModel, builtin_fits, errors, free_parameters

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = SHARED / "data" / "measured"
RGL_FILES = sorted(DATA.glob("*.bsdf")) if DATA.is_dir() else []
needs_data = pytest.mark.skipif(not RGL_FILES, reason=f"RGL test materials not found in {DATA} (../shared absent)")
REGISTERED = {m["name"] for m in gonio.models()}


def needs(model):
    return pytest.mark.skipif(model not in REGISTERED, reason=f"model '{model}' is not registered (another branch)")


class PyPhong:
    """A user BSDF in Python: the modified Phong lobe ρs (n+2)/(2π) cosⁿα (no diffuse term)."""

    def __init__(self, d):
        self.ks = np.broadcast_to(np.asarray(d.get("specular_reflectance", 0.2), float), (3,))
        self.n = float(d.get("exponent", 10.0))

    def eval(self, wi, wo):
        wi, wo = np.asarray(wi, float), np.asarray(wo, float)
        r = np.stack([-wo[:, 0], -wo[:, 1], wo[:, 2]], -1)
        c = np.clip((wi * r).sum(-1), 0, 1)
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        return (up * (self.n + 2) / (2 * np.pi) * c**self.n)[:, None] * self.ks[None]


PHONG = UserModel("pyphong", [
    {"name": "specular_reflectance", "kind": "rgb", "default": [0.2] * 3, "ui_min": 0.0, "ui_max": 1.0},
    {"name": "exponent", "kind": "float", "default": 10.0, "ui_min": 1.0, "ui_max": 1000.0},
], PyPhong)


def test_metrics_closed_form():
    t = np.full((100, 3), 0.2)
    cos = np.linspace(0.2, 1.0, 100)
    e = errors(t + 0.1, t, cos)
    np.testing.assert_allclose(e["rms"], np.sqrt(np.mean((0.1 * cos) ** 2)))
    np.testing.assert_allclose(e["log"], np.sqrt(np.mean((np.log1p(0.3 * cos) - np.log1p(0.2 * cos)) ** 2)))
    np.testing.assert_allclose(e["cbrt"], np.sqrt(np.mean((np.cbrt(0.3 * cos) - np.cbrt(0.2 * cos)) ** 2)))
    assert errors(t, t, cos) == {"rms": 0.0, "log": 0.0, "cbrt": 0.0}


def test_free_parameters_follow_the_declarations():
    f = free_parameters("diffuse")
    assert [(x.name, x.size, x.lo, x.hi) for x in f] == [("reflectance", 3, 0.0, 1.0)]
    assert free_parameters("diffuse", fixed={"reflectance": 0.3}) == []
    with pytest.raises(ValueError, match="reflectance"):
        free_parameters("diffuse", fixed={"reflectence": 0.3})
    if "ward" in REGISTERED:
        names = [x.name for x in free_parameters("ward", isotropic=True)]
        assert "alpha" in names and "alpha_u" not in names
        assert {"alpha_u", "alpha_v"} <= {x.name for x in free_parameters("ward")}


@pytest.mark.parametrize("metric", ["rms", "log", "cbrt"])
def test_fit_recovers_diffuse(metric):
    rho = [0.2, 0.5, 0.7]
    r = gonio.fit(gonio.load({"type": "diffuse", "reflectance": rho}), model="diffuse", metric=metric, samples=1500, starts=2)
    assert r.lobes == 1 and r.success
    np.testing.assert_allclose(r.params["reflectance"], rho, rtol=1e-3)
    assert r.error[metric] < 1e-4
    np.testing.assert_allclose(gonio.load(r.params).eval([0, 0, 1], [0.6, 0, 0.8]), np.float32(rho) / np.pi, rtol=1e-3)


def test_round_trip_user_model_through_merl(tmp_path):
    truth = {"specular_reflectance": [0.5, 0.3, 0.15], "exponent": 40.0}
    p = tmp_path / "phong.binary"
    measured.write_merl(PyPhong(truth), p)      # a Python BSDF, tabulated on the MERL grid
    r = gonio.fit(p, model=PHONG, lobes=1, samples=4000, starts=3)
    assert r.success
    np.testing.assert_allclose(r.params["specular_reflectance"], truth["specular_reflectance"], rtol=0.02)
    np.testing.assert_allclose(r.params["exponent"], truth["exponent"], rtol=0.02)
    assert r.error["rms"] < 0.05 * r.lambert_error["rms"]


@needs("roughconductor")
def test_round_trip_roughconductor_through_merl(tmp_path):
    truth = {"type": "roughconductor", "alpha": 0.2, "specular_reflectance": [0.9, 0.6, 0.3]}
    p = tmp_path / "rc.binary"
    measured.write_merl(gonio.load(truth), p)
    # The truth's Fresnel is the default mirror (η = 0, k = 1: F = 1): with η, k free the tint and the
    # Fresnel trade off along a nearly flat valley, so the tint is identified only with the Fresnel fixed.
    r = gonio.fit(p, model="roughconductor", lobes=1, samples=4000, starts=3, fixed={"eta": [0.0] * 3, "k": [1.0] * 3})
    np.testing.assert_allclose(r.params["alpha"], truth["alpha"], rtol=0.02)
    np.testing.assert_allclose(r.params["specular_reflectance"], truth["specular_reflectance"], rtol=0.02)


@needs("ward")
def test_round_trip_ward_through_merl(tmp_path):
    truth = {"type": "ward", "alpha": 0.15, "diffuse_reflectance": [0.3, 0.2, 0.1], "specular_reflectance": [0.1, 0.15, 0.2]}
    p = tmp_path / "ward.binary"
    measured.write_merl(gonio.load(truth), p)
    r = gonio.fit(p, model="ward", lobes=1, samples=4000, starts=3)
    for k in ("alpha", "diffuse_reflectance", "specular_reflectance"):
        np.testing.assert_allclose(r.params[k], truth[k], rtol=0.02, err_msg=k)


@needs_data
@pytest.mark.parametrize("model", builtin_fits() or ["(none registered)"])
def test_builtin_fits_beat_lambert_on_rgl(model):
    if model not in REGISTERED:
        pytest.skip("no built-in glossy model is registered yet")
    for path in RGL_FILES:
        r = gonio.fit(path, model=model, samples=1200, starts=2, max_nfev=40)
        assert np.isfinite(r.error["rms"])
        assert r.error["rms"] < r.lambert_error["rms"], (path.name, r.error, r.lambert_error)
        b = r.bsdf                               # usable as a BSDF
        f = b.eval(np.float32([[0, 0, 1]]), np.float32([[0.5, 0, 0.866]]))
        assert np.all(np.isfinite(f))


@needs_data
def test_user_model_plus_lambert_on_rgl_beats_lambert():
    # Runs whatever branch is merged: a Python Phong lobe + Lambert on the glossy vinyl.
    r = gonio.fit(RGL_FILES[-1], model=PHONG, samples=1500, starts=2)
    assert r.lobes == 2 and r.params["type"] == "blendbsdf"
    assert r.error["rms"] < 0.7 * r.lambert_error["rms"]
    assert r.params["bsdf_0"]["type"] == "pyphong" and r.params["bsdf_1"]["type"] == "diffuse"


def test_two_lobe_result_is_a_blend_that_samples_correctly():
    target = gonio.load({"type": "diffuse", "reflectance": 0.4})
    r = gonio.fit(target, model="diffuse", lobes=2, samples=800, starts=1)
    b = r.bsdf
    w = r.params["weight"]
    wi, wo = np.float32([[0.3, 0.1, 0.95]]), np.float32([[0, 0, 1]])
    rho0 = np.float32(r.params["bsdf_0"]["reflectance"])
    rho1 = np.float32(r.params["bsdf_1"]["reflectance"])
    np.testing.assert_allclose(b.eval(wi, wo)[0], ((1 - w) * rho0 + w * rho1) / np.pi, rtol=1e-5)
    np.testing.assert_allclose(b.eval(wi, wo)[0], 0.4 / np.pi, rtol=1e-3)
    u = np.random.default_rng(0).random((1000, 3)).astype(np.float32)
    s = b.sample(np.repeat(wo, 1000, 0), u)
    assert s.valid.all()
    np.testing.assert_allclose(s.weight * s.pdf[:, None], b.eval(s.wi, np.repeat(wo, 1000, 0)) * s.wi[:, 2:3], rtol=1e-4)
    if "blendbsdf" in REGISTERED:
        np.testing.assert_allclose(gonio.load(r.params).eval(wi, wo), b.eval(wi, wo), rtol=1e-5)


def test_fixed_parameters_stay_fixed():
    target = PyPhong({"specular_reflectance": 0.3, "exponent": 25.0})
    r = gonio.fit(target, model=PHONG, lobes=1, fixed={"exponent": 25.0}, samples=1500, starts=1)
    assert r.params["exponent"] == 25.0
    np.testing.assert_allclose(r.params["specular_reflectance"], 0.3, rtol=1e-3)


def test_bad_arguments():
    with pytest.raises(ValueError, match="metric"):
        gonio.fit(gonio.load({"type": "diffuse"}), model="diffuse", metric="l2")
    with pytest.raises(ValueError, match="diffuse"):
        gonio.fit(gonio.load({"type": "diffuse"}), model="difuse")
    with pytest.raises(FileNotFoundError, match="nope.bsdf"):
        gonio.fit("nope.bsdf", model="diffuse")
    with pytest.raises(ValueError, match="no free parameters"):
        gonio.fit(gonio.load({"type": "diffuse"}), model="diffuse", fixed={"reflectance": 0.5})


def test_report_files(tmp_path):
    r = gonio.fit(gonio.load({"type": "diffuse", "reflectance": 0.6}), model=PHONG, samples=800, starts=1)
    out = r.save(tmp_path / "rep")
    d = json.loads(Path(out["json"]).read_text())
    assert d["model"] == "pyphong" and set(d["error"]) == {"rms", "log", "cbrt"}
    png = Path(out["png"]).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    html = Path(out["html"]).read_text()
    assert "data:image/png;base64" in html and "blendbsdf" in html
