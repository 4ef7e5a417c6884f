"""Input-to-current latency of the explorer page, measured in Debian's Chromium
(Playwright): the time from an input event to every view showing the new state
(`document.body.dataset.busy` back to "0"; the sphere's first image included,
its refinement not), for

- light moves: single θi slider steps on roughconductor (two materials shown,
  the default page: Beckmann and GGX), one at a time;
- parameter moves: α slider steps of the edited roughconductor (every
  analytic view recomputed);
- a drag: 30 θi moves 16 ms apart, as a mouse drag fires them; counts the
  /api/state requests sent and the time from the last move to current;
- a model switch to roughplastic and to principled.

A measurement, not a test: prints the figures (median, p95) with the CPU's
feature level and load average, and writes them as JSON with --json FILE.

    python benchmarks/explore_latency.py [--moves 40] [--json out.json] [--app MODULE]

`--app` names another package with a `create_app` (e.g. an older explorer
exported with `git archive`), for a before/after comparison on the same
machine state.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import sys
import threading
import time

import importlib

import numpy as np
import uvicorn

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]

# Resolves once every view is current: busy is "0" and the page says it is idle.
UNTIL_IDLE = """
  await new Promise((res) => {
    const done = () => document.body.dataset.busy === '0' && window.gonioExplorer.idle;
    if (done()) return res();
    const ob = new MutationObserver(() => { if (done()) { ob.disconnect(); res(); } });
    ob.observe(document.body, { attributes: true, attributeFilter: ['data-busy'] });
  });"""

# One input event on an element, resolved with the milliseconds until busy is "0" again.
MOVE = """async ([sel, value]) => {
  const e = document.querySelector(sel);
  const t0 = performance.now();
  e.value = value;
  e.dispatchEvent(new Event('input', { bubbles: true }));
""" + UNTIL_IDLE + """
  return performance.now() - t0;
}"""

DRAG = """async ([sel, values, gap]) => {
  const e = document.querySelector(sel);
  for (const v of values) {
    e.value = v;
    e.dispatchEvent(new Event('input', { bubbles: true }));
    await new Promise((r) => setTimeout(r, gap));
  }
  const t0 = performance.now();
""" + UNTIL_IDLE + """
  return performance.now() - t0;
}"""


def cpu_features() -> str:
    try:
        flags = next(l for l in open("/proc/cpuinfo") if l.startswith("flags")).split()
        model = next(l for l in open("/proc/cpuinfo") if l.startswith("model name")).split(":", 1)[1].strip()
    except (OSError, StopIteration):
        return platform.processor() or "unknown CPU"
    level = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "SSE4.2" if "sse4_2" in flags else "baseline"
    return f"{model}, {os.cpu_count()} logical CPUs, {level}"


def stats(ms) -> dict:
    a = np.asarray(ms, float)
    return {"n": len(a), "median_ms": round(float(np.median(a)), 1), "p95_ms": round(float(np.percentile(a, 95)), 1),
            "min_ms": round(float(a.min()), 1), "max_ms": round(float(a.max()), 1)}


def settle(pg):
    pg.wait_for_function("window.gonioExplorer.idle && document.body.dataset.busy === '0' && document.body.dataset.refining !== '1'", timeout=120000)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--moves", type=int, default=40)
    ap.add_argument("--json", help="also write the figures to this file")
    ap.add_argument("--app", default="gonio.explorer", help="the package whose create_app serves the page")
    a = ap.parse_args(argv)
    create_app = importlib.import_module(a.app).create_app
    from playwright.sync_api import sync_playwright

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    url = f"http://127.0.0.1:{sock.getsockname()[1]}"
    server = uvicorn.Server(uvicorn.Config(create_app(), log_level="warning"))
    threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True).start()
    while not server.started:
        time.sleep(0.02)
    out = {"app": a.app, "cpu": cpu_features(), "load_average_before": os.getloadavg()}
    with sync_playwright() as pw:
        br = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        pg = br.new_page(viewport={"width": 1500, "height": 1000})
        states = []
        pg.on("request", lambda r: states.append(time.time()) if r.url.endswith("/api/state") else None)
        pg.goto(url + "/")
        pg.wait_for_selector('body[data-ready="1"]', timeout=60000)
        settle(pg)
        # light moves: each from a settled page (a refinement may be running: the move aborts it)
        light = []
        for k in range(a.moves):
            light.append(pg.evaluate(MOVE, ["#theta-i", str(20 + (k % 2) * 0.5 + k)]))
            pg.wait_for_timeout(30)
        out["light_move"] = stats(light)
        # parameter moves: α of the edited roughconductor
        alpha = []
        sel = '#params [data-param="alpha"] input[type=range]'
        if pg.query_selector(sel):
            for k in range(a.moves):
                alpha.append(pg.evaluate(MOVE, [sel, str(round(0.1 + 0.01 * k, 3))]))
                pg.wait_for_timeout(30)
            out["alpha_move"] = stats(alpha)
        # a drag of 30 moves, 16 ms apart
        settle(pg)
        n0 = len(states)
        after = pg.evaluate(DRAG, ["#theta-i", [str(30 + 0.5 * i) for i in range(30)], 16])
        out["drag_30_moves"] = {"state_requests": len(states) - n0, "release_to_current_ms": round(after, 1)}
        # model switches (the first load of roughplastic computes its tables in the Rust core)
        for name in ("roughplastic", "principled"):
            settle(pg)
            t = pg.evaluate(MOVE.replace("e.dispatchEvent(new Event('input', { bubbles: true }));", "e.dispatchEvent(new Event('change', { bubbles: true }));"), ["#model-select", name])
            out[f"switch_to_{name}_ms"] = round(t, 1)
        br.close()
    server.should_exit = True
    out["load_average_after"] = os.getloadavg()
    print(json.dumps(out, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
