"""The demo: the lecture on reflection as a gallery of pictures, every
caption carrying figures gonio measures while it draws them.

`build(out)` (the command `gonio demo [--out DIR] [--quality draft|default|high]`) writes DIR/index.html
(default ./gonio-gallery) and one page per topic. Pages are built from
`gonio.models()`: a model that is not registered in this build (it arrives
with another issue) makes its figure a note, never a crash. Nothing outside
the project is needed: lighting is procedural (`gonio.plot.sky`); the
measured page fits the real RGL files of ../shared/data/measured when they
are there, and says so and fits a MERL table of its own when they are not.
"""

from __future__ import annotations

import os
import time

import numpy as np

from . import core as G

QUALITY = {
    # spp: sky samples per pixel; res: sphere pixels; n: albedo angles; recip: direction pairs;
    # rgl_files: how many real RGL files of ../shared the measured page fits
    "draft": dict(spp=4, res=64, n=7, recip=2000, lobe_n=241, slice_n=48, check_samples=20_000, scale=0.8, rgl_files=1),
    "default": dict(spp=16, res=150, n=13, recip=20000, lobe_n=481, slice_n=96, check_samples=100_000, scale=1.0, rgl_files=4),
    "high": dict(spp=64, res=300, n=31, recip=200000, lobe_n=721, slice_n=192, check_samples=1_000_000, scale=1.3, rgl_files=4),
}


def facts() -> list[tuple[str, str]]:
    """(statement, figure measured by gonio) pairs."""
    import gonio
    from gonio import fresnel, materials

    water = materials.ior("water")
    diamond = materials.ior("diamond")
    out = []
    r0 = fresnel.dielectric(1.0, water)
    r85 = fresnel.dielectric(np.cos(np.radians(85)), water)
    r89 = fresnel.dielectric(np.cos(np.radians(89.9)), water)
    out.append(("water seen from above reflects little", f"R(0°) = {r0:.4f}"))
    out.append(("water at grazing angles is a mirror", f"R(85°) = {r85:.3f}, R(89.9°) = {r89:.3f}"))
    tb = fresnel.brewster_angle(1.0, water)
    rs, rp = fresnel.dielectric_polarized(np.cos(tb), water)
    out.append(("Brewster's angle of water: reflected light is s-polarized", f"θB = {np.degrees(tb):.2f}°, Rp = {rp:.2e}, Rs = {rs:.4f}"))
    for name, eta in (("water", water), ("diamond", diamond)):
        tc = fresnel.critical_angle(eta, 1.0)
        out.append((f"critical angle of {name} (total internal reflection beyond)", f"θc = {np.degrees(tc):.2f}°"))
    for metal in ("Au", "Ag"):
        f0 = materials.metal_f0(metal)
        lum = float(np.dot(f0, [0.212671, 0.715160, 0.072169]))
        out.append((f"{'gold' if metal == 'Au' else 'silver'} F(0)", f"RGB = ({f0[0]:.3f}, {f0[1]:.3f}, {f0[2]:.3f}), luminance {lum:.2f}"))
    b = gonio.load({"type": "diffuse", "reflectance": 0.8})
    f = b.eval([0, 0, 1], gonio.geometry.spherical(0.7, 1.0))
    out.append(("Lambert (fresh snow, ρd = 0.8): f = ρd/π in every direction", f"f = {f[0]:.4f} sr⁻¹, π·f = {np.pi * f[0]:.4f}"))
    return out


def build(out: str, quality: str = "default", progress: bool = True):
    """Write the gallery into `out`; returns (path of index.html, [failed figures])."""
    if quality not in QUALITY:
        raise ValueError(f"'quality' must be one of {', '.join(QUALITY)}, got {quality!r}")
    q = QUALITY[quality]
    out = os.path.abspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise OSError(f"'{out}' exists and is not a folder")
    from .._atomic import building_folder
    from . import pages

    # built aside and moved into place: a full disk or Ctrl-C leaves `out` as it was
    with building_folder(out) as tmp:
        os.mkdir(os.path.join(tmp, "img"))
        gal = G.Gallery(tmp, q, quality)
        pages.plan(gal)
        t0 = time.perf_counter()
        gal.run(progress)
        gal.write(facts(), time.perf_counter() - t0)
    return os.path.join(out, "index.html"), gal.failures
