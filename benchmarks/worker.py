"""One benchmark worker process: measures one system at one thread count and
prints JSON. `run.py` alternates workers of gonio and Mitsuba 3 so both see
the same machine state; each worker reports its own peak memory."""

from __future__ import annotations

import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# Model dictionaries, identical for both systems (same dict, same BSDF).
MODELS = {
    "diffuse": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.2, 0.5, 0.8]}},
    "roughconductor": {"type": "roughconductor", "distribution": "ggx", "alpha_u": 0.1, "alpha_v": 0.3, "material": "Au"},
    "roughdielectric": {"type": "roughdielectric", "distribution": "ggx", "alpha": 0.2, "int_ior": "bk7", "ext_ior": "air"},
    "principled": {"type": "principled", "base_color": {"type": "rgb", "value": [0.8, 0.3, 0.2]}, "roughness": 0.4, "metallic": 0.3, "spec_trans": 0.2},
}
# An RGL measured material from ../shared (not part of the project); the row is skipped where it is absent.
MEASURED_FILE = Path(__file__).resolve().parents[2] / "shared" / "data" / "measured" / "cg_sunflower_rgb.bsdf"
if MEASURED_FILE.is_file():
    MODELS["measured"] = {"type": "measured", "filename": str(MEASURED_FILE)}
# A MERL table of the gold roughconductor above (gonio only: Mitsuba 3 has no MERL plugin),
# tabulated by the gonio worker on first use.
MERL_FILE = Path(tempfile.gettempdir()) / "gonio-bench-roughconductor-au.binary"
MODELS["merl"] = {"type": "merl", "filename": str(MERL_FILE)}


def directions(n: int, seed: int):
    rng = np.random.default_rng(seed)
    def hemi(k):
        w = rng.normal(size=(k, 3)).astype(np.float32)
        w[:, 2] = np.abs(w[:, 2])
        return w / np.linalg.norm(w, axis=1, keepdims=True)
    return hemi(n), hemi(n), rng.random((n, 3), dtype=np.float32)


def timed(fn, min_time=0.2, max_reps=50):
    """Median seconds of fn() over repetitions lasting about min_time, and the first call."""
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    times = []
    start = time.perf_counter()
    while len(times) < 3 or (time.perf_counter() - start < min_time and len(times) < max_reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), first


def kernel_split(call, reps=7):
    """Median wall seconds of `call()` and of the kernel time it reports (Rust-side)."""
    call()
    wall, kern = [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        k = call()
        wall.append(time.perf_counter() - t0)
        kern.append(k)
    return float(np.median(wall)), float(np.median(kern))


def bench_gonio(models, sizes, scalar_loop_n=None, overhead_n=None):
    """Batch throughput through the public API; with `scalar_loop_n`, the
    batch kernel against the model's own scalar path pair by pair (both timed
    inside Rust); with `overhead_n`, the time of a call spent outside the kernel."""
    import gonio

    names = {m["name"] for m in gonio.models()}
    if "merl" in models and not MERL_FILE.is_file():
        gonio.measured.write_merl(gonio.load(MODELS["roughconductor"]), MERL_FILE)
    out, loops, overhead = [], [], []
    for name, d in models.items():
        if d["type"] not in names:
            continue
        b = gonio.load(d)
        for n in sizes:
            wi, wo, u = directions(n, n)
            t_eval, first_eval = timed(lambda: b.eval(wi, wo))
            t_sample, first_sample = timed(lambda: b.sample(wo, u))
            # Structure of arrays, as Mitsuba's Dr.Jit arrays: (N, 3) in Fortran order
            # (three columns) in, and then out, with no transpose on either side.
            wi_f, wo_f, u_f = np.asfortranarray(wi), np.asfortranarray(wo), np.asfortranarray(u)
            t_eval_soa, _ = timed(lambda: b.eval(wi_f, wo_f))
            t_sample_soa, _ = timed(lambda: b.sample(wo_f, u_f))
            out.append({"model": name, "n": n, "eval_s": t_eval, "sample_s": t_sample, "eval_first_s": first_eval, "sample_first_s": first_sample,
                        "eval_soa_s": t_eval_soa, "sample_soa_s": t_sample_soa})
        if scalar_loop_n:
            n = scalar_loop_n
            wi, wo, u = directions(n, 1)
            _, be = kernel_split(lambda: b._core._eval_timed(wi, wo)[1])
            _, se = kernel_split(lambda: b._core._eval_scalar_loop(wi, wo)[1], reps=3)
            _, bs = kernel_split(lambda: b._core._sample_timed(wo, u)[1])
            _, ss = kernel_split(lambda: b._core._sample_scalar_loop(wo, u)[3], reps=3)
            loops.append({"model": name, "n": n, "batch_eval_s": be, "scalar_eval_s": se, "batch_sample_s": bs, "scalar_sample_s": ss})
        if overhead_n:
            n = overhead_n
            wi, wo, u = directions(n, 2)
            rows = {}
            # Public and binding calls alternate so that both see the same machine state.
            for op, public, core in (("eval", lambda: b.eval(wi, wo), lambda: b._core._eval_timed(wi, wo)[1]),
                                     ("sample", lambda: b.sample(wo, u), lambda: b._core._sample_timed(wo, u)[1])):
                public(), core()
                pub, call, kern = [], [], []
                for _ in range(7):
                    t0 = time.perf_counter()
                    public()
                    pub.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    kern.append(core())
                    call.append(time.perf_counter() - t0)
                rows.update({f"{op}_public_s": float(np.median(pub)), f"{op}_call_s": float(np.median(call)), f"{op}_kernel_s": float(np.median(kern))})
            overhead.append({"model": name, "n": n, **rows})
    return out, loops, overhead


def bench_mitsuba(models, sizes, variant):
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(variant)
    if os.environ.get("GONIO_BENCH_THREADS"):
        dr.set_thread_count(int(os.environ["GONIO_BENCH_THREADS"]))
    out = []
    ctx = mi.BSDFContext()
    for name, d in models.items():
        try:
            b = mi.load_dict(d)
        except Exception as e:  # a model Mitsuba lacks
            print(f"mitsuba: {name}: {e}", file=sys.stderr)
            continue
        for n in sizes:
            wi, wo, u = directions(n, n)
            if variant.startswith("scalar"):
                # One call per pair from Python: the way scalar_rgb is used from Python.
                k = min(n, 2048)
                si = mi.SurfaceInteraction3f()
                si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
                pairs = [(mi.Vector3f(*map(float, wo[i])), mi.Vector3f(*map(float, wi[i])), float(u[i, 0]), mi.Point2f(float(u[i, 1]), float(u[i, 2]))) for i in range(k)]
                def ev():
                    for a, c, _, _ in pairs:
                        si.wi = a
                        b.eval(ctx, si, c)
                def sa():
                    for a, _, s1, s2 in pairs:
                        si.wi = a
                        b.sample(ctx, si, s1, s2)
                te, fe = timed(ev)
                ts, fs = timed(sa)
                scale = n / k
                out.append({"model": name, "n": n, "eval_s": te * scale, "sample_s": ts * scale, "eval_first_s": fe * scale, "sample_first_s": fs * scale, "extrapolated_from": k})
                continue
            si = dr.zeros(mi.SurfaceInteraction3f, n)
            si.wi = mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2])
            si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
            v = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
            s1 = mi.Float(u[:, 0])
            s2 = mi.Point2f(u[:, 1], u[:, 2])
            dr.eval(si, v, s1, s2)
            dr.sync_thread()
            def ev():
                r = b.eval(ctx, si, v)
                dr.eval(r)
                dr.sync_thread()
            def sa():
                bs, w = b.sample(ctx, si, s1, s2)
                dr.eval(bs, w)
                dr.sync_thread()
            te, fe = timed(ev)
            ts, fs = timed(sa)
            out.append({"model": name, "n": n, "eval_s": te, "sample_s": ts, "eval_first_s": fe, "sample_first_s": fs})
    return out


def main():
    cfg = json.loads(sys.argv[1])
    system, sizes = cfg["system"], cfg["sizes"]
    models = {k: v for k, v in MODELS.items() if k in cfg.get("models", MODELS)}
    extra = {}
    if system == "gonio":
        rows, loops, overhead = bench_gonio(models, sizes, cfg.get("scalar_loop_n"), cfg.get("overhead_n"))
        extra = {"scalar_loops": loops, "overhead": overhead}
        # Before the bandwidth test's buffers, which would dominate the peak.
        extra["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        if cfg.get("bandwidth"):
            from gonio import _core

            threads = int(os.environ.get("GONIO_BENCH_THREADS", "2"))
            extra["copy_gbs"] = _core._copy_bandwidth(256, threads, 5)
    else:
        rows = bench_mitsuba(models, sizes, system)
    peak_mib = extra.pop("peak_mib", None) or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"system": system, "threads": os.environ.get("GONIO_BENCH_THREADS"), "rows": rows, "peak_mib": peak_mib,
                      "measured_file": str(MEASURED_FILE) if "measured" in MODELS else None, **extra}))


if __name__ == "__main__":
    main()
