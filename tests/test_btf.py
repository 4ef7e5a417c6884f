"""BTFs from the virtual gonio-reflectometer: flat = base BRDF, the texel
average is the 'tabulated' BRDF, the .gbtf file format and its errors."""

import struct

import numpy as np
import pytest

import gonio
import gonio.btf as btf
import gonio.microsurface as ms


def _flat_btf(path, base, rays=64_000):
    btf.measure(ms.heightfield("flat", 32), base, path, ni=4, no=4, nu=2, nv=2, rays=rays, seed=3)
    return btf.read(path)


def test_flat_height_field_equals_its_base_brdf(tmp_path):
    """Per texel and bin the estimate is (count · 0.5)/(N_texel π/n²), binomial:
    4.5σ from the expected count N_texel/n² (N_texel = rays/4)."""
    rays = 64_000
    t = _flat_btf(tmp_path / "flat.gbtf", {"type": "diffuse", "reflectance": 0.5}, rays)
    assert t.data.shape == (2, 2, 16, 16, 3)
    expected_count = rays / 4 / 16
    sigma = np.sqrt(expected_count) / expected_count * 0.5 / np.pi  # relative binomial noise × f
    dev = np.abs(t.data - 0.5 / np.pi)
    assert np.all(dev <= 4.5 * sigma), dev.max() / sigma
    # Through the model: the btf BSDF at any uv, and its texel average.
    b = gonio.load({"type": "btf", "filename": str(tmp_path / "flat.gbtf")})
    wi, wo = ms.grid_centers(4), ms.grid_centers(4)[::-1]
    for uv in ([0.1, 0.2], [0.7, 0.9]):
        f = b.eval(wi, wo, np.broadcast_to(uv, (16, 2)))
        assert np.all(np.abs(f - 0.5 / np.pi) <= 4.5 * sigma)


def test_btf_carries_a_texture_of_the_base(tmp_path):
    """A checkerboard-textured diffuse base on a flat field: each texel is its square's colour."""
    base = {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": 0.2, "color1": 0.8}}
    t = _flat_btf(tmp_path / "check.gbtf", base)
    b = gonio.load({"type": "btf", "filename": str(tmp_path / "check.gbtf")})
    want = {}
    for tv in range(2):
        for tu in range(2):
            uv = np.array([(tu + 0.5) / 2, (tv + 0.5) / 2], dtype=np.float32)
            base_f = gonio.load(base).eval([[0, 0, 1]], [[0, 0, 1]], uv[None])[0, 0]
            want[(tv, tu)] = base_f
            assert np.mean(t.data[tv, tu]) == pytest.approx(base_f, rel=0.03)
    assert {round(float(v) * np.pi, 2) for v in want.values()} == {0.2, 0.8}


def test_texel_average_is_the_tabulated_brdf(tmp_path):
    h = ms.heightfield("bumps", 64, count=1, radius=0.35, amplitude=0.2)  # one embossed bump per tile
    path = tmp_path / "weave.gbtf"
    btf.measure(h, {"type": "diffuse", "reflectance": 0.8}, path, ni=4, no=4, nu=4, nv=4, rays=20_000)
    t = btf.read(path)
    assert t.meta["facet"]["type"] == "diffuse"
    avg = t.average()
    # Texels differ (the weave's meso-structure shows) beyond the noise of a flat field's texels.
    btf.measure(ms.heightfield("flat", 64), {"type": "diffuse", "reflectance": 0.8}, tmp_path / "flat.gbtf", ni=4, no=4, nu=4, nv=4, rays=20_000)
    flat = btf.read(tmp_path / "flat.gbtf")
    spread = lambda d: np.mean(np.var(d[..., 0], axis=(0, 1)))
    assert spread(t.data) > 2.5 * spread(flat.data)  # measured 4.2×, (spread(t.data), spread(flat.data))
    tab = gonio.load({"type": "tabulated", "filename": str(path), "symmetrize": False})
    c = ms.grid_centers(4)
    I, O = np.meshgrid(np.arange(16), np.arange(16), indexing="ij")
    f = tab.eval(c[I.ravel()], c[O.ravel()])
    np.testing.assert_allclose(f, avg[I.ravel(), O.ravel()], rtol=1e-4, atol=1e-6)
    sym = gonio.load({"type": "tabulated", "filename": str(path)})
    np.testing.assert_allclose(sym.eval(c[I.ravel()], c[O.ravel()]), 0.5 * (avg[I.ravel(), O.ravel()] + avg[O.ravel(), I.ravel()]), rtol=1e-4, atol=1e-6)
    # Meso-scale shadowing and interreflection only remove light from a 0.8 diffuse base.
    s = tab.sample(np.tile([0, 0, 1.0], (20000, 1)), np.random.default_rng(0).random((20000, 3)))
    assert 0.5 < np.mean(np.where(s.valid, s.weight[:, 0], 0)) < 0.8


def test_texel_average_passes_gonio_check(tmp_path):
    h = ms.heightfield("woven", 64, threads=4, amplitude=0.25)
    path = tmp_path / "weave.gbtf"
    btf.measure(h, {"type": "diffuse", "reflectance": 0.8}, path, ni=8, no=8, nu=2, nv=2, rays=40_000)
    # All seven checks; fewer samples than the defaults to stay fast (χ²: 3 × 250 000).
    rep = gonio.check(gonio.load({"type": "tabulated", "filename": str(path)}), samples=250_000, albedo_samples=1 << 14, furnace_samples=50_000, plots=False)
    assert rep.passed, rep.to_text()


def test_file_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    t = btf.Table(3, 2, 2, 3, rng.random((2, 3, 4, 9, 3)).astype(np.float32), '{"hello": "world"}')
    btf.write(tmp_path / "a.gbtf", t)
    back = btf.read(tmp_path / "a.gbtf")
    assert (back.nu, back.nv, back.ni, back.no) == (3, 2, 2, 3) and back.description == t.description
    np.testing.assert_array_equal(back.data, t.data)
    raw = (tmp_path / "a.gbtf").read_bytes()
    assert raw[:8] == b"GONIOBTF" and struct.unpack("<7I", raw[8:36]) == (1, 3, 2, 2, 3, 3, len(t.description))
    assert len(raw) == 36 + len(t.description) + 4 * t.data.size
    assert not list(tmp_path.glob(".*tmp*")), "no temporary file left behind"


def _corrupt(tmp_path, name, raw):
    p = tmp_path / name
    p.write_bytes(raw)
    return p


def test_corrupted_files_are_rejected_with_the_reason(tmp_path):
    t = btf.Table(1, 1, 2, 2, np.full((1, 1, 4, 4, 3), 0.1, np.float32), "")
    btf.write(tmp_path / "ok.gbtf", t)
    raw = (tmp_path / "ok.gbtf").read_bytes()
    cases = {
        "truncated.gbtf": (raw[:-5], "truncated"),
        "trailing.gbtf": (raw + b"xx", "trailing"),
        "magic.gbtf": (b"NOTABTF!" + raw[8:], "magic"),
        "short.gbtf": (raw[:20], "header"),
        "version.gbtf": (raw[:8] + struct.pack("<I", 9) + raw[12:], "version"),
        "huge.gbtf": (raw[:12] + struct.pack("<I", 4096) + raw[16:24] + struct.pack("<I", 256) + raw[28:], "needs"),
        "zero.gbtf": (raw[:12] + struct.pack("<I", 0) + raw[16:], "nu"),
        "channels.gbtf": (raw[:28] + struct.pack("<I", 4) + raw[32:], "channels"),
        "negative.gbtf": (raw[:-4] + struct.pack("<f", -1.0), "≥ 0"),
        "nan.gbtf": (raw[:-4] + struct.pack("<f", float("nan")), "finite"),
    }
    for name, (data, reason) in cases.items():
        p = _corrupt(tmp_path, name, data)
        with pytest.raises(ValueError, match=reason) as e:
            btf.read(p)
        assert name in str(e.value)
        with pytest.raises(ValueError, match=name):
            gonio.load({"type": "btf", "filename": str(p)})
    with pytest.raises(ValueError, match="missing.gbtf"):
        gonio.load({"type": "tabulated", "filename": str(tmp_path / "missing.gbtf")})
    with pytest.raises(ValueError, match="symmetrize"):
        btf.write(tmp_path / "uneq.gbtf", btf.Table(1, 1, 2, 3, np.zeros((1, 1, 4, 9, 3), np.float32), ""))
        gonio.load({"type": "tabulated", "filename": str(tmp_path / "uneq.gbtf")})


def test_btf_renders_as_a_texture(tmp_path):
    """A `btf` on a rectangle in the renderer: the texels of a checkerboard base show up where uv says."""
    base = {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": 0.1, "color1": 0.9}}
    btf.measure(ms.heightfield("flat", 32), base, tmp_path / "c.gbtf", ni=4, no=4, nu=2, nv=2, rays=16_000)
    scene = {"type": "scene", "integrator": {"type": "direct"},
             "sensor": {"type": "perspective", "fov": 30, "to_world": gonio.render.look_at((0, 0, 4), (0, 0, 0), (0, 1, 0)),
                        "film": {"type": "hdrfilm", "width": 32, "height": 32}, "sampler": {"type": "independent", "sample_count": 16}},
             "plane": {"type": "rectangle", "bsdf": {"type": "btf", "filename": str(tmp_path / "c.gbtf")}},
             "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1, 1, 1]}}}
    img = gonio.render(scene)[..., 0]
    q = [img[4:12, 4:12].mean(), img[4:12, 20:28].mean(), img[20:28, 4:12].mean(), img[20:28, 20:28].mean()]
    dark, bright = sorted(q)[:2], sorted(q)[2:]
    assert max(dark) < 0.2 and min(bright) > 0.7, q  # ≈ 0.1 and 0.9: radiance = albedo under unit sky
    assert abs(q[0] - q[3]) < 0.1 and abs(q[1] - q[2]) < 0.1, q  # diagonal quadrants alike: a checkerboard
