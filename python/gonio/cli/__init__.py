"""The `gonio` command line.

Each subcommand lives in its own module with `add_parser(subparsers)` and
`run(args) -> int`; errors a person can act on print one line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys

# The subcommands in the order `gonio --help` lists them: modules of this package,
# except `models`, defined here.
COMMANDS = ("demo", "plot", "models", "fit", "render", "check", "explore", "acquire")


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
    for name in COMMANDS:
        mod = sys.modules[__name__] if name == "models" else importlib.import_module(f"{__name__}.{name}")
        mod.add_parser(sub).set_defaults(_module=mod)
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
