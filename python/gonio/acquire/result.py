"""From readings to a table that loads as a BSDF, its coverage, and the result object.

Outputs go through gonio's own writers: a MERL `.binary` table
(`gonio.measured.write_merl_table`) or a `tabulated` `.gbtf` table
(`gonio.btf.write`, one texel).

MERL tables are made in one of two ways:

- a tensor-grid schedule in (θh, θd, φd) is interpolated trilinearly onto MERL's
  nodes (φd folded into [0, π/2] by the isotropic symmetries), as f·cos θi·cos θo,
  which stays smooth toward grazing where microfacet BRDFs grow as 1/(cos θi cos θo); grid nodes the arms
  cannot reach (below the horizon) are filled from their reached neighbours,
  layer by layer, and
  the MERL bins whose stencil touches such a node count as extrapolated;
- scattered readings (in-plane scans, user lists, the pixels of the image-based
  setups) are averaged per MERL bin (each reading also fills its mirror bin
  π − φd, by isotropy); empty bins within `fill_radius` steps (to a face
  neighbour) of a filled one take the mean of their filled neighbours, layer by
  layer, the rest are holes (no data: the MERL reader
  interpolates around them, and a bin without any data evaluates to 0).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..geometry import half_diff
from ..measured import MERL_SHAPE

#: bin states of a MERL table
BELOW, MEASURED, EXTRAPOLATED, HOLE = 0, 1, 2, 3


MERL_TH = (np.arange(90) / 90.0) ** 2 * np.pi / 2      # MERL's node angles along each axis
MERL_TD = np.arange(90) / 90.0 * np.pi / 2
MERL_PD = np.arange(180) / 180.0 * np.pi


def merl_horizon(cosines: bool = False):
    """(90, 90, 180) mask of the MERL nodes whose wi and wo are both above the horizon
    (and, with `cosines`, cos θi · cos θo of every node)."""
    # wi = R_y(θh) d with d = (sin θd cos φd, ·, cos θd), wo its mirror about h = (sin θh, 0, cos θh):
    # cos θi = cos θh cos θd − sin θh sin θd cos φd, cos θo = cos θh cos θd + sin θh sin θd cos φd
    th, td, pd = MERL_TH[:, None, None], MERL_TD[None, :, None], MERL_PD[None, None, :]
    a = np.cos(th) * np.cos(td)
    b = np.sin(th) * np.sin(td) * np.cos(pd)
    ci, co = a - b, a + b
    ok = (ci > 0) & (co > 0)
    return (ok, ci * co) if cosines else ok


def merl_index(wi, wo):
    """Nearest MERL bin (iθh, iθd, iφd) of direction pairs, φd folded into [0, π)."""
    th, _, td, pd = half_diff(wi, wo)
    pd = np.where(pd < 0, pd + np.pi, pd)
    ih = np.clip(np.rint(np.sqrt(np.clip(th, 0, None) / (np.pi / 2)) * 90), 0, 89).astype(np.int64)
    idd = np.clip(np.rint(td / (np.pi / 2) * 90), 0, 89).astype(np.int64)
    ip = np.rint(pd / np.pi * 180).astype(np.int64) % 180
    return ih, idd, ip


def _grow_fill(values, have, steps=None):
    """Fill missing cells layer by layer: each step gives every missing cell with present face neighbours
    their mean (3-D index space, no wrap). Returns (values, steps at which each cell was filled; 0 = present,
    inf = never)."""
    v = np.where(have[..., None], values, 0.0).astype(np.float32)
    have = have.copy()
    dist = np.where(have, 0.0, np.inf)
    k = 0
    while not have.all() and (steps is None or k < steps):
        k += 1
        hv = have.astype(np.float32)
        vw = v * hv[..., None]
        acc = np.zeros_like(v)
        cnt = np.zeros_like(hv)
        for ax in range(3):
            lo = [slice(None)] * 3
            hi = [slice(None)] * 3
            lo[ax], hi[ax] = slice(0, -1), slice(1, None)
            lo, hi = tuple(lo), tuple(hi)
            acc[hi] += vw[lo]
            acc[lo] += vw[hi]
            cnt[hi] += hv[lo]
            cnt[lo] += hv[hi]
        new = ~have & (cnt > 0)
        if not new.any():
            break
        v[new] = acc[new] / cnt[new][:, None]
        have |= new
        dist[new] = k
    return v.astype(np.float64), dist


def _lerp_matrix(nodes, x):
    """(len(x), len(nodes)) matrix of 1-D linear interpolation from `nodes` to points x (clamped to the ends)."""
    x = np.clip(x, nodes[0], nodes[-1])
    i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
    t = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    m = np.zeros((len(x), len(nodes)))
    m[np.arange(len(x)), i] = 1 - t
    m[np.arange(len(x)), i + 1] += t
    return m


def merl_from_grid(sched, values):
    """MERL table (90, 90, 180, 3) and bin states from readings on a tensor-grid schedule."""
    th_n, td_n, pd_n = sched.grid
    shape = (len(th_n), len(td_n), len(pd_n))
    g = np.zeros(shape + (4,))
    flat = g.reshape(-1, 4)
    # interpolate f·cos θi·cos θo, which is smooth where f grows as 1/(cos θi cos θo) toward grazing
    # (microfacet models), and divide the node's cosines out again at MERL's nodes
    flat[sched.index, :3] = values * (sched.wi[:, 2] * sched.wo[:, 2])[:, None]
    flat[sched.index, 3] = 1.0          # the reach mask rides along as a fourth channel
    # nodes with θh = 0 or θd = 0 were read at φd = 0 only: the value holds along φd
    zero = (th_n == 0)[:, None] | (td_n == 0)[None, :]
    g[zero] = g[zero][:, :1]
    have = g[..., 3] > 0
    g, _ = _grow_fill(g, have)
    g[..., 3] = have
    # MERL's nodes form a tensor grid too: trilinear interpolation is three 1-D interpolations in turn
    mh = _lerp_matrix(th_n, MERL_TH)
    md = _lerp_matrix(td_n, MERL_TD)
    mp = _lerp_matrix(pd_n, np.minimum(MERL_PD, np.pi - MERL_PD))
    v = np.tensordot(mh, g, axes=(1, 0))                           # (90, nd, np, 4)
    v = np.moveaxis(np.tensordot(md, v, axes=(1, 1)), 0, 1)         # (90, 90, np, 4)
    v = np.moveaxis(np.tensordot(mp, v, axes=(1, 2)), 0, 2)         # (90, 90, 180, 4)
    ok, cc = merl_horizon(cosines=True)
    # Nodes a hair above the horizon have cos θi·cos θo down to 1e-17: dividing the interpolated
    # f·cos·cos by it there gives f up to 1e16 (no reader accepts it). Below 1e-4 (both cosines
    # ≈ 0.01, 89.4°) the cosines are held at 1e-4.
    table = np.where(ok[..., None], np.maximum(v[..., :3], 0.0) / np.where(ok, np.maximum(cc, 1e-4), 1.0)[..., None], -1.0)
    state = np.where(ok, np.where(v[..., 3] > 1 - 1e-9, MEASURED, EXTRAPOLATED), BELOW).astype(np.uint8)
    return table, state


def merl_from_scattered(wi, wo, values, weights=None, fill_radius: float | None = 2.0):
    """MERL table and bin states from scattered readings: per-bin means, mirrored in φd, holes filled nearby
    (`fill_radius` steps; None: every empty bin from its nearest filled one)."""
    ih, idd, ip = merl_index(wi, wo)
    w = np.ones(len(ih)) if weights is None else np.asarray(weights, dtype=np.float64)
    # the mirror of bin k (φd = kπ/180) is π − φd: bin (180 − k) mod 180
    flat = np.concatenate([ip + 180 * (idd + 90 * ih), (180 - ip) % 180 + 180 * (idd + 90 * ih)])
    ww = np.concatenate([w, w])
    vv = np.concatenate([values, values])
    n = int(np.prod(MERL_SHAPE))
    wsum = np.bincount(flat, ww, minlength=n)
    acc = np.stack([np.bincount(flat, ww * vv[:, c], minlength=n) for c in range(3)], -1)
    have = (wsum > 0).reshape(MERL_SHAPE)
    mean = np.where(wsum[:, None] > 0, acc / np.where(wsum > 0, wsum, 1)[:, None], 0.0).reshape(MERL_SHAPE + (3,))
    ok = merl_horizon()
    have &= ok
    if fill_radius is None:
        # every bin takes its nearest filled bin's value (Euclidean in bin indices): no holes, only extrapolation
        from scipy.ndimage import distance_transform_edt

        dist, idx = distance_transform_edt(~have, return_indices=True)
        table = np.maximum(mean, 0.0)[tuple(idx)]
        fill_radius = np.inf
    else:
        table, dist = _grow_fill(np.maximum(mean, 0.0), have, steps=int(fill_radius))
    table = np.where(np.isfinite(dist)[..., None] & ok[..., None], table, -1.0)
    state = np.full(MERL_SHAPE, BELOW, np.uint8)
    state[ok] = HOLE
    state[ok & (dist <= fill_radius)] = EXTRAPOLATED
    state[have] = MEASURED
    return table, state


def fmt_time(seconds: float) -> str:
    """Instrument time for a person: seconds, minutes or hours."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


@dataclass
class Coverage:
    """How much of MERL's domain a measurement covers.

    `measured`: fraction of the above-horizon bins that hold readings (or lie
    between reached grid nodes); `extrapolated`: filled from a neighbour; `holes`:
    no data. `measured_measure` weighs the bins by their share of the 4D domain,
    dωi dωo = 4 cos θd dωh dωd (Rusinkiewicz 1998): ∝ cos θd sin θd sin θh over
    bins of MERL's spacing. `map_theta` is the (θh, θd) map of the fraction of
    φd bins measured."""

    state: np.ndarray = field(repr=False)
    measured: float
    extrapolated: float
    holes: float
    measured_measure: float

    @classmethod
    def of(cls, state) -> "Coverage":
        ok = state != BELOW
        n = max(int(ok.sum()), 1)
        th, td = MERL_TH[:, None, None], MERL_TD[None, :, None]
        # bin widths: θh bins square-root spaced (dθh/di ∝ i)
        ih = np.arange(90)[:, None, None]
        w = np.cos(td) * np.sin(td) * np.sin(th) * np.maximum(ih, 0.5) * ok
        return cls(state=state, measured=float((state == MEASURED).sum() / n),
                   extrapolated=float((state == EXTRAPOLATED).sum() / n), holes=float((state == HOLE).sum() / n),
                   measured_measure=float((w * (state == MEASURED)).sum() / max(w.sum(), 1e-30)))

    @property
    def map_theta(self) -> np.ndarray:
        ok = self.state != BELOW
        m = (self.state == MEASURED).sum(axis=2) / np.maximum(ok.sum(axis=2), 1)
        return np.where(ok.any(axis=2), m, np.nan)

    def __repr__(self):
        return (f"Coverage(measured {self.measured:.1%} of bins ({self.measured_measure:.1%} of the 4D measure), "
                f"extrapolated {self.extrapolated:.1%}, holes {self.holes:.1%})")


def load_merl_table(table):
    """A gonio BSDF of a MERL table in memory (written through the writer to a temporary file, read back)."""
    from .. import _bsdf, measured

    fd, path = tempfile.mkstemp(suffix=".binary", prefix="gonio-acquire-")
    os.close(fd)
    try:
        measured.write_merl_table(table, path)
        return _bsdf.load({"type": "merl", "filename": path})
    finally:
        os.unlink(path)


def gbtf_from_full4d(sched, values):
    """A one-texel `gonio.btf.Table` from a full4d schedule's readings."""
    from ..btf import Table
    from ..microsurface import grid_cells

    n = sched.n
    i = np.asarray(grid_cells(n, sched.wi)).ravel()
    o = np.asarray(grid_cells(n, sched.wo)).ravel()
    data = np.zeros((1, 1, n * n, n * n, 3), np.float32)
    data[0, 0, i, o] = np.maximum(values, 0.0)
    return Table(1, 1, n, n, data, '{"made_by": "gonio.acquire"}')


def load_gbtf_table(tab):
    from .. import _bsdf, btf

    fd, path = tempfile.mkstemp(suffix=".gbtf", prefix="gonio-acquire-")
    os.close(fd)
    try:
        btf.write(path, tab)
        return _bsdf.load({"type": "tabulated", "filename": path})
    finally:
        os.unlink(path)


@dataclass
class Measurement:
    """A virtual measurement.

    `bsdf`: the measured table loaded as a gonio BSDF (`merl` or `tabulated`);
    `samples`: the readings (`gonio.acquire.instrument.Samples`); `time`: seconds
    the campaign takes (moves, settling, exposures, read-outs); `coverage`: a
    `Coverage` (MERL output) or None; `table`: the values written."""

    bsdf: Any
    samples: Any
    time: float
    coverage: Coverage | None
    output: str
    table: Any = field(repr=False)
    setup: str = "gonio"
    info: dict = field(default_factory=dict)

    def save(self, path) -> str:
        """Write the table: a MERL `.binary` file or a `.gbtf` file (whole or not at all)."""
        from .. import btf, measured

        path = os.fspath(path)
        if self.output == "merl":
            measured.write_merl_table(self.table, path)
        else:
            btf.write(path, self.table)
        return path

    def error(self, truth, metric: str = "rms", pairs: int = 60_000):
        """Dense error of the measured BSDF against the ground truth (`gonio.metric.dense_error`):
        an `Estimate` (value, stderr)."""
        from ..metric import dense_error

        return dense_error(self.bsdf, truth, metric=metric, n=pairs)

    def table_error(self, truth_table, state=MEASURED) -> dict:
        """Relative error against a ground-truth MERL table on the bins of one state (e.g. measured ones)."""
        m = (self.coverage.state == state) & np.all(truth_table >= 0, axis=-1)
        t = truth_table[m] @ np.array([0.2126, 0.7152, 0.0722])
        v = self.table[m] @ np.array([0.2126, 0.7152, 0.0722])
        rel = np.abs(v - t) / np.maximum(t, 1e-3)
        return {"bins": int(m.sum()), "median": float(np.median(rel)) if rel.size else float("nan"),
                "p90": float(np.percentile(rel, 90)) if rel.size else float("nan")}

    def summary(self) -> dict:
        """What a campaign planner asks first: readings, time and where it goes, saturation, noise, coverage."""
        s = self.samples
        v = np.asarray(s.value, np.float64)
        rel = np.asarray(s.sigma, np.float64) / np.maximum(np.abs(v), 1e-12)
        out = {"setup": self.setup, "readings": int(self.info.get("readings", len(s))),
               "dropped_at_horizon": int(self.info.get("dropped_at_horizon", 0)), "time_s": float(self.time),
               "time_moving_s": float(self.info.get("time_moving", 0.0)),
               "time_exposing_s": float(self.time - self.info.get("time_moving", 0.0)),
               "saturated_readings": float(np.mean(np.any(s.saturated, axis=-1))) if len(s) else 0.0,
               "median_relative_sigma": float(np.median(rel[v > 0])) if np.any(v > 0) else float("nan")}
        if self.coverage is not None:
            c = self.coverage
            out["coverage"] = {"measured": c.measured, "extrapolated": c.extrapolated, "holes": c.holes,
                               "measured_4d_measure": c.measured_measure}
        return out

    def fit(self, model="roughconductor", **kw):
        """`gonio.fit` on the measured BSDF."""
        from ..fit import fit

        return fit(self.bsdf, model=model, **kw)

    def __repr__(self):
        return (f"Measurement({self.setup}, {len(self.samples)} readings, {fmt_time(self.time)}, output {self.output}"
                + (f", {self.coverage!r}" if self.coverage is not None else "") + ")")
