"""The renderer benchmark of `make bench` (issue #21): two scenes, each
rendered by gonio and by Mitsuba 3 (`llvm_ad_rgb`, optionally `scalar_rgb`),
alternating:
- Mitsuba's material-preview scene (../shared/data/scenes/matpreview: an
  environment map, a plastic shell), 683×512, at 16 and 64 spp;
- `glass` (benchmarks/scenes/glass.xml: the same geometry lit by one area
  light, the shell a rough dielectric over a rough gold core), 480×360, 64 spp.

Each render runs in a fresh worker process and is timed from scene loading
to the image in memory (interpreter and module start-up excluded); the
worker's peak RSS is its ru_maxrss. Image quality: RMSE of each image
against a high-spp reference rendered once by Mitsuba `llvm_ad_rgb` (in
passes with other seeds than the measured renders) and cached in
benchmarks/.cache/ keyed by scene, resolution and spp. Before RMSEs are
compared, each system's image mean is checked against the reference's
within its own noise (z-score over 16×16-pixel blocks).

Issue #21's target, per scene at 64 spp: gonio's wall time ≤ 1.0× Mitsuba
`llvm_ad_rgb`'s with RMSE ≤ 1.05× Mitsuba's.

Standalone: `python benchmarks/render_bench.py [--quick] [--runs N]
[--resolution WxH] [--glass-resolution WxH] [--scalar]` replaces the
renderer section of BENCHMARKS.md; `make bench` (benchmarks/run.py) writes
it with the rest. --quick renders each scene at half resolution.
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
MATPREVIEW = REPO.parent / "shared" / "data" / "scenes" / "matpreview"
CACHE = HERE / ".cache"
HEADING = "## Renderer: matpreview and an area-lit rough dielectric (issue #21)"
TARGET_TIME, TARGET_RMSE = 1.0, 1.05

# name, scene file, extra defines, full and quick resolution, spp levels, description
SCENES = [
    ("matpreview", MATPREVIEW / "matpreview.xml", {}, (683, 512), (342, 256), (16, 64),
     "Mitsuba's material-preview scene: envmap, plastic shell, diffuse core and checkerboard backdrop; path tracer, `max_depth` −1"),
    ("glass", HERE / "scenes" / "glass.xml", {"mesh": str(MATPREVIEW / "matpreview.serialized")}, (480, 360), (240, 180), (64,),
     "`benchmarks/scenes/glass.xml`: the same geometry, one rectangular area light, the shell a GGX rough dielectric (α 0.15, η 1.5) over a rough gold core; path tracer, `max_depth` 12"),
]


def add_args(ap):
    g = ap.add_argument_group("renderer benchmark")
    g.add_argument("--resolution", default=None, help="matpreview's WxH (default 683x512; --quick: 342x256)")
    g.add_argument("--glass-resolution", default=None, help="the glass scene's WxH (default 480x360; --quick: 240x180)")
    g.add_argument("--render-runs", type=int, default=None, help="alternating runs per system (default: 3, --quick: 2)")
    g.add_argument("--ref-spp", type=int, default=1024, help="samples per pixel of the cached Mitsuba references")
    g.add_argument("--scalar", action="store_true", help="also time Mitsuba scalar_rgb (once per spp; slow)")


# ---------------------------------------------------------------- worker side


def worker(cfg):
    """Render once; print a JSON line with timings and peak RSS, save the image."""
    import resource

    system, spp, (w, h), seed = cfg["system"], cfg["spp"], cfg["resolution"], cfg["seed"]
    defines = {**cfg["defines"], "spp": str(spp), "width": str(w), "height": str(h)}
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


def run_worker(scene, system, spp, res, seed, out):
    """`scene`: an entry of SCENES."""
    env, _ = llvm_env()
    cfg = {"system": system, "spp": spp, "resolution": list(res), "seed": seed, "scene": str(scene[1]), "defines": scene[2], "out": str(out)}
    t = time.perf_counter()
    r = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(cfg)], capture_output=True, text=True, env=env)
    process = time.perf_counter() - t
    if r.returncode != 0:
        print(f"render worker {scene[0]} {system} {spp} spp failed:\n{r.stderr[-2000:]}", file=sys.stderr)
        return None
    res_ = json.loads(r.stdout.strip().splitlines()[-1])
    res_["process_seconds"] = process
    return res_


def reference(scene, res, ref_spp, log):
    """The cached high-spp Mitsuba llvm_ad_rgb image (rendered in passes with seeds 1000, 1001, ...)."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"{scene[0]}_{res[0]}x{res[1]}_{ref_spp}spp_llvm.npy"
    if path.exists():
        return np.load(path), path, True
    # Passes of about 2^24 samples each (Mitsuba holds a whole pass in memory).
    per_pass = max(16, min(ref_spp, 1 << int(np.log2(max(1, (1 << 24) // (res[0] * res[1]))))))
    passes = -(-ref_spp // per_pass)
    acc = None
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(passes):
            log(f"reference {scene[0]} {res[0]}x{res[1]}: pass {k + 1}/{passes} ({per_pass} spp, Mitsuba llvm_ad_rgb)")
            out = Path(tmp) / f"ref{k}.npy"
            if run_worker(scene, "llvm_ad_rgb", per_pass, res, 1000 + k, out) is None:
                raise SystemExit(f"the reference render of {scene[0]} failed (Mitsuba llvm_ad_rgb)")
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


def parse_res(s):
    return tuple(int(v) for v in s.lower().split("x"))


def measure(quick=False, runs=None, resolution=None, ref_spp=1024, scalar=False, log=None, glass_resolution=None):
    """Run the benchmark; returns the Markdown lines of its BENCHMARKS.md section."""
    log = log or (lambda m: print(m, file=sys.stderr))
    if not MATPREVIEW.exists():
        return [HEADING, "", f"Skipped: {MATPREVIEW} is absent.", ""]
    runs = runs or (2 if quick else 3)
    _, has_llvm = llvm_env()
    systems = ["gonio"] + (["llvm_ad_rgb"] if has_llvm else [])
    if not has_llvm:
        log("libLLVM 19 not found: Mitsuba llvm_ad_rgb is skipped (apt-get install libllvm19)")
    asked = {"matpreview": resolution, "glass": glass_resolution}
    todo = []
    for sc in SCENES:
        res = parse_res(asked[sc[0]]) if asked[sc[0]] else (sc[4] if quick else sc[3])
        ref = reference(sc, res, ref_spp, log) if has_llvm else (None, None, False)
        todo.append((sc, res, ref))
    times, peaks, procs, images = {}, {}, {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        # Alternating: every scene, spp and system once per run.
        for r in range(runs):
            for sc, res, _ in todo:
                for spp in sc[5]:
                    for system in systems:
                        log(f"render run {r + 1}/{runs}: {sc[0]}, {system}, {spp} spp, {res[0]}x{res[1]}")
                        out = Path(tmp) / f"{sc[0]}_{system}_{spp}.npy"
                        got = run_worker(sc, system, spp, res, 0, out)
                        if got is None:
                            continue
                        key = (sc[0], system, spp)
                        times.setdefault(key, []).append(got["seconds"])
                        procs.setdefault(key, []).append(got["process_seconds"])
                        peaks[key] = max(peaks.get(key, 0.0), got["peak_mib"])
                        images[key] = np.load(out)
        if scalar:
            for sc, res, _ in todo:
                for spp in sc[5]:
                    log(f"render: {sc[0]}, scalar_rgb, {spp} spp, {res[0]}x{res[1]} (once)")
                    out = Path(tmp) / f"{sc[0]}_scalar_{spp}.npy"
                    got = run_worker(sc, "scalar_rgb", spp, res, 0, out)
                    if got:
                        key = (sc[0], "scalar_rgb", spp)
                        times[key], procs[key], peaks[key] = [got["seconds"]], [got["process_seconds"]], got["peak_mib"]
                        images[key] = np.load(out)
    load = os.getloadavg()
    lines = [
        HEADING,
        "",
        f"{runs} alternating runs per system and scene" + (" (Mitsuba `scalar_rgb` once)" if scalar else "")
        + f"; load average at the end {load[0]:.1f}; {cpu_features()}.",
        "Wall time from scene loading to the image in memory (seconds: median (min–max)); process = the whole worker",
        "process (interpreter and imports included). RMSE against a "
        + (f"{ref_spp}-spp Mitsuba `llvm_ad_rgb` reference per scene (cached in `benchmarks/.cache/`)." if has_llvm else "reference: unavailable (no llvm_ad_rgb)."),
        "",
    ]
    verdicts = []
    for sc, res, (ref, ref_path, cached) in todo:
        lines += section(sc, res, ref, ref_path, cached, times, procs, peaks, images, verdicts)
    lines += verdicts + [""] + RENDER_NOTES + [""]
    return lines


def cpu_features():
    """The CPU model and its SIMD level (AVX2+FMA, AVX-512), from /proc/cpuinfo."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return "CPU unknown"
    model = next((l.split(":", 1)[1].strip() for l in info.splitlines() if l.startswith("model name")), "CPU")
    flags = set(next((l.split(":", 1)[1].split() for l in info.splitlines() if l.startswith("flags")), []))
    level = "AVX-512" if "avx512f" in flags else "AVX2+FMA (no AVX-512)" if {"avx2", "fma"} <= flags else "below AVX2"
    return f"{model}, {os.cpu_count()} logical CPUs, {level}"


def section(sc, res, ref, ref_path, cached, times, procs, peaks, images, verdicts):
    """The Markdown lines of one scene, appending its target verdict to `verdicts`."""
    name, spps = sc[0], sc[5]
    order = [s for s in ("gonio", "llvm_ad_rgb", "scalar_rgb") if any(k[:2] == (name, s) for k in times)]
    lines = [f"### {name}, {res[0]}×{res[1]}", "", sc[6] + ". Reference: "
             + (f"`{ref_path.relative_to(REPO)}` ({'cached' if cached else 'rendered by this run'})." if ref is not None else "none."), ""]
    if ref is not None:
        lines += ["Means first (relative difference of the image mean from the reference, z = difference over its standard error across 16×16 blocks; |z| < 3 agrees within noise):", "",
                  "| system | spp | mean − reference | z | agrees |", "|---|---|---|---|---|"]
        for s in order:
            for spp in spps:
                if (name, s, spp) in images:
                    rel, z = mean_check(images[(name, s, spp)], ref)
                    lines.append(f"| {s} | {spp} | {100 * rel:+.2f} % | {z:+.1f} | {'yes' if abs(z) < 3 else '**no**'} |")
        lines.append("")
    lines += ["| spp | system | wall s | process s | ratio to llvm_ad_rgb | RMSE | RMSE ratio | peak RSS MiB |", "|---|---|---|---|---|---|---|---|"]
    for spp in spps:
        base_t = times.get((name, "llvm_ad_rgb", spp))
        base_e = rmse(images[(name, "llvm_ad_rgb", spp)], ref) if ref is not None and (name, "llvm_ad_rgb", spp) in images else None
        for s in order:
            key = (name, s, spp)
            if key not in times:
                continue
            t = times[key]
            e = rmse(images[key], ref) if ref is not None else None
            ratio = f"{np.median(t) / np.median(base_t):.2f}×" if base_t else "–"
            eratio = f"{e / base_e:.3f}×" if e is not None and base_e else "–"
            err = f"{e:.5f}" if e is not None else "–"
            lines.append(f"| {spp} | {s} | {fmt_secs(t)} | {fmt_secs(procs[key])} | {ratio} | {err} | {eratio} | {peaks[key]:.0f} |")
    lines.append("")
    g, m = times.get((name, "gonio", 64)), times.get((name, "llvm_ad_rgb", 64))
    if g and m and ref is not None:
        tr = np.median(g) / np.median(m)
        er = rmse(images[(name, "gonio", 64)], ref) / rmse(images[(name, "llvm_ad_rgb", 64)], ref)
        status = lambda r, goal: "met" if r <= goal else f"missed by {r / goal:.2f}×"
        full = sc[3]
        verdicts.append(f"**Target (issue #21), {name}, 64 spp:** wall time ≤ {TARGET_TIME}× Mitsuba `llvm_ad_rgb`: {tr:.2f}× ({status(tr, TARGET_TIME)}); "
                        f"RMSE ≤ {TARGET_RMSE}× Mitsuba's: {er:.3f}× ({status(er, TARGET_RMSE)})"
                        + ("" if res == full else f" — measured at {res[0]}×{res[1]}, the benchmark's size is {full[0]}×{full[1]}") + ".")
        verdicts.append("")
    return lines


# What was tried and what the profile shows (perf record, one thread, 2026-12-21); this run measures wall time only.
RENDER_NOTES = [
    "What the profile shows (`perf record`, one thread, 342×256 / 240×180 at 8 spp): on matpreview the BVH walk "
    "(`bvh::avx2::traverse`) is 36% of the samples, the integrator's own work 12%, the surface interaction 9%, "
    "environment-map lookups and densities 12% (bilinear lookup 7%, `eval_pdf_env` 5%), light sampling 4%, "
    "the film 4%; on glass the walk is 47%, the surface interaction 15%, the rough dielectric's sample and "
    "eval_pdf 10%, the integrator 7%. Mitsuba's `llvm_ad_rgb` runs the whole path as 8-wide JIT-compiled "
    "wavefront kernels (every shading step on eight paths at once) and traces with Embree; gonio shaded one path "
    "at a time (this profile predates the wavefront below).",
    "- The `path` integrator as a wavefront (2026-12-22, branch `wavefront2`, `render/wavefront.rs`): per thread "
    "1,024 paths of a tile in flight, each bounce's rays traced one at a time, the hits queued by shape and shaded "
    "64 at a time through the BSDFs' chunk kernels (emitter sample: `eval_chunk` + `pdf_chunk`; next direction: "
    "`sample_chunk`), textured BSDFs and subsurface media per path; one random stream per path. One-thread CPU "
    "time of the whole process at full size and 8 spp, best of 3 interleaved runs against the per-path loop "
    "(load average 6–9): glass 5.03 → 4.09 s (−19 %), matpreview 5.05 → 5.16 s (even, within the load's noise); "
    "images within noise of the 256-spp references at 64 spp (glass z = +0.33, RMSE 0.03849; matpreview "
    "z = −0.74, RMSE 0.04404).",
    "- Tried and measured (2026-12-21, branch `render-embree`, not merged): triangles traced by Embree 3.13.5 "
    "(Debian's `libembree-dev`, `rtcIntersect1`/`rtcOccluded1`, AVX2 kernels) instead of the home-made 8-wide BVH, "
    "A/B in one binary, images agreeing within noise (mean +0.0001 %, z = 0.15 on matpreview; z = 1.4 on glass). "
    "CPU time of one-thread renders, best of 4 interleaved runs (load average 9–13): render alone, Embree with "
    "spatial splits (`RTC_BUILD_QUALITY_HIGH`) took 0.93× the home BVH's time on matpreview and 1.03× on glass; "
    "`MEDIUM` 1.03× and 1.01×. Its HIGH build costs 220 ms of CPU against the home build's 130 ms (61,600 "
    "triangles). About even, for a native dependency: not adopted. `obvhs` (0.4, crates.io) was read, not "
    "measured: its CPU traversal tests a compressed 8-wide node as two 4-wide SSE halves, with byte-quantized "
    "boxes to decode per node, where gonio's walk tests uncompressed boxes in one AVX2 register; Embree, the "
    "stronger single-ray tracer, is at par with gonio's walk, so a traversal swap does not close the gap.",
    "- Earlier (2026-12-13, branch `wavefront`, not merged): K paths in lock step per thread with the K rays' "
    "walks interleaved (bit-identical images) was 11% slower at K = 16: there is little memory latency to hide.",
    "- Feature level, per-sample work, tree (2026-12-21 21:40–22:10, branch `render`; one-thread CPU time of the "
    "whole process, `RAYON_NUM_THREADS=1`, best of 2–3 interleaved runs at 683×512 / 480×360 and 8 spp, load "
    "average 3–6 on this AVX2+FMA EPYC (no AVX-512), so ±3 %; no hardware counters in this VM, so no `perf stat`). "
    "(1) The whole crate built for `x86-64-v3` (AVX2, FMA, BMI) against the baseline x86-64 build: matpreview "
    "4.77 → 4.65 s (−2.5 %), glass 4.57 → 4.49 s and 4.73 → 4.55 s (−2 to −4 %): below the 5 % that would pay for "
    "a runtime-dispatched AVX2 instance of the render path (which would also need per-level BSDF methods: the "
    "shapes' BSDFs are `dyn Bsdf`, so a dispatched tile loop would not reach their code). Not done. "
    "(2) Rays per path are Mitsuba's (`path.h`): Russian roulette from depth 5 with q = min(max(throughput)·η², "
    "0.95), emitter samples only at smooth lobes, `max_depth` counted the same way; gonio traces fewer shadow "
    "rays (none where the BSDF is zero; Mitsuba tests visibility first). No allocation per sample (the walk's "
    "stack is uninitialized stack memory; film blocks are per tile). Prefetching the hit triangle's 96-byte "
    "record on each closer hit during the walk (it was 40 % of `Shape::interaction`'s samples, a miss after the "
    "walk): glass 4.67 → 4.45 s (−4.7 %), matpreview 5.02 → 4.99 s (noise), images bit-identical. The envmap "
    "density's sin θ as √(1 − y²) of the direction (one `sinf` less per lookup) and the film splat's weight "
    "closure inlined (it had stayed a call, 1.9 % of samples): within noise (matpreview 4.99 → 5.04 s; pixels "
    "differ by ≤ 7.5·10⁻⁷ relative). "
    "(3) Shadow rays already stop at the first hit and skip the near-first ordering. A leaf of two "
    "triangle packets tested in one AVX register (`tri4::avx2::intersect_pair`, same hits to the last bit): "
    "glass 4.47 → 4.41 s and 4.65 → 4.55 s, matpreview 4.68 → 4.61 s (−1.3 to −2.2 %, consistent but within "
    "noise). Tree variants against the "
    "present build (leaves ≤ 8 triangles, SAH traversal cost 1 packet test, 32 bins), glass: leaves ≤ 4 "
    "(5,205 nodes) +2 %, ≤ 16 +4 %, traversal cost 2 +4 %, 0.5 +3 %, 12 bins +2 %: the present tree is the best "
    "of these. Like with like (same load, Mitsuba `dr.set_thread_count(1)` after loading, its kernel cache warm, "
    "so no fixed cost; its CPU time is the render's, gonio's the whole process, 0.1–0.2 s of loading and BVH "
    "build included): glass 480×360 Mitsuba 3.46 s at 8 spp and 6.91 s at 16 spp (0.43 s per spp) against "
    "gonio's 0.56 s per spp (1.29×); matpreview 683×512 8 spp Mitsuba 4.59–4.63 s, gonio 4.99 s (1.09×); at the "
    "end, with every change here, three interleaved rounds (load 3.2–4.3): glass gonio 4.74–5.28 s against "
    "Mitsuba 3.28–3.69 s (best against best 1.45×), matpreview 5.08–5.73 s against 4.50–5.11 s (1.13×). "
    "Profile after these changes (`perf record`, one thread, full size, 4 spp): glass: walk 50 % (closest hit "
    "36 %, shadow rays 14 %), surface interaction 12 % (14 % before the prefetch), rough dielectric sample + "
    "eval_pdf 12 %, integrator 6 %, film 2.5 %; matpreview: walk 41 % (29 + 13 %), integrator 12 %, envmap "
    "lookups and densities 8 %, surface interaction 6 %, film 4 %, camera rays 2 %. In the walk about a third of "
    "the samples fall in the four-triangle packet test, a third of those on the packet's load.",
    "- Like with like (2026-12-21, one thread each: `RAYON_NUM_THREADS=1`; Mitsuba `dr.set_thread_count(1)` called after `mi.load_file`, which hangs at 0 % CPU when it is called before; CPU time of the render alone, load average 6–13, so ±5 %): matpreview 342×256 at 8 spp took gonio 1.66 s and Mitsuba 1.64 s, but 683×512 at 16 spp 13.10 s and 11.43 s (1.15×); glass 240×180 at 8 spp 1.45 s and 1.55 s (0.94×), but 480×360 at 8 and 32 spp 6.75 / 27.39 s against 5.12 / 17.42 s. Mitsuba pays about 1 s per render whatever its size, then 0.51 s per spp on glass at 480×360 where gonio pays 0.86 s (1.68×): the gap is per-sample work that grows with the wavefront, not thread scaling or start-up, and small test renders hide it (at 240×180 gonio reads as the faster). Profiles made at small sizes rank the parts, not the ratio.",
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
    lines = measure(a.quick, a.render_runs or a.runs, a.resolution, a.ref_spp, a.scalar, glass_resolution=a.glass_resolution)
    replace_section(Path(a.out), lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
