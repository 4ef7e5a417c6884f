"""Pictures of BSDFs (matplotlib): lobes, slices, albedo, Fresnel curves and
appearance panels.

Every function takes one BSDF or a list of them (a `gonio.BSDF`, a dictionary
`gonio.load` accepts, or a user's Python object with vectorized
`eval`/`pdf`/`sample`), overlays them with a legend, shows luminance or the
R, G, B channels (`mode`), on a linear or logarithmic scale (`scale`), and
returns a matplotlib Figure of `size` = (width, height) pixels; `out=` saves
it as PNG, SVG or PDF by the file's extension.

>>> import gonio.plot as gp
>>> fig = gp.lobe([{"type": "diffuse"}, {"type": "dielectric"}], out="lobes.png")

Directions follow docs/conventions.md: z = normal, wi toward the light, wo toward the
viewer; eval is f without the cosine.
"""

from __future__ import annotations

import numpy as np

from . import _plotbase as pb
from ._plotbase import save, png_bytes, close, UserBSDF  # noqa: F401  (re-exported)

__all__ = ["lobe", "lobe3d", "slice", "albedo", "fresnel", "appearance", "save", "png_bytes", "close", "UserBSDF", "sphere", "sky"]

LINESTYLES = ["-", "--", ":", "-."]
DEFAULT_THETAS = (0.0, 30.0, 60.0, 80.0)


def _colors(n):
    plt = pb.mpl()
    cyc = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return [cyc[i % len(cyc)] for i in range(n)]


def _styles(i, mode, color):
    """(color per channel, linestyle) of BSDF number i."""
    if mode == "rgb":
        return None, LINESTYLES[i % len(LINESTYLES)]
    return color, "-"


# --------------------------------------------------------------------- lobes

def _plane_dirs(n, full):
    """Directions in the plane of incidence (x-z), angle α from the normal, positive toward +x."""
    lim = np.pi if full else np.pi / 2
    a = np.linspace(-lim, lim, n)
    return a, np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], -1)


def _lobe_panel(ax, bs, names, colors, theta_o, mode, scale, cosine, decades, n):
    """One polar panel: f(wi, wo) over wi in the plane of incidence for one wo."""
    full = any(pb.has_transmission(b) for b in bs)
    to = np.radians(theta_o)
    wo = np.array([-np.sin(to), 0.0, np.cos(to)])  # viewer on the left, mirror direction at +θo
    a, wi = _plane_dirs(n, full)
    curves, deltas = [], []
    for b in bs:
        f = np.nan_to_num(np.asarray(b.eval(wi, np.broadcast_to(wo, wi.shape)), np.float64))
        f = np.maximum(f, 0.0)
        if cosine:
            f = f * np.abs(wi[:, 2:3])
        curves.append(pb.channels(f, mode))
        deltas.append(pb.delta_lobes(b, wo))
    # the scale ignores the last degree before the horizon, where models with 1/cos θi (original Phong) diverge
    away = np.abs(np.abs(a) - np.pi / 2) > np.radians(1.0)
    vmax = max([c[away].max() for cs in curves for _, c in cs] + [0.0])
    dmax = max([float(np.max(s @ pb.LUMINANCE if mode == "luminance" else s)) for d in deltas for _, s in d] + [0.0])
    if scale == "log":
        ref = vmax if vmax > 0 else 1.0
        tr = lambda v: pb.log_radius(v, ref, decades)  # noqa: E731
        rmax = 1.0
    else:
        tr = lambda v: v  # noqa: E731
        rmax = vmax if vmax > 0 else max(dmax, 1e-6)
    handles = []
    plt = pb.mpl()
    for i, (b, cs, ds) in enumerate(zip(bs, curves, deltas)):
        col, ls = _styles(i, mode, colors[i])
        for ch, v in cs:
            c = col or pb.CHANNEL_COLORS[ch]
            ax.plot(a, tr(v), color=c, ls=ls, lw=1.6)
        handles.append(plt.Line2D([], [], color=col or "k", ls=ls, lw=1.6, label=names[i]))
        for d, strength in ds:
            ang = np.arctan2(d[0], d[2])
            for ch, s in pb.channels(strength, mode):
                r = rmax * float(s) if scale == "linear" or vmax <= 0 else rmax * float(s)
                c = col or pb.CHANNEL_COLORS[ch]
                ax.annotate("", xy=(ang, r), xytext=(ang, 0), arrowprops=dict(arrowstyle="-|>", color=c, lw=2, ls=ls))
            y = float(strength @ pb.LUMINANCE)
            # labels of several BSDFs' arrows side by side rather than on top of each other
            ax.text(ang + 0.22 * i * (1 if ang >= 0 else -1), rmax * min(1.12, max(0.3, y) + 0.1), f"δ {y:.2f}",
                    color=col or "k", fontsize=7, ha="center", va="center")
    # the viewing direction and the surface
    ax.annotate("", xy=(-to, rmax * 1.05), xytext=(-to, 0), arrowprops=dict(arrowstyle="-|>", color="0.3", lw=1.2))
    ax.text(-to, rmax * 1.18, "wo", color="0.3", fontsize=8, ha="center", va="center")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.set_xticks(np.radians(np.arange(0, 360, 30)))
    ax.set_xticklabels([])
    if not full:
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
    ax.set_rlim(0, rmax * 1.25)
    ax.set_yticklabels([])
    ax.set_title(f"θo = {theta_o:g}°" + ("" if vmax <= 0 or scale == "log" else f", max {vmax:.3g} sr⁻¹"), fontsize=8, pad=2)
    return handles


def lobe(bsdfs, thetas=DEFAULT_THETAS, *, mode="luminance", scale="linear", cosine=False, decades=3.0,
         labels=None, size=(1000, 320), title=None, n=721, out=None):
    """The lobe in the plane of incidence: f(wi, wo) as the radius over wi, one polar
    panel per viewing angle θo (degrees; default four, as in the lecture). Delta lobes
    (mirror, refraction), which have no finite f, are arrows whose length is the
    share of light they carry. `cosine=True` plots f·|cos θi| instead of f."""
    bs = pb.as_list(bsdfs)
    mode, scale = pb.check_mode(mode), pb.check_scale(scale)
    names = pb.labels(bs, labels)
    thetas = [float(t) for t in np.atleast_1d(thetas)]
    if not thetas:
        raise ValueError("'thetas' needs at least one viewing angle")
    for t in thetas:
        if not (0 <= t < 90):
            raise ValueError(f"'thetas': viewing angles must be in [0°, 90°), got {t:g}°")
    fig = pb.figure(size)
    colors = _colors(len(bs))
    k = len(thetas)
    for j, t in enumerate(thetas):
        ax = fig.add_subplot(1, k, j + 1, projection="polar")
        handles = _lobe_panel(ax, bs, names, colors, t, mode, scale, cosine, decades, n)
    sub = ("f·|cos θi|" if cosine else "f") + (f" (log, {decades:g} decades)" if scale == "log" else "")
    fig.suptitle(title or f"{sub} over wi in the plane of incidence; δ: share of light in a delta lobe", fontsize=9)
    ncol = min(len(bs), 4)
    nrow = (len(bs) + ncol - 1) // ncol
    fig.legend(handles=handles, fontsize=7, loc="lower center", ncol=ncol, frameon=False)
    h_in = fig.get_figheight()
    fig.subplots_adjust(left=0.02, right=0.98, top=1 - 0.45 / h_in, bottom=(0.1 + 0.17 * nrow) / h_in, wspace=0.15)
    return pb.finish(fig, out)


# ------------------------------------------------------------------ 3D lobe

def lobe3d(bsdfs, theta_o=45.0, *, mode="luminance", scale="linear", cosine=False, decades=3.0,
           labels=None, size=(800, 500), title=None, n=64, out=None):
    """The lobe in 3D for one viewing direction θo (degrees): the surface r(wi) = f(wi, wo)
    over the sphere of wi, coloured by the BSDF's colour (mode 'rgb') or by height
    (luminance). One panel per BSDF."""
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401

    bs = pb.as_list(bsdfs)
    mode, scale = pb.check_mode(mode), pb.check_scale(scale)
    names = pb.labels(bs, labels)
    if not (0 <= float(theta_o) < 90):
        raise ValueError(f"'theta_o' must be in [0°, 90°), got {theta_o}")
    to = np.radians(float(theta_o))
    wo = np.array([-np.sin(to), 0.0, np.cos(to)])
    fig = pb.figure(size)
    plt = pb.mpl()
    for i, b in enumerate(bs):
        ax = fig.add_subplot(1, len(bs), i + 1, projection="3d")
        full = pb.has_transmission(b)
        th = np.linspace(0, np.pi if full else np.pi / 2, n + 1)
        ph = np.linspace(0, 2 * np.pi, 2 * n + 1)
        T, P = np.meshgrid(th, ph, indexing="ij")
        d = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1)
        f = np.maximum(np.nan_to_num(np.asarray(b.eval(d.reshape(-1, 3), np.broadcast_to(wo, (d.size // 3, 3))), np.float64)), 0)
        f = f.reshape(d.shape)
        if cosine:
            f = f * np.abs(d[..., 2:3])
        y = f @ pb.LUMINANCE
        vmax = float(y.max())
        r = pb.log_radius(y, vmax, decades) if (scale == "log" and vmax > 0) else (y / vmax if vmax > 0 else y)
        X, Y, Z = (r[..., None] * d).transpose(2, 0, 1)
        if mode == "rgb":
            c = f / max(float(f.max()), 1e-12)
            fc = np.clip(c ** (1 / 2.2), 0, 1)
            fc = np.concatenate([fc, np.ones(fc.shape[:-1] + (1,))], -1)
        else:
            fc = plt.get_cmap("viridis")(np.clip(r, 0, 1))
        if vmax > 0:
            ax.plot_surface(X, Y, Z, facecolors=fc, rstride=1, cstride=1, linewidth=0, antialiased=False, shade=False)
        rlim = 1.0
        for dd, strength in pb.delta_lobes(b, wo):
            s = float(strength @ pb.LUMINANCE)
            L = s if vmax <= 0 else s  # shares of light on the unit radius of the normalized lobe
            ax.plot([0, dd[0] * L], [0, dd[1] * L], [0, dd[2] * L], color="crimson", lw=3)
            ax.text(dd[0] * L, dd[1] * L, dd[2] * L, f"δ {s:.2f}", color="crimson", fontsize=7)
        ax.plot([0, wo[0]], [0, wo[1]], [0, wo[2]], color="0.3", lw=1.2)
        ax.text(wo[0] * 1.05, wo[1], wo[2] * 1.05, "wo", color="0.3", fontsize=8)
        g = np.linspace(-rlim, rlim, 2)
        GX, GY = np.meshgrid(g, g)
        ax.plot_surface(GX, GY, np.zeros_like(GX), color="0.85", alpha=0.25, linewidth=0)
        ax.set_xlim(-rlim, rlim)
        ax.set_ylim(-rlim, rlim)
        ax.set_zlim(-rlim if full else 0, rlim)
        ax.set_box_aspect((2, 2, 2 if full else 1), zoom=1.2)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([])
        ax.view_init(elev=20, azim=-70)
        peak = f"peak f = {vmax:.3g} sr⁻¹" if vmax > 0 else "no finite lobe (delta only)"
        ax.set_title(f"{names[i]}\n{peak}", fontsize=8)
    fig.suptitle(title or f"3D lobe, θo = {float(theta_o):g}°" + (" (log)" if scale == "log" else ""), fontsize=10)
    fig.subplots_adjust(left=0.0, right=1.0, top=0.88, bottom=0.0, wspace=0.0)
    return pb.finish(fig, out)


# ------------------------------------------------------------------- slices

def slice(bsdfs, phi_d=90.0, *, sqrt_theta_h=True, mode="luminance", scale="log", decades=3.0,
          labels=None, size=(800, 360), title=None, n=128, out=None):
    """The image of f over (θh, θd) at one difference azimuth φd (degrees): the
    parameterization of measured data (Rusinkiewicz 1998, MERL). With
    `sqrt_theta_h` the θh axis is square-root spaced, as MERL's bins are, so the
    specular peak at θh = 0 gets room. One panel per BSDF; gray = below the horizon."""
    from . import geometry

    bs = pb.as_list(bsdfs)
    mode, scale = pb.check_mode(mode), pb.check_scale(scale)
    names = pb.labels(bs, labels)
    u = (np.arange(n) + 0.5) / n
    th = (u**2 if sqrt_theta_h else u) * (np.pi / 2)
    td = (np.arange(n) + 0.5) / n * (np.pi / 2)
    TH, TD = np.meshgrid(th, td, indexing="xy")  # rows θd, columns θh
    wi, wo = geometry.from_half_diff(TH, np.zeros_like(TH), TD, np.full_like(TH, np.radians(phi_d)))
    ok = (wi[..., 2] > 1e-4) & (wo[..., 2] > 1e-4)
    fig = pb.figure(size)
    plt = pb.mpl()
    axes = fig.subplots(1, len(bs), squeeze=False)[0]
    for ax, b, name in zip(axes, bs, names):
        f = np.maximum(np.nan_to_num(np.asarray(b.eval(wi, wo), np.float64)), 0)
        f[~ok] = 0
        vmax = float((f @ pb.LUMINANCE).max()) if mode == "luminance" else float(f.max())
        # colour scale from the 99.5th percentile: a grazing-angle spike must not hide the lobe
        vals = (f @ pb.LUMINANCE)[ok] if mode == "luminance" else f[ok].ravel()
        ref = float(np.percentile(vals, 99.5)) if vals.size else 0.0
        ref = ref if ref > 0 else (vmax if vmax > 0 else 1.0)
        if mode == "luminance":
            y = f @ pb.LUMINANCE
            img = pb.log_radius(np.minimum(y, ref), ref, decades) if scale == "log" else np.minimum(y / ref, 1)
            img = np.where(ok, img, np.nan)
            cmap = plt.get_cmap("magma").with_extremes(bad="0.6")
            im = ax.imshow(img, origin="lower", extent=(0, 1, 0, 90), aspect="auto", cmap=cmap, vmin=0, vmax=1)
            cb = fig.colorbar(im, ax=ax, fraction=0.05, pad=0.02)
            if scale == "log":
                cb.set_ticks([0, 1 / 3, 2 / 3, 1] if decades == 3 else [0, 1])
                cb.set_ticklabels([f"{ref * 10**(-decades * (1 - t)):.2g}" for t in ([0, 1/3, 2/3, 1] if decades == 3 else [0, 1])])
            else:
                cb.set_ticks([0, 0.5, 1])
                cb.set_ticklabels([f"{ref * t:.3g}" for t in (0, 0.5, 1)])
            cb.ax.tick_params(labelsize=7)
        else:
            img = pb.log_radius(np.minimum(f, ref), ref, decades) if scale == "log" else np.clip(f / ref, 0, 1) ** (1 / 2.2)
            img = np.where(ok[..., None], img, 0.6)
            ax.imshow(img, origin="lower", extent=(0, 1, 0, 90), aspect="auto")
        ticks_deg = np.array([0, 5, 15, 30, 45, 60, 90] if sqrt_theta_h else [0, 15, 30, 45, 60, 75, 90])
        ax.set_xticks(np.sqrt(ticks_deg / 90) if sqrt_theta_h else ticks_deg / 90)
        ax.set_xticklabels([f"{t:d}" for t in ticks_deg], fontsize=7)
        ax.set_yticks([0, 30, 60, 90])
        ax.tick_params(labelsize=7)
        ax.set_xlabel("θh (°)" + (", square-root axis" if sqrt_theta_h else ""), fontsize=8)
        ax.set_ylabel("θd (°)", fontsize=8)
        ax.set_title(f"{name}\nmax f = {vmax:.3g} sr⁻¹", fontsize=8)
        if vmax <= 0:
            ax.text(0.5, 45, "no finite f:\ndelta lobes only" if pb.has_delta(b) else "f = 0", color="w", ha="center", va="center", fontsize=8)
    fig.suptitle(title or f"f(θh, θd) at φd = {phi_d:g}°" + (f" (log, {decades:g} decades)" if scale == "log" else ""), fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.95, top=0.78, bottom=0.15, wspace=0.75 if mode == "luminance" else 0.3)
    return pb.finish(fig, out)


# ------------------------------------------------------------------- albedo

def albedo(bsdfs, *, mode="luminance", scale="linear", labels=None, size=(700, 420), title=None,
           n=19, transmission=True, integrate="wi", out=None, data=None):
    """Directional albedo ρ(θo) = ∫ f |cos θi| dωi against the viewing angle θo, reflection
    (solid) and, for BSDFs that transmit, transmission (dashed) and their sum (dotted).
    The reflection is gonio.albedo's. integrate='wo' plots
    instead the share of light from θi that leaves, ∫ f(wi, wo) |cos θo| dωo (by
    quadrature): the energy bound for BSDFs that are not reciprocal. `data` (a dict)
    receives the measured curves: {label: (theta_deg, R, T)}."""
    from . import _albedo_est

    bs = pb.as_list(bsdfs)
    mode, scale = pb.check_mode(mode), pb.check_scale(scale)
    names = pb.labels(bs, labels)
    theta = np.linspace(0, 89, int(n))
    fig = pb.figure(size)
    ax = fig.add_subplot(1, 1, 1)
    colors = _colors(len(bs))
    ymax = 1.0
    for i, (b, name) in enumerate(zip(bs, names)):
        R, T = _albedo_est.directional(b, np.radians(theta), integrate=integrate)
        if data is not None:
            data[name] = (theta, R, T)
        col, ls = _styles(i, mode, colors[i])
        trans = transmission and pb.has_transmission(b) and float(T.max()) > 1e-6
        for ch, v in pb.channels(R, mode):
            h, = ax.plot(theta, v, color=col or pb.CHANNEL_COLORS[ch], ls=ls, lw=1.8, marker="o", ms=2.5)
            if ch in ("Y", "G"):
                h.set_label(name + (" R" if trans else ""))
        if trans:
            for ch, v in pb.channels(T, mode):
                h, = ax.plot(theta, v, color=col or pb.CHANNEL_COLORS[ch], ls="--", lw=1.4)
                if ch in ("Y", "G"):
                    h.set_label(name + " T")
            for ch, v in pb.channels(R + T, mode):
                h, = ax.plot(theta, v, color=col or pb.CHANNEL_COLORS[ch], ls=":", lw=1.4)
                if ch in ("Y", "G"):
                    h.set_label(name + " R+T")
        ymax = max(ymax, float((R + T).max()))
    ax.axhline(1.0, color="0.5", lw=0.8, ls="-.", label="energy bound ρ = 1")
    if integrate == "wo":
        ax.set_xlabel("angle of incidence θi (°)")
        ax.set_ylabel("share of light scattered, ∫ f cos θo dωo")
    else:
        ax.set_xlabel("viewing angle θo (°)")
        ax.set_ylabel("directional albedo ρ(θo)")
    ax.set_xlim(0, 90)
    if scale == "log":
        ax.set_yscale("log")
        ax.set_ylim(1e-3, ymax * 1.5)
    else:
        ax.set_ylim(0, ymax * 1.08)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or "directional albedo (measured by gonio)", fontsize=10)
    fig.subplots_adjust(left=0.11, right=0.97, top=0.9, bottom=0.13)
    return pb.finish(fig, out)


# ------------------------------------------------------------------ Fresnel

def interface(item):
    """What Fresnel curve an item has: ('dielectric', η, name), ('metal', η RGB, k RGB, name)
    or ('bsdf', bsdf, name) for a BSDF without declared IOR parameters. Items: a material
    name ('water', 'Au'), a relative IOR number, or a BSDF (dictionary, gonio.BSDF)."""
    from . import materials

    if isinstance(item, (int, float)) and not isinstance(item, bool):
        return ("dielectric", float(item), f"η = {float(item):g}")
    if isinstance(item, str) and not item.lstrip().startswith("{"):
        if item in materials.METALS or item.lower() in {k.lower() for k in materials.METALS}:
            eta, k = materials.metal(item)
            return ("metal", eta, k, item)
        if item.lower() == "glass":
            return ("dielectric", materials.ior("bk7"), "glass (BK7)")
        return ("dielectric", materials.ior(item), item)
    b = pb.as_bsdf(item)
    p = dict(getattr(b, "params", {}) or {})
    decl = {}
    try:
        decl = {d["name"]: d for d in b.model["params"]} if not isinstance(b, UserBSDF) else {}
    except Exception:
        decl = {}

    def val(name):
        if name in p:
            return p[name]
        d = decl.get(name)
        return None if d is None else d.get("default")

    def ior(v):
        return materials.ior(v) if isinstance(v, str) else float(v)

    name = pb.label(b)
    mat = val("material") if "material" in decl or "material" in p else None
    if isinstance(mat, str) and mat != "none" and ("eta" not in p) and mat in materials.METALS:
        eta, k = materials.metal(mat)
        return ("metal", eta, k, name)
    if "k" in decl or "k" in p:
        eta, k = val("eta"), val("k")
        if mat == "none" and "eta" not in p:
            return ("metal", np.zeros(3), np.ones(3), name)
        if eta is not None and k is not None:
            return ("metal", np.broadcast_to(np.asarray(eta, float), (3,)), np.broadcast_to(np.asarray(k, float), (3,)), name)
    if "int_ior" in decl or "int_ior" in p:
        if "eta" in p:
            return ("dielectric", float(p["eta"]), name)
        return ("dielectric", ior(val("int_ior")) / ior(val("ext_ior") or 1.0), name)
    if "eta" in p or ("eta" in decl and decl["eta"].get("default") is not None and decl["eta"]["kind"] == "float"):
        return ("dielectric", float(val("eta")), name)
    return ("bsdf", b, name)


def _reflectance_curve(b, theta, inside=False):
    """Measured reflectance of a BSDF (the R part of its directional albedo) at angles theta."""
    from . import _albedo_est

    out = []
    for t in theta:
        wo = np.array([np.sin(t), 0.0, -np.cos(t) if inside else np.cos(t)])
        r, tt = _albedo_est.estimate(b, wo, n_theta=24, n_phi=48, n_samples=1024)
        out.append((tt, r) if inside else (r, tt))
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def fresnel(items=("water", "glass", "diamond", "Au", "Ag"), *, mode="luminance", scale="linear", measured=True,
            labels=None, size=None, title=None, n=361, out=None, data=None):
    """Fresnel reflectance against the angle of incidence θi: Rs (dashed), Rp (dotted) and
    R (solid). A dielectric gets two panels, light arriving from outside (η_ext → η_int)
    and from inside, with Brewster's angle and the critical angle marked; a metal one.
    A BSDF item also shows its own measured reflectance (dots: the reflection part of its
    directional albedo, which for a smooth interface is R itself); a BSDF without IOR
    parameters shows only that (`measured`: False, True = 12 angles, or a number of angles).
    `data` (a dict) receives the marked angles."""
    from . import fresnel as fr

    if isinstance(items, (str, int, float, dict)) or not isinstance(items, (list, tuple)):
        items = [items]
    mode, scale = pb.check_mode(mode), pb.check_scale(scale)
    ifs = [interface(it) for it in items]
    if labels is not None:
        labs = pb.labels(ifs, labels)
        ifs = [i[:-1] + (lab,) for i, lab in zip(ifs, labs)]
    panels = []
    for it, itf in zip(items, ifs):
        bsdf = None if isinstance(it, (str, int, float)) and not (isinstance(it, str) and it.lstrip().startswith("{")) else pb.as_bsdf(it)
        if itf[0] == "dielectric":
            panels.append(("out", itf, bsdf))
            panels.append(("in", itf, bsdf))
        else:
            panels.append(("one", itf, bsdf))
    k = len(panels)
    cols = min(k, 4)
    rows = (k + cols - 1) // cols
    fig = pb.figure(size or (280 * cols + 40, 260 * rows + 40))
    th = np.linspace(0, np.pi / 2, n)
    c = np.cos(th)
    for j, (side, itf, bsdf) in enumerate(panels):
        ax = fig.add_subplot(rows, cols, j + 1)
        name = itf[-1]
        marks = {}
        if itf[0] == "dielectric":
            eta = itf[1]
            cc = c if side == "out" else -c
            rs, rp = fr.dielectric_polarized(cc, eta)
            R = fr.dielectric(cc, eta)
            curves = [("Rs", np.asarray(rs)[:, None].repeat(3, 1), "--"), ("Rp", np.asarray(rp)[:, None].repeat(3, 1), ":"),
                      ("R", np.asarray(R)[:, None].repeat(3, 1), "-")]
            ei, et = (1.0, eta) if side == "out" else (eta, 1.0)
            tb = fr.brewster_angle(ei, et)
            marks["Brewster"] = np.degrees(tb)
            tc = fr.critical_angle(ei, et)
            if tc is not None:
                marks["critical"] = np.degrees(tc)
            ax.set_title(f"{name}\n" + ("light from outside" if side == "out" else "light from inside") + f", η = {eta:.4g}", fontsize=8)
        elif itf[0] == "metal":
            eta, kk = itf[1], itf[2]
            rs, rp = fr.conductor_polarized(c, eta, kk)
            curves = [("Rs", rs, "--"), ("Rp", rp, ":"), ("R", 0.5 * (rs + rp), "-")]
            f0 = 0.5 * (rs[0] + rp[0])
            ax.set_title(f"{name}\nmetal, F(0) = ({f0[0]:.2f}, {f0[1]:.2f}, {f0[2]:.2f})", fontsize=8)
        else:
            curves = []
            ax.set_title(f"{name}\nno IOR parameters: measured R, T", fontsize=8)
        grey = itf[0] == "dielectric"  # one curve for all channels
        for cname, v, ls in curves:
            for ch, y in pb.channels(v, "luminance" if grey else mode):
                col = "k" if ch == "Y" else pb.CHANNEL_COLORS[ch]
                h, = ax.plot(np.degrees(th), y, color=col, ls=ls, lw=1.5)
                if ch in ("Y", "G"):
                    h.set_label(cname)
        for mname, deg in marks.items():
            ax.axvline(deg, color="tab:purple" if mname == "Brewster" else "tab:orange", lw=1, ls="-.")
            brew = mname == "Brewster"  # Brewster's label left of its line, the critical angle's right of it
            ax.text(deg + (-1.0 if brew else 1.0), 0.55 if brew else 0.4, f"θ{'B' if brew else 'c'} = {deg:.1f}°",
                    fontsize=7, color="tab:purple" if brew else "tab:orange", ha="right" if brew else "left", va="center",
                    bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))
        if data is not None:
            data[(name, side)] = dict(marks, R0=float(np.asarray(curves[2][1])[0] @ pb.LUMINANCE) if curves else None)
        if bsdf is not None and measured:
            tm = np.radians(np.linspace(0, 85, 12 if measured is True else max(2, int(measured))))
            Rm, Tm = _reflectance_curve(bsdf, tm, inside=(side == "in"))
            for ch, y in pb.channels(Rm, mode):
                h, = ax.plot(np.degrees(tm), y, "o", ms=3.5, mfc="none", color="k" if ch == "Y" else pb.CHANNEL_COLORS[ch])
                if ch in ("Y", "G"):
                    h.set_label("R measured from the BSDF")
            if itf[0] == "bsdf":
                for ch, y in pb.channels(Tm, mode):
                    h, = ax.plot(np.degrees(tm), y, "s", ms=3, color="k" if ch == "Y" else pb.CHANNEL_COLORS[ch])
                    if ch in ("Y", "G"):
                        h.set_label("T measured")
        ax.set_xlim(0, 90)
        if scale == "log":
            ax.set_yscale("log")
            ax.set_ylim(1e-4, 1.2)
        else:
            ax.set_ylim(0, 1.02)
        ax.set_xlabel("θi (°)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    fig.suptitle(title or "Fresnel reflectance" + (" (RGB)" if mode == "rgb" else ""), fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return pb.finish(fig, out)


# --------------------------------------------------------------- appearance

def sky(d):
    """The procedural environment of the appearance panel: a blue sky brightening toward
    the horizon over a checkered ground (radiance, RGB; world z is up)."""
    d = np.asarray(d, np.float64)
    z = d[..., 2]
    t = np.sqrt(np.clip(z, 0, 1))[..., None]
    skyc = (1 - t) * np.array([0.95, 0.95, 1.0]) + t * np.array([0.25, 0.45, 0.95])
    with np.errstate(divide="ignore", invalid="ignore"):
        gx = d[..., 0] / np.maximum(-z, 1e-3)
        gy = d[..., 1] / np.maximum(-z, 1e-3)
    chk = ((np.floor(gx * 1.5) + np.floor(gy * 1.5)) % 2)[..., None]
    fade = np.clip(-z * 4, 0, 1)[..., None]
    ground = chk * np.array([0.5, 0.42, 0.32]) + (1 - chk) * np.array([0.12, 0.1, 0.08])
    ground = fade * ground + (1 - fade) * np.array([0.3, 0.28, 0.25])
    return np.where(z[..., None] >= 0, skyc, ground)


def _to_srgb(x):
    x = np.clip(x, 0, 1)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


# The viewer looks at the sphere from slightly above; the point light comes from upper left.
VIEW = np.array([0.0, -np.cos(np.radians(15)), np.sin(np.radians(15))])
LIGHT = np.array([-0.55, -0.55, 0.63]) / np.linalg.norm([-0.55, -0.55, 0.63])


def sphere(b, res=128, *, light="point", spp=16, seed=0, intensity=np.pi, environment=sky, light_dir=LIGHT,
           light_radius=0.06, max_depth=6):
    """A unit sphere rendered with the reflection equation, in numpy.

    light='point': Lo = f(wi, wo) · E · cos θi with irradiance E (π: a white Lambert
    surface facing the light has radiance 1); the light is a small disk (angular radius
    `light_radius`) so that delta lobes show its highlight. light='environment': Lo =
    ∫ f Lenv |cos θi| dωi estimated with `spp` stratified samples of the BSDF's own
    `sample`. Light refracted into the sphere is followed through it (up to `max_depth`
    interfaces), so glass refracts the sky; there is no other inter-reflection.
    Returns linear RGB (res, res, 3) and the mask of the sphere's pixels."""
    b = pb.as_bsdf(b)
    if light not in ("point", "environment"):
        raise ValueError(f"'light' must be 'point' or 'environment', got {light!r}")
    v = VIEW / np.linalg.norm(VIEW)
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(v, right)
    up = up / np.linalg.norm(up)
    if up[2] < 0:
        up = -up
    g = (np.arange(res) + 0.5) / res * 2 - 1
    px, py = np.meshgrid(g, -g, indexing="xy")
    r2 = px**2 + py**2
    mask = r2 < 1
    pz = np.sqrt(np.maximum(0, 1 - r2[mask]))
    pos = px[mask][:, None] * right + py[mask][:, None] * up + pz[:, None] * v  # = the outward normal
    img = np.zeros((res, res, 3))
    rng = np.random.default_rng(seed)
    if light == "point":
        L = np.asarray(light_dir, np.float64)
        L = L / np.linalg.norm(L)
        t, bt = _sphere_frame(pos)
        wi = _local(np.broadcast_to(L, pos.shape), t, bt, pos)
        wo = _local(np.broadcast_to(v, pos.shape), t, bt, pos)
        f = np.maximum(np.nan_to_num(np.asarray(b.eval(wi, wo), np.float64)), 0)
        col = f * (intensity * np.clip(wi[:, 2], 0, None))[:, None]
        if pb.has_delta(b):
            cos_r = np.cos(light_radius)
            ld = intensity / (2 * np.pi * (1 - cos_r))

            def disk(d):
                return np.where((d @ L > cos_r)[..., None], ld, 0.0) * np.ones(3)

            col = col + _trace(b, pos, v, disk, 8, rng, True, max_depth)
        img[mask] = col
        img[~mask] = 0.05
    else:
        img[mask] = _trace(b, pos, v, environment, int(spp), rng, False, max_depth)
        img[~mask] = environment(_background_dirs(px[~mask], py[~mask], v, right, up))
    return img, mask


def _sphere_frame(n):
    """Tangent frames on the sphere: t along the lines of latitude about world z (the brushing
    direction of an anisotropic BSDF, continuous over the visible sphere except at its pole)."""
    t = np.cross(np.array([0.0, 0.0, 1.0]), n)
    ln = np.linalg.norm(t, axis=-1, keepdims=True)
    t0, b0 = pb.frame(n)
    ok = ln > 1e-6
    t = np.where(ok, t / np.maximum(ln, 1e-12), t0)
    b = np.where(ok, np.cross(n, t), b0)
    return t, b


def _local(w, t, bt, n):
    return np.stack([np.sum(w * t, -1), np.sum(w * bt, -1), np.sum(w * n, -1)], -1)


def _trace(b, pos0, view, env, spp, rng, only_delta, max_depth):
    """Mean over `spp` stratified paths per pixel of throughput × env(direction leaving the sphere)."""
    m = len(pos0)
    acc = np.zeros((m, 3))
    k = max(1, int(np.ceil(np.sqrt(spp))))
    for s in range(spp):
        pos = pos0.copy()
        d_out = np.broadcast_to(view, (m, 3)).copy()  # toward the viewer (or the previous vertex)
        thr = np.ones((m, 3))
        idx = np.arange(m)
        for depth in range(max_depth):
            if not len(idx):
                break
            u = rng.random((len(idx), 3))
            if depth == 0:  # stratify the first bounce: lobe choice and the direction's 2D sample
                u[:, 0] = (s + u[:, 0]) / spp
                u[:, 1] = ((s % k) + u[:, 1]) / k
                u[:, 2] = (((s // k) % k) + u[:, 2]) / k
            n = pos[idx]
            t, bt = _sphere_frame(n)
            wo = _local(d_out[idx], t, bt, n)
            rec = b.sample(wo, np.clip(u, 0, 1 - 1e-7))
            ok = np.asarray(rec.valid)
            if only_delta:
                ok &= np.asarray(rec.is_delta)
            w = np.nan_to_num(np.asarray(rec.weight, np.float64))
            wl = np.asarray(rec.wi, np.float64)
            ww = wl[:, :1] * t + wl[:, 1:2] * bt + wl[:, 2:3] * n
            thr[idx] *= w
            out = ok & (np.sum(ww * n, -1) > 0)
            acc[idx[out]] += thr[idx[out]] * env(ww[out])
            inside = ok & ~out
            # follow refracted light through the sphere to its other side
            p = n[inside]
            dd = ww[inside]
            p2 = p - 2 * np.sum(p * dd, -1, keepdims=True) * dd
            nxt = idx[inside]
            pos[nxt] = p2 / np.linalg.norm(p2, axis=-1, keepdims=True)
            d_out[nxt] = -dd
            idx = nxt
    return acc / spp


# local → world rotation of the environment map (Mitsuba's envmap has y up; gonio's world has z up)
_ENV_TO_WORLD = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


def sky_latlong(width=256):
    """The procedural sky as a lat-long image in Mitsuba's envmap convention, for `_ENV_TO_WORLD`."""
    h = width // 2
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(h) + 0.5) / h
    U, V = np.meshgrid(u, v)
    ph, th = np.pi * (2 * U - 1), np.pi * V
    d = np.stack([np.sin(th) * np.sin(ph), np.cos(th), -np.sin(th) * np.cos(ph)], -1)
    return sky(d @ _ENV_TO_WORLD.T).astype(np.float32)


def render_sphere(b, res, light, spp=16, seed=0):
    """The sphere of `sphere()` rendered by gonio.render (the path tracer of the render module):
    the same view, a point light of the same irradiance, the same sky as an environment map.
    Only for gonio.BSDF values (the renderer reads their dictionary)."""
    import os
    import tempfile

    import importlib

    import gonio

    R = importlib.import_module("gonio.render")  # the module (gonio.render itself is the function)

    v = VIEW / np.linalg.norm(VIEW)
    dist = 40.0
    fov = float(np.degrees(2 * np.arctan(1.0 / np.sqrt(dist**2 - 1.0))))
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "sensor": {"type": "perspective", "fov": fov, "to_world": R.look_at(tuple(dist * v), (0, 0, 0), (0, 0, 1)),
                   "film": {"type": "hdrfilm", "width": int(res), "height": int(res)},
                   "sampler": {"type": "independent", "sample_count": int(spp)}},
        "ball": {"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "bsdf": b.params},
    }
    with tempfile.TemporaryDirectory(prefix="gonio-sky-") as tmp:
        if light == "point":
            # the small disk light of sphere(): a spherical lamp of angular radius 0.06 rad and irradiance π
            L = LIGHT / np.linalg.norm(LIGHT)
            r, a = 100.0, 0.06
            scene["lamp"] = {"type": "sphere", "center": list(map(float, r * L)), "radius": float(r * np.sin(a)),
                             "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [float(1 / np.sin(a) ** 2)] * 3}}}
        else:
            path = os.path.join(tmp, "sky.exr")
            R.write_image(sky_latlong(), path)
            scene["sky"] = {"type": "envmap", "filename": path, "to_world": np.block(
                [[_ENV_TO_WORLD, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]).tolist()}
        img = np.asarray(gonio.render(scene, seed=seed), np.float64)
    # the sphere's pixels: camera rays that hit it
    g = (np.arange(res) + 0.5) / res * 2 - 1
    px, py = np.meshgrid(g, -g, indexing="xy")
    t = np.tan(np.radians(fov) / 2)
    mask = (px * t) ** 2 + (py * t) ** 2 < 1.0 / (dist**2 - 1.0)
    return img, mask


def _background_dirs(px, py, v, right, up):
    # An orthographic camera sees the environment straight behind the sphere; tilt the rays a
    # little with the pixel position so the background shows the horizon as a perspective view would.
    d = -v[None, :] + 0.35 * (px[:, None] * right + py[:, None] * up)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def appearance(bsdfs, *, mode="rgb", scale="linear", labels=None, size=None, title=None, res=None, spp=16,
               theta_o=45.0, render=None, renderer="auto", out=None, data=None):
    """The appearance panel: for each BSDF a sphere under a point light and under the
    procedural sky (the reflection equation evaluated directly in numpy; renderer='auto' uses
    gonio.render's path tracer for gonio.BSDF values; `render` can be any
    function (bsdf, res, light) -> (image, mask) instead), beside its lobe
    at θo. `data` (a dict) receives per-BSDF mean sphere radiance under each light."""
    import gonio

    bs = pb.as_list(bsdfs)
    mode, scale = pb.check_mode(mode), pb.check_scale(scale)
    if renderer not in ("auto", "numpy", "render"):
        raise ValueError(f"'renderer' must be 'auto', 'numpy' or 'render', got {renderer!r}")
    names = pb.labels(bs, labels)
    rows = len(bs)
    w, h = pb.check_size(size or (900, 300 * rows))
    res = int(res or max(32, min(512, h // rows - 40)))
    fig = pb.figure((w, h))
    colors = _colors(rows)
    for i, (b, name) in enumerate(zip(bs, names)):
        imgs = []
        # renderer='auto': gonio.render's path tracer where it can read the BSDF (a gonio.BSDF)
        use_renderer = renderer == "render" or (renderer == "auto" and isinstance(b, gonio.BSDF))
        for light in ("point", "environment"):
            if render is not None:
                img, mask = render(b, res, light)
            elif use_renderer:
                try:
                    img, mask = render_sphere(b, res, light, spp=spp)
                except (ValueError, TypeError, OSError) as e:
                    if renderer == "render":
                        raise
                    import warnings

                    warnings.warn(f"gonio.render could not render {name} ({e}); drawing it with the numpy sphere")
                    img, mask = sphere(b, res, light=light, spp=spp)
            else:
                img, mask = sphere(b, res, light=light, spp=spp)
            imgs.append((light, img, mask))
            if data is not None:
                data[(name, light)] = float((img[mask] @ pb.LUMINANCE).mean())
        for j, (light, img, mask) in enumerate(imgs):
            ax = fig.add_subplot(rows, 3, 3 * i + j + 1)
            show = _to_srgb(img)
            if mode == "luminance":
                show = np.repeat((_to_srgb(img @ pb.LUMINANCE))[..., None], 3, -1)
            ax.imshow(show, interpolation="bilinear")
            ax.set_xticks([])
            ax.set_yticks([])
            mean = float((img[mask] @ pb.LUMINANCE).mean())
            ax.set_title(("small lamp" if light == "point" else "sky (environment)") + f", mean L = {mean:.3f}", fontsize=8)
            if j == 0:
                import textwrap

                ax.set_ylabel("\n".join(textwrap.wrap(name, 28)[:3]), fontsize=8)
        ax = fig.add_subplot(rows, 3, 3 * i + 3, projection="polar")
        _lobe_panel(ax, [b], [name], [colors[i]], float(theta_o), mode, scale, False, 3.0, 361)
    fig.suptitle(title or "appearance under a small lamp and a sky, and the lobe", fontsize=10)
    fig.subplots_adjust(left=0.04, right=0.98, top=1 - 0.75 / fig.get_figheight(), bottom=0.02, wspace=0.08, hspace=0.25)
    return pb.finish(fig, out)
