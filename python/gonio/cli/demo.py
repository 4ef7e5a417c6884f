"""`gonio demo`: write the gallery (gonio.gallery) or print the lecture's facts."""

from __future__ import annotations

import os
import sys

from ..gallery.demo import QUALITY, build, facts


def add_parser(sub):
    p = sub.add_parser("demo", help="the lecture as a gallery of pictures (index.html), measured by gonio")
    p.add_argument("--out", default="gonio-gallery", help="folder to write the gallery into (./gonio-gallery)")
    p.add_argument("--quality", choices=tuple(QUALITY), default="default", help="sampling quality (default: under 2 minutes)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--facts", action="store_true", help="print the lecture's facts, measured, and stop")
    return p


def run(args) -> int:
    if getattr(args, "facts", False):
        import gonio

        print(f"gonio {gonio.__version__}: the lecture's facts, measured\n")
        for statement, figure in facts():
            print(f"  {statement:<62} {figure}")
        return 0
    index, failures = build(args.out, quality=args.quality, progress=not args.quiet)
    for f in failures:
        print(f"gonio demo: figure failed: {f}", file=sys.stderr)
    print(os.path.abspath(index))
    return 1 if failures else 0
