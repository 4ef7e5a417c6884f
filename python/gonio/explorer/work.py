"""The explorer's heavy work, kept apart from its light routes.

A `Work` runs loads and evaluations on a few threads of its own (not the
event loop's thread pool, which the light routes, the page and its files
keep for themselves), with at most `Limits.max_queue` waiting: a request
beyond that is answered 503 with Retry-After at once, and one that waited
`Limits.queue_timeout` without a thread is given up the same way. The server
has two: heavy work (spheres, albedo, checks, uploads) and quick views
(plane, lobe, slice, Fresnel), so 48 heavy requests at once cost the others
nothing but CPU. Loading a BSDF happens inside the request's work, so loads
are bounded too.

`Newest` remembers each page's newest state number, so that a request of an
older state that still waits for a thread is skipped (the page moved on).

`BsdfCache` keeps loaded BSDFs, least recently used first out, bounded by
count and by an estimate of their bytes (`cost_of`): a measured BSDF holds
its file's tables in memory, so 34 distinct blends of two MERL files no
longer keep 34 × 70 MB.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import os
import threading
import time
from collections import OrderedDict
from typing import Any, Callable

from fastapi import HTTPException

from .limits import Limits

#: what a loaded BSDF costs besides its files' tables (its object, small precomputed tables)
BASE_COST = 256 * 1024
#: Retry-After of a 503 for a full queue, seconds
RETRY_AFTER = 2


def busy(why: str) -> HTTPException:
    return HTTPException(503, f"the server is busy ({why}); try again in a moment", headers={"Retry-After": str(RETRY_AFTER)})


class Work:
    """Loads and evaluations, `threads` at once (see the module's doc)."""

    def __init__(self, limits: Limits, threads: int, name: str):
        self.limits, self.threads, self.name = limits, threads, name
        self._pool = cf.ThreadPoolExecutor(threads, thread_name_prefix=f"gonio-explore-{name}")
        self._lock = threading.Lock()
        self._waiting = 0

    @property
    def waiting(self) -> int:
        with self._lock:
            return self._waiting

    async def run(self, fn: Callable[..., Any], *args) -> Any:
        """fn(*args) on a work thread; 503 when too many wait or the wait is too long."""
        with self._lock:
            if self._waiting >= self.limits.max_queue:
                raise busy(f"{self._waiting} requests are waiting for one of the {self.threads} threads for {self.name}")
            self._waiting += 1
        queued = time.monotonic()

        def job():
            with self._lock:
                self._waiting -= 1
            if time.monotonic() - queued > self.limits.queue_timeout:
                raise busy(f"no thread for {self.name} was free for {self.limits.queue_timeout:g} s")
            return fn(*args)

        fut = self._pool.submit(job)

        def never_started(f):
            if f.cancelled():  # the client went away before a thread took it
                with self._lock:
                    self._waiting -= 1

        fut.add_done_callback(never_started)
        return await asyncio.wrap_future(fut)


class Newest:
    """The newest state number (`seq`) each page (`client`) sent, for `pages` pages at most
    (least recently heard from first out). A request without a client is never stale."""

    def __init__(self, pages: int = 256):
        self.pages = pages
        self._seq: OrderedDict[str, int] = OrderedDict()
        self._lock = threading.Lock()

    def see(self, client: str, seq: int) -> None:
        if not client:
            return
        with self._lock:
            if seq > self._seq.get(client, -1):
                self._seq[client] = seq
            self._seq.move_to_end(client)
            while len(self._seq) > self.pages:
                self._seq.popitem(last=False)

    def stale(self, client: str, seq: int) -> bool:
        if not client:
            return False
        with self._lock:
            return self._seq.get(client, -1) > seq

    def skip_if_stale(self, client: str, seq: int) -> None:
        """409 when the page sent a newer state than `seq`."""
        if self.stale(client, seq):
            raise HTTPException(409, f"superseded: page '{client}' sent a newer state than {seq}")


def cost_of(resolved: Any) -> int:
    """Estimated bytes of the BSDF loaded from a resolved dictionary: its
    files' sizes (a measured BSDF holds its tables, about its file's size)
    plus BASE_COST per BSDF dictionary."""
    total = 0
    if isinstance(resolved, dict):
        if "type" in resolved:
            total += BASE_COST
        for v in resolved.values():
            total += cost_of(v)
    elif isinstance(resolved, list):
        total += sum(cost_of(v) for v in resolved)
    elif isinstance(resolved, str) and os.path.isabs(resolved):
        try:
            total += os.stat(resolved).st_size
        except OSError:
            pass
    return total


class BsdfCache:
    """Loaded BSDFs by key, bounded by `Limits.cache_size` entries and `Limits.cache_bytes`."""

    def __init__(self, limits: Limits):
        self.limits = limits
        self._items: OrderedDict[str, tuple[Any, int]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: str):
        with self._lock:
            item = self._items.get(key)
            if item is None:
                return None
            self._items.move_to_end(key)
            return item[0]

    def put(self, key: str, value: Any, cost: int) -> None:
        """Keep `value` (unless it alone is over the byte bound), dropping the least recently used."""
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._bytes -= old[1]
            if cost > self.limits.cache_bytes:
                return
            self._items[key] = (value, cost)
            self._bytes += cost
            while len(self._items) > self.limits.cache_size or self._bytes > self.limits.cache_bytes:
                _, (_, c) = self._items.popitem(last=False)
                self._bytes -= c

    @property
    def nbytes(self) -> int:
        with self._lock:
            return self._bytes

    def __len__(self) -> int:
        with self._lock:
            return len(self._items)
