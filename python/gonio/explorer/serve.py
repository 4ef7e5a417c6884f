"""The explorer's uvicorn server, guarded against clients that hold
connections without asking anything (slow headers, "slowloris").

uvicorn has no bound on the time a client takes to send its headers, and its
`limit_concurrency` counts open connections: 70 clients trickling header bytes
kept every other request at 503 for as long as they liked. `protocol(limits)`
is uvicorn's h11 protocol with, per connection:

- a header deadline: from connecting (and from each answer on a kept-alive
  connection), a client has `Limits.header_timeout` seconds to send the
  complete headers of its next request, or the connection is closed;
- connection bounds: `Limits.max_connections` in all and
  `Limits.max_connections_per_ip` per client address. At a bound, the
  connection of that scope that has waited longest for its headers is
  closed to make room (an idle or slow client gives way to a new one); only
  when every connection of the scope has a request under way is the new one
  refused with 503.

No concurrency limit by connection count is set (`limit_concurrency`): the
app bounds its own work (`work.Work`).
"""

from __future__ import annotations

import time

import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

from .limits import Limits

_BODY = b'{"detail": "too many connections; try again later"}'
_REFUSED = (b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\nretry-after: 2\r\n"
            b"connection: close\r\ncontent-length: " + str(len(_BODY)).encode() + b"\r\n\r\n" + _BODY)


def protocol(limits: Limits) -> type:
    """uvicorn's h11 protocol with a header deadline and connection bounds (see the module's doc)."""

    class GuardedH11(H11Protocol):
        _timer = None
        _waiting_since = None  # monotonic time since which the connection waits for headers; None: a request is under way

        def connection_made(self, transport):
            super().connection_made(transport)
            self._wait_for_headers()
            ip = self.client[0] if self.client else None
            open_ = [c for c in self.connections if c.transport is not None and not c.transport.is_closing()]
            same = [c for c in open_ if c.client and c.client[0] == ip]
            for scope, bound in ((same, limits.max_connections_per_ip), (open_, limits.max_connections)):
                if len(scope) > bound and not _make_room(scope, self):
                    self.transport.write(_REFUSED)
                    self.transport.close()
                    return

        def handle_events(self):
            super().handle_events()
            if self.cycle is not None and not self.cycle.response_complete:
                self._waiting_since = None  # its headers arrived
                self._cancel()

        def on_response_complete(self):
            super().on_response_complete()
            if not self.transport.is_closing():
                self._wait_for_headers()

        def connection_lost(self, exc):
            self._cancel()
            super().connection_lost(exc)

        def _wait_for_headers(self):
            self._cancel()
            self._waiting_since = time.monotonic()
            self._timer = self.loop.call_later(limits.header_timeout, self._headers_late)

        def _cancel(self):
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None

        def _headers_late(self):
            self._timer = None
            if self._waiting_since is not None and not self.transport.is_closing():
                self.transport.close()

    def _make_room(scope, newcomer) -> bool:
        """Close the connection of `scope` (not `newcomer`) that has waited longest for headers."""
        idle = [c for c in scope if c is not newcomer and getattr(c, "_waiting_since", None) is not None]
        if not idle:
            return False
        min(idle, key=lambda c: c._waiting_since).transport.close()
        return True

    return GuardedH11


def config(app, limits: Limits, **kw) -> uvicorn.Config:
    """The uvicorn configuration `gonio explore` serves `app` with (the load benchmark and the tests too)."""
    kw.setdefault("log_level", "warning")
    return uvicorn.Config(app, http=protocol(limits), limit_concurrency=None, timeout_keep_alive=5,
                          h11_max_incomplete_event_size=16 * 1024, **kw)
