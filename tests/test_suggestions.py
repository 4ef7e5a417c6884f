"""One "did you mean" engine: Python's errors suggest what the core's do.

The core suggests names within a small edit distance or sharing the typed
prefix (crates/gonio/src/error.rs); `gonio.model` and `gonio.materials` ask
it through the binding instead of keeping an engine of their own.
"""

import re

import pytest

import gonio
from gonio import materials


def _hint(message: str) -> str:
    m = re.search(r" \(did you mean .*\?\)$", message)
    return m.group(0) if m else ""


def _core_message(ty: str) -> str:
    with pytest.raises(ValueError) as e:
        gonio.load({"type": ty})  # the loader's message comes from the core
    return str(e.value)


@pytest.mark.parametrize("typo", ["phnog", "difuse", "roughconductr", "rough", "ward_", "Dielectric", "zzzzzz"])
def test_model_suggestions_are_the_cores(typo):
    with pytest.raises(ValueError) as e:
        gonio.model(typo)
    assert str(e.value) == _core_message(typo)


def test_suggestion_texts():
    assert _hint(_core_message("phnog")) == " (did you mean 'phong'?)"
    # a prefix suggests every model it starts, closest first
    assert _hint(_core_message("rough")) == " (did you mean 'roughplastic' or 'roughconductor' or 'roughdielectric'?)"
    assert _hint(_core_message("zzzzzz")) == ""


def test_material_suggestions():
    with pytest.raises(ValueError, match=r"^unknown IOR name 'watr' \(did you mean 'water' or 'air'\?\)$"):
        materials.ior("watr")
    with pytest.raises(ValueError) as e:
        materials.ior("no such thing at all")
    assert _hint(str(e.value)) == ""


def test_binding_function():
    assert gonio._core.did_you_mean("gld", ["gold", "silver"]) == " (did you mean 'gold'?)"
    assert gonio._core.did_you_mean("x", []) == ""


def test_fit_parameter_suggestions_are_the_cores():
    """gonio.fit's unknown fixed/free parameter suggests what the core's loader does for that name."""
    from gonio.fit import parameters

    with pytest.raises(ValueError) as e:
        gonio.load({"type": "roughconductor", "alpah": 0.1})
    core = _hint(str(e.value))
    assert core == " (did you mean 'alpha'?)"
    with pytest.raises(ValueError) as e:
        parameters("roughconductor", fixed={"alpah": 0.1})
    assert str(e.value) == "roughconductor: unknown parameter 'alpah'" + core
