"""`gonio models`: list the models and their parameter declarations."""

from __future__ import annotations

import json


def add_parser(sub):
    p = sub.add_parser("models", help="list the models and their parameter declarations")
    p.add_argument("name", nargs="?", help="one model to describe in full")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    return p


def run(args) -> int:
    import gonio

    if args.json:
        data = gonio.model(args.name) if args.name else gonio.models()
        print(json.dumps(data, indent=2))
    elif args.name:
        print(gonio.describe(args.name))
    else:
        for m in gonio.models():
            flags = ("aniso" if m["anisotropic"] else "iso") + ("" if m["plausible"] else ", not plausible")
            print(f"{m['name']:<20} {m['summary']}  [{flags}]")
    return 0
