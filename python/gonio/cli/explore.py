"""`gonio explore`: start the explorer's web server."""

from __future__ import annotations

import os
import socket


def add_parser(sub):
    p = sub.add_parser("explore", help="every BSDF live in the browser (a local web app)",
                       description="Start the explorer: a local web page plotting every gonio BSDF. "
                                   "Binds the loopback interface unless --host says otherwise.")
    p.add_argument("--port", type=int, default=8765, help="TCP port (0: any free port); default 8765")
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to bind; default 127.0.0.1 (this machine only); any other needs --allow-remote")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow a --host other machines can reach (0.0.0.0, a LAN address): anyone who reaches it can use it and upload files")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="a name (or address) the server answers to in the Host header, besides 127.0.0.1, localhost, [::1], "
                        "this machine's name and the --host address; repeat for several (the Host check never turns off)")
    p.add_argument("--open", action="store_true", help="open the page in the default web browser")
    p.add_argument("--data", metavar="DIR", help="folder of measured files the page may open")
    p.add_argument("--max-upload-mb", type=float, default=48, help="largest upload accepted, MiB; default 48")
    return p


def run(args) -> int:
    from . import UserError

    try:
        import fastapi  # noqa: F401
        import uvicorn
    except ImportError as e:
        raise UserError(f"the explorer needs FastAPI and uvicorn ({e.name} is missing): pip install 'gonio[explore]'") from None

    from ..explorer import serve
    from ..explorer.app import create_app
    from ..explorer.limits import Limits

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be in [0, 65535], got {args.port}")
    if args.data is not None and not os.path.isdir(args.data):
        raise UserError(f"--data '{args.data}': {'not a folder' if os.path.exists(args.data) else 'no such folder'}")
    if not args.max_upload_mb > 0:
        raise UserError(f"--max-upload-mb must be positive, got {args.max_upload_mb}")
    limits = Limits(max_upload=int(args.max_upload_mb * 1024 * 1024))
    loopback = args.host in LOOPBACK_HOSTS
    if not loopback and not args.allow_remote:
        raise UserError(f"--host {args.host} makes the explorer reachable from other machines (anyone who reaches it can "
                        f"use it and upload files); add --allow-remote if that is what you want")
    hosts = allowed_hosts(args.host, args.allow_host)
    app = create_app(args.data, limits, hosts=hosts)
    family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((args.host, args.port))
    except OSError as e:
        raise OSError(f"cannot listen on {args.host}:{args.port}: {e.strerror}") from None
    port = sock.getsockname()[1]
    shown = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{'127.0.0.1' if args.host in ('0.0.0.0', '') else shown}:{port}/"
    if not loopback:
        print(f"warning: listening on {args.host}, reachable from other machines; answering to the names "
              f"{', '.join(hosts)} (add one with --allow-host NAME)")
    print(f"gonio explorer: {url}  (Ctrl-C stops it)", flush=True)
    if args.open:
        import threading
        import webbrowser

        threading.Timer(0.8, webbrowser.open, args=(url,)).start()
    uvicorn.Server(serve.config(app, limits)).run(sockets=[sock])
    return 0


LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


def allowed_hosts(host: str, extra) -> list[str]:
    """The Host names a server bound to `host` answers to: the loopback names,
    the bound address itself (unless a wildcard), this machine's name when
    it is reachable from others, and `extra` (--allow-host)."""
    from ..explorer.app import LOOPBACK_NAMES

    names = list(LOOPBACK_NAMES)
    if host not in LOOPBACK_HOSTS:
        if host not in ("0.0.0.0", "::", ""):
            names.append(f"[{host}]" if ":" in host else host)
        names += [socket.gethostname(), socket.getfqdn()]
    for n in extra:
        n = n.strip().lower()
        if not n or any(c in n for c in "/ @"):
            from . import UserError

            raise UserError(f"--allow-host {n!r}: give a host name or address, such as myhost.local or 192.168.1.20")
        names.append(f"[{n}]" if ":" in n and not n.startswith("[") else n)
    return list(dict.fromkeys(n.lower() for n in names if n))
