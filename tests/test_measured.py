"""Measured BRDFs: RGL tensor files against Mitsuba 3's `measured` plugin,
MERL read/write/interpolation, spectral conversion, and bad input."""

import zlib
import os
import struct
from pathlib import Path

import numpy as np
import pytest

import gonio
from gonio import measured
from gonio.geometry import from_half_diff

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = SHARED / "data" / "measured"
RGL_FILES = sorted(DATA.glob("*.bsdf")) if DATA.is_dir() else []
needs_data = pytest.mark.skipif(not RGL_FILES, reason=f"RGL test materials not found in {DATA} (../shared absent)")


def _dirs(rng, n):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2]) + 1e-3
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


# ---------------------------------------------------------------- RGL vs Mitsuba 3

@needs_data
@pytest.mark.parametrize("path", RGL_FILES, ids=lambda p: p.stem)
def test_rgl_agrees_with_mitsuba(path):
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    mb = mi.load_dict({"type": "measured", "filename": str(path)})
    gb = gonio.load({"type": "measured", "filename": str(path)})
    rng = np.random.default_rng(zlib.crc32(path.name.encode()) + int(os.environ.get("GONIO_TEST_SEED", "0")))  # str hash() is salted per process
    n = 150
    wi, wo, u = _dirs(rng, n), _dirs(rng, n), rng.random((n, 3)).astype(np.float32)
    ctx = mi.BSDFContext()
    f_mi, p_mi, s_wi, s_w, s_pdf = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    for k in range(n):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(wo[k])          # Mitsuba's si.wi is our wo
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        f_mi[k] = np.array(mb.eval(ctx, si, mi.Vector3f(wi[k]))) / wi[k, 2]   # Mitsuba's eval includes cos θi
        p_mi[k] = mb.pdf(ctx, si, mi.Vector3f(wi[k]))
        bs, w = mb.sample(ctx, si, float(u[k, 0]), mi.Point2f(float(u[k, 1]), float(u[k, 2])))
        s_wi[k], s_w[k], s_pdf[k] = np.array(bs.wo), np.array(w), bs.pdf
    f, p, s = gb.eval(wi, wo), gb.pdf(wi, wo), gb.sample(wo, u)
    assert f.max() > 0   # (out-of-gamut colours give small negative RGB, as in Mitsuba)
    np.testing.assert_allclose(f, f_mi, rtol=2e-3, atol=2e-4 * f_mi.max())
    np.testing.assert_allclose(p, p_mi, rtol=2e-3, atol=2e-4 * p_mi.max())
    mi_valid = s_w.sum(1) > 0
    np.testing.assert_array_equal(s.valid, mi_valid)
    ok = s.valid
    np.testing.assert_allclose(s.wi[ok], s_wi[ok], atol=2e-4)
    np.testing.assert_allclose(s.weight[ok], s_w[ok], rtol=2e-3, atol=2e-4 * s_w.max())
    np.testing.assert_allclose(s.pdf[ok], s_pdf[ok], rtol=2e-3)
    # The sampled pdf is the pdf of the sampled direction, and weight = f cos / pdf (up to the
    # f32 round trip wi -> u through the warps, which loses ~1 % at the sharpest peaks).
    # pdf at the sampled direction: f32 inversion of the warps near the sharpest
    # peaks can land in a neighbouring cell (Mitsuba's own measured plugin shows
    # the same, with pdf 0 at some of its samples), so require 98 % within 3 %.
    rel = np.abs(gb.pdf(s.wi[ok], wo[ok]) / s.pdf[ok] - 1)
    assert np.mean(rel < 3e-2) >= 0.98, np.sort(rel)[-5:]
    np.testing.assert_allclose(gb.eval(s.wi[ok], wo[ok]) * s.wi[ok, 2:3] / s.pdf[ok, None], s.weight[ok], rtol=3e-2, atol=1e-4)


@needs_data
def test_rgl_pdf_integrates_to_at_most_one():
    b = gonio.load({"type": "measured", "filename": str(RGL_FILES[0])})
    # Uniform-sphere Monte Carlo estimate of ∫ pdf dω over the upper hemisphere.
    rng = np.random.default_rng(3)
    wi = _dirs(rng, 200_000)
    for theta in (0.2, 0.8, 1.3):
        wo = np.array([np.sin(theta), 0, np.cos(theta)], np.float32)
        est = 2 * np.pi * b.pdf(wi, wo).mean()
        assert 0.85 < est < 1.02, (theta, est)


@needs_data
def test_spectral_file_converts_to_rgb(tmp_path):
    # A spectral copy of a real file whose spectra are flat (= the green channel) must evaluate to grey.
    t = measured.read_tensor(RGL_FILES[2])
    rgb = t.pop("rgb")
    wl = np.arange(360, 1001, 20, dtype=np.float32)
    t["wavelengths"] = wl
    t["spectra"] = np.ascontiguousarray(np.repeat(rgb[:, :, 1:2], wl.size, axis=2))
    p = tmp_path / "flat_spec.bsdf"
    measured.write_tensor(p, t)
    spec = gonio.load({"type": "measured", "filename": str(p)})
    orig = gonio.load({"type": "measured", "filename": str(RGL_FILES[2])})
    rng = np.random.default_rng(5)
    wi, wo = _dirs(rng, 500), _dirs(rng, 500)
    fs, fo = spec.eval(wi, wo), orig.eval(wi, wo)
    np.testing.assert_allclose(fs, np.repeat(fo[:, 1:2], 3, 1), rtol=1e-4, atol=1e-6)
    assert measured.info(p)["spectral"] is True


@needs_data
def test_info_describes_the_file():
    i = measured.info(RGL_FILES[2])
    assert i["kind"] == "rgl" and "paper" in i["description"].lower()
    assert {f["name"] for f in i["fields"]} >= {"ndf", "vndf", "sigma", "luminance", "rgb"}
    assert len(i["theta_i"]) == 8 and i["resolution"] == [32, 32]


# ---------------------------------------------------------------- MERL

class PyDiffuse:
    """A user BSDF (not a gonio one) for write_merl."""

    def __init__(self, rho):
        self.rho = np.asarray(rho, np.float64)

    def eval(self, wi, wo):
        up = (np.asarray(wi)[:, 2] > 0) & (np.asarray(wo)[:, 2] > 0)
        return up[:, None] * self.rho[None] / np.pi


def test_merl_round_trip_exact_on_grid(tmp_path):
    rho = [0.2, 0.4, 0.6]
    p = tmp_path / "d.binary"
    measured.write_merl(gonio.load({"type": "diffuse", "reflectance": rho}), p)
    assert p.stat().st_size == measured.MERL_BYTES
    t = measured.read_merl(p)
    wi, wo, ok = measured.merl_grid()
    assert np.all(t[~ok] == -1.0) and np.all(t[ok] >= 0)
    assert 0.4 < ok.mean() < 0.9
    np.testing.assert_allclose(t[ok], np.broadcast_to(np.float32(rho) / np.float32(np.pi), t[ok].shape), rtol=1e-6)
    # The raw file: planar float64 blocks scaled by 1500, 1500/1.15, 1500/1.66.
    raw = np.frombuffer(p.read_bytes(), dtype="<f8", offset=12).reshape(3, -1)
    assert struct.unpack("<3i", p.read_bytes()[:12]) == (90, 90, 180)
    node = np.flatnonzero(ok.ravel())[1234]
    np.testing.assert_allclose(raw[:, node], np.array(rho) / np.pi / np.array(measured.MERL_SCALE), rtol=1e-6)
    # A user (Python) BSDF exports to the same file.
    q = tmp_path / "py.binary"
    measured.write_merl(PyDiffuse(rho), q)
    np.testing.assert_allclose(measured.read_merl(q), t, rtol=1e-6)
    # Evaluating the `merl` model at the nodes gives the table.
    b = gonio.load({"type": "merl", "filename": str(p)})
    sel = np.flatnonzero(ok.ravel())[::37]
    np.testing.assert_allclose(b.eval(wi.reshape(-1, 3)[sel], wo.reshape(-1, 3)[sel]), t.reshape(-1, 3)[sel], rtol=1e-5)


def test_merl_interpolates_between_bins_and_is_reciprocal(tmp_path):
    wi, wo, ok = measured.merl_grid()
    ih, idd, ip = np.meshgrid(np.arange(90), np.arange(90), np.arange(180), indexing="ij")
    # Linear in the θh and θd node coordinates, and smooth and π-periodic in φd.
    val = 0.05 + 0.01 * ih + 0.002 * idd + 0.003 * np.cos(2 * np.pi * ip / 180)
    table = np.where(ok[..., None], np.stack([val, 2 * val, 3 * val], -1), -1.0)
    p = tmp_path / "lin.binary"
    measured.write_merl_table(table, p)
    b = gonio.load({"type": "merl", "filename": str(p)})
    rng = np.random.default_rng(2)
    n = 400
    xh, xd = rng.uniform(5, 80, n), rng.uniform(2, 40, n)
    xp = rng.uniform(0, 180, n)
    th, td, pd = (xh / 90) ** 2 * np.pi / 2, xd / 90 * np.pi / 2, xp / 180 * np.pi
    ph = rng.uniform(0, 2 * np.pi, n)   # any φh: the table is isotropic
    v, w2 = (np.asarray(x, np.float64) for x in from_half_diff(th, ph, td, pd))
    keep = (v[:, 2] > 0.05) & (w2[:, 2] > 0.05)
    f = b.eval(v[keep].astype(np.float32), w2[keep].astype(np.float32))
    # Expected: linear interpolation of the cosine term between its φd nodes, exact elsewhere.
    i0 = np.floor(xp[keep]).astype(int)
    t = xp[keep] - i0
    cosint = (1 - t) * np.cos(2 * np.pi * i0 / 180) + t * np.cos(2 * np.pi * (i0 + 1) / 180)
    expect = 0.05 + 0.01 * xh[keep] + 0.002 * xd[keep] + 0.003 * cosint
    np.testing.assert_allclose(f[:, 0], expect, rtol=2e-4)
    np.testing.assert_allclose(f[:, 2], 3 * expect, rtol=2e-4)
    # Nearest-bin lookup would be off by up to half a bin (0.005): interpolation is not that.
    nearest = 0.05 + 0.01 * np.floor(xh[keep])
    assert np.abs(f[:, 0] - nearest).max() > 3e-3
    # Reciprocity through φd folding.
    np.testing.assert_allclose(b.eval(w2[keep].astype(np.float32), v[keep].astype(np.float32)), f, rtol=1e-5)


def test_merl_skips_below_horizon_nodes(tmp_path):
    wi, wo, ok = measured.merl_grid()
    table = np.where(ok[..., None], 0.3, -1.0) * np.ones(3)
    p = tmp_path / "h.binary"
    measured.write_merl_table(table, p)
    b = gonio.load({"type": "merl", "filename": str(p)})
    # Near grazing, some interpolation nodes are below the horizon: they must not pull the value down.
    th = np.radians(np.array([84.0, 86.0, 88.0]))
    wi_ = np.stack([np.sin(th), 0 * th, np.cos(th)], -1).astype(np.float32)
    wo_ = np.stack([-np.sin(th), 0 * th, np.cos(th)], -1).astype(np.float32)
    np.testing.assert_allclose(b.eval(wi_, wo_), 0.3, rtol=1e-5)
    assert np.all(b.eval(wi_ * np.float32([1, 1, -1]), wo_) == 0)


# ---------------------------------------------------------------- bad input

def _expect(path, *words):
    with pytest.raises(ValueError) as e:
        gonio.load({"type": "measured" if str(path).endswith(".bsdf") else "merl", "filename": str(path)})
    msg = str(e.value)
    assert str(path) in msg, msg
    for w in words:
        assert w in msg.lower(), msg
    return msg


def _small_rgl(tmp_path):
    if RGL_FILES:
        return measured.read_tensor(RGL_FILES[2])
    pytest.skip(f"needs a real RGL file in {DATA}")


def test_rgl_bad_files(tmp_path):
    t = _small_rgl(tmp_path)
    good = tmp_path / "good.bsdf"
    measured.write_tensor(good, t)
    gonio.load({"type": "measured", "filename": str(good)})
    raw = good.read_bytes()
    # Truncated.
    p = tmp_path / "trunc.bsdf"
    p.write_bytes(raw[: len(raw) // 2])
    _expect(p, "truncated")
    p.write_bytes(raw[:10])
    _expect(p, "truncated")
    # Not a tensor file.
    p = tmp_path / "junk.bsdf"
    p.write_bytes(b"hello world, this is not a tensor" * 4)
    _expect(p, "not a tensor file")
    # A header claiming gigabytes: the vndf field's first dimension patched to 2^31.
    i = raw.index(b"vndf") + 4 + 2 + 1 + 8
    p = tmp_path / "huge.bsdf"
    p.write_bytes(raw[:i] + struct.pack("<Q", 1 << 31) + raw[i + 8:])
    msg = _expect(p, "vndf", "bytes")
    assert "truncated or corrupted" in msg
    # A field count claiming millions of fields.
    p = tmp_path / "count.bsdf"
    p.write_bytes(raw[:14] + struct.pack("<I", 10**8) + raw[18:])
    _expect(p, "fields")
    # NaN in the data.
    t2 = dict(t)
    rgb = t2["rgb"].copy()
    rgb[0, 3, 1, 5, 5] = np.nan
    t2["rgb"] = rgb
    p = tmp_path / "nan.bsdf"
    measured.write_tensor(p, t2)
    _expect(p, "rgb", "non-finite")
    # Dimensions that do not fit together.
    t3 = dict(t)
    t3["luminance"] = np.ascontiguousarray(t["luminance"][:, :, :16, :16])
    p = tmp_path / "dims.bsdf"
    measured.write_tensor(p, t3)
    _expect(p, "rgb", "shape")
    # A missing field.
    t4 = {k: v for k, v in t.items() if k != "sigma"}
    p = tmp_path / "missing.bsdf"
    measured.write_tensor(p, t4)
    _expect(p, "sigma", "missing")


def test_merl_bad_files(tmp_path):
    head = struct.pack("<3i", 90, 90, 180)
    p = tmp_path / "trunc.binary"
    p.write_bytes(head + b"\0" * 1000)
    _expect(p, "truncated", "34992012")
    p = tmp_path / "huge.binary"
    p.write_bytes(struct.pack("<3i", 100000, 100000, 100000) + b"\0" * 64)
    _expect(p, "dimensions")
    p = tmp_path / "neg.binary"
    p.write_bytes(struct.pack("<3i", -90, 90, 180) + b"\0" * 64)
    _expect(p, "dimensions")
    p = tmp_path / "tiny.binary"
    p.write_bytes(b"\1\2")
    _expect(p, "truncated")
    # NaN in the data.
    p = tmp_path / "nan.binary"
    data = np.zeros(3 * 1458000)
    data[1458000 + 777] = np.nan
    p.write_bytes(head + data.astype("<f8").tobytes())
    msg = _expect(p, "non-finite")
    assert "channel G" in msg
    # Missing file.
    with pytest.raises(ValueError, match="cannot read"):
        gonio.load({"type": "merl", "filename": str(tmp_path / "nope.binary")})
    # write_merl refuses a table of the wrong shape and leaves no file behind.
    with pytest.raises(ValueError, match="shape"):
        measured.write_merl_table(np.zeros((90, 90, 3)), tmp_path / "bad.binary")
    assert not (tmp_path / "bad.binary").exists()
