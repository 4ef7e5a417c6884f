"""User BSDFs written in plain numpy (the protocol of gonio.protocol), correct
and deliberately broken, for the check and reflectance tests."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import gonio

INV_PI = 1.0 / np.pi


def cosine_hemisphere(u1, u2):
    r = np.sqrt(u1)
    phi = 2 * np.pi * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0.0, 1 - u1))], axis=-1)


def reflect(w):
    return w * np.array([-1.0, -1.0, 1.0])


class Lambert:
    """f = ρ/π above the surface; cosine-weighted sampling."""

    def __init__(self, rho=0.5):
        self.rho = np.broadcast_to(np.asarray(rho, dtype=np.float64), (3,))

    def _up(self, wi, wo):
        return (wi[:, 2] > 0) & (wo[:, 2] > 0)

    def eval(self, wi, wo):
        return np.where(self._up(wi, wo)[:, None], self.rho * INV_PI, 0.0)

    def pdf(self, wi, wo):
        return np.where(self._up(wi, wo), wi[:, 2] * INV_PI, 0.0)

    def sample(self, wo, u):
        wi = cosine_hemisphere(u[:, 1], u[:, 2])
        ok = (wo[:, 2] > 0) & (wi[:, 2] > 0)
        pdf = np.where(ok, self.pdf(wi, wo), 0.0)
        f = self.eval(wi, wo)
        weight = np.where(ok[:, None], f * wi[:, 2:3] / np.where(pdf > 0, pdf, 1)[:, None], 0.0)
        return SimpleNamespace(wi=wi, weight=weight, pdf=pdf)


class PdfOffInOneRegion(Lambert):
    """pdf() says 10 % more in φ ∈ [0, 45°) and 10 % less in [45°, 90°) than sample() draws.

    The sample record reports pdf() and a weight consistent with it, so only the
    distribution is wrong: the χ² test must see it."""

    def _g(self, wi):
        phi = np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2 * np.pi)
        return np.where(phi < np.pi / 4, 1.1, np.where(phi < np.pi / 2, 0.9, 1.0))

    def pdf(self, wi, wo):
        return super().pdf(wi, wo) * self._g(wi)


class WeightWithoutCosine(Lambert):
    """weight = f/pdf (the |cos θi| forgotten)."""

    def sample(self, wo, u):
        s = super().sample(wo, u)
        s.weight = np.where(s.pdf[:, None] > 0, self.eval(s.wi, wo) / np.where(s.pdf > 0, s.pdf, 1)[:, None], 0.0)
        return s


class NotSymmetric(Lambert):
    """f = ρ/π (1 + ½ cos θo sin θi cos φi): not reciprocal, but albedo ρ and consistent sampling."""

    def eval(self, wi, wo):
        return super().eval(wi, wo) * (1 + 0.5 * wo[:, 2:3] * wi[:, 0:1])


class OverBright(Lambert):
    """A 'Lambertian' with ρ = 1.3: reflects more than it receives."""

    def __init__(self):
        super().__init__(1.3)


class LambertPlusMirror:
    """kd/π plus an ideal mirror ks; the mirror is chosen with probability P (a delta lobe)."""

    def __init__(self, kd=0.3, ks=0.5, p_mirror=0.4):
        self.kd, self.ks, self.P = kd, ks, p_mirror
        self.flags = gonio.Lobe.DIFFUSE_REFLECTION | gonio.Lobe.DELTA_REFLECTION

    def eval(self, wi, wo):
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        return np.repeat(np.where(up, self.kd * INV_PI, 0.0)[:, None], 3, 1)

    def pdf(self, wi, wo):
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        return np.where(up, (1 - self.P) * wi[:, 2] * INV_PI, 0.0)

    def sample(self, wo, u):
        n = len(wo)
        mirror = u[:, 0] < self.P
        wi = np.where(mirror[:, None], reflect(wo), cosine_hemisphere(u[:, 1], u[:, 2]))
        ok = wo[:, 2] > 0
        pdf = np.where(mirror, self.P, self.pdf(wi, wo))
        w = np.where(mirror, self.ks / self.P, self.kd / (1 - self.P))
        weight = np.repeat(np.where(ok, w, 0.0)[:, None], 3, 1)
        lobe = np.where(mirror, int(gonio.Lobe.DELTA_REFLECTION), int(gonio.Lobe.DIFFUSE_REFLECTION))
        lobe = np.where(ok, lobe, 0)
        return SimpleNamespace(wi=wi, weight=weight, pdf=np.where(ok, pdf, 0.0), lobe=lobe)


class GGX:
    """A rough conductor with F = 1: Trowbridge-Reitz (GGX) D, separable Smith G,
    and Walter et al. 2007 sampling of D(m) cos θm; written independently of gonio."""

    def __init__(self, alpha=0.3):
        self.a = alpha

    def D(self, m):
        a2 = self.a ** 2
        c2 = m[:, 2] ** 2
        return np.where(m[:, 2] > 0, a2 / (np.pi * (c2 * (a2 - 1) + 1) ** 2), 0.0)

    def G1(self, w):
        c2 = np.clip(w[:, 2] ** 2, 1e-300, 1)
        t2 = (1 - c2) / c2
        return 2 / (1 + np.sqrt(1 + self.a ** 2 * t2))

    def _h(self, wi, wo):
        h = wi + wo
        return h / np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-300)

    def eval(self, wi, wo):
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        h = self._h(wi, wo)
        f = self.D(h) * self.G1(wi) * self.G1(wo) / (4 * np.maximum(wi[:, 2] * wo[:, 2], 1e-300))
        return np.repeat(np.where(up, f, 0.0)[:, None], 3, 1)

    def pdf(self, wi, wo):
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        h = self._h(wi, wo)
        p = self.D(h) * h[:, 2] / (4 * np.maximum(np.abs(np.sum(wo * h, 1)), 1e-300))
        return np.where(up, p, 0.0)

    def sample(self, wo, u):
        u1, u2 = u[:, 1], u[:, 2]
        t2 = self.a ** 2 * u1 / np.maximum(1 - u1, 1e-300)
        ct = 1 / np.sqrt(1 + t2)
        st = np.sqrt(np.maximum(0, 1 - ct * ct))
        phi = 2 * np.pi * u2
        m = np.stack([st * np.cos(phi), st * np.sin(phi), ct], -1)
        wi = 2 * np.sum(wo * m, 1, keepdims=True) * m - wo
        ok = (wo[:, 2] > 0) & (wi[:, 2] > 0)
        pdf = np.where(ok, self.pdf(wi, wo), 0.0)
        f = self.eval(wi, wo)
        weight = np.where(ok[:, None], f * wi[:, 2:3] / np.where(pdf > 0, pdf, 1)[:, None], 0.0)
        return SimpleNamespace(wi=wi, weight=weight, pdf=pdf)


def brute_force_albedo(bsdf, wo, n_theta=1500, n_phi=360):
    """∫ f(wi, wo) cos θi dωi on a fine grid in a frame whose pole is the mirror
    direction of wo (so a sharp lobe is resolved), midpoint rule; reflection only."""
    wo = np.asarray(wo, dtype=np.float64)
    wo = wo / np.linalg.norm(wo)
    r = reflect(wo[None])[0]
    # Orthonormal frame around r.
    a = np.array([1.0, 0, 0]) if abs(r[0]) < 0.9 else np.array([0, 1.0, 0])
    t = a - r * (a @ r)
    t /= np.linalg.norm(t)
    b = np.cross(r, t)
    # θ' over [0, π] with nodes crowded toward the pole: θ' = π s², s midpoints.
    s = (np.arange(n_theta) + 0.5) / n_theta
    th = np.pi * s * s
    dth = 2 * np.pi * s / n_theta
    ph = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    total = np.zeros(3)
    for i0 in range(0, n_theta, 250):
        T, P = np.meshgrid(th[i0:i0 + 250], ph, indexing="ij")
        W = (np.sin(T) * dth[i0:i0 + 250, None] * (2 * np.pi / n_phi)).ravel()
        d = (np.sin(T)[..., None] * (np.cos(P)[..., None] * t + np.sin(P)[..., None] * b) + np.cos(T)[..., None] * r).reshape(-1, 3)
        f = np.asarray(bsdf.eval(d, np.broadcast_to(wo, d.shape)), dtype=np.float64).reshape(-1, 3)
        total += np.sum(f * np.maximum(d[:, 2:3], 0) * W[:, None], 0)
    return total


class PhongOriginal(Lambert):
    """Phong's 1975 shading as a BRDF: kd/π + ks (n+2)/(2π) cos^n α / cos θi, α the angle
    between wi and the mirror direction of wo (not reciprocal; a beam from grazing wi gains energy).
    Sampled cosine-weighted, consistently."""

    def __init__(self, kd=0.3, ks=0.3, n=10):
        super().__init__(kd)
        self.ks, self.n = ks, n

    def eval(self, wi, wo):
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        c = np.clip(np.sum(wi * reflect(wo), 1), 0, 1)
        spec = self.ks * (self.n + 2) / (2 * np.pi) * c ** self.n / np.maximum(wi[:, 2], 1e-4)
        return super().eval(wi, wo) + np.where(up, spec, 0.0)[:, None]
