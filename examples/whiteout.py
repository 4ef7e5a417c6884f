"""White-out: snow-covered hills (diffuse, ρ = 0.8) under an overcast sky
lose their shape: a uniform sky lights every slope almost alike, and the
terrain vanishes into the sky. The same terrain under a low point light (a
sun-like lamp) regains its relief. Left: overcast; right: point light.

    python examples/whiteout.py [-o whiteout.png] [--spp 64]

The terrain is a procedural height field written as an OBJ file (smooth
vertex normals are recomputed by the loader, as Mitsuba does).
"""

import argparse
import importlib
import os
import tempfile

import numpy as np

import gonio

R = importlib.import_module("gonio.render")


def terrain_obj(path, n=96):
    s = np.linspace(-1, 1, n)
    X, Y = np.meshgrid(s, s)
    rng = np.random.default_rng(1)
    Z = np.zeros_like(X)
    for k in range(1, 6):  # a few octaves of smooth bumps
        a, b, ph = rng.normal(size=3)
        Z += 0.35 / k * np.sin(2.2 * k * (a * X + b * Y) + ph) * np.cos(1.7 * k * (b * X - a * Y) + ph)
    with open(path, "w") as f:
        for x, y, z in zip(X.ravel(), Y.ravel(), Z.ravel()):
            f.write(f"v {x * 6:.5f} {y * 6:.5f} {z:.5f}\n")
        for j in range(n - 1):
            for i in range(n - 1):
                a = j * n + i + 1
                f.write(f"f {a} {a + 1} {a + n + 1}\nf {a} {a + n + 1} {a + n}\n")


def scene(obj, lights, w, h, spp):
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 6},
        "sensor": {
            "type": "perspective",
            "fov": 50,
            "to_world": R.look_at((0, -9, 2.5), (0, 0, 0), (0, 0, 1)),
            "film": {"type": "hdrfilm", "width": w, "height": h},
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "snow": {"type": "obj", "filename": obj, "bsdf": {"type": "diffuse", "reflectance": 0.8}},
    }
    d.update(lights)
    return d


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="whiteout.png")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--width", type=int, default=320)
    a = ap.parse_args()
    h = a.width * 3 // 4
    with tempfile.TemporaryDirectory() as tmp:
        obj = os.path.join(tmp, "terrain.obj")
        terrain_obj(obj)
        overcast = {"sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}}
        lamp = {
            "sun": {"type": "point", "position": [-30, 10, 10], "intensity": {"type": "rgb", "value": [4000] * 3}},
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.05, 0.07, 0.1]}},
        }
        left = gonio.render(scene(obj, overcast, a.width, h, a.spp), progress=True)
        right = gonio.render(scene(obj, lamp, a.width, h, a.spp), progress=True)
    R.write_image(np.concatenate([left, right], axis=1), a.output)
    print(a.output)


if __name__ == "__main__":
    main()
