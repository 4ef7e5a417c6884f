"""A material-preview sphere for every model gonio has, as one contact sheet.

    python examples/material_preview.py [-o preview.png] [--spp 64] [--size 160]

Each model is rendered with its declared defaults on a sphere over a
checkerboard, lit by a large soft lamp and a dim sky (no files needed).
Models that need a file (measured data) are skipped.
"""

import argparse
import importlib

import numpy as np

import gonio

R = importlib.import_module("gonio.render")


def scene(bsdf, size, spp):
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "sensor": {
            "type": "perspective",
            "fov": 30,
            "to_world": R.look_at((0, -5, 2.2), (0, 0, 0.75), (0, 0, 1)),
            "film": {"type": "hdrfilm", "width": size, "height": size},
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "ball": {"type": "sphere", "center": [0, 0, 0.8], "radius": 0.8, "bsdf": bsdf},
        "floor": {
            "type": "rectangle",
            "to_world": np.diag([6, 6, 1, 1]).tolist(),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": {"type": "rgb", "value": [0.4] * 3},
                                                           "color1": {"type": "rgb", "value": [0.2] * 3},
                                                           "to_uv": np.diag([12, 12, 1, 1]).tolist()}},
        },
        "lamp": {"type": "rectangle", "to_world": [[1.5, 0, 0, -2], [0, 1.5, 0, -1], [0, 0, -1, 4], [0, 0, 0, 1]],
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [6, 6, 6]}}},
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.25, 0.3, 0.4]}},
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="material_preview.png")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--size", type=int, default=160)
    a = ap.parse_args()
    tiles, names = [], []
    for m in gonio.models():
        if any(p["kind"] == "file" for p in m["params"]):
            continue  # needs a data file (measured)
        bsdf = {"type": m["name"]}
        if m["nested"]:
            bsdf["inner"] = {"type": "diffuse", "reflectance": 0.6}
        try:
            tiles.append(gonio.render(scene(bsdf, a.size, a.spp), progress=True))
            names.append(m["name"])
        except ValueError as e:
            print(f"skipping {m['name']}: {e}")
    cols = min(4, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = np.zeros((rows * a.size, cols * a.size, 3), np.float32)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        sheet[r * a.size:(r + 1) * a.size, c * a.size:(c + 1) * a.size] = t
    R.write_image(sheet, a.output)
    print(f"{a.output}: {', '.join(names)} (left to right, top to bottom)")


if __name__ == "__main__":
    main()
