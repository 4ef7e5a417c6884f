"""Bidirectional texture functions measured by the virtual gonio-reflectometer.

    >>> import gonio, gonio.btf as btf, gonio.microsurface as ms
    >>> h = ms.heightfield("woven", 256, threads=4, amplitude=0.04)
    >>> btf.measure(h, {"type": "diffuse", "reflectance": 0.8}, "weave.gbtf", nu=16, nv=16)
    >>> b = gonio.load({"type": "btf", "filename": "weave.gbtf"})         # per texel, at Context.uv
    >>> a = gonio.load({"type": "tabulated", "filename": "weave.gbtf"})   # texel average: a BRDF

File format (`.gbtf`, version 1, little-endian; crates/gonio/src/microsurface/btf_file.rs):
magic 'GONIOBTF', u32 version, u32 nu, nv, ni, no, u32 channels (3), u32
description length L, L bytes of UTF-8 JSON, then nu·nv·ni²·no²·3 float32 f
values (sr⁻¹), index ((t·ni² + i)·no² + o)·3 + c, t = tv·nu + tu; i, o are
bins of the equal-projected-solid-angle concentric grids (see
gonio.microsurface.grid_centers).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from . import _core
from .microsurface import _heights


def measure(h, facet, filename, *, ni: int = 8, no: int = 8, nu: int = 8, nv: int = 8, rays: int = 200_000, max_bounces: int = 100, seed: int = 1, description: str = "") -> None:
    """Trace `rays` rays per incident bin onto the tile of height field `h`
    (facets: a mirror or a BSDF dictionary, see gonio.microsurface) and write
    the per-texel table to `filename` (temporary file, then rename)."""
    desc = description or json.dumps({"made_by": "gonio.btf.measure", "facet": dict(facet), "ni": ni, "no": no, "nu": nu, "nv": nv, "rays": rays, "seed": seed, "n": int(np.asarray(h).shape[0])})
    _core.measure_btf(_heights(h), dict(facet), str(filename), int(ni), int(no), int(nu), int(nv), int(rays), int(max_bounces), int(seed), desc)


@dataclass(frozen=True)
class Table:
    """A .gbtf file in memory: data[tv, tu, i, o, c]."""

    nu: int
    nv: int
    ni: int
    no: int
    data: np.ndarray
    description: str

    @property
    def meta(self) -> dict:
        try:
            return json.loads(self.description)
        except json.JSONDecodeError:
            return {}

    def average(self) -> np.ndarray:
        """The texel average (ni², no², 3): the BRDF 'tabulated' uses (before symmetrizing)."""
        return self.data.mean(axis=(0, 1))


def read(filename) -> Table:
    """Read a .gbtf file; ValueError naming the file and the reason if it is malformed."""
    hdr, flat = _core.read_btf(str(filename))
    nu, nv, ni, no = hdr["nu"], hdr["nv"], hdr["ni"], hdr["no"]
    return Table(nu, nv, ni, no, flat.reshape(nv, nu, ni * ni, no * no, 3), hdr["description"])


def write(filename, table: Table) -> None:
    """Write a Table (validated: finite, ≥ 0)."""
    data = np.ascontiguousarray(table.data, dtype=np.float32).ravel()
    _core.write_btf(str(filename), table.nu, table.nv, table.ni, table.no, data, table.description)


def image(bsdf, wi, wo, nu: int, nv: int) -> np.ndarray:
    """f(wi, wo) · cos θi per texel of a 'btf' BSDF (the reflected radiance under
    unit irradiance from wi), shape (nv, nu, 3). Evaluated by the core at each texel centre."""
    tu, tv = np.meshgrid((np.arange(nu) + 0.5) / nu, (np.arange(nv) + 0.5) / nv)
    uv = np.stack([tu, tv], -1)
    return bsdf.eval(wi, wo, uv) * max(float(np.asarray(wi)[2]), 0.0)


def plot(filename, directions=None, out=None):
    """The BTF's texels at several (θi, θo, φo) configurations (degrees), as images."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ._bsdf import load

    tab = read(filename)
    b = load({"type": "btf", "filename": str(filename)})  # evaluated by the core, bilinear in directions
    directions = directions or [(0, 0, 0), (45, 0, 0), (45, 45, 180), (70, 30, 180), (70, 70, 0), (30, 60, 90)]
    fig, axes = plt.subplots(1, len(directions), figsize=(2.4 * len(directions), 2.8), squeeze=False)

    def d(t, p):
        t, p = np.radians(t), np.radians(p)
        return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])

    imgs = [image(b, d(ti, 0), d(to, po), tab.nu, tab.nv) for ti, to, po in directions]
    vmax = max(float(np.percentile(i, 99.5)) for i in imgs) or 1.0
    for ax, img, (ti, to, po) in zip(axes[0], imgs, directions):
        ax.imshow(np.clip(img / vmax, 0, 1) ** (1 / 2.2), origin="lower", interpolation="nearest")
        ax.set_title(f"θi {ti}°, θo {to}°, φo {po}°", fontsize=8)
        ax.set_axis_off()
    fig.suptitle(f"BTF {tab.nu}×{tab.nv} texels: f·cos θi per texel ({tab.meta.get('facet', {}).get('type', '?')} facets)", fontsize=9)
    fig.tight_layout()
    if out:
        from ._plotbase import save

        save(fig, out, dpi=110)
    return fig
