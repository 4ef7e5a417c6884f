"""What each view of the explorer plots, computed with gonio's own BSDF
evaluation (numpy arrays in, plain lists out). Every function's work is
bounded by its arguments, which the request models of `app.py` cap.

Frames: the BSDF's local frame (z = normal). The light direction wi comes
from (θi, φi); the viewer direction wo varies. The lit sphere is seen by an
orthographic camera on +z, x to the right, y up; at the sphere's centre the
surface frame is the camera frame, so (θi, φi) mean the same there as in
the plots.
"""

from __future__ import annotations

import math

import numpy as np

import gonio
from gonio import _plotbase
from gonio.geometry import from_half_diff, spherical

LUMA = np.array([0.2126, 0.7152, 0.0722])  # Rec.709 luminance of linear RGB


def _r(a, nd=6):
    """A float array as nested lists with `nd` significant digits; NaN/inf → None."""
    out = np.round(np.asarray(a, dtype=np.float64), nd)  # relative rounding is not needed at plot precision
    fin = np.isfinite(out)
    if fin.all():
        return out.tolist()  # plain floats: json.dumps writes them without a detour
    obj = out.astype(object)
    obj[~fin] = None
    return obj.tolist()


def has_transmission(b) -> bool:
    return bool(b.flags & gonio.Lobe.TRANSMISSION)


def _plane(theta_i, phi_i, t):
    """wi from (θi, φi) and the viewer directions at signed angle t in the
    plane of incidence: t = θi is the mirror direction, t < 0 the light's side."""
    wi = spherical(theta_i, phi_i)
    d = np.array([-math.cos(phi_i), -math.sin(phi_i), 0.0])
    wo = np.stack([np.sin(t) * d[0], np.sin(t) * d[1], np.cos(t)], axis=-1)
    return wi, wo


# Models whose transmitted delta lobe is light entering a medium, not a direction it leaves in:
# it re-emerges elsewhere (a BSSRDF's business, drawn by the renderer), so no arrow is drawn for it.
_ENTERS_MEDIUM = {"subsurface"}


def delta_lobes(b, wi, n=64):
    """Delta lobes of light arriving from wi: [{wi: direction it leaves in, energy: RGB share of the
    arriving energy (importance mode: Fresnel R or T with tint, no η² scaling), radiance: the
    radiance-mode weight (T/η² for refraction into the denser side), enters: True for light that
    enters a medium and leaves elsewhere}]. The energies are `gonio.plot`'s (`_plotbase.delta_lobes`)."""
    if not (b.flags & gonio.Lobe.DELTA):
        return []
    energy = _plotbase.delta_lobes(b, wi, n)
    # the radiance-mode weights of the same lobes (same stratified lobe choices)
    u = np.stack([(np.arange(n) + 0.5) / n, np.full(n, 0.5), np.full(n, 0.5)], -1)
    s = b.sample(np.broadcast_to(wi, (n, 3)), u)
    out = []
    for w, e in energy:
        if not np.all(np.isfinite(w)):
            continue
        sel = np.asarray(s.is_delta) & np.all(np.abs(np.asarray(s.wi) - w) < 1e-3, axis=1)
        rad = (np.asarray(s.weight, np.float64)[sel] * np.asarray(s.pdf, np.float64)[sel][:, None]).mean(0) if sel.any() else np.zeros(3)
        enters = b.type in _ENTERS_MEDIUM and w[2] * wi[2] < 0
        out.append({"wi": [float(x) for x in w], "energy": [float(x) for x in np.nan_to_num(e)],
                    "radiance": [float(x) for x in np.nan_to_num(rad)], "enters": bool(enters)})
    return out


def polar(b, theta_i, phi_i, n):
    full = has_transmission(b)
    t = np.linspace(-math.pi if full else -math.pi / 2, math.pi if full else math.pi / 2, n)
    wi, wo = _plane(theta_i, phi_i, t)
    f = b.eval(np.broadcast_to(wi, wo.shape), wo)
    deltas = []
    for dl in delta_lobes(b, wi):
        w = np.array(dl["wi"])
        # signed angle of the direction in the plane of incidence
        dx = -(w[0] * math.cos(phi_i) + w[1] * math.sin(phi_i))
        deltas.append({**dl, "angle": float(math.degrees(math.atan2(dx, w[2])))})
    return {"angle": _r(np.degrees(t), 4), "f": _r(f), "full": full, "deltas": deltas}


def lobe(b, theta_i, phi_i, n_theta, n_phi):
    full = has_transmission(b)
    th = np.linspace(0, math.pi if full else math.pi / 2, n_theta)
    ph = np.linspace(0, 2 * math.pi, n_phi)
    T, P = np.meshgrid(th, ph, indexing="ij")
    wo = spherical(T, P)
    wi = spherical(theta_i, phi_i)
    f = b.eval(np.broadcast_to(wi, wo.shape), wo)
    return {"theta": _r(np.degrees(th), 4), "phi": _r(np.degrees(ph), 4), "f": _r(f), "full": full, "deltas": delta_lobes(b, wi)}


def half_diff_slice(b, phi_d, n):
    """f over (θh, θd) in [0°, 90°)² at the given φd (MERL's parameterization, φh = 0)."""
    c = (np.arange(n) + 0.5) / n * (math.pi / 2)
    TH, TD = np.meshgrid(c, c, indexing="ij")  # rows: θh, columns: θd
    wi, wo = from_half_diff(TH, 0.0, TD, phi_d)
    f = b.eval(wi, wo)
    below = (wi[..., 2] <= 0) | (wo[..., 2] <= 0)
    f = np.where(below[..., None], np.nan, f)
    return {"theta_h": _r(np.degrees(c), 4), "theta_d": _r(np.degrees(c), 4), "f": _r(f)}


def _stratified(n, seed):
    """n stratified uniforms in [0,1)³ (a jittered √n×√n grid for the direction)."""
    rng = np.random.default_rng(seed)
    m = max(1, int(math.isqrt(n)))
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    u1 = (i.ravel() + rng.random(m * m)) / m
    u2 = (j.ravel() + rng.random(m * m)) / m
    u0 = (np.arange(m * m) + rng.random(m * m)) / (m * m)
    rng.shuffle(u0)
    return np.stack([u0, u1, u2], -1)


def albedo(b, n_theta, spp):
    """Energy albedo against the viewing angle: the share of the energy arriving from θ that the
    surface scatters, ∫ f(wo, wi) |cos θi| dωi, estimated from importance-mode sample weights
    (what `gonio.albedo(importance=True)` integrates; exact for delta lobes, no η² radiance
    scaling of refraction), split into reflection and transmission, with `err`: two standard
    errors of the total."""
    th = np.linspace(0, math.radians(89), n_theta)
    u = _stratified(spp, 1)
    k = len(u)
    wo = np.repeat(spherical(th, 0.0), k, axis=0)
    s = b.sample(wo, np.tile(u, (n_theta, 1)), importance=True)
    w = np.where(s.valid[:, None], np.nan_to_num(np.asarray(s.weight, np.float64)), 0.0).reshape(n_theta, k, 3)
    refl = (s.wi[:, 2] > 0).reshape(n_theta, k, 1)
    R = (w * refl).mean(1)
    T = (w * ~refl).mean(1)
    err = 2 * (w @ LUMA).std(1) / math.sqrt(k)
    return {"theta": _r(np.degrees(th), 4), "reflection": _r(R), "transmission": _r(T), "total": _r(R + T), "err": _r(err, 3), "spp": k}


def fresnel_curve(interface, n):
    """R(θ) of an interface: {"kind": "dielectric", "eta": η, "inside": bool} or
    {"kind": "conductor", "eta": rgb, "k": rgb}."""
    th = np.linspace(0, math.pi / 2, n)
    c = np.cos(th)
    out = {"theta": _r(np.degrees(th), 4), "interface": interface, "marks": []}
    if interface["kind"] == "dielectric":
        eta = float(interface["eta"])
        inside = bool(interface.get("inside"))
        rs, rp = gonio.fresnel.dielectric_polarized(-c if inside else c, eta)
        out["curves"] = {"Rs (s-polarized)": _r(rs), "Rp (p-polarized)": _r(rp), "R (unpolarized)": _r(0.5 * (rs + rp))}
        ei, et = (eta, 1.0) if inside else (1.0, eta)
        out["marks"].append({"label": "Brewster", "theta": math.degrees(gonio.fresnel.brewster_angle(ei, et))})
        crit = gonio.fresnel.critical_angle(ei, et)
        if crit is not None:
            out["marks"].append({"label": "critical", "theta": math.degrees(crit)})
        out["f0"] = float(gonio.fresnel.f0(eta))
    else:
        eta = np.broadcast_to(np.asarray(interface["eta"], dtype=np.float64), (3,))
        k = np.broadcast_to(np.asarray(interface["k"], dtype=np.float64), (3,))
        R = gonio.fresnel.conductor(c, eta, k)
        out["curves"] = {"R red": _r(R[:, 0]), "R green": _r(R[:, 1]), "R blue": _r(R[:, 2])}
        out["f0"] = [float(x) for x in R[0]]
    return out


def interface_of(b) -> dict | None:
    """The Fresnel interface a BSDF's parameters describe, if any (by the
    parameter names gonio's and Mitsuba's models share)."""
    p = b.params
    names = {q["name"] for q in b.model["params"]}

    def ior(x):
        return float(gonio.materials.ior(x)) if isinstance(x, str) else float(x)

    decl = {q["name"]: q for q in b.model["params"]}
    if {"int_ior", "ext_ior"} <= names or ("eta" in names and decl["eta"]["kind"] == "float"):
        if "eta" in p and decl.get("eta", {}).get("kind") == "float":
            eta = float(p["eta"])
        else:
            eta = ior(p.get("int_ior", decl.get("int_ior", {}).get("default") or 1.5)) / ior(p.get("ext_ior", decl.get("ext_ior", {}).get("default") or 1.0))
        return {"kind": "dielectric", "eta": eta, "name": f"η = {eta:.4g}"}
    if "k" in names and "eta" in names:
        if "eta" in p and "k" in p:
            return {"kind": "conductor", "eta": np.broadcast_to(np.asarray(p["eta"], float), (3,)).tolist(), "k": np.broadcast_to(np.asarray(p["k"], float), (3,)).tolist(), "name": "η + ik"}
        mat = p.get("material", decl.get("material", {}).get("default"))
        if isinstance(mat, str) and mat in gonio.materials.METALS:
            eta, k = gonio.materials.metal(mat)
            return {"kind": "conductor", "eta": eta.tolist(), "k": k.tolist(), "name": mat}
        return None
    return None


def _env(d):
    """A procedural studio environment (world frame: y up, camera on +z):
    a soft sky, a dark floor, a large key softbox and a rim strip."""
    y = d[..., 1]
    sky = np.where(y[..., None] > 0, np.array([0.55, 0.62, 0.75]) * (0.6 + 0.4 * y[..., None]), np.array([0.12, 0.11, 0.10]) * (1 + y[..., None] * 0.5))

    def box(center, size, power):
        c = np.asarray(center, float) / np.linalg.norm(center)
        cosang = np.clip(d @ c, -1, 1)
        return power * (cosang > math.cos(size))[..., None]

    return sky + box([-0.6, 0.7, 0.8], 0.32, 6.0) + box([0.9, 0.35, -0.4], 0.18, 4.0)


def sphere(b, theta_i, phi_i, res, spp, mode, seed):
    """Linear RGB image (res × res) of a unit sphere; NaN outside it. `mode`
    'point': a distant light from (θi, φi) of irradiance π, so that a white
    diffuse surface facing it is 1 (exact, no sampling); 'env': the procedural environment by
    BSDF importance sampling, `spp` samples per pixel (average passes of
    different `seed`s for a progressively refined image)."""
    x = (np.arange(res) + 0.5) / res * 2 - 1
    X, Y = np.meshgrid(x, -x)  # row 0 is the top
    r2 = X**2 + Y**2
    inside = r2 < 1
    n = np.stack([X[inside], Y[inside], np.sqrt(1 - r2[inside])], -1)
    # tangent: horizontal (world x at the centre), the brushing direction of anisotropic models
    t = np.cross(np.array([0.0, 1.0, 0.0]), n)
    t /= np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-9)
    bt = np.cross(n, t)
    frame = np.stack([t, bt, n], 1)  # rows: local axes in world coordinates
    wo = frame[:, :, 2].copy()  # view (0,0,1) in local coordinates = z components
    img = np.full((res, res, 3), np.nan)
    if mode == "point":
        L = spherical(theta_i, phi_i)
        wi = frame @ L
        f = b.eval(wi, wo)
        val = f * np.maximum(wi[:, 2:3], 0) * math.pi
    else:
        rng = np.random.default_rng(seed)
        m = len(n)
        acc = np.zeros((m, 3))
        for _ in range(spp):
            u = rng.random((m, 3))
            s = b.sample(wo, u)
            wi_w = np.einsum("mij,mi->mj", frame, s.wi)
            acc += np.where(s.valid[:, None], np.nan_to_num(s.weight) * _env(wi_w), 0)
        val = acc / spp
    img[inside] = val
    return img


def sphere_rendered(bsdf_dict, theta_i, phi_i, res, spp, seed):
    """The point-light sphere rendered by `gonio.render` (its direct-lighting
    integrator, an orthographic camera, a directional emitter of irradiance π),
    for builds that have the renderer: same picture as `sphere(mode='point')`,
    antialiased. NaN outside the sphere."""
    from gonio.render import look_at

    L = spherical(theta_i, phi_i)
    scene = {
        "type": "scene",
        "integrator": {"type": "direct", "hide_emitters": True},
        "sensor": {"type": "orthographic", "to_world": look_at([0, 0, 5], [0, 0, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp, "seed": seed}},
        "ball": {"type": "sphere", "bsdf": bsdf_dict},
        # Mitsuba's direction is the one light travels in: from the light toward the scene
        "sun": {"type": "directional", "direction": (-L).tolist(), "irradiance": math.pi},
    }
    img = np.asarray(gonio.render(scene), dtype=np.float64)
    x = (np.arange(res) + 0.5) / res * 2 - 1
    X, Y = np.meshgrid(x, -x)
    img[X**2 + Y**2 >= 1] = np.nan
    return img
