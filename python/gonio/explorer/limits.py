"""Bounds on what one request may ask of the explorer server."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    """Every request's size and work is bounded by these (the request models
    of `app.py` declare the per-field caps; these are the server-wide ones)."""

    #: largest JSON request body, bytes
    max_body: int = 256 * 1024
    #: largest uploaded measured file, bytes (a MERL file is 34,992,012 bytes)
    max_upload: int = 48 * 1024 * 1024
    #: uploads kept at once (oldest dropped first)
    max_uploads: int = 16
    #: largest file of the data folder the server will open, bytes
    max_file: int = 256 * 1024 * 1024
    #: evaluations running at once; more requests wait for a slot
    max_concurrent: int = 4
    #: seconds a request waits for a slot before 503
    queue_timeout: float = 30.0
    #: loaded BSDFs kept in memory
    cache_size: int = 32
