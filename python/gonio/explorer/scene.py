"""The explorer's rendered views: a lit object from an OBJ mesh (BRDF
Explorer's "lit object") and the sphere under a user's environment map,
both drawn by `gonio.render` with the material being edited.

Every file a scene names went through the core's own readers when it was
uploaded (`check_mesh`, `check_envmap`: a one-pixel render), so an OBJ with
a bad line or an image over the core's limits is refused there with the
core's message (file and line), and a render never meets a file it cannot
read. Frames are the page's: the camera looks down −z with y up, and the
light (θi, φi) is given in the camera's frame, as in the plots and the
sphere (`views.py`). The environment's up is +y (Mitsuba's envmap
convention, which `views._env` follows too).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import gonio
from gonio.geometry import spherical
from gonio.render import look_at

from . import views

#: the object's camera: vertical field of view (degrees) and distance, the mesh scaled into the unit sphere
FOV, DISTANCE = 30.0, 4.5
#: path length of the renders: enough for light through a glass object and out again
MAX_DEPTH = 8


def torus_knot(p: int = 2, q: int = 3, n: int = 192, m: int = 16, tube: float = 0.16) -> str:
    """OBJ text of a (p, q) torus knot, a tube of radius `tube` swept along the knot
    (n segments along it, m around it), with per-vertex normals: the default lit object,
    a shape whose normals turn every way and whose curvature varies along it."""
    t = np.arange(n) / n * 2 * math.pi

    def knot(t):
        r = 2 + np.cos(q * t)
        return np.stack([r * np.cos(p * t), r * np.sin(p * t), -np.sin(q * t)], -1) / 3.2

    c = knot(t)
    tangent = knot(t + 1e-4) - knot(t - 1e-4)
    tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    # a frame along the curve: the normal points away from the knot's axis, made orthogonal to the tangent
    normal = c - np.sum(c * tangent, -1, keepdims=True) * tangent
    normal -= np.sum(normal * tangent, -1, keepdims=True) * tangent
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    binormal = np.cross(tangent, normal)
    a = np.arange(m) / m * 2 * math.pi
    ring = np.cos(a)[None, :, None] * normal[:, None] + np.sin(a)[None, :, None] * binormal[:, None]  # (n, m, 3)
    verts = (c[:, None] + tube * ring).reshape(-1, 3)
    norms = ring.reshape(-1, 3)
    lines = ["# a (%d, %d) torus knot: gonio explorer's default lit object" % (p, q)]
    lines += ["v %.5f %.5f %.5f" % tuple(v) for v in verts]
    lines += ["vn %.5f %.5f %.5f" % tuple(v) for v in norms]
    for i in range(n):
        for j in range(m):
            a0, a1 = i * m + j, i * m + (j + 1) % m
            b0, b1 = ((i + 1) % n) * m + j, ((i + 1) % n) * m + (j + 1) % m
            # counter-clockwise seen from outside the tube (normals outward)
            for tri in ((a0, b0, b1), (a0, b1, a1)):
                lines.append("f " + " ".join(f"{k + 1}//{k + 1}" for k in tri))
    return "\n".join(lines) + "\n"


def studio_envmap(path: Path, width: int = 256) -> None:
    """Write the procedural studio of the sphere's default environment (`views._env`) as a
    latitude-longitude EXR, for the renders that take an envmap file."""
    h = width // 2
    u = (np.arange(width) + 0.5) / width * 2 * math.pi
    v = (np.arange(h) + 0.5) / h * math.pi
    phi, theta = np.meshgrid(u, v)  # rows: θ from the top (+y)
    d = np.stack([np.sin(phi) * np.sin(theta), np.cos(theta), -np.cos(phi) * np.sin(theta)], -1)
    gonio.render.write_image(views._env(d).astype(np.float32), path)


def bounds(path: str | Path) -> tuple[list[float], float]:
    """(centre of the bounding box, largest distance of a vertex from it) of an OBJ's
    vertices: the sphere the object is scaled into (a mesh the core has read)."""
    with open(path, encoding="utf-8", errors="replace") as f:
        v = np.array([line.split()[1:4] for line in f if line.startswith("v ")], dtype=np.float64).reshape(-1, 3)
    c = (v.min(0) + v.max(0)) / 2
    return c.tolist(), float(max(np.sqrt(((v - c) ** 2).sum(1).max()), 1e-12))


def _tiny(shape: dict, emitter: dict) -> dict:
    return {"type": "scene", "integrator": {"type": "direct"},
            "sensor": {"type": "perspective", "to_world": look_at([0, 0, 5], [0, 0, 0], [0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": 1, "height": 1}, "sampler": {"type": "independent", "sample_count": 1}},
            "shape": shape, "light": emitter}


def check_mesh(path: str) -> None:
    """Read and build the mesh as a render does; ValueError with the core's message (file, line)."""
    gonio.render(_tiny({"type": "obj", "filename": path}, {"type": "constant"}))


def check_envmap(path: str) -> None:
    """Read the image as the envmap emitter does (format, size and pixel limits); ValueError naming the file."""
    gonio.render(_tiny({"type": "sphere"}, {"type": "envmap", "filename": path}))


def _light(mode: str, theta_i: float, phi_i: float, envmap: str | None) -> dict:
    if mode == "env":
        return {"type": "envmap", "filename": envmap}
    # a distant light of irradiance π from (θi, φi) of the camera's frame (Mitsuba's direction: the way light travels)
    return {"type": "directional", "direction": (-spherical(theta_i, phi_i)).tolist(), "irradiance": math.pi}


def _sensor(kind: str, to_world, width: int, height: int, spp: int, seed: int, **kw) -> dict:
    return {"type": kind, "to_world": to_world, **kw,
            "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed}}


def render_object(bsdf: dict, mesh: str, fit: tuple[list[float], float], mode: str, theta_i: float, phi_i: float,
                  envmap: str | None, width: int, height: int, spp: int, seed: int) -> np.ndarray:
    """The mesh (scaled into the unit sphere by its bounds `fit`) with material `bsdf`, seen by a
    perspective camera on +z; lit by the distant light from (θi, φi) (direct lighting with shadows:
    the light's look, without the speckle of interreflections at a few samples) or by the envmap,
    also the background (path tracing, `MAX_DEPTH`). (H, W, 3) linear RGB."""
    (cx, cy, cz), r = fit
    k = 1.0 / r
    to_world = [[k, 0, 0, -k * cx], [0, k, 0, -k * cy], [0, 0, k, -k * cz], [0, 0, 0, 1]]
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": MAX_DEPTH} if mode == "env" else {"type": "direct"},
        "sensor": _sensor("perspective", look_at([0, 0, DISTANCE], [0, 0, 0], [0, 1, 0]), width, height, spp, seed,
                          fov=FOV, fov_axis="y"),
        "object": {"type": "obj", "filename": mesh, "to_world": to_world, "bsdf": bsdf},
        "light": _light(mode, theta_i, phi_i, envmap),
    }
    return np.asarray(gonio.render(scene), dtype=np.float64)


def render_sphere_env(bsdf: dict, envmap: str, res: int, spp: int, seed: int) -> np.ndarray:
    """The unit sphere of the sphere view (orthographic camera on +z) under the envmap, by
    `gonio.render`; NaN outside the sphere, as `views.sphere` gives."""
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": MAX_DEPTH, "hide_emitters": True},
        "sensor": _sensor("orthographic", look_at([0, 0, 5], [0, 0, 0], [0, 1, 0]), res, res, spp, seed),
        "ball": {"type": "sphere", "bsdf": bsdf},
        "light": {"type": "envmap", "filename": envmap},
    }
    img = np.asarray(gonio.render(scene), dtype=np.float64)
    x = (np.arange(res) + 0.5) / res * 2 - 1
    X, Y = np.meshgrid(x, -x)
    img[X**2 + Y**2 >= 1] = np.nan
    return img
