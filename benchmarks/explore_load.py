"""Bounded load test of the explorer server on loopback: `gonio explore` in a
process of its own, and for T seconds,

- N normal clients loop over the requests the page makes (plane of incidence,
  lobe, slice, albedo, sphere), with parameters varied so that the server's
  BSDF cache does not answer everything; none of them may fail;
- S slow-header clients each hold a connection and trickle its headers, one
  byte every half second (reconnecting when the server closes it);
- H heavy clients loop over the largest sphere the schema allows, honouring
  Retry-After when the server says it is busy (503 is their expected answer);
- one probe asks `GET /api/models` every half second (the page's light route).

Reports requests/s, p50 and p99 latency and errors of the normal clients, the
probe's latency, the heavy clients' answers and how many slow connections the
server closed at their header deadline. A 503 with Retry-After (the server's
documented answer when its queue for that kind of work is full) is counted
apart from the failures, and the client waits as told.

    python benchmarks/explore_load.py [--clients 16] [--slow 70] [--heavy 8] [--seconds 30]
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import subprocess
import sys
import threading
import time

import httpx


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--slow", type=int, default=70, help="slow-header connections")
    ap.add_argument("--heavy", type=int, default=8, help="clients asking for the heaviest spheres")
    ap.add_argument("--seconds", type=float, default=30)
    a = ap.parse_args(argv)
    # the server is `gonio explore` in a process of its own: the clients' threads here do not share its GIL
    server = subprocess.Popen([sys.executable, "-m", "gonio.cli", "explore", "--port", "0"], stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    if not line.startswith("gonio explorer: http://"):
        print("the explorer did not start:", line)
        return 1
    url = line.split()[2].rstrip("/")
    port = int(url.rsplit(":", 1)[1])

    lat, fails, lock = [], [], threading.Lock()
    probe_lat, heavy_codes, slow_closed, busy = [], {}, [0], []
    stop = time.time() + a.seconds

    def client(k):
        rng = random.Random(k)
        with httpx.Client(base_url=url, timeout=60) as c:
            while time.time() < stop:
                b = rng.choice([{"type": "diffuse", "reflectance": round(rng.random(), 2)}, {"type": "dielectric", "int_ior": round(1 + rng.random(), 2)}, {"type": "conductor", "material": rng.choice(["Au", "Ag", "Cu"])}])
                path, body = rng.choice([
                    ("/api/polar", {"theta_i": rng.uniform(0, 89), "n": 361}),
                    ("/api/lobe", {"theta_i": rng.uniform(0, 89)}),
                    ("/api/slice", {"n": 64}),
                    ("/api/albedo", {"n_theta": 30, "spp": 1024}),
                    ("/api/sphere", {"res": 96, "mode": rng.choice(["point", "env"]), "spp": 4, "seed": rng.randrange(100)}),
                ])
                t0 = time.perf_counter()
                try:
                    r = c.post(path, json={"bsdf": b, **body})
                    ok = r.status_code == 200
                    err = f"{path}: HTTP {r.status_code} {r.text[:200]}"
                except httpx.HTTPError as e:
                    r, ok, err = None, False, f"{path}: {e!r}"
                dt = time.perf_counter() - t0
                if r is not None and r.status_code == 503:  # the server's documented "busy": come back later
                    with lock:
                        busy.append(path)
                    time.sleep(float(r.headers.get("retry-after", 1)))
                    continue
                with lock:
                    lat.append(dt)
                    if not ok:
                        fails.append(err)

    def slow(k):
        header = f"GET /api/models HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nX-Slow-{k}: ".encode() + b"x" * 10_000
        while time.time() < stop:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
                    for i in range(len(header)):
                        if time.time() >= stop:
                            return
                        s.sendall(header[i:i + 1])
                        time.sleep(0.5)
            except OSError:  # closed by the server at the header deadline
                with lock:
                    slow_closed[0] += 1
                time.sleep(0.1)

    def heavy(k):
        with httpx.Client(base_url=url, timeout=120) as c:
            while time.time() < stop:
                try:
                    r = c.post("/api/sphere", json={"bsdf": {"type": "roughconductor", "alpha": 0.2 + 0.01 * k}, "mode": "env",
                                                    "res": 256, "spp": 64, "seed": k})
                    code = r.status_code
                except httpx.HTTPError as e:
                    code = type(e).__name__
                with lock:
                    heavy_codes[code] = heavy_codes.get(code, 0) + 1
                if code == 503:
                    time.sleep(float(r.headers.get("retry-after", 1)))

    def probe():
        with httpx.Client(base_url=url, timeout=60) as c:
            while time.time() < stop:
                t0 = time.perf_counter()
                r = c.get("/api/models")
                dt = time.perf_counter() - t0
                with lock:
                    probe_lat.append(dt)
                    if r.status_code != 200:
                        fails.append(f"/api/models: HTTP {r.status_code}")
                time.sleep(0.5)

    ts = ([threading.Thread(target=slow, args=(k,), daemon=True) for k in range(a.slow)]
          + [threading.Thread(target=heavy, args=(k,), daemon=True) for k in range(a.heavy)]
          + [threading.Thread(target=client, args=(k,)) for k in range(a.clients)]
          + [threading.Thread(target=probe)])
    t0 = time.time()
    for t in ts:
        t.start()
    for t in ts:
        t.join(a.seconds + 130)
    wall = time.time() - t0
    server.terminate()
    server.wait(10)
    lat.sort()
    probe_lat.sort()
    p = lambda xs, q: xs[min(len(xs) - 1, int(q * len(xs)))] * 1000 if xs else float("nan")  # noqa: E731
    cpu = "avx512" if _has("avx512f") else "avx2" if _has("avx2") else "baseline"
    print(f"CPU: {os.cpu_count()} cores, {cpu}; load average {os.getloadavg()[0]:.1f}")
    print(f"{a.clients} clients, {wall:.1f} s: {len(lat)} requests, {len(lat) / wall:.1f} req/s answered, "
          f"latency p50 {p(lat, 0.5):.1f} ms, p99 {p(lat, 0.99):.1f} ms, max {p(lat, 1):.1f} ms; {len(fails)} failed, "
          f"{len(busy)} answered busy (503 + Retry-After: {', '.join(sorted(set(busy))) or 'none'})")
    print(f"beside them: {a.slow} slow-header connections ({slow_closed[0]} closed at their header deadline), "
          f"{a.heavy} heavy sphere clients (answers: {', '.join(f'{k} × {v}' for k, v in sorted(heavy_codes.items(), key=str))})")
    print(f"GET /api/models every 0.5 s: {len(probe_lat)} requests, p50 {p(probe_lat, 0.5):.1f} ms, p99 {p(probe_lat, 0.99):.1f} ms, "
          f"max {p(probe_lat, 1):.1f} ms")
    for f in fails[:10]:
        print("  failed:", f)
    return 1 if fails else 0


def _has(flag: str) -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            return f" {flag}" in f.read()
    except OSError:
        return False


if __name__ == "__main__":
    sys.exit(main())
