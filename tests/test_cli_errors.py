"""Bad input on the command line: for every command, one line on stderr that
names the argument or file and what is wrong, exit status 2, no traceback;
output files are whole or absent (temporary file, then rename)."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from gonio.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "examples" / "brushed_metal.xml"


@pytest.fixture()
def files(tmp_path):
    (tmp_path / "bad.py").write_text("def broken(:\n")
    (tmp_path / "raises.py").write_text("import math\n\nX = 1\nraise RuntimeError('boom while importing')\n")
    (tmp_path / "makes.py").write_text("class B:\n    def __init__(self):\n        raise ValueError('no')\n")
    (tmp_path / "bad.json").write_text('{"type": "diffuse"')
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "afile").write_text("not a folder")
    (tmp_path / "adir.png").mkdir()
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\n# only two\nf 1 2 3\n")
    (tmp_path / "obj_scene.xml").write_text(
        '<scene version="3.0.0">\n<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/>'
        '<integer name="height" value="4"/></film></sensor>\n'
        '<shape type="obj"><string name="filename" value="tri.obj"/></shape>\n</scene>\n')
    (tmp_path / "cut.bsdf").write_bytes(b"tensor_file\0" + bytes([1, 0]) + struct.pack("<I", 1) + b"\x05\x00thet")
    return tmp_path


# (argv, fragments the one-line error must contain); {d} is the fixture folder
CASES = [
    (["models", "difuse"], ["unknown BSDF type 'difuse'", "'diffuse'"]),
    (["plot", "lobe", '{"type": "diffuse"', "-o", "{d}/x.png"], ["not valid JSON"]),
    (["plot", "lobe", '{"type": "diffuse", "reflectance": 2}', "-o", "{d}/x.png"], ["'reflectance'", "[0, 1]"]),
    (["plot", "lobe", "diffuse", "-o", "{d}/x.txt"], ["x.txt", ".png, .svg or .pdf"]),
    (["plot", "lobe", "diffuse", "-o", "{d}/none/x.png"], ["x.png", "does not exist"]),
    (["plot", "lobe", "diffuse", "-o", "{d}/afile/x.png"], ["x.png", "afile", "is a file, not a folder"]),
    (["plot", "lobe", "diffuse", "-o", "{d}/adir.png"], ["adir.png", "is a folder, not a file"]),
    (["plot", "lobe", "diffuse", "-o", "{d}/x.png", "--size", "10xq"], ["--size", "1000x320"]),
    (["render", "{d}/missing.xml", "-o", "{d}/x.png"], ["missing.xml"]),
    (["render", "{d}/obj_scene.xml", "-o", "{d}/x.png"], ["tri.obj", "line 4", "out of range"]),
    (["render", str(SCENE), "-o", "{d}/x.jpg"], ["x.jpg", ".exr", ".png"]),
    (["render", str(SCENE), "-o", "{d}/none/x.png"], ["-o", "none", "does not exist"]),
    (["render", str(SCENE), "-o", "{d}/afile/x.png"], ["-o", "afile", "is a file, not a folder"]),
    (["render", str(SCENE), "-o", "{d}/adir.png"], ["-o", "adir.png", "is a folder, not a file"]),
    (["render", str(SCENE), "-o", "{d}/x.png", "-D", "nope=1"], ["-D nope", "no parameter of that name"]),
    (["render", str(SCENE), "-o", "{d}/x.png", "--spp", "0"], ["--spp", "at least 1"]),
    (["render", str(SCENE), "-o", "{d}/x.png", "-D", "spp"], ["-D spp", "NAME=VALUE"]),
    (["check", "{d}/bad.py:B"], ["bad.py", "line 1"]),
    (["check", "{d}/raises.py:B"], ["raises.py", "line 4", "RuntimeError", "boom while importing"]),
    (["check", "{d}/makes.py:B"], ["makes.py", "making 'B'", "line 3", "ValueError"]),
    (["check", "{d}/makes.py:Nope"], ["makes.py", "defines no 'Nope'"]),
    (["check", "{d}/bad.json"], ["bad.json", "not valid JSON", "line 1"]),
    (["check", "{d}/list.json"], ["list.json", "JSON dictionary"]),
    (["check", "[1, 2]"], ["JSON dictionary"]),
    (["check", "{d}/none.json"], ["none.json", "no such file"]),
    (["plot", "lobe", "[1, 2]", "-o", "{d}/x.png"], ["JSON dictionary"]),
    (["plot", "lobe", "{d}/bad.json", "-o", "{d}/x.png"], ["bad.json", "not valid JSON", "line 1"]),
    (["plot", "lobe", "{d}/list.json", "-o", "{d}/x.png"], ["list.json", "JSON dictionary"]),
    (["check", '{"type": 1}'], ["'type'", "string"]),
    (["check", '{"type": "diffuse"}', "--grid", "5xq"], ["--grid", "50x101"]),
    (["check", '{"type": "diffuse"}', "--only", "nope"], ["unknown check 'nope'"]),
    (["fit", "{d}/none.bsdf", "-m", "diffuse"], ["none.bsdf", "no such file"]),
    (["fit", "{d}/cut.bsdf", "-m", "diffuse"], ["cut.bsdf", "field count at byte 14", "more than 24 bytes can hold"]),
    (["fit", "{d}/cut.bsdf", "-m", "difuse"], ["unknown BSDF type 'difuse'"]),
    (["fit", "{d}/cut.bsdf", "-m", "diffuse", "--fixed", "alpha"], ["--fixed", "NAME=VALUE"]),
    (["fit", "{d}/cut.bsdf", "-m", "diffuse", "-o", "{d}/afile"], ["-o/--output", "afile", "not a folder"]),
    (["fit", "{d}/cut.bsdf", "-m", "diffuse", "--samples", "0"], ["--samples", "at least 1"]),
    (["explore", "--data", "{d}/none"], ["--data", "none", "no such folder"]),
    (["explore", "--data", "{d}/afile"], ["--data", "afile", "not a folder"]),
    (["explore", "--port", "70000"], ["--port", "65535"]),
    (["demo", "--out", "{d}/afile"], ["afile", "not a folder"]),
]


@pytest.mark.parametrize("argv,says", CASES, ids=[" ".join(a[:2]) + f" #{k}" for k, (a, _) in enumerate(CASES)])
def test_bad_input_is_one_line_and_exit_2(files, capsys, argv, says):
    argv = [a.replace("{d}", str(files)) for a in argv]
    cwd = os.getcwd()
    os.chdir(files)  # relative file names in scenes resolve beside the scene anyway; outputs stay here
    try:
        rc = main(argv)
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert rc == 2, (argv, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"gonio {argv[0]}: error: "), err
    for s in says:
        assert s in lines[0], (s, lines[0])
    assert not list(files.glob("x.*")), "no output file is left for a failed command"


def test_a_real_process_prints_no_traceback(files):
    """The installed entry point (a separate interpreter): exit status 2, one line."""
    script = Path(sys.executable).with_name("gonio")
    for cmd in ([str(script)] if script.exists() else []) + [[sys.executable, "-m", "gonio.cli"]]:
        cmd = cmd if isinstance(cmd, list) else [cmd]
        r = subprocess.run(cmd + ["check", f"{files}/raises.py:B"], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and "Traceback" not in r.stderr, (cmd, r.stderr)
        assert r.stderr.strip().count("\n") == 0 and "raises.py: line 4" in r.stderr, r.stderr


def test_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["nope"])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_failed_write_leaves_no_file_and_names_the_target(files, capsys):
    """The output path is a folder: the render's rename fails; the error names the
    path asked for, and no temporary file stays behind."""
    (files / "out.png").mkdir()
    rc = main(["render", str(SCENE), "-o", str(files / "out.png"), "--spp", "1", "-q"])
    err = capsys.readouterr().err
    assert rc == 2 and "out.png" in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in files.iterdir() if p.name.startswith(".")) == [], "temporary files left"


def test_fit_report_files_are_written_whole(files, capsys):
    """A report file that cannot be replaced (a folder of that name): exit 2 naming it,
    no temporary file left; the report files that could be written are complete."""
    import importlib

    F = importlib.import_module("gonio.fit")
    from gonio._atomic import write_text

    (files / "busy.md").mkdir()
    with pytest.raises(OSError) as e:
        write_text(files / "busy.md", "table")
    assert "busy.md" in str(e.value) and str(e.value.filename).endswith("busy.md")
    assert [p.name for p in files.iterdir() if p.name.startswith(".busy")] == []
    F._atomic_text(files / "ok.md", "x" * 100_000)
    assert (files / "ok.md").read_text() == "x" * 100_000


def test_one_parser_for_a_bsdf_argument(files):
    """gonio.load, `gonio check` and `gonio plot` read a BSDF argument with one function
    (gonio._bsdf.bsdf_dict): the same dictionary from JSON text, a JSON file and a saved fit,
    and the same message for JSON that does not parse."""
    import json

    import gonio
    from gonio.cli import check as cli_check, plot as cli_plot

    d = {"type": "roughconductor", "alpha": 0.3, "material": "Au"}
    (files / "mat.json").write_text(json.dumps(d))
    (files / "report.json").write_text(json.dumps({"model": "roughconductor", "params": d, "loss": 0.1}))
    for arg in (json.dumps(d), str(files / "mat.json"), str(files / "report.json")):
        assert gonio.load(arg).params == gonio.load(d).params, arg
        assert cli_check._parse_input(arg) == ("dict", d), arg
        assert cli_plot._item(arg, "lobe") == d, arg
    msgs = []
    for call in (gonio.load, cli_check._parse_input, lambda t: cli_plot._item(t, "lobe")):
        with pytest.raises(ValueError) as e:
            call(str(files / "bad.json"))
        msgs.append(str(e.value))
    assert len(set(msgs)) == 1 and "bad.json: not valid JSON" in msgs[0] and "line 1" in msgs[0], msgs
    with pytest.raises(FileNotFoundError, match="nope.json: no such file"):
        gonio.load(str(files / "nope.json"))
