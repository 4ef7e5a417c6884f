"""The virtual gonio-reflectometer: ray-trace a microsurface, measure its BRDF.

    >>> import gonio.microsurface as ms
    >>> h = ms.heightfield("gaussian", 1024, alpha=0.5)     # Beckmann slopes, α = 0.5
    >>> ms.slope_stats(h)["alpha"]                          # measured: 0.5
    >>> g = ms.heightfield("ggx", 1024, alpha=0.5)          # GGX slopes (median tan θm = α)
    >>> m = ms.simulate(h, {"type": "mirror"}, wi=[0.5, 0, 0.866], grid=16, rays=10**6)
    >>> m.energy_single, m.energy_multi                     # white mirrors: they sum to 1
    >>> b = ms.measure_brdf(h, {"type": "mirror"}, "rough.gbtf", n=8)   # a gonio.BSDF ('tabulated')

Facets: {"type": "mirror"} (white), {"type": "mirror", "eta": 1.5}
(dielectric Fresnel), {"type": "mirror", "material": "Au"} (conductor), or
any gonio BSDF dictionary (its reflection, sampled at each bounce).
Height fields: 'gaussian' (alpha, corr, seed), 'ggx' (alpha, corr, seed), 'woven' (threads,
amplitude), 'bumps' (count, radius, amplitude), 'flat'; or any (n, n)
float32 array with n even, in units of the grid spacing.

Method (see crates/gonio/src/microsurface/mod.rs): an explicit, periodic,
triangulated height field traced by a 2-D DDA; Beckmann slopes come from a
Gaussian random field (so they are exactly Gaussian); GGX slopes from the
same field with its facet-slope magnitudes remapped to GGX's distribution
and re-integrated (alternating projections); not Heitz & Dupuy's
stochastic walk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core


def heightfield(kind: str, n: int, **params) -> np.ndarray:
    """A periodic height field, (n, n) float32 (rows = y)."""
    return _core.heightfield(kind, int(n), **params)


def _heights(h) -> np.ndarray:
    a = np.asarray(h)
    if a.ndim != 2:
        raise ValueError(f"'heights' must be an (n, n) array, got shape {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float32)


def slope_stats(h) -> dict:
    """Facet slope statistics: var_x, var_y, corr_xy, kurtosis_x/y (excess),
    mean_tan2, alpha (= √mean_tan2, Beckmann's α) and median_tan (GGX's α)."""
    return _core.slope_stats(_heights(h))


def slope_sample(h, stride: int = 12) -> np.ndarray:
    """Slopes (∂h/∂x, ∂h/∂y) of one facet every `stride` cells each way, all
    four triangle kinds equally (nearly independent samples for a
    histogram test), shape (N, 2)."""
    return _core.slope_sample(_heights(h), int(stride))


def grid_centers(n: int) -> np.ndarray:
    """Bin-centre directions of the n × n equal-projected-solid-angle grid, (n², 3)."""
    return _core.grid_centers(int(n))


def grid_cells(n: int, w) -> np.ndarray:
    """Bin index of each direction (..., 3)."""
    w = np.asarray(w, dtype=np.float32)
    return _core.grid_cells(int(n), np.ascontiguousarray(w.reshape(-1, 3))).reshape(w.shape[:-1])


def _concentric(u, v):
    """Shirley-Chiu concentric map of [0,1]² to the unit disk (as gonio's warp)."""
    a, b = 2 * np.asarray(u) - 1, 2 * np.asarray(v) - 1
    r = np.where(np.abs(a) > np.abs(b), a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(np.abs(a) > np.abs(b), np.pi / 4 * b / a, np.pi / 2 - np.pi / 4 * a / b)
    phi = np.nan_to_num(phi)
    return r * np.cos(phi), r * np.sin(phi)


def bin_directions(n: int, sub: int = 8) -> np.ndarray:
    """`sub`² directions per bin (midpoints in the square), shape (n², sub², 3)."""
    k = (np.arange(sub) + 0.5) / sub
    out = np.empty((n * n, sub * sub, 3))
    for c in range(n * n):
        iu, iv = c % n, c // n
        uu, vv = np.meshgrid((iu + k) / n, (iv + k) / n)
        x, y = _concentric(uu.ravel(), vv.ravel())
        out[c] = np.stack([x, y, np.sqrt(np.maximum(0, 1 - x * x - y * y))], -1)
    return out


def analytic_bins(distribution: str, alpha: float, wi, n: int, *, eta=None, height_correlated=True, sub: int = 8) -> np.ndarray:
    """The analytic single-scattering BRDF F D G2/(4 cos cos) averaged over
    each bin of the n × n grid (what the histogram estimates), (n²,)."""
    d = bin_directions(n, sub).reshape(-1, 3)
    wi = np.broadcast_to(np.asarray(wi, dtype=np.float64) / np.linalg.norm(wi), d.shape)
    f = _core.microfacet_brdf(distribution, float(alpha), np.ascontiguousarray(wi), np.ascontiguousarray(d), height_correlated, eta)
    return f.reshape(n * n, sub * sub).mean(axis=1)


@dataclass(frozen=True)
class Measurement:
    """One incident direction's measurement: BRDF estimates per bin, RGB (n², 3)."""

    wi: np.ndarray
    grid: int
    single: np.ndarray
    multi: np.ndarray
    count_single: np.ndarray
    count_multi: np.ndarray
    energy_single: np.ndarray
    energy_multi: np.ndarray
    rays: int
    lost: int
    max_bounces_seen: int

    @property
    def total(self) -> np.ndarray:
        return self.single + self.multi

    def sigma_single(self) -> np.ndarray:
        """Binomial standard deviation of the single-scattering estimate per bin (unit-weight rays)."""
        c = self.count_single.astype(float)
        return np.sqrt(c * (1 - c / self.rays)) / (self.rays * np.pi / self.grid**2)


def simulate(h, facet, wi, *, grid: int = 16, rays: int = 1_000_000, max_bounces: int = 100, seed: int = 1) -> Measurement:
    """Shoot `rays` rays from direction `wi` (toward the light) onto the tile."""
    wi = np.asarray(wi, dtype=np.float64)
    r = _core.simulate(_heights(h), dict(facet), [float(x) for x in wi], int(grid), int(rays), int(max_bounces), int(seed))
    return Measurement(wi / np.linalg.norm(wi), grid, r["single"], r["multi"], r["count_single"], r["count_multi"],
                       np.array(r["energy_single"]), np.array(r["energy_multi"]), r["rays"], r["lost"], r["max_bounces_seen"])


def measure_brdf(h, facet, filename, *, n: int = 8, rays: int = 200_000, max_bounces: int = 100, seed: int = 1, description: str = ""):
    """Tabulate the full BRDF (n² incident × n² outgoing bins) into a .gbtf
    file and load it as a gonio BSDF of type 'tabulated'."""
    import json

    from ._bsdf import load

    desc = description or json.dumps({"made_by": "gonio.microsurface.measure_brdf", "facet": dict(facet), "n": n, "rays": rays, "seed": seed})
    _core.measure_btf(_heights(h), dict(facet), str(filename), n, n, 1, 1, int(rays), int(max_bounces), int(seed), desc)
    return load({"type": "tabulated", "filename": str(filename)})


def _disk_mesh(n: int):
    k = np.linspace(0, 1, n + 1)
    uu, vv = np.meshgrid(k, k)
    return _concentric(uu, vv)


def plot_lobes(alpha: float = 0.5, thetas_deg=(0, 30, 60, 80), *, n: int = 1024, grid: int = 24, rays: int = 1_000_000, facet=None, filename=None, distribution: str = "beckmann"):
    """Simulated single and multiple scattering vs the analytic BRDF of the
    same distribution ('beckmann' or 'ggx'), f·cos θo over the projected
    hemisphere (disk), one row per incident angle; the last column is the
    in-plane slice."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    facet = facet or {"type": "mirror"}
    kind = {"beckmann": "gaussian", "ggx": "ggx"}[distribution]
    h = heightfield(kind, n, alpha=alpha, corr=1.5, seed=3)
    X, Y = _disk_mesh(grid)
    centers = grid_centers(grid)
    fig, axes = plt.subplots(len(thetas_deg), 4, figsize=(12, 2.9 * len(thetas_deg)), squeeze=False)
    for row, td in zip(axes, thetas_deg):
        t = np.radians(td)
        wi = np.array([np.sin(t), 0.0, np.cos(t)])
        m = simulate(h, facet, wi, grid=grid, rays=rays)
        ana = analytic_bins(distribution, alpha, wi, grid)
        vmax = max(m.single[:, 0].max(), ana.max()) * 1.0
        for ax, data, title in [(row[0], m.single[:, 0], "simulated, single"), (row[1], ana, "analytic D G2 / 4cos cos"), (row[2], m.multi[:, 0], f"simulated, multiple (+{m.energy_multi[0]:.3f})")]:
            ax.pcolormesh(X, Y, data.reshape(grid, grid), vmin=0, vmax=vmax if "multiple" not in title else None, cmap="magma", shading="flat")
            ax.set_aspect("equal")
            ax.set_axis_off()
            ax.set_title(f"θi = {td}°: {title}", fontsize=8)
        # In-plane slice: bins whose centre is within the plane of incidence.
        sel = np.abs(centers[:, 1]) < 0.5 / grid * 2
        th = np.degrees(np.arccos(np.clip(centers[sel, 2], -1, 1))) * np.sign(centers[sel, 0])
        o = np.argsort(th)
        row[3].plot(th[o], m.single[sel, 0][o], "o-", ms=3, label="sim single")
        row[3].plot(th[o], ana[sel][o], "k--", label="analytic")
        row[3].plot(th[o], m.total[sel, 0][o], "s-", ms=3, label="sim single+multi")
        row[3].set_xlabel("θo (signed, plane of incidence)", fontsize=7)
        row[3].set_yscale("log")
        top = float(max(m.total[sel, 0].max(), ana[sel].max()))
        row[3].set_ylim(top * 1e-3, top * 1.5)
        row[3].legend(fontsize=6)
        row[3].tick_params(labelsize=6)
    name = {"beckmann": "Beckmann", "ggx": "GGX"}[distribution]
    fig.suptitle(f"Virtual gonio-reflectometer: {name} height field α = {alpha}, white mirror facets, {rays:,} rays per θi", fontsize=10)
    fig.tight_layout()
    if filename:
        from ._plotbase import save

        save(fig, filename, dpi=110)
    return fig
