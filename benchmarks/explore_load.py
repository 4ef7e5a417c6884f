"""Bounded load test of the explorer server on loopback: N concurrent clients
for T seconds, each looping over the requests the page makes (plane of
incidence, lobe, slice, albedo, sphere), with parameters varied so that the
server's BSDF cache does not answer everything. Reports throughput, latency
percentiles and every failed request (there should be none).

    python benchmarks/explore_load.py [--clients 16] [--seconds 30]
"""

from __future__ import annotations

import argparse
import random
import socket
import sys
import threading
import time

import httpx
import uvicorn

from gonio.explorer import create_app


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--seconds", type=float, default=30)
    a = ap.parse_args(argv)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    url = f"http://127.0.0.1:{sock.getsockname()[1]}"
    server = uvicorn.Server(uvicorn.Config(create_app(), log_level="warning"))
    threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True).start()
    while not server.started:
        time.sleep(0.02)

    lat, fails, lock = [], [], threading.Lock()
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
                    ok, err = False, f"{path}: {e!r}"
                dt = time.perf_counter() - t0
                with lock:
                    lat.append(dt)
                    if not ok:
                        fails.append(err)

    ts = [threading.Thread(target=client, args=(k,)) for k in range(a.clients)]
    t0 = time.time()
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    wall = time.time() - t0
    server.should_exit = True
    lat.sort()
    p = lambda q: lat[min(len(lat) - 1, int(q * len(lat)))] * 1000
    print(f"{a.clients} clients, {wall:.1f} s: {len(lat)} requests, {len(lat) / wall:.1f} req/s, "
          f"latency p50 {p(0.5):.1f} ms, p99 {p(0.99):.1f} ms, max {lat[-1] * 1000:.1f} ms; {len(fails)} failed")
    for f in fails[:10]:
        print("  failed:", f)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
