"""Stand-ins for models other branches register (phong, phong_original,
roughconductor, oren_nayar), written as user Python BSDFs, so the gallery's
pages for them can be exercised before those models are merged.

Only the page code is under test with these: their formulas are the textbook
ones but simplified (cosine-hemisphere sampling, no Fresnel on the microfacet
stand-in), and nothing here is shipped.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import gonio


def _decl(name, kind, default, lo=0.0, hi=1.0, options=None):
    return {"name": name, "kind": kind, "default": default, "min": lo, "max": hi, "ui_min": lo, "ui_max": hi,
            "texture": False, "doc": name, **({"options": options} if options else {})}


def _model(name, params, anisotropic=False, plausible=True):
    return {"name": name, "summary": f"stand-in for {name}", "paper": "test stand-in", "params": params,
            "anisotropic": anisotropic, "plausible": plausible, "mitsuba": False, "nested": 0}


MODELS = [
    _model("phong_original", [_decl("diffuse_reflectance", "rgb", [0.5] * 3), _decl("specular_reflectance", "rgb", [0.2] * 3),
                              _decl("exponent", "float", 30.0, 0, 1000)], plausible=False),
    _model("phong", [_decl("diffuse_reflectance", "rgb", [0.5] * 3), _decl("specular_reflectance", "rgb", [0.2] * 3),
                     _decl("exponent", "float", 30.0, 0, 1000)]),
    _model("roughconductor", [_decl("distribution", "enum", "beckmann", options=["beckmann", "ggx"]),
                              _decl("alpha", "float", 0.1, 1e-3, 1), _decl("alpha_u", "float", None, 1e-3, 1),
                              _decl("alpha_v", "float", None, 1e-3, 1), _decl("material", "enum", "none", options=["none", "Au"])],
           anisotropic=True),
    _model("oren_nayar", [_decl("reflectance", "rgb", [0.5] * 3), _decl("sigma", "float", 0.3, 0, 1.0)]),
]


class Fake:
    """A vectorized BSDF in the user protocol, with `type`, `flags` and `params`."""

    def __init__(self, d):
        self.type = d["type"]
        self.params = dict(d)
        self.flags = int(gonio.Lobe.GLOSSY_REFLECTION | gonio.Lobe.DIFFUSE_REFLECTION)
        decl = {p["name"]: p["default"] for p in next(m for m in MODELS if m["name"] == self.type)["params"]}
        unknown = set(d) - set(decl) - {"type"}
        if unknown:
            raise ValueError(f"{self.type}: unknown parameter {sorted(unknown)}")
        self.p = {**decl, **{k: v for k, v in d.items() if k != "type"}}

    def __repr__(self):
        rest = ", ".join(f"{k}={v}" for k, v in self.params.items() if k != "type")
        return f"{self.type}({rest})"

    def _f(self, wi, wo):
        ci, co = wi[:, 2], wo[:, 2]
        up = (ci > 0) & (co > 0)
        t, p = self.type, self.p
        if t in ("phong", "phong_original"):
            kd, ks, n = np.mean(p["diffuse_reflectance"]), np.mean(p["specular_reflectance"]), float(p["exponent"])
            r = wo * np.array([-1, -1, 1])
            c = np.clip(np.sum(wi * r, -1), 0, 1) ** n
            f = kd / np.pi + ks * (n + 2) / (2 * np.pi) * c if t == "phong" else kd / np.pi + ks * c / np.maximum(ci, 1e-4)
        elif t == "roughconductor":
            au = p["alpha_u"] if p["alpha_u"] is not None else p["alpha"]
            av = p["alpha_v"] if p["alpha_v"] is not None else p["alpha"]
            h = wi + wo
            h /= np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
            hz = np.clip(h[:, 2], 1e-6, 1)
            e = ((h[:, 0] / au) ** 2 + (h[:, 1] / av) ** 2) / hz**2
            if p["distribution"] == "ggx":
                D = 1 / (np.pi * au * av * hz**4 * (1 + e) ** 2)
            else:
                D = np.exp(-e) / (np.pi * au * av * hz**4)
            f = D / (4 * np.maximum(ci, 1e-4) * np.maximum(co, 1e-4)) * np.minimum(1, 2 * hz * np.minimum(ci, co) / np.maximum(np.sum(wo * h, -1), 1e-6))
        elif t == "oren_nayar":
            s2 = float(p["sigma"]) ** 2
            A, B = 1 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)
            ti, to = np.arccos(np.clip(ci, -1, 1)), np.arccos(np.clip(co, -1, 1))
            cphi = np.nan_to_num((wi[:, 0] * wo[:, 0] + wi[:, 1] * wo[:, 1]) / np.sqrt((1 - ci**2) * (1 - co**2) + 1e-12))
            f = np.mean(p["reflectance"]) / np.pi * (A + B * np.maximum(0, cphi) * np.sin(np.maximum(ti, to)) * np.tan(np.minimum(ti, to)))
        return np.where(up, f, 0)

    def eval(self, wi, wo):
        return np.repeat(self._f(np.asarray(wi, float), np.asarray(wo, float))[:, None], 3, 1)

    def pdf(self, wi, wo):
        return np.clip(np.asarray(wi, float)[:, 2], 0, None) / np.pi

    def sample(self, wo, u):
        wo, u = np.asarray(wo, float), np.asarray(u, float)
        r, ph = np.sqrt(u[:, 1]), 2 * np.pi * u[:, 2]
        wi = np.stack([r * np.cos(ph), r * np.sin(ph), np.sqrt(np.maximum(0, 1 - u[:, 1]))], -1)
        pdf = self.pdf(wi, wo)
        w = self.eval(wi, wo) * (wi[:, 2] / np.maximum(pdf, 1e-12))[:, None]
        return SimpleNamespace(wi=wi, weight=np.where((wo[:, 2] > 0)[:, None], w, 0), pdf=pdf,
                               lobe=np.where(wo[:, 2] > 0, int(gonio.Lobe.GLOSSY_REFLECTION), 0))


def install(monkeypatch):
    """Make gonio.models/model/load know the stand-ins (only those not registered for real)."""
    real_models, real_model, real_load = gonio.models, gonio.model, gonio.load
    have = {m["name"] for m in real_models()}
    extra = [m for m in MODELS if m["name"] not in have]
    names = {m["name"] for m in extra}

    def models():
        return real_models() + [dict(m) for m in extra]

    def model(name):
        for m in extra:
            if m["name"] == name:
                return dict(m)
        return real_model(name)

    def load(d):
        if isinstance(d, dict) and d.get("type") in names:
            return Fake(d)
        return real_load(d)

    monkeypatch.setattr(gonio, "models", models)
    monkeypatch.setattr(gonio, "model", model)
    monkeypatch.setattr(gonio, "load", load)
    return sorted(names)
