"""Make the README's "beyond the BRDF" pictures and print the figures they show.

    python -m gonio.gallery.readme_figures docs/
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np


def main(outdir: str = "docs", which: str = "dipole,subsurface,lobes,ggx_lobes,slopes,energy,btf") -> int:
    from .. import btf, bssrdf, microsurface as ms

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    facts = {}
    which = set(which.split(","))
    if "dipole" in which:
        _dipole(out, facts)
    if "subsurface" in which:
        _subsurface(out, facts)
    if "slopes" in which:
        _slopes(out, facts)
    if "lobes" in which:
        ms.plot_lobes(alpha=0.5, filename=str(out / "microsurface_lobes.png"))
    if "ggx_lobes" in which:
        ms.plot_lobes(alpha=0.5, filename=str(out / "microsurface_lobes_ggx.png"), distribution="ggx")
    if "energy" in which:
        _energy(facts)
    if "btf" in which:
        _btf(out, facts)
    print(json.dumps(facts, indent=1))
    return 0


def _dipole(out, facts):
    from .. import bssrdf

    bssrdf.plot_profiles(filename=str(out / "bssrdf_dipole_profiles.png"))
    facts["dipole_total_rd"] = {n: [round(float(x), 4) for x in bssrdf.Dipole.preset(n).total_rd] for n in bssrdf.presets()}
    facts["dipole_mfp_mm"] = {n: [round(float(x), 3) for x in bssrdf.Dipole.preset(n).mfp] for n in bssrdf.presets()}


def _subsurface(out, facts):
    from .. import bssrdf
    from ..render import write_image

    img = bssrdf.render_lecture(material="skin1")
    write_image(img, str(out / "subsurface_vs_brdf.png"))
    d = bssrdf.Dipole.preset("skin1")
    facts["skin1_sphere_fraction"] = {f"{r} mm": [round(float(x), 4) for x in d.sphere_fraction(r)] for r in (2, 5, 20)}


def _slopes(out, facts):
    """Measured facet-slope histograms of the 'gaussian' and 'ggx' fields
    against the Beckmann and GGX slope densities (radial, per unit tan θm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import microsurface as ms
    from .._plotbase import save

    a = 0.4
    t = np.linspace(0, 6, 400)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for kind, name in (("gaussian", "Beckmann"), ("ggx", "GGX")):
        h = ms.heightfield(kind, 1024, alpha=a, corr=1.5, seed=11)
        s = ms.slope_sample(h, 4)
        r = np.hypot(s[:, 0], s[:, 1])
        for ax, log in zip(axes, (False, True)):
            c, e = np.histogram(r, np.linspace(0, 6, 121))
            mid = 0.5 * (e[1:] + e[:-1])
            ax.plot(mid, c / (len(r) * np.diff(e)), ".", ms=3, label=f"'{kind}' field, measured")
        facts[f"slopes_{kind}_median_tan"] = round(float(np.median(r)), 4)
    for ax, log in zip(axes, (False, True)):
        # Radial densities of |∇h| = tan θm: Beckmann 2t/α² e^(−t²/α²), GGX 2tα²/(α² + t²)².
        ax.plot(t, 2 * t / a**2 * np.exp(-t * t / a**2), "k--", lw=1, label="Beckmann")
        ax.plot(t, 2 * t * a**2 / (a**2 + t * t) ** 2, "k-", lw=1, label="GGX")
        ax.set_xlabel("tan θm = |∇h|")
        if log:
            ax.set_yscale("log")
            ax.set_ylim(1e-4, 5)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("density")
    fig.suptitle(f"Facet slopes of 1024² height fields, α = {a} (one facet in 16, all four triangle kinds)", fontsize=10)
    fig.tight_layout()
    save(fig, out / "microsurface_slopes.png", dpi=110)


def _energy(facts):
    from .. import microsurface as ms

    for dist, kind in (("beckmann", "gaussian"), ("ggx", "ggx")):
        rows = []
        for alpha in (0.1, 0.3, 0.5, 1.0):
            h = ms.heightfield(kind, 1024, alpha=alpha, corr=1.5, seed=4)
            for td in (0, 45, 70):
                t = np.radians(td)
                wi = [np.sin(t), 0, np.cos(t)]
                m = ms.simulate(h, {"type": "mirror"}, wi, grid=16, rays=500_000)
                ana = ms.analytic_bins(dist, alpha, wi, 16, sub=6).sum() * np.pi / 256
                rows.append({"alpha": alpha, "theta_i": td, "single_sim": round(float(m.energy_single[0]), 4), "single_smith": round(float(ana), 4),
                             "multi": round(float(m.energy_multi[0]), 4), "lost": int(m.lost)})
        facts[f"white_mirror_energy_{dist}"] = rows


def _btf(out, facts):
    from .. import btf, microsurface as ms

    h = ms.heightfield("woven", 128, threads=4, amplitude=0.15)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "weave.gbtf"
        btf.measure(h, {"type": "diffuse", "reflectance": [0.8, 0.55, 0.35]}, p, ni=6, no=6, nu=16, nv=16, rays=600_000)
        btf.plot(p, out=str(out / "btf_directions.png"))
        facts["btf_file_bytes"] = p.stat().st_size


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
