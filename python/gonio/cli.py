"""The `gonio` command line.

Each subcommand lives in its own module with `add_parser(subparsers)` and
`run(args) -> int`; errors a person can act on print one line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys

# (name, module, one-line help). A module is imported only when its command runs.
COMMANDS = [
    ("demo", "gonio.demo", "the lecture's facts and models, measured by gonio"),
    ("plot", "gonio.plot_cli", "draw lobes, slices, albedo, Fresnel curves or appearance panels"),
    ("models", "gonio.cli", "list the models and their parameter declarations"),
    ("fit", "gonio.fit_cli", "fit analytic models to measured BRDF files"),
    ("render", "gonio.render", "render a Mitsuba 3 scene to EXR or PNG"),
    ("check", "gonio.cli_check", "verify a BSDF: reciprocity, energy, chi-square sampling, white furnace"),
    ("explore", "gonio.explorer.command", "every BSDF live in the browser (a local web app)"),
    ("acquire", "gonio.acquire.cli", "simulate a measurement: gonio-reflectometer, sphere or cylinders"),
]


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


class UserError(Exception):
    """An error that is the input's fault: printed without a traceback, exit status 2."""


def _one_line(e: BaseException) -> str:
    """The message of an error, on one line; an OS error as 'FILE: reason'."""
    if isinstance(e, OSError) and e.filename is not None and e.strerror:
        msg = f"{e.filename}: {e.strerror}" + (f" (and {e.filename2})" if e.filename2 else "")
    else:
        msg = str(e) or type(e).__name__
    return " ".join(msg.split())


def _build_parser():
    parser = argparse.ArgumentParser(prog="gonio", description="gonio: a virtual gonio-reflectometer")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = {}
    for name, modname, _help in COMMANDS:
        mod = importlib.import_module(modname)
        p = mod.add_parser(sub)
        modules[name] = mod
        p.set_defaults(_module=mod)
    return parser


def main(argv=None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args._module.run(args) or 0)
    except (UserError, ValueError, TypeError, OSError) as e:
        print(f"gonio {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # `python -m gonio.cli`: run the imported module's main, so that its UserError is
    # the class the commands raise (this file as __main__ would define a second one)
    from gonio.cli import main as _main

    sys.exit(_main())
