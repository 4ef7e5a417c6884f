"""Reflectance: directional and bi-hemispherical albedo, the reflection equation.

Everything here takes a `gonio.BSDF` or any object of the BSDF protocol
(see `gonio.protocol`) and works in the BSDF's local frame (z = normal)
unless a `normal` is given.

The integrals ∫ f(wi, wo) L(wi) |cos θi| dωi are computed in two ways:

* **quadrature**: Gauss-Legendre in |cos θi| times the periodic trapezoid rule
  in φi, at successively doubled resolutions; converged when two levels agree;
* **importance sampling**: BSDF sampling and cosine sampling combined by
  the balance heuristic (Veach 1997, §9.2), on randomized (scrambled Sobol')
  points; the error is two standard errors over independent replicates.

Quadrature is used where it converges and a quick sampled estimate agrees
with it; otherwise (a sharp lobe between the quadrature nodes) sampling is
used. Delta lobes (ideal mirror, ideal refraction) are always integrated from
the sample weights, as `eval` is 0 for them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .protocol import as_bsdf

_COMPONENTS = ("reflection", "transmission", "all")


@dataclass(frozen=True)
class Albedo:
    """An integral with its estimated absolute error (≈ a 95 % bound).

    `value` and `error` are RGB arrays of shape (..., 3); `method` says how it
    was computed ("quadrature", "sampling", each "+delta" when delta lobes
    contributed). Unpacks as `value, error = gonio.albedo(b, wo)`.
    """

    value: np.ndarray
    error: np.ndarray
    method: object

    def __iter__(self):
        return iter((self.value, self.error))

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.value, dtype=dtype)

    def __repr__(self) -> str:
        v = np.array2string(np.asarray(self.value), precision=5, separator=", ")
        e = np.max(self.error)
        return f"Albedo({v} ± {e:.1e}, {self.method})"


# ---------------------------------------------------------------------------
# the integrator


@lru_cache(maxsize=None)
def _gauss_legendre01(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


@lru_cache(maxsize=32)
def _hemisphere_nodes(n_mu: int, sign: float):
    """Quadrature nodes (K, 3) and weights (K,) for ∫ g(ω) |cos θ| dω over one hemisphere."""
    mu, wmu = _gauss_legendre01(n_mu)
    n_phi = 2 * n_mu
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    m, p = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(np.maximum(0.0, 1.0 - m * m))
    d = np.stack([s * np.cos(p), s * np.sin(p), sign * m], axis=-1).reshape(-1, 3)
    w = (wmu[:, None] * m * (2 * np.pi / n_phi)).reshape(-1)
    d.setflags(write=False)
    w.setflags(write=False)
    return d, w


def _sides(wo_z: float, component: str):
    up = 1.0 if wo_z >= 0 else -1.0
    if component == "reflection":
        return [up]
    if component == "transmission":
        return [-up]
    return [up, -up]


def _in_component(wi_z, wo_z: float, component: str):
    same = wi_z * (1.0 if wo_z >= 0 else -1.0) > 0
    if component == "reflection":
        return same
    if component == "transmission":
        return ~same & (wi_z != 0)
    return wi_z != 0


def _quadrature(ad, wo, radiance, component, n_mu, importance, beam=False):
    dirs, weights = [], []
    for sign in _sides(wo[2], component):
        d, w = _hemisphere_nodes(n_mu, sign)
        dirs.append(d)
        weights.append(w)
    d = np.concatenate(dirs)
    w = np.concatenate(weights)
    wob = np.broadcast_to(wo, d.shape)
    f = ad.eval(wob, d) if beam else ad.eval(d, wob, importance=importance)
    if radiance is not None:
        f = f * radiance(d)
    f = np.where(np.isfinite(f), f, np.nan)
    return (f * w[:, None]).sum(0)


def _cosine_sample(u2, sides):
    """Cosine-weighted directions on the hemispheres `sides`; their density."""
    n = len(u2)
    k = len(sides)
    pick = np.minimum((u2[:, 0] * k).astype(int), k - 1)
    u0 = u2[:, 0] * k - pick
    r = np.sqrt(u0)
    phi = 2 * np.pi * u2[:, 1]
    z = np.sqrt(np.maximum(0.0, 1.0 - u0))
    sign = np.asarray(sides)[pick]
    d = np.stack([r * np.cos(phi), r * np.sin(phi), sign * z], axis=-1)
    return d, z / (np.pi * k) * np.ones(n)


def _cos_pdf(d, sides):
    k = len(sides)
    on = np.zeros(len(d), bool)
    for s in sides:
        on |= d[:, 2] * s > 0
    return np.where(on, np.abs(d[:, 2]) / (np.pi * k), 0.0)


#: Sobol' direction numbers of dimensions 2–10 (Joe & Kuo 2008, "Constructing Sobol
#: sequences with better two-dimensional projections", table new-joe-kuo-6.21201):
#: (degree s, coefficients a, initial m_1..m_s); dimension 1 is van der Corput's.
_JOE_KUO = ((1, 0, (1,)), (2, 1, (1, 3)), (3, 1, (1, 3, 1)), (3, 2, (1, 1, 1)), (4, 1, (1, 1, 3, 3)),
            (4, 4, (1, 3, 5, 13)), (5, 2, (1, 1, 5, 5, 17)), (5, 4, (1, 1, 5, 5, 5)), (5, 7, (1, 1, 7, 11, 19)))


def _sobol_directions(m: int, d: int) -> np.ndarray:
    """(d, m) direction numbers v_j = m_j · 2^(m − j), for 2^m points (Bratley & Fox 1988's recurrence)."""
    if d > len(_JOE_KUO) + 1:
        raise ValueError(f"_sobol: at most {len(_JOE_KUO) + 1} dimensions, asked for {d}")
    v = np.zeros((d, m), dtype=np.uint64)
    for k in range(d):
        s, a, mi = (m, 0, (1,) * m) if k == 0 else _JOE_KUO[k - 1]
        mm = list(mi[:m])
        for i in range(s, m):
            x = mm[i - s] ^ (mm[i - s] << s)
            for j in range(1, s):
                if (a >> (s - 1 - j)) & 1:
                    x ^= mm[i - j] << j
            mm.append(x)
        v[k] = [mj << (m - 1 - j) for j, mj in enumerate(mm)]
    return v


@lru_cache(maxsize=16)
def _sobol_base(m: int, d: int) -> np.ndarray:
    """The first 2^m points of the unscrambled Sobol' sequence in d dimensions, in
    Gray-code order (as scipy.stats.qmc.Sobol, whose import costs ~1.5 s): point k
    is the XOR of the direction numbers of the set bits of gray(k) = k ^ (k >> 1)."""
    v = _sobol_directions(m, d)
    k = np.arange(1 << m, dtype=np.uint64)
    g = k ^ (k >> np.uint64(1))
    x = np.zeros((1 << m, d), dtype=np.uint64)
    for j in range(m):
        x ^= ((g >> np.uint64(j)) & np.uint64(1))[:, None] * v[:, j][None, :]
    pts = x.astype(np.float64) / float(1 << m)
    pts.setflags(write=False)
    return pts


def _sobol(n: int, seed: int, d: int = 5):
    """2^m ≥ n Sobol' points in d dimensions, randomly shifted (Cranley-Patterson) by `seed`:
    each replicate is an unbiased estimate, their spread an honest error.
    Dimensions: 3 for the BSDF's sample(), 2 for the cosine strategy (+2 for a random wo)."""
    m = int(np.ceil(np.log2(max(n, 2))))
    shift = np.random.default_rng(seed).random(d)
    u = _sobol_base(m, d) + shift
    return np.minimum(u - np.floor(u), np.nextafter(1.0, 0.0))


def _sampled(ad, wo, radiance, component, n, replicates, importance, seed, beam=False, wo_from_u=None):
    """(smooth part, delta part) per replicate, each (R, 3).

    With `wo_from_u`, each sample has its own wo = wo_from_u(u2) (all on the side of `wo`),
    and the result is the mean of the integral over that distribution of wo."""
    sides = _sides(wo[2], component)
    smooth = np.zeros((replicates, 3))
    delta = np.zeros((replicates, 3))
    any_delta = False
    for r in range(replicates):
        u = _sobol(n, seed * 1009 + r, 5 if wo_from_u is None else 7)
        m = len(u)
        wos = np.broadcast_to(wo, (m, 3)) if wo_from_u is None else wo_from_u(u[:, 5:7])
        s = ad.sample(wos, u[:, :3], importance=importance or beam)
        inside = s.valid & _in_component(s.wi[:, 2], wo[2], component)
        # Delta lobes: the weight is the whole contribution.
        dm = inside & s.delta
        if dm.any():
            any_delta = True
            w = s.weight[dm]
            if radiance is not None:
                w = w * radiance(s.wi[dm])
            delta[r] = np.nansum(w, 0) / m
        # Smooth lobes: balance heuristic of BSDF sampling and cosine sampling.
        bm = inside & ~s.delta
        dc, _ = _cosine_sample(u[:, 3:5], sides)
        x = np.concatenate([s.wi[bm], dc])
        if len(x):
            wox = np.concatenate([wos[bm], wos])
            # (with beam=True the BSDF's sampling is only a proposal for f(wo, x))
            f = ad.eval(wox, x) if beam else ad.eval(x, wox, importance=importance)
            if radiance is not None:
                f = f * radiance(x)
            pb = np.maximum(ad.pdf(x, wox), 0.0)
            pc = _cos_pdf(x, sides)
            g = f * np.abs(x[:, 2:3]) / (m * (pb + pc))[:, None]
            g = np.where((pb + pc)[:, None] > 0, g, 0.0)
            smooth[r] = g.sum(0)
    return smooth, delta, any_delta


def _integrate_parts(ad, wo, radiance, component, tol, importance, samples, seed=1, beam=False):
    """∫ f(wi, wo) L(wi) |cos θi| dωi over `component`, split into the smooth
    part (from eval) and the delta part (from sample weights):
    (smooth, smooth_err, delta, delta_err, method)."""
    if component not in _COMPONENTS:
        raise ValueError(f"'component' must be one of {', '.join(_COMPONENTS)}, got {component!r}")
    wo = np.asarray(wo, dtype=np.float64).reshape(3)
    nrm = np.linalg.norm(wo)
    if not np.isfinite(nrm) or nrm == 0:
        raise ValueError(f"'wo' must be a nonzero finite direction, got {wo.tolist()}")
    wo = wo / nrm

    # Quadrature at doubled resolutions until two levels agree.
    prev, q, q_err = None, None, np.full(3, np.inf)
    for n_mu in (16, 32, 64, 128, 256):
        q = _quadrature(ad, wo, radiance, component, n_mu, importance, beam)
        if prev is not None:
            q_err = np.abs(q - prev)
            if np.all(q_err <= tol / 2):
                break
            if n_mu >= 64 and np.max(q_err) > 50 * tol:
                break            # far from converging: a sharp lobe, sampling will do better
        prev = q
    # A quick sampled estimate: catches lobes that fall between the nodes, and
    # delta lobes, which only sampling sees.
    reps = 8
    sm, de, any_delta = _sampled(ad, wo, radiance, component, max(samples // 16, 1024), reps, importance, seed, beam)
    s_val, s_err = sm.mean(0), 2 * sm.std(0, ddof=1) / np.sqrt(reps)
    d_val, d_err = de.mean(0), 2 * de.std(0, ddof=1) / np.sqrt(reps)
    quad_ok = np.all(np.isfinite(q)) and np.all(q_err <= tol / 2) and np.all(np.abs(q - s_val) <= 3 * s_err + tol)
    if quad_ok:
        value, err, method = q, q_err, "quadrature"
    else:
        reps = 16
        sm, de, any_delta = _sampled(ad, wo, radiance, component, samples // reps, reps, importance, seed + 1, beam)
        s_val, s_err = sm.mean(0), 2 * sm.std(0, ddof=1) / np.sqrt(reps)
        d_val, d_err = de.mean(0), 2 * de.std(0, ddof=1) / np.sqrt(reps)
        # Quadrature only if it agrees with the sampled estimate (a lobe between its nodes
        # makes two levels agree on the wrong value) and is the more precise of the two.
        agree = np.all(np.abs(q - s_val) <= 3 * s_err + tol)
        if np.all(np.isfinite(q)) and agree and np.max(q_err) < np.max(s_err):
            value, err, method = q, q_err, "quadrature"
        else:
            value, err, method = s_val, s_err, "sampling"
    if any_delta:
        method = "delta" if not np.any(value) else method + "+delta"
    else:
        d_val, d_err = np.zeros(3), np.zeros(3)
    return value, err, d_val, d_err, method


def _integrate(ad, wo, radiance, component, tol, importance, samples, seed=1, beam=False):
    """The whole integral: (value, error, method)."""
    v, e, dv, de, m = _integrate_parts(ad, wo, radiance, component, tol, importance, samples, seed, beam)
    return v + dv, e + de, m


def _over_directions(fn, wo):
    wo = np.asarray(wo, dtype=np.float64)
    if wo.ndim == 0 or wo.shape[-1] != 3:
        raise ValueError(f"'wo' must have shape (..., 3), got {wo.shape}")
    lead = wo.shape[:-1]
    vals, errs, methods = [], [], []
    for w in wo.reshape(-1, 3):
        v, e, m = fn(w)
        vals.append(v)
        errs.append(e)
        methods.append(m)
    value = np.array(vals).reshape(lead + (3,))
    error = np.array(errs).reshape(lead + (3,))
    method = methods[0] if len(set(methods)) == 1 else methods
    return Albedo(value, error, method)


# ---------------------------------------------------------------------------
# public API


def albedo(bsdf, wo, *, component: str = "reflection", tol: float = 1e-3, importance: bool = False,
           beam: bool = False, samples: int = 1 << 17) -> Albedo:
    """Directional albedo ρ(wo) = ∫ f(wi, wo) |cos θi| dωi, RGB, with an error estimate.

    `wo`: a direction (3,) or directions (..., 3) in the local frame.
    `component`: "reflection" (the hemisphere of wo: the hemispherical-
    directional reflectance), "transmission" (the other hemisphere) or "all".
    `importance=True` integrates the adjoint BSDF: ∫ f(wo, wi) |cos θi| dωi,
    the fraction of energy arriving from wo that is scattered (what energy
    conservation bounds by 1 for transmissive BSDFs too), as the BSDF's own
    adjoint mode computes it. `beam=True` integrates over the *second*
    argument instead, E(w) = ∫ f(w, x) |cos θx| dωx in radiance mode (delta
    lobes by their importance-mode weights): the fraction of a beam arriving
    from w that leaves in any direction, energy conservation proper, without
    assuming reciprocity (the BSDF's sampling then serves only as a proposal).
    `tol`: the target absolute accuracy (default 1e-3).

    >>> rho, err = gonio.albedo(gonio.load({"type": "diffuse", "reflectance": 0.5}), [0, 0, 1])
    """
    ad = as_bsdf(bsdf)
    return _over_directions(lambda w: _integrate(ad, w, None, component, tol, importance, samples, beam=beam), wo)


def bihemispherical_albedo(bsdf, *, component: str = "reflection", side: int = 1, tol: float = 1e-3,
                           max_samples: int = 1 << 22) -> Albedo:
    """Bi-hemispherical albedo ρhh = (1/π) ∫ ρ(wo) |cos θo| dωo over the hemisphere `side` (+1 above).

    The 4D integral is estimated directly: wo cosine-distributed, wi by the
    balance heuristic of BSDF and cosine sampling (delta lobes by their
    weights), on 16 randomized Sobol' replicates whose spread gives the error
    (two standard errors); the sample count doubles until the error is below
    `tol`/2 or reaches `max_samples`. (A nested quadrature would need to find
    kinks such as the critical angle of total internal reflection.)
    """
    if component not in _COMPONENTS:
        raise ValueError(f"'component' must be one of {', '.join(_COMPONENTS)}, got {component!r}")
    if side not in (1, -1):
        raise ValueError(f"'side' must be +1 (above the surface) or -1 (below), got {side}")
    ad = as_bsdf(bsdf)

    def wo_from_u(u2):
        d, _ = _cosine_sample(u2, [float(side)])
        return d

    reps = 16
    n = 1 << 12
    while True:
        sm, de, any_delta = _sampled(ad, np.array([0, 0, float(side)]), None, component, n, reps, False, 17,
                                     wo_from_u=wo_from_u)
        tot = sm + de
        value = tot.mean(0)
        err = 2 * tot.std(0, ddof=1) / np.sqrt(reps)
        if np.all(err <= tol / 2) or n * reps * 2 > max_samples:
            break
        n *= 2
    method = "sampling" + ("+delta" if any_delta else "")
    return Albedo(value, err, method)


@dataclass(frozen=True)
class AlbedoTable:
    """ρ(θo) for a range of viewing angles (radians), with errors and methods."""

    theta: np.ndarray
    value: np.ndarray
    error: np.ndarray
    method: list

    def to_text(self) -> str:
        rows = [f"{'theta_o':>8}  {'R':>8} {'G':>8} {'B':>8}  {'± err':>8}  method"]
        for t, v, e, m in zip(self.theta, self.value, self.error, self.method):
            rows.append(f"{np.degrees(t):7.2f}°  {v[0]:8.5f} {v[1]:8.5f} {v[2]:8.5f}  {e.max():8.1e}  {m}")
        return "\n".join(rows)

    def __str__(self) -> str:
        return self.to_text()


def albedo_table(bsdf, theta=None, *, phi: float = 0.0, component: str = "reflection",
                 tol: float = 1e-3) -> AlbedoTable:
    """ρ(θo) at viewing angles `theta` (radians; default 0°, 5°, ..., 85°, 89°) and azimuth `phi`."""
    ad = as_bsdf(bsdf)
    if theta is None:
        theta = np.radians(np.r_[np.arange(0, 90, 5), 89.0])
    theta = np.atleast_1d(np.asarray(theta, dtype=np.float64))
    wo = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    a = albedo(ad, wo, component=component, tol=tol)
    m = a.method if isinstance(a.method, list) else [a.method] * len(theta)
    return AlbedoTable(theta, a.value, a.error, m)


# ---------------------------------------------------------------------------
# the reflection equation


def _frame(normal, tangent):
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        raise ValueError(f"'normal' must be a nonzero finite vector, got {n.tolist()}")
    n = n / np.linalg.norm(n)
    if tangent is None:
        a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
        t = a - n * (a @ n)
    else:
        t = np.asarray(tangent, dtype=np.float64).reshape(3)
        t = t - n * (t @ n)
        if np.linalg.norm(t) < 1e-9:
            raise ValueError("'tangent' must not be parallel to 'normal'")
    t = t / np.linalg.norm(t)
    b = np.cross(n, t)
    return np.stack([t, b, n])   # rows: local axes in world coordinates


def envmap_lookup(env: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a lat-long environment map (H, W, 3) in world directions d (N, 3).

    Row 0 is the zenith (+z), the last row the nadir; column j is centred on
    φ = 2π (j + ½) / W, with φ measured from +x toward +y.
    """
    h, w = env.shape[:2]
    theta = np.arccos(np.clip(d[:, 2], -1, 1))
    phi = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
    y = np.clip(theta / np.pi * h - 0.5, 0, h - 1)
    x = phi / (2 * np.pi) * w - 0.5
    y0 = np.floor(y).astype(int)
    y1 = np.minimum(y0 + 1, h - 1)
    x0 = np.floor(x).astype(int)
    fy = (y - y0)[:, None]
    fx = (x - x0)[:, None]
    x1 = (x0 + 1) % w
    x0 = x0 % w
    top = env[y0, x0] * (1 - fx) + env[y0, x1] * fx
    bot = env[y1, x0] * (1 - fx) + env[y1, x1] * fx
    return top * (1 - fy) + bot * fy


def _radiance_fn(incident, to_world):
    """incident -> L(local directions) (N, 3)."""
    if callable(incident):
        def L(d):
            v = np.asarray(incident(d @ to_world), dtype=np.float64)
            if v.shape == (len(d),):
                v = np.repeat(v[:, None], 3, 1)
            if v.shape != (len(d), 3):
                raise ValueError(f"the incident radiance function returned shape {v.shape}, expected ({len(d)}, 3) or ({len(d)},)")
            return v
        return L
    a = np.asarray(incident, dtype=np.float64)
    if a.ndim == 3 and a.shape[2] == 3:
        if a.shape[0] < 2 or a.shape[1] < 2:
            raise ValueError(f"an environment map must be at least 2 x 2 pixels, got {a.shape[:2]}")
        if not np.all(np.isfinite(a)) or a.min() < 0:
            raise ValueError("the environment map has negative or non-finite values")
        return lambda d: envmap_lookup(a, d @ to_world)
    if a.ndim == 0 or a.shape == (3,) or a.shape == (1,):
        c = np.broadcast_to(a.reshape(-1), (3,)).copy()
        return lambda d: np.broadcast_to(c, (len(d), 3))
    raise ValueError(f"'incident' must be a constant (number or RGB), a function of direction, "
                     f"or an (H, W, 3) lat-long environment map; got an array of shape {a.shape}")


def reflect(bsdf, wo, incident, *, normal=(0.0, 0.0, 1.0), tangent=None, component: str = "all",
            tol: float = 1e-3, samples: int = 1 << 17) -> Albedo:
    """The reflection equation Lo(wo) = ∫ f(wi, wo) Li(wi) |cos θi| dωi, RGB with an error estimate.

    `wo` (3,) or (..., 3) and the incident radiance are in world coordinates;
    the surface's local frame is given by `normal` (default +z, so world =
    local) and optionally `tangent`. `incident` is one of:

    * a constant (number or RGB): the same radiance from every direction,
      e.g. an overcast white-out, where sky and snow are equally bright;
    * a function of world directions (N, 3) -> (N, 3) or (N,);
    * a lat-long environment map, an (H, W, 3) array (see `envmap_lookup`).

    `component="all"` integrates both hemispheres (transmission too).
    Under a constant sky a Lambertian surface reflects Lo = ρd·Lsky for any
    orientation: the lecture's white-out.
    """
    ad = as_bsdf(bsdf)
    frame = _frame(normal, tangent)
    L = _radiance_fn(incident, frame)
    return _over_directions(lambda w: _integrate(ad, frame @ w, L, component, tol, False, samples), wo)
