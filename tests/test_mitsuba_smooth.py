"""diffuse, conductor and dielectric agree with Mitsuba 3 (scalar_rgb) to single precision.

Mapping: Mitsuba's si.wi is our wo; Mitsuba's sampled bs.wo is our wi; Mitsuba's
eval includes |cos θ| of its wo (our wi); u = (sample1, sample2.x, sample2.y).
"""

import numpy as np
import pytest

import gonio
from conftest import mitsuba_scalar

N = 400


def _mitsuba_run(mi, d, wo, u, wi_eval):
    b = mi.load_dict(d)
    ctx = mi.BSDFContext()
    out = {"wi": [], "weight": [], "pdf": [], "eta": [], "f": [], "p": []}
    for k in range(len(wo)):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*map(float, wo[k]))
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        si.n = mi.Normal3f(0, 0, 1)
        bs, w = b.sample(ctx, si, float(u[k, 0]), mi.Point2f(float(u[k, 1]), float(u[k, 2])))
        out["wi"].append(list(bs.wo))
        out["weight"].append(list(w))
        out["pdf"].append(bs.pdf)
        out["eta"].append(bs.eta)
        wv = mi.Vector3f(*map(float, wi_eval[k]))
        f = b.eval(ctx, si, wv)
        c = abs(float(wi_eval[k][2]))
        out["f"].append([x / c if c > 0 else 0.0 for x in f])
        out["p"].append(b.pdf(ctx, si, wv))
    return {k: np.array(v, dtype=np.float64) for k, v in out.items()}


def _random_dirs(rng, n, lower=False):
    w = rng.normal(size=(n, 3))
    if not lower:
        w[:, 2] = np.abs(w[:, 2])
    w[: n // 10, 2] *= 1e-3  # grazing
    return (w / np.linalg.norm(w, axis=1, keepdims=True)).astype(np.float32)


CASES = [
    {"type": "diffuse"},
    {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.1, 0.6, 0.9]}},
    {"type": "conductor"},
    {"type": "conductor", "material": "Au"},
    {"type": "conductor", "material": "Cr"},
    {"type": "conductor", "eta": {"type": "rgb", "value": [0.2, 0.9, 1.1]}, "k": {"type": "rgb", "value": [3.9, 2.4, 2.1]}},
    {"type": "conductor", "material": "Ag", "specular_reflectance": {"type": "rgb", "value": [0.9, 0.5, 0.2]}},
    {"type": "dielectric"},
    {"type": "dielectric", "int_ior": "water", "ext_ior": 1.0},
    {"type": "dielectric", "int_ior": 2.419, "ext_ior": "air"},
]


@pytest.mark.parametrize("d", CASES, ids=lambda d: "-".join(str(v) if not isinstance(v, dict) else "rgb" for v in d.values()))
def test_agrees_with_mitsuba(d, rng):
    mi = mitsuba_scalar()
    lower = d["type"] == "dielectric"
    wo = _random_dirs(rng, N, lower=lower)
    wi_eval = _random_dirs(rng, N)
    u = rng.random((N, 3)).astype(np.float32)
    m = _mitsuba_run(mi, d, wo, u, wi_eval)

    # gonio's dict for conductor 'material' etc. is the same dict.
    b = gonio.load(d)
    s = b.sample(wo, u)
    ok = m["pdf"] > 0
    np.testing.assert_array_equal(s.valid, ok)
    np.testing.assert_allclose(s.wi[ok], m["wi"][ok], atol=2e-6)
    np.testing.assert_allclose(s.weight[ok], m["weight"][ok], rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(s.pdf[ok], m["pdf"][ok], rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(s.eta[ok], m["eta"][ok], rtol=1e-6)
    np.testing.assert_allclose(b.eval(wi_eval, wo), m["f"], rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(b.pdf(wi_eval, wo), m["p"], rtol=2e-5, atol=1e-6)
