"""Fit time per material and model (not a timed test).

    .venv/bin/python benchmarks/fit_bench.py [--samples 6000] [--starts 4] [--models ward phong ...]

Fits every registered built-in model (each plus Lambert, the default) to the
RGL materials of ../shared/data/measured (or the files given with --files),
with the default settings of `gonio.fit`, and records wall time, function
evaluations and errors in benchmarks/results/fit_bench.json and a Markdown
table. Target: <= 10 s for a two-lobe fit of an RGL material on a 2-core machine.
The load average is recorded too: the machine may be shared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import gonio
from gonio.fit import builtin_fits

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "measured"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", nargs="*", default=None)
    ap.add_argument("--models", nargs="*", default=None)
    ap.add_argument("--samples", type=int, default=6000)
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "fit_bench.json"))
    a = ap.parse_args()
    files = [Path(f) for f in a.files] if a.files else sorted(DATA.glob("*.bsdf"))
    if not files:
        raise SystemExit(f"no material files (looked in {DATA}); pass --files")
    models = a.models or builtin_fits()
    gonio.fit(gonio.load({"type": "diffuse"}), model="diffuse", samples=200, starts=1)  # imports, warm-up
    rows = []
    for f in files:
        for m in models:
            load0 = os.getloadavg()[0]
            t = time.perf_counter()
            r = gonio.fit(f, model=m, samples=a.samples, starts=a.starts)
            wall = time.perf_counter() - t
            rows.append({"material": f.name, "model": m, "lobes": r.lobes, "wall_s": wall, "nfev": r.nfev,
                         "free_params": len([1 for _ in r.params]), "rms": r.error["rms"], "log": r.error["log"],
                         "cbrt": r.error["cbrt"], "lambert_rms": r.lambert_error["rms"], "load_avg_1min": load0})
            print(f"{f.name:30s} {m:18s} {wall:6.2f} s  nfev {r.nfev:4d}  rms {r.error['rms']:.4g} (Lambert {r.lambert_error['rms']:.4g})  load {load0:.1f}", flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"cpus": os.cpu_count(), "machine": platform.machine(), "python": platform.python_version(),
            "samples": a.samples, "starts": a.starts, "gonio": gonio.__version__}
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print()
    print("| material | model | time (s) | nfev | rms | Lambert rms |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['material']} | {r['model']} | {r['wall_s']:.2f} | {r['nfev']} | {r['rms']:.4g} | {r['lambert_rms']:.4g} |")
    ts = sorted(r["wall_s"] for r in rows)
    print(f"\nmedian {ts[len(ts) // 2]:.2f} s, max {ts[-1]:.2f} s over {len(ts)} fits; {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
