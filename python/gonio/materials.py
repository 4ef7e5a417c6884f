"""Named materials: dielectric IORs, metals' complex IOR (linear Rec.709 RGB)
and the lecture's diffuse albedo presets (sources: docs/conventions.md, "Reference data")."""

from __future__ import annotations

import numpy as np

from . import _core

IOR, METALS, ALBEDO = _core.material_tables()
"""IOR: name → index; METALS: name → {description, eta, k}; ALBEDO: name → {lo, hi} (RGB)."""


def _lookup(table: dict, name: str, what: str):
    key = name if name in table else next((k for k in table if k.lower() == name.strip().lower()), None)
    if key is None:
        raise ValueError(f"unknown {what} '{name}'{_core.did_you_mean(name, list(table))}")
    return table[key]


def ior(name: str) -> float:
    """Index of refraction by name ('water', 'bk7', 'diamond', ...)."""
    return _lookup(IOR, name, "IOR name")


def metal(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(eta, k) RGB of a named metal ('Au', 'Ag', 'Cu', 'Al', 'Cr')."""
    m = _lookup(METALS, name, "metal")
    return np.array(m["eta"]), np.array(m["k"])


def metal_f0(name: str) -> np.ndarray:
    """Normal-incidence reflectance F(0) of a named metal, RGB."""
    from . import fresnel

    eta, k = metal(name)
    return fresnel.conductor(1.0, eta, k)


def albedo(name: str) -> np.ndarray:
    """Diffuse albedo preset (RGB; the middle of the lecture's range where it gives one)."""
    p = _lookup(ALBEDO, name, "albedo preset")
    return 0.5 * (np.array(p["lo"]) + np.array(p["hi"]))
