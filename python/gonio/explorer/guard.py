"""What every request to the explorer passes before the app sees it (one ASGI
middleware, `Guard`), in this order:

1. Host: the Host header must be one of the server's names (a page of another
   site that reaches the server by DNS rebinding names its own host): 400.
2. Cross-origin writes: a POST (any method but GET/HEAD/OPTIONS) sent by a
   browser from another site is refused, 403. Browsers mark every request
   with `Sec-Fetch-Site`, and every cross-origin POST with `Origin`; a
   request is same-origin when Sec-Fetch-Site is 'same-origin' (or 'none':
   typed by the user) or, without it, when Origin names the Host it was sent
   to. A request with neither header does not come from a browser's page
   (curl, a script), so no other site can have sent it; it passes, as in Go's
   net/http CrossOriginProtection. The CSRF defence in depth is the content
   type below: the only types another site's page can send without asking
   first (text/plain, a form) are refused.
3. Content type: a body is JSON (application/json), or the raw bytes of an
   upload (application/octet-stream, /api/upload only): 415 otherwise.
4. Size and time: a body longer than the route's cap is refused (413) on its
   Content-Length and again while it streams in; one that takes longer than
   `Limits.body_timeout` to arrive is refused (408).
5. Numbers: JSON with NaN, ±Infinity or a number too large for a float
   (1e999) is refused with a 422 naming the field (Python's json module
   would take them, and the answer could not be written as JSON).
"""

from __future__ import annotations

import json
import math
from typing import Any, Iterable
from urllib.parse import urlsplit

import anyio

from .limits import Limits

_SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
UPLOAD_PATH = "/api/upload"


class _NotFinite(Exception):
    def __init__(self, token: str):
        self.token = token


def _refuse_constant(token: str):
    raise _NotFinite(token)


def _finite_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise _NotFinite(text)
    return x


def non_finite_field(body: bytes) -> tuple[list, str] | None:
    """(location, token) of the first NaN / ±Infinity / overflowing number of a
    JSON body, or None (also for a body that is not JSON: FastAPI answers that).
    RecursionError for JSON nested deeper than Python's recursion limit."""
    try:
        json.loads(body, parse_constant=_refuse_constant, parse_float=_finite_float)
        return None
    except _NotFinite as e:
        token = e.token
    except ValueError:
        return None
    # where it is: parse again, keeping the values, and search for them
    doc = json.loads(body, parse_constant=_NonFinite, parse_float=lambda s: _NonFinite(s) if not math.isfinite(float(s)) else float(s))
    loc = _find(doc, [])
    return (loc if loc is not None else [], token)


class _NonFinite:
    def __init__(self, token: str):
        self.token = token


def _find(x: Any, loc: list) -> list | None:
    if isinstance(x, _NonFinite):
        return loc
    if isinstance(x, dict):
        items: Iterable = x.items()
    elif isinstance(x, list):
        items = enumerate(x)
    else:
        return None
    for k, v in items:
        hit = _find(v, loc + [k])
        if hit is not None:
            return hit
    return None


def _header(scope, name: bytes) -> str | None:
    for k, v in scope.get("headers", []):
        if k == name:
            return v.decode("latin-1")
    return None


def host_of(scope) -> str:
    """The Host header's name, lower case, without the port ('[::1]' kept bracketed)."""
    h = (_header(scope, b"host") or "").strip().lower()
    return h[: h.index("]") + 1] if h.startswith("[") and "]" in h else h.split(":")[0]


def cross_origin(scope) -> str | None:
    """Why a state-changing request comes from another site's page, or None."""
    site = _header(scope, b"sec-fetch-site")
    if site is not None:
        return None if site.strip().lower() in ("same-origin", "none") else f"Sec-Fetch-Site is '{site.strip()}'"
    origin = _header(scope, b"origin")
    if origin is None:
        return None  # not sent by a browser's page
    host = (_header(scope, b"host") or "").strip().lower()
    try:
        netloc = urlsplit(origin.strip()).netloc.lower()
    except ValueError:
        netloc = ""
    if not netloc or netloc != host:
        return f"Origin '{origin.strip()[:100]}' is not this server ('{host[:100]}')"
    return None


class Guard:
    """ASGI middleware; see the module's doc."""

    def __init__(self, app, limits: Limits, hosts: Iterable[str]):
        self.app, self.limits = app, limits
        self.hosts = {h.lower() for h in hosts}

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        if host_of(scope) not in self.hosts:
            return await reject(send, 400, "unexpected Host header: this server answers to " + ", ".join(sorted(self.hosts))
                                + " (start it with --allow-host NAME to add a name)")
        upload = scope["path"] == UPLOAD_PATH
        if scope["method"] not in _SAFE_METHODS:
            why = cross_origin(scope)
            if why:
                return await reject(send, 403, f"cross-origin request refused: {why}; the explorer takes writes from its own page only")
            ctype = (_header(scope, b"content-type") or "").split(";")[0].strip().lower()
            want = "application/octet-stream" if upload else "application/json"
            if ctype != want:
                return await reject(send, 415, f"Content-Type must be {want}, got '{ctype[:100] or 'none'}'")
        cap = self.limits.max_upload if upload else self.limits.max_body
        length = _header(scope, b"content-length")
        if length is not None:
            try:
                too_big = int(length) > cap
            except ValueError:
                too_big = True
            if too_big:
                return await reject(send, 413, _too_big(cap))
        body = bytearray()
        try:
            with anyio.fail_after(self.limits.body_timeout):
                while True:
                    msg = await receive()
                    if msg["type"] == "http.disconnect":
                        return
                    body += msg.get("body", b"")
                    if len(body) > cap:
                        return await reject(send, 413, _too_big(cap))
                    if not msg.get("more_body", False):
                        break
        except TimeoutError:
            return await reject(send, 408, f"the request body did not arrive within {self.limits.body_timeout:g} s")
        if body and not upload:
            try:
                bad = non_finite_field(bytes(body))
            except RecursionError:
                # json.loads itself would give up the same way, in the app: a 500
                return await reject(send, 400, "the JSON body is nested too deep")
            if bad is not None:
                loc, token = bad
                field = ".".join(str(p) for p in loc) or "the body"
                detail = [{"type": "finite_number", "loc": ["body", *loc], "input": None,
                           "msg": f"'{field}': {token} is not a finite number"}]
                return await reject(send, 422, detail)
        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": bytes(body), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def _too_big(cap: int) -> str:
    return f"request body larger than the server's limit of {cap} bytes"


async def reject(send, status: int, detail, headers=()):
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()), *headers]})
    await send({"type": "http.response.body", "body": body})
