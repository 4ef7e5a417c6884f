"""The renderer benchmark of `make bench`: Mitsuba 3's material-preview scene
(../shared/data/scenes/matpreview) rendered by gonio and by Mitsuba 3
(`llvm_ad_rgb`, optionally `scalar_rgb`), alternating, at 16 and 64 spp.

Each render runs in a fresh worker process and is timed from scene loading
to the image in memory (interpreter and module start-up excluded); the
worker's peak RSS is its ru_maxrss. Image quality: RMSE of each image
against a high-spp reference rendered once by Mitsuba `llvm_ad_rgb` (in
passes with other seeds than the measured renders) and cached in
benchmarks/.cache/ keyed by resolution and spp. Before RMSEs are compared,
each system's image mean is checked against the reference's within its own
noise (z-score over 16×16-pixel blocks).

Issue #9's target: at 64 spp, gonio's wall time ≤ 0.5× Mitsuba
`llvm_ad_rgb`'s with RMSE ≤ 1.05× Mitsuba's.

Standalone: `python benchmarks/render_bench.py [--quick] [--runs N]
[--resolution WxH] [--scalar]` replaces the renderer section of
BENCHMARKS.md; `make bench` (benchmarks/run.py) writes it with the rest.
Full resolution (683×512) is the default; --quick renders 342×256.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
SCENE = REPO.parent / "shared" / "data" / "scenes" / "matpreview" / "matpreview.xml"
CACHE = HERE / ".cache"
HEADING = "## Renderer: Mitsuba's material-preview scene"
SPPS = (16, 64)
TARGET_TIME, TARGET_RMSE = 0.5, 1.05


def add_args(ap):
    g = ap.add_argument_group("renderer benchmark")
    g.add_argument("--resolution", default=None, help="WxH (default 683x512; --quick: 342x256)")
    g.add_argument("--render-runs", type=int, default=None, help="alternating runs per system (default: 3, --quick: 2)")
    g.add_argument("--ref-spp", type=int, default=1024, help="samples per pixel of the cached Mitsuba reference")
    g.add_argument("--scalar", action="store_true", help="also time Mitsuba scalar_rgb (once per spp; slow)")


# ---------------------------------------------------------------- worker side


def worker(cfg):
    """Render once; print a JSON line with timings and peak RSS, save the image."""
    import resource

    system, spp, (w, h), seed = cfg["system"], cfg["spp"], cfg["resolution"], cfg["seed"]
    defines = {"spp": str(spp), "width": str(w), "height": str(h)}
    if system == "gonio":
        import gonio

        t0 = time.perf_counter()
        img = gonio.render(cfg["scene"], spp=spp, seed=seed, defines=defines)
        t1 = time.perf_counter()
        threads = os.environ.get("RAYON_NUM_THREADS", str(os.cpu_count()))
    else:
        import mitsuba as mi

        mi.set_variant(system)
        t0 = time.perf_counter()
        scene = mi.load_file(cfg["scene"], **defines)
        img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)[..., :3]
        t1 = time.perf_counter()
        threads = str(os.cpu_count())
    np.save(cfg["out"], np.ascontiguousarray(img, dtype=np.float32))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"system": system, "spp": spp, "seconds": t1 - t0, "peak_mib": peak, "threads": threads}))


# ---------------------------------------------------------------- parent side


def llvm_env():
    env = dict(os.environ)
    for p in ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/llvm-19/lib/libLLVM-19.so", "/usr/lib/llvm-19/lib/libLLVM.so.1"):
        if os.path.exists(p):
            env["DRJIT_LIBLLVM_PATH"] = p
            return env, True
    return env, False


def run_worker(system, spp, res, seed, out):
    env, _ = llvm_env()
    cfg = {"system": system, "spp": spp, "resolution": list(res), "seed": seed, "scene": str(SCENE), "out": str(out)}
    t = time.perf_counter()
    r = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(cfg)], capture_output=True, text=True, env=env)
    process = time.perf_counter() - t
    if r.returncode != 0:
        print(f"render worker {system} {spp} spp failed:\n{r.stderr[-2000:]}", file=sys.stderr)
        return None
    res_ = json.loads(r.stdout.strip().splitlines()[-1])
    res_["process_seconds"] = process
    return res_


def reference(res, ref_spp, log):
    """The cached high-spp Mitsuba llvm_ad_rgb image (rendered in passes with seeds 1000, 1001, ...)."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"matpreview_{res[0]}x{res[1]}_{ref_spp}spp_llvm.npy"
    if path.exists():
        return np.load(path), path, True
    # Passes of about 2^24 samples each (Mitsuba holds a whole pass in memory).
    per_pass = max(16, min(ref_spp, 1 << int(np.log2(max(1, (1 << 24) // (res[0] * res[1]))))))
    passes = -(-ref_spp // per_pass)
    acc = None
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(passes):
            log(f"reference {res[0]}x{res[1]}: pass {k + 1}/{passes} ({per_pass} spp, Mitsuba llvm_ad_rgb)")
            out = Path(tmp) / f"ref{k}.npy"
            if run_worker("llvm_ad_rgb", per_pass, res, 1000 + k, out) is None:
                raise SystemExit("the reference render failed (Mitsuba llvm_ad_rgb)")
            img = np.load(out).astype(np.float64)
            acc = img if acc is None else acc + img
    ref = (acc / passes).astype(np.float32)
    tmp_path = path.with_suffix(".tmp.npy")
    np.save(tmp_path, ref)
    os.replace(tmp_path, path)
    return ref, path, False


def mean_check(img, ref, block=16):
    """Relative difference of the image mean from the reference's, and its z-score over pixel blocks."""
    d = (img.astype(np.float64) - ref).mean(axis=2)
    h, w = d.shape[0] // block * block, d.shape[1] // block * block
    b = d[:h, :w].reshape(h // block, block, w // block, block).mean(axis=(1, 3)).ravel()
    se = b.std(ddof=1) / np.sqrt(b.size)
    return d.mean() / ref.mean(), d[:h, :w].mean() / se if se > 0 else 0.0


def rmse(img, ref):
    return float(np.sqrt(np.mean((img.astype(np.float64) - ref) ** 2)))


def fmt_secs(xs):
    return f"{np.median(xs):.2f} ({min(xs):.2f}–{max(xs):.2f})" if len(xs) > 1 else f"{xs[0]:.2f}"


def measure(quick=False, runs=None, resolution=None, ref_spp=1024, scalar=False, log=None):
    """Run the benchmark; returns the Markdown lines of its BENCHMARKS.md section."""
    log = log or (lambda m: print(m, file=sys.stderr))
    if not SCENE.exists():
        return [HEADING, "", f"Skipped: {SCENE} is absent.", ""]
    res = tuple(int(v) for v in (resolution or ("342x256" if quick else "683x512")).lower().split("x"))
    runs = runs or (2 if quick else 3)
    _, has_llvm = llvm_env()
    systems = ["gonio"] + (["llvm_ad_rgb"] if has_llvm else [])
    if not has_llvm:
        log("libLLVM 19 not found: Mitsuba llvm_ad_rgb is skipped (apt-get install libllvm19)")
    ref, ref_path, cached = reference(res, ref_spp, log) if has_llvm else (None, None, False)
    times, peaks, procs, images = {}, {}, {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(runs):
            for spp in SPPS:
                for system in systems:
                    log(f"render run {r + 1}/{runs}: {system}, {spp} spp, {res[0]}x{res[1]}")
                    out = Path(tmp) / f"{system}_{spp}.npy"
                    got = run_worker(system, spp, res, 0, out)
                    if got is None:
                        continue
                    times.setdefault((system, spp), []).append(got["seconds"])
                    procs.setdefault((system, spp), []).append(got["process_seconds"])
                    peaks[(system, spp)] = max(peaks.get((system, spp), 0.0), got["peak_mib"])
                    images[(system, spp)] = np.load(out)
        if scalar:
            for spp in SPPS:
                log(f"render: scalar_rgb, {spp} spp, {res[0]}x{res[1]} (once)")
                out = Path(tmp) / f"scalar_{spp}.npy"
                got = run_worker("scalar_rgb", spp, res, 0, out)
                if got:
                    times[("scalar_rgb", spp)] = [got["seconds"]]
                    procs[("scalar_rgb", spp)] = [got["process_seconds"]]
                    peaks[("scalar_rgb", spp)] = got["peak_mib"]
                    images[("scalar_rgb", spp)] = np.load(out)
    order = [s for s in ("gonio", "llvm_ad_rgb", "scalar_rgb") if any(k[0] == s for k in times)]
    load = os.getloadavg()
    lines = [
        HEADING,
        "",
        f"{res[0]}×{res[1]} pixels, path tracer (`max_depth` −1), gaussian filter; {runs} alternating runs per system"
        + (" (Mitsuba `scalar_rgb` once)" if scalar else "") + f"; load average at the end {load[0]:.1f}.",
        "Wall time from scene loading to the image in memory (seconds: median (min–max)); process = the whole worker",
        "process (interpreter and imports included). RMSE against a "
        + (f"{ref_spp}-spp Mitsuba `llvm_ad_rgb` reference (`{ref_path.relative_to(REPO)}`, {'cached' if cached else 'rendered by this run'})." if ref is not None else "reference: unavailable (no llvm_ad_rgb)."),
        "",
    ]
    if ref is not None:
        lines += ["**Means first** (relative difference of the image mean from the reference, z = difference over its standard error across 16×16 blocks; |z| < 3 agrees within noise):", "",
                  "| system | spp | mean − reference | z | agrees |", "|---|---|---|---|---|"]
        for s in order:
            for spp in SPPS:
                if (s, spp) in images:
                    rel, z = mean_check(images[(s, spp)], ref)
                    lines.append(f"| {s} | {spp} | {100 * rel:+.2f} % | {z:+.1f} | {'yes' if abs(z) < 3 else '**no**'} |")
        lines.append("")
    lines += ["| spp | system | wall s | process s | ratio to llvm_ad_rgb | RMSE | RMSE ratio | peak RSS MiB |", "|---|---|---|---|---|---|---|---|"]
    for spp in SPPS:
        base_t = times.get(("llvm_ad_rgb", spp))
        base_e = rmse(images[("llvm_ad_rgb", spp)], ref) if ref is not None and ("llvm_ad_rgb", spp) in images else None
        for s in order:
            if (s, spp) not in times:
                continue
            t = times[(s, spp)]
            e = rmse(images[(s, spp)], ref) if ref is not None else None
            ratio = f"{np.median(t) / np.median(base_t):.2f}×" if base_t else "–"
            eratio = f"{e / base_e:.3f}×" if e is not None and base_e else "–"
            lines.append(f"| {spp} | {s} | {fmt_secs(t)} | {fmt_secs(procs[(s, spp)])} | {ratio} | {e:.5f} | {eratio} | {peaks[(s, spp)]:.0f} |" if e is not None
                         else f"| {spp} | {s} | {fmt_secs(t)} | {fmt_secs(procs[(s, spp)])} | {ratio} | – | – | {peaks[(s, spp)]:.0f} |")
    lines.append("")
    g, m = times.get(("gonio", 64)), times.get(("llvm_ad_rgb", 64))
    if g and m and ref is not None:
        tr = np.median(g) / np.median(m)
        er = rmse(images[("gonio", 64)], ref) / rmse(images[("llvm_ad_rgb", 64)], ref)
        status = lambda r, goal: "met" if r <= goal else f"missed by {r / goal:.2f}×"
        lines += [f"**Target (issue #9), 64 spp:** wall time ≤ {TARGET_TIME}× Mitsuba `llvm_ad_rgb`: {tr:.2f}× ({status(tr, TARGET_TIME)}); "
                  f"RMSE ≤ {TARGET_RMSE}× Mitsuba's: {er:.3f}× ({status(er, TARGET_RMSE)})"
                  + ("" if res == (683, 512) else f" — measured at {res[0]}×{res[1]}, the target is stated for 683×512") + ".", ""]
        lines += RENDER_PROFILE + [""]
    return lines


# Where gonio's render time goes (`perf record -g`, matpreview 683×512, 16 spp, 2026-12-13; cache misses from
# cachegrind with this machine's 48 KiB L1 and 2 MiB L2); this run measures wall time only.
RENDER_PROFILE = [
    "What the profile shows: BVH traversal is about 43% of the samples (7.6 nodes, 2.2 leaves and 3 packets of "
    "4 triangles per closest-hit ray; 2.5 closest-hit rays and 1 shadow ray per sample), the path integrator's "
    "own work 13%, the surface interaction 7%, environment-map lookups and sampling about 11%, the film 3%. "
    "Both threads are busy 99% of a render; scene loading takes 0.1 s. A bounce ray costs about 209 ns of one "
    "core (162 ns when the same ray was just traced, its nodes in cache), so memory latency is at most a fifth "
    "of a walk: the walk is bound by its own instructions and branches.",
    "- Tried and measured (2026-12-13, branch `wavefront`, not merged): K paths in lock step per thread with the "
    "K rays' walks interleaved (each its own stack, the next node loaded before switching), bit-identical "
    "images. At K = 16 a 683×512, 64-spp render took 17.9 s against 16.1 s one path at a time (one thread, "
    "8 spp: 4.43 s against 4.02 s; K = 8 and 32 no better): the lock step costs about 5% and the interleaved "
    "walk 7% more, and there is little latency left to hide. Mitsuba's `llvm_ad_rgb` traces with Embree.",
]


def replace_section(path, lines):
    """Put the renderer section into an existing BENCHMARKS.md (replacing an older one)."""
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    out, skip = [], False
    for line in text.splitlines():
        if line.startswith("## "):
            skip = line.startswith(HEADING)
            if skip:
                continue
        if not skip:
            out.append(line)
    body = "\n".join(out).rstrip("\n") + "\n\n" + "\n".join(lines) + "\n"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(body)
    os.replace(tmp, path)


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--worker":
        worker(json.loads(sys.argv[2]))
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--out", default=str(REPO / "BENCHMARKS.md"))
    add_args(ap)
    a = ap.parse_args()
    lines = measure(a.quick, a.render_runs or a.runs, a.resolution, a.ref_spp, a.scalar)
    replace_section(Path(a.out), lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
