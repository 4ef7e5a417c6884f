"""The renderer against Mitsuba 3 (scalar_rgb) on scenes that cover every
emitter, shape, BSDF, texture, filter and integrator kind gonio reads. Tiny
images: the errors are compared with gonio's own noise (two seeds)."""

from __future__ import annotations

import importlib
import re
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

import gonio
from render_common import camera, compare, mitsuba_render, rgb

mi = pytest.importorskip("mitsuba")
R = importlib.import_module("gonio.render")
SHARED = Path(__file__).resolve().parents[1].parent / "shared"


def write_hdr(path, img):
    """A flat (uncompressed) Radiance RGBE file."""
    m = img.max(axis=-1)
    e = np.where(m > 1e-32, np.ceil(np.log2(np.maximum(m, 1e-32)) + 1e-6), 0).astype(int)
    scale = np.where(m > 1e-32, 256.0 / np.exp2(e), 0)
    rgbe = np.concatenate([np.clip(img * scale[..., None], 0, 255).astype(np.uint8), np.where(m > 1e-32, e + 128, 0).astype(np.uint8)[..., None]], axis=-1)
    h, w = img.shape[:2]
    with open(path, "wb") as f:
        f.write(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n" + f"-Y {h} +X {w}\n".encode() + rgbe.tobytes())


def write_serialized(path, meshes):
    """Mitsuba's serialized format, version 4, single precision, normals and uvs."""
    out, offsets = b"", []
    for name, p, n, uv, tri in meshes:
        body = struct.pack("<I", 0x1000 | 0x1 | 0x2) + name.encode() + b"\0" + struct.pack("<QQ", len(p), len(tri))
        body += np.asarray(p, "<f4").tobytes() + np.asarray(n, "<f4").tobytes() + np.asarray(uv, "<f4").tobytes() + np.asarray(tri, "<u4").tobytes()
        offsets.append(len(out))
        out += struct.pack("<HH", 0x041C, 4) + zlib.compress(body)
    out += b"".join(struct.pack("<Q", o) for o in offsets) + struct.pack("<I", len(meshes))
    Path(path).write_bytes(out)


def bumpy_grid(n=12):
    """A smooth height field with normals and uvs (vertices, normals, uvs, triangles)."""
    s = np.linspace(-1, 1, n)
    X, Y = np.meshgrid(s, s)
    Z = 0.25 * np.cos(2 * X) * np.cos(2 * Y)
    dzdx = -0.5 * np.sin(2 * X) * np.cos(2 * Y)
    dzdy = -0.5 * np.cos(2 * X) * np.sin(2 * Y)
    p = np.stack([X, Y, Z], -1).reshape(-1, 3)
    nrm = np.stack([-dzdx, -dzdy, np.ones_like(Z)], -1).reshape(-1, 3)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    uv = np.stack([(X + 1) / 2, (Y + 1) / 2], -1).reshape(-1, 2)
    tri = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            tri += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return p, nrm, uv, np.array(tri)


def scene_area_path(spp):
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 6},
        "sensor": camera(spp=spp, origin=(0, -4.5, 1.2), target=(0, 0, 0.6)),
        "floor": {
            "type": "rectangle",
            "to_world": np.diag([3, 3, 1, 1]).tolist(),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": rgb(0.8), "color1": rgb(0.2, 0.3, 0.6), "to_uv": np.diag([4, 4, 1, 1]).tolist()}},
        },
        "ball": {"type": "sphere", "center": [0.5, 0, 0.5], "radius": 0.5, "bsdf": {"type": "conductor", "material": "Au"}},
        "glass": {"type": "sphere", "center": [-0.7, 0.3, 0.4], "radius": 0.4, "bsdf": {"type": "dielectric", "int_ior": 1.5}},
        "lamp": {"type": "rectangle", "to_world": [[0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, -1, 2.5], [0, 0, 0, 1]], "emitter": {"type": "area", "radiance": rgb(8.0)}},
        "sky": {"type": "constant", "radiance": rgb(0.1, 0.15, 0.2)},
    }


def scene_area_path_hidden(spp):
    # hide_emitters: camera rays pass through the lamp; the lamp's default BSDF is black.
    d = scene_area_path(spp)
    d["integrator"]["hide_emitters"] = True
    d["sensor"]["to_world"] = R.look_at((0, -5, 3.5), (0, 0, 1.5), (0, 0, 1))  # the lamp in view, from above
    return d


def scene_delta_lights_direct(spp):
    spot = np.asarray(R.look_at((1.5, -1.5, 2.5), (0, 0, 0), (0, 0, 1)))
    return {
        "type": "scene",
        # emitter_samples 1: Mitsuba 3.9's direct integrator does not divide delta lights by
        # emitter_samples (direct.cpp: mis = 1 for ds.delta, without m_weight_lum).
        "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 2},
        "sensor": camera(spp=spp, origin=(0.5, -4, 2.5), target=(0, 0, 0.3), rfilter="gaussian"),
        "floor": {"type": "disk", "to_world": np.diag([2.5, 2.5, 1, 1]).tolist(), "bsdf": {"type": "diffuse", "reflectance": rgb(0.7, 0.6, 0.5)}},
        "box": {"type": "cube", "to_world": [[0.4, 0, 0, -0.5], [0, 0.4, 0, 0.2], [0, 0, 0.4, 0.4], [0, 0, 0, 1]], "bsdf": {"type": "diffuse", "reflectance": rgb(0.2, 0.5, 0.8)}},
        "ball": {"type": "sphere", "center": [0.7, 0.2, 0.35], "radius": 0.35, "bsdf": {"type": "conductor", "material": "Cu"}},
        "point": {"type": "point", "position": [-1.0, -1.0, 1.5], "intensity": rgb(3.0, 3.0, 2.0)},
        "spot": {"type": "spot", "to_world": spot.tolist(), "intensity": rgb(20.0), "cutoff_angle": 25.0, "beam_width": 15.0},
        "sun": {"type": "directional", "direction": [0.3, 0.5, -1.0], "irradiance": rgb(0.5, 0.5, 0.6)},
    }


def scene_envmap_meshes(spp, tmp):
    # An environment with a bright, small "sun" and a sky gradient, as Radiance HDR.
    h, w = 32, 64
    v = (np.arange(h) + 0.5) / h
    env = np.zeros((h, w, 3), np.float32)
    env[...] = np.stack([0.3 + 0.5 * v, 0.4 + 0.3 * v, 0.9 - 0.4 * v], -1)[:, None, :]
    env[8:10, 40:43] = [40.0, 35.0, 30.0]
    write_hdr(tmp / "sky.hdr", env)
    p, n, uv, tri = bumpy_grid()
    with open(tmp / "grid.obj", "w") as f:
        for x in p:
            f.write("v %.6f %.6f %.6f\n" % tuple(x))
        for x in uv:
            f.write("vt %.6f %.6f\n" % (x[0], 1 - x[1]))
        for x in n:
            f.write("vn %.6f %.6f %.6f\n" % tuple(x))
        for t in tri + 1:
            f.write("f " + " ".join(f"{i}/{i}/{i}" for i in t) + "\n")
    hdr = "ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nelement face %d\nproperty list uchar int vertex_indices\nend_header\n" % (len(p), len(tri))
    body = np.asarray(p, "<f4").tobytes() + b"".join(struct.pack("<B3i", 3, *t) for t in tri)
    (tmp / "grid.ply").write_bytes(hdr.encode() + body)
    tex = np.zeros((8, 8, 3), np.float32)
    tex[::2, ::2] = tex[1::2, 1::2] = [0.9, 0.6, 0.2]
    tex[tex.sum(-1) == 0] = [0.1, 0.3, 0.1]
    R.write_image(tex, tmp / "tex.png")
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 4},
        "sensor": camera(spp=spp, origin=(0, -4, 3), target=(0, 0, 0), rfilter="gaussian"),
        "sky": {"type": "envmap", "filename": str(tmp / "sky.hdr"), "scale": 1.5, "to_world": np.asarray(R.look_at((0, 0, 0), (0, 1, 0), (0, 0, 1))).tolist()},
        "obj": {
            "type": "obj",
            "filename": str(tmp / "grid.obj"),
            "to_world": [[0.9, 0, 0, -1], [0, 0.9, 0, 0], [0, 0, 0.9, 0], [0, 0, 0, 1]],
            "bsdf": {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": str(tmp / "tex.png"), "filter_type": "nearest"}},
        },
        "ply": {"type": "ply", "filename": str(tmp / "grid.ply"), "to_world": [[0.9, 0, 0, 1], [0, 0.9, 0, 0], [0, 0, 0.9, 0], [0, 0, 0, 1]], "bsdf": {"type": "conductor", "material": "Al"}},
    }


def scene_serialized_ortho(spp, tmp):
    p, n, uv, tri = bumpy_grid(8)
    write_serialized(tmp / "m.serialized", [("a", p, n, uv, tri), ("b", p * [1, 1, -1], n * [-1, -1, 1], uv, tri[:, ::-1])])
    cam = camera(spp=spp)
    cam["type"] = "orthographic"
    del cam["fov"]
    cam["to_world"] = (np.asarray(R.look_at((0.5, -3, 3), (0, 0, 0), (0, 0, 1))) @ np.diag([1.6, 1.6, 1, 1])).tolist()
    return {
        "type": "scene",
        "integrator": {"type": "direct", "emitter_samples": 3, "bsdf_samples": 2},
        "sensor": cam,
        "top": {"type": "serialized", "filename": str(tmp / "m.serialized"), "shape_index": 0, "bsdf": {"type": "diffuse", "reflectance": rgb(0.8, 0.8, 0.3)}},
        "bottom": {"type": "serialized", "filename": str(tmp / "m.serialized"), "shape_index": 1, "to_world": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.6], [0, 0, 0, 1]], "flip_normals": True},
        "bulb": {"type": "sphere", "center": [0.6, -0.6, 1.0], "radius": 0.25, "emitter": {"type": "area", "radiance": rgb(6.0, 5.0, 4.0)}},
        "fill": {"type": "constant", "radiance": rgb(0.05)},
    }


@pytest.mark.parametrize("name", ["area_path", "area_path_hidden", "delta_lights_direct", "envmap_meshes", "serialized_ortho"])
def test_agrees_with_mitsuba(name, tmp_path):
    spp = 64
    make = globals()["scene_" + name]
    scene = (lambda: make(spp)) if name in ("area_path", "area_path_hidden", "delta_lights_direct") else (lambda: make(spp, tmp_path))
    g = gonio.render(scene(), spp=spp, seed=0)
    g2 = gonio.render(scene(), spp=spp, seed=1)
    m = mitsuba_render(scene(), spp)
    assert g.shape == m.shape
    err, noise, rel = compare(g, m, g2)
    mean = m.mean()
    # Block errors against Mitsuba within gonio's own seed-to-seed noise (both renderers are noisy:
    # the expected ratio is about 1), and the image means within 3 %.
    assert err < 1.5 * noise + 0.01 * mean, (err, noise, mean)
    assert rel < 0.03, (rel, g.mean(axis=(0, 1)), m.mean(axis=(0, 1)))


def test_matpreview_agrees_with_mitsuba(tmp_path):
    src = SHARED / "data" / "scenes" / "matpreview" / "matpreview.xml"
    if not src.exists():
        pytest.skip(f"{src} is absent (../shared holds Mitsuba's material-preview scene)")
    xml = src.read_text()
    if "plastic" not in [m["name"] for m in gonio.models()]:
        # Until the glossy models land: the same scene with a copper ball.
        xml = re.sub(r'<bsdf type="plastic" id="bsdf-matpreview">.*?</bsdf>', '<bsdf type="conductor" id="bsdf-matpreview"><string name="material" value="Cu"/></bsdf>', xml, flags=re.S)
    xml = xml.replace('value="envmap.exr"', f'value="{src.parent / "envmap.exr"}"').replace('value="matpreview.serialized"', f'value="{src.parent / "matpreview.serialized"}"')
    f = tmp_path / "mp.xml"
    f.write_text(xml)
    D = {"width": "68", "height": "51", "spp": "16", "max_depth": "6"}
    g = gonio.render(f, defines=D)
    g2 = gonio.render(f, defines=D, seed=1)
    mi.set_variant("scalar_rgb")
    m = np.array(mi.render(mi.load_file(str(f), **D)))[..., :3]
    err, noise, rel = compare(g, m, g2)
    assert err < 1.5 * noise + 0.01 * m.mean(), (err, noise)
    assert rel < 0.03, rel


def test_delta_lights_do_not_depend_on_emitter_samples():
    # Where gonio and Mitsuba 3.9 differ on purpose: each of the emitter samples is weighted 1/N.
    a = gonio.render(scene_delta_lights_direct(16), spp=16)
    d = scene_delta_lights_direct(16)
    d["integrator"]["emitter_samples"] = 4
    b = gonio.render(d, spp=16)
    assert abs(a.mean() / b.mean() - 1) < 0.02
