"""The explorer: its server (numbers against closed forms, hardening) and
its page in a real browser (Debian's Chromium driven by Playwright)."""

from __future__ import annotations

import base64
import json
import math
import os
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest

fastapi = pytest.importorskip("fastapi", reason="the explorer needs fastapi (make test installs it: the [explore] extra)")
uvicorn = pytest.importorskip("uvicorn")
httpx = pytest.importorskip("httpx")

import gonio
from gonio.explorer import Limits, create_app
from gonio.explorer.files import Files, Forbidden

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
MEASURED = SHARED / "data" / "measured"
CHROMIUM = "/usr/bin/chromium"
OCTET = {"content-type": "application/octet-stream"}  # the one body type /api/upload takes
CHROME_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


def file_models():
    """(model, parameter) of every model that reads a file."""
    return [(m["name"], p["name"]) for m in gonio.models() for p in m["params"] if p["kind"] == "file"]


class Server:
    """uvicorn serving an explorer app on a free loopback port, in a thread."""

    def __init__(self, app):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}"
        self.server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        self.thread.start()
        t0 = time.time()
        while not self.server.started:
            if time.time() - t0 > 20:
                raise RuntimeError("the explorer server did not start")
            time.sleep(0.02)

    def stop(self):
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    """A data folder with a measured file (when shared/ has one), a subfolder,
    and a symlink leading out of it; a secret file outside."""
    root = tmp_path_factory.mktemp("explore")
    data = root / "data"
    (data / "sub").mkdir(parents=True)
    secret = root / "secret.txt"
    secret.write_text("not for the browser")
    (data / "sub" / "note.txt").write_text("inside")
    os.symlink(secret, data / "escape.bsdf")
    os.symlink(root, data / "up")
    if MEASURED.is_dir():
        for f in sorted(MEASURED.glob("*.bsdf"))[:2]:
            shutil.copy(f, data / f.name)
    return data


@pytest.fixture(scope="module")
def server(data_dir):
    s = Server(create_app(data_dir, Limits(max_upload=4 * 1024 * 1024)))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def http(server):
    with httpx.Client(base_url=server.url, timeout=30) as c:
        yield c


# ------------------------------------------------------------------ numbers
def test_polar_of_diffuse_is_rho_over_pi(http):
    r = http.post("/api/polar", json={"bsdf": {"type": "diffuse", "reflectance": [0.2, 0.5, 0.8]}, "theta_i": 30, "n": 181})
    assert r.status_code == 200, r.text
    d = r.json()
    f = np.array(d["f"], dtype=float)
    a = np.array(d["angle"])
    assert not d["full"] and a[0] == -90 and a[-1] == 90
    inner = np.abs(a) < 89.9
    np.testing.assert_allclose(f[inner], np.broadcast_to(np.array([0.2, 0.5, 0.8]) / math.pi, f[inner].shape), rtol=1e-5)


def test_polar_delta_lobes_of_a_dielectric(http):
    """Mirror at +θi with the Fresnel reflectance, refraction at 180° − θt with Snell's angle."""
    eta, ti = 1.5, 40.0
    d = http.post("/api/polar", json={"bsdf": {"type": "dielectric", "int_ior": eta, "ext_ior": 1.0}, "theta_i": ti, "phi_i": 33}).json()
    assert d["full"]
    by_angle = sorted(d["deltas"], key=lambda x: x["angle"])
    refl = min(by_angle, key=lambda x: abs(x["angle"] - ti))
    assert abs(refl["angle"] - ti) < 0.05
    R = float(gonio.fresnel.dielectric(math.cos(math.radians(ti)), eta))
    assert abs(refl["energy"][0] - R) < 2e-3
    tt = math.degrees(math.asin(math.sin(math.radians(ti)) / eta))
    assert any(abs(x["angle"] - (180 - tt)) < 0.05 for x in d["deltas"]), d["deltas"]


def test_albedo_of_diffuse_and_conductor(http):
    d = http.post("/api/albedo", json={"bsdf": {"type": "diffuse", "reflectance": 0.7}, "n_theta": 5, "spp": 256}).json()
    np.testing.assert_allclose(np.array(d["total"]), 0.7, rtol=1e-5)  # cosine sampling: every weight is ρ
    d = http.post("/api/albedo", json={"bsdf": {"type": "conductor", "material": "Au"}, "n_theta": 4, "spp": 64}).json()
    eta, k = gonio.materials.metal("Au")
    th = np.radians(d["theta"])
    np.testing.assert_allclose(np.array(d["total"]), gonio.fresnel.conductor(np.cos(th), eta, k), rtol=1e-4)


def test_glass_energy_is_energy_everywhere(http):
    """Smooth BK7: the explorer's δ energies and albedo are shares of energy, the numbers
    gonio.plot/the gallery show (the same `_plotbase.delta_lobes`) and gonio.albedo(importance=True)
    integrates; the radiance-mode weight T/η² comes beside them, labelled."""
    from gonio import _plotbase

    bk7 = {"type": "dielectric", "int_ior": "bk7"}
    b = gonio.load(bk7)
    d = http.post("/api/polar", json={"bsdf": bk7, "theta_i": 45, "n": 91}).json()
    wi = np.array([math.sin(math.radians(45)), 0, math.cos(math.radians(45))])
    lib = _plotbase.delta_lobes(b, wi)
    assert len(d["deltas"]) == len(lib) == 2
    for dl in d["deltas"]:
        w, e = min(lib, key=lambda x: np.abs(x[0] - dl["wi"]).max())
        np.testing.assert_allclose(dl["energy"], e, rtol=1e-6)
    refl = next(x for x in d["deltas"] if x["wi"][2] > 0)
    tran = next(x for x in d["deltas"] if x["wi"][2] < 0)
    # R + T = 1 (lossless), R is Fresnel's, and the radiance weight is T/η²
    eta = float(gonio.materials.ior("bk7")) / float(gonio.materials.ior("air"))  # Mitsuba's default ext_ior is air
    assert abs(refl["energy"][0] + tran["energy"][0] - 1) < 1e-5
    assert abs(refl["energy"][0] - float(gonio.fresnel.dielectric(math.cos(math.radians(45)), eta))) < 2e-3
    assert abs(tran["radiance"][0] - tran["energy"][0] / eta**2) < 1e-4
    a = http.post("/api/albedo", json={"bsdf": bk7, "n_theta": 4, "spp": 64}).json()
    np.testing.assert_allclose(np.array(a["total"]), 1.0, atol=1e-5)
    ref = gonio.albedo(b, [0, 0, 1], importance=True, component="all")
    assert abs(a["total"][0][0] - float(np.asarray(ref.value)[0])) < 1e-5


def test_rough_glass_albedo_agrees_with_gonio_albedo(http):
    """roughdielectric: the page's estimate within its error bar of gonio.albedo(importance=True)."""
    if "roughdielectric" not in {m["name"] for m in gonio.models()}:
        pytest.skip("roughdielectric is not registered")
    rd = {"type": "roughdielectric", "distribution": "ggx", "alpha": 0.3}
    a = http.post("/api/albedo", json={"bsdf": rd, "n_theta": 2, "spp": 4096}).json()
    ref = gonio.albedo(gonio.load(rd), [0, 0, 1], importance=True, component="all")
    lum = float(np.asarray(ref.value) @ [0.2126, 0.7152, 0.0722])
    got = float(np.asarray(a["total"][0]) @ [0.2126, 0.7152, 0.0722])
    assert 0 < a["err"][0] < 0.02
    assert abs(got - lum) < a["err"][0] + 2 * float(np.max(ref.error)), (got, lum, a["err"][0])


def test_subsurface_entry_is_not_drawn_as_a_direction(http):
    """subsurface's transmitted δ is light entering the medium (it leaves elsewhere): flagged."""
    if "subsurface" not in {m["name"] for m in gonio.models()}:
        pytest.skip("subsurface is not registered")
    d = http.post("/api/polar", json={"bsdf": {"type": "subsurface"}, "theta_i": 30, "n": 91}).json()
    enters = [x for x in d["deltas"] if x["enters"]]
    assert len(enters) == 1 and enters[0]["wi"][2] < 0
    assert not any(x["enters"] for x in d["deltas"] if x["wi"][2] > 0)
    glass = http.post("/api/polar", json={"bsdf": {"type": "dielectric"}, "theta_i": 30, "n": 91}).json()
    assert not any(x["enters"] for x in glass["deltas"])


def test_slice_of_diffuse_and_horizon(http):
    d = http.post("/api/slice", json={"bsdf": {"type": "diffuse", "reflectance": 1.0}, "phi_d": 0, "n": 16}).json()
    f = d["f"]
    # at φd = 0 a pair with θh + θd ≥ 90° has wi below the horizon: no value
    for i, th in enumerate(d["theta_h"]):
        for j, td in enumerate(d["theta_d"]):
            if th + td < 89:
                assert abs(f[i][j][0] - 1 / math.pi) < 1e-5
            elif th + td > 91:
                assert f[i][j][0] is None


def test_fresnel_curves(http):
    d = http.post("/api/fresnel", json={"interface": {"kind": "dielectric", "eta": "bk7"}, "n": 91}).json()
    eta = gonio.materials.ior("bk7")
    assert abs(d["curves"]["R (unpolarized)"][0] - ((eta - 1) / (eta + 1)) ** 2) < 1e-6
    brewster = next(m for m in d["marks"] if m["label"] == "Brewster")["theta"]
    assert abs(brewster - math.degrees(math.atan(eta))) < 1e-6
    inside = http.post("/api/fresnel", json={"interface": {"kind": "dielectric", "eta": 1.5}, "inside": True, "n": 91}).json()
    crit = next(m for m in inside["marks"] if m["label"] == "critical")["theta"]
    assert abs(crit - math.degrees(math.asin(1 / 1.5))) < 1e-6
    past = [r for t, r in zip(inside["theta"], inside["curves"]["R (unpolarized)"]) if t > crit + 0.5]
    assert past and all(abs(r - 1) < 1e-9 for r in past)  # total internal reflection
    # from a BSDF's own parameters
    d = http.post("/api/fresnel", json={"bsdf": {"type": "conductor", "material": "Cu"}, "n": 11}).json()
    np.testing.assert_allclose(d["f0"], gonio.materials.metal_f0("Cu"), rtol=1e-6)
    d = http.post("/api/fresnel", json={"bsdf": {"type": "diffuse"}}).json()
    assert d["available"] is False and "diffuse" in d["message"]


def test_sphere_point_light_is_rho_cos(http):
    res = 33  # odd: a pixel at the centre, whose normal is the camera axis
    d = http.post("/api/sphere", json={"bsdf": {"type": "diffuse", "reflectance": 0.5}, "theta_i": 60, "phi_i": 0, "res": res}).json()
    img = np.frombuffer(base64.b64decode(d["rgb"]), dtype="<f4").reshape(res, res, 3)
    assert abs(img[res // 2, res // 2, 0] - 0.5 * math.cos(math.radians(60))) < 2e-3
    assert np.isnan(img[0, 0]).all()  # outside the sphere
    # every pixel: ρ max(n·L, 0) with n the sphere's normal there (x right, y up, z toward the camera)
    for phi in (0, 90):
        d = http.post("/api/sphere", json={"bsdf": {"type": "diffuse", "reflectance": 0.5}, "theta_i": 60, "phi_i": phi, "res": res}).json()
        img = np.frombuffer(base64.b64decode(d["rgb"]), dtype="<f4").reshape(res, res, 3)[..., 0]
        x = (np.arange(res) + 0.5) / res * 2 - 1
        X, Y = np.meshgrid(x, -x)
        inner = X**2 + Y**2 < 0.8
        n = np.stack([X, Y, np.sqrt(np.clip(1 - X**2 - Y**2, 0, 1))], -1)
        want = 0.5 * np.maximum(n @ gonio.geometry.spherical(math.radians(60), math.radians(phi)), 0)
        assert np.median(np.abs(img - want)[inner]) < 5e-3, (phi, d["engine"])
    env = http.post("/api/sphere", json={"bsdf": {"type": "conductor"}, "mode": "env", "res": 16, "spp": 2}).json()
    e = np.frombuffer(base64.b64decode(env["rgb"]), dtype="<f4")
    assert np.nanmax(e) > 0.1


# ------------------------------------------------------------------ hardening
def test_openapi_schema(http):
    s = http.get("/openapi.json").json()
    for p in ("/api/models", "/api/polar", "/api/lobe", "/api/slice", "/api/albedo", "/api/fresnel", "/api/sphere", "/api/check", "/api/upload", "/api/files"):
        assert p in s["paths"], p
    assert s["components"]["schemas"]["PolarReq"]["properties"]["n"]["maximum"] == 2049
    assert http.get("/docs").status_code == 404  # Swagger's page would load scripts from a CDN


@pytest.mark.parametrize("path,body", [
    ("/api/polar", {"n": 100000}),
    ("/api/lobe", {"n_theta": 1000}),
    ("/api/slice", {"n": 4096}),
    ("/api/albedo", {"spp": 10**7}),
    ("/api/sphere", {"res": 4096}),
    ("/api/sphere", {"spp": 10**5}),
    ("/api/polar", {"theta_i": 1e30}),
])
def test_work_caps(http, path, body):
    r = http.post(path, json={"bsdf": {"type": "diffuse"}, **body})
    assert r.status_code == 422, r.text


def test_oversized_bodies_rejected(http, server):
    big = b'{"bsdf": {"type": "diffuse", "pad": "' + b"x" * 400_000 + b'"}}'
    r = http.post("/api/polar", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413
    # without a Content-Length (chunked): counted while it streams
    r = http.post("/api/polar", content=iter([big[i:i + 65536] for i in range(0, len(big), 65536)]), headers={"content-type": "application/json"})
    assert r.status_code == 413
    r = http.post("/api/upload", params={"name": "x.bsdf", "model": "diffuse"}, content=b"\0" * (5 * 1024 * 1024), headers=OCTET)
    assert r.status_code == 413


def test_bad_requests_name_the_problem(http):
    r = http.post("/api/polar", json={"bsdf": {"type": "diffuse", "reflectance": 2}})
    assert r.status_code == 400 and "reflectance" in r.json()["detail"]
    r = http.post("/api/polar", json={"bsdf": {"type": "difuse"}})
    assert r.status_code == 400 and "diffuse" in r.json()["detail"]
    r = http.post("/api/polar", json={"bsdf": {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": "/etc/passwd"}}})
    assert r.status_code == 403 and "reflectance" in r.json()["detail"]
    r = http.post("/api/upload", params={"name": "x.bsdf", "model": "diffuse"}, content=b"abc", headers=OCTET)
    assert r.status_code == 400 and "file parameter" in r.json()["detail"]


def test_cors_closed(http, server):
    r = http.options("/api/polar", headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST", "Access-Control-Request-Headers": "content-type"})
    assert "access-control-allow-origin" not in r.headers
    r = http.post("/api/polar", json={"bsdf": {"type": "diffuse"}}, headers={"Origin": "http://evil.example"})
    assert r.status_code == 403 and not any(k.lower().startswith("access-control-") for k in r.headers)


def test_foreign_host_names_refused(http):
    """DNS rebinding: a page of another site reaching the loopback server sends its own Host."""
    r = http.get("/api/models", headers={"Host": "evil.example:8765"})
    assert r.status_code == 400 and "Host" in r.json()["detail"]
    assert http.get("/api/models", headers={"Host": "localhost"}).status_code == 200


def test_files_stay_inside_the_data_folder(data_dir):
    f = Files(data_dir, Limits())
    assert f.resolve_data("sub/note.txt").read_text() == "inside"
    for bad in ["../secret.txt", "sub/../../secret.txt", "/etc/passwd", str(data_dir / "sub" / "note.txt"), "escape.bsdf", "up/secret.txt", "sub\\..\\..\\secret.txt", "no/such.bsdf", "sub", "a\0b"]:
        with pytest.raises(Forbidden):
            f.resolve_data(bad)
    for bad in ["/etc/passwd", "file:///etc/passwd", "upload:../../x", "upload:0123456789abcdef0123.bsdf", 5]:
        with pytest.raises(Forbidden):
            f.resolve_ref(bad, "filename")
    names = [e["name"] for e in f.listing()]
    assert "sub/note.txt" in names and "escape.bsdf" not in names and not any(n.startswith("up/") for n in names)
    # a file parameter in a nested BSDF is resolved too; any other path is refused
    if file_models():
        model, param = file_models()[0]
        nesting = [m["name"] for m in gonio.models() if m["nested"] or any(q["kind"] == "bsdf" for q in m["params"])]
        if nesting:
            with pytest.raises(Forbidden):
                f.resolve_bsdf({"type": nesting[0], "a": {"type": model, param: "data:../secret.txt"}})
        with pytest.raises(Forbidden):
            f.resolve_bsdf({"type": model, param: "/etc/passwd"})


def test_files_listing_api(http):
    d = http.get("/api/files").json()
    names = [e["name"] for e in d["files"]]
    assert "sub/note.txt" in names and "escape.bsdf" not in names


@pytest.mark.skipif(not file_models(), reason="no model with a file parameter in this build (the measured models come with the 'measured' branch)")
def test_file_models_through_the_api(http, data_dir):
    model, param = file_models()[0]
    for ref in ["data:../secret.txt", "data:escape.bsdf", "data:up/secret.txt", "/etc/passwd", "data:/etc/passwd"]:
        r = http.post("/api/polar", json={"bsdf": {"type": model, param: ref}})
        assert r.status_code == 403, (ref, r.text)
    r = http.post("/api/upload", params={"name": "junk.bsdf", "model": model, "param": param}, content=b"tensor_file\0 this is not one", headers=OCTET)
    assert r.status_code == 400 and "junk.bsdf" in r.json()["detail"]
    assert not any(u["name"] == "junk.bsdf" for u in http.get("/api/files").json()["uploads"])


@pytest.mark.skipif(not file_models() or not MEASURED.is_dir(), reason="needs a measured model and shared/data/measured")
def test_measured_file_and_upload(http):
    model, param = next((m, p) for m, p in file_models() if m in ("measured",)) if any(m == "measured" for m, _ in file_models()) else file_models()[0]
    name = sorted(MEASURED.glob("*.bsdf"))[0].name
    r = http.post("/api/polar", json={"bsdf": {"type": model, param: "data:" + name}, "theta_i": 30})
    assert r.status_code == 200, r.text
    assert max(max(v) for v in r.json()["f"] if v) > 0
    up = http.post("/api/upload", params={"name": name, "model": model, "param": param}, content=(MEASURED / name).read_bytes(), headers=OCTET)
    assert up.status_code == 200, up.text
    r2 = http.post("/api/polar", json={"bsdf": {"type": model, param: up.json()["ref"]}, "theta_i": 30})
    assert r2.json()["f"] == r.json()["f"]


ENDPOINTS = ["/api/polar", "/api/lobe", "/api/slice", "/api/albedo", "/api/sphere", "/api/fresnel", "/api/check"]


def _random_value(rng, p):
    pick = rng.integers(6)
    if pick == 0:
        return float(rng.choice([np.nan, np.inf, -np.inf, -1e30, 1e30]))
    if pick == 1:
        return rng.choice(["", "bk7", "data:../../etc/passwd", "x" * 300, "Au"])
    if pick == 2:
        return [float(x) for x in rng.uniform(-2, 5, size=rng.integers(0, 5))]
    if pick == 3:
        return {"type": rng.choice(["rgb", "checkerboard", "bitmap", "diffuse"]), "value": float(rng.uniform(-1, 2))}
    if p["kind"] in ("float", "int", "rgb", "ior"):
        return float(rng.uniform(p["min"] - 1, p["max"] + 1))
    if p["kind"] == "enum":
        return str(rng.choice(p["options"] + ["nope"]))
    return bool(rng.integers(2))


def test_no_server_error_for_any_request(http):
    """Random dictionaries, values and view arguments (in and out of range, NaN,
    wrong kinds, file-like strings) against every endpoint: never a 5xx."""
    rng = np.random.default_rng(7)
    models = gonio.models()
    seen = set()
    for k in range(70):
        m = models[rng.integers(len(models))]
        bsdf = {"type": m["name"] if rng.random() > 0.05 else "nope"}
        for p in m["params"]:
            if rng.random() < 0.5 and k % 5:  # every fifth: the model's defaults
                bsdf[p["name"]] = _random_value(rng, p)
        if rng.random() < 0.1:
            bsdf["unknown_param"] = 1
        path = ENDPOINTS[k % (len(ENDPOINTS) - 1)] if k % 25 != 1 else "/api/check"
        if path == "/api/check":
            bsdf["unknown_param"] = 1  # its error path only: a real check takes seconds (tested below)
        body = {"bsdf": bsdf}
        for key in ("theta_i", "phi_i", "n", "n_theta", "n_phi", "res", "spp", "phi_d", "mode"):
            if rng.random() < 0.25 and k % 5:
                body[key] = rng.choice([-5, 0, 3, 45.5, 89.9, 1e9, "abc", None])
        if path == "/api/fresnel" and rng.random() < 0.5:
            body = {"interface": {"kind": rng.choice(["dielectric", "conductor", "x"]), "eta": _random_value(rng, {"kind": "float", "min": 0, "max": 3}), "k": [1, 2, 3]}}
        r = http.post(path, content=json.dumps(body), headers={"content-type": "application/json"})
        assert r.status_code < 500, (path, body, r.text)
        seen.add(r.status_code)
    assert 200 in seen and (400 in seen or 422 in seen)


def test_check_table_of_a_diffuse(http):
    # the page's test below checks the same dictionary: the server answers it from its cache
    d = http.post("/api/check", json={"bsdf": {"type": "diffuse"}}, timeout=120).json()
    assert d["available"] and d["rows"]
    assert all(r["verdict"].lower() in ("pass", "skip") for r in d["rows"]), d["rows"]
    assert {r["name"] for r in d["rows"]} >= {"reciprocity", "energy", "chi2"}


def test_many_clients_at_once(server):
    import concurrent.futures as cf

    def one(i):
        with httpx.Client(base_url=server.url, timeout=60) as c:
            return c.post("/api/lobe", json={"bsdf": {"type": "diffuse", "reflectance": 0.01 * i}, "theta_i": i}).status_code

    with cf.ThreadPoolExecutor(12) as ex:
        assert list(ex.map(one, range(16))) == [200] * 16


def test_cli_binds_loopback_and_prints_its_url():
    p = subprocess.Popen([sys.executable, "-m", "gonio.cli", "explore", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        assert line.startswith("gonio explorer: http://127.0.0.1:"), line
        url = line.split()[2]
        r = httpx.get(url, timeout=10)
        assert r.status_code == 200 and "gonio explorer" in r.text
        host, port = url.split("//")[1].rstrip("/").split(":")
        # bound to loopback only: another local address of this machine is refused
        conns = [c for c in (subprocess.run(["ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True).stdout.split("\n")) if c.strip()] if shutil.which("ss") else []
        for c in conns:
            assert "127.0.0.1:" + port in c
    finally:
        p.terminate()
        p.wait(10)


def test_cli_rejects_a_bad_data_folder(tmp_path):
    r = subprocess.run([sys.executable, "-m", "gonio.cli", "explore", "--data", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "nope" in r.stderr and "Traceback" not in r.stderr


# ------------------------------------------------------------------ in a browser
@pytest.fixture(scope="module")
def browser():
    pw_api = pytest.importorskip("playwright.sync_api")
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium; make test does)")
    pw = pw_api.sync_playwright().start()
    try:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROME_ARGS)
    except Exception as e:  # pragma: no cover - depends on the machine
        pw.stop()
        pytest.skip(f"Chromium cannot be started here: {e}")
    yield b
    b.close()
    pw.stop()


@pytest.fixture
def page(browser, server):
    ctx = browser.new_context(viewport={"width": 1500, "height": 1000}, accept_downloads=True)
    pg = ctx.new_page()
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.base = server.url
    yield pg
    ctx.close()
    assert not errors, errors


def open_page(pg, hash_=""):
    pg.goto(pg.base + "/" + hash_)
    pg.wait_for_selector('body[data-ready="1"]', timeout=20000)
    settle(pg)


def settle(pg, refined=True):
    """Every view current (busy "0"); with `refined`, also the refinement done (full grids, rendered sphere)."""
    js = "window.gonioExplorer.idle && document.body.dataset.busy === '0'"
    if refined:
        js += " && document.body.dataset.refining !== '1'"
    pg.wait_for_function(js, timeout=30000)


def state_of(pg):
    return pg.evaluate("JSON.parse(JSON.stringify(window.gonioExplorer.state))")


def polar_data(pg):
    return pg.evaluate("window.gonioExplorer.data.polar")


def choose_model(pg, name):
    pg.select_option("#model-select", name)
    settle(pg)


def set_range(pg, selector, value):
    pg.eval_on_selector(selector, "(e, v) => { e.value = v; e.dispatchEvent(new Event('input', {bubbles: true})); e.dispatchEvent(new Event('change', {bubbles: true})); }", value)
    settle(pg)


def test_page_lists_every_model(page):
    requested = []
    page.on("request", lambda r: requested.append(r.url))
    open_page(page)
    # every asset from this server: no CDN, no other site
    assert requested and all(u.startswith(page.base + "/") or u.startswith(("data:", "blob:")) for u in requested), requested
    options = page.eval_on_selector_all("#model-select option", "os => os.map(o => o.value)")
    assert options == [m["name"] for m in gonio.models()]
    for v in ("polar", "lobe", "sphere", "albedo", "slice", "fresnel"):
        assert page.is_visible(f"#view-{v}")
    assert page.title() == "gonio explorer"


def test_slider_changes_the_lobe(page):
    open_page(page)
    names = [m["name"] for m in gonio.models()]
    if "roughconductor" in names:
        choose_model(page, "roughconductor")
        before = polar_data(page)[0]["f"]
        lobe0 = page.evaluate("window.gonioExplorer.data.lobe[0].f")
        path0 = page.get_attribute("#view-polar path.curve", "d")
        set_range(page, '#params [data-param="alpha"] input[type=range]', 0.5)
        after = polar_data(page)[0]["f"]
        assert page.get_attribute("#view-polar path.curve", "d") != path0
        assert max(v[1] for v in after) < max(v[1] for v in before)  # rougher: lower peak
        assert page.evaluate("window.gonioExplorer.data.lobe[0].f") != lobe0
    else:
        # this build's only float slider: a dielectric's relative IOR (optional: tick it first)
        choose_model(page, "dielectric")
        page.check('#params [data-param="eta"] input[type=checkbox]')
        settle(page)
        set_range(page, '#params [data-param="eta"] input[type=range]', 2.5)
        d = polar_data(page)[0]
        R = float(gonio.fresnel.dielectric(math.cos(math.radians(45)), 2.5))
        refl = min(d["deltas"], key=lambda x: abs(x["angle"] - 45))
        assert abs(refl["energy"][0] - R) < 2e-3
        assert "δ" in page.text_content("#view-polar svg")
    # the 3D lobe was recomputed for the new parameters too
    assert page.evaluate("window.gonioExplorer.data.lobe[0].label") == page.evaluate("window.gonioExplorer.data.polar[0].label")
    # a colour picker changes a diffuse lobe: ρ/π per channel
    choose_model(page, "diffuse")
    page.fill('#params [data-param="reflectance"] input[type=color]', "#ff8000")
    settle(page)
    f = polar_data(page)[0]["f"][180]
    want = np.array([1.0, ((128 / 255 + 0.055) / 1.055) ** 2.4, 0.0]) / math.pi
    np.testing.assert_allclose(f, want, atol=2e-3)
    lobe = page.evaluate("window.gonioExplorer.data.lobe[0].f[0][0]")
    np.testing.assert_allclose(lobe, want, atol=2e-3)


def test_incident_angle(page):
    open_page(page)
    choose_model(page, "conductor")
    set_range(page, "#theta-i", 20)
    d = polar_data(page)[0]
    assert abs(d["deltas"][0]["angle"] - 20) < 0.05
    assert state_of(page)["theta_i"] == 20
    # dragging on the light pad: its right edge is φi = 0, grazing
    box = page.locator("#light-pad").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + 10, steps=3)  # toward the top: φi = 90°
    page.mouse.up()
    settle(page)
    s = state_of(page)
    assert abs(s["phi_i"] - 90) < 1 and s["theta_i"] > 60
    # dragging on the lit sphere: its centre is overhead
    c = page.locator("#view-sphere canvas").first.bounding_box()
    page.mouse.move(c["x"] + c["width"] / 2 + 1, c["y"] + c["height"] / 2)
    page.mouse.down()
    page.mouse.up()
    settle(page)
    assert state_of(page)["theta_i"] < 3


def test_compare_two_bsdfs(page):
    open_page(page)
    choose_model(page, "diffuse")
    n0 = len(state_of(page)["mats"])
    page.click("#add-mat")
    settle(page)
    choose_model(page, "dielectric" if "roughconductor" not in [m["name"] for m in gonio.models()] else "roughconductor")
    page.check("#toggle-diff")
    settle(page)
    s = state_of(page)
    assert len(s["mats"]) == n0 + 1
    colors = page.eval_on_selector_all("#view-polar path.curve", "ps => ps.map(p => p.getAttribute('stroke'))")
    assert len(colors) == n0 + 1 and len(set(colors)) == n0 + 1
    assert page.locator("#view-polar .legend span").count() == n0 + 1
    diff = page.evaluate("window.gonioExplorer.data.diff")
    assert diff and len(diff["diff"]) == len(diff["angle"])
    # solo: only one curve left
    page.locator("#mat-list li").nth(0).locator("button", has_text="solo").click()
    settle(page)
    assert page.locator("#view-polar path.curve").count() == 1
    # hide it again: the other curves come back
    page.locator("#mat-list li").nth(0).locator("button", has_text="solo").click()
    page.locator("#mat-list li").nth(0).locator("input[type=checkbox]").uncheck()
    settle(page)
    assert page.locator("#view-polar path.curve").count() == n0


@pytest.mark.skipif(not file_models() or not MEASURED.is_dir(), reason="needs a model with a file parameter (the 'measured' branch) and shared/data/measured")
def test_measured_file_in_the_page(page, data_dir):
    model, param = next(((m, p) for m, p in file_models() if m == "measured"), file_models()[0])
    open_page(page)
    choose_model(page, model)
    name = sorted(MEASURED.glob("*.bsdf"))[0].name
    page.select_option(f'#params [data-param="{param}"] select', "data:" + name)
    settle(page)
    d = polar_data(page)[0]
    assert max(max(v) for v in d["f"] if v) > 0
    # and upload one
    page.set_input_files(f'#params [data-param="{param}"] input[type=file]', str(MEASURED / name))
    page.wait_for_function(f"window.gonioExplorer.state.mats[window.gonioExplorer.state.sel].bsdf['{param}'].startsWith('upload:')", timeout=30000)
    settle(page)
    assert polar_data(page)[0]["f"] == d["f"]


def test_export_png_and_csv(page, tmp_path):
    open_page(page)
    choose_model(page, "diffuse")
    with page.expect_download() as dl:
        page.click("#view-polar button[data-export=png]")
    p = tmp_path / "polar.png"
    dl.value.save_as(p)
    head = p.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", head[16:24])
    assert w == 880 and h >= 500 + 2 * 18  # the 440 × 250 plot at 2x, its legend below
    with page.expect_download() as dl:
        page.click("#view-sphere button[data-export=png]")
    dl.value.save_as(tmp_path / "sphere.png")
    assert (tmp_path / "sphere.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with page.expect_download() as dl:
        page.click("#view-polar button[data-export=csv]")
    dl.value.save_as(tmp_path / "polar.csv")
    rows = (tmp_path / "polar.csv").read_text().strip().split("\n")
    n = len(state_of(page)["mats"])
    assert rows[0].startswith("material,theta_i_deg") and len(rows) == 1 + 361 * n


def test_state_survives_a_shared_url(page, browser):
    open_page(page)
    choose_model(page, "diffuse")
    page.click("#add-mat")
    settle(page)
    choose_model(page, "conductor")
    page.select_option('#params [data-param="material"] select', "Cu")
    set_range(page, "#theta-i", 33)
    page.check("#opt-log")
    page.uncheck("#toggle-albedo")
    settle(page)
    url, s = page.url, state_of(page)
    assert "#" in url and json.loads(unquote(url.split("#", 1)[1]))["theta_i"] == 33
    svg = page.inner_html("#view-polar svg")
    other = browser.new_page()
    try:
        other.goto(url)
        other.wait_for_selector('body[data-ready="1"]')
        settle(other)
        assert state_of(other) == s
        assert other.inner_html("#view-polar svg") == svg
        assert other.is_hidden("#view-albedo") and other.is_checked("#opt-log")
        assert other.input_value("#theta-i") == "33"
        assert "Cu" in other.inner_text("#mat-list")
    finally:
        other.close()


def throttle(pg, bytes_per_s):
    """Chromium's network throttling (DevTools): answers' bodies arrive over seconds; None lifts it."""
    cdp = pg.context.new_cdp_session(pg)
    cdp.send("Network.enable")
    cdp.send("Network.emulateNetworkConditions", {"offline": False, "latency": 0, "uploadThroughput": -1,
                                                  "downloadThroughput": bytes_per_s or -1})


def state_answer(pg, quality):
    """A matcher of /api/state requests of `quality` (for expect_response: fired when the headers arrive)."""
    return lambda r: r.url.endswith("/api/state") and json.loads(r.request.post_data)["quality"] == quality


def move_light(pg, theta):
    pg.eval_on_selector("#theta-i", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input', {bubbles: true})); }", theta)


def test_an_answer_cut_off_by_an_input_is_not_kept(page):
    """#20: an input aborts the refinement while a /api/state answer's body is still arriving. The page
    kept that cut-off answer as an empty one under the state's key, and once idle drew the state's
    views without the material (test_state_survives_a_shared_url failed so under load)."""
    open_page(page)
    throttle(page, 200_000)  # a full answer (about 1 MB) takes seconds
    with page.expect_response(state_answer(page, "full"), timeout=30000):
        move_light(page, 30)  # its preview, then the refinement's full answers
    page.check("#opt-log")  # aborts the refinement: the full answers' bodies are still arriving
    throttle(page, None)
    settle(page)
    shown = [m["visible"] for m in state_of(page)["mats"]]
    polar = polar_data(page)
    assert len(polar) == sum(shown) and all(len(d["angle"]) == 361 for d in polar), [(d["label"], len(d["angle"])) for d in polar]


def test_an_answer_is_kept_under_the_state_it_was_asked_for(page):
    """#20: the light moves while the previous state's answers are arriving. The page filed them under
    the new state's key and drew them, busy "0", as the new state's views."""
    open_page(page)
    throttle(page, 200_000)
    with page.expect_response(state_answer(page, "preview"), timeout=30000):
        move_light(page, 30)
    move_light(page, 20)  # while the answers for 30° arrive
    settle(page, refined=False)  # the refinement's full answers take seconds: the previews are on screen
    shown, polar = polar_data(page), []
    for d in shown:
        m = next(m for m in state_of(page)["mats"] if m["color"] == d["color"])
        polar.append(page.evaluate("""async (b) => (await (await fetch('/api/state', {method: 'POST', headers: {'Content-Type': 'application/json'},
            body: JSON.stringify({bsdf: b, theta_i: 20, phi_i: 0, views: ['polar'], quality: 'preview'})})).json()).polar""", m["bsdf"]))
    throttle(page, None)
    assert shown and all(len(d["angle"]) == 181 for d in shown)
    for d, want in zip(shown, polar):
        assert d["f"] == want["f"], d["label"]


def test_readout_under_the_cursor(page):
    open_page(page)
    choose_model(page, "diffuse")
    box = page.locator("#view-polar svg").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] * 0.3)
    text = page.inner_text("#view-polar .readout")
    assert "θo = 0" in text or "θo = 1" in text
    assert "f = (" in text


def test_check_table_in_the_page(page):
    open_page(page)
    choose_model(page, "diffuse")
    page.check("#toggle-check")
    settle(page)
    page.click("#view-check button >> text=Run the checks")
    page.wait_for_selector("#view-check table.check", timeout=120000)
    verdicts = page.eval_on_selector_all("#view-check table.check td:nth-child(2)", "ts => ts.map(t => t.textContent.toLowerCase())")
    assert verdicts and all(v in ("pass", "skip") for v in verdicts)


def test_readout_on_the_3d_lobe(page):
    open_page(page)
    choose_model(page, "diffuse")
    box = page.locator("#view-lobe canvas").bounding_box()
    done = False
    for fy in (0.68, 0.6, 0.5, 0.4, 0.3):  # the surface's centre is drawn at 68 % of the height
        for fx in (0.5, 0.45, 0.55, 0.4, 0.6):
            page.mouse.move(box["x"] + box["width"] * fx, box["y"] + box["height"] * fy)
            if "f = (" in page.inner_text("#view-lobe .readout"):
                done = True
                break
        if done:
            break
    text = page.inner_text("#view-lobe .readout")
    assert "viewer θo" in text and "f = (" in text


def test_busy_flag_and_a_coalesced_drag(page):
    """busy is "1" from an input until every view is current; 30 moves 16 ms apart send far fewer
    state requests than moves (one cycle in flight, the newest state next), and the page ends on
    the last move's state."""
    open_page(page)
    sent, live = [], {"now": 0, "max": 0}

    def start(r):
        if r.url.endswith("/api/state"):
            sent.append(r.url)
            live["now"] += 1
            live["max"] = max(live["max"], live["now"])

    def end(r):
        if r.url.endswith("/api/state"):
            live["now"] -= 1

    page.on("request", start)
    page.on("requestfinished", end)
    page.on("requestfailed", end)
    busy = page.evaluate("""() => { const e = document.querySelector('#theta-i'); e.value = 12; e.dispatchEvent(new Event('input', {bubbles: true}));
                                    return document.body.dataset.busy; }""")
    assert busy == "1"
    settle(page, refined=False)
    n0 = len(sent)
    page.evaluate("""async () => { const e = document.querySelector('#theta-i');
        for (let i = 0; i < 30; i++) { e.value = 30 + i; e.dispatchEvent(new Event('input', {bubbles: true})); await new Promise((r) => setTimeout(r, 16)); } }""")
    settle(page)
    mats = len(state_of(page)["mats"])
    # one cycle in flight at a time (one request per material; a refinement is aborted first), so
    # moves that come while it runs are merged into the next: fewer requests than moves × materials
    assert live["max"] <= 2 * mats, live
    assert len(sent) - n0 < 30 * mats, f"{len(sent) - n0} state requests for 30 moves of {mats} materials"
    assert state_of(page)["theta_i"] == 59
    # the views show the last move's state, not an older one
    m = state_of(page)["mats"][0]["bsdf"]
    want = httpx.post(page.base + "/api/state", json={"bsdf": m, "theta_i": 59, "views": ["polar"], "quality": "full"}).json()["polar"]["f"]
    assert polar_data(page)[0]["f"] == want


def test_page_defects_fixed(page, data_dir):
    """File menus by format, a failing material's sphere cleared with the reason, "abc" refused,
    A/B labels refreshed, uploads named by file, copy dictionary, normalized scale, θh/θd plots."""
    if "merl" not in {m["name"] for m in gonio.models()} or not hasattr(gonio.measured, "write_merl"):
        pytest.skip("merl or write_merl missing")
    merl = data_dir / "made.binary"
    if not merl.exists():
        gonio.measured.write_merl(gonio.load({"type": "diffuse", "reflectance": 0.4}), str(merl))
    open_page(page)
    choose_model(page, "merl")
    st = state_of(page)
    assert st["mats"][st["sel"]]["bsdf"]["filename"] == "data:made.binary"  # not the first file of the folder
    opts = page.eval_on_selector_all('#params [data-param="filename"] select option', "os => os.map(o => o.textContent)")
    assert all(o.endswith(".binary") or o.startswith(("choose", "no ")) for o in opts), opts
    # a material that fails: its sphere is cleared and says why
    page.evaluate("""() => { const s = window.gonioExplorer.state; s.mats[s.sel].bsdf = {type: 'roughconductor', alpha: 0.2, material: 'nope'};
                             location.hash = '#' + encodeURIComponent(JSON.stringify(s)); }""")
    settle(page)
    cap = page.inner_text("#view-sphere figure:nth-child(1) figcaption") + page.inner_text("#view-sphere figure:nth-child(2) figcaption")
    assert "nope" in cap, cap
    # "abc" as α is refused visibly; the dictionary keeps its value
    choose_model(page, "diffuse")
    choose_model(page, "roughconductor")
    num = '#params [data-param="alpha"] input[type=number]'
    before = state_of(page)["mats"][state_of(page)["sel"]]["bsdf"].get("alpha")
    # what a typed "abc" leaves in a number input: an empty value (the browser drops what does not parse)
    page.eval_on_selector(num, "e => { e.value = 'abc'; e.dispatchEvent(new Event('change', {bubbles: true})); }")
    assert page.eval_on_selector(num, "e => e.classList.contains('invalid') && !!e.validationMessage")
    assert "refused" in page.inner_text("#mat-error")
    assert state_of(page)["mats"][state_of(page)["sel"]]["bsdf"].get("alpha") == before
    # A/B menus follow a parameter edit without a reload
    set_range(page, '#params [data-param="alpha"] input[type=range]', 0.37)
    assert any("alpha 0.37" in o for o in page.eval_on_selector_all("#view-diff select option", "os => os.map(o => o.textContent)"))
    # copy dictionary, normalized scale, θh/θd plots
    page.click("#copy-dict")
    assert abs(json.loads(page.evaluate("window.gonioExplorer.copied"))["alpha"] - 0.37) < 1e-3  # the slider's step
    page.check("#opt-norm")
    settle(page)
    assert "its own scale" in page.text_content("#view-polar svg")
    assert page.eval_on_selector_all("#view-slice .hd-plots svg path", "ps => ps.length") >= 2
    # an upload is named by its file name (a small tabulated table: a MERL file is 35 MB)
    if "tabulated" not in {m["name"] for m in gonio.models()}:
        return
    from gonio import microsurface as ms

    tab = data_dir.parent / "tiny-table.gbtf"
    ms.measure_brdf(ms.heightfield("gaussian", 32, alpha=0.3, corr=1.5, seed=1), {"type": "mirror"}, str(tab), n=3, rays=2000)
    choose_model(page, "tabulated")
    page.set_input_files('#params [data-param="filename"] input[type=file]', str(tab))
    page.wait_for_function("(window.gonioExplorer.state.mats[window.gonioExplorer.state.sel].bsdf.filename || '').startsWith('upload:')", timeout=30000)
    settle(page)
    assert "tiny-table.gbtf" in page.inner_text("#mat-list li.sel")


def test_no_sideways_scroll_on_a_phone(browser, server):
    ctx = browser.new_context(viewport={"width": 390, "height": 844})
    pg = ctx.new_page()
    try:
        pg.base = server.url
        open_page(pg)
        assert pg.evaluate("document.documentElement.scrollWidth") <= 390
    finally:
        ctx.close()


def test_saved_fit_json_and_a_fit_from_the_page(http, tmp_path):
    """/api/fit-json reads what `gonio fit` saves (fit-io's fit_params); /api/fit fits a measurement
    made from a known BSDF and the fit reproduces it (validation RMS small)."""
    d = {"type": "roughconductor", "alpha": 0.3, "material": "Cu"}
    r = http.post("/api/fit-json", json={"data": {"params": d, "model": "roughconductor"}, "name": "report.json"})
    assert r.status_code == 200, r.text
    assert r.json()["bsdf"] == d
    bad = http.post("/api/fit-json", json={"data": [1, 2], "name": "nope.json"})
    assert bad.status_code == 400 and "nope.json" in bad.json()["detail"]
    if not (hasattr(gonio, "fit") and "merl" in {m["name"] for m in gonio.models()}):
        pytest.skip("gonio.fit or merl missing")
    r = http.post("/api/fit", json={"bsdf": {"type": "diffuse", "reflectance": 0.4}, "model": "diffuse", "lobes": 1}, timeout=300)
    assert r.status_code == 200, r.text
    f = r.json()
    np.testing.assert_allclose(gonio.load(f["bsdf"]).eval(np.array([[0, 0, 1.0]]), np.array([[0.3, 0, 0.954]]))[0], 0.4 / math.pi, rtol=0.02)
    assert f["validation_rms"] < 0.01


# ------------------------------------------------------------------ rendered views: lit object, envmaps, busy server
FOV, DIST = 30.0, 4.5  # the object's camera (gonio.explorer.scene), restated: the framing is tested, not copied


def uv_sphere_obj(n_lat=48, n_lon=96) -> str:
    """A unit sphere as an OBJ with vertex normals (an independent mesh writer)."""
    lines, faces = [], []
    for i in range(n_lat + 1):
        t = math.pi * i / n_lat
        for j in range(n_lon):
            p = 2 * math.pi * j / n_lon
            v = (math.sin(t) * math.cos(p), math.cos(t), math.sin(t) * math.sin(p))
            lines.append("v %.6f %.6f %.6f" % v)
            lines.append("vn %.6f %.6f %.6f" % v)
    for i in range(n_lat):
        for j in range(n_lon):
            a, b = i * n_lon + j + 1, i * n_lon + (j + 1) % n_lon + 1
            c, d = a + n_lon, b + n_lon
            faces += [f"f {a}//{a} {c}//{c} {d}//{d}", f"f {a}//{a} {d}//{d} {b}//{b}"]
    return "\n".join(lines + faces) + "\n"


def assert_mean(v, want):
    """The pixels' mean is `want` within 3 standard errors (path tracing with MIS is not exact per sample)."""
    v = np.asarray(v, float)[..., 0].ravel()  # one channel: r = g = b here, not independent
    assert abs(v.mean() - want) < 3 * v.std() / math.sqrt(v.size) + 1e-5 and v.std() < 0.3 * want, (v.mean(), v.std(), v.size)


def _image(d):
    return np.frombuffer(base64.b64decode(d["rgb"]), dtype="<f4").reshape(d["height"], d["width"], 3)


def _upload(http, name, data, kind):
    return http.post("/api/upload", params={"name": name, "kind": kind}, content=data, headers=OCTET)


@pytest.fixture(scope="module")
def scene_uploads(http, tmp_path_factory):
    """A unit-sphere OBJ and a constant envmap of radiance 0.25 (EXR), uploaded."""
    d = tmp_path_factory.mktemp("scene")
    gonio.render.write_image(np.full((8, 16, 3), 0.25, np.float32), d / "grey.exr")
    mesh = _upload(http, "ball.obj", uv_sphere_obj().encode(), "mesh")
    env = _upload(http, "grey.exr", (d / "grey.exr").read_bytes(), "envmap")
    assert mesh.status_code == 200 and env.status_code == 200, (mesh.text, env.text)
    return {"mesh": mesh.json()["ref"], "envmap": env.json()["ref"], "exr": d / "grey.exr"}


def test_lit_object_is_rho_cos_and_framed(http, scene_uploads):
    """A diffuse unit sphere (mesh) lit along the camera axis by a distant light of irradiance π:
    radiance ρ·cos at every pixel it covers (convex: nothing else reaches it), black around it; it
    fills the disc of half-angle asin(1/D) of a camera at distance D (the mesh scaled into the unit sphere)."""
    w = h = 121
    r = http.post("/api/object", json={"bsdf": {"type": "diffuse", "reflectance": 0.5}, "theta_i": 0, "mesh": scene_uploads["mesh"],
                                       "width": w, "height": h, "spp": 4})
    assert r.status_code == 200, r.text
    img = _image(r.json())[..., 0]
    assert abs(img[h // 2, w // 2] - 0.5) < 5e-3
    # where the pixel's ray meets the unit sphere, ρ·(n·view); the camera on +z, y up, fov 30° vertical
    t = math.tan(math.radians(FOV / 2))
    y, x = np.mgrid[0:h, 0:w]
    d = np.stack([((x + 0.5) / w * 2 - 1) * t, (1 - (y + 0.5) / h * 2) * t, -np.ones_like(x, float)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.array([0, 0, DIST])
    b = d @ o
    disc = b**2 - (DIST**2 - 1)
    hit = disc > 0
    tt = -b - np.sqrt(np.where(hit, disc, 0))
    n = o + tt[..., None] * d
    want = np.where(hit, 0.5 * np.maximum(n[..., 2], 0), 0)
    inner = hit & (n[..., 2] > 0.2)  # away from the silhouette's partly covered pixels
    assert np.median(np.abs(img - want)[inner]) < 5e-3
    assert abs((img > 0.01).sum() - (want > 0.01).sum()) < 0.03 * (want > 0.01).sum()
    assert img[b**2 - (DIST**2 - 1.05**2) < 0].max() == 0  # black beyond the silhouette's pixels


def test_lit_object_and_sphere_under_a_user_envmap(http, scene_uploads):
    """White furnace: under a constant envmap L = 0.25, a diffuse ρ = 0.5 sphere (the sphere view's, and the
    mesh of the lit object) has radiance ρ·L = 0.125 everywhere; the object's background is the envmap."""
    bsdf = {"type": "diffuse", "reflectance": 0.5}
    s = http.post("/api/sphere", json={"bsdf": bsdf, "mode": "env", "envmap": scene_uploads["envmap"], "res": 32, "spp": 4}).json()
    img = np.frombuffer(base64.b64decode(s["rgb"]), dtype="<f4").reshape(32, 32, 3)
    assert "gonio.render" in s["engine"] and np.isnan(img[0, 0]).all()
    x = (np.arange(32) + 0.5) / 32 * 2 - 1
    inner = np.add.outer(x**2, x**2) < 0.85  # pixels whose box filter's samples all hit the sphere
    assert_mean(img[inner], 0.125)
    o = http.post("/api/object", json={"bsdf": bsdf, "mode": "env", "envmap": scene_uploads["envmap"], "mesh": scene_uploads["mesh"],
                                       "width": 40, "height": 30, "spp": 2}).json()
    img = _image(o)
    assert_mean(img[11:19, 16:24], 0.125)  # inside the ball
    assert np.abs(img[:3, :3] - 0.25).max() < 1e-4  # the envmap behind it
    # the default object (the torus knot) and the studio: something lit, nothing invalid
    k = _image(http.post("/api/object", json={"bsdf": {"type": "roughconductor"}, "mode": "env", "width": 32, "height": 24, "spp": 1}).json())
    assert np.isfinite(k).all() and k.max() > 0.1


def test_bad_meshes_and_envmaps_are_named(http, data_dir):
    """The core's parsers judge an upload: its error names the file the user chose and the line."""
    bad = _upload(http, "tri.obj", b"v 0 0 0\nv 1 0 0\n# only two\nf 1 2 3\n", "mesh")
    assert bad.status_code == 400 and "tri.obj" in bad.json()["detail"] and "line 4" in bad.json()["detail"], bad.text
    assert "gonio-explore-uploads" not in bad.json()["detail"]
    png = _upload(http, "sky.png", b"\x89PNG\r\n\x1a\n" + b"\0" * 40, "envmap")
    assert png.status_code == 400 and "sky.png" in png.json()["detail"], png.text
    wrong = _upload(http, "sky.jpg", b"x", "envmap")
    assert wrong.status_code == 400 and ".exr" in wrong.json()["detail"]
    assert not any(f["name"] in ("tri.obj", "sky.png", "sky.jpg") for f in http.get("/api/files").json()["uploads"])
    # a file of the data folder that is no mesh: a 400 naming it, relative to the folder
    (data_dir / "sub" / "note.obj").write_text("v 0 0\n")
    r = http.post("/api/object", json={"bsdf": {"type": "diffuse"}, "mesh": "data:sub/note.obj", "width": 8, "height": 8})
    assert r.status_code == 400 and "sub/note.obj" in r.json()["detail"] and "/tmp" not in r.json()["detail"], r.text
    assert http.post("/api/object", json={"bsdf": {"type": "diffuse"}, "mesh": "data:../secret.txt"}).status_code == 403


def test_superseded_object_render_is_skipped(http):
    http.post("/api/state", json={"bsdf": {"type": "diffuse"}, "views": ["polar"], "quality": "preview", "client": "pg-obj", "seq": 7})
    r = http.post("/api/object", json={"bsdf": {"type": "diffuse"}, "width": 8, "height": 8, "client": "pg-obj", "seq": 6})
    assert r.status_code == 409 and "superseded" in r.json()["detail"]
    assert http.post("/api/object", json={"bsdf": {"type": "diffuse"}, "width": 8, "height": 8, "client": "pg-obj", "seq": 7}).status_code == 200


def test_lit_object_and_envmap_in_the_page(page, tmp_path, scene_uploads):
    """The lit object view renders the edited material, refines it pass by pass, and takes an uploaded
    OBJ; a bad OBJ or envmap is refused in the page with the core's message and the default stays;
    an uploaded envmap lights the sphere."""
    open_page(page, "#" + json.dumps({"mats": [{"bsdf": {"type": "diffuse", "reflectance": 0.5}, "color": "#d1495b", "visible": True}],
                                      "views": {"object": True, "lobe": False, "albedo": False, "fresnel": False, "slice": False}}))
    O = page.evaluate("({passes: window.gonioExplorer.data.object.passes, n: window.gonioExplorer.data.object.n, w: window.gonioExplorer.data.object.w})")
    assert O["passes"] == 13 and O["n"] == 12 and O["w"] == 240, O
    assert "torus knot" in page.text_content("#view-object figcaption")
    # a bad OBJ: the message of the core's parser, naming the file and line; the mesh stays the default
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\n# only two\nf 1 2 3\n")
    page.set_input_files('#view-object input[data-upload=mesh]', str(tmp_path / "tri.obj"))
    page.wait_for_selector('#view-object [data-status=mesh]:not([hidden])', timeout=20000)
    msg = page.text_content('#view-object [data-status=mesh]')
    assert "tri.obj" in msg and "line 4" in msg, msg
    assert state_of(page)["object"]["mesh"] is None
    # a good one: rendered, named in the caption
    (tmp_path / "ball.obj").write_text(uv_sphere_obj(12, 24))
    page.set_input_files('#view-object input[data-upload=mesh]', str(tmp_path / "ball.obj"))
    page.wait_for_function("(window.gonioExplorer.state.object.mesh || '').startsWith('upload:')", timeout=20000)
    settle(page)
    assert "ball.obj" in page.text_content("#view-object figcaption")
    # the sphere under an uploaded envmap (the white furnace: ρ·L = 0.125 over the sphere); chosen
    # before the sphere's lighting is, so that the studio's passes are not waited for
    (tmp_path / "bad.hdr").write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 4\n\x01")
    page.set_input_files('#view-sphere input[data-upload=envmap]', str(tmp_path / "bad.hdr"))
    page.wait_for_selector('#view-sphere [data-status=envmap]:not([hidden])', timeout=20000)
    assert "bad.hdr" in page.text_content('#view-sphere [data-status=envmap]') and state_of(page)["envmap"] is None
    page.set_input_files('#view-sphere input[data-upload=envmap]', str(scene_uploads["exr"]))
    page.wait_for_function("(window.gonioExplorer.state.envmap || '').startsWith('upload:')", timeout=20000)
    page.select_option('#view-sphere select[aria-label="sphere lighting"]', "env")
    settle(page)
    assert "grey.exr" in page.text_content("#view-sphere .readout")
    S = page.evaluate("(() => { const S = window.gonioExplorer.data.sphere[0]; return {res: S.res, v: Array.from(S.sum).map((v) => v / S.passes)}; })()")
    n = S["res"]
    v = np.array([np.nan if x is None else x for x in S["v"]], float).reshape(n, n, 3)
    x = (np.arange(n) + 0.5) / n * 2 - 1
    inner = np.add.outer(x**2, x**2) < 0.85
    assert_mean(v[inner], 0.125)


def test_busy_server_is_retried_not_an_error(page):
    """A 503 (the server's queue is full) is sent again after Retry-After while the page says "busy";
    the views then show the state, and no material is marked as failing."""
    open_page(page)
    refused = {"n": 0}

    def busy_twice(route):
        if refused["n"] < 2:
            # first without Retry-After (the page's own backoff, 0.25 s), then with it (1 s)
            refused["n"] += 1
            route.fulfill(status=503, headers={"Content-Type": "application/json", **({"Retry-After": "1"} if refused["n"] == 2 else {})},
                          body=json.dumps({"detail": "the server is busy (test); try again in a moment"}))
        else:
            route.continue_()

    page.route("**/api/state", busy_twice)
    set_range_now = "() => { const e = document.querySelector('#theta-i'); e.value = 21; e.dispatchEvent(new Event('input', {bubbles: true})); }"
    page.evaluate(set_range_now)
    page.wait_for_selector("#server-busy:not([hidden])", timeout=5000)
    assert "busy" in page.text_content("#server-busy") and page.evaluate("document.body.dataset.busy") == "1"
    settle(page)
    assert refused["n"] == 2 and page.evaluate("window.gonioExplorer.retries") >= 2
    assert page.is_hidden("#server-busy") and page.evaluate("window.gonioExplorer.errors.size") == 0
    assert page.is_hidden("#mat-error")
    m = state_of(page)["mats"][0]["bsdf"]
    want = httpx.post(page.base + "/api/state", json={"bsdf": m, "theta_i": 21, "views": ["polar"], "quality": "full"}).json()["polar"]["f"]
    assert polar_data(page)[0]["f"] == want
