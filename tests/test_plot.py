"""gonio.plot: every picture for every built-in model and a user's Python BSDF,
at the requested size, not blank; the measurements behind the pictures
against closed forms; saving, notebooks and the CLI."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

import gonio
import gonio.plot as gp
from gonio import _albedo_est, _plotbase as pb


class UserPhong:
    """A user's BSDF in the protocol: modified Phong, cosine-hemisphere sampling, coloured."""

    def __init__(self, kd=0.3, ks=0.5, n=20.0):
        self.kd, self.ks, self.n = kd, ks, n

    def eval(self, wi, wo):
        r = wo * np.array([-1, -1, 1])
        c = np.clip(np.sum(wi * r, -1), 0, 1) ** self.n
        f = self.kd / np.pi + self.ks * (self.n + 2) / (2 * np.pi) * c
        f = np.where((wi[:, 2] > 0) & (wo[:, 2] > 0), f, 0)
        return f[:, None] * np.array([1.0, 0.7, 0.4])

    def pdf(self, wi, wo):
        return np.clip(wi[:, 2], 0, None) / np.pi

    def sample(self, wo, u):
        r, ph = np.sqrt(u[:, 1]), 2 * np.pi * u[:, 2]
        wi = np.stack([r * np.cos(ph), r * np.sin(ph), np.sqrt(1 - u[:, 1])], -1)
        pdf = self.pdf(wi, wo)
        return SimpleNamespace(wi=wi, weight=self.eval(wi, wo) * (wi[:, 2] / np.maximum(pdf, 1e-12))[:, None], pdf=pdf)


def _model_dict(m):
    """A loadable dictionary for a declared model, or None (with the reason) when it needs data files."""
    d = {"type": m["name"]}
    if m["nested"]:
        for key in ("bsdf", "bsdf_0"):
            try:
                dd = dict(d, **({"bsdf": {"type": "diffuse"}} if key == "bsdf" else
                                {f"bsdf_{k}": {"type": "diffuse"} for k in range(m["nested"])}))
                gonio.load(dd)
                return dd, None
            except (ValueError, TypeError):
                continue
        return None, f"{m['name']}: could not build a nested dictionary for it"
    try:
        gonio.load(d)
    except (ValueError, TypeError, OSError) as e:
        return None, f"{m['name']} does not load without parameters (needs data): {e}"
    return d, None


MODELS = [m["name"] for m in gonio.models()] + ["user"]
SIZE = (240, 180)
FAST = {
    "lobe": dict(n=121, thetas=(0, 45)),
    "lobe3d": dict(n=12),
    "slice": dict(n=16),
    "albedo": dict(n=3),
    "fresnel": dict(measured=4),
    "appearance": dict(res=16, spp=2),
}


def _bsdf(name):
    if name == "user":
        return UserPhong()
    d, why = _model_dict(gonio.model(name))
    if d is None:
        pytest.skip(why)
    return d


def _png(fig):
    img = np.asarray(Image.open(io.BytesIO(gp.png_bytes(fig))).convert("RGB"))
    gp.close(fig)
    return img


@pytest.mark.parametrize("kind", list(FAST))
@pytest.mark.parametrize("name", MODELS)
def test_every_picture_for_every_model(kind, name):
    b = _bsdf(name)
    fig = getattr(gp, kind)(b, size=SIZE, **FAST[kind])
    img = _png(fig)
    assert img.shape[:2] == (SIZE[1], SIZE[0]), f"{kind}({name}) is {img.shape[1]}×{img.shape[0]}, asked {SIZE}"
    assert np.ptp(img.reshape(-1, 3), axis=0).max() > 0, f"{kind}({name}) is a blank picture"
    # more than the axes: a fair number of distinct colours
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20


def test_overlay_has_a_legend_per_bsdf_and_rgb_log_modes():
    bs = [{"type": "diffuse", "reflectance": 0.3}, {"type": "conductor", "material": "Au"}, UserPhong()]
    fig = gp.lobe(bs, mode="rgb", scale="log", size=(600, 240), n=121)
    labels = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert labels == ["diffuse, reflectance=0.3", "conductor, material='Au'", "UserPhong"]
    gp.close(fig)
    fig = gp.albedo(bs, mode="rgb", scale="log", size=(500, 300), n=3)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "UserPhong" in labels and "diffuse, reflectance=0.3" in labels
    gp.close(fig)


def test_lobe_radius_is_f_over_wi():
    """The lobe curve's radius is f(wi, wo) at the angle of wi (linear scale)."""
    fig = gp.lobe({"type": "diffuse", "reflectance": 0.5}, thetas=[30], size=(300, 300), n=181)
    line = fig.axes[0].get_lines()[0]
    ang, r = line.get_data()
    inside = np.abs(ang) < np.pi / 2 - 1e-6
    assert np.allclose(r[inside], 0.5 / np.pi, rtol=1e-6)
    gp.close(fig)


def test_delta_lobes_carry_fresnel():
    au = gonio.load({"type": "conductor", "material": "Au"})
    (d, s), = pb.delta_lobes(au, np.array([0.0, 0.0, 1.0]))
    assert np.allclose(d, [0, 0, 1], atol=1e-6)
    assert np.allclose(s, gonio.materials.metal_f0("Au"), atol=1e-5)
    water = gonio.load({"type": "dielectric", "int_ior": "water"})
    t = np.radians(60)
    lobes = pb.delta_lobes(water, np.array([-np.sin(t), 0, np.cos(t)]), n=1000)
    assert len(lobes) == 2
    R = gonio.fresnel.dielectric(np.cos(t), gonio.materials.ior("water") / gonio.materials.ior("air"))
    refl = [s for d, s in lobes if d[2] > 0][0]
    trans = [s for d, s in lobes if d[2] < 0][0]
    # n stratified lobe choices: the shares are R and T to within 1/n
    assert abs(refl[1] - R) < 2e-3 and abs(trans[1] - (1 - R)) < 2e-3


def test_albedo_estimator_closed_forms():
    wo = gonio.geometry.spherical(np.radians(40), 0.3)
    r, t = _albedo_est.estimate(gonio.load({"type": "diffuse", "reflectance": [0.2, 0.5, 0.8]}), wo)
    assert np.allclose(r, [0.2, 0.5, 0.8], atol=1e-3) and np.allclose(t, 0, atol=1e-9)
    eta = gonio.materials.ior("bk7") / gonio.materials.ior("air")
    for th in (0, 45, 80):
        wo = gonio.geometry.spherical(np.radians(th), 0.0)
        r, t = _albedo_est.estimate(gonio.load({"type": "dielectric"}), wo)
        R = gonio.fresnel.dielectric(np.cos(np.radians(th)), eta)
        assert abs(r[1] - R) < 2e-3 and abs(r[1] + t[1] - 1) < 1e-5
    # a sharp user lobe (quadrature does not converge; sampling takes over): modified Phong's closed form at normal
    # incidence: ρ = kd + ks·(n+2)/(n+1)·... integrate cos^n(θ)·cos(θ) exactly: 2π/(n+2) → ρs term = ks
    u = UserPhong(kd=0.3, ks=0.5, n=200.0)
    r, _ = _albedo_est.estimate(u if isinstance(u, pb.UserBSDF) else pb.UserBSDF(u), np.array([0, 0, 1.0]), n_samples=1 << 16)
    assert abs(r[0] - 0.8) < 0.02


def test_fresnel_marks_brewster_and_critical():
    data = {}
    fig = gp.fresnel(["water", "Au", {"type": "dielectric", "int_ior": "diamond"}], size=(900, 500), data=data)
    gp.close(fig)
    water = gonio.materials.ior("water")
    assert data[("water", "out")]["Brewster"] == pytest.approx(np.degrees(np.arctan(water)), abs=1e-9)
    assert data[("water", "in")]["critical"] == pytest.approx(np.degrees(np.arcsin(1 / water)), abs=1e-9)
    assert "critical" not in data[("water", "out")]
    assert data[("water", "out")]["R0"] == pytest.approx(((water - 1) / (water + 1)) ** 2, rel=1e-6)
    # the BSDF item's IOR comes from its parameters (float32 inside gonio)
    d = gonio.materials.ior("diamond") / gonio.materials.ior("air")
    key = [k for k in data if k[0].startswith("dielectric")][0]
    assert data[key]["Brewster"] == pytest.approx(np.degrees(np.arctan(d)), abs=1e-3)


def test_fresnel_interface_from_parameters():
    assert gp.interface({"type": "conductor"})[0] == "metal"
    kind, eta, k, _ = gp.interface({"type": "conductor", "material": "Ag"})
    assert np.allclose(eta, gonio.materials.metal("Ag")[0])
    assert gp.interface({"type": "dielectric", "eta": 1.7})[1] == pytest.approx(1.7)
    assert gp.interface({"type": "diffuse"})[0] == "bsdf"
    assert gp.interface(1.33)[1] == 1.33
    with pytest.raises(ValueError, match="unknown IOR name"):
        gp.interface("unobtainium")


def test_sphere_white_furnace_and_point_light():
    b = gonio.load({"type": "diffuse", "reflectance": 1.0})
    img, mask = gp.sphere(b, 48, light="environment", spp=4, environment=lambda d: np.ones(d.shape))
    assert np.allclose(img[mask], 1.0, atol=1e-5)  # ρ = 1 in a uniform sky of radiance 1: the sphere vanishes
    b = gonio.load({"type": "diffuse", "reflectance": 0.5})
    img, mask = gp.sphere(b, 64, light="point")
    # radiance = ρ/π · E · cos θi with E = π: the brightest pixel faces the light
    assert img[mask].max() == pytest.approx(0.5, abs=5e-3)
    assert img[mask].min() == 0.0  # the side away from the light


def test_glass_sphere_follows_refraction_and_conserves_a_uniform_sky():
    # a clear dielectric sphere inside a uniform sky of radiance 1 is invisible: every path ends in the sky
    # (importance of the η² factors cancelling on the way in and out)
    b = gonio.load({"type": "dielectric", "int_ior": "bk7"})
    img, mask = gp.sphere(b, 32, light="environment", spp=8, environment=lambda d: np.ones(d.shape), max_depth=30)
    assert np.mean(img[mask]) == pytest.approx(1.0, abs=0.01)


def test_appearance_takes_a_renderer():
    calls = []

    def flat(b, res, light):
        calls.append(light)
        img = np.zeros((res, res, 3))
        img[: res // 2] = 0.5
        return img, np.ones((res, res), bool)

    data = {}
    fig = gp.appearance({"type": "diffuse"}, render=flat, size=(600, 200), data=data)
    gp.close(fig)
    assert calls == ["point", "environment"]
    assert data[("diffuse", "point")] == pytest.approx(0.25)
    with pytest.raises(ValueError, match="'renderer'"):
        gp.appearance({"type": "diffuse"}, renderer="blender")


def test_save_formats_atomic_and_errors(tmp_path):
    fig = gp.albedo({"type": "diffuse"}, size=(300, 200), n=2)
    for ext, magic in (("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")):
        p = tmp_path / f"a.{ext}"
        gp.save(fig, p)
        assert p.read_bytes()[:5].startswith(magic)
    with pytest.raises(ValueError, match="unknown picture format"):
        gp.save(fig, tmp_path / "a.jpg")
    with pytest.raises(OSError, match="does not exist"):
        gp.save(fig, tmp_path / "no" / "a.png")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.pdf", "a.png", "a.svg"]  # no temporary files left
    gp.close(fig)


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="'mode'"):
        gp.lobe({"type": "diffuse"}, mode="hsv")
    with pytest.raises(ValueError, match="'scale'"):
        gp.slice({"type": "diffuse"}, scale="sqrt")
    with pytest.raises(ValueError, match="'size'"):
        gp.lobe({"type": "diffuse"}, size=(0, 10))
    with pytest.raises(ValueError, match="'thetas'"):
        gp.lobe({"type": "diffuse"}, thetas=[95])
    with pytest.raises(TypeError, match="has no 'eval'"):
        gp.lobe(object())
    with pytest.raises(ValueError, match="unknown BSDF type 'difuse'"):
        gp.lobe({"type": "difuse"})
    with pytest.raises(ValueError, match="'labels'"):
        gp.lobe([{"type": "diffuse"}], labels=["a", "b"])


def test_notebook_png_and_short_repr():
    b = gonio.load({"type": "conductor", "material": "Au"})
    png = b._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    img = np.asarray(Image.open(io.BytesIO(png)))
    assert img.shape[1] == 900 and np.ptp(img) > 0
    assert repr(b) == "BSDF(conductor, material='Au')"


def _cli(capsys, *argv):
    from gonio.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_plot(tmp_path, capsys):
    out = tmp_path / "l.png"
    code, so, se = _cli(capsys, "plot", "lobe", "diffuse", '{"type": "conductor", "material": "Cu"}', "-o", str(out),
                        "--size", "500x200", "--theta", "10", "70")
    assert code == 0, se
    assert so.strip() == str(out) and Image.open(out).size == (500, 200)
    code, so, se = _cli(capsys, "plot", "fresnel", "water", "1.5", "-o", str(tmp_path / "f.svg"))
    assert code == 0, se
    code, so, se = _cli(capsys, "plot", "slice", '{"type": "diffuse", "reflectance": 2}', "-o", str(tmp_path / "s.png"))
    assert code == 2 and "reflectance" in se
    code, so, se = _cli(capsys, "plot", "lobe", "{not json", "-o", str(tmp_path / "x.png"))
    assert code == 2 and "not valid JSON" in se
    code, so, se = _cli(capsys, "plot", "lobe", "diffuse", "-o", str(tmp_path / "x.gif"))
    assert code == 2 and "unknown picture format" in se
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.svg", "l.png"]


def test_cli_entry_point_runs(tmp_path):
    """The installed `gonio` command (one subprocess: the console script itself)."""
    exe = Path(sys.executable).with_name("gonio")
    if not exe.exists():
        pytest.skip("no gonio console script next to this Python")
    r = subprocess.run([str(exe), "plot", "albedo", "diffuse", "-o", str(tmp_path / "a.png"), "--size", "300x200"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert Image.open(tmp_path / "a.png").size == (300, 200)
