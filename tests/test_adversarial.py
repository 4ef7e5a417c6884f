"""Adversarial inputs through the Python API, for every registered model:
no NaN or infinity out for any input, pdf ≥ 0, samples unit or explicitly invalid."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import gonio


def _loadable_models():
    out = []
    for m in gonio.models():
        if any(p["kind"] == "file" and p["default"] is None for p in m["params"]):
            continue
        d = {"type": m["name"]}
        for i in range(min(m["nested"], 2)):
            d[f"bsdf_{i}"] = {"type": "diffuse"}
        out.append(d)
    return out


MODELS = _loadable_models()
floats = st.floats(allow_nan=True, allow_infinity=True, width=32)


@pytest.mark.parametrize("d", MODELS, ids=lambda d: d["type"])
@settings(max_examples=12, deadline=None)
@given(wi=arrays(np.float32, (16, 3), elements=floats), wo=arrays(np.float32, (16, 3), elements=floats), u=arrays(np.float32, (16, 3), elements=floats))
def test_no_nan_for_any_input(d, wi, wo, u):
    b = gonio.load(d)
    f = b.eval(wi, wo)
    assert np.all(np.isfinite(f)) and np.all(f >= 0)
    p = b.pdf(wi, wo)
    assert np.all(np.isfinite(p)) and np.all(p >= 0)
    s = b.sample(wo, u)
    assert np.all(np.isfinite(s.wi)) and np.all(np.isfinite(s.weight)) and np.all(np.isfinite(s.pdf))
    ok = s.valid
    assert np.all(s.pdf[ok] > 0) and np.all(s.weight[ok] >= 0)
    np.testing.assert_allclose(np.linalg.norm(s.wi[ok], axis=-1), 1.0, atol=1e-3)
    assert np.all(s.pdf[~ok] == 0) and np.all(s.weight[~ok] == 0)


@pytest.mark.parametrize("d", MODELS, ids=lambda d: d["type"])
def test_horizon_and_pole(d):
    b = gonio.load(d)
    dirs = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 0], [1, 0, 1e-7], [1, 0, -1e-7], [1e-30, 0, 1]], dtype=np.float32)
    wi, wo = np.meshgrid(np.arange(len(dirs)), np.arange(len(dirs)))
    f = b.eval(dirs[wi.ravel()], dirs[wo.ravel()])
    assert np.all(np.isfinite(f)) and np.all(f >= 0)
    u = np.tile(np.array([[0, 0, 0], [0.5, 0.5, 0.5], [1, 1, 1]], dtype=np.float32), (len(dirs), 1))
    s = b.sample(np.repeat(dirs, 3, axis=0), u)
    assert np.all(np.isfinite(s.weight)) and np.all(np.isfinite(s.wi))
