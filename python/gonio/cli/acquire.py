"""`gonio acquire`: a virtual measurement campaign from the shell.

    gonio acquire '{"type": "roughconductor", "alpha": 0.1}' -o au.binary \\
        --setup gonio --schedule adaptive --aperture 1 --jitter 0.1 --fit roughconductor

Prints the campaign (readings, time, coverage), the dense error against the
ground truth and, with --fit, the parameters fitted to the measurement
beside those fitted to the ground truth. Angles on the command line are degrees.
"""

from __future__ import annotations

import json
import math
import os
import sys

from . import UserError


def add_parser(sub):
    p = sub.add_parser("acquire", help="simulate a measurement: gonio-reflectometer, sphere or cylinders")
    p.add_argument("bsdf", help="the ground truth: a JSON dictionary, a .json file, or a measured file (.bsdf, .binary)")
    p.add_argument("-o", "--output", help="write the measured table: .binary (MERL) or .gbtf (tabulated, full4d only)")
    p.add_argument("--setup", choices=("gonio", "sphere", "cylinders"), default="gonio")
    p.add_argument("--schedule", choices=("isotropic", "adaptive", "full4d", "inplane"), default="isotropic")
    p.add_argument("--size", default=None, help="schedule size: NHxNDxNP for isotropic/adaptive (24x24x12), N for full4d (8)")
    p.add_argument("--aperture", type=float, default=0.0, help="detector half-angle, degrees (0)")
    p.add_argument("--divergence", type=float, default=0.0, help="source half-angle, degrees (0)")
    p.add_argument("--jitter", type=float, default=0.0, help="positioning error σ of each arm, degrees (0)")
    p.add_argument("--exposure", type=float, default=None,
                   help="longest exposure, seconds (0.01 for the gonio's detector, 2 for the image setups' camera)")
    p.add_argument("--no-noise", action="store_true", help="a noiseless detector with unlimited range")
    p.add_argument("--lights", type=int, default=24, help="light positions of the image-based setups (24)")
    p.add_argument("--resolution", type=int, default=160, help="image width of the image-based setups (160)")
    p.add_argument("--fit", metavar="MODEL", help="fit MODEL to the measurement and to the ground truth")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return p


def _truth(arg):
    from .. import _bsdf, measured

    s = arg.strip()
    if s.startswith("{"):
        try:
            return _bsdf.load(json.loads(s))
        except json.JSONDecodeError as e:
            raise ValueError(f"bsdf: not valid JSON: {e}") from None
    if not os.path.exists(s):
        raise FileNotFoundError(f"{s}: no such file")
    if s.lower().endswith(".json"):
        with open(s) as fh:
            return _bsdf.load(json.load(fh))
    return measured.load(s)


def run(args) -> int:
    from ..acquire import acquire
    from ..acquire.result import fmt_time

    opts = {}
    if args.size:
        try:
            parts = [int(x) for x in args.size.lower().split("x")]
        except ValueError:
            raise UserError(f"--size {args.size}: expected NHxNDxNP or N") from None
        if args.schedule in ("isotropic", "adaptive"):
            if len(parts) != 3:
                raise UserError(f"--size {args.size}: the {args.schedule} schedule needs NHxNDxNP")
            opts = dict(n_theta_h=parts[0], n_theta_d=parts[1], n_phi_d=parts[2])
        elif args.schedule == "full4d":
            if len(parts) != 1:
                raise UserError(f"--size {args.size}: the full4d schedule needs one resolution N")
            opts = dict(n=parts[0])
        else:
            raise UserError("--size does not apply to the inplane schedule")
    out = args.output
    output = "merl"
    if out:
        ext = os.path.splitext(out)[1].lower()
        if ext not in (".binary", ".gbtf"):
            raise UserError(f"-o {out}: the output must be .binary (MERL) or .gbtf (tabulated)")
        output = "tabulated" if ext == ".gbtf" else "merl"
        if output == "tabulated" and args.schedule != "full4d":
            raise UserError(f"-o {out}: a .gbtf table needs --schedule full4d")
        from .._atomic import output_folder_problem

        problem = output_folder_problem(out)
        if problem:
            raise UserError(f"-o {out}: {problem}")
    for name in ("aperture", "divergence", "jitter"):
        if not math.isfinite(getattr(args, name)) or getattr(args, name) < 0:
            raise UserError(f"--{name} must be an angle ≥ 0 in degrees, got {getattr(args, name)}")
    if args.fit:
        from .. import _bsdf

        _bsdf.model(args.fit)    # an unknown model fails here, before any work
    truth = _truth(args.bsdf)
    image = args.setup != "gonio"
    m = acquire(truth, setup=args.setup, schedule=None if image else args.schedule, output=output,
                schedule_options=opts or None, detector_aperture=math.radians(args.aperture),
                source_divergence=math.radians(args.divergence), positioning_error=math.radians(args.jitter),
                exposure=args.exposure, noise=not args.no_noise, lights=args.lights, resolution=args.resolution,
                seed=args.seed, progress=not args.quiet and sys.stderr.isatty(), out=out)
    err, se = m.error(truth)
    summary = m.summary()
    summary.update({"schedule": m.info.get("schedule", args.setup), "dense_error": err, "dense_error_se": se,
                    "output": out})
    if args.fit:
        fm, ft = m.fit(args.fit, progress=False), None
        from ..fit import fit

        ft = fit(truth, model=args.fit, progress=False)
        summary["fit"] = {"measured": fm.params, "truth": ft.params, "error_vs_measurement": fm.error["rms"],
                          "error_vs_truth": ft.error["rms"]}
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
        return 0
    print(f"gonio acquire: {args.setup} ({summary['schedule']}): {summary['readings']:,} readings, "
          f"{fmt_time(m.time)} of instrument time ({fmt_time(summary['time_moving_s'])} moving and settling, "
          f"{fmt_time(summary['time_exposing_s'])} exposing and reading out)")
    if summary["dropped_at_horizon"]:
        print(f"  optics       {summary['dropped_at_horizon']:,} scheduled readings skipped: their cones cross the horizon")
    print(f"  detector     median σ/f {summary['median_relative_sigma']:.2%}, "
          f"{summary['saturated_readings']:.1%} of the readings saturated even at the shortest exposure")
    if m.coverage is not None:
        print(f"  coverage     {m.coverage!r}")
    print(f"  dense error  {err:.4g} ± {se:.1g} (cosine-weighted RMS vs the ground truth)")
    if args.fit:
        print(f"  fit {args.fit} to the measurement:  {json.dumps(summary['fit']['measured'])}")
        print(f"  fit {args.fit} to the ground truth: {json.dumps(summary['fit']['truth'])}")
    if out:
        print(f"  wrote {out}")
    return 0
