"""The image-based setups of gonio.acquire: a sphere (Matusik et al. 2003) and cylinders
(Ngan et al. 2005) rendered by gonio's renderer, pixels → BRDF samples → MERL bins."""

from __future__ import annotations

import numpy as np
import pytest

import gonio

TRUTH = {"type": "roughconductor", "distribution": "ggx", "alpha": 0.2, "material": "Cu"}
RIG = dict(resolution=64, spp=4)


@pytest.fixture(scope="module")
def merl_truth(tmp_path_factory):
    """A known MERL table, written from roughconductor, and its BSDF."""
    path = tmp_path_factory.mktemp("acq") / "cu.binary"
    gonio.measured.write_merl(gonio.load(TRUTH), path)
    return gonio.measured.read_merl(path), gonio.load({"type": "merl", "filename": str(path)})


def test_sphere_reconstructs_a_known_merl_table_where_its_coverage_reaches(merl_truth):
    table, truth = merl_truth
    m = gonio.acquire(truth, setup="sphere", schedule=None, lights=8, seed=1, **RIG)
    s = m.samples
    # the pixel geometry is the renderer's: the noiseless pixel values are f at the pixels' (wi, wo)
    f = np.asarray(truth.eval(s.wi, s.wo), np.float64)
    rel = np.abs(s.truth - f) / np.maximum(f, 1e-3)
    assert np.median(rel) < 0.03, np.median(rel)
    # the measured bins (noise, bracketing, binning included) against the table
    e = m.table_error(table)
    assert e["bins"] > 5000 and e["median"] < 0.05 and e["p90"] < 0.2, e
    # and the report says where it does not reach: 8 light positions leave most of θd unseen
    assert m.coverage.holes > 0.5 and 0 < m.coverage.measured < 0.1
    assert (m.coverage.state == 0).sum() == 1_458_000 - 1_111_432   # MERL's below-horizon bins are not holes
    assert 0 < m.time < 600                             # seconds: eight exposures and light moves


def test_cylinders_measure_the_same_brdf_with_another_coverage(merl_truth):
    table, truth = merl_truth
    m = gonio.acquire(truth, setup="cylinders", schedule=None, lights=6, seed=2, **RIG)
    s = m.samples
    f = np.asarray(truth.eval(s.wi, s.wo), np.float64)
    rel = np.abs(s.truth - f) / np.maximum(f, 1e-3)
    # a pixel of these narrow cylinders spans a range of normals: measured 4.1 % at 64 px and 4 spp (1.6 % at 160 px)
    assert np.median(rel) < 0.06, np.median(rel)
    e = m.table_error(table)
    assert e["bins"] > 1000 and e["median"] < 0.08, e
