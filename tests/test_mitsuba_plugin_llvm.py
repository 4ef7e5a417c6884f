"""gonio's Mitsuba plugin in a vectorized variant (llvm_ad_rgb, Debian's libllvm19,
which `make test` installs): the wavefront path, where Mitsuba hands the plugin
Dr.Jit arrays of whole wavefronts and gonio reads them in place (Fortran order).

- eval, pdf and sample of gonio's `diffuse` and `roughconductor` through the
  plugin agree lane by lane with Mitsuba's own plugins of those names, on one
  wavefront of directions and uniforms; so do a diffuse with a bitmap
  reflectance and a roughconductor with a bitmap α (Mitsuba's own `bitmap` of
  the same files), at random (u, v) per lane: the plugin passes `si.uv`;
- a sphere of a btf (a small table gonio writes) renders in Mitsuba through
  the plugin as in gonio's renderer, within noise;
- a sphere of a model Mitsuba lacks (ward), rendered by Mitsuba llvm_ad_rgb
  through the plugin (Dr.Jit's evaluated mode, which `register` sets), is the
  image gonio's renderer makes, within noise; in a symbolic loop the plugin
  refuses with a message instead of Dr.Jit's "remains dirty".
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import gonio
from render_common import blocks, compare, rgb, to_mitsuba
from test_mitsuba_plugin import _dirs, _scene

LIBLLVM = ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/llvm-19/lib/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")


@pytest.fixture(scope="module")
def mi():
    mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 is not installed (pip install mitsuba)")
    lib = next((p for p in LIBLLVM if os.path.exists(p)), None)
    if lib is None:
        pytest.skip("libLLVM 19 is missing (apt-get install libllvm19; make test does)")
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", lib)  # read when Dr.Jit starts its LLVM backend
    if "llvm_ad_rgb" not in mi.variants():
        pytest.skip("this Mitsuba build has no llvm_ad_rgb variant")
    try:
        mi.set_variant("llvm_ad_rgb")
    except Exception as e:  # pragma: no cover - depends on the machine
        pytest.skip(f"Mitsuba's llvm_ad_rgb cannot start here: {e}")
    import gonio.mitsuba

    gonio.mitsuba.register()
    yield mi
    mi.set_variant("scalar_rgb")  # what the other Mitsuba tests expect to find


def _vec(mi, a):
    return mi.Vector3f(a[:, 0], a[:, 1], a[:, 2])


def _wavefront(mi, rng, n):
    si = mi.SurfaceInteraction3f()
    si.wi = _vec(mi, _dirs(rng, n))
    si.n = mi.Normal3f(0, 0, 1)
    return si, _vec(mi, _dirs(rng, n))


@pytest.mark.parametrize("d", [{"type": "diffuse", "reflectance": 0.6},
                               {"type": "roughconductor", "alpha": 0.3, "material": "Au", "distribution": "ggx"}])
def test_wavefront_agrees_with_mitsubas_own_plugin(mi, d, rng):
    import gonio.mitsuba as gm

    n = 4096
    si, wo = _wavefront(mi, rng, n)
    # the plugin's view of a wavefront: the (3, N) array's transpose, read by gonio in place
    cols = gm._columns(si.wi)
    assert cols.shape == (n, 3) and cols.flags.f_contiguous
    _assert_lanes_agree(mi, mi.load_dict({"type": "gonio", "model": json.dumps(d)}), mi.load_dict(d), si, wo, rng)


def _assert_lanes_agree(mi, ours, ref, si, wo, rng):
    """eval, pdf and sample of two Mitsuba BSDFs, lane by lane on one wavefront."""
    n = np.array(si.wi).shape[1]
    ctx = mi.BSDFContext()
    f_a, f_b = np.array(ours.eval(ctx, si, wo)), np.array(ref.eval(ctx, si, wo))
    assert f_a.shape == (3, n) and np.abs(f_b).max() > 0
    np.testing.assert_allclose(f_a, f_b, rtol=2e-4, atol=1e-6)
    np.testing.assert_allclose(np.array(ours.pdf(ctx, si, wo)), np.array(ref.pdf(ctx, si, wo)), rtol=2e-4, atol=1e-6)
    u = rng.random((3, n)).astype(np.float32)
    s1, s2 = mi.Float(u[0]), mi.Point2f(u[1], u[2])
    (bs_a, w_a), (bs_b, w_b) = ours.sample(ctx, si, s1, s2), ref.sample(ctx, si, s1, s2)
    w_a, w_b = np.array(w_a), np.array(w_b)
    # the weights of rough lobes: Mitsuba's LLVM kernels and gonio's differ by float32 rounding, up to
    # 1e-3 relative in a handful of grazing lanes (8 of 12,288 seen), within 2e-4 in all but 0.5 %
    np.testing.assert_allclose(w_a, w_b, rtol=2e-3, atol=1e-6)
    assert np.mean(np.abs(w_a - w_b) <= 2e-4 * np.abs(w_b) + 1e-6) > 0.995
    # Mitsuba fills in a sample below the horizon, with weight 0; gonio none: compare the lanes with weight
    live = w_b.max(axis=0) > 0
    assert live.sum() > n // 2
    np.testing.assert_allclose(np.array(bs_a.wo)[:, live], np.array(bs_b.wo)[:, live], atol=2e-5)
    # a sampled direction's z near the horizon carries the cancellation of sqrt(1 - x² - y²):
    # both pdfs (cos θ/π for diffuse) then differ by ~2e-6 absolute (seen: 1.8e-6 at cos θ = 0.011)
    np.testing.assert_allclose(np.array(bs_a.pdf)[live], np.array(bs_b.pdf)[live], rtol=2e-4, atol=5e-6)
    # (Mitsuba's diffuse gives its one lobe type as a literal: one value for the whole wavefront)
    assert np.array_equal(*(np.broadcast_to(np.array(b.sampled_type), (n,))[live] for b in (bs_a, bs_b)))


@pytest.fixture(scope="module")
def textures(tmp_path_factory):
    """A colour PNG (sRGB-decoded by both) and a grey EXR α, small enough that texels show."""
    from gonio.render import write_image

    d = tmp_path_factory.mktemp("plugin_textures")
    g = np.random.default_rng(7)
    write_image(g.uniform(0.05, 0.95, (5, 7, 3)), d / "albedo.png")
    write_image(np.repeat(g.uniform(0.05, 0.6, (4, 6, 1)), 3, axis=2), d / "alpha.exr")
    return d


@pytest.mark.parametrize("which", ["bitmap diffuse", "roughconductor, bitmap alpha"])
def test_textured_wavefront_agrees_with_mitsubas_own_bitmap(mi, textures, which, rng):
    """The same dictionary is a gonio model (through the plugin) and a Mitsuba one."""
    d = {"bitmap diffuse": {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": str(textures / "albedo.png")}},
         "roughconductor, bitmap alpha": {"type": "roughconductor", "distribution": "ggx", "material": "Au",
                                          "alpha": {"type": "bitmap", "filename": str(textures / "alpha.exr")}}}[which]
    n = 4096
    ours, ref = mi.load_dict({"type": "gonio", "model": json.dumps(d)}), mi.load_dict(d)
    si, wo = _wavefront(mi, rng, n)
    uv = rng.uniform(-0.5, 1.5, (2, n)).astype(np.float32)  # the bitmaps repeat
    si.uv = mi.Point2f(uv[0], uv[1])
    _assert_lanes_agree(mi, ours, ref, si, wo, rng)
    # the lanes' uv matter: at one uv for all, Mitsuba's own values differ in most lanes
    ctx = mi.BSDFContext()
    f_uv = np.array(ref.eval(ctx, si, wo))
    si.uv = mi.Point2f(0.3, 0.6)
    assert np.mean(np.abs(np.array(ref.eval(ctx, si, wo)) - f_uv).max(axis=0) > 1e-4 * np.abs(f_uv).max()) > 0.5


def _btf_file(path):
    """A 4×4-texel btf, 4² × 4² bins: per texel a colour, per bin pair a glossy-ish factor."""
    import gonio.btf as btf
    import gonio.microsurface as ms

    g = np.random.default_rng(3)
    ni = no = 4
    albedo = g.uniform(0.1, 0.8, (4, 4, 1, 1, 3))
    ci, co = ms.grid_centers(ni), ms.grid_centers(no)
    half = ci[:, None, :] + co[None, :, :]
    half /= np.linalg.norm(half, axis=-1, keepdims=True)
    lobe = 1.0 + 2.0 * half[..., 2] ** 8  # brighter near the mirror configuration
    btf.write(path, btf.Table(4, 4, ni, no, albedo / np.pi * lobe[None, None, :, :, None], "test table"))
    return path


def test_btf_renders_in_mitsuba_llvm_as_in_gonio(mi, tmp_path):
    path = str(_btf_file(tmp_path / "tiles.gbtf"))
    spp = 16
    ours = gonio.render(_scene({"type": "btf", "filename": path}, spp), seed=0)
    ours2 = gonio.render(_scene({"type": "btf", "filename": path}, spp), seed=1)
    theirs = np.array(mi.render(mi.load_dict(to_mitsuba(_scene({"type": "gonio", "model": "btf", "filename": path}, spp))), spp=spp, seed=0))[..., :3]
    err, noise, rel = compare(ours, theirs, ours2)
    assert ours.mean() > 0.02
    # the tiles show: texels differ by far more than the noise
    assert blocks(ours).std(axis=(0, 1)).mean() > 3 * noise
    assert rel < 0.03, (rel, ours.mean(), theirs.mean())
    assert err < 1.5 * noise + 1e-3, (err, noise)


def test_ward_renders_in_mitsuba_llvm_as_in_gonio(mi):
    model = {"type": "ward", "alpha_u": 0.15, "alpha_v": 0.4, "diffuse_reflectance": rgb(0.3, 0.2, 0.1)["value"]}
    spp = 16
    ours = gonio.render(_scene(model, spp), seed=0)
    ours2 = gonio.render(_scene(model, spp), seed=1)
    theirs = np.array(mi.render(mi.load_dict(to_mitsuba(_scene({"type": "gonio", "model": json.dumps(model)}, spp))), spp=spp, seed=0))[..., :3]
    err, noise, rel = compare(ours, theirs, ours2)
    assert ours.mean() > 0.05
    assert rel < 0.03, (rel, ours.mean(), theirs.mean())
    assert err < 1.5 * noise + 1e-3, (err, noise)


def test_symbolic_mode_is_refused_by_name(mi):
    import drjit as dr

    b = mi.load_dict({"type": "gonio", "model": "diffuse"})
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(0, 0, 1)

    def body(i, acc):
        acc += b.eval(mi.BSDFContext(), si, mi.Vector3f(0, 0, 1)).x
        return i + 1, acc

    with pytest.raises(Exception) as e:
        dr.while_loop((mi.UInt32(0), mi.Float(0)), lambda i, acc: i < 2, body, mode="symbolic")
    chain, x = [], e.value
    while x is not None:  # Dr.Jit reports the loop's failure, caused by the plugin's error
        chain.append(str(x))
        x = x.__cause__ or x.__context__
    assert any("gonio Mitsuba plugin" in m and "symbolic Dr.Jit loop" in m for m in chain), chain


def test_a_scene_files_relative_btf_is_found_beside_it(mi, tmp_path, monkeypatch):
    """Mitsuba's file resolver knows the scene's folder: a relative `filename` resolves there."""
    _btf_file(tmp_path / "tiles.gbtf")
    (tmp_path / "bsdf.xml").write_text('<bsdf version="3.0.0" type="gonio"><string name="model" value="btf"/>'
                                       '<string name="filename" value="tiles.gbtf"/></bsdf>')
    monkeypatch.chdir(tmp_path.parent)  # not the scene's folder
    b = mi.load_file(str(tmp_path / "bsdf.xml"))
    assert str(tmp_path / "tiles.gbtf") in str(b)
