"""The dense error of a measured BSDF against its ground truth (study and result objects).

Stand-in with the meaning of the fitting issue's dense metric (python/gonio/metric.py,
not merged yet): Ngan et al.'s cosine-weighted RMS over the hemisphere pairs with
both angles ≤ 80°,

    E² = ∫∫ [(f̂ − f) cos θi]² dωi dωo / ∫∫ dωi dωo,

estimated with wo uniform in solid angle and wi drawn from the mixture
½ · (the truth's own sampler) + ½ · uniform, each pair weighted by 1/(mixture pdf);
RGB channels averaged. Returns (E, standard error of E by the delta method).
"""

from __future__ import annotations

import math

import numpy as np

CMAX = math.cos(math.radians(80.0))


def dense_error(truth, est, pairs: int = 50_000, seed: int = 0):
    rng = np.random.default_rng(seed)
    n = int(pairs)
    # wo uniform over the cap θ ≤ 80°
    co = 1 - rng.random(n) * (1 - CMAX)
    po = 2 * np.pi * rng.random(n)
    so = np.sqrt(1 - co * co)
    wo = np.stack([so * np.cos(po), so * np.sin(po), co], -1)
    cap = 2 * np.pi * (1 - CMAX)
    pick = rng.random(n) < 0.5
    u = rng.random((n, 3))
    s = truth.sample(wo.astype(np.float32), u.astype(np.float32))
    ci = 1 - rng.random(n) * (1 - CMAX)
    pi_ = 2 * np.pi * rng.random(n)
    si = np.sqrt(1 - ci * ci)
    wu = np.stack([si * np.cos(pi_), si * np.sin(pi_), ci], -1)
    ws = np.asarray(s.wi, dtype=np.float64)
    ok_s = (np.asarray(s.pdf) > 0) & (ws[:, 2] >= CMAX)
    wi = np.where((pick & ok_s)[:, None], ws, wu)
    p_t = np.asarray(truth.pdf(wi.astype(np.float32), wo.astype(np.float32)), dtype=np.float64)
    inside = wi[:, 2] >= CMAX
    p_mix = 0.5 * p_t + 0.5 / cap
    # a sampled direction outside the cap (or a failed sample) is a draw of zero: keep the estimator unbiased
    g_ok = inside & ~(pick & ~ok_s)
    f = np.asarray(truth.eval(wi.astype(np.float32), wo.astype(np.float32)), dtype=np.float64)
    fh = np.asarray(est.eval(wi.astype(np.float32), wo.astype(np.float32)), dtype=np.float64)
    r2 = np.mean(((fh - f) * wi[:, 2:3]) ** 2, axis=-1)
    y = np.where(g_ok, r2 / p_mix, 0.0) / cap       # E_wi[·] over the cap's measure, averaged over wo
    e2 = float(y.mean())
    se2 = float(y.std(ddof=1) / math.sqrt(n))
    e = math.sqrt(max(e2, 0.0))
    return e, (se2 / (2 * e) if e > 0 else se2)
