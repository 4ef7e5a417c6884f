"""gonio: a virtual gonio-reflectometer.

Evaluate, importance-sample, verify, fit, plot and render BSDF models.

>>> import gonio, numpy as np
>>> b = gonio.load({"type": "diffuse", "reflectance": 0.5})
>>> b.eval([0, 0, 1], [0, 0, 1])   # ρ/π
array([0.15915494, 0.15915494, 0.15915494], dtype=float32)
"""

from ._core import __version__, free_cached_memory, simd_variant
from ._bsdf import BSDF, Lobe, SampleRecord, describe, load, model, models, plugins
from . import fresnel, geometry, materials, measured
from . import protocol
from . import plot  # matplotlib is imported on first use
from .check import Report, check
from .reflectance import Albedo, AlbedoTable, albedo, albedo_table, bihemispherical_albedo, reflect
from .fit import FitResult, fit
from .fit_export import load_fit
from . import bssrdf, btf, microsurface
from .render import render
from .acquire import acquire   # the function; its package's classes hang off it (gonio.acquire.Sensor, ...)

__all__ = ["BSDF", "Lobe", "SampleRecord", "load", "models", "model", "plugins", "describe", "fresnel", "geometry", "materials", "__version__",
           "measured", "plot", "fit", "FitResult", "load_fit",
           "protocol", "check", "Report", "albedo", "albedo_table", "bihemispherical_albedo", "reflect", "Albedo", "AlbedoTable",
           "bssrdf", "btf", "microsurface", "render", "acquire", "simd_variant", "free_cached_memory"]
