"""Render Mitsuba 3 scenes with gonio's BSDFs.

>>> img = gonio.render("scene.xml", spp=16)          # (H, W, 3) float32, linear RGB
>>> img = gonio.render({"type": "scene", ...})       # the structure of mitsuba.load_dict

Command line (gonio.cli.render): ``gonio render scene.xml -o out.exr [--spp N] [-D name=value] [--quiet]``
(EXR is written linear, PNG as sRGB; the file appears only when complete).
"""

from __future__ import annotations

import os

import numpy as np

from . import _core


def _plain(x):
    """numpy arrays and tuples inside a scene dict → lists (the core reads plain values)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def render(scene, spp=None, seed=0, defines=None, progress=False):
    """Render `scene` (an XML file's path or a scene dictionary) to an (H, W, 3) float32 array.

    spp overrides the sampler's sample_count; seed the sampler's seed (an image
    depends only on the scene and the seed). defines: {name: value} for the
    XML's ``$name`` parameters (like ``-D``). progress: a progress bar on a terminal.
    """
    if isinstance(scene, dict):
        scene = _plain(scene)
    elif isinstance(scene, (str, os.PathLike)):
        scene = os.fspath(scene)
    else:
        raise TypeError("scene must be an XML file's path or a scene dictionary")
    defs = [(str(k), str(v)) for k, v in (defines or {}).items()]
    return _core.render(scene, spp=spp, seed=seed, defines=defs, progress=progress)


def write_image(image, path):
    """Write an (H, W, 3) linear image: .exr linear, .png sRGB. The file appears
    whole or not at all (a temporary of this call's own, renamed), and an error
    names `path`."""
    from ._atomic import replacing

    path = os.fspath(path)
    ext = os.path.splitext(path)[1]
    image = np.ascontiguousarray(image, dtype=np.float32)
    with replacing(path, suffix=ext) as tmp:
        try:
            _core.write_image(image, tmp)
        except ValueError as e:
            # the core names the file it was given: name the one asked for
            raise ValueError(str(e).replace(tmp, path)) from None


def look_at(origin, target, up=(0, 0, 1)):
    """The 4×4 camera-to-world matrix of Mitsuba's ``lookat`` (as nested lists)."""
    o, t, u = (np.asarray(v, dtype=float) for v in (origin, target, up))
    d = t - o
    d /= np.linalg.norm(d)
    left = np.cross(u, d)
    n = np.linalg.norm(left)
    if n == 0 or not np.isfinite(n):
        raise ValueError("look_at: up is parallel to the view direction")
    left /= n
    new_up = np.cross(d, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, d, o
    return m.tolist()


# `gonio.render` is this module's function (the package re-exports it); its
# helpers hang off it so that `gonio.render.look_at(...)` works as well.
render.look_at = look_at
render.write_image = write_image
