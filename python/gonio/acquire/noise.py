"""The detector: photo-electrons, shot and read noise, full well, ADC, exposure bracketing.

A reading of a signal s = f · cos θi (sr⁻¹; the reflected radiance per unit of
the source's irradiance at normal incidence) during an exposure t collects

    μ = t · sensitivity · s                       photo-electrons (mean)
    e = min(Poisson(μ), full_well) + Normal(0, read_noise²)
    DN = clip(round(e / gain), 0, 2^bits − 1)

and the calibrated estimate is ŝ = DN · gain / (t · sensitivity). A reading
at or above 98 % of the saturation level (the full well or the ADC's top,
whichever is lower) is saturated. Exposure bracketing takes exposures t,
t/k, t/k², ... (at most `brackets`) until every channel reads below
saturation, and each channel keeps its longest unsaturated reading (an HDR
merge that keeps the best signal-to-noise ratio). The declared statistics of
an unsaturated reading: E[ŝ] = s, Var[ŝ] = (μ + read_noise² + gain²/12) / (t · sensitivity)².
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class Sensor:
    """A linear RGB detector. `sensitivity` folds source power, optics and quantum efficiency:
    photo-electrons per second per unit of f · cos θi."""

    exposure: float = 0.01          # s, the first (longest) exposure
    sensitivity: float = 2.0e6      # e⁻ / s per unit of f·cos θi
    read_noise: float = 5.0         # e⁻ rms
    full_well: float = 30_000.0     # e⁻
    gain: float = 1.0               # e⁻ per digital number
    bits: int = 16
    bracket_factor: float = 4.0     # each further exposure is this many times shorter
    brackets: int = 5               # at most this many exposures per reading
    readout: float = 0.02           # s per exposure (read-out and transfer)
    noise: bool = True              # False: a noiseless, unclipped, infinite-range detector

    def __post_init__(self):
        self.validate()

    @classmethod
    def camera_defaults(cls) -> dict:
        """The image-based setups' camera: a pixel collects far less light than a reflectometer's
        detector (seconds of exposure where the detector needs milliseconds) and reads out slower."""
        return dict(exposure=2.0, sensitivity=2.0e4, readout=0.5)

    def validate(self):
        def pos(name, v, strict=True):
            if not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v)) or (v <= 0 if strict else v < 0):
                raise ValueError(f"sensor: '{name}' must be a finite number {'>' if strict else '≥'} 0, got {v!r}")
        pos("exposure", self.exposure)
        pos("sensitivity", self.sensitivity)
        pos("read_noise", self.read_noise, strict=False)
        pos("full_well", self.full_well)
        pos("gain", self.gain)
        pos("readout", self.readout, strict=False)
        if not (isinstance(self.bits, (int, np.integer)) and 1 <= self.bits <= 32):
            raise ValueError(f"sensor: 'bits' must be an integer in [1, 32], got {self.bits!r}")
        if not (math.isfinite(self.bracket_factor) and self.bracket_factor > 1):
            raise ValueError(f"sensor: 'bracket_factor' must be > 1, got {self.bracket_factor!r}")
        if not (isinstance(self.brackets, (int, np.integer)) and self.brackets >= 1):
            raise ValueError(f"sensor: 'brackets' must be an integer ≥ 1, got {self.brackets!r}")

    @property
    def saturation(self) -> float:
        """Electrons at which a reading counts as saturated (98 % of the lower of full well and ADC top)."""
        return 0.98 * min(self.full_well, self.gain * (2 ** self.bits - 1))

    def exposures(self) -> np.ndarray:
        return self.exposure / self.bracket_factor ** np.arange(self.brackets)

    def variance(self, s, t) -> np.ndarray:
        """Declared variance of ŝ for signal s read with exposure t (unsaturated)."""
        k = t * self.sensitivity
        mu = np.maximum(np.asarray(s, dtype=np.float64), 0) * k
        return (mu + self.read_noise ** 2 + self.gain ** 2 / 12.0) / k ** 2

    def read(self, s, rng: np.random.Generator):
        """Bracketed readings of signals s (..., 3) ≥ 0.

        Returns (ŝ, σ declared, exposure used per channel, number of exposures
        taken per reading (...,), saturated mask per channel)."""
        s = np.maximum(np.asarray(s, dtype=np.float64), 0.0)
        if not self.noise:
            t = np.full(s.shape, self.exposure)
            return s.copy(), np.zeros_like(s), t, np.ones(s.shape[:-1], dtype=np.int64), np.zeros(s.shape, bool)
        ts = self.exposures()
        est = np.zeros_like(s)
        t_used = np.full(s.shape, ts[-1])
        done = np.zeros(s.shape, dtype=bool)
        taken = np.zeros(s.shape[:-1], dtype=np.int64)
        dn_max = 2 ** self.bits - 1
        sat = self.saturation
        for t in ts:
            active = ~np.all(done, axis=-1)          # readings that still need an exposure
            if not np.any(active):
                break
            taken[active] += 1
            k = t * self.sensitivity
            e = np.minimum(rng.poisson(s * k), self.full_well) + rng.normal(0.0, self.read_noise, s.shape)
            dn = np.clip(np.rint(e / self.gain), 0, dn_max)
            electrons = dn * self.gain
            ok = (electrons < sat) & ~done & active[..., None]
            est = np.where(ok, electrons / k, est)
            t_used = np.where(ok, t, t_used)
            last = (t == ts[-1])
            if last:   # nothing shorter left: keep the (saturated) shortest reading
                rest = ~done & ~ok & active[..., None]
                est = np.where(rest, electrons / k, est)
            done |= ok
        saturated = ~done
        sigma = np.sqrt(self.variance(s, t_used))
        return est, sigma, t_used, taken, saturated

    def time(self, taken) -> np.ndarray:
        """Seconds spent exposing and reading out, for `taken` exposures per reading."""
        ts = self.exposures()
        cum = np.concatenate([[0.0], np.cumsum(ts + self.readout)])
        if not self.noise:
            return np.full(np.shape(taken), ts[0] + self.readout)
        return cum[np.asarray(taken)]
