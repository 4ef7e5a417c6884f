"""Renders that end (issue #19): a hard path-length bound, Ctrl-C within about
a second as KeyboardInterrupt (Python and the CLI), films too large refused
before any work. Each render runs in a subprocess so that a hang fails the
test (timeout) instead of stopping the suite."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import gonio
import pytest
from render_common import camera, rgb

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def mirror_sphere(w=4, h=4, spp=1):
    """The camera inside a perfect mirror sphere, no depth bound, no Russian roulette."""
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": -1, "rr_depth": 10**12},
        "sensor": camera(w=w, h=h, spp=spp, origin=(0, -0.5, 0), target=(0, 0, 0)),
        "light": {"type": "point", "position": [0, 0.3, 0], "intensity": rgb(1.0)},
        "ball": {"type": "sphere", "radius": 2.0, "bsdf": {"type": "conductor"}},
    }


def run(code, timeout):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=ENV)


def test_unbounded_path_in_a_mirror_sphere_ends():
    # Before the bound, this render never ended. Its paths stop after MAX_PATH_DEPTH
    # (1024) bounces; a mirror's delta lobe gets no light sample, so the image is black.
    code = f"import gonio, json; img = gonio.render(json.loads({json.dumps(json.dumps(mirror_sphere()))})); print(float(abs(img).max()))"
    r = run(code, timeout=60)
    assert r.returncode == 0, r.stderr
    assert float(r.stdout.strip()) == 0.0


def _interrupt(cmd, scene_setup=""):
    """Start `cmd` (which prints 'ready' before its long render), SIGINT it 1 s later;
    return (seconds from the signal to the exit, return code, stderr)."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        assert p.stdout.readline().strip() == "ready", p.stderr.read()
        time.sleep(1.0)
        assert p.poll() is None, "the render ended before it was interrupted: " + p.stderr.read()
        t = time.monotonic()
        p.send_signal(signal.SIGINT)
        p.wait(timeout=20)
        return time.monotonic() - t, p.returncode, p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_ctrl_c_stops_a_python_render():
    big = mirror_sphere(w=64, h=64, spp=1 << 16)
    code = (
        "import gonio, json, sys\n"
        f"scene = json.loads({json.dumps(json.dumps(big))})\n"
        "print('ready', flush=True)\n"
        "gonio.render(scene)\n"
        "print('finished', file=sys.stderr)\n"
    )
    dt, rc, err = _interrupt([sys.executable, "-c", code])
    assert "KeyboardInterrupt" in err, err
    assert "panic" not in err.lower() and "finished" not in err, err
    assert rc != 0
    assert dt < 1.5, f"the render took {dt:.2f} s to stop after SIGINT"


def test_ctrl_c_stops_a_cli_render(tmp_path):
    xml = tmp_path / "mirror.xml"
    xml.write_text(
        """<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="-1"/><integer name="rr_depth" value="1000000000000"/></integrator>
  <sensor type="perspective"><transform name="to_world"><lookat origin="0,-0.5,0" target="0,0,0" up="0,0,1"/></transform>
    <film type="hdrfilm"><integer name="width" value="64"/><integer name="height" value="64"/></film>
    <sampler type="independent"><integer name="sample_count" value="65536"/></sampler></sensor>
  <shape type="sphere"><float name="radius" value="2"/><bsdf type="conductor"/></shape>
  <emitter type="point"><point name="position" x="0" y="0.3" z="0"/></emitter>
</scene>"""
    )
    out = tmp_path / "out.exr"
    code = "import sys; from gonio.cli import main; print('ready', flush=True); sys.exit(main(sys.argv[1:]))"
    dt, rc, err = _interrupt([sys.executable, "-c", code, "render", str(xml), "-o", str(out), "-q"])
    assert rc == 130, (rc, err)
    assert "interrupted" in err and "Traceback" not in err and "panic" not in err.lower(), err
    assert dt < 1.5, f"the CLI took {dt:.2f} s to stop after SIGINT"
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_a_film_too_large_is_refused_before_rendering():
    d = {"type": "scene", "sensor": camera(w=32768, h=32768, spp=1), "ball": {"type": "sphere"}}
    t = time.monotonic()
    with pytest.raises(ValueError, match=r"32768 × 32768 pixels is more than the limit of 134217728 pixels"):
        gonio.render(d)
    assert time.monotonic() - t < 5
