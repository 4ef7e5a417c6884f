"""The wheel `maturin build` makes installs into a clean virtual environment
(no site packages of this one) and works there: load, eval, plot, check, and
the `gonio` command.

The build reuses the release build of `make build` (same target folder), and
pip its cache, so the cost is mostly installing numpy, scipy and matplotlib.
"""

import os
import shutil
import subprocess
import sys
import venv

import pytest

from conftest import REPO

SMOKE = r"""
import numpy as np, gonio
b = gonio.load({"type": "roughconductor", "alpha": 0.3, "material": "Au"})
f = b.eval(np.array([[0, 0, 1.0]]), np.array([[0.6, 0, 0.8]]))
assert f.shape == (1, 3) and np.all(f > 0), f
d = gonio.load({"type": "diffuse", "reflectance": 0.5}).eval([0, 0, 1], [0, 0, 1])
assert np.allclose(d, 0.5 / np.pi), d
fig = gonio.plot.lobe(b, out="lobe.png")
rep = gonio.check(b, only=["finite", "reciprocity", "weight"], samples=2000, consistency_samples=2000, plots=False)
assert rep.passed, rep
print("smoke ok", gonio.__version__, gonio.__file__)
"""


def _maturin():
    m = shutil.which("maturin") or os.path.join(os.path.dirname(sys.executable), "maturin")
    if not os.path.exists(m):
        pytest.skip("maturin is not installed (make build installs it)")
    return m


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheels")
    r = subprocess.run([_maturin(), "build", "--release", "--quiet", "--interpreter", sys.executable, "--out", str(out)], cwd=REPO,
                       capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    wheels = list(out.glob("gonio-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_wheel_installs_and_works_in_a_clean_venv(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=False, with_pip=True)
    py = env_dir / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = f"{env_dir / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", str(wheel)],
                       capture_output=True, text=True, env=env, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    # this checkout must not be what runs: the installed package is
    r = subprocess.run([str(py), "-c", SMOKE], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "smoke ok" in r.stdout and str(env_dir) in r.stdout, r.stdout
    assert (tmp_path / "lobe.png").read_bytes()[:4] == b"\x89PNG"
    r = subprocess.run([str(env_dir / "bin" / "gonio"), "--version"], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("gonio "), (r.stdout, r.stderr)
    r = subprocess.run([str(env_dir / "bin" / "gonio"), "check", '{"type": "diffuse"}', "--quick", "--only", "finite,weight"],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, (r.stdout, r.stderr)
    # the extras are declared but not installed by a plain install
    r = subprocess.run([str(py), "-c", "import importlib.util as u; print(u.find_spec('fastapi'), u.find_spec('mitsuba'))"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.stdout.split() == ["None", "None"], r.stdout
