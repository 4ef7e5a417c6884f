"""`gonio demo`: the gallery has every page, every image a page links exists,
captions carry measured figures, and models of other branches (stand-ins
here) fill their pages in without a crash."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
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
    """Every model has a card, nested and file models too (the gallery makes its own MERL and
    microsurface files); only the RGL `measured` needs a real measurement and says so."""
    out, _, _ = gallery
    html = (out / "models.html").read_text(encoding="utf-8")
    for m in gonio.models():
        if m["name"] == "measured":
            assert "measured: reads an RGL .bsdf file" in html
        else:
            assert f"<b>{m['name']}</b>" in html, m["name"]
    assert "nested BSDF(s)" not in html  # blendbsdf and twosided load with their default children


def _caption_numbers(html, name):
    m = re.search(re.escape(name) + r": max ρ = ([0-9.]+) ± ([0-9.e+-]+) at θo = ([0-9]+)°[^(]*\((conserves energy|<b class=fail>creates energy</b>)\)", html)
    assert m, f"no energy figure for {name}"
    return float(m.group(1)), float(m.group(2)), float(m.group(3)), "creates" in m.group(4)


def test_energy_verdicts_are_gonio_albedos(gallery):
    """The BRDF page's energy figures are gonio.albedo(importance=True) with its error bar: rough glass
    conserves energy (it was flagged at 1.0055 by a coarse estimate)."""
    out, _, _ = gallery
    html = (out / "brdf.html").read_text(encoding="utf-8")
    names = {m["name"] for m in gonio.models()}
    if "roughdielectric" in names:
        rho, err, th, bad = _caption_numbers(html, "roughdielectric")
        assert not bad and abs(rho - 1) < 2e-3
        t = math.radians(th)
        ref = gonio.albedo(gonio.load({"type": "roughdielectric"}), [math.sin(t), 0, math.cos(t)], component="all", importance=True)
        assert abs(rho - float(np.asarray(ref.value) @ [0.2126, 0.7152, 0.0722])) <= err + float(np.max(ref.error)) + 1e-4
    # every model of the page has its figure and verdict
    for n in ("diffuse", "dielectric", "blendbsdf", "twosided"):
        if n in names:
            assert not _caption_numbers(html, n)[3]


def test_glossy_caption_names_the_checks_figure(gallery):
    """The glossy page's caption and its gonio.check table quote the same energy figure."""
    out, _, _ = gallery
    html = (out / "glossy.html").read_text(encoding="utf-8")
    if "phong_original" not in {m["name"] for m in gonio.models()}:
        pytest.skip("phong_original is not registered")
    m = re.search(r"reports max ρ = ([0-9.]+)", html)
    assert m, "the caption must quote gonio.check's energy figure"
    assert f"<td>phong_original</td><td>energy</td><td>FAIL</td><td>max ρ = {m.group(1)}" in html.replace("original Phong", "phong_original")


def test_gold_luminance_is_said_to_differ_from_the_lecture(gallery):
    out, _, _ = gallery
    html = (out / "fresnel.html").read_text(encoding="utf-8")
    f0 = gonio.materials.metal_f0("Au")
    lum = float(np.asarray(f0) @ [0.2126, 0.7152, 0.0722])
    assert f"luminance {lum:.3f} (the lecture quotes 0.82" in html and abs(lum - 0.80) < 0.01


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
