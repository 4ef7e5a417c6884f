"""Image-based setups: a sphere (Matusik et al. 2003) and a set of cylinders
(after Ngan et al. 2005) coated with the material, photographed by gonio's
renderer under a point light at many positions.

The camera is fixed; the light moves on a circle in the horizontal plane
through the camera, at an angle γ from the camera's direction (γ from
`gamma_min` to 178°; for a distant light and camera every pixel of one image
has θd ≈ γ/2, so the light positions sweep θd and the pixels of one image
sweep θh and φd). Each image is rendered by `gonio.render` (the `direct`
integrator: the point light's contribution, a box pixel filter, `spp` samples
per pixel over the pixel's footprint), then read by the `Sensor` (shot and read
noise, full well, bracketed exposures per image).

Pixels become BRDF samples through the known geometry: the ray through a
pixel's centre meets the analytic shape at p with normal n (the sphere's
(p − c)/R, the cylinder's radial direction), wo = toward the camera,
wi = toward the light, and

    f = L · d² / (I · cos θi)      (L: pixel radiance, I: the light's intensity, d = |light − p|).

Pixels whose footprint is not wholly on the shape (all four corner rays must
hit the same shape away from its ends), with θi or θo beyond `max_angle`, or
in the shadow of another shape are dropped. The readings are binned into MERL's
(θh, θd, φd) (`result.merl_from_scattered`). The shapes' shading frames are
the renderer's; only isotropic materials are meaningful here.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from .instrument import _frame
from .noise import Sensor


@dataclass
class Rig:
    resolution: int = 160          # image width in pixels
    spp: int = 16                  # renderer samples per pixel (over the pixel's footprint)
    lights: int = 24               # light positions
    gamma_min: float = math.radians(4.0)   # smallest camera-light angle (the light must not block the lens)
    distance: float = 25.0         # camera and light distance from the centre, in shape radii
    max_angle: float = math.radians(80.0)
    light_speed: float = math.radians(20.0)   # rad/s of the light's arm
    settle: float = 0.3

    def __post_init__(self):
        if int(self.resolution) != self.resolution or self.resolution < 16:
            raise ValueError(f"image setup: 'resolution' must be an integer ≥ 16, got {self.resolution!r}")
        if int(self.lights) != self.lights or self.lights < 1:
            raise ValueError(f"image setup: 'lights' must be an integer ≥ 1, got {self.lights!r}")
        if int(self.spp) != self.spp or self.spp < 1:
            raise ValueError(f"image setup: 'spp' must be an integer ≥ 1, got {self.spp!r}")
        if not (0 < self.gamma_min < math.radians(170)):
            raise ValueError(f"image setup: 'gamma_min' must be in (0, 170°), got {self.gamma_min!r}")
        if not (self.distance > 3):
            raise ValueError(f"image setup: 'distance' must exceed 3 radii, got {self.distance!r}")

    def gammas(self):
        return np.linspace(self.gamma_min, math.radians(178.0), int(self.lights))


# ---------------------------------------------------------------- shapes

class _Sphere:
    def __init__(self, center=(0.0, 0.0, 0.0), radius=1.0):
        self.c, self.r = np.asarray(center, float), float(radius)

    def scene(self, bsdf_dict, folder):
        return {"type": "sphere", "center": self.c.tolist(), "radius": self.r, "bsdf": bsdf_dict}

    def hit(self, o, d):
        """(t, normal, ok) of rays o + t d (d unit)."""
        oc = o - self.c
        b = np.sum(oc * d, -1)
        c = np.sum(oc * oc, -1) - self.r ** 2
        disc = b * b - c
        ok = disc > 0
        t = -b - np.sqrt(np.maximum(disc, 0))
        ok &= t > 0
        p = o + t[..., None] * d
        return t, (p - self.c) / self.r, ok


class _Cylinder:
    def __init__(self, center, axis, radius, half_length, segments=256):
        self.c = np.asarray(center, float)
        a = np.asarray(axis, float)
        self.a = a / np.linalg.norm(a)
        self.r, self.h, self.segments = float(radius), float(half_length), int(segments)

    def scene(self, bsdf_dict, folder):
        path = os.path.join(folder, f"cyl-{id(self)}.ply")
        _write_cylinder_ply(path, self.c, self.a, self.r, self.h, self.segments)
        return {"type": "ply", "filename": path, "bsdf": bsdf_dict}

    def hit(self, o, d, end_margin=0.1):
        oc = o - self.c
        da = np.sum(d * self.a, -1)
        oa = np.sum(oc * self.a, -1)
        dp = d - da[..., None] * self.a
        op = oc - oa[..., None] * self.a
        A = np.sum(dp * dp, -1)
        B = np.sum(dp * op, -1)
        C = np.sum(op * op, -1) - self.r ** 2
        disc = B * B - A * C
        ok = (disc > 0) & (A > 1e-12)
        t = (-B - np.sqrt(np.maximum(disc, 0))) / np.where(A > 1e-12, A, 1)
        ok &= t > 0
        p = o + t[..., None] * d
        s = np.sum((p - self.c) * self.a, -1)
        ok &= np.abs(s) < self.h * (1 - end_margin)
        n = (p - self.c) - s[..., None] * self.a
        n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
        return t, n, ok


def _write_cylinder_ply(path, c, a, r, h, seg):
    """An open cylinder as an ASCII PLY with the analytic normals at its vertices."""
    a = np.asarray(a, float)
    u = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    phi = np.arange(seg) * 2 * np.pi / seg
    ring = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    verts, norms = [], []
    for s in (-h, h):
        verts.append(c + s * a + r * ring)
        norms.append(ring)
    verts, norms = np.concatenate(verts), np.concatenate(norms)
    faces = []
    for k in range(seg):
        k1 = (k + 1) % seg
        faces.append((k, k1, seg + k1))
        faces.append((k, seg + k1, seg + k))
    lines = ["ply", "format ascii 1.0", f"element vertex {len(verts)}", "property float x", "property float y",
             "property float z", "property float nx", "property float ny", "property float nz",
             f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(f"{x:.7g}" for x in (*p, *n)) for p, n in zip(verts, norms)]
    lines += [f"3 {i} {j} {k}" for i, j, k in faces]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def sphere_shapes():
    return [_Sphere()], 1.0, (1, 1)


def cylinder_shapes():
    """Three cylinders stacked vertically (no mutual shadows from a light in the horizontal plane), axes in the
    image plane at 0°, 60° and 120° (their normals sweep three different great circles)."""
    shapes = []
    for k, ang in enumerate((0.0, 60.0, 120.0)):
        a = math.radians(ang)
        shapes.append(_Cylinder(center=(0.0, 0.0, (1 - k) * 3.0), axis=(math.cos(a), 0.0, math.sin(a)), radius=0.5,
                                half_length=1.0))
    return shapes, 4.5, (1, 3)   # half-height of the view, aspect (w : h)


# ---------------------------------------------------------------- acquisition

def _bsdf_dict(bsdf):
    if isinstance(bsdf, dict):
        return dict(bsdf)
    p = getattr(bsdf, "params", None)
    if isinstance(p, dict) and "type" in p:
        return p
    raise TypeError("an image-based setup renders the material: pass a BSDF dictionary or a gonio.BSDF")


def photograph(bsdf, setup: str, rig: Rig, sensor: Sensor, rng: np.random.Generator, progress=None):
    """Render and read every light position; returns the pixel readings (wi, wo, value, sigma, truth) and the time."""
    from ..render import look_at, render

    shapes, half, aspect = sphere_shapes() if setup == "sphere" else cylinder_shapes()
    D = rig.distance
    cam = np.array([0.0, -D, 0.0])      # camera on −y looking at the origin, z up
    w = int(rig.resolution)
    hgt = int(round(w * aspect[1] / aspect[0]))
    tan_y = 1.08 * half / math.sqrt(D * D - half * half)
    tan_x = tan_y * w / hgt
    fov_x = math.degrees(2 * math.atan(tan_x))
    to_world = look_at(cam, [0, 0, 0], [0, 0, 1])
    M = np.asarray(to_world)
    left, up, fwd = M[:3, 0], M[:3, 1], M[:3, 2]

    def rays(sx, sy):
        d = ((1 - 2 * sx)[..., None] * tan_x * left + (1 - 2 * sy)[..., None] * tan_y * up + fwd)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    jj, ii = np.meshgrid(np.arange(w), np.arange(hgt))
    centre = rays((jj + 0.5) / w, (ii + 0.5) / hgt)
    o = np.broadcast_to(cam, centre.shape)
    # which shape each pixel's centre and corners see (nearest hit), normal at the centre
    best_t = np.full(centre.shape[:2], np.inf)
    which = np.full(centre.shape[:2], -1)
    normal = np.zeros(centre.shape)
    for k, s in enumerate(shapes):
        t, n, ok = s.hit(o, centre)
        closer = ok & (t < best_t)
        best_t = np.where(closer, t, best_t)
        which = np.where(closer, k, which)
        normal = np.where(closer[..., None], n, normal)
    full = which >= 0
    for cx, cy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        d = rays((jj + cx) / w, (ii + cy) / hgt)
        seen = np.full(which.shape, -1)
        bt = np.full(which.shape, np.inf)
        for k, s in enumerate(shapes):
            t, _, ok = s.hit(o, d)
            closer = ok & (t < bt)
            bt = np.where(closer, t, bt)
            seen = np.where(closer, k, seen)
        full &= seen == which
    p = cam + np.where(full, best_t, 0.0)[..., None] * centre
    wo_world = -centre
    bdict = _bsdf_dict(bsdf)
    out = {"wi": [], "wo": [], "value": [], "sigma": [], "truth_pixel": [], "exposure": [], "saturated": []}
    total_time, moving, prev_gamma = 0.0, 0.0, 0.0
    intensity = D * D                      # irradiance 1 at the centre at normal incidence
    with tempfile.TemporaryDirectory(prefix="gonio-acquire-") as folder:
        shape_dicts = {f"shape{k}": s.scene(bdict, folder) for k, s in enumerate(shapes)}
        for li, g in enumerate(rig.gammas()):
            # camera direction from the centre is −y; the light turns by γ about z
            light = D * np.array([math.sin(g), -math.cos(g), 0.0])
            scene = {"type": "scene",
                     "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0},
                     "sensor": {"type": "perspective", "fov": fov_x, "fov_axis": "x", "to_world": to_world,
                                "near_clip": 0.01, "far_clip": 4 * D,
                                "film": {"type": "hdrfilm", "width": w, "height": hgt, "rfilter": {"type": "box"}},
                                "sampler": {"type": "independent", "sample_count": int(rig.spp)}},
                     "light": {"type": "point", "position": light.tolist(), "intensity": [intensity] * 3},
                     **shape_dicts}
            img = np.asarray(render(scene, seed=int(rng.integers(2 ** 31))), dtype=np.float64)
            to_l = np.where(full[..., None], light - p, 1.0)      # pixels off the shapes: any finite value
            dist = np.linalg.norm(to_l, axis=-1)
            wi_world = to_l / dist[..., None]
            ci = np.sum(wi_world * normal, -1)
            co = np.sum(wo_world * normal, -1)
            keep = full & (ci > math.cos(rig.max_angle)) & (co > math.cos(rig.max_angle))
            # shadows cast by another shape
            for k, s in enumerate(shapes):
                t, _, ok = s.hit(p + 1e-4 * normal, wi_world)
                keep &= ~(ok & (which != k))
            est, sig, t_used, taken, sat = sensor.read(img[keep], rng)
            scale = (dist[keep] ** 2 / (intensity * ci[keep]))[:, None]
            n_ = normal[keep]
            # local frame: z = n, x = any tangent (isotropic materials)
            s_, t_ = _frame(n_)
            def loc(v):
                return np.stack([np.sum(v * s_, -1), np.sum(v * t_, -1), np.sum(v * n_, -1)], -1)
            out["wi"].append(loc(wi_world[keep]))
            out["wo"].append(loc(wo_world[keep]))
            out["value"].append(est * scale)
            out["sigma"].append(sig * scale)
            out["truth_pixel"].append(img[keep] * scale)
            out["exposure"].append(t_used)
            out["saturated"].append(sat)
            exposure_time = float(sensor.time(np.array([taken.max() if taken.size else 1]))[0])
            move = abs(g - prev_gamma) / rig.light_speed + rig.settle
            total_time += move + exposure_time
            moving += move
            prev_gamma = g
            if progress is not None:
                progress(1)
    res = {k: np.concatenate(v) if v else np.zeros((0, 3)) for k, v in out.items()}
    res["images"] = int(rig.lights)
    res["pixels_per_image"] = float(len(res["wi"]) / max(rig.lights, 1))
    res["time_moving"] = moving
    return res, total_time
