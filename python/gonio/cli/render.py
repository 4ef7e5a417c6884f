"""`gonio render`: render a Mitsuba 3 scene (XML) to EXR or PNG."""

from __future__ import annotations

import os
import sys
import time

from .._atomic import output_folder_problem
from ..render import render, write_image
from . import UserError


def add_parser(sub):
    p = sub.add_parser("render", help="render a Mitsuba 3 scene (XML) to EXR or PNG")
    p.add_argument("scene", help="a Mitsuba 3 XML scene file")
    p.add_argument("-o", "--output", help="output image, .exr (linear) or .png (sRGB); default: the scene's name .exr")
    p.add_argument("--spp", type=int, help="samples per pixel (overrides the sampler's sample_count)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE", help="set a <default> parameter")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return p


def run(args) -> int:
    defines = {}
    for d in args.defines:
        if "=" not in d:
            raise UserError(f"-D {d}: expected NAME=VALUE")
        k, v = d.split("=", 1)
        defines[k.strip()] = v
    out = args.output or os.path.splitext(args.scene)[0] + ".exr"
    if os.path.splitext(out)[1].lower() not in (".exr", ".png"):
        raise UserError(f"{out}: the output must be .exr (linear) or .png (sRGB)")
    problem = output_folder_problem(out)
    if problem:
        raise UserError(f"-o {out}: {problem}")
    if args.spp is not None and args.spp < 1:
        raise UserError(f"--spp must be at least 1, got {args.spp}")
    t0 = time.perf_counter()
    img = render(args.scene, spp=args.spp, seed=args.seed, defines=defines, progress=not args.quiet)
    write_image(img, out)
    if not args.quiet:
        print(f"{out}: {img.shape[1]}×{img.shape[0]} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
