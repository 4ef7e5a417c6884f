"""The gallery's measured page: the real RGL files of ../shared fitted when they are
there, and, when they are not, a page that says so and fits a MERL table of its own."""

from __future__ import annotations

import pytest

from gonio.gallery import core, demo, pages

from conftest import shared_path


def _page(tmp_path, files):
    (tmp_path / "img").mkdir(exist_ok=True)
    g = core.Gallery(str(tmp_path), demo.QUALITY["draft"], "draft")
    if files is None:
        pages.measured(g)
    else:
        pages.measured_rgl(g, files)
    g.run(progress=False)
    assert g.failures == []
    return g._html(g.pages[0])


def test_without_shared_the_page_says_so_and_fits_its_own_table(tmp_path, monkeypatch):
    monkeypatch.setattr(pages, "shared_rgl_files", lambda: [])
    html = _page(tmp_path, None)
    assert "were absent" in html and "<figure>" in html and "MERL" in html


def test_with_shared_each_real_file_is_fitted_and_rendered(tmp_path):
    f = shared_path("data", "measured", "paper_white_rgb.bsdf")
    html = _page(tmp_path, [f])
    assert "paper_white_rgb.bsdf" in html and "held-out pairs" in html and "<figure>" in html
    assert (tmp_path / "img" / "measured-fit-paper_white_rgb.png").stat().st_size > 20_000
