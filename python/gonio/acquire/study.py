"""The study: what a measurement costs and what it buys.

For each ground truth and each setup, a series of campaigns of growing size;
each row records the number of readings, the instrument time (the cost model
of `instrument` and `image_based`) and the dense error of the measured BSDF
against the truth (`gonio.metric`, with its standard error). Ground truths: roughconductor
smooth and rough, principled, and the RGL files of ../shared/data/measured
when that folder exists. Every campaign draws from its own pinned seed.

    rows = gonio.acquire.study.run(progress=True)
    print(gonio.acquire.study.table(rows))
"""

from __future__ import annotations

import math
import os
import zlib
from pathlib import Path

#: analytic ground truths (Mitsuba dictionaries)
GROUND_TRUTHS = {
    "roughconductor smooth (GGX α 0.05, Au)": {"type": "roughconductor", "distribution": "ggx", "alpha": 0.05, "material": "Au"},
    "roughconductor rough (GGX α 0.4, Cu)": {"type": "roughconductor", "distribution": "ggx", "alpha": 0.4, "material": "Cu"},
    "principled (red, roughness 0.3)": {"type": "principled", "base_color": [0.7, 0.15, 0.1], "roughness": 0.3,
                                        "specular": 0.5},
}

#: the instrument of the study: a careful but real one
INSTRUMENT = dict(detector_aperture=math.radians(0.5), source_divergence=math.radians(0.25),
                  positioning_error=math.radians(0.05), optics_samples=16, exposure=0.01)

#: campaign sizes per setup: isotropic/adaptive grid n (n × n × n/2), full4d resolution, image-based light count
SIZES = {"gonio isotropic": (6, 10, 16, 24), "gonio adaptive": (6, 10, 16, 24), "gonio full4d": (4, 6, 8),
         "sphere": (8, 24, 48), "cylinders": (8, 24, 48)}


def shared_truths(folder=None) -> dict:
    """The RGL files of `folder` (default: the project's ../shared/data/measured); empty when absent."""
    root = Path(folder) if folder else Path(__file__).resolve().parents[3].parent / "shared" / "data" / "measured"
    if not root.is_dir():
        return {}
    return {p.name: os.fspath(p) for p in sorted(root.glob("*.bsdf"))}


def campaign(truth, setup: str, size: int, seed: int, rig=None):
    """One campaign of the study (a `Measurement`)."""
    from . import acquire

    if setup in ("sphere", "cylinders"):     # the camera keeps its own exposure (Sensor.camera_defaults)
        return acquire(truth, setup=setup, schedule=None, lights=int(size), seed=seed, **(rig or {}))
    kind = setup.split()[1]
    if kind == "full4d":
        return acquire(truth, schedule="full4d", output="tabulated", schedule_options={"n": int(size)}, seed=seed,
                       **INSTRUMENT)
    opts = dict(n_theta_h=int(size), n_theta_d=int(size), n_phi_d=max(2, int(size) // 2))
    return acquire(truth, schedule=kind, schedule_options=opts, seed=seed, **INSTRUMENT)


def run(truths: dict | None = None, setups=None, sizes: dict | None = None, seed: int = 0, pairs: int = 60_000,
        rig: dict | None = None, progress: bool = False, shared=None, on_row=None) -> list[dict]:
    """Rows {truth, setup, size, readings, time_s, error, se, coverage} for every truth × setup × size.
    Default truths: GROUND_TRUTHS and the RGL files of `shared_truths(shared)`. on_row(row) is called
    as each campaign ends (e.g. to save partial results)."""
    from ..metric import validation_set
    from . import _as_bsdf

    if truths is None:
        truths = dict(GROUND_TRUTHS)
        truths.update(shared_truths(shared))
    sizes = dict(SIZES if sizes is None else sizes)
    setups = list(setups or sizes)
    jobs = [(t, s, n) for t in truths for s in setups for n in sizes[s]]
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(jobs), desc="acquisition study", unit="campaign")
    rows, sets = [], {}
    for tname, setup, n in jobs:
        truth = _as_bsdf(truths[tname])
        if tname not in sets:    # one validation set per truth: every campaign is scored on the same pairs
            sets[tname] = validation_set(truth, n=pairs)
        # each campaign's seed depends on what it is, not on its place in the list: any subset reproduces it
        m = campaign(truth, setup, n, seed=seed + zlib.crc32(f"{tname}|{setup}|{n}".encode()), rig=rig)
        e, se = sets[tname].error(m.bsdf)
        rows.append({"truth": tname, "setup": setup, "size": n, "readings": int(m.info["readings"]), "time_s": m.time,
                     "error": e, "se": se,
                     "coverage": None if m.coverage is None else m.coverage.measured_measure})
        if on_row is not None:
            on_row(rows[-1])
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows


def table(rows) -> str:
    """A Markdown table of the study's rows."""
    from .result import fmt_time

    lines = ["| ground truth | setup | size | readings | instrument time | dense error | ± | coverage (4D measure) |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        cov = "" if r["coverage"] is None else f"{r['coverage']:.1%}"
        lines.append(f"| {r['truth']} | {r['setup']} | {r['size']} | {r['readings']:,} | {fmt_time(r['time_s'])} | "
                     f"{r['error']:.4g} | {r['se']:.1g} | {cov} |")
    return "\n".join(lines)


def plot(rows, out=None, size=(1100, 420)):
    """Error against readings and against instrument time, one panel pair per ground truth."""
    from .. import _plotbase as pb

    plt = pb.mpl()

    truths = list(dict.fromkeys(r["truth"] for r in rows))
    setups = list(dict.fromkeys(r["setup"] for r in rows))
    fig, axes = plt.subplots(2, len(truths), figsize=(size[0] / 100, size[1] / 100), squeeze=False, dpi=100)
    for j, t in enumerate(truths):
        for s in setups:
            rs = [r for r in rows if r["truth"] == t and r["setup"] == s]
            if not rs:
                continue
            x = [r["readings"] for r in rs]
            h = [r["time_s"] / 3600 for r in rs]
            y = [r["error"] for r in rs]
            e = [r["se"] for r in rs]
            axes[0, j].errorbar(x, y, yerr=e, marker="o", ms=3, label=s)
            axes[1, j].errorbar(h, y, yerr=e, marker="o", ms=3, label=s)
        axes[0, j].set_title(t, fontsize=8)
        for i, lab in enumerate(("readings", "instrument time (h)")):
            ax = axes[i, j]
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(lab, fontsize=8)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_ylabel("dense error", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    if out:
        pb.save(fig, out)
    return fig


def main(argv=None) -> int:
    """`python -m gonio.acquire.study OUT_DIR`: run the study, write study.md, study.json and study.png
    (rows also go to study.partial.jsonl as they come, removed at the end)."""
    import argparse
    import json

    from .._atomic import write_text

    ap = argparse.ArgumentParser(prog="python -m gonio.acquire.study")
    ap.add_argument("out", help="folder for study.md, study.json, study.png")
    ap.add_argument("--resolution", type=int, default=64, help="image width of the image-based setups")
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--shared", help="folder of RGL .bsdf ground truths (default: ../shared/data/measured)")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    partial = os.path.join(a.out, "study.partial.jsonl")
    with open(partial, "w") as fh:
        def save(row):
            fh.write(json.dumps(row) + "\n")
            fh.flush()
        rows = run(rig={"resolution": a.resolution, "spp": a.spp}, seed=a.seed, progress=True, shared=a.shared,
                   on_row=save)
    os.unlink(partial)
    write_text(os.path.join(a.out, "study.json"), json.dumps(rows, indent=1))
    write_text(os.path.join(a.out, "study.md"), table(rows) + "\n")
    plot(rows, out=os.path.join(a.out, "study.png"), size=(1800, 700))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
