"""Directions in the local shading frame (z = normal), vectorized with numpy."""

from __future__ import annotations

import numpy as np


def spherical(theta, phi=0.0) -> np.ndarray:
    """Unit directions from θ (from the normal) and φ (from the tangent), radians; shape (..., 3)."""
    theta, phi = np.broadcast_arrays(np.asarray(theta, dtype=np.float64), np.asarray(phi, dtype=np.float64))
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)


def angles(w) -> tuple[np.ndarray, np.ndarray]:
    """(θ, φ) of directions (..., 3), φ in [0, 2π)."""
    w = np.asarray(w, dtype=np.float64)
    theta = np.arccos(np.clip(w[..., 2], -1.0, 1.0))
    phi = np.mod(np.arctan2(w[..., 1], w[..., 0]), 2 * np.pi)
    return theta, phi


def reflect(w) -> np.ndarray:
    """Mirror directions about the normal: (−x, −y, z)."""
    w = np.asarray(w, dtype=np.float64)
    return w * np.array([-1.0, -1.0, 1.0])


def half_vector(wi, wo) -> np.ndarray:
    h = np.asarray(wi, dtype=np.float64) + np.asarray(wo, dtype=np.float64)
    n = np.linalg.norm(h, axis=-1, keepdims=True)
    return np.divide(h, n, out=np.zeros_like(h), where=n > 0)


def half_diff(wi, wo) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rusinkiewicz's (θh, φh, θd, φd) of direction pairs (the parameterization of MERL)."""
    wi = np.asarray(wi, dtype=np.float64)
    h = half_vector(wi, wo)
    th = np.arccos(np.clip(h[..., 2], -1, 1))
    ph = np.arctan2(h[..., 1], h[..., 0])
    c, s = np.cos(-ph), np.sin(-ph)
    x = c * wi[..., 0] - s * wi[..., 1]
    y = s * wi[..., 0] + c * wi[..., 1]
    z = wi[..., 2]
    c, s = np.cos(-th), np.sin(-th)
    dx = c * x + s * z
    dz = -s * x + c * z
    td = np.arccos(np.clip(dz, -1, 1))
    pd = np.arctan2(y, dx)
    return th, ph, td, pd


def from_half_diff(theta_h, phi_h, theta_d, phi_d) -> tuple[np.ndarray, np.ndarray]:
    """(wi, wo) from Rusinkiewicz angles."""
    d = spherical(theta_d, phi_d)
    th = np.asarray(theta_h, dtype=np.float64)
    c, s = np.cos(th), np.sin(th)
    x = c * d[..., 0] + s * d[..., 2]
    z = -s * d[..., 0] + c * d[..., 2]
    y = d[..., 1]
    ph = np.asarray(phi_h, dtype=np.float64)
    c, s = np.cos(ph), np.sin(ph)
    wi = np.stack([c * x - s * y, s * x + c * y, z], axis=-1)
    h = spherical(theta_h, phi_h)
    wo = 2 * np.sum(wi * h, axis=-1, keepdims=True) * h - wi
    return wi, wo
