"""Fresnel's equations, vectorized: dielectrics from either side, conductors
with a complex IOR, Schlick's approximation, refraction and special angles.

`eta` is the relative IOR η_int/η_ext; a negative `cos_theta_i` means the
light arrives from inside (the η_int side), as in Mitsuba 3.
"""

from __future__ import annotations

import numpy as np

from . import _core


def _arr(x):
    a = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError("'cos_theta_i' must be finite")
    return a


def _check_eta(eta, name="eta"):
    eta = float(eta)
    if not np.isfinite(eta) or eta <= 0:
        raise ValueError(f"'{name}' must be a positive finite number, got {eta}")
    return eta


def dielectric(cos_theta_i, eta):
    """Unpolarized reflectance R of a dielectric interface (1 under total internal reflection)."""
    a = _arr(cos_theta_i)
    return _core.fresnel_dielectric(a.ravel(), _check_eta(eta)).reshape(a.shape)[()]


def transmittance(cos_theta_i, eta):
    """T = 1 − R."""
    return 1.0 - dielectric(cos_theta_i, eta)


def dielectric_polarized(cos_theta_i, eta):
    """(Rs, Rp): reflectance of s- (perpendicular) and p- (parallel) polarized light."""
    a = _arr(cos_theta_i)
    rs, rp = _core.fresnel_dielectric_polarized(a.ravel(), _check_eta(eta))
    return rs.reshape(a.shape)[()], rp.reshape(a.shape)[()]


def cos_theta_t(cos_theta_i, eta):
    """Signed cosine of the refracted direction (opposite side; 0 under total internal reflection)."""
    a = _arr(cos_theta_i)
    return _core.fresnel_cos_theta_t(a.ravel(), _check_eta(eta)).reshape(a.shape)[()]


def conductor_polarized(cos_theta_i, eta, k):
    """(Rs, Rp) of a conductor with complex IOR η + i k (per channel if η, k are RGB)."""
    a = _arr(cos_theta_i)
    eta, k = np.asarray(eta, dtype=np.float64), np.asarray(k, dtype=np.float64)
    if eta.ndim == 0 and k.ndim == 0:
        rs, rp = _core.fresnel_conductor_polarized(a.ravel(), float(eta), float(k))
        return rs.reshape(a.shape)[()], rp.reshape(a.shape)[()]
    eta, k = np.broadcast_arrays(eta, k)
    out = [conductor_polarized(a, e, kk) for e, kk in zip(eta.ravel(), k.ravel())]
    return np.stack([o[0] for o in out], -1), np.stack([o[1] for o in out], -1)


def conductor(cos_theta_i, eta, k):
    """Unpolarized reflectance of a conductor; RGB (..., 3) when η and k are RGB."""
    rs, rp = conductor_polarized(cos_theta_i, eta, k)
    return 0.5 * (rs + rp)


def schlick(cos_theta_i, f0):
    """Schlick's approximation F0 + (1 − F0)(1 − cos θ)⁵."""
    a = _arr(cos_theta_i)
    m = np.clip(1.0 - np.abs(a), 0.0, 1.0)
    f0 = np.asarray(f0, dtype=np.float64)
    if f0.ndim:
        m = m[..., None]
    return f0 + (1.0 - f0) * m**5


def f0(eta):
    """Normal-incidence reflectance ((η − 1)/(η + 1))²."""
    eta = np.asarray(eta, dtype=np.float64)
    return ((eta - 1) / (eta + 1)) ** 2


def critical_angle(eta_i, eta_t=1.0):
    """Critical angle arcsin(η_t/η_i) (radians) for light going from η_i into η_t; None if η_t ≥ η_i."""
    eta_i, eta_t = _check_eta(eta_i, "eta_i"), _check_eta(eta_t, "eta_t")
    return None if eta_t >= eta_i else float(np.arcsin(eta_t / eta_i))


def brewster_angle(eta_i, eta_t):
    """Brewster's angle arctan(η_t/η_i), where Rp vanishes (radians)."""
    return float(np.arctan(_check_eta(eta_t, "eta_t") / _check_eta(eta_i, "eta_i")))


def refract(w, eta):
    """Refract directions w (..., 3; pointing away from the surface) through the
    interface z = 0 with relative IOR η = η_int/η_ext. Returns (wt, valid):
    wt is zero where total internal reflection occurs."""
    w = np.asarray(w, dtype=np.float64)
    eta = _check_eta(eta)
    ci = w[..., 2]
    eta_ti = np.where(ci >= 0, 1.0 / eta, eta)
    ct2 = 1.0 - eta_ti**2 * (1.0 - ci**2)
    valid = ct2 >= 0
    ct = np.sqrt(np.maximum(ct2, 0.0)) * -np.sign(np.where(ci == 0, 1.0, ci))
    wt = np.stack([-eta_ti * w[..., 0], -eta_ti * w[..., 1], ct], axis=-1)
    return np.where(valid[..., None], wt, 0.0), valid
