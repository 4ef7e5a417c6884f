"""Per-pair surface coordinates in the Python API: `BSDF.eval(wi, wo, uv)`,
`pdf(wi, wo, uv)` and `sample(wo, u, uv)`.

- A checkerboard-textured diffuse gives, pair by pair, albedo/π of the square
  its uv falls in (the closed form), its pdf cos θi/π, and sample weights the
  albedo; uv in row or Fortran order gives the same bits.
- A uniform model ignores uv; bad uv is refused with an error naming 'uv'.
"""

from __future__ import annotations

import numpy as np
import pytest

import gonio

CHECKER = {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": 0.2, "color1": 0.7}}


def _hemisphere(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.05
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


def _albedo(uv):
    """Mitsuba's checkerboard: color1 where exactly one of u, v (mod 1) is below 1/2."""
    m = np.mod(uv, 1.0) < 0.5
    return np.where(m[:, 0] ^ m[:, 1], 0.7, 0.2)


def test_textured_diffuse_at_each_pairs_uv_is_its_squares_albedo(rng):
    b = gonio.load(CHECKER)
    assert b.spatially_varying and not gonio.load({"type": "diffuse"}).spatially_varying
    n = 10_000  # above the core's parallel threshold
    wi, wo = _hemisphere(rng, n), _hemisphere(rng, n)
    # away from the squares' edges, where f32 rounding of uv could fall either side
    uv = (rng.integers(-4, 8, size=(n, 2)) * 0.25 + 0.05 + 0.15 * rng.random((n, 2))).astype(np.float32)
    rho = _albedo(uv.astype(np.float64))
    assert 0.3 < np.mean(rho == 0.7) < 0.7
    f = b.eval(wi, wo, uv)
    np.testing.assert_allclose(f, np.repeat(rho[:, None] / np.pi, 3, axis=1), rtol=1e-6)
    np.testing.assert_allclose(b.pdf(wi, wo, uv), wi[:, 2] / np.pi, rtol=1e-5)
    s = b.sample(wo, rng.random((n, 3)), uv)
    assert s.valid.all()
    np.testing.assert_allclose(s.weight, np.repeat(rho[:, None], 3, axis=1), rtol=1e-5)
    # Fortran order (the transpose of a (2, N) array, as Mitsuba's si.uv) is read in place: same bits
    uv_f = np.asfortranarray(uv)
    assert uv_f.flags.f_contiguous and not uv_f.flags.c_contiguous
    assert np.array_equal(b.eval(wi, wo, uv_f), f)
    # without uv every pair is at (0, 0): the first square's colour
    np.testing.assert_allclose(b.eval(wi, wo), 0.2 / np.pi, rtol=1e-6)
    # broadcasting: one direction pair at many uv
    g = b.eval(wi[0], wo[0], uv[:5])
    assert g.shape == (5, 3)
    np.testing.assert_allclose(g[:, 0], rho[:5] / np.pi, rtol=1e-6)


def test_a_uniform_model_ignores_uv(rng):
    b = gonio.load({"type": "roughconductor", "alpha": 0.2, "material": "Cu"})
    wi, wo = _hemisphere(rng, 300), _hemisphere(rng, 300)
    uv = rng.random((300, 2)).astype(np.float32)
    assert np.array_equal(b.eval(wi, wo, uv), b.eval(wi, wo))
    assert np.array_equal(b.pdf(wi, wo, uv), b.pdf(wi, wo))
    u = rng.random((300, 3)).astype(np.float32)
    assert np.array_equal(b.sample(wo, u, uv).wi, b.sample(wo, u).wi)


@pytest.mark.parametrize("uv, err, match", [
    (np.zeros((7, 2)), ValueError, r"and 'uv' of shape \(7, 2\) do not broadcast"),
    (np.zeros((8, 3)), ValueError, r"'uv' must have shape \(\.\.\., 2\)"),
    (np.array([["a", "b"]] * 8), TypeError, "'uv' must be a float32"),
    (np.where(np.arange(16).reshape(8, 2) == 9, np.nan, 0.5), ValueError, r"'uv' must be finite: row 4 is \(0\.5, NaN\)"),
])
def test_bad_uv_is_refused_by_name(uv, err, match):
    b = gonio.load(CHECKER)
    wi = np.tile([0.0, 0.0, 1.0], (8, 1)).astype(np.float32)
    for call in (lambda: b.eval(wi, wi, uv), lambda: b.pdf(wi, wi, uv), lambda: b.sample(wi, wi * 0.5, uv)):
        with pytest.raises(err, match=match):
            call()


def test_the_core_checks_uvs_rows_against_the_directions():
    b = gonio.load(CHECKER)
    wi = np.tile(np.float32([0, 0, 1]), (8, 1))
    with pytest.raises(ValueError, match=r"'uv' must have shape \(N, 2\), one \(u, v\) per direction \(N = 8\), got shape \(7, 2\)"):
        b._core.eval(wi, wi, False, np.zeros((7, 2), np.float32))
