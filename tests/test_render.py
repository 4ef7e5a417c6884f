"""Renderer against closed forms, determinism, the CLI, and bad input."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gonio
from render_common import camera, rgb

R = importlib.import_module("gonio.render")


def ortho(w, h, origin, target, up, half=1.0, spp=4):
    """An orthographic camera whose film spans [-half, half] along its width."""
    m = np.asarray(R.look_at(origin, target, up)) @ np.diag([half, half, 1, 1])
    return {
        "type": "orthographic",
        "to_world": m.tolist(),
        "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": spp},
    }


def furnace(spp, integrator="path"):
    return {
        "type": "scene",
        "integrator": {"type": integrator},
        "sensor": camera(w=24, h=24, spp=spp),
        "sky": {"type": "constant", "radiance": rgb(0.7)},
        "ball": {"type": "sphere", "bsdf": {"type": "diffuse", "reflectance": 1.0}},
        "box": {"type": "cube", "to_world": np.diag([0.4, 0.4, 0.4, 1]).tolist(), "bsdf": {"type": "diffuse", "reflectance": 1.0}},
    }


def test_white_furnace_noise_shrinks_with_spp():
    # The cube sits inside the sphere: every camera ray sees the sphere's outside or the sky.
    errs = []
    for spp in (4, 64):
        img = gonio.render(furnace(spp), spp=spp, seed=1)
        assert img.shape == (24, 24, 3) and img.dtype == np.float32
        err = np.abs(img - 0.7)
        errs.append(np.sqrt((err**2).mean()))
        assert abs(img.mean() - 0.7) < 4 * errs[-1] / np.sqrt(img.size) + 1e-4
    # 16× the samples: the RMS error falls about 4× (at least 2.5×).
    assert errs[1] < errs[0] / 2.5, errs
    assert errs[1] < 0.02


def test_white_furnace_concave_path_tracing():
    # Inside a closed, white, emitting-free box lit through an opening... simpler: a white
    # sphere seen from inside would never see the sky; instead two interreflecting
    # white spheres under the sky still render exactly the sky's radiance.
    d = furnace(32)
    d["ball2"] = {"type": "sphere", "center": [1.6, 0.0, 0.0], "radius": 0.7, "bsdf": {"type": "diffuse", "reflectance": 1.0}}
    img = gonio.render(d, spp=32)
    assert abs(img.mean() - 0.7) < 0.01
    # direct illumination alone misses the interreflected light where the spheres see each other
    img_d = gonio.render(dict(d, integrator={"type": "direct"}), spp=32)
    assert img_d.mean() < img.mean() - 0.005


def test_white_furnace_mixes_chunked_and_per_path_shading():
    # The path integrator shades uniform BSDFs many paths at a time (chunk kernels) and
    # textured ones per path: a white sphere of each kind, lighting each other under the
    # sky, still renders exactly the sky's radiance, through paths that take both routes.
    d = furnace(32)
    white = {"type": "checkerboard", "color0": rgb(1.0), "color1": rgb(1.0)}
    d["ball2"] = {"type": "sphere", "center": [1.6, 0.0, 0.0], "radius": 0.7, "bsdf": {"type": "diffuse", "reflectance": white}}
    img = gonio.render(d, spp=32)
    assert abs(img.mean() - 0.7) < 0.005, img.mean()


def test_lambert_plane_under_point_light():
    W = H = 32
    I, rho, hgt = 5.0, 0.6, 1.5
    d = {
        "type": "scene",
        "integrator": {"type": "direct"},
        "sensor": ortho(W, H, (0, 0, 3), (0, 0, 0), (0, 1, 0), half=2.0),
        "lamp": {"type": "point", "position": [0.0, 0.0, hgt], "intensity": rgb(I)},
        "floor": {"type": "rectangle", "to_world": np.diag([3, 3, 1, 1]).tolist(), "bsdf": {"type": "diffuse", "reflectance": rho}},
    }
    img = gonio.render(d, spp=16)
    # Pixel centres in world space: image x runs along +x here, image y along -y.
    s = (np.arange(W) + 0.5) / W
    x = (2 * s - 1) * 2.0
    y = (1 - 2 * s) * 2.0
    X, Y = np.meshgrid(x, y)
    r2 = X**2 + Y**2 + hgt**2
    expected = I * rho / np.pi * (hgt / np.sqrt(r2)) / r2
    rel = np.abs(img[..., 0] - expected) / expected
    assert np.median(rel) < 0.01 and rel.max() < 0.05, (np.median(rel), rel.max())


def _write_env(path, w=64, h=32):
    v = np.linspace(0, 1, h)[:, None] * np.ones((1, w))
    env = np.stack([v, 1 - v, np.full_like(v, 0.5)], axis=-1).astype(np.float32)
    R.write_image(env, path)


def test_mirror_shows_the_environment(tmp_path):
    env = tmp_path / "env.exr"
    _write_env(env)
    tilt = np.radians(20)
    n = np.array([0, -np.sin(tilt), np.cos(tilt)])
    # A mirror plane with normal n (rotation about x), seen straight down.
    rot = np.array([[1, 0, 0, 0], [0, np.cos(tilt), -np.sin(tilt), 0], [0, np.sin(tilt), np.cos(tilt), 0], [0, 0, 0, 1]])
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 3},
        "sensor": ortho(8, 8, (0, 0, 3), (0, 0, 0), (0, 1, 0), half=0.5),
        "env": {"type": "envmap", "filename": str(env)},
        "mirror": {"type": "rectangle", "to_world": rot.tolist(), "bsdf": {"type": "conductor", "specular_reflectance": 0.8}},
    }
    img = gonio.render(d, spp=4)
    dv = np.array([0, 0, -1.0])
    r = dv - 2 * dv.dot(n) * n
    v = np.arccos(r[1]) / np.pi
    expected = 0.8 * np.array([v, 1 - v, 0.5])
    assert np.allclose(img.reshape(-1, 3), expected, rtol=2e-3, atol=1e-4), (img[0, 0], expected)


def test_radiance_through_a_glass_slab():
    eta = 1.5
    R0 = ((eta - 1) / (eta + 1)) ** 2
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": -1},
        "sensor": ortho(8, 8, (0, 0, 3), (0, 0, 0), (0, 1, 0), half=0.5, spp=64),
        "slab": {"type": "cube", "to_world": np.diag([4, 4, 0.1, 1]).tolist(), "bsdf": {"type": "dielectric", "int_ior": eta, "ext_ior": 1.0}},
        "lamp": {
            "type": "rectangle",
            "to_world": [[5, 0, 0, 0], [0, 5, 0, 0], [0, 0, 1, -1], [0, 0, 0, 1]],
            "emitter": {"type": "area", "radiance": rgb(2.0)},
            # Black, so that light the slab reflects back is not reflected again by the lamp.
            "bsdf": {"type": "diffuse", "reflectance": 0.0},
        },
    }
    img = gonio.render(d, spp=256)
    # Infinite internal reflections: L T² Σ R^2k = L (1 − R)/(1 + R).
    expected = 2.0 * (1 - R0) / (1 + R0)
    assert abs(img.mean() - expected) < 0.01 * expected, (img.mean(), expected)
    # Without the internal reflections (max_depth 3: in, out, emitter) it is L T².
    d["integrator"] = {"type": "path", "max_depth": 3}
    img3 = gonio.render(d, spp=256)
    assert abs(img3.mean() - 2.0 * (1 - R0) ** 2) < 0.01 * expected


def test_deterministic_for_a_seed_and_thread_count():
    a = gonio.render(furnace(8), seed=3)
    b = gonio.render(furnace(8), seed=3)
    c = gonio.render(furnace(8), seed=4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    code = (
        "import sys, numpy as np, gonio; sys.path.insert(0, %r); import test_render as t; "
        "np.save(sys.argv[1], gonio.render(t.furnace(8), seed=3))" % str(Path(__file__).parent)
    )
    out = Path(os.environ.get("TMPDIR", "/tmp")) / f"gonio_det_{os.getpid()}.npy"
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, env=env, cwd=Path(__file__).parent)
    one = np.load(out)
    out.unlink()
    assert np.array_equal(one, a)


SIMPLE_XML = """<scene version="3.0.0">
    <default name="spp" value="4"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, -4, 1" target="0, 0, 0" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="12"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.5"/></emitter>
    <shape type="sphere">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.2, 0.2"/></bsdf>
    </shape>
</scene>
"""


def test_xml_defines_and_cli(tmp_path):
    xml = tmp_path / "s.xml"
    xml.write_text(SIMPLE_XML)
    img = gonio.render(xml, defines={"spp": 2})
    assert img.shape == (12, 16, 3)
    assert img[6, 8, 0] > img[6, 8, 1]  # the red ball in the middle
    for ext in ("png", "exr"):
        out = tmp_path / f"o.{ext}"
        r = subprocess.run([sys.executable, "-m", "gonio.cli", "render", str(xml), "-o", str(out), "--spp", "2", "-D", "spp=3", "--quiet"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert out.stat().st_size > 0
    # The EXR holds the linear image.
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_define_the_scene_does_not_have_is_an_error(tmp_path):
    """A mistyped -D name would otherwise change nothing, silently."""
    xml = tmp_path / "s.xml"
    xml.write_text(SIMPLE_XML)
    with pytest.raises(ValueError, match=r"-D sample_count: the scene has no parameter of that name \(its parameters: spp\)"):
        gonio.render(xml, defines={"sample_count": 8})
    out = tmp_path / "o.exr"
    r = subprocess.run([sys.executable, "-m", "gonio.cli", "render", str(xml), "-o", str(out), "-D", "sample_count=8", "--quiet"], capture_output=True, text=True)
    assert r.returncode != 0 and "-D sample_count" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    "body, message",
    [
        ('<shape type="spheer"/>', r"s\.xml:\d+: shape 'spheer': unknown shape type"),
        ('<shape type="sphere"><float name="radiuss" value="1"/></shape>', r"s\.xml:\d+: shape 'sphere': unknown parameter 'radiuss' \(did you mean 'radius'\?\)"),
        ('<shape type="sphere"><bsdf type="difuse"/></shape>', r"s\.xml:\d+: bsdf 'difuse': unknown BSDF type 'difuse'"),
        ('<shape type="sphere"><bsdf type="diffuse"><float name="roughness" value="1"/></bsdf></shape>', r"s\.xml:\d+: bsdf 'diffuse'.*unknown parameter 'roughness'"),
        ('<shape type="rectangle"><transform name="to_world"><scale value="0"/></transform></shape>', r"s\.xml:\d+.*degenerate transform"),
        ('<shape type="obj"><string name="filename" value="missing.obj"/></shape>', r"missing\.obj' not found"),
        ('<shape type="sphere"><foo name="x" value="1"/></shape>', r"s\.xml:\d+: <foo>: unknown element"),
        ('<shape type="sphere"><float name="radius" value="$r"/></shape>', r"'\$r' is not defined"),
        ('<emitter type="envmap"><string name="filename" value="nope.exr"/></emitter>', r"nope\.exr' not found"),
        ('<shape type="sphere"><float name="radius" value="-1"/></shape>', r"radius must be positive"),
    ],
)
def test_bad_xml(tmp_path, body, message):
    xml = tmp_path / "s.xml"
    xml.write_text(SIMPLE_XML.replace("</scene>", body + "\n</scene>"))
    with pytest.raises(ValueError, match=message):
        gonio.render(xml)


def test_bad_xml_line_number(tmp_path):
    xml = tmp_path / "s.xml"
    lines = SIMPLE_XML.splitlines()
    lines.insert(2, "    <shape type=\"cubee\"/>")
    xml.write_text("\n".join(lines))
    with pytest.raises(ValueError, match=r"s\.xml:3: shape 'cubee'"):
        gonio.render(xml)


def test_empty_scene_and_missing_file(tmp_path):
    xml = tmp_path / "e.xml"
    xml.write_text('<scene version="3.0.0"><sensor type="perspective"/></scene>')
    with pytest.raises(ValueError, match="empty"):
        gonio.render(xml)
    with pytest.raises(ValueError, match="nothere.xml"):
        gonio.render(tmp_path / "nothere.xml")
    (tmp_path / "bad.xml").write_text("<scene><shape type='sphere'></scene>")
    with pytest.raises(ValueError, match="malformed XML"):
        gonio.render(tmp_path / "bad.xml")
    with pytest.raises(ValueError, match="no <sensor>"):
        gonio.render({"type": "scene", "s": {"type": "sphere"}})


@pytest.mark.parametrize(
    "kind, content, message",
    [
        ("obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n", "face index out of range"),
        ("obj", "v 0 0 0\nv 1 x 0\n", "a vertex needs three numbers"),
        ("ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n", "truncated"),
        ("ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n", "refers past"),
        ("serialized", "garbage", "malformed serialized mesh"),
    ],
)
def test_malformed_meshes(tmp_path, kind, content, message):
    f = tmp_path / f"m.{kind}"
    f.write_text(content)
    d = {"type": "scene", "sensor": camera(w=4, h=4), "m": {"type": kind, "filename": str(f)}}
    with pytest.raises(ValueError, match=message):
        gonio.render(d)


def test_cli_failure_leaves_no_file(tmp_path):
    xml = tmp_path / "s.xml"
    xml.write_text(SIMPLE_XML.replace("</scene>", '<shape type="spheer"/></scene>'))
    out = tmp_path / "o.exr"
    r = subprocess.run([sys.executable, "-m", "gonio.cli", "render", str(xml), "-o", str(out), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 2 and "unknown shape type" in r.stderr
    assert not out.exists() and not list(tmp_path.glob(".*tmp"))
    r = subprocess.run([sys.executable, "-m", "gonio.cli", "render", str(xml).replace("s.xml", "nope.xml"), "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and "nope.xml" in r.stderr
    with pytest.raises(ValueError, match="output must be"):
        R.write_image(np.zeros((2, 2, 3), np.float32), tmp_path / "o.jpg")


def test_textures_and_mesh_files(tmp_path):
    # A bitmap texture (PNG written by gonio) on an OBJ quad with UVs, and the same quad as PLY.
    tex = np.zeros((2, 2, 3), np.float32)
    tex[0, 0] = tex[1, 1] = 1.0  # white top-left and bottom-right
    R.write_image(tex, tmp_path / "t.png")
    (tmp_path / "q.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n")
    (tmp_path / "q.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n-1 -1 0 0 1\n1 -1 0 1 1\n1 1 0 1 0\n-1 1 0 0 0\n4 0 1 2 3\n"
    )
    imgs = []
    for kind in ("obj", "ply"):
        d = {
            "type": "scene",
            "integrator": {"type": "direct"},
            "sensor": ortho(16, 16, (0, 0, 3), (0, 0, 0), (0, 1, 0), half=1.0),
            "sky": {"type": "constant", "radiance": rgb(1.0)},
            "quad": {
                "type": kind,
                "filename": str(tmp_path / f"q.{kind}"),
                "bsdf": {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": str(tmp_path / "t.png"), "filter_type": "nearest"}},
            },
        }
        imgs.append(gonio.render(d, spp=16))
    for img in imgs:
        # OBJ's v is flipped (v = 1 − vt), so the image's top-left is the texture's top-left.
        assert img[2, 2, 0] > 0.9 and img[2, 13, 0] < 0.05 and img[13, 13, 0] > 0.9
    assert np.allclose(imgs[0], imgs[1], atol=1e-3)


def test_hide_emitters_and_max_depth():
    d = furnace(4)
    d["ball"]["bsdf"] = {"type": "diffuse", "reflectance": 0.5}
    del d["box"]
    full = gonio.render(d)
    corner = full[0, 0]
    assert np.allclose(corner, 0.7, rtol=1e-5)  # the sky itself
    d["integrator"] = {"type": "path", "hide_emitters": True}
    hidden = gonio.render(d)
    assert np.all(hidden[0, 0] == 0) and hidden[12, 12, 0] > 0.3
    # max_depth 1: only emitters seen directly; the ball is black.
    d["integrator"] = {"type": "path", "max_depth": 1}
    one = gonio.render(d)
    assert one[12, 12, 0] == 0 and np.allclose(one[0, 0], 0.7, rtol=1e-5)
    assert gonio.render.look_at is R.look_at
