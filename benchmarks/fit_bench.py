"""The fitting benchmark (issue #18): gonio.fit on the RGL files of ../shared, against
an independent baseline, scipy's least_squares with finite differences.

    .venv/bin/python benchmarks/fit_bench.py [--quick] [--models ...] [--files ...] [--write]

For each material × default-fitted model: the dense validation error (rms, with
its standard error, `gonio.metric.dense_error`), the in-plane peak ratios
fit/measured at θo = 0°, 30°, 60°, 75° (`gonio.metric.peak_ratios`), the largest
directional albedo of the fit over θo ≤ 85° (`gonio.albedo`), and the wall time.

The baseline fits the same model (the same free parameters, each in its declared
ui range, from the declared defaults) to the same measured file with
`scipy.optimize.least_squares(jac='2-point')` on the classic set of Ngan et al.:
stratified direction pairs uniform in solid angle (`gonio.fit.sample_directions`,
6,000 pairs), residuals of the same metric. Its parameters are recorded as it goes;
afterwards the dense error of each recorded point gives the baseline's time to reach
gonio's dense error (× 1.01), or its best error within the time budget.

Measurements, not tests; the machine is shared, so the load average is recorded.
`--write` puts the table into BENCHMARKS.md (its own section); `make bench` calls
`section()` from benchmarks/run.py.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "measured"
HEADING = "## Fitting (issue #18)"
#: (model, lobes): None = gonio.fit's default (model + Lambert); 3 = the two-specular-lobe form (coat + base + Lambert)
MODELS = (("roughconductor", None), ("principled", None), ("cook_torrance", None), ("ward", None), ("roughplastic", None),
          ("roughconductor", 3))
ALBEDO_THETAS = (0.0, 20.0, 40.0, 60.0, 70.0, 80.0, 85.0)


class _Budget(Exception):
    pass


def _free_leaves(d: dict, prefix=()) -> list:
    """(path, kind, lo, hi) of every number or RGB in a fitted dictionary that its model declares with a ui range."""
    import gonio

    decl = {p["name"]: p for p in gonio.model(d["type"])["params"]}
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _free_leaves(v, prefix + (k,))
            continue
        p = decl.get(k)
        if p is None or p["kind"] not in ("float", "rgb") or isinstance(v, (str, bool)):
            continue
        lo, hi = float(p.get("ui_min", p["min"])), float(p.get("ui_max", p["max"]))
        if math.isfinite(lo) and math.isfinite(hi) and hi > lo:
            out.append((prefix + (k,), 3 if p["kind"] == "rgb" else 1, lo, hi, p.get("default")))
    return out


def _with(d: dict, leaves, x) -> dict:
    d = json.loads(json.dumps(d))
    i = 0
    for path, size, lo, hi, _ in leaves:
        node = d
        for k in path[:-1]:
            node = node[k]
        v = lo + np.clip(x[i:i + size], 0, 1) * (hi - lo)
        node[path[-1]] = float(v[0]) if size == 1 else [float(t) for t in v]
        i += size
    return d


def _start(leaves) -> np.ndarray:
    z = []
    for _, size, lo, hi, dflt in leaves:
        v = np.broadcast_to(np.asarray(dflt if isinstance(dflt, (int, float, list)) else 0.5 * (lo + hi), float), (size,))
        z += list(np.clip((v - lo) / (hi - lo), 0, 1))
    return np.array(z)


def baseline(target, template: dict, metric: str = "rms", samples: int = 6000, budget_s: float = 60.0) -> list:
    """scipy least_squares (2-point finite differences) from the declared defaults:
    ([(seconds, dictionary)] at each improvement of the training cost, seconds spent, why it stopped)."""
    import gonio
    from gonio.fit import _residual, sample_directions
    from scipy.optimize import least_squares

    wi, wo = sample_directions(samples, isotropic=True, seed=0)
    tv = np.asarray(target.eval(wi, wo), np.float64)
    cos_i = wi[:, 2].astype(np.float64)
    leaves = _free_leaves(template)
    trace, best, t0 = [], [math.inf], time.perf_counter()

    def fun(x):
        if time.perf_counter() - t0 > budget_s:
            raise _Budget
        d = _with(template, leaves, x)
        r = _residual(metric, np.nan_to_num(np.asarray(gonio.load(d).eval(wi, wo), np.float64)), tv, cos_i)
        c = float(r @ r)
        if c < best[0]:
            best[0] = c
            trace.append((time.perf_counter() - t0, d))
        return r

    try:
        # diff_step 1e-3 on the unit box: scipy's default step (√eps) is below float32 resolution of eval
        r = least_squares(fun, _start(leaves), jac="2-point", diff_step=1e-3, bounds=(0.0, 1.0), method="trf", max_nfev=400)
        stop = r.message
    except _Budget:
        stop = f"time budget of {budget_s:.0f} s"
    return trace, time.perf_counter() - t0, stop


def time_to_error(trace: list, target, goal: float, points: int = 12):
    """(seconds to reach `goal`, or None; best dense error seen) over up to `points` recorded points."""
    from gonio import load, metric

    idx = sorted(set(np.linspace(0, len(trace) - 1, min(points, len(trace))).round().astype(int)))
    best = math.inf
    for i in idx:
        e = metric.dense_error(load(trace[i][1]), target).value
        best = min(best, e)
        if e <= goal * 1.01:
            return trace[i][0], best
    return None, best


def max_albedo(bsdf) -> float:
    import gonio
    from gonio.geometry import spherical

    return max(float(np.max(gonio.albedo(bsdf, spherical(math.radians(t), 0.0)).value)) for t in ALBEDO_THETAS)


def cell(path: Path, model: str, lobes, budget_s: float) -> dict:
    import gonio
    from gonio import measured, metric

    target = measured.load(path)
    label = model if lobes is None else f"{model} ×2 + Lambert"
    load0 = os.getloadavg()[0]
    t = time.perf_counter()
    try:
        r = gonio.fit(path, model=model, lobes=lobes, progress=False)
    except (ValueError, TypeError) as e:
        return {"material": path.name, "model": label, "failed": f"{type(e).__name__}: {e}", "load_avg_1min": load0}
    wall = time.perf_counter() - t
    dense = metric.dense_error(r.bsdf, target)
    row = {"material": path.name, "model": label, "time_s": wall, "dense": dense.value, "dense_se": dense.stderr,
           "peaks": {str(k): float(v) for k, v in metric.peak_ratios(r.bsdf, target).items()},
           "max_albedo": max_albedo(r.bsdf), "params": r.params, "load_avg_1min": load0}
    trace, row["baseline_spent_s"], row["baseline_stop"] = baseline(target, r.params, budget_s=budget_s)
    row["baseline_s"], row["baseline_best"] = time_to_error(trace, target, dense.value) if trace else (None, math.nan)
    return row


def _fmt_peaks(p: dict) -> str:
    return " / ".join(f"{v:.2f}" for v in p.values())


def table(rows: list, budget_s: float) -> list:
    lines = ["| material | model | dense rms ± s.e. | peak ratio 0/30/60/75° | max albedo | gonio time | scipy FD: time to equal error |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['material']} | {r['model']} | failed: {r['failed'][:120]} | | | | |")
            continue
        base = (f"{r['baseline_s']:.1f} s" if r["baseline_s"] is not None
                else f"not reached (best {r['baseline_best']:.4g} after {r['baseline_spent_s']:.0f} s: {r['baseline_stop'][:40]})")
        lines.append(f"| {r['material']} | {r['model']} | {r['dense']:.4g} ± {r['dense_se']:.1g} | {_fmt_peaks(r['peaks'])} | "
                     f"{r['max_albedo']:.3f} | {r['time_s']:.2f} s | {base} |")
    return lines


def cpu_features() -> str:
    try:
        flags = next(l for l in open("/proc/cpuinfo") if l.startswith("flags")).split()
    except (OSError, StopIteration):
        return "unknown"
    return "AVX-512" if "avx512f" in flags else ("AVX2+FMA" if "avx2" in flags and "fma" in flags else "SSE")


def section(quick: bool = False, models=None, files=None, budget_s=None) -> list:
    """The BENCHMARKS.md section: run every cell, save the rows, return its Markdown lines."""
    import gonio

    files = [Path(f) for f in files] if files else sorted(DATA.glob("*.bsdf"))
    if not files:
        return [HEADING, "", f"Skipped: no RGL files in {DATA} (../shared absent).", ""]
    models = [(m, None) for m in models] if models else list(MODELS)
    budget_s = budget_s or (20.0 if quick else 90.0)
    if quick:
        files = files[:2]
    rows = []
    for f in files:
        for m, lobes in models:
            rows.append(cell(f, m, lobes, budget_s))
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "params"}), flush=True)
    run = {"date": time.strftime("%Y-%m-%d"), "quick": quick, "budget_s": budget_s, "cpu": cpu_features(),
           "cpus": os.cpu_count(), "python": platform.python_version(), "gonio": gonio.__version__, "rows": rows}
    out = ROOT / "benchmarks" / "results" / "fit_bench.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(run, indent=2))
    return lines(run)


def lines(run: dict) -> list:
    """The Markdown section of a saved run (benchmarks/results/fit_bench.json)."""
    rows, budget_s = run["rows"], run["budget_s"]
    ts = sorted(r["time_s"] for r in rows if "time_s" in r) or [math.nan]
    load = np.mean([r["load_avg_1min"] for r in rows])
    return [HEADING, "",
            f"Measured {run['date']} by `benchmarks/fit_bench.py`{' --quick' if run['quick'] else ''}: {run['cpus']} cores, "
            f"{run['cpu']} (no AVX-512), load average {load:.1f} (a shared machine: times are inflated and noisy). "
            "`gonio.fit` with its defaults (model + Lambert); dense rms error on the validation set of `gonio.metric` "
            "(± its standard error); peak ratio = fit/measured in-plane at the mirror direction; max albedo of the fit "
            "over θo ≤ 85° (`gonio.albedo`). Baseline: scipy `least_squares`, 2-point finite differences (diff_step 1e-3 "
            "on the unit box), the same free parameters from the declared defaults, on 6,000 stratified pairs, budget "
            f"{budget_s:.0f} s; its time to reach gonio's dense error (+1 %), at the first of up to 12 recorded "
            "points that reaches it (an upper bound; 0.0 s: its starting point is already as good).",
            "", *table(rows, budget_s), "",
            f"gonio fit time: median {ts[len(ts) // 2]:.2f} s, max {ts[-1]:.2f} s over {len(ts)} fits.", ""]


def replace_section(path: Path, lines: list) -> None:
    """Put this section into BENCHMARKS.md, replacing an older one."""
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    out, skip = [], False
    for line in text.splitlines():
        if line.startswith("## "):
            skip = line.startswith(HEADING)
        if not skip:
            out.append(line)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(out).rstrip("\n") + "\n\n" + "\n".join(lines) + "\n")
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="two files, a 20 s baseline budget")
    ap.add_argument("--files", nargs="*", default=None)
    ap.add_argument("--models", nargs="*", default=None, help="models with gonio.fit's default lobes (default: the table's five forms)")
    ap.add_argument("--budget", type=float, default=None, help="seconds for each baseline fit (default 90, quick 20)")
    ap.add_argument("--write", action="store_true", help="replace the section of BENCHMARKS.md")
    ap.add_argument("--from-results", action="store_true", help="no fits: the section of the saved run (results/fit_bench.json)")
    a = ap.parse_args()
    if a.from_results:
        md = lines(json.loads((ROOT / "benchmarks" / "results" / "fit_bench.json").read_text()))
    else:
        md = section(a.quick, a.models, a.files, a.budget)
    print("\n".join(md))
    if a.write:
        replace_section(ROOT / "BENCHMARKS.md", md)


if __name__ == "__main__":
    main()
