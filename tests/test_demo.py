"""`gonio demo`: the gallery has every page, every image a page links exists,
captions carry measured figures, and models of other branches (stand-ins
here) fill their pages in without a crash."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import gonio
from gonio.gallery import demo

PAGES = ["brdf", "lambert", "mirror", "refraction", "fresnel", "glossy", "microfacet", "anisotropy", "retro",
         "measured", "acquisition", "bssrdf", "models"]


def _links(html: str):
    return re.findall(r'(?:src|href)="([^"#]+)"', html)


def _check_gallery(out: Path):
    index = out / "index.html"
    assert index.exists()
    text = index.read_text(encoding="utf-8")
    for p in PAGES:
        assert (out / f"{p}.html").exists(), f"page {p} missing"
        assert f'href="{p}.html"' in text, f"index does not link {p}"
    images = 0
    for page in out.glob("*.html"):
        html = page.read_text(encoding="utf-8")
        for link in _links(html):
            if link.startswith(("http:", "https:")):
                continue
            assert (out / link).exists(), f"{page.name} links {link}, which does not exist"
            images += link.endswith(".png")
    # no half-written files left behind
    assert not list(out.rglob(".gonio-*"))
    return images


@pytest.fixture(scope="module")
def gallery(tmp_path_factory):
    """The gallery as `gonio demo --out DIR --quality draft` writes it; (folder, printed last line, exit status)."""
    import contextlib
    import io

    from gonio.cli import main

    out = tmp_path_factory.mktemp("gallery")
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = main(["demo", "--out", str(out), "--quality", "draft", "--quiet"])
    lines = buf.getvalue().strip().splitlines()
    return out, lines[-1] if lines else "", (code, err.getvalue())


def test_demo_writes_every_page_and_every_linked_image(gallery):
    out, index, (code, err) = gallery
    assert code == 0, err  # a figure that fails makes the exit status 1 and says which
    assert index == str(out / "index.html")  # `gonio demo` ends printing the path of index.html
    assert _check_gallery(out) >= 15


def test_captions_carry_measured_figures(gallery):
    out, _, _ = gallery
    fres = (out / "fresnel.html").read_text(encoding="utf-8")
    water = gonio.materials.ior("water")
    # R(0) of water, computed by gonio at demo time, in the caption
    assert f"R(0°) = {((water - 1) / (water + 1)) ** 2:.4f}" in fres
    refr = (out / "refraction.html").read_text(encoding="utf-8")
    m = re.search(r"cone of half-angle ([0-9.]+)°", refr)
    assert m and abs(float(m.group(1)) - 48.6) < 0.1  # Snell's window of water, measured from the BSDF
    lam = (out / "lambert.html").read_text(encoding="utf-8")
    assert "fresh snow L = 0.800" in lam  # white-out: ρ·Lsky


def test_every_model_gets_a_card(gallery):
    out, _, _ = gallery
    html = (out / "models.html").read_text(encoding="utf-8")
    for m in gonio.models():
        if not m["nested"]:
            assert f"<b>{m['name']}</b>" in html or m["name"] in html


def test_missing_models_are_notes_not_crashes(gallery):
    out, _, _ = gallery
    names = {m["name"] for m in gonio.models()}
    if "oren_nayar" not in names:
        assert "not registered in this build" in (out / "retro.html").read_text(encoding="utf-8")


def test_pages_fill_in_when_models_arrive(tmp_path, monkeypatch):
    """With stand-ins for phong, phong_original, roughconductor and oren_nayar registered, their pages have
    figures and no failures: the gallery is ready for the merge of the glossy models."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    import fake_models

    added = fake_models.install(monkeypatch)
    if not added:
        pytest.skip("every stand-in model is registered for real")
    index, failures = demo.build(str(tmp_path), quality="draft", progress=False)
    assert failures == []
    _check_gallery(tmp_path)
    for page in ("glossy", "microfacet", "anisotropy", "retro"):
        html = (tmp_path / f"{page}.html").read_text(encoding="utf-8")
        assert "<figure>" in html, f"{page} has no figure"
    glossy = (tmp_path / "glossy.html").read_text(encoding="utf-8")
    if "phong_original" in added:
        assert "NOT reciprocal" in glossy  # the stand-in of the original Phong breaks reciprocity, and the page says so


def test_cli_demo_facts(capsys):
    from gonio.cli import main

    assert main(["demo", "--facts"]) == 0
    assert "Brewster" in capsys.readouterr().out


def test_demo_refuses_a_file_as_folder(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OSError, match="not a folder"):
        demo.build(str(f), quality="draft", progress=False)
    with pytest.raises(ValueError, match="'quality'"):
        demo.build(str(tmp_path / "g"), quality="best")
