"""A user's own BSDF in plain numpy, for `gonio check examples/user_bsdf.py:Lambert`.

Any object with vectorized eval / pdf / sample in gonio's conventions is a BSDF
to gonio's analysis functions (see `help(gonio.protocol)`): directions are
(N, 3) arrays in the local frame (z = normal), wi toward the light, wo toward
the viewer; eval is f without the cosine; sample(wo, u) draws wi from uniforms
u (N, 3) and returns .wi, .weight = f·|cos θi|/pdf and .pdf.
"""

from types import SimpleNamespace

import numpy as np


class Lambert:
    """f = ρ/π above the surface, sampled cosine-weighted."""

    def __init__(self, rho=0.8):
        self.rho = rho

    def eval(self, wi, wo):
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        return np.where(up, self.rho / np.pi, 0.0)[:, None].repeat(3, axis=1)

    def pdf(self, wi, wo):
        up = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        return np.where(up, wi[:, 2] / np.pi, 0.0)

    def sample(self, wo, u):
        r, phi = np.sqrt(u[:, 1]), 2 * np.pi * u[:, 2]
        wi = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u[:, 1])], axis=1)
        pdf = self.pdf(wi, wo)
        weight = np.where(pdf > 0, self.rho, 0.0)[:, None].repeat(3, axis=1)
        return SimpleNamespace(wi=wi, weight=weight, pdf=pdf)


class ForgotCosine(Lambert):
    """A classic bug: weight = f/pdf, the |cos θi| forgotten."""

    def sample(self, wo, u):
        s = super().sample(wo, u)
        s.weight = np.where(s.pdf > 0, self.rho / np.pi / np.maximum(s.pdf, 1e-30), 0.0)[:, None].repeat(3, axis=1)
        return s
