"""The `subsurface` material in the path tracer: a furnace test against the closed form."""

import numpy as np
import pytest

import gonio
import gonio.bssrdf as ss

render = pytest.importorskip("gonio.render", reason="the renderer is not in this build")


def _slab(material, spp):
    return {"type": "scene", "integrator": {"type": "path", "max_depth": 6},
            "sensor": {"type": "perspective", "fov": 4, "to_world": render.look_at((0, 0, 50), (0, 0, 0), (0, 1, 0)),
                       "film": {"type": "hdrfilm", "width": 8, "height": 8}, "sampler": {"type": "independent", "sample_count": spp}},
            "slab": {"type": "rectangle", "to_world": np.diag([300, 300, 1, 1]).tolist(), "bsdf": {"type": "subsurface", "material": material}},
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1, 1, 1]}}}


@pytest.mark.parametrize("material", ["marble", "ketchup"])
def test_uniformly_lit_slab_matches_the_dipole_closed_form(material):
    """Under unit radiance from everywhere, a (practically) semi-infinite slab
    seen along its normal returns R(0) + F_t(0) R_d (1 − F̄): specular
    reflection plus the dipole's total diffuse reflectance through both
    Fresnel boundaries. Probe-ray exit sampling must reproduce it; tolerance
    4 standard errors of the pixel mean plus 1 %."""
    img = gonio.render(_slab(material, 256), seed=1)
    d = ss.Dipole.preset(material)
    r0 = float(np.atleast_1d(gonio.fresnel.dielectric(1.0, 1.3))[0])
    expect = r0 + d.albedo([1.0])[0]
    mean, se = img.mean(axis=(0, 1)), img.std(axis=(0, 1)) / 8
    assert np.all(np.abs(mean - expect) <= 4 * se + 0.01 * expect), (mean, expect, se)


def test_subsurface_declaration_and_errors():
    assert gonio.model("subsurface")["name"] == "subsurface"
    with pytest.raises(ValueError, match="material"):
        gonio.load({"type": "subsurface", "material": "marbel"})
    with pytest.raises(ValueError, match="not both"):
        gonio.load({"type": "subsurface", "sigma_a": 0.1, "mfp": 1.0})
    b = gonio.load({"type": "subsurface", "reflectance": [0.8, 0.5, 0.3], "mfp": 1.0})
    s = b.sample([[0, 0, 1]] * 2, [[0.0, 0.5, 0.5], [0.99, 0.5, 0.5]])
    assert s.is_delta.all() and s.pdf[0] == pytest.approx(float(np.atleast_1d(gonio.fresnel.dielectric(1.0, 1.3))[0]), rel=1e-5)
