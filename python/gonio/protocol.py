"""The BSDF protocol every analysis function accepts, and its one adapter.

A *user BSDF* is any Python object with three vectorized methods, in gonio's
conventions (local frame, z = normal; directions unit length, pointing away
from the surface; `wi` toward the light, `wo` toward the viewer)::

    class MyBSDF:
        def eval(self, wi, wo):   # (N, 3), (N, 3) float64 -> (N, 3) RGB (or (N,) grey)
            ...                   # f(wi, wo) in 1/sr, WITHOUT the cosine
        def pdf(self, wi, wo):    # -> (N,): solid-angle density with which
            ...                   #    sample(wo, .) draws wi
        def sample(self, wo, u):  # u: (N, 3) uniforms in [0, 1) -> an object with
            ...                   #   .wi (N, 3), .weight (N, 3) or (N,) = f·|cos θi|/pdf,
                                  #   .pdf (N,), and optionally .lobe (N,) gonio.Lobe flags

Optional extras: `sample(...).eta` (relative IOR of a transmission sample), an
attribute `eta` (the relative IOR inside/outside, for the generalized
reciprocity of transmission), an attribute `flags` (gonio.Lobe), and an
`importance=` keyword on `eval`/`sample` (adjoint transport). A sample with
pdf 0 or non-finite values counts as "no sample". Delta lobes are recognised
only through `.lobe` (or `flags`): without it every sample is taken as
non-delta, so `eval`/`pdf` must then describe it.

`gonio.BSDF` objects (from `gonio.load`) satisfy the protocol. Every analysis
function (`gonio.check`, `gonio.albedo`, `gonio.reflect`, ...) passes its
argument through `as_bsdf`, the single place that knows the difference.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from ._bsdf import BSDF, Lobe

_DELTA = int(Lobe.DELTA)
_TRANSMISSION = int(Lobe.TRANSMISSION)


@dataclass
class Samples:
    """Sample records as float64 arrays, with validity and delta masks."""

    wi: np.ndarray       # (N, 3)
    weight: np.ndarray   # (N, 3)
    pdf: np.ndarray      # (N,)
    valid: np.ndarray    # (N,) bool: a direction was drawn
    delta: np.ndarray    # (N,) bool: from a delta lobe (pdf is a discrete probability)
    eta: np.ndarray      # (N,) relative IOR (1 where unknown or reflection)


class Adapted:
    """A BSDF seen through the protocol: float64 (N, 3) arrays in and out."""

    def __init__(self, obj):
        self.obj = obj
        self.native = isinstance(obj, BSDF)
        for m in ("eval", "pdf", "sample"):
            if not callable(getattr(obj, m, None)):
                raise TypeError(
                    f"{type(obj).__name__} is not a BSDF: it needs vectorized eval(wi, wo), pdf(wi, wo) "
                    f"and sample(wo, u) methods (missing '{m}'); see help(gonio.protocol)")
        self._imp_eval = self.native or _takes_importance(obj.eval)
        self._imp_sample = self.native or _takes_importance(obj.sample)
        self._eta = None

    # ---- identity -----------------------------------------------------
    @property
    def name(self) -> str:
        if self.native:
            return repr(self.obj)
        return getattr(self.obj, "name", None) or type(self.obj).__name__

    @property
    def declaration(self) -> dict | None:
        """The model declaration of a gonio BSDF (None for user objects)."""
        return self.obj.model if self.native else None

    @property
    def flags(self) -> int | None:
        f = getattr(self.obj, "flags", None)
        if f is None or callable(f):
            return None
        return int(f)

    # ---- the three methods ---------------------------------------------
    def eval(self, wi, wo, importance: bool = False) -> np.ndarray:
        wi, wo = _dirs(wi), _dirs(wo)
        if self._imp_eval:
            f = self.obj.eval(wi, wo, importance=importance)
        else:
            f = self.obj.eval(wi, wo)
        f = _rgb(f, len(wi), "eval")
        if importance and not self._imp_eval:
            f = f * self._adjoint_scale(wi, wo)[:, None]
        return f

    def pdf(self, wi, wo) -> np.ndarray:
        wi, wo = _dirs(wi), _dirs(wo)
        p = np.asarray(self.obj.pdf(wi, wo), dtype=np.float64)
        p = p.reshape(-1) if p.size == len(wi) else p
        if p.shape != (len(wi),):
            raise ValueError(f"{self.name}.pdf returned shape {np.shape(p)}, expected ({len(wi)},)")
        return p

    def sample(self, wo, u, importance: bool = False) -> Samples:
        wo, u = _dirs(wo), np.ascontiguousarray(u, dtype=np.float64)
        n = len(wo)
        s = self.obj.sample(wo, u, importance=importance) if self._imp_sample else self.obj.sample(wo, u)
        for a in ("wi", "weight", "pdf"):
            if not hasattr(s, a):
                raise TypeError(f"{self.name}.sample must return an object with .wi, .weight and .pdf (missing '.{a}')")
        wi = np.asarray(s.wi, dtype=np.float64).reshape(n, 3)
        weight = _rgb(s.weight, n, "sample(...).weight")
        pdf = np.asarray(s.pdf, dtype=np.float64).reshape(n)
        lobe = getattr(s, "lobe", None)
        finite = np.isfinite(wi).all(1) & np.isfinite(weight).all(1) & np.isfinite(pdf)
        if lobe is not None:
            lobe = np.asarray(lobe).astype(np.int64).reshape(n)
            valid = lobe != 0
            delta = valid & ((lobe & _DELTA) != 0)
        else:
            valid = finite & (pdf > 0)
            delta = np.zeros(n, bool)
            if self.flags is not None and (self.flags & _DELTA) and not (self.flags & ~(_DELTA | 3)):
                delta = valid.copy()    # a purely delta BSDF that reports no lobes
        eta = getattr(s, "eta", None)
        eta = np.ones(n) if eta is None else np.broadcast_to(np.asarray(eta, dtype=np.float64), (n,)).copy()
        if importance and not self._imp_sample:
            weight = weight * self._adjoint_scale(wi, wo)[:, None]
        return Samples(wi, weight, pdf, valid, delta, eta)

    # ---- derived facts ---------------------------------------------------
    def relative_ior(self) -> float | None:
        """η = IOR below / IOR above the surface, or None (no transmission seen)."""
        if self._eta is not None:
            return self._eta
        eta = getattr(self.obj, "eta", None)
        if isinstance(eta, (int, float)) and not callable(eta):
            self._eta = float(eta)
            return self._eta
        # Ask the BSDF: transmission samples from above report η_below/η_above.
        rng = np.random.default_rng(7)
        wo = np.tile(_unit(np.array([0.3, 0.2, 0.9])), (4096, 1))
        s = self.sample(wo, rng.random((4096, 3)))
        t = s.valid & (s.wi[:, 2] < 0) & (s.eta != 1)
        self._eta = float(np.median(s.eta[t])) if t.any() else None
        return self._eta

    def _adjoint_scale(self, wi, wo) -> np.ndarray:
        """f*(wi, wo) / f(wi, wo) = η(wi)²/η(wo)² by generalized reciprocity."""
        out = np.ones(len(wi))
        cross = (wi[:, 2] * wo[:, 2]) < 0
        if not cross.any():
            return out
        eta = self.relative_ior()
        if eta is None:
            return out
        e_i = np.where(wi[:, 2] < 0, eta, 1.0)
        e_o = np.where(wo[:, 2] < 0, eta, 1.0)
        return np.where(cross, (e_i / e_o) ** 2, 1.0)

    def is_isotropic(self) -> bool:
        """Whether f is invariant under rotation about the normal (tested, not assumed)."""
        rng = np.random.default_rng(3)
        n = 2048
        wi = _unit(rng.normal(size=(n, 3)))
        wo = _unit(rng.normal(size=(n, 3)))
        wi[:, 2] = np.abs(wi[:, 2])
        wo[:, 2] = np.abs(wo[:, 2])
        a = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(a), np.sin(a)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        f0 = self.eval(wi, wo)
        f1 = self.eval(wi @ rot.T, wo @ rot.T)
        big = np.maximum(np.abs(f0), np.abs(f1))
        floor = 1e-6 * max(float(np.nanmax(big, initial=0.0)), 1e-30)
        # float32 models differ by rounding only; an anisotropic one by far more somewhere.
        return bool(np.nanmax(np.abs(f0 - f1) / np.maximum(big, floor), initial=0.0) <= 1e-3)


def as_bsdf(obj) -> Adapted:
    """The adapter for a `gonio.BSDF` or any object following the protocol."""
    return obj if isinstance(obj, Adapted) else Adapted(obj)


def _takes_importance(fn) -> bool:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return "importance" in sig.parameters or any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values())


def _dirs(x) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    return a.reshape(-1, 3)


def _rgb(f, n: int, what: str) -> np.ndarray:
    f = np.asarray(f, dtype=np.float64)
    if f.shape == (n,) or f.shape == (n, 1):
        return np.repeat(f.reshape(n, 1), 3, axis=1)
    if f.shape != (n, 3):
        raise ValueError(f"{what} returned shape {f.shape}, expected ({n}, 3) RGB or ({n},) grey")
    return f


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
