"""The explorer server's guarantees under hostile or careless clients (issue
#19): non-finite numbers, cross-origin writes, the Host allow-list and
--allow-remote, no server paths in errors, slow-header clients, heavy requests
that must not starve light ones, loads inside the work cap, and a BSDF cache
bounded by bytes."""

from __future__ import annotations

import concurrent.futures as cf
import select
import socket
import threading
import time

import pytest

fastapi = pytest.importorskip("fastapi", reason="the explorer needs fastapi (make build installs it)")
uvicorn = pytest.importorskip("uvicorn")
httpx = pytest.importorskip("httpx")

import gonio  # noqa: E402
from gonio.explorer import Limits, create_app  # noqa: E402
from gonio.explorer import serve  # noqa: E402
from gonio.cli.explore import allowed_hosts  # noqa: E402
from gonio.explorer.work import BASE_COST, BsdfCache, cost_of  # noqa: E402


class Server:
    """An explorer app served as `gonio explore` serves it (serve.config), on a free loopback port."""

    def __init__(self, app, limits):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.server = uvicorn.Server(serve.config(app, limits))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        self.thread.start()
        t0 = time.time()
        while not self.server.started:
            assert time.time() - t0 < 20, "the explorer server did not start"
            time.sleep(0.02)

    def stop(self):
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture
def served(tmp_path):
    made = []

    def make(limits=Limits(), data_dir=None):
        s = Server(create_app(data_dir, limits), limits)
        s.app = s.server.config.app
        made.append(s)
        return s

    yield make
    for s in made:
        s.stop()


@pytest.fixture(scope="module")
def client():
    app = create_app(None, Limits(max_upload=1 << 20), hosts=("testserver",))
    from starlette.testclient import TestClient

    with TestClient(app) as c:
        c.app_ = app
        yield c


# ------------------------------------------------------------------ JSON numbers
@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e999", "-1e999"])
@pytest.mark.parametrize("where,body,field", [
    ("top", '{"bsdf": {"type": "diffuse"}, "theta_i": %s}', "theta_i"),
    ("nested", '{"bsdf": {"type": "blendbsdf", "weight": 0.5, "bsdf_0": {"type": "diffuse", "reflectance": [0.5, %s, 0.5]}}}', "bsdf.bsdf_0.reflectance.1"),
])
def test_non_finite_numbers_are_a_422_naming_the_field(client, token, where, body, field):
    """They were a 500 and a reset connection."""
    r = client.post("/api/polar", content=body % token, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    d = r.json()["detail"][0]
    assert f"'{field}'" in d["msg"] and token in d["msg"], d
    assert d["loc"][0] == "body" and ".".join(map(str, d["loc"][1:])) == field


def test_non_finite_in_every_route(client):
    for path in ("/api/polar", "/api/lobe", "/api/slice", "/api/albedo", "/api/sphere", "/api/check", "/api/fresnel"):
        r = client.post(path, content='{"bsdf": {"type": "diffuse", "reflectance": NaN}}', headers={"content-type": "application/json"})
        assert r.status_code == 422 and "bsdf.reflectance" in r.text, (path, r.text)
    r = client.post("/api/fresnel", content='{"interface": {"kind": "dielectric", "eta": 1e999}}', headers={"content-type": "application/json"})
    assert r.status_code == 422 and "interface.eta" in r.text


def test_deeply_nested_json_is_a_4xx(client):
    for body in ("[" * 100_000 + "]" * 100_000, '{"bsdf": ' * 50_000 + "1" + "}" * 50_000):
        r = client.post("/api/polar", content=body, headers={"content-type": "application/json"})
        assert 400 <= r.status_code < 500, r.text[:200]


# ------------------------------------------------------------------ cross-origin writes
def test_cross_origin_upload_refused_and_nothing_stored(client):
    files = client.app_.state.files
    before = files.uploads()
    for headers in ({"Origin": "http://evil.example", "content-type": "text/plain"},
                    {"Origin": "http://evil.example", "content-type": "application/octet-stream"},
                    {"Sec-Fetch-Site": "cross-site", "content-type": "application/octet-stream"},
                    {"Sec-Fetch-Site": "same-site", "Origin": "http://testserver", "content-type": "application/octet-stream"},
                    {"Origin": "null", "content-type": "text/plain"}):
        r = client.post("/api/upload", params={"name": "x.bsdf", "model": "measured"}, content=b"tensor_file\0", headers=headers)
        assert r.status_code == 403 and "cross-origin" in r.json()["detail"], (headers, r.text)
    assert files.uploads() == before and not any(files._upload_dir.iterdir())


def test_simple_content_types_refused(client):
    """text/plain and forms are what another site's page can send without a preflight: never taken."""
    for ctype in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", None):
        headers = {"content-type": ctype} if ctype else {}
        r = client.post("/api/polar", content=b'{"bsdf": {"type": "diffuse"}}', headers=headers)
        assert r.status_code == 415 and "application/json" in r.json()["detail"], (ctype, r.text)
        r = client.post("/api/upload", params={"name": "x.bsdf", "model": "measured"}, content=b"abc", headers=headers)
        assert r.status_code == 415, (ctype, r.text)


def test_same_origin_and_non_browser_writes_pass(client):
    body = {"bsdf": {"type": "diffuse"}, "n": 5}
    for headers in ({}, {"Origin": "http://testserver"}, {"Sec-Fetch-Site": "same-origin"},
                    {"Sec-Fetch-Site": "same-origin", "Origin": "http://testserver"}):
        assert client.post("/api/polar", json=body, headers=headers).status_code == 200, headers


# ------------------------------------------------------------------ Host allow-list
def test_remote_host_needs_allow_remote(capsys):
    from gonio.cli import main

    assert main(["explore", "--host", "0.0.0.0", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "--allow-remote" in err and "0.0.0.0" in err and len(err.strip().splitlines()) == 1, err


def test_allowed_hosts():
    assert allowed_hosts("127.0.0.1", []) == ["127.0.0.1", "localhost", "[::1]"]
    names = allowed_hosts("0.0.0.0", ["Photo.Lab", "10.0.0.7", "fe80::1"])
    assert {"127.0.0.1", "localhost", socket.gethostname().lower(), "photo.lab", "10.0.0.7", "[fe80::1]"} <= set(names)
    assert "0.0.0.0" not in names
    assert "192.168.1.4" in allowed_hosts("192.168.1.4", [])


def test_remote_server_keeps_the_host_check():
    """`--host 0.0.0.0 --allow-remote` used to answer any Host (evil.com got 200)."""
    from starlette.testclient import TestClient

    app = create_app(None, Limits(), hosts=allowed_hosts("0.0.0.0", ["photo.lab"]))
    with TestClient(app, base_url="http://127.0.0.1:8765") as c:
        r = c.get("/api/models", headers={"Host": "evil.com"})
        assert r.status_code == 400 and "--allow-host" in r.json()["detail"] and "photo.lab" in r.json()["detail"]
        for host in ("photo.lab:8765", "127.0.0.1:8765", "localhost", socket.gethostname()):
            assert c.get("/api/models", headers={"Host": host}).status_code == 200, host


def test_hosts_none_is_refused():
    with pytest.raises(TypeError, match="hosts"):
        create_app(None, Limits(), hosts=None)


# ------------------------------------------------------------------ no server paths in errors
def test_errors_name_files_relative_to_the_data_folder(tmp_path):
    data = tmp_path / "secret-location" / "data"
    (data / "sub").mkdir(parents=True)
    (data / "sub" / "broken.bsdf").write_bytes(b"tensor_file\0" + b"\x01\x00" + b"\xff\xff\xff\x7f")
    (data / "broken.binary").write_bytes(b"\x02\x00\x00\x00" * 3 + b"\0" * 64)
    app = create_app(data, Limits(), hosts=("testserver",))
    from starlette.testclient import TestClient

    with TestClient(app) as c:
        for ref in ("data:sub/broken.bsdf", "data:broken.binary", "data:nope.bsdf", "data:../x"):
            r = c.post("/api/polar", json={"bsdf": {"type": "measured", "filename": ref}})
            assert r.status_code in (400, 403), r.text
            detail = r.json()["detail"]
            assert str(tmp_path) not in detail and "secret-location" not in detail, detail
        r = c.post("/api/polar", json={"bsdf": {"type": "measured", "filename": "data:sub/broken.bsdf"}})
        assert "sub/broken.bsdf" in r.json()["detail"]
        r = c.post("/api/upload", params={"name": "mine.bsdf", "model": "measured"}, content=b"tensor_file\0\x01\x00junk",
                   headers={"content-type": "application/octet-stream"})
        assert r.status_code == 400 and "mine.bsdf" in r.json()["detail"]
        assert "/tmp" not in r.json()["detail"] and "gonio-explore-uploads" not in r.json()["detail"], r.json()
        assert c.get("/api/files").json()["data_dir"] == "data"


# ------------------------------------------------------------------ slow clients
def test_slow_header_clients_lock_no_one_out(served):
    """70 connections trickling their headers kept every other request at 503
    for 19 s. Now they hold no slot, and each is closed at its header deadline."""
    limits = Limits(header_timeout=1.5)
    s = served(limits)
    slow = []
    for _ in range(70):
        c = socket.create_connection(("127.0.0.1", s.port))
        c.sendall(b"GET /api/models HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        slow.append(c)
    try:
        t0 = time.perf_counter()
        with httpx.Client(base_url=s.url, timeout=10) as h:
            for _ in range(5):
                assert h.get("/api/models").status_code == 200
        assert time.perf_counter() - t0 < 2.0, "other clients had to wait"
        time.sleep(0.5)
        for c in slow:
            c.sendall(b"X-a: b\r\n")  # still trickling
        time.sleep(limits.header_timeout + 0.5)
        closed = 0
        for c in slow:
            c.settimeout(2)
            try:
                closed += c.recv(100) == b""
            except (ConnectionResetError, socket.timeout):
                closed += 1
        assert closed == 70, f"only {closed} of 70 slow clients were closed at the header deadline"
    finally:
        for c in slow:
            c.close()


def test_connection_bounds_make_room(served):
    """At the per-address bound the connection that waited longest for headers gives way."""
    s = served(Limits(max_connections_per_ip=20, header_timeout=30))
    idle = [socket.create_connection(("127.0.0.1", s.port)) for _ in range(40)]
    try:
        with httpx.Client(base_url=s.url, timeout=10) as h:
            assert h.get("/api/models").status_code == 200
        time.sleep(0.3)
        closed, _, _ = select.select(idle, [], [], 0.5)  # a closed connection reads as ready (EOF)
        assert len(idle) - len(closed) <= 20, f"{len(idle) - len(closed)} connections from one address stayed open"
    finally:
        for c in idle:
            c.close()


# ------------------------------------------------------------------ fairness
SPHERE = {"bsdf": {"type": "diffuse"}, "mode": "env", "res": 8, "spp": 1}


def test_heavy_requests_do_not_starve_light_ones(served, monkeypatch):
    """48 heavy sphere requests made `GET /api/models` take 21 s: waiting for a
    slot, they held every thread of the pool the light routes run on. Each
    sphere here takes 1.5 s of sleep (heavy work without the CPU noise)."""
    import numpy as np

    from gonio.explorer import views

    def slow_sphere(b, theta_i, phi_i, res, spp, mode, seed):
        time.sleep(1.5)
        return np.zeros((res, res, 3), np.float32)

    monkeypatch.setattr(views, "sphere", slow_sphere)
    s = served(Limits(max_concurrent=2, max_queue=2))
    codes, retry = [], []
    # one client for all (making 48 clients costs seconds of CPU: each builds an SSL context)
    shared = httpx.Client(base_url=s.url, timeout=120, limits=httpx.Limits(max_connections=64))

    def heavy(k):
        r = shared.post("/api/sphere", json={**SPHERE, "seed": k})
        codes.append(r.status_code)
        if r.status_code == 503:
            retry.append(r.headers.get("retry-after"))

    with shared, cf.ThreadPoolExecutor(48) as ex:
        futs = [ex.submit(heavy, k) for k in range(48)]
        time.sleep(0.5)
        with httpx.Client(base_url=s.url, timeout=30) as h:
            took = []
            for path in ("/api/models", "/api/files") * 3:
                t0 = time.perf_counter()
                assert h.get(path).status_code == 200
                took.append(time.perf_counter() - t0)
        for f in futs:
            f.result()
    # before: 6 s and more (queued behind the heavy requests for a thread); now what the machine's load adds
    took.sort()
    assert took[len(took) // 2] < 0.5 and took[-1] < 2.0, f"light requests took {took} s behind the heavy ones"
    # 2 running + 2 waiting are answered; the others are told at once to come back
    assert set(codes) == {200, 503} and 4 <= codes.count(200) <= 8, sorted(codes)
    assert all(r and int(r) > 0 for r in retry)


def test_loads_go_through_the_cap(monkeypatch, served):
    """12 concurrent roughplastic loads ran all at once (8 s each, 0.73 s alone)."""
    from gonio.explorer import app as app_mod

    running, peak, lock = [0], [0], threading.Lock()
    real = gonio.load

    def counted(d):
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
        try:
            time.sleep(0.1)
            return real(d)
        finally:
            with lock:
                running[0] -= 1

    monkeypatch.setattr(app_mod.gonio, "load", counted)
    s = served(Limits(max_concurrent=3, max_concurrent_views=3, max_queue=32))

    def one(k):
        with httpx.Client(base_url=s.url, timeout=60) as h:
            return h.post("/api/polar", json={"bsdf": {"type": "diffuse", "reflectance": 0.01 * (k + 1)}, "n": 5}).status_code

    with cf.ThreadPoolExecutor(12) as ex:
        assert list(ex.map(one, range(12))) == [200] * 12
    assert peak[0] <= 3, f"{peak[0]} loads ran at once"


# ------------------------------------------------------------------ the cache
def test_cache_bounded_by_bytes(tmp_path):
    big = tmp_path / "big.binary"
    big.write_bytes(b"\0" * 1_000_000)
    d = {"type": "blendbsdf", "bsdf_0": {"type": "merl", "filename": str(big)}, "bsdf_1": {"type": "merl", "filename": str(big)}}
    assert cost_of(d) == 2_000_000 + 3 * BASE_COST
    c = BsdfCache(Limits(cache_size=100, cache_bytes=5_000_000))
    for k in range(10):
        c.put(f"k{k}", object(), 2_000_000)
        assert c.nbytes <= 5_000_000
    assert len(c) == 2 and c.get("k9") is not None and c.get("k0") is None
    c.put("huge", object(), 6_000_000)  # alone over the bound: not kept
    assert c.get("huge") is None and len(c) == 2
    c2 = BsdfCache(Limits(cache_size=3, cache_bytes=10**12))
    for k in range(5):
        c2.put(f"k{k}", object(), 1)
    assert len(c2) == 3


def test_server_cache_stays_in_bounds(tmp_path):
    """Distinct blends of two measured files: the cache's bytes stay under its bound."""
    data = tmp_path / "data"
    data.mkdir()
    gonio.measured.write_merl(gonio.load({"type": "roughconductor", "alpha": 0.2}), data / "a.binary")
    size = (data / "a.binary").stat().st_size
    limits = Limits(cache_bytes=3 * size)
    app = create_app(data, limits, hosts=("testserver",))
    from starlette.testclient import TestClient

    with TestClient(app) as c:
        for k in range(4):
            blend = {"type": "blendbsdf", "weight": 0.1 * (k + 1), "bsdf_0": {"type": "merl", "filename": "data:a.binary"},
                     "bsdf_1": {"type": "merl", "filename": "data:a.binary"}}
            assert c.post("/api/polar", json={"bsdf": blend, "n": 5}).status_code == 200
            assert app.state.server.cache.nbytes <= limits.cache_bytes
    assert len(app.state.server.cache) == 1
