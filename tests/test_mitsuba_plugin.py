"""gonio's BSDFs inside Mitsuba 3 (gonio.mitsuba, scalar_rgb).

- Through the plugin, gonio's `diffuse` and `roughconductor` agree with
  Mitsuba's own plugins of those names: eval (which includes the cosine in
  Mitsuba), pdf, and sample with the same uniforms. This checks the
  conversions (wi/wo swapped, the cosine, the weight, the lobe flags)
  against an independent implementation.
- A model Mitsuba lacks (ward) renders in Mitsuba, through the plugin, the
  image gonio's own renderer makes of the same scene, within noise.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import gonio
from conftest import mitsuba_scalar
from render_common import camera, compare, mitsuba_render, rgb


@pytest.fixture(scope="module")
def mi():
    mi = mitsuba_scalar()
    import gonio.mitsuba

    gonio.mitsuba.register()
    return mi


def _dirs(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.05
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("d", [{"type": "diffuse", "reflectance": 0.6},
                               {"type": "roughconductor", "alpha": 0.3, "material": "Au", "distribution": "ggx"}])
def test_plugin_agrees_with_mitsubas_own_plugin(mi, d, rng):
    ours = mi.load_dict({"type": "gonio", "model": json.dumps(d)})
    ref = mi.load_dict(d)
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    wos, wis = _dirs(rng, 60), _dirs(rng, 60)
    u = rng.random((60, 3))
    n_sampled = 0
    for wo, wi, uu in zip(wos, wis, u):
        si.wi = mi.Vector3f(*wo)
        w = mi.Vector3f(*wi)
        assert np.allclose(np.array(ours.eval(ctx, si, w)), np.array(ref.eval(ctx, si, w)), rtol=2e-4, atol=1e-6)
        assert ours.pdf(ctx, si, w) == pytest.approx(ref.pdf(ctx, si, w), rel=2e-4, abs=1e-6)
        (bs_a, wa), (bs_b, wb) = (b.sample(ctx, si, float(uu[0]), mi.Point2f(float(uu[1]), float(uu[2]))) for b in (ours, ref))
        assert np.allclose(np.array(wa), np.array(wb), rtol=2e-4, atol=1e-6)
        if np.any(np.array(wb) > 0):  # Mitsuba fills in a sample below the horizon, with weight 0; gonio none
            assert np.allclose(np.array(bs_a.wo), np.array(bs_b.wo), atol=2e-5)
            assert bs_a.pdf == pytest.approx(bs_b.pdf, rel=2e-4, abs=1e-6)
            assert int(bs_a.sampled_type) == int(bs_b.sampled_type)
            n_sampled += 1
    assert n_sampled > 30


def test_plugin_properties_and_errors(mi):
    b = mi.load_dict({"type": "gonio", "model": "oren_nayar", "sigma": 0.3})
    assert "oren_nayar" in str(b)
    with pytest.raises(Exception, match="unknown BSDF type 'wrad'"):
        mi.load_dict({"type": "gonio", "model": "wrad"})
    with pytest.raises(Exception, match="property 'model'"):
        mi.load_dict({"type": "gonio"})
    # textured models load (their textures inside the JSON); a missing bitmap is named
    with pytest.raises(Exception, match="no-such-texture.png"):
        mi.load_dict({"type": "gonio", "model": json.dumps({"type": "diffuse", "reflectance": {"type": "bitmap", "filename": "no-such-texture.png"}})})
    # a Mitsuba texture object has no gonio equivalent: the error says where textures go
    with pytest.raises(Exception, match="inside the gonio dictionary given as JSON in 'model'"):
        mi.load_dict({"type": "gonio", "model": "diffuse", "reflectance": {"type": "checkerboard"}})


def _scene(bsdf, spp):
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 3},
        "sensor": camera(w=24, h=24, spp=spp, origin=(0, -3.2, 1.0), target=(0, 0, 0)),
        "ball": {"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "bsdf": bsdf},
        "lamp": {"type": "point", "position": [2.0, -2.0, 3.0], "intensity": rgb(12.0)},
        "sky": {"type": "constant", "radiance": rgb(0.3, 0.35, 0.4)},
    }


def test_ward_renders_in_mitsuba_as_in_gonio(mi):
    model = {"type": "ward", "alpha_u": 0.15, "alpha_v": 0.4, "diffuse_reflectance": rgb(0.3, 0.2, 0.1)["value"]}
    spp = 16
    ours = gonio.render(_scene(model, spp), seed=0)
    ours2 = gonio.render(_scene(model, spp), seed=1)
    theirs = mitsuba_render(_scene({"type": "gonio", "model": json.dumps(model)}, spp), spp)
    err, noise, rel = compare(ours, theirs, ours2)
    assert ours.mean() > 0.05
    assert rel < 0.03, (rel, ours.mean(), theirs.mean())
    assert err < 1.5 * noise + 1e-3, (err, noise)
