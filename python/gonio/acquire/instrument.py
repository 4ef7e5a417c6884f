"""The virtual gonio-reflectometer: two arms, finite optics, positioning error, a detector, a clock.

**Optics.** The source is a cone of directions of half-angle `source_divergence`
about the light arm's axis, the detector accepts a cone of half-angle
`detector_aperture` about its axis, both uniform in solid angle. The
calibrated reading (divided by the irradiance of the same source on a white
standard) is the convolution

    f̄(wi, wo) = ∫_Cd ∫_Cs f(ω'i, ω'o) cos θ'i dω'i dω'o / (Ω_d ∫_Cs cos θ'i dω'i),

estimated by randomized quasi-Monte Carlo: `optics_samples` points of the R4
sequence in [0, 1)⁴ (Roberts 2018), one Cranley-Patterson shift per reading,
mapped uniformly into the two cones (cos θ uniform in [cos a, 1], φ uniform),
and the ratio estimator Σ f(ω'i, ω'o) cos θ'i / Σ cos θ'i, whose numerator and
denominator share the points (exact for a Lambertian). Directions of a cone
below the horizon contribute f = 0 (the surface is not lit or not seen there).

**Positioning error.** Each arm lands at its nominal direction tilted by a
Gaussian angular error (σ = `positioning_error` radians per tangent axis); the
reading is recorded at the nominal direction.

**Cost.** Both arms move together along great circles at `arm_speed` (rad/s):
a move lasts the longer of the two angles over the speed, plus `settle`
seconds once anything moved; then the detector's bracketed exposures and
read-outs (`Sensor.time`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .noise import Sensor
from . import schedule as S


@dataclass
class Optics:
    detector_aperture: float = 0.0      # half-angle of the detector's acceptance cone, radians
    source_divergence: float = 0.0      # half-angle of the source's cone, radians
    optics_samples: int = 64            # QMC points per reading (1 when both cones are points)

    def __post_init__(self):
        for name in ("detector_aperture", "source_divergence"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v)) or v < 0:
                raise ValueError(f"optics: '{name}' must be a finite angle ≥ 0 (radians), got {v!r}")
            if v >= math.radians(45):
                raise ValueError(f"optics: '{name}' = {math.degrees(v):.1f}° is impossible for a reflectometer: a cone "
                                 f"that wide (half-angle ≥ 45°) sees or lights a quarter of the hemisphere at once")
        if not (isinstance(self.optics_samples, (int, np.integer)) and self.optics_samples >= 1):
            raise ValueError(f"optics: 'optics_samples' must be an integer ≥ 1, got {self.optics_samples!r}")

    @property
    def is_point(self) -> bool:
        return self.detector_aperture == 0 and self.source_divergence == 0

    def clears_horizon(self, wi, wo) -> np.ndarray:
        """(N,) whether both cones stay above the sample's plane (a cone of half-angle a about w does when
        cos θ > sin a); a detector whose cone crosses it would see past the sample."""
        return (wi[:, 2] > math.sin(self.source_divergence)) & (wo[:, 2] > math.sin(self.detector_aperture))


@dataclass
class Arms:
    arm_speed: float = math.radians(20.0)   # rad/s, each arm
    settle: float = 0.3                     # s after a move
    positioning_error: float = 0.0          # σ of each arm's angular error, radians (per tangent axis)

    def __post_init__(self):
        if not (math.isfinite(self.arm_speed) and self.arm_speed > 0):
            raise ValueError(f"arms: 'arm_speed' must be > 0 rad/s, got {self.arm_speed!r}")
        if not (math.isfinite(self.settle) and self.settle >= 0):
            raise ValueError(f"arms: 'settle' must be ≥ 0 s, got {self.settle!r}")
        if not (math.isfinite(self.positioning_error) and 0 <= self.positioning_error < math.radians(10)):
            raise ValueError(f"arms: 'positioning_error' must be an angle in [0, 10°) (radians), got {self.positioning_error!r}")

    def move_times(self, wi, wo) -> np.ndarray:
        """Seconds to reach each pair from the previous one (the first from the arms' rest at the zenith)."""
        def ang(a, b):
            return np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))
        z = np.array([[0.0, 0.0, 1.0]])
        pi_ = np.concatenate([z, wi[:-1]])
        po = np.concatenate([z, wo[:-1]])
        a = np.maximum(ang(pi_, wi), ang(po, wo))
        return a / self.arm_speed + np.where(a > 1e-9, self.settle, 0.0)


def _frame(w):
    """Orthonormal tangents (s, t) of unit directions w (..., 3) (Duff et al. 2017)."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    s = np.stack([1 + sign * x * x * a, sign * b, -sign * x], -1)
    t = np.stack([b, sign + y * y * a, -y], -1)
    return s, t


def tilt(w, dx, dy):
    """Directions w tilted by small angles (dx, dy) about their own tangents (exact rotation by |d|)."""
    s, t = _frame(w)
    ang = np.sqrt(dx * dx + dy * dy)
    axis_dir = (dx[..., None] * s + dy[..., None] * t) / np.where(ang > 0, ang, 1)[..., None]
    return np.cos(ang)[..., None] * w + np.sin(ang)[..., None] * axis_dir


def cone(w, half_angle, u1, u2):
    """Points uniform in solid angle within a cone about w: w (N, 3), u (N, M) → (N, M, 3)."""
    c = 1.0 - u1 * (1.0 - math.cos(half_angle))
    sn = np.sqrt(np.maximum(0.0, 1.0 - c * c))
    phi = 2 * np.pi * u2
    s, t = _frame(w)
    return (c[..., None] * w[:, None, :] + (sn * np.cos(phi))[..., None] * s[:, None, :]
            + (sn * np.sin(phi))[..., None] * t[:, None, :])


#: Roberts's generalized golden ratio for four dimensions: the root > 1 of x⁵ = x + 1
_PHI4 = 1.1673039782614187


def kronecker(m: int) -> np.ndarray:
    """m points of the R4 low-discrepancy sequence in [0, 1)⁴: frac(½ + k·(φ⁻¹, φ⁻², φ⁻³, φ⁻⁴))
    (M. Roberts 2018, "The unreasonable effectiveness of quasirandom sequences")."""
    a = _PHI4 ** -np.arange(1, 5)
    return (0.5 + np.arange(1, m + 1)[:, None] * a[None, :]) % 1.0


def convolved(bsdf, wi, wo, optics: Optics, rng: np.random.Generator, batch: int = 1 << 18) -> np.ndarray:
    """f̄ of the optics at actual arm directions (N, 3) each (the ratio estimator of the module doc), (N, 3)."""
    n = wi.shape[0]
    if optics.is_point:
        return _eval(bsdf, wi, wo)
    m = optics.optics_samples
    base = kronecker(m)                                           # (m, 4)
    out = np.empty((n, 3))
    per = max(1, batch // m)
    for a in range(0, n, per):
        b = min(n, a + per)
        u = (base[None, :, :] + rng.random((b - a, 1, 4))) % 1.0     # Cranley-Patterson shift per reading
        di = cone(wi[a:b], optics.source_divergence, u[..., 0], u[..., 1])
        do = cone(wo[a:b], optics.detector_aperture, u[..., 2], u[..., 3])
        ci = np.maximum(di[..., 2], 0.0)
        f = _eval(bsdf, di.reshape(-1, 3), do.reshape(-1, 3)).reshape(b - a, m, 3)
        f = np.where((do[..., 2] > 0)[..., None], f, 0.0)
        den = ci.sum(axis=1)
        out[a:b] = np.where(den[:, None] > 0, (f * ci[..., None]).sum(axis=1) / np.where(den > 0, den, 1)[:, None], 0.0)
    return out


def _eval(bsdf, wi, wo) -> np.ndarray:
    f = np.asarray(bsdf.eval(np.ascontiguousarray(wi, dtype=np.float32), np.ascontiguousarray(wo, dtype=np.float32)),
                   dtype=np.float64)
    f = np.broadcast_to(f.reshape(wi.shape[0], -1), (wi.shape[0], 3))
    ok = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    return np.where(ok[:, None], np.nan_to_num(np.maximum(f, 0), nan=0.0, posinf=0.0), 0.0)


@dataclass
class Samples:
    """What the instrument recorded, one row per reading (nominal directions)."""

    wi: np.ndarray            # (N, 3) nominal light direction
    wo: np.ndarray            # (N, 3) nominal detector direction
    value: np.ndarray         # (N, 3) measured f (sr⁻¹)
    sigma: np.ndarray         # (N, 3) declared standard deviation of `value`
    truth: np.ndarray         # (N, 3) the noiseless reading f̄ at the actual arm positions
    exposure: np.ndarray      # (N, 3) exposure used per channel (s)
    saturated: np.ndarray     # (N, 3) even the shortest exposure saturated
    time: np.ndarray          # (N,) seconds spent on each reading (move, settle, exposures)
    time_moving: np.ndarray = field(default=None, repr=False)   # (N,) of which moving and settling
    wi_actual: np.ndarray = field(default=None, repr=False)
    wo_actual: np.ndarray = field(default=None, repr=False)

    def __len__(self):
        return int(self.wi.shape[0])


def measure(bsdf, sched: S.Schedule, optics: Optics, arms: Arms, sensor: Sensor, rng: np.random.Generator,
            progress=None) -> Samples:
    """Run the instrument over a schedule: positioning error, optics, detector, clock."""
    wi, wo = sched.wi, sched.wo
    n = len(sched)
    if arms.positioning_error > 0:
        e = rng.normal(0.0, arms.positioning_error, (4, n))
        wi_a, wo_a = tilt(wi, e[0], e[1]), tilt(wo, e[2], e[3])
    else:
        wi_a, wo_a = wi, wo
    chunk = 4096
    fbar = np.empty((n, 3))
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        fbar[a:b] = convolved(bsdf, wi_a[a:b], wo_a[a:b], optics, rng)
        if progress is not None:
            progress(b - a)
    # the signal is lit by the actual source direction; the estimate divides by the nominal cosine
    signal = fbar * np.maximum(wi_a[:, 2], 0.0)[:, None]
    est, sig, t_used, taken, sat = sensor.read(signal, rng)
    cos_n = wi[:, 2][:, None]
    moves = arms.move_times(wi, wo)
    t = moves + sensor.time(taken)
    return Samples(wi=wi, wo=wo, value=est / cos_n, sigma=sig / cos_n, truth=fbar, exposure=t_used, saturated=sat,
                   time=t, time_moving=moves, wi_actual=wi_a, wo_actual=wo_a)


def adaptive(bsdf, optics: Optics, arms: Arms, sensor: Sensor, rng: np.random.Generator, n_theta_h: int = 24,
             n_theta_d: int = 24, n_phi_d: int = 12, mix: float = 0.3, pilot: int = 48):
    """An isotropic tensor grid whose θh nodes follow the material's NDF (after Dupuy & Jakob 2018).

    Dupuy & Jakob read the NDF off a retro-reflection scan, f(ω, ω) ∝ D(ω) G / cos²θ
    (the half vector is ω there, θd = 0), and warp the parameterization by it. Here
    the instrument first measures `pilot` readings near retro-reflection
    (θd = 0.5°, the arms side by side) along θ, estimates D(θh) G ∝ f̂ cos²θh,
    and places the θh nodes at the quantiles of the density
    (1 − mix) · p_D + mix · uniform, both over u = √(2θh/π) (MERL's θh axis),
    p_D ∝ D cos θh sin θh dθh/du (the projected NDF). Returns (schedule, pilot Samples)."""
    if not (0 < mix <= 1):
        raise ValueError(f"adaptive: 'mix' must be in (0, 1], got {mix!r}")
    if pilot < 8:
        raise ValueError(f"adaptive: 'pilot' must be ≥ 8 readings, got {pilot!r}")
    from ..geometry import from_half_diff

    umax = math.sqrt(S.MERL_TH_MAX / (math.pi / 2))
    u = (np.arange(pilot) + 0.5) / pilot * umax
    th = u * u * math.pi / 2
    pwi, pwo = from_half_diff(th, 0.0, np.full_like(th, math.radians(0.5)), 0.0)
    ps = measure(bsdf, S.from_directions(pwi, pwo, kind="pilot"), optics, arms, sensor, rng)
    d = np.maximum(ps.value @ np.array([0.2126, 0.7152, 0.0722]), 0) * np.cos(th) ** 2
    dens = d * np.cos(th) * np.sin(th) * (u * math.pi)       # × dθh/du = π u
    if not np.any(dens > 0):
        dens = np.ones_like(dens)
    dens = dens / dens.mean()
    p = (1 - mix) * dens + mix                               # mean 1 over u in [0, umax]
    cdf = np.concatenate([[0.0], np.cumsum(p)]) / p.sum()
    edges = np.concatenate([[0.0], (np.arange(pilot) + 1) / pilot * umax])
    q = np.interp(np.linspace(0, 1, int(n_theta_h)), cdf, edges)
    nodes = q ** 2 * math.pi / 2         # strictly increasing: the density is ≥ mix > 0 everywhere
    sched = S.isotropic(len(nodes), n_theta_d, n_phi_d, theta_h=nodes, kind="adaptive")
    sched.info["pilot_theta_h"] = th
    return sched, ps
