"""The Python API: loading, shapes, dtypes, errors, declarations."""

import numpy as np
import pytest

import gonio
from gonio.geometry import spherical


def test_eval_shapes_and_dtypes():
    b = gonio.load({"type": "diffuse", "reflectance": [0.2, 0.4, 0.6]})
    wi = spherical(np.full((4, 5), 0.3), 0.0)
    wo = spherical(0.5, 1.0)  # broadcasts
    f = b.eval(wi, wo)
    assert f.shape == (4, 5, 3) and f.dtype == np.float32
    np.testing.assert_allclose(f[0, 0], np.array([0.2, 0.4, 0.6]) / np.pi, rtol=1e-6)
    assert b.pdf(wi, wo).shape == (4, 5)
    assert b.eval(wi.astype(np.float32), wo).dtype == np.float32
    single = b.eval([0, 0, 1], [0, 0, 1])
    assert single.shape == (3,)


def test_sample_record():
    b = gonio.load({"type": "diffuse"})
    rng = np.random.default_rng(0)
    s = b.sample(np.tile([0.0, 0.0, 1.0], (1000, 1)), rng.random((1000, 3)))
    assert s.wi.shape == (1000, 3) and s.weight.shape == (1000, 3) and s.pdf.shape == (1000,)
    assert np.all(s.valid) and not np.any(s.is_delta)
    assert np.all(s.lobe == gonio.Lobe.DIFFUSE_REFLECTION)
    np.testing.assert_allclose(s.weight, 0.5, rtol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(s.wi, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(s.pdf, s.wi[:, 2] / np.pi, rtol=1e-5)
    # Below the surface: no sample.
    s = b.sample([0, 0, -1], [0.5, 0.5, 0.5])
    assert not s.valid and s.pdf == 0


def test_delta_sample_marks_discrete_pdf():
    b = gonio.load({"type": "dielectric", "int_ior": "diamond"})
    s = b.sample(spherical(np.full(100, 0.5), 0.0), np.random.default_rng(1).random((100, 3)))
    assert np.all(s.is_delta)
    r = gonio.fresnel.dielectric(np.cos(0.5), gonio.materials.ior("diamond") / gonio.materials.ior("air"))
    refl = (s.lobe & gonio.Lobe.TRANSMISSION) == 0
    np.testing.assert_allclose(s.pdf[refl], r, rtol=1e-5)
    np.testing.assert_allclose(s.pdf[~refl], 1 - r, rtol=1e-5)
    assert np.all(b.eval(s.wi, spherical(0.5, 0.0)) == 0)
    assert np.all(s.eta[~refl] > 2.4) and np.all(s.eta[refl] == 1)


def test_bad_directions_give_zero_not_nan():
    b = gonio.load({"type": "diffuse"})
    wi = np.array([[0, 0, 0], [np.nan, 0, 1], [0, 0, np.inf], [0, 0, 2.0]], dtype=np.float64)
    f = b.eval(wi, [0, 0, 1])
    assert np.all(np.isfinite(f))
    assert np.all(f[:3] == 0)
    np.testing.assert_allclose(f[3], 0.5 / np.pi, rtol=1e-6)  # non-unit input is normalized


@pytest.mark.parametrize(
    "d, exc, words",
    [
        ({"type": "difuse"}, ValueError, ["difuse", "diffuse"]),
        ({"type": "diffuse", "reflectanse": 0.3}, ValueError, ["reflectanse", "reflectance"]),
        ({"type": "diffuse", "reflectance": 1.3}, ValueError, ["reflectance", "range"]),
        ({"type": "diffuse", "reflectance": float("nan")}, ValueError, ["reflectance", "finite"]),
        ({"type": "diffuse", "reflectance": "red"}, TypeError, ["reflectance"]),
        ({"type": "diffuse", "reflectance": [0.1, 0.2]}, TypeError, ["reflectance"]),
        ({"type": "dielectric", "int_ior": "watr"}, ValueError, ["int_ior", "water"]),
        ({"type": "conductor", "material": "Gold"}, ValueError, ["material"]),
        ({"type": "conductor", "material": "Au", "eta": 0.2}, ValueError, ["not both"]),
        ({"reflectance": 0.5}, ValueError, ["type"]),
    ],
)
def test_bad_dicts_raise_naming_the_parameter(d, exc, words):
    with pytest.raises(exc) as e:
        gonio.load(d)
    for w in words:
        assert w in str(e.value)


def test_bad_arrays_raise():
    b = gonio.load({"type": "diffuse"})
    with pytest.raises(ValueError, match="wi"):
        b.eval(np.zeros((4, 2)), [0, 0, 1])
    with pytest.raises(TypeError, match="wo"):
        b.eval([0, 0, 1], np.array(["a", "b", "c"]))
    with pytest.raises(ValueError, match="broadcast"):
        b.eval(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(TypeError):
        gonio.load(["diffuse"])


def test_repr_and_params_round_trip():
    d = {"type": "dielectric", "int_ior": "water", "ext_ior": 1.0}
    b = gonio.load(d)
    assert repr(b) == "BSDF(dielectric, int_ior='water', ext_ior=1)"
    assert gonio.load(b.params) == b
    assert b.flags == gonio.Lobe.DELTA_REFLECTION | gonio.Lobe.DELTA_TRANSMISSION


def test_models_declarations_drive_loading():
    names = [m["name"] for m in gonio.models()]
    assert {"diffuse", "conductor", "dielectric"} <= set(names)
    for m in gonio.models():
        assert m["summary"] and m["paper"]
        # Every model loads with its defaults alone...
        if not m["nested"] and not any(p["kind"] == "file" for p in m["params"]):
            gonio.load({"type": m["name"]})
        for p in m["params"]:
            assert p["doc"], (m["name"], p["name"])
            assert p["ui_min"] >= p["min"] and p["ui_max"] <= p["max"], (m["name"], p["name"])
    # ...and a value past a declared bound is refused, naming the parameter.
    decl = next(p for p in gonio.model("diffuse")["params"] if p["name"] == "reflectance")
    with pytest.raises(ValueError, match="reflectance"):
        gonio.load({"type": "diffuse", "reflectance": decl["max"] + 0.01})
    assert "reflectance" in gonio.describe("diffuse")


def test_plugins_of_an_unknown_kind_is_an_error():
    """A misspelt kind is refused with the core's suggestion, never answered with an empty list."""
    with pytest.raises(ValueError, match=r"^plugins: parameter 'kind': unknown plugin kind 'bsdff' \(did you mean 'bsdf'\?\)"):
        gonio.plugins("bsdff")
    with pytest.raises(ValueError, match="unknown plugin kind 3"):
        gonio.plugins(3)


def test_plugins_are_the_cores_catalogue():
    """One catalogue, in the core: its BSDF plugins are the models; a texture's
    declarations drive its errors (the core's "did you mean"); the explorer's
    file-free nested values come from it."""
    kinds = {p["kind"] for p in gonio.plugins()}
    assert {"bsdf", "texture", "shape", "emitter", "sensor", "film", "rfilter", "sampler", "integrator"} <= kinds
    assert [p["name"] for p in gonio.plugins("bsdf")] == [m["name"] for m in gonio.models()]
    checker = next(p for p in gonio.plugins("texture") if p["name"] == "checkerboard")
    assert [p["name"] for p in checker["params"]] == ["color0", "color1", "to_uv"]
    with pytest.raises(ValueError, match=r"^diffuse: parameter 'reflectance': checkerboard: unknown parameter 'colour0' \(did you mean 'color0' or 'color1'\?\)$"):
        gonio.load({"type": "diffuse", "reflectance": {"type": "checkerboard", "colour0": 0.5}})
    from gonio.explorer.files import _VALUE_TYPES

    assert "checkerboard" in _VALUE_TYPES and "bitmap" not in _VALUE_TYPES


def test_numpy_values_in_dicts():
    b = gonio.load({"type": "diffuse", "reflectance": np.array([0.1, 0.2, 0.3])})
    np.testing.assert_allclose(b.eval([0, 0, 1], [0, 0, 1]), np.array([0.1, 0.2, 0.3]) / np.pi, rtol=1e-6)
    b = gonio.load({"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.2, 0.1]}})
    assert b.eval([0, 0, 1], [0, 0, 1])[0] == pytest.approx(0.3 / np.pi, rel=1e-6)
    b = gonio.load({"type": "diffuse", "reflectance": np.float32(0.25)})
    assert b.eval([0, 0, 1], [0, 0, 1])[0] == pytest.approx(0.25 / np.pi, rel=1e-6)


def test_gil_released_batches_run_in_threads():
    import concurrent.futures as cf

    b = gonio.load({"type": "diffuse"})
    wi = spherical(np.random.default_rng(0).uniform(0, 1.5, 200_000), 0.0)
    with cf.ThreadPoolExecutor(4) as ex:
        outs = list(ex.map(lambda _: b.eval(wi, [0, 0, 1]), range(4)))
    for o in outs:
        np.testing.assert_array_equal(o, outs[0])
