"""The pages of `gonio demo`, one function per topic of the lecture.

Each figure is a closure queued on the gallery; it returns (Figure, caption)
where the caption's numbers are measured from the very BSDFs drawn. Models
come from `gonio.models()`, so pages fill in as models are merged.
"""

from __future__ import annotations

import html

import numpy as np

from .. import _plotbase as pb
from .core import Missing, have, load, need

E = html.escape


def plan(g):
    from .acquisition import page as acquisition

    for fn in (brdf, lambert, mirror, refraction, fresnel_page, glossy, microfacet, anisotropy, retro, measured,
               acquisition, bssrdf, all_models):
        fn(g)


# ------------------------------------------------------------ measurements

def reciprocity(b, n, seed=0):
    """(worst relative error, f(wi, wo), f(wo, wi)) over n random pairs in the upper hemisphere."""
    rng = np.random.default_rng(seed)

    def dirs():
        u = rng.random((n, 2))
        z = 0.02 + 0.98 * u[:, 0]
        r = np.sqrt(1 - z**2)
        p = 2 * np.pi * u[:, 1]
        return np.stack([r * np.cos(p), r * np.sin(p), z], -1)

    wi, wo = dirs(), dirs()
    a = np.nan_to_num(np.asarray(b.eval(wi, wo), np.float64)) @ pb.LUMINANCE
    c = np.nan_to_num(np.asarray(b.eval(wo, wi), np.float64)) @ pb.LUMINANCE
    m = np.maximum(np.abs(a), np.abs(c))
    sel = m > 1e-6
    err = float(np.max(np.abs(a - c)[sel] / m[sel])) if sel.any() else 0.0
    return err, a, c


def albedo_curve(b, n):
    from .. import _albedo_est

    th = np.linspace(0, 89, n)
    R, T = _albedo_est.directional(b, np.radians(th))
    return th, R, T


def albedo_curve_out(b, n):
    from .. import _albedo_est

    th = np.linspace(0, 89, n)
    return _albedo_est.directional(b, np.radians(th), integrate="wo")


def energy_share(b, th_deg, beam=False):
    """(luminance, two-standard-error bar) of the share of the energy arriving from each θ in
    th_deg (x-z plane) that leaves: gonio.albedo(importance=True, component="all"), the estimator of
    `gonio check` (beam=True: ∫ f(wi, ·) |cos θo| dωo, the bound for a non-reciprocal BSDF)."""
    import gonio

    t = np.radians(np.asarray(th_deg, np.float64))
    wo = np.stack([np.sin(t), np.zeros_like(t), np.cos(t)], -1)
    obj = getattr(b, "obj", b)
    a = gonio.albedo(obj, wo, component="all", beam=True) if beam else gonio.albedo(obj, wo, component="all", importance=True)
    return np.asarray(a.value, np.float64) @ pb.LUMINANCE, np.max(np.atleast_2d(np.asarray(a.error, np.float64)), axis=-1)


def creates_energy(v, e) -> bool:
    """A verdict the estimate can carry: more than 1 by more than its error bar (and 1e-4)."""
    return bool(np.any(np.asarray(v) - np.asarray(e) > 1 + 1e-4))


# gonio's gold F(0) luminance (Rec.709 weights of its η + ik at the RGB primaries) is 0.80; the
# lecture's 0.82 comes from another data set and colour conversion. Said where the number is shown.
GOLD_NOTE = " (the lecture quotes 0.82; gonio's η + ik data for gold give 0.80 in linear Rec.709)"


def y(rgb) -> float:
    return float(np.asarray(rgb, np.float64) @ pb.LUMINANCE)


def name_of(b) -> str:
    return E(pb.label(b))


def loadable():
    """[(name, BSDF)] of every model that loads with its defaults (nested ones included: blendbsdf and
    twosided have default children), and notes for the rest."""
    import gonio

    ok, notes = [], []
    for m in gonio.models():
        try:
            ok.append((m["name"], pb.as_bsdf(gonio.load({"type": m["name"]}))))
        except (ValueError, TypeError, OSError) as e:
            notes.append(f"{m['name']}: does not load without parameters ({e})")
    return ok, notes


def made_files(g) -> dict:
    """{model: (dictionary, how the file was made)} for the file models, from files the gallery writes
    itself (it reads no data): a MERL table of rough copper, and a microsurface's tabulated BRDF and
    BTF traced by gonio.microsurface / gonio.btf. An RGL `.bsdf` needs a real measurement: none."""
    import os

    import gonio

    cache = g.__dict__.setdefault("_made_files", None)
    if cache is not None:
        return cache
    out = {}
    d = os.path.join(g.out, "data")
    os.makedirs(d, exist_ok=True)
    if have("merl") and have("roughconductor"):
        path = os.path.join(d, "gallery-copper.binary")
        gonio.measured.write_merl(gonio.load({"type": "roughconductor", "alpha": 0.2, "material": "Cu"}), path)
        out["merl"] = ({"type": "merl", "filename": path}, "a MERL table gonio wrote from roughconductor (Cu, α = 0.2)")
    if have("tabulated") or have("btf"):
        from .. import btf, microsurface as ms

        h = ms.heightfield("gaussian", 64, alpha=0.4, corr=1.5, seed=3)
        if have("tabulated"):
            path = os.path.join(d, "gallery-microsurface.gbtf")
            ms.measure_brdf(h, {"type": "mirror"}, path, n=6, rays=20000)
            out["tabulated"] = ({"type": "tabulated", "filename": path},
                                "the BRDF of a mirror-faceted Gaussian height field (α = 0.4) traced by gonio.microsurface, 6² × 6² bins, 20,000 rays per bin")
        if have("btf"):
            path = os.path.join(d, "gallery-microsurface-btf.gbtf")
            btf.measure(h, {"type": "mirror"}, path, ni=4, no=4, nu=4, nv=4, rays=5000)
            out["btf"] = ({"type": "btf", "filename": path}, "the BTF of the same height field traced by gonio.btf, 4 × 4 texels, 4² × 4² bins")
    g.__dict__["_made_files"] = out
    return out


def run_check(g, b):
    """gonio.check's report on b (cached per BSDF; sample counts from the gallery's quality)."""
    import gonio

    key = pb.label(b)
    cache = g.__dict__.setdefault("_checks", {})
    if key not in cache:
        n = g.q["check_samples"]
        obj = getattr(b, "obj", b)  # a user object goes to gonio.check as itself
        cache[key] = gonio.check(obj, samples=n, consistency_samples=n, furnace_samples=n, plots=False)
    return cache[key]


def check_rows(rep, label):
    return [(label, r.name, r.verdict, r.figure_text, r.details) for r in rep.rows]


def first(*names):
    for n in names:
        if have(n):
            return n
    return None


def models_with(*params, anisotropic=None):
    import gonio

    out = []
    for m in gonio.models():
        have_p = {p["name"] for p in m["params"]}
        if all(p in have_p for p in params) and not m["nested"] and (anisotropic is None or m["anisotropic"] == anisotropic):
            out.append(m)
    return out


def decl(model_name, param):
    import gonio

    for p in gonio.model(model_name)["params"]:
        if p["name"] == param:
            return p
    raise Missing(f"model '{model_name}' has no parameter '{param}'")


# ------------------------------------------------------------------- pages

def brdf(g):
    from .. import plot

    p = g.page("brdf", "The BRDF and its properties",
               "The BRDF f(ω<sub>i</sub> → ω<sub>o</sub>) is reflected radiance per unit incident irradiance (sr⁻¹). "
               "Its lobe, drawn for four viewing directions, shows where a surface sends light. A physically plausible "
               "BRDF obeys Helmholtz reciprocity, f(ω<sub>i</sub>, ω<sub>o</sub>) = f(ω<sub>o</sub>, ω<sub>i</sub>), and "
               "conserves energy: its directional albedo ρ(ω<sub>o</sub>) = ∫ f cos θ<sub>i</sub> dω<sub>i</sub> ≤ 1. "
               "Both are checked live below, for every model of this build.")
    q = g.q

    def lobes():
        glossy = first("phong", "roughconductor", "blinn_phong", "ward", "cook_torrance")
        ds = [{"type": "diffuse", "reflectance": 0.5}]
        if glossy:
            ds.append({"type": glossy})
        ds.append({"type": "conductor", "material": "Au"})
        bs = [load(d) for d in ds]
        fig = plot.lobe(bs, size=g.size(1000, 320), n=q["lobe_n"])
        wo = np.array([-np.sin(np.radians(30)), 0, np.cos(np.radians(30))])
        parts = []
        for b in bs:
            wi_m = np.array([-wo[0], 0, wo[2]])
            f = y(b.eval(wi_m, wo))
            d = pb.delta_lobes(b, wo)
            parts.append(f"{name_of(b)}: f(mirror, θo = 30°) = {f:.4g} sr⁻¹" +
                         (f", delta lobe carrying {y(d[0][1]):.3f} of the light" if d else ""))
        cap = ("BRDF lobes in the plane of incidence for θo = 0°, 30°, 60°, 80° (radius = f over the direction ω<sub>i</sub>; "
               "δ arrows: ideal specular lobes, length = share of light). Measured: " + "; ".join(parts) + "."
               + ("" if glossy else " (No glossy model in this build yet.)"))
        return fig, cap

    def recip():
        ms, notes = loadable()
        plt = pb.mpl()
        fig = pb.figure(g.size(760, 460))
        ax = fig.add_subplot(1, 1, 1)
        parts = []
        for name, b in ms:
            if not (int(b.flags) & 0xC):  # delta lobes only: f = 0, nothing to compare
                parts.append(f"{E(name)}: delta only (f = 0)")
                continue
            err, a, c = reciprocity(b, q["recip"])
            ax.loglog(np.maximum(a, 1e-5), np.maximum(c, 1e-5), ".", ms=2, label=f"{name}: worst {err:.1e}")
            verdict = "reciprocal" if err < 1e-3 else "<b class=fail>NOT reciprocal</b>"
            parts.append(f"{E(name)}: worst relative error {err:.2e} ({verdict})")
        ax.plot([1e-5, 1e3], [1e-5, 1e3], color="0.5", lw=0.8)
        ax.set_xlabel("f(wi, wo) (luminance, sr⁻¹)")
        ax.set_ylabel("f(wo, wi)")
        ax.set_title(f"Helmholtz reciprocity over {q['recip']} random direction pairs", fontsize=10)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, markerscale=4)
        fig.tight_layout()
        return fig, "Reciprocity, checked live: each dot is one random pair of directions; on the diagonal f is symmetric. " + "; ".join(parts) + "."

    def energy():
        import gonio

        ms, _ = loadable()
        bs = [b for _, b in ms]
        data = {}
        fig = plot.albedo(bs, labels=[n for n, _ in ms], size=g.size(860, 460), n=q["n"], data=data)
        parts = []
        plausible = {m["name"]: m["plausible"] for m in gonio.models()}
        for (name, b), (label, (th, R, T)) in zip(ms, data.items()):
            v, e = energy_share(b, th)
            k = int(np.argmax(v - e))
            bad = creates_energy(v, e)
            extra = ""
            if not plausible.get(name, True):  # not reciprocal: ρ(wo) is not the energy bound, integrate over wo too
                vo, eo = energy_share(b, th, beam=True)
                j = int(np.argmax(vo - eo))
                extra = f", ∫ f cos θo dωo = {vo[j]:.4f} ± {eo[j]:.1g} at θi = {th[j]:.0f}°"
                bad = bad or creates_energy(vo, eo)
            parts.append(f"{E(name)}: max ρ = {v[k]:.4f} ± {e[k]:.1g} at θo = {th[k]:.0f}°{extra} "
                         f"({'conserves energy' if not bad else '<b class=fail>creates energy</b>'})")
        return fig, ("Energy conservation, checked live: directional albedo (reflection, and transmission where the BSDF "
                     "transmits) against the viewing angle. The verdicts use gonio.albedo(importance=True), the share of the "
                     "energy arriving from θ that leaves (± two standard errors; \"creates energy\" only beyond the error bar): "
                     + "; ".join(parts) + ".")

    def checks():
        rows = []
        names = [n for n in ("diffuse", "phong", "phong_original", "roughconductor") if have(n)]
        for n in names:
            rows += check_rows(run_check(g, load({"type": n})), n)
        return [("text", "<h2>gonio.check, run live</h2>"), ("table", ("model", "check", "verdict", "figure", "details"), rows)]

    g.figure(p, "lobes", lobes)
    g.figure(p, "reciprocity", recip)
    g.figure(p, "energy", energy)
    g.later(p, "check", checks)


def lambert(g):
    from .. import materials, plot

    p = g.page("lambert", "Lambert and albedo presets",
               "An ideal diffuse (Lambertian) surface has the constant BRDF f = ρ<sub>d</sub>/π: it looks equally bright "
               "from every direction. Its albedo ρ<sub>d</sub> spans fresh snow (0.8) to the ocean (0.03). Under an overcast "
               "sky the radiance of snow is ρ<sub>d</sub>·L<sub>sky</sub> whatever its orientation: shapes vanish (white-out); "
               "a point light brings them back.")
    q = g.q
    presets = [("fresh snow", materials.albedo("fresh snow")), ("grass", materials.albedo("grass")), ("ocean", materials.albedo("ocean"))]

    def lobes():
        bs = [load({"type": "diffuse", "reflectance": list(map(float, a))}) for _, a in presets]
        fig = plot.lobe(bs, labels=[n for n, _ in presets], size=g.size(1000, 320), n=q["lobe_n"])
        parts = []
        for (n, a), b in zip(presets, bs):
            rng = np.random.default_rng(1)
            d = rng.normal(size=(2000, 3))
            d[:, 2] = np.abs(d[:, 2])
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            f = np.asarray(b.eval(d, d[::-1]), np.float64) @ pb.LUMINANCE
            parts.append(f"{n}: π·f = {np.pi * f.mean():.4f} (spread over 2000 direction pairs {np.pi * (f.max() - f.min()):.1e})")
        return fig, "Lambert lobes are half-circles: f = ρ/π for every pair of directions. Measured: " + "; ".join(parts) + "."

    def bars():
        names = list(materials.ALBEDO)
        plt = pb.mpl()
        fig = pb.figure(g.size(900, 420))
        ax = fig.add_subplot(1, 1, 1)
        vals = []
        for i, n in enumerate(names):
            a = materials.albedo(n)
            b = load({"type": "diffuse", "reflectance": list(map(float, a))})
            from .. import _albedo_est

            r, _ = _albedo_est.estimate(b, np.array([0.0, 0.0, 1.0]), n_samples=1024)
            vals.append((n, r))
            ax.bar(i, y(r), color=np.clip(r, 0, 1) ** (1 / 2.2), edgecolor="0.3")
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=60, ha="right", fontsize=7)
        ax.set_ylabel("albedo ρ(0°), measured")
        ax.set_ylim(0, 1)
        ax.set_title("the lecture's albedo presets (bar colour: the RGB albedo)", fontsize=10)
        fig.tight_layout()
        sel = {n: r for n, r in vals}
        parts = [f"{n} {y(sel[n]):.3f}" for n in ("fresh snow", "grass", "ocean", "notebook paper") if n in sel]
        return fig, f"Every albedo preset of gonio.materials as a diffuse BSDF, its albedo integrated by gonio: " + ", ".join(parts) + "."

    def whiteout():
        from ..plot import sphere, _to_srgb

        fig = pb.figure(g.size(900, 640))
        rows = []
        for i, (n, a) in enumerate(presets):
            b = load({"type": "diffuse", "reflectance": list(map(float, a))})
            img_o, mask = sphere(b, q["res"], light="environment", spp=max(2, q["spp"] // 4), environment=lambda d: np.ones(d.shape))
            img_p, _ = sphere(b, q["res"], light="point", light_dir=[0.8, -0.35, 0.5])
            img_p[~mask] = 1.0
            for j, (img, lab) in enumerate(((img_o, "overcast sky"), (img_p, "point light"))):
                ax = fig.add_subplot(2, 3, 1 + i + 3 * j)
                ax.imshow(_to_srgb(img))
                ax.set_xticks([])
                ax.set_yticks([])
                L = img[mask] @ pb.LUMINANCE
                ax.set_title(f"{n}, {lab}\nmean L = {L.mean():.3f}, contrast {L.std() / max(L.mean(), 1e-9):.3f}", fontsize=8)
                rows.append((n, lab, L.mean(), L.std() / max(L.mean(), 1e-9)))
        fig.subplots_adjust(left=0.02, right=0.98, top=0.92, bottom=0.02, wspace=0.05, hspace=0.2)
        ov = [r for r in rows if r[1] == "overcast sky"]
        pt = [r for r in rows if r[1] == "point light"]
        cap = ("White-out: diffuse spheres under a uniform overcast sky of radiance 1 (top) and under a point light (bottom), "
               "on a white background. Measured under the sky: " + ", ".join(f"{r[0]} L = {r[2]:.3f} (contrast std/mean {r[3]:.1e})" for r in ov)
               + " — the radiance is ρ<sub>d</sub>·L<sub>sky</sub> everywhere, so the sphere disappears; under the point light the contrast is "
               + ", ".join(f"{r[3]:.2f}" for r in pt) + ".")
        return fig, cap

    g.figure(p, "lobes", lobes)
    g.figure(p, "presets", bars)
    g.figure(p, "whiteout", whiteout)


def mirror(g):
    from .. import plot

    p = g.page("mirror", "The ideal mirror",
               "A perfectly smooth surface reflects all light into the mirror direction ω<sub>r</sub> = (−x, −y, z): a delta "
               "lobe, with f = 0 in every other direction. A metal reflects a fraction F(θ) given by its complex index of refraction.")
    q = g.q

    def lobes():
        ds = [{"type": "conductor"}, {"type": "conductor", "material": "Au"}, {"type": "conductor", "material": "Ag"}]
        bs = [load(d) for d in ds]
        fig = plot.lobe(bs, size=g.size(1000, 320), n=q["lobe_n"])
        parts = []
        for b in bs:
            vals = []
            for t in (0, 60, 85):
                wo = np.array([-np.sin(np.radians(t)), 0, np.cos(np.radians(t))])
                d = pb.delta_lobes(b, wo)
                ang = np.degrees(np.arctan2(d[0][0][0], d[0][0][2]))
                vals.append(f"θo = {t}°: δ at {ang:+.1f}°, R = {y(d[0][1]):.3f}")
            parts.append(f"{name_of(b)}: " + ", ".join(vals))
        return fig, "Mirror lobes are single arrows at the mirror angle. Measured: " + "; ".join(parts) + "."

    def spheres():
        bs = [load({"type": "conductor"}), load({"type": "conductor", "material": "Au"})]
        data = {}
        fig = plot.appearance(bs, size=g.size(900, 560), res=q["res"], spp=q["spp"], data=data)
        return fig, ("Mirror spheres: under a point light only its tiny highlight shows (the light is a disk of 3.4°); "
                     "under the sky the sphere is a picture of its surroundings. Mean radiance measured: "
                     + ", ".join(f"{E(k[0])} ({k[1]}) {v:.3f}" for k, v in data.items()) + ".")

    g.figure(p, "lobes", lobes)
    g.figure(p, "spheres", spheres)


def refraction(g):
    from .. import fresnel as fr, materials, plot

    p = g.page("refraction", "Refraction and Snell's window",
               "At a smooth dielectric light is reflected (Fresnel R) or refracted by Snell's law, η<sub>i</sub> sin θ<sub>i</sub> = "
               "η<sub>t</sub> sin θ<sub>t</sub>. Seen from below, the whole sky is squeezed into a cone of half-angle θ<sub>c</sub> "
               "(Snell's window); beyond it total internal reflection shows the water's depths.")
    q = g.q
    water = materials.ior("water")

    def lobes():
        ds = [{"type": "dielectric", "int_ior": "water"}, {"type": "dielectric", "int_ior": "bk7"}]
        bs = [load(d) for d in ds]
        fig = plot.lobe(bs, labels=["water", "glass (BK7)"], size=g.size(1000, 360), n=q["lobe_n"])
        parts = []
        for b, eta, n in zip(bs, (water, materials.ior("bk7")), ("water", "glass")):
            t = 60.0
            wo = np.array([-np.sin(np.radians(t)), 0, np.cos(np.radians(t))])
            d = [x for x in pb.delta_lobes(b, wo) if x[0][2] < 0]
            tt = np.degrees(np.arccos(-d[0][0][2]))
            snell = np.degrees(np.arcsin(np.sin(np.radians(t)) / eta))
            parts.append(f"{n}: at θo = 60° the refracted ray is at θt = {tt:.3f}° (Snell: {snell:.3f}°), carrying T = {y(d[0][1]):.3f}")
        return fig, "Reflection and refraction lobes of water and glass (both delta). Measured: " + "; ".join(parts) + "."

    def window():
        from ..plot import sky, _to_srgb

        b = load({"type": "dielectric", "int_ior": "water"})
        res = q["res"] * 2
        gx = (np.arange(res) + 0.5) / res * 2 - 1
        X, Y = np.meshgrid(gx, -gx)
        r = np.hypot(X, Y)
        m = r < 1
        th = r[m] * np.pi / 2  # equidistant fisheye looking straight up
        ph = np.arctan2(Y[m], X[m])
        up = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1)
        wo = -up  # from the surface toward the diver below
        deep = np.array([0.01, 0.05, 0.08])
        acc = np.zeros((m.sum(), 3))
        k = 8
        for s in range(k):
            u = np.stack([np.full(len(wo), (s + 0.5) / k), np.full(len(wo), 0.5), np.full(len(wo), 0.5)], -1)
            rec = b.sample(wo, u)
            wi = np.asarray(rec.wi, np.float64)
            w = np.asarray(rec.weight, np.float64)
            acc += w * np.where((wi[:, 2] > 0)[:, None], sky(wi), deep)
        img = np.zeros((res, res, 3))
        img[m] = 0.6 * acc / k  # exposure: radiance entering water is η² brighter
        # the window's edge measured from the BSDF: the largest angle at which it still refracts
        ts = np.radians(np.linspace(30, 70, 4001))
        wos = np.stack([np.sin(ts), np.zeros_like(ts), -np.cos(ts)], -1)
        rec = b.sample(wos, np.stack([np.full(len(ts), 0.999999), np.full(len(ts), .5), np.full(len(ts), .5)], -1))
        tr = np.asarray(rec.wi)[:, 2] > 0
        edge = np.degrees(ts[tr].max())
        tc = np.degrees(fr.critical_angle(water, materials.ior("air")))
        fig = pb.figure(g.size(900, 420))
        ax = fig.add_subplot(1, 2, 1)
        ax.imshow(_to_srgb(img))
        circ = pb.mpl().Circle((res / 2 - 0.5, res / 2 - 0.5), edge / 90 * res / 2, fill=False, color="w", ls="--", lw=0.8)
        ax.add_patch(circ)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title("looking straight up from under water (fisheye)", fontsize=8)
        ax2 = fig.add_subplot(1, 2, 2)
        thd = np.linspace(0, 89.9, 500)
        R = fr.dielectric(-np.cos(np.radians(thd)), water / materials.ior("air"))
        ax2.plot(thd, 1 - R, label="T from below")
        ax2.plot(thd, R, label="R from below")
        ax2.axvline(edge, color="tab:orange", ls="-.", lw=1)
        ax2.text(edge, 0.5, f" window edge {edge:.2f}°", color="tab:orange", fontsize=8)
        ax2.set_xlabel("angle from the zenith seen by the diver (°)")
        ax2.legend(fontsize=8)
        ax2.grid(alpha=0.3)
        fig.tight_layout()
        return fig, (f"Snell's window: the sky and its horizon fit into a cone of half-angle {edge:.2f}° (measured from the water "
                     f"BSDF: the largest angle at which it still refracts; the critical angle arcsin(η<sub>air</sub>/η<sub>water</sub>) "
                     f"= {tc:.2f}°). Outside the window the surface mirrors the dark water below.")

    def spheres():
        bs = [load({"type": "dielectric", "int_ior": "bk7"}), load({"type": "dielectric", "int_ior": "water"})]
        data = {}
        fig = plot.appearance(bs, labels=["glass (BK7)", "water"], size=g.size(900, 560), res=q["res"], spp=q["spp"], data=data)
        return fig, ("Glass and water spheres: light refracted into the sphere is followed through it, so the sky appears upside "
                     "down; the rim reflects more (Fresnel). Mean radiance under the sky: "
                     + ", ".join(f"{k[0]} {v:.3f}" for k, v in data.items() if k[1] == "environment") + ".")

    g.figure(p, "lobes", lobes)
    g.figure(p, "snell-window", window)
    g.figure(p, "spheres", spheres)


def fresnel_page(g):
    from .. import _albedo_est, fresnel as fr, materials, plot

    p = g.page("fresnel", "Fresnel: water, glass, diamond, gold, silver",
               "How much light an interface reflects depends on the angle: Fresnel's equations for s- and p-polarized light. "
               "Dielectrics reflect little at normal incidence and everything at grazing angles; from inside they reflect "
               "totally past the critical angle; at Brewster's angle R<sub>p</sub> = 0. Metals reflect much, and with colour.")
    q = g.q

    def curves():
        data = {}
        items = ["water", "glass", "diamond", "Au", "Ag"]
        fig = plot.fresnel(items, mode="rgb", size=g.size(1150, 560), data=data)
        parts = []
        for (name, side), d in data.items():
            if side == "out":
                parts.append(f"{E(name)}: R(0°) = {d['R0']:.4f}, θB = {d['Brewster']:.2f}°")
            elif side == "in":
                parts.append(f"{E(name)} from inside: θc = {d['critical']:.2f}°, θB = {d['Brewster']:.2f}°")
        for m in ("Au", "Ag"):
            f0 = materials.metal_f0(m)
            parts.append(f"{m}: F(0) = ({f0[0]:.3f}, {f0[1]:.3f}, {f0[2]:.3f}), luminance {y(f0):.3f}"
                         + (GOLD_NOTE if m == "Au" else ""))
        return fig, "Rs (dashed), Rp (dotted), R (solid), computed by gonio.fresnel. " + "; ".join(parts) + "."

    def agree():
        ds = [{"type": "dielectric", "int_ior": "water"}, {"type": "dielectric", "int_ior": "diamond"},
              {"type": "conductor", "material": "Au"}]
        fig = plot.fresnel(ds, labels=["water BSDF", "diamond BSDF", "gold BSDF"], size=g.size(1150, 620))
        worst = 0.0
        for d in ds[:2]:
            b = load(d)
            eta = materials.ior(d["int_ior"]) / materials.ior("air")
            for t in np.radians([0, 30, 60, 80, 89]):
                for sgn in (1, -1):
                    wo = np.array([np.sin(t), 0, sgn * np.cos(t)])
                    r, tt = _albedo_est.estimate(b, wo, n_samples=256)
                    R = r if sgn > 0 else tt
                    worst = max(worst, abs(y(R) - float(fr.dielectric(sgn * np.cos(t), eta))))
        return fig, (f"The BSDFs against the equations: dots are the reflectance the dielectric and conductor BSDFs actually "
                     f"produce (sampled), curves the Fresnel equations. Largest difference, water and diamond from both sides: {worst:.1e}.")

    def spheres():
        ds = [{"type": "dielectric", "int_ior": "diamond"}, {"type": "conductor", "material": "Au"},
              {"type": "conductor", "material": "Ag"}]
        data = {}
        fig = plot.appearance([load(d) for d in ds], labels=["diamond", "gold", "silver"], size=g.size(900, 800), res=q["res"],
                              spp=q["spp"], data=data)
        return fig, ("Diamond, gold and silver under the point light and the sky. Mean radiance under the sky: "
                     + ", ".join(f"{k[0]} {v:.3f}" for k, v in data.items() if k[1] == "environment") + ".")

    g.figure(p, "curves", curves)
    g.figure(p, "bsdf-vs-equations", agree)
    g.figure(p, "spheres", spheres)


def glossy(g):
    from .. import plot

    p = g.page("glossy", "Glossy reflection: original Phong vs modified Phong",
               "Phong's original model f = k<sub>d</sub> + k<sub>s</sub> cos<sup>n</sup>θ<sub>r</sub> / cos θ<sub>i</sub> is the "
               "lecture's example of a model that breaks physics: it is not reciprocal and creates energy at grazing angles. "
               "The modified Phong model ρ<sub>d</sub>/π + (n+2)/(2π) ρ<sub>s</sub> cos<sup>n</sup>θ<sub>r</sub> is reciprocal and "
               "conserves energy when ρ<sub>d</sub> + ρ<sub>s</sub> ≤ 1.")
    q = g.q
    par = {"diffuse_reflectance": 0.3, "specular_reflectance": 0.6, "exponent": 20.0}

    def pair():
        need("phong_original", "phong")
        return [load({"type": "phong_original", **par}), load({"type": "phong", **par})]

    names = ["original Phong", "modified Phong"]

    def lobes():
        bs = pair()
        fig = plot.lobe(bs, labels=names, size=g.size(1000, 320), n=q["lobe_n"])
        parts = []
        for b in bs:
            vals = []
            for t in (0, 80):
                wo = np.array([-np.sin(np.radians(t)), 0, np.cos(np.radians(t))])
                vals.append(f"f(mirror, {t}°) = {y(b.eval(np.array([-wo[0], 0, wo[2]]), wo)):.3g}")
            parts.append(f"{b.type}: " + ", ".join(vals))
        return fig, "Lobes with the same k<sub>d</sub> = 0.3, k<sub>s</sub> = 0.6, n = 20. Measured: " + "; ".join(parts) + "."

    def recip():
        bs = pair()
        fig = pb.figure(g.size(900, 400))
        parts = []
        for i, b in enumerate(bs):
            err, a, c = reciprocity(b, q["recip"])
            ax = fig.add_subplot(1, 2, i + 1)
            ax.loglog(np.maximum(a, 1e-4), np.maximum(c, 1e-4), ".", ms=2)
            ax.plot([1e-4, 1e3], [1e-4, 1e3], color="0.5", lw=0.8)
            ax.set_title(f"{names[i]}\nworst relative error {err:.2e}", fontsize=8)
            ax.set_xlabel("f(wi, wo)", fontsize=8)
            ax.set_ylabel("f(wo, wi)", fontsize=8)
            parts.append(f"{names[i]}: {err:.2e} ({'reciprocal' if err < 1e-3 else '<b class=fail>NOT reciprocal</b>'})")
        fig.tight_layout()
        return fig, "Reciprocity over random direction pairs: " + "; ".join(parts) + "."

    def energy():
        bs = pair() + [load({"type": "phong", "diffuse_reflectance": 0.5, "specular_reflectance": 0.7, "exponent": 20.0})]
        labels = ["phong_original", "phong (ρd + ρs = 0.9)", "phong (ρd + ρs = 1.2)"]
        data, rho = {}, {}
        fig = plot.albedo(bs, labels=labels, size=g.size(860, 440), n=q["n"], data=data, integrate="wo",
                          title="energy: the share of light from θi that the surface scatters")
        for lab, b in zip(labels, bs):
            th, R, T = albedo_curve(b, q["n"])
            rho[lab] = ((R + T) @ pb.LUMINANCE).max()
        parts = []
        for k, (th, R, T) in data.items():
            tot = (R + T) @ pb.LUMINANCE
            i = int(np.argmax(tot))
            parts.append(f"{E(k)}: max {tot[i]:.3f} at θi = {th[i]:.0f}°"
                         + (" (<b class=fail>creates energy</b>)" if tot[i] > 1.002 else "")
                         + f", while ρ(wo) = ∫ f cos θi dωi peaks at {rho[k]:.3f}")
        # the table below quotes gonio.check's energy row: say why its figure is larger than the curve's
        row = run_check(g, bs[0])["energy"]
        tail = (f" The curve stops at θ = {max(th):.0f}°; gonio.check (table below) also evaluates θ = 89.9°, where the "
                f"original's 1/cos θi grows without bound, and reports {E(row.figure_text)} for phong_original there: the same "
                "integral, nearer to grazing.")
        return fig, ("Energy conservation: ∫ f(ωi, ωo) cos θo dωo, the light scattered for light arriving from θi, by quadrature. "
                     + "; ".join(parts) + ". A model that is not reciprocal can pass one integral and fail the other." + tail)

    def spheres():
        bs = pair()
        data = {}
        fig = plot.appearance(bs, labels=names, size=g.size(900, 560), res=q["res"], spp=q["spp"], data=data)
        return fig, ("Original (top) and modified (bottom) Phong spheres with the same parameters; the original's 1/cos θ<sub>i</sub> "
                     "grows toward the terminator. Mean radiance measured: " + ", ".join(f"{E(k[0])} ({k[1]}) {v:.3f}" for k, v in data.items()) + ".")

    def family():
        names = [n for n in ("phong", "blinn_phong", "ward", "lafortune", "ashikhmin_shirley", "cook_torrance") if have(n)]
        if not names:
            raise Missing("no glossy model (phong, blinn_phong, ward, lafortune, ashikhmin_shirley, cook_torrance) registered in this build")
        bs = [load({"type": n}) for n in names]
        fig = plot.lobe(bs, size=g.size(1000, 340), n=q["lobe_n"], scale="log")
        missing = [n for n in ("phong", "blinn_phong", "ward", "lafortune", "ashikhmin_shirley", "cook_torrance") if n not in names]
        return fig, ("The empirical glossy models with their default parameters, log scale: " + ", ".join(names)
                     + (f" (not in this build: {', '.join(missing)})" if missing else "") + ".")

    def checks():
        need("phong_original", "phong")
        rows = []
        for b, n in zip(pair(), names):
            rows += check_rows(run_check(g, b), n)
        return [("text", "<h2>gonio.check on both</h2>"), ("table", ("BSDF", "check", "verdict", "figure", "details"), rows)]

    g.figure(p, "lobes", lobes)
    g.figure(p, "reciprocity", recip)
    g.figure(p, "energy", energy)
    g.figure(p, "spheres", spheres)
    g.later(p, "check", checks)
    g.figure(p, "family", family)


def _microfacet_model():
    ms = models_with("alpha")
    names = [m["name"] for m in ms]
    for pref in ("roughconductor", "ggx", "roughplastic", "roughdielectric"):
        if pref in names:
            return pref
    if names:
        return names[0]
    raise Missing("no microfacet model (a model with an 'alpha' parameter: roughconductor, roughdielectric, "
                  "roughplastic...) registered in this build")


def microfacet(g):
    from .. import plot

    p = g.page("microfacet", "Microfacet models and roughness",
               "A rough surface is a landscape of tiny mirrors (microfacets) with a distribution of normals D (Beckmann, GGX), "
               "masking-shadowing G and Fresnel F: f = F·G·D / (4 cos θ<sub>i</sub> cos θ<sub>o</sub>). The roughness α "
               "blurs the mirror into a glossy lobe.")
    q = g.q
    alphas = (0.05, 0.1, 0.2, 0.4)

    def series():
        name = _microfacet_model()
        extra = {"material": "Au"} if "material" in {p_["name"] for p_ in _params(name)} else {}
        return name, [load({"type": name, "alpha": a, **extra}) for a in alphas]

    def lobes():
        name, bs = series()
        fig = plot.lobe(bs, labels=[f"α = {a}" for a in alphas], size=g.size(1000, 340), n=q["lobe_n"], scale="log")
        wo = np.array([-np.sin(np.radians(30)), 0, np.cos(np.radians(30))])
        pk = [y(b.eval(np.array([-wo[0], 0, wo[2]]), wo)) for b in bs]
        return fig, (f"{E(name)} for α = {', '.join(map(str, alphas))} (log scale). Measured peak f at θo = 30°: "
                     + ", ".join(f"α = {a}: {v:.3g} sr⁻¹" for a, v in zip(alphas, pk))
                     + f"; a power-law fit gives peak ∝ α^{np.polyfit(np.log(alphas), np.log(np.maximum(pk, 1e-12)), 1)[0]:.2f}.")

    def spheres():
        name, bs = series()
        data = {}
        fig = plot.appearance(bs, labels=[f"α = {a}" for a in alphas], size=g.size(900, 1000), res=q["res"], spp=q["spp"], data=data)
        return fig, (f"{E(name)} spheres from smooth to rough: the highlight widens and dims. Mean radiance under the point light: "
                     + ", ".join(f"{k[0]} {v:.3f}" for k, v in data.items() if k[1] == "point") + ".")

    def energy():
        name, bs = series()
        data = {}
        fig = plot.albedo(bs, labels=[f"α = {a}" for a in alphas], size=g.size(860, 420), n=q["n"], data=data)
        return fig, (f"Directional albedo of {E(name)}: single scattering loses energy at high roughness and grazing angles "
                     "(the light that would scatter again between microfacets). Measured ρ(0°) / ρ(80°): "
                     + ", ".join(f"{k} {y(R[0]):.3f} / {y(R[np.argmin(np.abs(th - 80))]):.3f}" for k, (th, R, T) in data.items()) + ".")

    def distributions():
        name = _microfacet_model()
        d = {p_["name"]: p_ for p_ in _params(name)}
        if "distribution" not in d:
            raise Missing(f"{name} has no 'distribution' parameter to compare Beckmann and GGX")
        opts = d["distribution"].get("options") or []
        bs = [load({"type": name, "distribution": o, "alpha": 0.2}) for o in opts]
        fig = plot.lobe(bs, labels=list(opts), size=g.size(1000, 340), n=q["lobe_n"], scale="log")
        wo = np.array([-np.sin(np.radians(30)), 0, np.cos(np.radians(30))])
        wi_far = np.array([np.sin(np.radians(80)), 0, np.cos(np.radians(80))])
        parts = [f"{o}: peak {y(b.eval(np.array([-wo[0], 0, wo[2]]), wo)):.3g}, at θi = 80° {y(b.eval(wi_far, wo)):.3g} sr⁻¹"
                 for o, b in zip(opts, bs)]
        return fig, "Normal distributions at the same α = 0.2 (log scale), compared in the peak and in the tail. Measured: " + "; ".join(parts) + "."

    def slices():
        name, bs = series()
        fig = plot.slice(bs, labels=[f"α = {a}" for a in alphas], size=g.size(1100, 330), n=q["slice_n"])
        return fig, (f"{E(name)} over (θh, θd) at φd = 90°, square-root θh axis (the parameterization of measured data): "
                     "the specular peak lives at small θh; the θd axis carries Fresnel and masking.")

    g.figure(p, "lobes", lobes)
    g.figure(p, "spheres", spheres)
    g.figure(p, "albedo", energy)
    g.figure(p, "distributions", distributions)
    g.figure(p, "slices", slices)


def _params(name):
    import gonio

    return gonio.model(name)["params"]


def anisotropy(g):
    from .. import plot

    p = g.page("anisotropy", "Anisotropy",
               "Brushed metal reflects differently along and across the brushing direction: an anisotropic BRDF changes "
               "when both directions are rotated about the normal, an isotropic one does not.")
    q = g.q

    def models():
        ms = [m["name"] for m in models_with("alpha_u", "alpha_v", anisotropic=True)]
        if not ms:
            raise Missing("no anisotropic model (a model with 'alpha_u' and 'alpha_v': roughconductor, ward, "
                          "ashikhmin_shirley...) registered in this build")
        ms.sort(key=lambda n: {"roughconductor": 0, "ward": 1}.get(n, 2))
        return ms[:2]

    def rot_change(b):
        rng = np.random.default_rng(3)
        d = rng.normal(size=(4000, 3))
        d[:, 2] = np.abs(d[:, 2]) + 0.1
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        e = rng.normal(size=(4000, 3))
        e[:, 2] = np.abs(e[:, 2]) + 0.1
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        R = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
        a = np.asarray(b.eval(d, e), np.float64) @ pb.LUMINANCE
        c = np.asarray(b.eval(d @ R.T, e @ R.T), np.float64) @ pb.LUMINANCE
        m = np.maximum(a, c)
        s = m > 1e-6
        return float(np.max(np.abs(a - c)[s] / m[s])) if s.any() else 0.0

    def pairs():
        out = []
        for n in models():
            out.append((n, load({"type": n, "alpha_u": 0.15, "alpha_v": 0.15}), load({"type": n, "alpha_u": 0.05, "alpha_v": 0.4})))
        return out

    def lobes3d():
        ps = pairs()
        n, iso, ani = ps[0]
        fig = plot.lobe3d([iso, ani], labels=["isotropic α = 0.15", "α_u = 0.05, α_v = 0.4"], size=g.size(900, 450), n=40)
        return fig, (f"{E(n)} lobes in 3D at θo = 45°. Rotating both directions by 90° about the normal changes f by at most "
                     f"{rot_change(iso):.1e} (isotropic) and {rot_change(ani):.2f} (anisotropic), relative.")

    def spheres():
        ps = pairs()
        n, iso, ani = ps[0]
        fig = plot.appearance([iso, ani], labels=["isotropic", "anisotropic"], size=g.size(900, 560), res=q["res"], spp=q["spp"])
        return fig, f"{E(n)}: the anisotropic highlight stretches across the brushing direction."

    g.figure(p, "lobe3d", lobes3d)
    g.figure(p, "spheres", spheres)


def retro(g):
    from .. import plot
    from ..plot import sphere, _to_srgb, VIEW

    p = g.page("retro", "Retro-reflection: rough diffuse (Oren-Nayar)",
               "A rough diffuse surface (the Moon, clay) is made of tiny Lambertian facets; lit from behind the viewer it "
               "sends more light back toward the light than Lambert's law allows, so the full Moon looks flat, a disk "
               "rather than a shaded ball (Oren & Nayar 1994).")
    q = g.q

    def sigmas():
        need("oren_nayar")
        d = decl("oren_nayar", "sigma")
        hi = float(d.get("ui_max") or d.get("max") or 1.0)
        return [0.0, hi / 2, hi]

    def lobes():
        ss = sigmas()
        bs = [load({"type": "oren_nayar", "sigma": s}) for s in ss]
        fig = plot.lobe(bs, labels=[f"σ = {s:g}" for s in ss], size=g.size(1000, 320), n=q["lobe_n"])
        wo = np.array([np.sin(np.radians(60)), 0, np.cos(np.radians(60))])
        back = [y(b.eval(wo, wo)) for b in bs]
        fwd = [y(b.eval(np.array([-wo[0], 0, wo[2]]), wo)) for b in bs]
        return fig, ("Oren-Nayar lobes: roughness tilts them back toward the viewer. Measured at θ = 60°, f(back) / f(forward): "
                     + ", ".join(f"σ = {s:g}: {a / max(c, 1e-12):.2f}" for s, a, c in zip(ss, back, fwd)) + ".")

    def moon():
        ss = sigmas()
        bs = [load({"type": "diffuse", "reflectance": 0.5}), load({"type": "oren_nayar", "sigma": ss[-1]})]
        fig = pb.figure(g.size(1000, 360))
        ratios = []
        ax3 = fig.add_subplot(1, 3, 3)
        for i, (b, lab) in enumerate(zip(bs, ["Lambert", f"Oren-Nayar σ = {ss[-1]:g}"])):
            img, mask = sphere(b, q["res"], light="point", light_dir=VIEW)
            ax = fig.add_subplot(1, 3, i + 1)
            ax.imshow(_to_srgb(img / max(img[mask].max(), 1e-9) * 0.9))
            ax.set_xticks([])
            ax.set_yticks([])
            row = img[q["res"] // 2] @ pb.LUMINANCE
            x = (np.arange(q["res"]) + 0.5) / q["res"] * 2 - 1
            inside = np.abs(x) < 1
            ax3.plot(x[inside], row[inside] / row[q["res"] // 2], label=lab)
            edge = row[np.argmin(np.abs(x - 0.9))] / row[q["res"] // 2]
            ratios.append((lab, edge))
            ax.set_title(f"{lab}, lit from the viewer\nL(r = 0.9) / L(centre) = {edge:.2f}", fontsize=8)
        ax3.set_xlabel("position across the disk")
        ax3.set_ylabel("radiance / centre")
        ax3.legend(fontsize=7)
        ax3.grid(alpha=0.3)
        fig.tight_layout(rect=(0, 0, 1, 0.97))
        return fig, ("The full Moon: spheres lit from the viewer's direction. Measured brightness at 90 % of the radius relative to the "
                     "centre: " + ", ".join(f"{E(l)} {r:.2f}" for l, r in ratios) + " — the rough surface stays bright to the rim.")

    g.figure(p, "lobes", lobes)
    g.figure(p, "moon", moon)


RGL_MODEL = "principled"   # the model the measured page fits to the real files


def shared_rgl_files() -> list:
    """The real RGL measurements of ../shared/data/measured, next to the repository (empty when absent)."""
    from pathlib import Path

    d = Path(__file__).resolve().parents[4] / "shared" / "data" / "measured"   # gonio/gallery/ -> the repo's parent
    return sorted(d.glob("*.bsdf")) if d.is_dir() else []


def measured(g):
    files = shared_rgl_files()
    if files:
        return measured_rgl(g, files)
    p = g.page("measured", "Measured materials and fits",
               "Measured BRDFs (MERL, RGL) tabulate f over the angles; an analytic model is fitted to them by nonlinear "
               "least squares (Ngan et al. 2005). The real RGL measurements (../shared/data/measured) were absent when "
               "this gallery was made, so it makes its own measured material by exporting an analytic BSDF to MERL's "
               "format, then reads and fits it.")
    measured_made(g, p)


def measured_rgl(g, files):
    """Each real RGL file fitted, drawn against its fit and rendered side by side with it."""
    files = files[:g.q["rgl_files"]]
    p = g.page("measured", "Measured materials and fits",
               f"Real measurements from the RGL material database (Dupuy & Jakob 2018), read from {len(files)} file(s) of "
               f"../shared/data/measured, each fitted with {RGL_MODEL} (plus Lambert) by nonlinear least squares "
               "(Ngan et al. 2005). Errors are on direction pairs the fit did not use; the spheres are gonio renders, "
               "the measured one through the `measured` BSDF.")
    for f in files:
        g.figure(p, f"fit-{f.stem}", lambda f=f: _rgl_fit_figure(g, f))


def _rgl_fit_figure(g, path):
    import gonio
    from .. import fit_report

    r = gonio.fit(path, model=RGL_MODEL, progress=False)
    img = fit_report.render_spheres(r, res=g.q["res"], spp=max(16, g.q["spp"]))
    fig = _lobes_and_spheres(g, r, img, path.name)
    e = r.validation["rms"]
    lam = r.lambert_error["rms"]
    return fig, (f"{E(path.name)}: {E(RGL_MODEL)} fitted in {r.time:.1f} s, dense rms error {e['value']:.3g} ± {e['stderr']:.1g} "
                 f"on held-out pairs, largest albedo {r.albedo_max:.3f}{'' if r.physical else ' (NOT physically plausible)'} "
                 f"(Lambert alone {lam:.4g} on the fit's pairs); left, the lobe at θo = 0°, 30°, 60°, 75° (log scale, "
                 "measured solid, fit dashed); right, the measured file and the fit rendered under the same studio light.")


def _lobes_and_spheres(g, r, img, name):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..fit_report import VIEWS_DEG, _srgb

    fig = plt.figure(figsize=(13 * g.q["scale"], 3.4 * g.q["scale"]))
    grid = fig.add_gridspec(1, len(VIEWS_DEG) + 2, width_ratios=[1] * len(VIEWS_DEG) + [1.25, 1.25])
    target = r._target_obj
    th = np.radians(np.linspace(-85, 85, g.q["lobe_n"] // 2))
    wi = np.stack([np.sin(th), np.zeros_like(th), np.cos(np.abs(th))], -1)
    for k, v in enumerate(VIEWS_DEG):
        ax = fig.add_subplot(grid[0, k])
        wo = np.broadcast_to([np.sin(np.radians(v)), 0, np.cos(np.radians(v))], wi.shape)
        for b, ls, lab in ((target, "-", "measured"), (r.bsdf, "--", "fit")):
            ax.semilogy(np.degrees(th), np.maximum(np.asarray(b.eval(wi, wo)) @ pb.LUMINANCE, 1e-5), ls, label=lab)
        ax.set_title(f"θo = {v:g}°", fontsize=9)
        ax.set_xticks([-60, 0, 60])
        ax.set_xlabel("θi (°), mirror side < 0", fontsize=8)
        if k == 0:
            ax.legend(fontsize=7)
    for k, (lab, im) in enumerate(img.items()):
        ax = fig.add_subplot(grid[0, len(VIEWS_DEG) + k])
        ax.imshow(_srgb(im))
        ax.set_title(lab, fontsize=9)
        ax.set_axis_off()
    fig.suptitle(name, fontsize=10)
    fig.tight_layout()
    return fig


def measured_made(g, p):
    from .. import plot

    q = g.q
    def setup():
        import gonio

        need("merl")
        import os

        src_d = {"type": "roughconductor", "alpha": 0.2, "material": "Cu"} if have("roughconductor") else {"type": "diffuse", "reflectance": 0.4}
        src = load(src_d)
        path = os.path.join(g.out, "data", "gallery-made.binary")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        gonio.measured.write_merl(src, path)
        return src, gonio.load({"type": "merl", "filename": path})

    def lobes():
        src, meas = setup()
        fig = plot.lobe([src, meas], labels=[pb.label(src), "MERL file made from it"], size=g.size(1000, 320), n=q["lobe_n"], scale="log")
        rng = np.random.default_rng(5)
        d = rng.normal(size=(3000, 3)); d[:, 2] = np.abs(d[:, 2]) + .2; d /= np.linalg.norm(d, axis=1, keepdims=True)
        e = rng.normal(size=(3000, 3)); e[:, 2] = np.abs(e[:, 2]) + .2; e /= np.linalg.norm(e, axis=1, keepdims=True)
        a = np.asarray(src.eval(d, e), np.float64) @ pb.LUMINANCE
        b = np.asarray(meas.eval(d, e), np.float64) @ pb.LUMINANCE
        rel = float(np.median(np.abs(a - b) / np.maximum(a, 1e-6)))
        return fig, f"An analytic BSDF and the MERL table gonio wrote from it: median relative difference {rel:.2%} over 3000 pairs."

    def fit():
        import gonio

        src, meas = setup()
        model = src.type
        r = gonio.fit(meas, model=model)
        fig = plot.lobe([meas, r.bsdf], labels=["measured (MERL)", f"fit: {model}"], size=g.size(1000, 320), n=q["lobe_n"], scale="log")
        return fig, E(f"Fitted {model}: {r.params}; error {r.error}.")

    g.figure(p, "roundtrip", lobes)
    g.figure(p, "fit", fit)


def bssrdf(g):
    p = g.page("bssrdf", "Beyond the BRDF: subsurface scattering",
               "Skin, milk and marble scatter light under the surface: it leaves at another point than it entered, which a "
               "BRDF cannot describe. The BSSRDF (dipole diffusion, Jensen et al. 2001) does.")

    def profiles():
        from .. import bssrdf as ss

        names = ("skin1", "marble", "wholemilk", "ketchup", "apple")
        fig = ss.plot_profiles(names)
        rd = ", ".join(f"{n} ({', '.join(f'{x:.2f}' for x in ss.Dipole.preset(n).total_rd)})" for n in names)
        return fig, ("Radial profiles R_d(r) of the dipole (red, green, blue), from Jensen et al.'s measured coefficients. "
                     f"Total diffuse reflectance R, G, B, measured by gonio: {E(rd)}. Diffuse mean free path of skin1: "
                     + ", ".join(f"{x:.2f}" for x in ss.Dipole.preset("skin1").mfp) + " mm (red light travels farthest).")

    g.figure(p, "profiles", profiles)


def all_models(g):
    import gonio

    from .. import plot

    p = g.page("models", "Every model of this build",
               "Each model of gonio.models() with its default parameters: a sphere under a point light and under the sky, "
               "and its lobe at θo = 45°. This page grows by itself as models are added.")
    q = g.q
    ms, notes = loadable()
    try:
        files = made_files(g)
    except (OSError, ValueError, RuntimeError) as e:  # the cards of the file models only: say so, draw the rest
        files = {}
        g.note(p, f"the gallery could not make its own measured files ({type(e).__name__}: {e})")
    for name, (d, how) in files.items():
        ms.append((name, load(d)))
        notes = [n for n in notes if not n.startswith(name + ":")]
    for n in notes:
        if n.startswith("measured:"):
            n = ("measured: reads an RGL .bsdf file (Dupuy & Jakob 2018), a real measurement the gallery does not ship; "
                 "`gonio explore --data FOLDER` shows one")
        g.note(p, n)
    for name, b in ms:
        how = files.get(name, (None, ""))[1]

        def card(name=name, b=b, how=how):
            m = gonio.model(name)
            data = {}
            fig = plot.appearance(b, size=g.size(900, 300), res=int(q["res"] * 0.8), spp=q["spp"], data=data)
            th, R, T = albedo_curve(b, 3)
            err = reciprocity(b, max(500, q["recip"] // 10))[0] if int(b.flags) & 0xC else 0.0
            cap = (f"<b>{E(name)}</b>: {E(m['summary'])} ({E(m['paper'])}; "
                   f"{'anisotropic' if m['anisotropic'] else 'isotropic'}, "
                   f"{'physically plausible' if m['plausible'] else 'not physically plausible'})"
                   + (f"; shown with {E(how)}" if how else "") + f". Measured: ρ(0°) = {y(R[0] + T[0]):.3f}, "
                   f"ρ(45°) = {y(R[1] + T[1]):.3f}, ρ(89°) = {y(R[2] + T[2]):.3f}; reciprocity error {err:.1e}; mean radiance "
                   + ", ".join(f"{k[1]} {v:.3f}" for k, v in data.items()) + ".")
            return fig, cap

        g.figure(p, name, card)
