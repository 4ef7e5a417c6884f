"""The command line's layout: `gonio --version`, `python -m gonio`, and one
module of gonio.cli per command, named after it."""

import importlib
import pkgutil
import subprocess
import sys

import gonio
import gonio.cli


def test_version_and_python_m_gonio():
    for cmd in ([sys.executable, "-m", "gonio", "--version"], [sys.executable, "-m", "gonio.cli", "--version"]):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip() == f"gonio {gonio.__version__}"


def test_one_module_per_command(capsys):
    modules = {m.name for m in pkgutil.iter_modules(gonio.cli.__path__)} - {"__main__"}
    assert modules == set(gonio.cli.COMMANDS)
    for name in gonio.cli.COMMANDS:
        mod = importlib.import_module(f"gonio.cli.{name}")
        assert callable(mod.add_parser) and callable(mod.run), name
    assert gonio.cli.main(["models"]) == 0
    assert "roughconductor" in capsys.readouterr().out
