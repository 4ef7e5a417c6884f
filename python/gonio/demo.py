"""`gonio demo`: the lecture's facts about reflection, measured by gonio."""

from __future__ import annotations

import numpy as np


def add_parser(sub):
    p = sub.add_parser("demo", help="the lecture's facts and models, measured by gonio")
    return p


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


def run(args) -> int:
    import gonio

    print(f"gonio {gonio.__version__}: the lecture's facts, measured\n")
    for statement, figure in facts():
        print(f"  {statement:<62} {figure}")
    print("\nModels (f at θi = 30°, θo = 30° in the plane of incidence, mirror configuration):")
    wi = gonio.geometry.spherical(np.radians(30), np.pi)
    wo = gonio.geometry.spherical(np.radians(30), 0.0)
    rng = np.random.default_rng(1)
    for m in gonio.models():
        if m["nested"]:
            continue
        b = gonio.load({"type": m["name"]})
        f = b.eval(wi, wo)
        s = b.sample(np.broadcast_to(wo, (4096, 3)), rng.random((4096, 3)))
        mean_w = s.weight[s.valid].mean(axis=0) if s.valid.any() else np.zeros(3)
        print(f"  {m['name']:<18} f = ({f[0]:.4f}, {f[1]:.4f}, {f[2]:.4f})   mean sample weight (≈ albedo) = {mean_w[1]:.3f}")
    return 0
