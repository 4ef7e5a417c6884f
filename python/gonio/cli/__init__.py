"""The `gonio` command line.

Each subcommand lives in the module of this package that bears its name
(`gonio check` in check.py), with `add_parser(subparsers)` and
`run(args) -> int`; errors a person can act on print one line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# The subcommands, in the order `gonio --help` lists them.
COMMANDS = ("demo", "plot", "models", "fit", "render", "check", "explore", "acquire")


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
    from .. import __version__

    parser = argparse.ArgumentParser(prog="gonio", description="gonio: a virtual gonio-reflectometer")
    parser.add_argument("--version", action="version", version=f"gonio {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        mod = importlib.import_module(f"{__name__}.{name}")
        mod.add_parser(sub).set_defaults(_module=mod)
    return parser


class _Terminated(SystemExit):
    """SIGTERM as an exception, so that outputs being written are removed on the way out."""


def _terminated(signum, frame):
    raise _Terminated(128 + signum)


def _exit_now(code: int):
    """End the process once a SIGTERM has unwound `main` (its outputs removed, its workers
    stopped): atexit's functions run and the standard streams are flushed, but the
    interpreter's finalization (every module's objects freed) is skipped. That took
    0.2-0.55 s of `gonio demo`'s 2 s to stop at load ~16, against 0.02-0.06 s without."""
    import atexit
    import os

    atexit._run_exitfuncs()
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more to say
            pass
    os._exit(code)


def main(argv=None) -> int:
    import signal
    import threading

    name = "gonio"
    try:
        if threading.current_thread() is threading.main_thread():  # handlers can be set from there only
            signal.signal(signal.SIGTERM, _terminated)
        parser = _build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return 2
        name = f"gonio {args.command}"
        try:
            return int(args._module.run(args) or 0)
        except (UserError, ValueError, TypeError, OSError) as e:
            print(f"{name}: error: {_one_line(e)}", file=sys.stderr)
            return 2
    except KeyboardInterrupt:
        # one line, no traceback; the status of a process a SIGINT ended (128 + 2)
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except _Terminated as e:
        _exit_now(e.code)
