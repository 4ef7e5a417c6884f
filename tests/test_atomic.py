"""Outputs are whole or absent (issue #19, data loss): concurrent writers of
one path, the files' mode, full disks and read-only folders (the error names
the file asked for), temporaries removed on errors, Ctrl-C and SIGTERM and
swept when a killed writer left them, and the folders of `gonio demo` and
`gonio fit` built aside and moved into place."""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import gonio
from gonio import _atomic
from gonio.cli import main

GONIO = [sys.executable, "-m", "gonio.cli"]


def leftovers(folder: Path) -> list[str]:
    """Temporaries (ours and the Rust writers') anywhere under `folder`."""
    return sorted(p.name for p in folder.rglob(".*") if _atomic.TMP_MARK in p.name or p.name.endswith(".tmp"))


@pytest.fixture
def umask():
    """Set a umask for the test, restore the old one after."""
    old = os.umask(0o022)
    os.umask(old)
    yield lambda m: os.umask(m)
    os.umask(old)


# ---------------------------------------------------------------- files
def test_concurrent_writes_to_one_path_each_whole(tmp_path):
    """4 threads × 15 rounds of write_image to one path, all at once: every write
    succeeds and the file is always one writer's whole image (the issue: 36 of
    60 failed, 3 rounds ended with a file that matched no input, one unreadable).
    PNG is compared byte for byte; EXR by its pixels, read by Mitsuba (the EXR
    writer compresses chunks in parallel, so their order in the file varies)."""
    images = [np.full((96, 128, 3), 0.1 + 0.2 * k, np.float32) * np.linspace(0.2, 1, 128)[None, :, None] for k in range(4)]
    for ext, rounds in ((".png", 15), (".exr", 5)):
        target = tmp_path / f"shared{ext}"
        if ext == ".png":
            expected = set()
            for k, img in enumerate(images):
                gonio.render.write_image(img, tmp_path / f"alone{k}{ext}")
                expected.add((tmp_path / f"alone{k}{ext}").read_bytes())
            assert len(expected) == 4
            whole = lambda: target.read_bytes() in expected  # noqa: E731
        else:
            mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 reads the EXR files back")
            mi.set_variant("scalar_rgb")
            whole = lambda: any(np.allclose(np.array(mi.Bitmap(str(target))), img, rtol=1e-6, atol=1e-7) for img in images)  # noqa: E731
        start, errors = threading.Barrier(4), []

        def writer(k):
            start.wait()
            try:
                gonio.render.write_image(images[k], target)
            except Exception as e:  # noqa: BLE001 - every failure is the finding
                errors.append(e)

        for _ in range(rounds):
            ts = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
            for t in ts:
                t.start()
            for t in ts:
                t.join()
            assert not errors, errors[:3]
            assert whole(), f"{target.name} is no writer's whole image"
        assert leftovers(tmp_path) == []


def test_python_writers_too(tmp_path):
    """write_bytes from many threads: the final file is one writer's content."""
    target = tmp_path / "t.bin"
    blobs = [bytes([k]) * 300_000 for k in range(6)]
    ts = [threading.Thread(target=lambda b=b: [_atomic.write_bytes(target, b) for _ in range(10)]) for b in blobs]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert target.read_bytes() in blobs and leftovers(tmp_path) == []


def test_files_get_the_umask_mode(tmp_path, umask):
    """mkstemp's 0600 made every Python-written file private; now 0666 less the umask, as `open` and the Rust writers give."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from gonio import _plotbase

    for mask in (0o022, 0o027, 0o002):
        umask(mask)
        want = 0o666 & ~mask
        _atomic.write_text(tmp_path / "a.txt", "x")
        gonio.render.write_image(np.zeros((4, 4, 3), np.float32), tmp_path / "a.png")
        fig = Figure(figsize=(1, 1))
        fig.add_subplot().plot([0, 1])
        _plotbase.save(fig, tmp_path / "f.png")
        for name in ("a.txt", "a.png", "f.png"):
            got = (tmp_path / name).stat().st_mode & 0o777
            assert got == want, (name, oct(mask), oct(got))


def _no_space(real_fdopen):
    """os.fdopen whose files fail to write as a full disk does."""

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.fh.close()

        def __getattr__(self, k):
            return getattr(self.fh, k)

    return lambda *a, **k: Full(real_fdopen(*a, **k))


def test_full_disk_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    target = tmp_path / "keep.json"
    target.write_text("old")
    monkeypatch.setattr(_atomic.os, "fdopen", _no_space(os.fdopen))
    with pytest.raises(OSError) as e:
        _atomic.write_text(target, "new")
    assert e.value.errno == errno.ENOSPC and e.value.filename == str(target)
    assert "No space left" in str(e.value)
    assert target.read_text() == "old" and leftovers(tmp_path) == []


def test_plot_on_a_full_disk_names_the_output(tmp_path, monkeypatch, capsys):
    """`gonio plot` on a full disk printed '[Errno 28]' without a file name."""
    monkeypatch.setattr(_atomic.os, "fdopen", _no_space(os.fdopen))
    out = tmp_path / "lobe.png"
    rc = main(["plot", "lobe", '{"type": "diffuse"}', "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert str(out) in err and "No space left on device" in err and "[Errno" not in err, err
    assert not out.exists() and leftovers(tmp_path) == []


def _mount(args, where: Path) -> bool:
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    return subprocess.run(["mount", *args, str(where)], capture_output=True).returncode == 0


def test_a_real_full_disk(tmp_path, capsys):
    """A 16 KiB tmpfs (root only; skipped where it cannot be mounted): the plot does not fit."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if not _mount(["-t", "tmpfs", "-o", "size=16k", "tmpfs"], disk):
        pytest.skip("cannot mount a small tmpfs here (needs root and mount)")
    try:
        out = disk / "big.png"
        rc = main(["plot", "fresnel", "-o", str(out)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert err.startswith(f"gonio plot: error: {out}: ") and "No space left on device" in err, err
        assert os.listdir(disk) == []
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


def test_read_only_folder_names_the_output(tmp_path, capsys):
    """It named the temporary file; now the output asked for."""
    ro = tmp_path / "ro"
    ro.mkdir()
    mounted = _mount(["-t", "tmpfs", "-o", "ro,size=16k", "tmpfs"], ro)
    if not mounted:
        if os.geteuid() == 0:
            pytest.skip("root ignores folder permissions and no read-only tmpfs can be mounted here")
        ro.chmod(0o555)
    try:
        out = ro / "x.png"
        rc = main(["plot", "fresnel", "-o", str(out)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert err.startswith(f"gonio plot: error: {out}: ") and _atomic.TMP_MARK not in err, err
        assert "Read-only file system" in err or "Permission denied" in err, err
    finally:
        if mounted:
            subprocess.run(["umount", str(ro)], capture_output=True)
        else:
            ro.chmod(0o755)


def test_errors_and_interrupts_remove_the_temporary(tmp_path):
    target = tmp_path / "t.txt"
    for exc in (ValueError("bad"), KeyboardInterrupt(), SystemExit(143)):
        with pytest.raises(type(exc)):
            with _atomic.opened(target) as fh:
                fh.write(b"half")
                raise exc
        with pytest.raises(type(exc)):
            with _atomic.replacing(target, ".png") as tmp:
                Path(tmp).write_bytes(b"half")
                raise exc
    assert not target.exists() and leftovers(tmp_path) == []


def test_stale_temporaries_are_swept(tmp_path):
    """A writer killed outright leaves its temporary: the next write to the same
    target removes it once it is over an hour old, and leaves a younger one."""
    old = tmp_path / f".x.png.0123456789ab{_atomic.TMP_MARK}.png"
    rust = tmp_path / f"..x.png.ba9876543210{_atomic.TMP_MARK}.png.4242.tmp"
    young = tmp_path / f".x.png.aaaaaaaaaaaa{_atomic.TMP_MARK}.png"
    other = tmp_path / f".y.png.0123456789ab{_atomic.TMP_MARK}.png"
    for p in (old, rust, young, other):
        p.write_bytes(b"\0" * 1000)
    past = time.time() - 2 * _atomic.STALE_AFTER
    for p in (old, rust, other):
        os.utime(p, (past, past))
    gonio.render.write_image(np.zeros((4, 4, 3), np.float32), tmp_path / "x.png")
    assert not old.exists() and not rust.exists()
    assert young.exists() and other.exists()  # a live writer's, and another target's


# ---------------------------------------------------------------- folders
def test_building_folder_whole_or_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(OSError):
        with _atomic.building_folder(out) as d:
            (Path(d) / "a.html").write_text("a")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert not out.exists() and os.listdir(tmp_path) == []
    with _atomic.building_folder(out) as d:
        (Path(d) / "img").mkdir()
        (Path(d) / "img" / "1.png").write_text("new")
        (Path(d) / "index.html").write_text("new")
    assert (out / "index.html").read_text() == "new"
    # into an existing folder: what the build made is replaced, the rest is left alone
    (out / "mine.txt").write_text("the user's")
    (out / "img" / "stale.png").write_text("old")
    with _atomic.building_folder(out) as d:
        (Path(d) / "img").mkdir()
        (Path(d) / "img" / "2.png").write_text("newer")
        (Path(d) / "index.html").write_text("newer")
    assert (out / "mine.txt").read_text() == "the user's" and (out / "index.html").read_text() == "newer"
    assert sorted(os.listdir(out / "img")) == ["2.png"]
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_demo_on_a_full_disk_leaves_nothing(tmp_path, monkeypatch):
    """The issue: 4 HTML pages and an empty img/ were left. Now the gallery is
    built aside; the first picture that cannot be written stops it."""
    from gonio.gallery import core as _gallery
    from gonio.gallery import demo

    calls = []

    def full(fig, path, dpi=None):
        calls.append(path)
        raise OSError(errno.ENOSPC, "cannot write: No space left on device", path)

    monkeypatch.setattr(_gallery.pb, "save", full)
    out = tmp_path / "gallery"
    with pytest.raises(OSError) as e:
        demo.build(str(out), quality="draft", progress=False)
    assert e.value.errno == errno.ENOSPC and len(calls) == 1
    assert os.listdir(tmp_path) == []


def test_fit_on_a_full_disk_leaves_no_report_folder(tmp_path, monkeypatch, capsys):
    """`gonio fit -o DIR` left a partial report folder."""
    from gonio import fit_report

    src = tmp_path / "src"
    src.mkdir()
    target = src / "white.binary"
    gonio.measured.write_merl(gonio.load({"type": "diffuse", "reflectance": 0.5}), target)
    argv = ["fit", str(target), "-m", "diffuse", "--lobes", "1", "--samples", "200", "--starts", "1", "-o", str(tmp_path / "report")]
    written = []

    def full(path, text):  # the report's JSON is written, the table no longer fits
        if written:
            raise OSError(errno.ENOSPC, "cannot write: No space left on device", os.fspath(path))
        written.append(path)
        _atomic.write_text(path, text)

    monkeypatch.setattr(fit_report, "write_text", full)
    import importlib

    monkeypatch.setattr(importlib.import_module("gonio.fit"), "_atomic_text", full)  # the module (gonio.fit is also the function)
    assert main(argv + ["--no-png"]) == 2
    err = capsys.readouterr().err
    assert written and sorted(os.listdir(tmp_path)) == ["src"]
    # the error names the file where it was to be, not inside the folder being built
    assert f"{tmp_path / 'report' / 'table.md'}: cannot write: No space left on device" in err and _atomic.TMP_MARK not in err, err
    monkeypatch.undo()
    assert main(argv + ["--no-png"]) == 0
    out = tmp_path / "report"
    assert {"report.json", "results.json", "table.md"} <= set(os.listdir(out))
    assert sorted(os.listdir(tmp_path)) == ["report", "src"]


# ---------------------------------------------------------------- Ctrl-C, SIGTERM
def _interrupt(argv, sig, cwd, ready, timeout=30):
    """Run gonio in `cwd`, send `sig` once ready(cwd) (its work has begun):
    (returncode, stderr, seconds from the signal to the exit)."""
    # As from a terminal: SIGINT at its default in the child, even when this run was started in the
    # background of a shell without job control (which ignores SIGINT, and Python then keeps it ignored).
    p = subprocess.Popen(GONIO + argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while not ready(cwd):
        assert p.poll() is None, f"gonio {argv[0]} ended before the signal: {p.stderr.read()}"
        assert time.time() - t0 < 120, "its work never began"
        time.sleep(0.1)
    time.sleep(1.0)  # well inside the work
    t0 = time.perf_counter()
    p.send_signal(sig)
    try:
        p.wait(timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        raise
    return p.returncode, p.stderr.read(), time.perf_counter() - t0


def building(cwd) -> bool:
    """A folder is being built in `cwd` (its temporary sibling exists)."""
    return any(_atomic.TMP_MARK in n for n in os.listdir(cwd))


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_demo_interrupted_stops_at_once_and_leaves_nothing(tmp_path, sig, code):
    rc, err, dt = _interrupt(["demo", "--quality", "draft", "--quiet", "--out", "g"], sig, tmp_path, building)
    assert rc == code, err
    if sig == signal.SIGINT:
        assert err.strip() == "gonio demo: interrupted", err
    assert dt < 2.0, f"took {dt:.2f} s to stop"
    assert os.listdir(tmp_path) == [], os.listdir(tmp_path)


def test_check_interrupted_stops_at_once(tmp_path):
    started = time.time()
    rc, err, dt = _interrupt(["check", '{"type": "roughplastic"}', "--samples", "50000000"], signal.SIGINT, tmp_path,
                             lambda _: time.time() - started > 4)
    # -2 (ended by the SIGINT itself, which a shell reports as 130 too) was seen once in many runs, after the line
    assert rc in (130, -signal.SIGINT) and err.strip().splitlines()[-1] == "gonio check: interrupted" and "Traceback" not in err, (rc, err)
    assert dt < 2.0, f"took {dt:.2f} s to stop"


def test_fit_interrupted_stops_workers_at_once(tmp_path):
    """fit over a folder runs a process pool: Ctrl-C ends the workers too, and no report folder is left."""
    src = tmp_path / "src"
    src.mkdir()
    gonio.measured.write_merl(gonio.load({"type": "roughconductor", "alpha": 0.2}), src / "m.binary")
    rc, err, dt = _interrupt(["fit", "src", "-m", "ward", "-m", "roughconductor", "--samples", "200000", "--workers", "2", "-o", "rep"],
                             signal.SIGINT, tmp_path, building, timeout=60)
    assert rc == 130 and "gonio fit: interrupted" in err and "Traceback" not in err, err
    assert dt < 2.0, f"took {dt:.2f} s to stop"
    assert sorted(os.listdir(tmp_path)) == ["src"]


def test_termination_during_first_matplotlib_import_exits_cleanly(tmp_path):
    """CI saw this once: SIGTERM arrived while the gallery's first figure was importing
    matplotlib, and the gallery's clean-up imported the half-made module again, so
    `gonio demo` died of an AttributeError (exit 1) instead of exiting 143. Here the
    SIGTERM handler's exception is raised at that same import, every time."""
    script = tmp_path / "race.py"
    script.write_text(textwrap.dedent("""
        import sys
        from gonio.cli import _terminated

        class TerminateAtColors:
            def find_spec(self, name, path=None, target=None):
                if name == "matplotlib.colors":
                    sys.meta_path.remove(self)
                    _terminated(15, None)
                return None

        sys.meta_path.insert(0, TerminateAtColors())
        from gonio.gallery.core import Gallery
        from gonio import _plotbase as pb
        g = Gallery(sys.argv[1], {"scale": 1.0}, "draft")
        page = g.page("p", "P", "")
        g.figure(page, "f", lambda: (pb.figure((100, 100)), ""))
        g.run(progress=False)
    """))
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "g")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 143, r.stderr
    assert "AttributeError" not in r.stderr, r.stderr
