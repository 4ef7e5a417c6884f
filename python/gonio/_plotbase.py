"""What every picture of gonio.plot shares: accepting any BSDF (gonio.BSDF,
a dictionary, a user's Python object), colour channels, scales, figure sizes,
and saving by extension without half-written files."""

from __future__ import annotations

import io
import os
import sys
from typing import Mapping, Sequence

import numpy as np

from ._atomic import opened, output_folder_problem

# Rec.709 luminance weights (the colour space of gonio's RGB).
LUMINANCE = np.array([0.212671, 0.715160, 0.072169])
FORMATS = ("png", "svg", "pdf")


def mpl():
    """matplotlib with a non-interactive backend when there is no display."""
    import matplotlib

    if not os.environ.get("DISPLAY") and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def close_all():
    """Close every open figure, without importing matplotlib: a SIGTERM that
    arrived during its first import leaves a half-made module that a second
    import would trip over, turning a clean exit into an AttributeError."""
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")


class UserBSDF:
    """A user's Python BSDF behind gonio's protocol: vectorized `eval(wi, wo)` → (N, 3)
    (or (N,)), `pdf(wi, wo)` → (N,), `sample(wo, u)` → object with .wi, .weight, .pdf
    and optionally .lobe. Shapes are normalized here so plotting code sees (..., 3)."""

    def __init__(self, obj):
        for attr in ("eval", "sample"):
            if not callable(getattr(obj, attr, None)):
                raise TypeError(f"a BSDF must be a gonio.BSDF, a dictionary or an object with vectorized "
                                f"eval/pdf/sample; {type(obj).__name__} has no '{attr}' method")
        self.obj = obj
        self.type = getattr(obj, "type", None) or type(obj).__name__
        self.flags = getattr(obj, "flags", None)  # None = unknown: plots look at both hemispheres

    def eval(self, wi, wo):
        wi, wo = np.broadcast_arrays(np.asarray(wi, np.float64), np.asarray(wo, np.float64))
        lead = wi.shape[:-1]
        f = np.asarray(self.obj.eval(wi.reshape(-1, 3), wo.reshape(-1, 3)), dtype=np.float64)
        if f.ndim == 1:
            f = np.repeat(f[:, None], 3, axis=1)
        return f.reshape(lead + (3,))

    def pdf(self, wi, wo):
        wi, wo = np.broadcast_arrays(np.asarray(wi, np.float64), np.asarray(wo, np.float64))
        return np.asarray(self.obj.pdf(wi.reshape(-1, 3), wo.reshape(-1, 3)), np.float64).reshape(wi.shape[:-1])

    def sample(self, wo, u):
        wo, u = np.broadcast_arrays(np.asarray(wo, np.float64), np.asarray(u, np.float64))
        lead = wo.shape[:-1]
        s = self.obj.sample(wo.reshape(-1, 3), u.reshape(-1, 3))
        wi = np.asarray(s.wi, np.float64).reshape(lead + (3,))
        w = np.asarray(s.weight, np.float64)
        if w.ndim == 1:
            w = np.repeat(w[:, None], 3, axis=1)
        pdf = np.asarray(s.pdf, np.float64).reshape(lead)
        lobe = getattr(s, "lobe", None)
        lobe = np.where(pdf > 0, 8 | 1, 0) if lobe is None else np.asarray(lobe).reshape(lead)
        return _Rec(wi, w.reshape(lead + (3,)), pdf, np.asarray(lobe, dtype=np.int64))


class _Rec:
    def __init__(self, wi, weight, pdf, lobe):
        self.wi, self.weight, self.pdf, self.lobe = wi, weight, pdf, lobe

    @property
    def valid(self):
        return self.lobe != 0

    @property
    def is_delta(self):
        return (self.lobe & 16) != 0


def as_bsdf(x):
    """gonio.BSDF from a BSDF, a dictionary or JSON text; a user object wrapped in UserBSDF."""
    import gonio

    if isinstance(x, gonio.BSDF) or isinstance(x, UserBSDF):
        return x
    if isinstance(x, (Mapping, str)):
        x = gonio.load(x)
        if isinstance(x, gonio.BSDF):
            return x
    return UserBSDF(x)


def as_list(bsdfs) -> list:
    if isinstance(bsdfs, (list, tuple)):
        if not bsdfs:
            raise ValueError("no BSDF given to plot")
        return [as_bsdf(b) for b in bsdfs]
    return [as_bsdf(bsdfs)]


def label(b, given: str | None = None) -> str:
    if given:
        return given
    if isinstance(b, UserBSDF):
        return b.type
    r = repr(b)
    return r[5:-1] if r.startswith("BSDF(") else r


def labels(bs, given) -> list[str]:
    if given is None:
        return [label(b) for b in bs]
    if isinstance(given, str):
        given = [given]
    if len(given) != len(bs):
        raise ValueError(f"'labels' has {len(given)} entries for {len(bs)} BSDFs")
    return list(given)


def has_transmission(b) -> bool:
    flags = getattr(b, "flags", None)
    return True if flags is None else bool(int(flags) & 2)


def has_delta(b) -> bool:
    flags = getattr(b, "flags", None)
    return True if flags is None else bool(int(flags) & 16)


def check_mode(mode: str) -> str:
    if mode not in ("luminance", "rgb"):
        raise ValueError(f"'mode' must be 'luminance' or 'rgb', got {mode!r}")
    return mode


def check_scale(scale: str) -> str:
    if scale not in ("linear", "log"):
        raise ValueError(f"'scale' must be 'linear' or 'log', got {scale!r}")
    return scale


def channels(f: np.ndarray, mode: str) -> list[tuple[str, np.ndarray]]:
    """[(name, values)] of an RGB array (..., 3): luminance alone, or R, G, B."""
    if mode == "luminance":
        return [("Y", f @ LUMINANCE)]
    return [("R", f[..., 0]), ("G", f[..., 1]), ("B", f[..., 2])]


CHANNEL_COLORS = {"R": "#d62728", "G": "#2ca02c", "B": "#1f77b4"}


def figure(size: Sequence[int], dpi: int = 100):
    """A figure of exactly size = (width, height) pixels when saved at `dpi`."""
    plt = mpl()
    w, h = check_size(size)
    fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    return fig


def check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"'size' must be (width, height) in pixels, got {size!r}") from None
    if not (16 <= w <= 20000 and 16 <= h <= 20000):
        raise ValueError(f"'size' must be between 16 and 20000 pixels on each side, got {w}×{h}")
    return w, h


def check_out(path) -> tuple[str, str, str]:
    """(path, extension, folder) of a picture file to write; ValueError / OSError saying why not."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in FORMATS:
        raise ValueError(f"'{path}': unknown picture format '.{ext}' (use .png, .svg or .pdf)")
    folder = os.path.dirname(os.path.abspath(path))
    problem = output_folder_problem(path)
    if problem:
        raise OSError(f"'{path}': {problem}")
    return path, ext, folder


def save(fig, path: str | os.PathLike, dpi: int | None = None) -> str:
    """Save a figure as PNG, SVG or PDF by the file's extension, atomically
    (a temporary file in the same folder, then renamed)."""
    path, ext, _ = check_out(path)
    with opened(path) as fh:
        fig.savefig(fh, format=ext, dpi=dpi or fig.dpi)
    return path


def png_bytes(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)
    return buf.getvalue()


def close(fig):
    mpl().close(fig)


def finish(fig, out):
    """Save when `out` is a path; always return the figure."""
    if out is not None:
        save(fig, out)
    return fig


def log_radius(v: np.ndarray, vmax: float, decades: float) -> np.ndarray:
    """Map values onto [0, 1] logarithmically: vmax → 1, vmax·10^-decades → 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (np.log10(np.maximum(v, 0) / vmax) + decades) / decades
    return np.clip(np.nan_to_num(r, nan=0.0, neginf=0.0), 0.0, 1.0)


def frame(n: np.ndarray):
    """Orthonormal tangent frames (t, b) for unit normals n (..., 3) (Duff et al. 2017)."""
    s = np.where(n[..., 2] >= 0, 1.0, -1.0)
    a = -1.0 / (s + n[..., 2])
    bb = n[..., 0] * n[..., 1] * a
    t = np.stack([1 + s * n[..., 0] ** 2 * a, s * bb, -s * n[..., 0]], -1)
    b = np.stack([bb, s + n[..., 1] ** 2 * a, -n[..., 1]], -1)
    return t, b


def delta_lobes(b, wo: np.ndarray, n: int = 64):
    """The delta lobes of `b` seen from `wo` (3,): [(wi, strength RGB)], where strength
    is the share of the light each exact direction carries (Fresnel R or T, with tint):
    weight × pdf of a sample of that lobe (the pdf of a delta sample is the discrete
    probability of choosing it, so the product is exact; counting how often n stratified
    lobe choices land on it would quantize it to 1/n)."""
    if not has_delta(b):
        return []
    u = np.stack([(np.arange(n) + 0.5) / n, np.full(n, 0.5), np.full(n, 0.5)], -1)
    wo = np.broadcast_to(np.asarray(wo, np.float64), (n, 3))
    # importance mode: the weight is the share of energy (no η² radiance scaling)
    s = b.sample(wo, u, importance=True) if not isinstance(b, UserBSDF) else b.sample(wo, u)
    d = np.asarray(s.is_delta)
    out = []
    if not d.any():
        return out
    wi = np.asarray(s.wi, np.float64)[d]
    w = np.asarray(s.weight, np.float64)[d] * np.asarray(s.pdf, np.float64)[d][:, None]
    key = np.round(wi, 4)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = np.asarray(inv).ravel()
    for k in range(len(uniq)):
        sel = inv == k
        out.append((wi[sel][0], w[sel].mean(axis=0)))
    return out
