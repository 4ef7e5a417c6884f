"""`make bench`: gonio and Mitsuba 3 side by side, in one run, alternating.

Writes BENCHMARKS.md: machine, versions, medians and min–max over runs, and
the ratio gonio/Mitsuba for each row. Measurements, never tests.
Options: --quick (fewer sizes and runs), --runs N, --out FILE, --skip-bsdf /
--skip-render (one half only; the other half of an existing BENCHMARKS.md is
kept), --skip-fit (no fitting table, benchmarks/fit_bench.py; an earlier one is
kept), and the renderer's options (benchmarks/render_bench.py).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

import fit_bench
import render_bench

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def llvm_path():
    """Debian's libLLVM-19: Mitsuba 3.9's llvm variants abort with the default LLVM 15 ('Cannot select ... fmaximum')."""
    for p in ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/llvm-19/lib/libLLVM-19.so", "/usr/lib/llvm-19/lib/libLLVM.so.1"):
        if os.path.exists(p):
            return p
    try:
        out = subprocess.run(["dpkg", "-L", "libllvm19"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            if "libLLVM" in line and line.endswith(".so") or ".so." in line and "libLLVM" in line:
                return line
    except OSError:
        pass
    return None


def worker(system, sizes, threads, models=None, simd=None, **extra):
    env = dict(os.environ)
    if simd:
        env["GONIO_SIMD"] = simd
    env["GONIO_BENCH_THREADS"] = str(threads)
    env["RAYON_NUM_THREADS"] = str(threads)
    lp = llvm_path()
    if lp:
        env["DRJIT_LIBLLVM_PATH"] = lp
    cfg = {"system": system, "sizes": sizes}
    if models:
        cfg["models"] = models
    cfg.update(extra)
    r = subprocess.run([sys.executable, str(HERE / "worker.py"), json.dumps(cfg)], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        print(f"worker {system} failed:\n{r.stderr[-2000:]}", file=sys.stderr)
        return None
    return json.loads(r.stdout.strip().splitlines()[-1])


def collect(results):
    """{(system, model, n): {'eval': [..], 'sample': [..]}}"""
    table = {}
    for res in results:
        if not res:
            continue
        for row in res["rows"]:
            key = (res["system"], row["model"], row["n"])
            t = table.setdefault(key, {"eval": [], "sample": [], "eval_first": [], "sample_first": []})
            t["eval"].append(row["eval_s"])
            t["sample"].append(row["sample_s"])
            t["eval_first"].append(row["eval_first_s"])
            t["sample_first"].append(row["sample_first_s"])
            for op in ("eval", "sample"):
                if f"{op}_soa_s" in row:
                    t.setdefault(f"{op}_soa", []).append(row[f"{op}_soa_s"])
    return table


def mpairs(n, secs):
    return n / np.median(secs) / 1e6


def fmt_rate(n, secs):
    rates = [n / s / 1e6 for s in secs]
    return f"{np.median(rates):.1f} ({min(rates):.1f}–{max(rates):.1f})"


def versions():
    v = {"python": platform.python_version()}
    try:
        import gonio

        v["gonio"] = gonio.__version__
        v["gonio kernels"] = gonio._core.simd_variant()
    except ImportError:
        pass
    try:
        import mitsuba

        v["mitsuba"] = mitsuba.__version__
    except Exception:
        pass
    try:
        import drjit

        v["drjit"] = drjit.__version__
    except Exception:
        pass
    return v


def cpu_name():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


# Bytes a gonio batch call moves per pair through its (N, 3) float32 interleaved API.
EVAL_BYTES = 24 + 12      # reads wi and wo, writes f
SAMPLE_BYTES = 24 + 36    # reads wo and u, writes wi, weight, pdf, lobe, eta
LOOP_N = 2**16            # pairs of the batch-vs-scalar-path comparison
OVERHEAD_N = 2**20        # pairs of the call-overhead measurement


def median_rows(results, key):
    """{(model, field): [values over runs]} from the workers' `key` lists."""
    out = {}
    for res in results:
        for row in (res or {}).get(key, []):
            for f, v in row.items():
                if f not in ("model", "n"):
                    out.setdefault((row["model"], f), []).append(v)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--out", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--skip-bsdf", action="store_true", help="only the renderer benchmark")
    ap.add_argument("--skip-render", action="store_true", help="only the BSDF benchmarks")
    ap.add_argument("--skip-fit", action="store_true", help="no fitting benchmark (an earlier section of it is kept)")
    render_bench.add_args(ap)
    args = ap.parse_args()
    if args.skip_bsdf:
        if not args.skip_render:
            lines = render_bench.measure(args.quick, args.render_runs or args.runs, args.resolution, args.ref_spp, args.scalar, glass_resolution=args.glass_resolution)
            render_bench.replace_section(Path(args.out), lines)
            print("\n".join(lines))
        return
    sizes = [2**10, 2**16, 2**20] if args.quick else [2**10, 2**16, 2**20, 2**24]
    runs = args.runs or (2 if args.quick else 5)
    systems = ["gonio", "llvm_ad_rgb", "scalar_rgb"]
    if not llvm_path():
        print("libLLVM 19 not found: Mitsuba's llvm_ad_rgb is skipped (apt-get install libllvm19)", file=sys.stderr)
        systems.remove("llvm_ad_rgb")

    results = []
    for r in range(runs):
        for system in systems:
            print(f"run {r + 1}/{runs}: {system} (2 threads)", file=sys.stderr)
            extra = {"overhead_n": OVERHEAD_N, "bandwidth": True} if system == "gonio" else {}
            results.append(worker(system, sizes if system != "scalar_rgb" else sizes[:1], 2, **extra))
    table = collect(results)
    peak = {}
    for res in results:
        if res:
            peak[res["system"]] = max(peak.get(res["system"], 0), res["peak_mib"])
    measured_file = next((res.get("measured_file") for res in results if res and res["system"] == "gonio"), None)

    # Thread scaling at 2^20 pairs; gonio's workers also time the batch path against the scalar path.
    scaling, loops = {}, {}
    for threads in (1, 2):
        for system in [s for s in systems if s != "scalar_rgb"]:
            print(f"scaling: {system} with {threads} thread(s)", file=sys.stderr)
            extra = {"scalar_loop_n": LOOP_N, "bandwidth": True} if system == "gonio" else {}
            res = worker(system, [2**20], threads, **extra)
            if res:
                for row in res["rows"]:
                    scaling[(system, row["model"], threads)] = row
                for row in res.get("scalar_loops", []):
                    loops[(row["model"], threads)] = row
                if "copy_gbs" in res:
                    scaling[("copy", threads)] = res["copy_gbs"]

    lines = [
        "# Benchmarks",
        "",
        f"Measured {dt.date.today().isoformat()} by `make bench` ({'--quick' if args.quick else 'full'} run, {runs} alternating runs per system).",
        f"Machine: {cpu_name()}, {os.cpu_count()} cores. Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()) + ".",
        "Throughput in million direction pairs per second: median (min–max) over runs; ratio = gonio / Mitsuba (> 1: gonio is faster).",
        "Mitsuba `scalar_rgb` is called once per pair from Python (its Python interface), measured on 2^10 pairs.",
        "gonio is timed through its public Python API (`BSDF.eval(wi, wo)`, `BSDF.sample(wo, u)` on (N, 3) float32 arrays): "
        "rows (C order, the `gonio` column) and structure of arrays (Fortran order in and out, no transposes: `gonio SoA`). "
        "Mitsuba's figures are structure of arrays (Dr.Jit's x, y, z arrays, made before the timed call).",
        (f"`measured`: the RGL material {Path(measured_file).name} from ../shared (the same file in both systems)." if measured_file
         else "`measured`: no RGL material found in ../shared/data/measured, so its rows are absent."),
        "`merl`: a MERL table tabulated from the `roughconductor` row's BSDF; gonio only (Mitsuba 3 has no MERL plugin).",
    ]
    if args.quick:
        lines.append("Quick run: 2^24 pairs are skipped (run `make bench` without `--quick` for them).")
    lines.append("")
    models = sorted({k[1] for k in table})
    for op in ("eval", "sample"):
        lines += [f"## {op}", "", "| model | pairs | gonio | gonio SoA | mitsuba llvm_ad_rgb | ratio | SoA ratio | mitsuba scalar_rgb | ratio |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for m in models:
            for n in sizes:
                g = table.get(("gonio", m, n))
                if not g:
                    continue
                soa = g.get(f"{op}_soa")
                cells = [m, f"2^{int(np.log2(n))}", fmt_rate(n, g[op]), fmt_rate(n, soa) if soa else "–"]
                for system in ("llvm_ad_rgb", "scalar_rgb"):
                    o = table.get((system, m, n))
                    if o:
                        cells += [fmt_rate(n, o[op]), f"{np.median(o[op]) / np.median(g[op]):.2f}×"]
                        if system == "llvm_ad_rgb":
                            cells.append(f"{np.median(o[op]) / np.median(soa):.2f}×" if soa else "–")
                    else:
                        cells += ["–", "–"] + (["–"] if system == "llvm_ad_rgb" else [])
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += targets(table, models, scaling)
    lines += bsdf_roofline(table, scaling)
    lines += explain_misses(table, scaling, loops, median_rows(results, "overhead"))
    lines += batch_vs_scalar(loops)
    lines += call_overhead(median_rows(results, "overhead"))
    lines += ["## First call (includes Mitsuba's JIT compilation), 2^10 pairs, eval", "", "| model | gonio ms | llvm_ad_rgb ms |", "|---|---|---|"]
    for m in models:
        g = table.get(("gonio", m, 2**10))
        o = table.get(("llvm_ad_rgb", m, 2**10))
        if g:
            lines.append(f"| {m} | {1e3 * np.median(g['eval_first']):.3f} | {1e3 * np.median(o['eval_first']):.1f} |" if o else f"| {m} | {1e3 * np.median(g['eval_first']):.3f} | – |")
    lines += ["", "## Thread scaling (2^20 pairs, Mpairs/s)", "", "| model | system | op | 1 thread | 2 threads | speed-up |", "|---|---|---|---|---|---|"]
    for m in models:
        for system in [s for s in systems if s != "scalar_rgb"]:
            a, b = scaling.get((system, m, 1)), scaling.get((system, m, 2))
            if a and b:
                for op in ("eval", "sample"):
                    k = f"{op}_s"
                    lines.append(f"| {m} | {system} | {op} | {2**20 / a[k] / 1e6:.1f} | {2**20 / b[k] / 1e6:.1f} | {a[k] / b[k]:.2f}× |")
    lines += kernel_variants(models)
    big = max(sizes)
    lines += ["", f"## Peak memory (whole worker process; largest batch 2^{int(np.log2(big))} pairs)", "",
              f"gonio's arrays for 2^{int(np.log2(big))} pairs: inputs wi, wo, u {3 * 12 * big / 2**20:.0f} MiB, eval output "
              f"{12 * big / 2**20:.0f} MiB, sample outputs {36 * big / 2**20:.0f} MiB.", "", "| system | peak RSS MiB |", "|---|---|"]
    for s, mib in peak.items():
        lines.append(f"| {s} | {mib:.0f} |")
    lines.append("")
    lines += CODE_NOTES
    if args.skip_render:
        # Keep an earlier renderer section.
        old = Path(args.out).read_text() if Path(args.out).exists() else ""
        if render_bench.HEADING in old:
            kept = old[old.index(render_bench.HEADING):]
            lines += kept.split(fit_bench.HEADING)[0].rstrip("\n").splitlines()   # the fit section comes next
    else:
        lines += render_bench.measure(args.quick, args.render_runs or args.runs, args.resolution, args.ref_spp, args.scalar, glass_resolution=args.glass_resolution)
    lines += [""] + fit_lines(args)
    tmp = Path(args.out + ".tmp")
    tmp.write_text("\n".join(lines))
    os.replace(tmp, args.out)
    print("\n".join(lines))


def fit_lines(args):
    """The fitting section (benchmarks/fit_bench.py), or the earlier one with --skip-fit."""
    if not args.skip_fit:
        return fit_bench.section(args.quick)
    old = Path(args.out).read_text() if Path(args.out).exists() else ""
    if fit_bench.HEADING not in old:
        return []
    rest = old[old.index(fit_bench.HEADING):].splitlines()
    end = next((i for i, l in enumerate(rest[1:], 1) if l.startswith("## ")), len(rest))
    return rest[:end]


def kernel_variants(models):
    """gonio at 2^20 pairs, 2 threads, with each instruction set the processor has (GONIO_SIMD caps it)."""
    import gonio

    best = gonio._core.simd_variant()
    caps = ["portable", "avx2", "avx512"][: {"portable": 1, "avx2+fma": 2, "avx512": 3}.get(best, 1)]
    rates = {}
    for cap in caps:
        print(f"kernel variant: gonio with GONIO_SIMD={cap}", file=sys.stderr)
        res = worker("gonio", [2**20], 2, simd=cap)
        for row in (res or {}).get("rows", []):
            for op in ("eval", "sample"):
                rates[(row["model"], op, cap)] = 2**20 / row[f"{op}_s"] / 1e6
    if not rates:
        return []
    lines = ["", "## Kernel variants (2^20 pairs, 2 threads, Mpairs/s)", "",
             "The same kernels compiled for each instruction set and picked at run time; `GONIO_SIMD` caps the choice. "
             "On this processor a vector square root or division costs about the same per lane at 256 and 512 bits, "
             "so kernels that wait on them gain less from AVX-512 than their other arithmetic would.", "",
             "| model | op | " + " | ".join(caps) + " |", "|---|---|" + "---|" * len(caps)]
    for m in models:
        for op in ("eval", "sample"):
            if (m, op, caps[0]) in rates:
                lines.append(f"| {m} | {op} | " + " | ".join(f"{rates.get((m, op, c), float('nan')):.1f}" for c in caps) + " |")
    return lines


# Issue #21's speed targets against Mitsuba llvm_ad_rgb (ratios gonio/Mitsuba from one run).
SPEED_GOAL_MODELS = ("roughconductor", "roughdielectric", "principled")
SPEED_GOAL, SPEED_STRETCH, SMALL_GOAL, ROOFLINE_GOAL = 1.0, 1.5, 1.0, 0.8


def targets(table, models, scaling):
    """Issue #21's targets judged from this run's medians: 2^10 ≥ 1× on every row; 2^16 and 2^20 ≥ 1.0× (stretch
    1.5×) for the microfacet models; diffuse at ≥ 80 % of the memory roofline at 2^20."""
    def verdict(r, goal):
        return f"{'met' if r >= goal else f'missed by {goal / r:.2f}×'} ({r:.2f}×)"

    lines = ["## Targets (issue #21) against Mitsuba llvm_ad_rgb", "",
             f"2^10: ≥ {SMALL_GOAL:g}× on every row; 2^16 and 2^20: ≥ {SPEED_GOAL:g}× (stretch {SPEED_STRETCH:g}×) for "
             + ", ".join(SPEED_GOAL_MODELS) + "; diffuse: ≥ " + f"{ROOFLINE_GOAL:.0%} of the memory roofline at 2^20.", "",
             "| model | op | 2^10 | 2^16 | 2^20 |", "|---|---|---|---|---|"]
    for m in [m for m in models if any(k[0] == "llvm_ad_rgb" and k[1] == m for k in table)]:
        for op in ("eval", "sample"):
            cells = []
            for n in (2**10, 2**16, 2**20):
                g, o = table.get(("gonio", m, n)), table.get(("llvm_ad_rgb", m, n))
                if not (g and o):
                    cells.append("–")
                    continue
                r = np.median(o[op]) / np.median(g[op])
                if n == 2**10:
                    cells.append(verdict(r, SMALL_GOAL))
                elif m in SPEED_GOAL_MODELS:
                    cells.append(verdict(r, SPEED_GOAL) + (" stretch met" if r >= SPEED_STRETCH else ""))
                else:
                    cells.append(f"{r:.2f}× (no target)")
            lines.append(f"| {m} | {op} | " + " | ".join(cells) + " |")
    bw = scaling.get(("copy", 2))
    g = table.get(("gonio", "diffuse", 2**20))
    if bw and g:
        lines.append("")
        for op, nb in (("eval", EVAL_BYTES), ("sample", SAMPLE_BYTES)):
            frac = 2**20 / np.median(g[op]) / (bw * 1e9 / nb)
            lines.append(f"- diffuse {op}, memory roofline: {frac:.0%} of {bw:.1f} GB/s / {nb} B per pair — "
                         + ("met" if frac >= ROOFLINE_GOAL else f"missed by {ROOFLINE_GOAL / frac:.2f}×") + ".")
    return lines + [""]


def bsdf_roofline(table, scaling):
    """gonio at 2^20 pairs against the memory roofline its (N, 3) API imposes."""
    bw = {t: scaling.get(("copy", t)) for t in (1, 2)}
    if not bw[2]:
        return []
    lines = ["## Memory roofline (gonio, 2^20 pairs, 2 threads)", "",
             f"Copy bandwidth measured in this run (read + write bytes, 256 MiB buffer): {bw[2]:.1f} GB/s with 2 threads"
             + (f", {bw[1]:.1f} GB/s with 1." if bw[1] else "."),
             f"gonio's interleaved (N, 3) float32 API moves {EVAL_BYTES} B per pair for eval (24 read, 12 written) and "
             f"{SAMPLE_BYTES} B for sample (24 read, 36 written), so memory bounds eval at bandwidth / {EVAL_BYTES} B and "
             f"sample at bandwidth / {SAMPLE_BYTES} B (outputs of 1 MiB or more reuse already-mapped buffers from gonio's cache).", "",
             "| model | op | gonio Mpairs/s | roofline Mpairs/s | fraction of roofline |", "|---|---|---|---|---|"]
    for (system, m, n), t in sorted(table.items()):
        if system != "gonio" or n != 2**20:
            continue
        for op, nb in (("eval", EVAL_BYTES), ("sample", SAMPLE_BYTES)):
            rate = n / np.median(t[op]) / 1e6
            roof = bw[2] * 1e9 / nb / 1e6
            lines.append(f"| {m} | {op} | {rate:.1f} | {roof:.0f} | {rate / roof:.0%} |")
    lines += ["", "A row near 100% is bound by memory traffic through this API. The bandwidth is that of a 256 MiB copy, out of cache; a 2^20 batch (36–60 MiB) can stay in this machine's large L3, so a row can exceed 100% (the 2^24 rows, 16× larger, cannot).", ""]
    return lines


def explain_misses(table, scaling, loops, overhead):
    """Why each missed 2^20 target (issue #21: ≥ 1.0× Mitsuba) is missed, from this run's own measurements."""
    bw = scaling.get(("copy", 2))
    out = []
    for (system, m, n), t in sorted(table.items()):
        o = table.get(("llvm_ad_rgb", m, n))
        if system != "gonio" or n != 2**20 or not o or m not in SPEED_GOAL_MODELS:
            continue
        for op, nb in (("eval", EVAL_BYTES), ("sample", SAMPLE_BYTES)):
            r = np.median(o[op]) / np.median(t[op])
            if r >= SPEED_GOAL:
                continue
            rate = n / np.median(t[op]) / 1e6
            why = []
            if bw:
                frac = rate / (bw * 1e9 / nb / 1e6)
                why.append(f"at {frac:.0%} of the memory roofline" + (" (bound by memory traffic)" if frac > 0.6 else " (compute-bound)"))
            kern = np.median(overhead.get((m, f"{op}_kernel_s"), [np.nan]))
            pub = np.median(overhead.get((m, f"{op}_public_s"), [np.nan]))
            if np.isfinite(kern) and np.isfinite(pub):
                why.append(f"{kern / pub:.0%} of the call in the kernel")
            lp = loops.get((m, 1))
            if lp:
                why.append(f"batch {lp[f'batch_{op}_s'] / lp[f'scalar_{op}_s']:.2f}× the scalar path's time per pair")
            out.append(f"- {m} {op}: missed by {SPEED_GOAL / r:.2f}× (gonio at {r:.2f}× Mitsuba's throughput; goal {SPEED_GOAL:g}×); " + ", ".join(why) + ".")
    if not out:
        return []
    return ["## Missed 2^20 targets: by how much, and what this run's profile shows", ""] + out + ["", *PROFILE_NOTES, ""]


# What `perf record` on the batch kernels showed (2026-12-13, on the AVX-512 Xeon, one thread, 2^20 pairs);
# the run above measures throughput only, these lines say where the time went there.
PROFILE_NOTES = [
    "What the profile showed on the AVX-512 machine (Intel Xeon, 2026-12-13; `perf record`, one thread, 2^20 pairs; "
    "see BENCHMARKS.md's dated sections for the AVX2 machine's):",
    "- Compute-bound rows wait on vector square roots and divisions: on this processor they cost the same per lane "
    "at 256 and 512 bits (see the kernel-variant table: AVX-512 gains less over AVX2 on the kernels that wait on them). The GGX kernels were "
    "rewritten to need fewer (roughconductor eval: 3 square roots + 1 division for D·G/(4 cos cos), against 3 + 6 "
    "term by term); the conductor Fresnel term, 6 square roots and 3 divisions for three channels, is now the largest "
    "part of roughconductor. Mitsuba's JIT compiles the same formulas to 16-lane AVX-512 code.",
    "- The arithmetic floor (`cargo run --release --example divider_throughput`): one 16-lane `vdivps` costs "
    "3.1 ns and one `vsqrtps` 3.6 ns of throughput on one core, against 0.16 ns for a multiply. gonio's AVX-512 "
    "kernels (counted in the disassembly) need per 16 lanes: roughconductor eval 9 square roots + 4 divisions, "
    "45 ns, so at most 355 M pairs/s per core or 710 with both, below the 2× target (770–810 in today's three runs) even "
    "if all other work were free; roughconductor sample 14 + 12 (90 ns: at most 355 M/s on two cores against a "
    "target of 375–390); roughdielectric eval 4 + 4 (27 ns: 1190 M/s at most, target 1010–1200); principled eval "
    "4 + 8 (39 ns: 810 M/s at most, target 790–800). Mitsuba's kernels (counted in their LLVM IR) need more "
    "of them (roughconductor eval 14 divisions + 10 square roots), use the same exact instructions, and run at "
    "their divider floor.",
    "- Approximate reciprocals (`vrcp14ps`/`vrsqrt14ps` with a Newton step, about 1 ulp) would fit the batch "
    "path's tolerance against the scalar path (2e-4 relative, `tests/batch_kernels.rs`), but stable Rust's exact "
    "`/` and `sqrt` never compile to them, and `llvm-mca` puts the eval kernels at their port limit (about 2 "
    "vector instructions per cycle at 512 bits) rather than their divider limit, so trading each division for "
    "four or five instructions gains little there.",
    "- The sample kernels are the exception: at 2^10 pairs (all in L1) roughconductor sample takes about 590 "
    "cycles per 16 lanes against a divider floor of about 300 (14 square roots + 12 divisions) and a port floor "
    "of about 220 (440 instructions). Where the rest goes is not known: this machine has no hardware counters, "
    "`perf` samples spread over the instructions that consume square roots and divisions, and the obvious "
    "latency fixes did not help (2026-12-13): two 16-lane groups interleaved in one loop body (28 + 24 per "
    "iteration) ran at the same speed (73 and 74 million pairs per second on one thread), the loop split in two "
    "stages ran 2× slower, and LANES = 128 was 10–15% slower on every kernel; a vector width of 32 (crate-wide, "
    "an earlier session) was −16% to +25% depending on the kernel.",
    "- The (N, 3) rows are transposed to and from lanes with permutes (AVX-512 `vpermt2ps`): about 10% of a "
    "roughconductor call, most of it waiting for input lines (prefetched 4 chunks ahead).",
    "- diffuse reads 24 B and writes 12 B per pair; Mitsuba's kernel reads only the two z components, "
    "so it moves 20 B or less.",
    "- measured: gathers from the warp and RGB tables (about 50 per eval, 150 per sample).",
]


CODE_NOTES = [
    "## Notes from the code (measured once when the code was written, not by this run; machine not recorded)",
    "",
    "Figures that explain a design choice in the source; a comment there points here.",
    "",
    "- `batch.rs`, the store fence after streaming stores: waiting for the task's ordinary stores to drain as "
    "well cost 10–20% of a 2^20-pair diffuse eval call, so the fence runs only after streaming stores.",
    "- `batch.rs`, prefetching four chunks ahead (roughconductor eval, 2^20 pairs, one thread): outputs kept "
    "in cache gave +17%, inputs +11%, prefetching the output lines for ownership +6%.",
    "- `python/gonio/_bsdf.py`, `BSDF.eval`'s fast path: the general path's input checks cost 5× the kernel "
    "at 2^10 pairs, so (N, 3) float32 arrays in C or Fortran order skip them.",
    "- `bsdf/chunk_constants.rs`: remaking a model's chunk constants (microfacet and Fresnel constants, lobe "
    "weights) for every 64-pair chunk cost 7–10% of a call (scalar divisions, copies through memcpy or stalled "
    "on store forwarding); they are made once at load.",
    "",
]


def batch_vs_scalar(loops):
    """Each model's batch kernel against its own scalar path pair by pair (both timed in Rust)."""
    if not loops:
        return []
    lines = ["## Batch path vs the model's own scalar path", "",
             f"{LOOP_N} pairs; time per pair of `batch::eval`/`batch::sample` over its time through the scalar",
             "`eval`/`sample` called pair by pair (`BSDF._core._eval_scalar_loop`, Rust-side timing, no Python overhead).",
             "Target: the batch path never slower than 1.5× the scalar path (ratio ≤ 1.5×; < 1: the batch path is faster).", "",
             "| model | op | threads | batch ns/pair | scalar ns/pair | ratio | ≤ 1.5× |", "|---|---|---|---|---|---|---|"]
    for (m, threads), r in sorted(loops.items()):
        for op in ("eval", "sample"):
            b, s = r[f"batch_{op}_s"] / r["n"] * 1e9, r[f"scalar_{op}_s"] / r["n"] * 1e9
            ratio = b / s
            lines.append(f"| {m} | {op} | {threads} | {b:.1f} | {s:.1f} | {ratio:.2f}× | {'met' if ratio <= 1.5 else f'missed by {ratio / 1.5:.2f}×'} |")
    lines += ["", "With 2 threads the batch path also runs in parallel; the 1-thread rows compare like with like.", ""]
    return lines


def call_overhead(rows):
    """How much of a 2^20-pair call is spent outside the batch kernel."""
    if not rows:
        return []
    lines = ["## Python call overhead (2^20 pairs, 2 threads)", "",
             "public: `BSDF.eval`/`BSDF.sample` (Python wrapper + binding + kernel); binding: the `_core` method alone;",
             "kernel: `batch::eval`/`batch::sample` timed inside Rust. Outputs of 1 MiB or more reuse buffers from gonio's cache (already",
             "mapped; smaller ones are allocated uninitialized). Medians over runs, ms.", "",
             "| model | op | public ms | binding ms | kernel ms | outside the kernel |", "|---|---|---|---|---|---|"]
    for m in sorted({k[0] for k in rows}):
        for op in ("eval", "sample"):
            pub, call, kern = (np.median(rows.get((m, f"{op}_{k}_s"), [np.nan])) for k in ("public", "call", "kernel"))
            lines.append(f"| {m} | {op} | {1e3 * pub:.2f} | {1e3 * call:.2f} | {1e3 * kern:.2f} | {1 - kern / pub:.1%} |")
    lines.append("")
    return lines


if __name__ == "__main__":
    main()
