"""Shared helpers of the renderer tests: the same scene dictionary rendered
by gonio and (converted) by Mitsuba 3, and noise-aware image comparison."""

from __future__ import annotations

import copy

import numpy as np

from gonio.render import look_at


def rgb(*v):
    return {"type": "rgb", "value": list(v) if len(v) == 3 else [v[0]] * 3}


def camera(w=32, h=32, spp=16, origin=(0, -4, 1), target=(0, 0, 0), up=(0, 0, 1), fov=40, rfilter="box"):
    return {
        "type": "perspective",
        "fov": fov,
        "to_world": look_at(origin, target, up),
        "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": rfilter}},
        "sampler": {"type": "independent", "sample_count": spp},
    }


def to_mitsuba(d):
    """A gonio scene dict → a mitsuba.load_dict dict (4×4 lists → transforms)."""
    import mitsuba as mi

    def conv(key, v):
        if isinstance(v, dict):
            return {k: conv(k, x) for k, x in v.items()}
        if key in ("to_world", "to_uv") and isinstance(v, list):
            m = np.asarray(v, dtype=float)
            if key == "to_uv":
                m3 = np.array([[m[0, 0], m[0, 1], m[0, 3]], [m[1, 0], m[1, 1], m[1, 3]], [0, 0, 1]])
                return mi.ScalarTransform3f(m3)
            return mi.ScalarTransform4f(m)
        if key in ("position", "direction", "center") and isinstance(v, list):
            return mi.ScalarPoint3f(*v)
        return v

    return conv("", copy.deepcopy(d))


def mitsuba_render(d, spp, seed=0):
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    scene = mi.load_dict(to_mitsuba(d))
    return np.array(mi.render(scene, spp=spp, seed=seed))[..., :3]


def blocks(img, k=4):
    h, w = img.shape[0] // k * k, img.shape[1] // k * k
    return img[:h, :w].reshape(h // k, k, w // k, k, 3).mean(axis=(1, 3))


def compare(a, b, a2):
    """Errors of a vs b next to the noise (a vs a2, another seed): block MAE ratios."""
    ba, bb, ba2 = blocks(a), blocks(b), blocks(a2)
    err = np.abs(ba - bb).mean()
    noise = np.abs(ba - ba2).mean()
    rel = abs(a.mean() - b.mean()) / max(b.mean(), 1e-6)
    return err, noise, rel
