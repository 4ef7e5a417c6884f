"""Directional albedo for the pictures: reflection and transmission apart
(gonio.albedo integrates one component at a time), for any BSDF.

ρ(wo) = ∫ f(wi, wo) |cos θi| dωi, split into reflection (wi above the surface)
and transmission (below). Smooth lobes converge fast under Gauss-Legendre
quadrature in cos θ × uniform φ; sharp ones do not, so the same integral is
also estimated by importance sampling (the BSDF's own `sample`, stratified),
and the quadrature is kept only where the two agree. Delta lobes, which
`eval` does not see, always come from sampling.
"""

from __future__ import annotations

import numpy as np


def _call(b, method, a, c):
    """gonio's own BSDFs in importance (adjoint) mode: then ∫ f |cos θi| dωi is the share
    of the energy arriving from wo that leaves (no η² radiance scaling of refraction)."""
    import gonio

    if isinstance(b, gonio.BSDF):
        return getattr(b, method)(a, c, importance=True)
    return getattr(b, method)(a, c)


def _gauss(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1), 0.5 * w  # nodes and weights on [0, 1]


def _quadrature(b, wo, n_theta, n_phi, lower: bool, outgoing: bool = False):
    mu, wmu = _gauss(n_theta)
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    M, P = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(np.maximum(0.0, 1 - M**2))
    z = -M if lower else M
    wi = np.stack([s * np.cos(P), s * np.sin(P), z], -1).reshape(-1, 3)
    fixed = np.broadcast_to(wo, wi.shape)
    # outgoing: the fixed direction is the light's, the grid the viewer's: ∫ f(w, wo) |cos θo| dωo
    args = (fixed, wi) if outgoing else (wi, fixed)
    f = np.asarray(_call(b, "eval", *args), np.float64).reshape(n_theta, n_phi, 3)
    f = np.nan_to_num(f)
    # ∫ f |cos θ| dω = ∫∫ f μ dμ dφ
    return np.einsum("ijc,i->c", f, wmu * mu) * (2 * np.pi / n_phi)


def _sampled(b, wo, n, rng):
    k = int(np.sqrt(n))
    g = (np.arange(k) + 0.5) / k
    uy, uz = np.meshgrid(g, g, indexing="ij")
    ux = rng.permutation(k * k).astype(np.float64)
    u = np.stack([(ux + rng.random(k * k)) / (k * k), uy.ravel(), uz.ravel()], -1)
    u = np.clip(u + (rng.random(u.shape) - 0.5) / k * np.array([0, 1, 1]), 0, 1 - 1e-7)
    s = _call(b, "sample", np.broadcast_to(wo, (k * k, 3)), u)
    w = np.nan_to_num(np.asarray(s.weight, np.float64))
    valid = np.asarray(s.valid)
    w[~valid] = 0
    up = np.asarray(s.wi, np.float64)[:, 2] > 0
    delta = np.asarray(s.is_delta)
    out = {}
    for name, sel in (("R", up), ("T", ~up)):
        for kind, m in (("delta", sel & delta), ("smooth", sel & ~delta)):
            x = np.where(m[:, None], w, 0)
            out[name, kind] = (x.mean(0), x.std(0) / np.sqrt(len(x)))
    return out


def estimate(b, wo, n_theta=48, n_phi=96, n_samples=4096, seed=0):
    """(reflectance RGB, transmittance RGB) of `b` seen from one `wo` (3,)."""
    from ._plotbase import has_transmission

    rng = np.random.default_rng(seed)
    wo = np.asarray(wo, np.float64)
    smp = _sampled(b, wo, n_samples, rng)
    res = []
    for name, lower in (("R", False), ("T", True)):
        if lower and not has_transmission(b):
            res.append(np.zeros(3))
            continue
        q = _quadrature(b, wo, n_theta, n_phi, lower)
        m, se = smp[name, "smooth"]
        agree = np.all(np.abs(q - m) <= np.maximum(4 * se, 0.01 * np.maximum(1, np.abs(q))))
        res.append((q if agree else m) + smp[name, "delta"][0])
    return res[0], res[1]


def outgoing(b, wi, n_theta=96, n_phi=192):
    """(reflected, transmitted) share of the energy of light arriving from `wi`:
    ∫ f(wi, wo) |cos θo| dωo by quadrature over wo (what energy conservation bounds by 1,
    also for BSDFs that are not reciprocal, where it differs from ρ(wo)); delta lobes,
    which are symmetric, from sampling."""
    from ._plotbase import has_transmission

    wi = np.asarray(wi, np.float64)
    smp = _sampled(b, wi, 1024, np.random.default_rng(0))
    res = []
    for name, lower in (("R", False), ("T", True)):
        if lower and not has_transmission(b):
            res.append(np.zeros(3))
            continue
        res.append(_quadrature(b, wi, n_theta, n_phi, lower, outgoing=True) + smp[name, "delta"][0])
    return res[0], res[1]


def directional(b, theta_o, integrate="wi", **kw):
    """Reflectance and transmittance (each (N, 3)) for viewing angles theta_o (radians,
    in the x-z plane); the reflectance is gonio.albedo's (its error bound is the tighter)."""
    import gonio

    theta_o = np.atleast_1d(np.asarray(theta_o, np.float64))
    R, T = [], []
    if integrate not in ("wi", "wo"):
        raise ValueError(f"'integrate' must be 'wi' (ρ(wo) = ∫ f |cos θi| dωi) or 'wo' (∫ f |cos θo| dωo), got {integrate!r}")
    if integrate == "wo":
        for t in theta_o:
            r, tt = outgoing(b, np.array([np.sin(t), 0.0, np.cos(t)]))
            R.append(r)
            T.append(tt)
        return np.array(R), np.array(T)
    for t in theta_o:
        wo = np.array([np.sin(t), 0.0, np.cos(t)])
        _, tt = estimate(b, wo, **kw)
        R.append(np.asarray(gonio.albedo(getattr(b, "obj", b), wo).value, np.float64))
        T.append(tt)
    return np.array(R), np.array(T)
