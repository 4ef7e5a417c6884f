import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def shared_path(*parts) -> Path:
    """A file under ../shared, or skip the test with a message when it is absent."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"needs {p} (the shared test data folder), which is absent here")
    return p


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def mitsuba_scalar():
    """Mitsuba 3 in the scalar_rgb variant, or skip with a message."""
    mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 is not installed (pip install mitsuba)")
    mi.set_variant("scalar_rgb")
    return mi
