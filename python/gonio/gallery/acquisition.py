"""The gallery's measurement page (`gonio demo`): the instrument, coverage maps,
error curves and measure → fit, every caption's figures measured while drawn."""

from __future__ import annotations

import html
import math

import numpy as np

E = html.escape

#: per gallery quality: study sizes per setup, image resolution, dense-metric pairs
_PLAN = {
    "draft": dict(sizes={"gonio isotropic": (6, 12), "gonio adaptive": (6, 12), "sphere": (8,)},
                  resolution=48, spp=2, pairs=60_000, truths=1, lights=6, fit_rows=2),
    "default": dict(sizes={"gonio isotropic": (6, 10, 16), "gonio adaptive": (6, 10, 16), "gonio full4d": (4, 6),
                           "sphere": (8, 24), "cylinders": (8, 24)}, resolution=64, spp=4, pairs=60_000, truths=2,
                    lights=12, fit_rows=4),
    "high": dict(sizes=None, resolution=128, spp=8, pairs=100_000, truths=3, lights=24, fit_rows=4),
}


def page(g):
    from .. import _plotbase as pb
    from ..geometry import half_diff
    from ..acquire import acquire, study
    from ..acquire import schedule as schedule_mod
    from ..acquire.result import fmt_time

    p = g.page("acquisition", "Measuring a BRDF: the virtual gonio-reflectometer",
               "A gonio-reflectometer moves a light arm and a detector arm over the hemisphere (Stanford, UTIA, Bonn, "
               "EPFL's pgII); image-based setups photograph a sphere (Matusik et al. 2003) or cylinders (Ngan et al. 2005) "
               "coated with the material, each pixel a reading. gonio simulates them: finite optics, positioning error, "
               "shot and read noise, bracketed exposures, and a clock, so that a campaign's cost and its error are known "
               "before the instrument is booked.")
    plan = _PLAN.get(g.quality, _PLAN["default"])
    rig = {"resolution": plan["resolution"], "spp": plan["spp"]}
    truth_d = {"type": "roughconductor", "distribution": "ggx", "alpha": 0.1, "material": "Au"}

    def instrument_fig():
        plt = pb.mpl()
        a = acquire(truth_d, schedule="adaptive", schedule_options=dict(n_theta_h=16, n_theta_d=16, n_phi_d=8), seed=1)
        # the uniform grid gets at least as many readings as the adaptive one with its pilot scan
        nh = next(n for n in range(16, 64) if len(schedule_mod.isotropic(n, 16, 8)) >= a.info["readings"])
        u = acquire(truth_d, schedule="isotropic", schedule_options=dict(n_theta_h=nh, n_theta_d=16, n_phi_d=8), seed=1)
        w, h = g.size(1000, 360)
        fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(w / 100, h / 100), dpi=100)
        t = np.linspace(0, np.pi, 200)
        ax0.plot(np.cos(t), np.sin(t), color="#bbb", lw=1)
        ax0.plot([-1.1, 1.1], [0, 0], color="k", lw=2)
        for ang, col, lab, half in ((-35, "#d62728", "light arm (source, divergence 2°·10)", 20),
                                    (50, "#1f77b4", "detector arm (aperture 3°·10)", 30)):
            r = math.radians(90 - ang)
            x, y = math.cos(r), math.sin(r)
            ax0.plot([0, x], [0, y], color=col, lw=1.5, label=lab)
            for s in (-1, 1):
                rr = r + s * math.radians(half) / 2
                ax0.plot([0, 0.95 * math.cos(rr)], [0, 0.95 * math.sin(rr)], color=col, lw=0.6, ls="--")
            ax0.plot(x, y, "o", color=col, ms=8)
        ax0.set_aspect("equal")
        ax0.set_xlim(-1.2, 1.2)
        ax0.set_ylim(-0.1, 1.15)
        ax0.axis("off")
        ax0.legend(fontsize=7, loc="upper center", frameon=False)
        ax0.set_title("the instrument, in the plane of incidence (cones exaggerated)", fontsize=8)
        for s_, lab, mk in ((u, "uniform (MERL spacing)", "o"), (a, "adaptive (NDF from a retro-reflection scan)", "x")):
            th_h, _, th_d, _ = half_diff(s_.samples.wi, s_.samples.wo)
            ax1.plot(np.degrees(th_h), np.degrees(th_d), mk, ms=2.5, alpha=0.5, label=lab)
        ax1.set_xlabel("θh (°)", fontsize=8)
        ax1.set_ylabel("θd (°)", fontsize=8)
        ax1.tick_params(labelsize=7)
        ax1.legend(fontsize=7, loc="upper right")
        ax1.set_title("where the arms go: schedule nodes in (θh, θd)", fontsize=8)
        fig.tight_layout()
        import gonio

        tb = gonio.load(truth_d)
        eu, su = u.error(tb, pairs=plan["pairs"])
        ea, sa = a.error(tb, pairs=plan["pairs"])
        cap = (f"Left: the two arms and their cones. Right: a uniform schedule of {u.info['readings']:,} readings and an "
               f"NDF-driven one of {a.info['readings']:,} (its {len(a.info['pilot'])}-reading pilot scan included) for "
               f"gold, GGX α = 0.1; instrument time {fmt_time(u.time)} and {fmt_time(a.time)}. Dense error against the "
               f"truth: uniform {eu:.4f} ± {su:.1g}, adaptive {ea:.4f} ± {sa:.1g}, {eu / max(ea, 1e-12):.1f}× lower with "
               f"no more readings.")
        return fig, cap

    def coverage_fig():
        plt = pb.mpl()
        from matplotlib.colors import LogNorm

        runs = [("gonio, isotropic grid", lambda: acquire(truth_d, schedule="isotropic", seed=2,
                                                           schedule_options=dict(n_theta_h=16, n_theta_d=16, n_phi_d=8))),
                ("gonio, in-plane scan", lambda: acquire(truth_d, schedule="inplane", seed=2)),
                ("sphere (Matusik)", lambda: acquire(truth_d, setup="sphere", schedule=None, lights=plan["lights"], seed=2,
                                                     **rig)),
                ("cylinders (Ngan)", lambda: acquire(truth_d, setup="cylinders", schedule=None, lights=plan["lights"],
                                                     seed=2, **rig))]
        w, h = g.size(1100, 330)
        fig, axes = plt.subplots(1, len(runs), figsize=(w / 100, h / 100), dpi=100)
        rows = []
        for ax, (name, fn) in zip(axes, runs):
            m = fn()
            mp = np.ma.masked_less_equal(m.coverage.map_theta, 0)    # (θh, θd) cells without a reading: grey
            th = (np.arange(90) / 90) ** 2 * 90
            ax.set_facecolor("#d9d9d9")
            im = ax.pcolormesh(np.arange(91) * 1.0, th.tolist() + [90.0], mp, cmap="viridis", shading="flat",
                               norm=LogNorm(vmin=1 / 180, vmax=1))
            ax.set_title(f"{name}\n{m.coverage.measured:.1%} of bins, {m.coverage.holes:.0%} holes", fontsize=7)
            ax.set_xlabel("θd (°)", fontsize=7)
            ax.tick_params(labelsize=6)
            rows.append((name, m))
        axes[0].set_ylabel("θh (°)", fontsize=7)
        fig.tight_layout()
        cb = fig.colorbar(im, ax=list(axes), fraction=0.02, pad=0.01)
        cb.ax.tick_params(labelsize=6)
        cap = ("Coverage of MERL's (θh, θd) domain: the fraction of the φd bins holding readings, on a log scale "
               "(yellow: all 180, dark: one; grey: none, a hole). " + "; ".join(
                   f"{E(n)}: {len(m.samples):,} readings, {fmt_time(m.time)}, {m.coverage.measured_measure:.1%} of the "
                   f"4D measure" for n, m in rows) + ". The in-plane scan reaches one φd per (θh, θd); each light "
               "position of the image-based setups gives one θd column (θd ≈ half the light-camera angle), its pixels "
               "the θh and φd along it: the hole map is what a campaign must fill.")
        return fig, cap

    def study_fig():
        # analytic truths only: the gallery reads no file outside the project
        truths = dict(list(study.GROUND_TRUTHS.items())[: plan["truths"]])
        sizes = plan["sizes"] or study.SIZES
        rows = study.run(truths, sizes=sizes, pairs=plan["pairs"], rig=rig, seed=0)
        w, h = g.size(1100, 520)
        fig = study.plot(rows, size=(w, h))
        best = {}
        for r in rows:
            k = (r["truth"], r["setup"])
            if k not in best or r["size"] > best[k]["size"]:
                best[k] = r
        cap = (f"Dense error (gonio.metric: Ngan's cosine-weighted RMS over {plan['pairs']:,} importance-sampled pairs, "
               "with its standard error) "
               "against the number of readings and against instrument time, per setup. Largest campaign of each: "
               + "; ".join(f"{E(t.split(' (')[0])} / {E(s)}: {r['error']:.3g} after {fmt_time(r['time_s'])}"
                           for (t, s), r in best.items()) + ".")
        return fig, cap

    def fit_items():
        import gonio

        truth = gonio.load({"type": "roughconductor", "distribution": "ggx", "alpha": 0.2, "material": "Cu"})
        rows = []
        campaigns = [("noiseless, point optics", dict(noise=False)),
                     ("noise, 0.5° aperture, 0.05° jitter", dict(detector_aperture=math.radians(0.5),
                                                                 positioning_error=math.radians(0.05))),
                     ("short exposure (1 ms)", dict(exposure=0.001)),
                     (f"sphere, {plan['lights']} light positions", dict(setup="sphere", schedule=None,
                                                                        lights=plan["lights"], **rig))]
        for name, kw in campaigns[: plan["fit_rows"]]:
            opts = {} if kw.get("setup") else dict(schedule_options=dict(n_theta_h=14, n_theta_d=12, n_phi_d=6))
            m = gonio.acquire(truth, seed=4, **opts, **kw)
            r = m.fit("roughconductor", lobes=1, starts=1, samples=3000, fixed={"material": "Cu", "distribution": "ggx"},
                      progress=False)
            rows.append((name, f"{len(m.samples):,}", fmt_time(m.time), f"{m.coverage.measured_measure:.0%}",
                         f"{r.params['alpha']:.4f}", f"{r.error['rms']:.4f}"))
        return [("text", "<h2>Measure → fit</h2><p>A roughconductor (GGX α = 0.2, copper) measured by several setups, "
                         "then fitted with gonio.fit (α free): how noise, optics and coverage move the fitted parameter. "
                         "MERL bins without data read as zero, so a campaign with holes pulls the fit toward a wider, "
                         "dimmer lobe.</p>"),
                ("table", ["campaign", "readings", "instrument time", "coverage (4D measure)", "fitted α (truth 0.2)",
                           "fit rms vs measurement"], rows)]

    g.figure(p, "instrument", instrument_fig)
    g.figure(p, "coverage", coverage_fig)
    g.figure(p, "study", study_fig)
    g.later(p, "fit", fit_items)
