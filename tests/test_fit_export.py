"""The exports of a fit (gonio/Mitsuba JSON, Mitsuba XML, glTF 2.0, OpenPBR),
read back: by gonio.load, by gonio's XML scene reader (a render of the snippet
against a render of the dictionary), by Mitsuba 3 itself, and the glTF BRDF
against closed forms and gonio's GGX roughconductor; plus gonio.load_fit and
the commands that take a saved fit."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import gonio
from gonio import fit_export as X
from gonio import metric
from gonio.cli import main
from gonio.geometry import spherical

GGX_NONE = {"type": "roughconductor", "distribution": "ggx", "alpha": 0.3, "material": "none"}
CASES = [
    {"type": "roughconductor", "distribution": "ggx", "alpha": 0.17, "eta": [0.2, 0.9, 1.1], "k": [3.9, 2.4, 2.2]},
    {"type": "principled", "base_color": [0.7, 0.2, 0.1], "roughness": 0.4, "metallic": 0.3, "specular": 0.6,
     "clearcoat": 0.8, "clearcoat_gloss": 0.5},
    {"type": "cook_torrance", "diffuse_reflectance": [0.3, 0.4, 0.5], "specular_reflectance": [0.2, 0.2, 0.3], "alpha": 0.2,
     "int_ior": 1.6},
    {"type": "ward", "diffuse_reflectance": [0.4, 0.3, 0.2], "specular_reflectance": [0.05, 0.06, 0.07], "alpha": 0.12},
    {"type": "blendbsdf", "weight": 0.4, "bsdf_0": {"type": "roughconductor", "alpha": 0.1, "material": "Au"},
     "bsdf_1": {"type": "diffuse", "reflectance": [0.2, 0.5, 0.3]}},
    {"type": "blendbsdf", "weight": 0.3, "bsdf_1": {"type": "diffuse", "reflectance": [0.5, 0.4, 0.1]},       # coat + base + Lambert
     "bsdf_0": {"type": "blendbsdf", "weight": 0.2, "bsdf_0": {"type": "roughconductor", "alpha": 0.3, "material": "Cu"},
                "bsdf_1": {"type": "roughconductor", "alpha": 0.02, "material": "none", "specular_reflectance": 0.05}}},
]


def pairs(n=400, seed=3):
    rng = np.random.default_rng(seed)
    ti, to = np.arccos(rng.uniform(0.1, 1, n)), np.arccos(rng.uniform(0.1, 1, n))
    return spherical(ti, rng.uniform(0, 2 * np.pi, n)), spherical(to, rng.uniform(0, 2 * np.pi, n))


# ----------------------------------------------------------------------------- Mitsuba XML

@pytest.mark.parametrize("d", CASES, ids=lambda d: d["type"])
def test_xml_text_round_trips(d):
    assert X.dict_from_xml(X.mitsuba_xml(d)) == json.loads(json.dumps(d))


def _scene_xml(bsdf_xml: str) -> str:
    return f"""<scene version="3.0.0">
  <integrator type="direct"/>
  <sensor type="perspective"><float name="fov" value="30"/>
    <transform name="to_world"><lookat origin="0, -4, 0.5" target="0, 0, 0" up="0, 0, 1"/></transform>
    <film type="hdrfilm"><integer name="width" value="12"/><integer name="height" value="12"/></film>
    <sampler type="independent"><integer name="sample_count" value="4"/></sampler></sensor>
  <shape type="sphere">{bsdf_xml}</shape>
  <emitter type="constant"><rgb name="radiance" value="1, 1, 1"/></emitter>
</scene>"""


def _scene_dict(bsdf: dict) -> dict:
    return {"type": "scene", "integrator": {"type": "direct"},
            "sensor": {"type": "perspective", "fov": 30, "to_world": gonio.render.look_at((0, -4, 0.5), (0, 0, 0), (0, 0, 1)),
                       "film": {"type": "hdrfilm", "width": 12, "height": 12},
                       "sampler": {"type": "independent", "sample_count": 4}},
            "ball": {"type": "sphere", "bsdf": bsdf},
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1, 1, 1]}}}


@pytest.mark.parametrize("d", [CASES[1], CASES[4]], ids=lambda d: d["type"])
def test_gonio_scene_reader_reads_the_xml_values(d, tmp_path):
    """gonio's Rust XML reader: the scene with the snippet renders exactly as the scene with the dictionary."""
    xml = tmp_path / "s.xml"
    xml.write_text(_scene_xml(X.mitsuba_xml(d, comment="gonio fit -- a test")))
    a = gonio.render(str(xml), seed=1)
    b = gonio.render(_scene_dict(d), seed=1)
    np.testing.assert_array_equal(a, b)
    other = json.loads(json.dumps(d).replace("0.4", "0.25"))     # a changed value must show
    assert not np.array_equal(gonio.render(_scene_dict(other), seed=1), a)


@pytest.mark.parametrize("d", [CASES[0], CASES[1], CASES[4], CASES[5]], ids=["roughconductor", "principled", "blend", "two-lobe"])
def test_mitsuba_loads_the_xml_and_json_and_agrees(d):
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    g = gonio.load(d)
    np.testing.assert_array_equal(gonio.load(X.mitsuba_dict(d)).eval(*pairs(40)), g.eval(*pairs(40)))
    wi, wo = pairs(40)
    ctx = mi.BSDFContext()
    for b in (mi.load_string(X.mitsuba_xml(d)), mi.load_dict(X.mitsuba_dict(d))):     # the XML and the JSON export
        for k in range(len(wi)):
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(*map(float, wo[k]))
            f = np.array(b.eval(ctx, si, mi.Vector3f(*map(float, wi[k])))) / wi[k, 2]
            np.testing.assert_allclose(f, g.eval(wi[k], wo[k]), rtol=2e-4, atol=1e-5)


# ----------------------------------------------------------------------------- glTF's BRDF

def _gltf(p: dict) -> X.GltfBSDF:
    return X.GltfBSDF({"pbrMetallicRoughness": {"baseColorFactor": p.get("base", [1, 1, 1]) + [1], "metallicFactor": p.get("metallic", 0.0),
                                                "roughnessFactor": p.get("roughness", 0.5)},
                       "extensions": {"KHR_materials_ior": {"ior": p.get("ior", 1.5)},
                                      "KHR_materials_specular": {"specularFactor": p.get("spec", 1.0), "specularColorFactor": p.get("color", [1, 1, 1])},
                                      "KHR_materials_clearcoat": {"clearcoatFactor": p.get("coat", 0.0), "clearcoatRoughnessFactor": p.get("coat_r", 0.0)}}})


def test_gltf_metal_is_gonio_ggx_roughconductor():
    """metallic 1, baseColor 1: glTF's GGX·separable Smith, against gonio's (Mitsuba's) GGX roughconductor with F = 1."""
    wi, wo = pairs()
    np.testing.assert_allclose(_gltf({"metallic": 1.0, "roughness": math.sqrt(0.3)}).eval(wi, wo),
                               gonio.load(GGX_NONE).eval(wi, wo), rtol=2e-4, atol=1e-6)


def test_gltf_dielectric_closed_forms():
    wi, wo = pairs()
    base = [0.6, 0.3, 0.1]
    np.testing.assert_allclose(_gltf({"base": base, "spec": 0.0}).eval(wi, wo), np.broadcast_to(np.array(base) / np.pi, (len(wi), 3)), rtol=1e-12)
    # ior 0: f0 = specularColor; Schlick with f90 = 1, times specularFactor, over a black base
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    s = ((1 - np.abs((wo * h).sum(1))) ** 5)[:, None]
    c = np.array([0.9, 0.5, 0.2])
    expect = 0.7 * (c + (1 - c) * s) * np.asarray(gonio.load(GGX_NONE).eval(wi, wo), np.float64)
    got = _gltf({"base": [0, 0, 0], "ior": 0.0, "spec": 0.7, "color": c.tolist(), "roughness": math.sqrt(0.3)}).eval(wi, wo)
    np.testing.assert_allclose(got, expect, rtol=2e-4, atol=1e-6)


def test_gltf_clearcoat_at_normal_incidence():
    """wi = wo = n: f = (1 − 0.04c)·ρ/π + 0.04c·D(n)·G/(4) with D(n) = 1/(πα²), G = 1."""
    n = np.array([[0.0, 0.0, 1.0]])
    a = 0.2 ** 2
    got = _gltf({"base": [0.5, 0.5, 0.5], "spec": 0.0, "coat": 0.6, "coat_r": 0.2}).eval(n, n)[0]
    expect = (1 - 0.04 * 0.6) * 0.5 / np.pi + 0.04 * 0.6 / (np.pi * a * a) / 4
    np.testing.assert_allclose(got, expect, rtol=1e-9)


@pytest.mark.parametrize("d", CASES, ids=lambda d: d["type"])
def test_gltf_document_is_structurally_valid(d):
    doc = X.gltf_document(d)
    assert X.gltf_problems(doc) == []
    m = doc["materials"][0]
    assert set(m["extensions"]) <= set(X.GLTF_EXTENSIONS) and m["extras"]["gonio"]["notes"]
    assert ("KHR_materials_clearcoat" in m["extensions"]) == (d.get("clearcoat", 0) > 0 or "weight" in d.get("bsdf_0", {}))


def test_gltf_validator_catches_bad_documents():
    doc = X.gltf_document(CASES[0])
    bad = json.loads(json.dumps(doc))
    bad["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"] = 1.5
    bad["extensionsUsed"] = []
    bad["materials"][0]["extensions"]["KHR_materials_ior"]["ior"] = 0.5
    probs = X.gltf_problems(bad)
    assert any("roughnessFactor" in p for p in probs) and any("extensionsUsed" in p for p in probs) and any("ior" in p for p in probs)


def test_mappings_of_known_values():
    doc = X.gltf_document(CASES[0])["materials"][0]
    f0 = gonio.fresnel.conductor(1.0, CASES[0]["eta"], CASES[0]["k"])
    np.testing.assert_allclose(doc["pbrMetallicRoughness"]["baseColorFactor"][:3], f0, rtol=1e-6)
    assert doc["pbrMetallicRoughness"]["metallicFactor"] == 1.0
    assert doc["pbrMetallicRoughness"]["roughnessFactor"] == pytest.approx(math.sqrt(0.17))
    p = X.gltf_document(CASES[1])["materials"][0]
    assert p["extensions"]["KHR_materials_ior"]["ior"] == pytest.approx(2 / (1 - math.sqrt(0.08 * 0.6)) - 1)
    assert p["extensions"]["KHR_materials_clearcoat"]["clearcoatFactor"] == pytest.approx(0.2)
    op = X.openpbr_parameters(CASES[3])
    f0 = ((op["specular_ior"] - 1) / (op["specular_ior"] + 1)) ** 2
    np.testing.assert_allclose(op["specular_weight"] * np.array(op["specular_color"]) * f0, CASES[3]["specular_reflectance"], rtol=1e-6)
    assert X.gltf_document({"type": "lafortune"}) is None and X.openpbr_parameters({"type": "lafortune"}) is None
    cc = X.gltf_document(CASES[5])["materials"][0]["extensions"]["KHR_materials_clearcoat"]
    # the coat: weight 0.2 of a 5 % mirror-like lobe inside 1 − 0.3 → 0.7·0.2·0.05/0.04, roughness √0.02
    assert cc["clearcoatFactor"] == pytest.approx(0.7 * 0.2 * 0.05 / 0.04) and cc["clearcoatRoughnessFactor"] == pytest.approx(math.sqrt(0.02))


# ----------------------------------------------------------------------------- export() on a fit, load_fit, the commands

@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    target = gonio.load({"type": "roughconductor", "distribution": "ggx", "alpha": 0.25, "material": "Cu"})
    r = gonio.fit(target, model="roughconductor", lobes=1, fixed={"distribution": "ggx"}, starts=1, samples=1500, progress=False)
    d = tmp_path_factory.mktemp("fit")
    return r, d, r.save(d, png=False, html=True)


def test_every_export_is_written_with_its_own_error(fitted):
    r, d, paths = fitted
    rep = json.loads((d / "report.json").read_text())
    by = {e["format"]: e for e in rep["exports"]}
    assert set(by) == set(X.FORMATS)
    for e in by.values():
        assert (d / "exports" / e["path"]).is_file() and set(e["error"]) == set(r.error)
    own = metric.dense_error(r.bsdf, r._target_obj)      # the fit's own dense error, computed apart
    assert by["json"]["error"]["rms"] == by["xml"]["error"]["rms"] == pytest.approx(own.value, rel=1e-9)
    assert by["json"]["stderr"]["rms"] == pytest.approx(own.stderr, rel=1e-9)
    assert rep["validation"]["rms"]["value"] == pytest.approx(own.value, rel=1e-9)   # the fit's own figure, same set
    # Schlick instead of the fit's Fresnel, and GGX kept: close to the fit, not equal
    assert by["gltf"]["error"]["rms"] == pytest.approx(own.value, abs=0.02) and by["gltf"]["error"]["rms"] != own.value
    assert gonio.load(json.loads((d / "exports" / by["json"]["path"]).read_text())).params == X.mitsuba_dict(r.params)
    assert "exports" in (d / "report.html").read_text()


def test_load_fit_and_its_errors(fitted, tmp_path):
    r, d, _ = fitted
    b = gonio.load_fit(d / "report.json")
    assert b.params == r.params
    (tmp_path / "results.json").write_text(json.dumps([r.to_dict(), {"target": "x", "model": "ward", "failed": "boom"}]))
    assert gonio.load_fit(tmp_path / "results.json", index=0).params == r.params
    with pytest.raises(ValueError, match="failed"):
        gonio.load_fit(tmp_path / "results.json", index=1)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="bad.json"):
        gonio.load_fit(tmp_path / "bad.json")
    with pytest.raises(FileNotFoundError, match="none.json"):
        gonio.load_fit(tmp_path / "none.json")


def test_plot_and_check_take_a_saved_fit(fitted, tmp_path, capsys):
    _, d, _ = fitted
    out = tmp_path / "lobe.png"
    assert main(["plot", "lobe", str(d / "report.json"), "-o", str(out)]) == 0 and out.stat().st_size > 5000
    assert main(["check", str(d / "report.json"), "--only", "finite,reciprocity", "--quick"]) == 0
    assert "roughconductor" in capsys.readouterr().out


def test_refit_moves_a_spoiled_export_back_within_its_ranges(fitted):
    """The re-fit of an export's own parameters: from a glTF / OpenPBR material spoiled away from the
    mapping (roughness × 1.6, base and coat changed), it returns to at most the mapped export's dense
    error, on pairs apart from the validation set, within the format's ranges."""
    import copy
    r, _, _ = fitted
    score = X.scorer(r)
    fs = metric.validation_set(r._target_obj, n=X.REFIT_PAIRS, seed=1)
    doc = X.gltf_document(r.params)
    mapped = score(X.GltfBSDF(doc["materials"][0]))["rms"].value
    bad = copy.deepcopy(doc)
    pm = bad["materials"][0]["pbrMetallicRoughness"]
    pm["roughnessFactor"] *= 1.6
    pm["baseColorFactor"] = [0.3, 0.9, 0.5, 1.0]
    spoiled = score(X.GltfBSDF(bad["materials"][0]))["rms"].value
    fixed = X.refit_gltf(bad, fs)
    m = fixed["materials"][0]
    got = score(X.GltfBSDF(m))["rms"].value
    assert spoiled > 2 * mapped and got <= 1.02 * mapped, (spoiled, mapped, got)
    assert not X.gltf_problems(fixed) and m["pbrMetallicRoughness"]["baseColorFactor"][3] == 1.0
    assert "re-fitted" in m["extras"]["gonio"]["notes"][-1]
    op = X.openpbr_parameters(r.params)
    mapped = score(X.openpbr_bsdf(op))["rms"].value
    op["specular_roughness"] = min(1.0, 1.6 * op["specular_roughness"])
    op["base_color"] = [0.3, 0.9, 0.5]
    got = score(X.openpbr_bsdf(X.refit_openpbr(op, fs)))["rms"].value
    assert got <= 1.02 * mapped, (mapped, got)
    assert all(0 <= v <= 1 for k in ("base_color", "specular_color") for v in op[k]) and 1 <= op["specular_ior"] <= 3
