"""Bounds on what one request, one client and all of them together may ask of
the explorer server."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    """Every request's size and work is bounded by these (the request models
    of `schema.py` declare the per-field caps; these are the server-wide ones)."""

    #: largest JSON request body, bytes
    max_body: int = 256 * 1024
    #: largest uploaded measured file, bytes (a MERL file is 34,992,012 bytes)
    max_upload: int = 48 * 1024 * 1024
    #: uploads kept at once (oldest dropped first)
    max_uploads: int = 16
    #: largest file of the data folder the server will open, bytes
    max_file: int = 256 * 1024 * 1024
    #: heavy evaluations running at once (spheres, albedo, checks, parsing uploads), on threads of their own
    max_concurrent: int = 2
    #: quick views running at once (plane of incidence, lobe, slice, Fresnel), on threads of their own:
    #: they never wait behind heavy work, and the page's lists and files wait behind neither
    #: (2 + 2: 4 threads in all, as many as the evaluations the server ran at once before; more
    #: threads hold the GIL longer against the event loop that answers the light routes)
    max_concurrent_views: int = 2
    #: requests waiting for a thread, per kind (heavy, views); more get 503 with Retry-After at once
    max_queue: int = 16
    #: seconds a load or evaluation may wait for a free thread before it is given up (503)
    queue_timeout: float = 30.0
    #: loaded BSDFs kept in memory
    cache_size: int = 32
    #: bytes the kept BSDFs may take together (estimated from their files; see `work.cost_of`)
    cache_bytes: int = 512 * 1024 * 1024
    #: seconds a client has to send a request's headers (from connecting, or from the previous answer)
    header_timeout: float = 10.0
    #: seconds a request's body may take to arrive
    body_timeout: float = 30.0
    #: open connections of all clients together (beyond: the one idle longest is closed, or the new one refused)
    max_connections: int = 512
    #: open connections of one client address
    max_connections_per_ip: int = 128
