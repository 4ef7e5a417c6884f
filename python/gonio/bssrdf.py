"""Subsurface scattering: the dipole diffusion BSSRDF of Jensen et al. 2001.

    >>> import gonio.bssrdf as ss
    >>> m = ss.Dipole.preset("marble")
    >>> m.total_rd                         # closed-form total diffuse reflectance (RGB)
    >>> m.rd([0.1, 1.0, 10.0])             # radial profile R_d(r), mm⁻², shape (3, 3)
    >>> ss.Dipole.from_reflectance([0.8, 0.5, 0.3], mfp=[1.0, 0.5, 0.25])   # the artist's way in

Lengths in mm, coefficients in mm⁻¹; σs is the reduced scattering
coefficient σs′. The formulas are in the Rust core (crates/gonio/src/bssrdf.rs).
"""

from __future__ import annotations

import numpy as np

from . import _core

PRESET_ETA = 1.3


def presets() -> dict[str, tuple[list[float], list[float]]]:
    """Jensen et al. 2001's measured materials: {name: (σs′ RGB, σa RGB)} in mm⁻¹."""
    return dict(_core.dipole_presets())


def _rgb(x, name: str) -> list[float]:
    a = np.broadcast_to(np.asarray(x, dtype=float), (3,))
    if not np.all(np.isfinite(a)):
        raise ValueError(f"'{name}' must be finite, got {x!r}")
    return [float(v) for v in a]


class Dipole:
    """A homogeneous translucent medium under a smooth dielectric boundary."""

    __slots__ = ("_core", "name")

    def __init__(self, sigma_a, sigma_s, eta: float = PRESET_ETA, *, _core_obj=None, name: str | None = None):
        self._core = _core_obj if _core_obj is not None else _core.CoreDipole(_rgb(sigma_a, "sigma_a"), _rgb(sigma_s, "sigma_s"), float(eta))
        self.name = name

    @classmethod
    def preset(cls, name: str) -> "Dipole":
        """One of `presets()` (e.g. 'marble', 'skin1', 'whole milk')."""
        return cls(None, None, _core_obj=_core.CoreDipole.preset(name), name=name)

    @classmethod
    def from_reflectance(cls, reflectance, mfp, eta: float = PRESET_ETA) -> "Dipole":
        """σa, σs′ from a total diffuse reflectance (colour) and a diffuse mean
        free path ℓd = 1/σtr in mm (Jensen & Buhler 2002), per channel."""
        return cls(None, None, _core_obj=_core.CoreDipole.from_reflectance(_rgb(reflectance, "reflectance"), _rgb(mfp, "mfp"), float(eta)))

    sigma_a = property(lambda self: np.array(self._core.sigma_a), doc="absorption coefficient σa (mm⁻¹)")
    sigma_s = property(lambda self: np.array(self._core.sigma_s), doc="reduced scattering coefficient σs′ (mm⁻¹)")
    eta = property(lambda self: self._core.eta, doc="relative IOR of the boundary")
    mfp = property(lambda self: np.array(self._core.mfp), doc="diffuse mean free path ℓd = 1/σtr (mm)")
    total_rd = property(lambda self: np.array(self._core.total_rd), doc="closed-form total diffuse reflectance R_d")
    r_max = property(lambda self: np.array(self._core.r_max), doc="truncation radius per channel (all but 1e-4 of the energy)")
    alpha_p = property(lambda self: np.array(self._core.alpha_p), doc="reduced albedo α′ = σs′/σt′")

    def rd(self, r) -> np.ndarray:
        """R_d(r) per channel (mm⁻²), shape r.shape + (3,)."""
        r = np.asarray(r, dtype=np.float64)
        if np.any(r < 0) or not np.all(np.isfinite(r)):
            raise ValueError("'r' must be finite radii ≥ 0 (mm)")
        return self._core.rd(np.ascontiguousarray(r.ravel())).reshape(r.shape + (3,))

    def ft(self, cos_theta) -> np.ndarray:
        """Fresnel transmittance into the medium."""
        c = np.asarray(cos_theta, dtype=np.float64)
        return self._core.ft(np.ascontiguousarray(c.ravel())).reshape(c.shape)

    def albedo(self, cos_theta) -> np.ndarray:
        """Fraction of the light arriving at cos θ that leaves the surface
        again after subsurface transport, F_t(θ) R_d (1 − F̄), RGB."""
        c = np.asarray(cos_theta, dtype=np.float64)
        return self._core.albedo(np.ascontiguousarray(c.ravel())).reshape(c.shape + (3,))

    def sample_radius(self, channel: int, u) -> np.ndarray:
        """Radii (mm) drawn from channel `channel`'s profile, exactly, truncated at r_max."""
        u = np.asarray(u, dtype=np.float64)
        return self._core.sample_radius(int(channel), np.ascontiguousarray(u.ravel())).reshape(u.shape)

    def radius_pdf(self, channel: int, r) -> np.ndarray:
        """Density of `sample_radius` per mm: R_d(r) 2πr / R_d (truncated)."""
        r = np.asarray(r, dtype=np.float64)
        return self._core.radius_pdf(int(channel), np.ascontiguousarray(r.ravel())).reshape(r.shape)

    def radius_cdf(self, channel: int, r) -> np.ndarray:
        """Fraction of the total diffuse reflectance that leaves within
        distance r (mm) of the entry point: ∫₀ʳ R_d(x) 2πx dx / R_d (untruncated)."""
        r = np.asarray(r, dtype=np.float64)
        return self._core.radius_cdf(int(channel), np.ascontiguousarray(r.ravel())).reshape(r.shape)

    def sphere_fraction(self, radius_mm) -> np.ndarray:
        """Fraction of R_d that a sphere of radius `radius_mm` returns, RGB.
        The sphere's area within chord distance r of a point is π r² up to
        r = 2R (Archimedes), so it collects the plane's profile up to its
        diameter and loses the rest: radius_cdf(2R). The renderer matches it
        (tests/test_subsurface_render.py)."""
        d = 2.0 * float(radius_mm)
        if not d > 0:
            raise ValueError(f"'radius_mm' must be > 0, got {radius_mm!r}")
        return np.array([float(self.radius_cdf(c, [d])[0]) for c in range(3)])

    def __repr__(self) -> str:
        f = lambda a: "(" + ", ".join(f"{x:.4g}" for x in a) + ")"
        head = f"'{self.name}', " if self.name else ""
        return f"Dipole({head}sigma_a={f(self.sigma_a)}, sigma_s={f(self.sigma_s)}, eta={self.eta:g})"


def plot_profiles(names=None, filename=None, r_max: float = 20.0):
    """R_d(r) per channel for the presets (log scale), one panel per material."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(names or presets().keys())
    cols = min(5, len(names))
    rows = (len(names) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    r = np.geomspace(1e-3, r_max, 400)
    for ax, n in zip(axes.flat, names):
        d = Dipole.preset(n)
        rd = d.rd(r)
        for c, col in enumerate("rgb"):
            ax.loglog(r, rd[:, c], color=col, lw=1.3)
        ax.set_title(f"{n}  Rd = ({', '.join(f'{x:.2f}' for x in d.total_rd)})", fontsize=8)
        ax.set_xlabel("r (mm)", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_ylim(1e-8, None)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    axes[0, 0].set_ylabel("R_d(r) (mm⁻²)", fontsize=7)
    fig.suptitle("Dipole diffusion profiles (Jensen et al. 2001), η = 1.3", fontsize=10)
    fig.tight_layout()
    if filename:
        from ._plotbase import save

        save(fig, filename, dpi=110)
    return fig


def lecture_scene(material: str = "skin1", *, scale: float = 25.0, size=(400, 200), spp: int = 64) -> dict:
    """The lecture's comparison: the same sphere as a BRDF (diffuse, with the
    medium's total diffuse reflectance as its albedo) and as a BSSRDF
    (`subsurface`), side by side under a small lamp. `scale` = mm per scene
    unit (the spheres have radius 0.8, i.e. 20 mm at the default)."""
    import numpy as np

    from .render import look_at

    rd = [float(x) for x in Dipole.preset(material).total_rd]
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 12},
        "sensor": {
            "type": "perspective", "fov": 32,
            "to_world": look_at((0, -6, 1.6), (0, 0, 0.75), (0, 0, 1)),
            "film": {"type": "hdrfilm", "width": size[0], "height": size[1]},
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "brdf": {"type": "sphere", "center": [-0.95, 0, 0.8], "radius": 0.8, "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": rd}}},
        "bssrdf": {"type": "sphere", "center": [0.95, 0, 0.8], "radius": 0.8, "bsdf": {"type": "subsurface", "material": material, "scale": scale}},
        "floor": {"type": "rectangle", "to_world": np.diag([8, 8, 1, 1]).tolist(), "bsdf": {"type": "diffuse", "reflectance": 0.3}},
        "lamp": {"type": "rectangle", "to_world": [[0.5, 0, 0, -1.5], [0, 0.5, 0, -1.0], [0, 0, -1, 4.0], [0, 0, 0, 1]],
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [40, 40, 40]}}},
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.05, 0.05, 0.06]}},
    }


def render_lecture(filename=None, material: str = "skin1", **kw):
    """Render `lecture_scene` and (optionally) save it as a PNG (sRGB)."""
    from .render import render, write_image

    img = render(lecture_scene(material, **kw))
    if filename:
        write_image(img, filename)
    return img
