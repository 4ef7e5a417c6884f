"""The fitted material in the forms renderers read, each with its own error.

    entries = gonio.fit_export.export(result, "out/", stem="paper__principled")
    # out/paper__principled.json          gonio / Mitsuba 3 dictionary (gonio.load; mitsuba.load_dict for Mitsuba's models)
    # out/paper__principled.xml           a Mitsuba 3 <bsdf> element (mitsuba.load_string, gonio's scene reader)
    # out/paper__principled.gltf          glTF 2.0 material, metallic-roughness + KHR_materials_{ior,specular,clearcoat}
    # out/paper__principled.openpbr.json  OpenPBR Surface 1.1 parameters
    # each entry: {"format", "path", "error", "notes"}; the error is re-evaluated from the file

Every export is read back from the text written (the JSON with gonio.load, the
XML parsed again, the glTF and OpenPBR files through their own BRDFs as
written below) and compared with the measured data by the fit's dense
validation error (`gonio.metric`: 60,000 importance-sampled pairs the fit never
saw, with its standard error), so an approximation costs what it costs, in numbers.

**glTF 2.0** (Khronos, glTF 2.0 specification, Appendix B; KHR_materials_ior,
KHR_materials_specular, KHR_materials_clearcoat): f = mix(dielectric, metal,
metallic), α = roughness², GGX D with separable Smith-GGX masking, Schlick
Fresnel; metal = spec·(baseColor + (1 − baseColor)(1 − V·H)⁵); dielectric =
(1 − s·max(Fr))·baseColor/π + s·Fr·spec with Fr = f0 + (1 − f0)(1 − V·H)⁵,
f0 = min(((ior − 1)/(ior + 1))²·specularColor, 1), s = specularFactor;
coat: (1 − c·Fc)·f + c·Fc·spec(clearcoatRoughness²), Fc = 0.04 + 0.96(1 − N·V)⁵.
ior = 0 (allowed by KHR_materials_ior for specular-glossiness conversions)
makes f0 = specularColor: the form used for a coloured, Fresnel-free lobe.

Mapping, model by model (approximations in the notes of each file):

- roughconductor: metallic 1, baseColor = F(0) of η, k (× specular_reflectance),
  roughness = √α (a Beckmann α is taken as GGX α; anisotropy → √(αu αv));
- principled (Mitsuba 3's Disney BSDF): baseColor, metallic, roughness as they
  are, ior = η (from `specular` or `eta`), spec_tint → specularColor, clearcoat →
  clearcoatFactor 0.25·clearcoat (Burley's weight), clearcoatRoughness =
  √lerp(0.1, 0.001, clearcoat_gloss) (GTR1 α taken as GGX α); the retro-reflective
  diffuse becomes Lambert; sheen, flatness, spec_trans, anisotropic are dropped;
- cook_torrance: dielectric: ior = int_ior/ext_ior, specularFactor = max(ks),
  specularColor = ks/max(ks), baseColor = ρd/(1 − ks·F(0)); conductor: ior = 0
  with specularColor = ks·F(0); Beckmann m taken as GGX α;
- ward, blinn_phong, phong: ior = 0, specularColor·specularFactor = ρs
  (a Schlick rise toward grazing that the model does not have), roughness from
  α (ward) or from the exponent, α = √(2/(n + 2)) (Blinn-Phong; Phong's n ≈ Blinn's n/4);
- blendbsdf of a model and a diffuse lobe (`lobes=2`): the model's specular
  scaled by 1 − w, its diffuse mixed with w·ρ.

**OpenPBR Surface 1.1** (Academy Software Foundation, 2024): base_color,
base_metalness, specular_weight, specular_color, specular_roughness (α =
roughness²), specular_ior, coat_weight, coat_roughness, coat_ior from the same
mapping (a Schlick ior = 0 lobe becomes the ior whose F(0) is max(f0)). Its error
is evaluated with a single-scattering reading of OpenPBR's layering: exact
dielectric Fresnel, the base below the specular scaled by 1 − F(θo), the metal by
Schlick on base_color, no multiple-scattering compensation.
"""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from . import _bsdf
from ._atomic import write_text

GLTF_EXTENSIONS = ("KHR_materials_ior", "KHR_materials_specular", "KHR_materials_clearcoat")
FORMATS = ("json", "xml", "gltf", "openpbr")
_SUFFIX = {"json": ".json", "xml": ".xml", "gltf": ".gltf", "openpbr": ".openpbr.json"}


# ----------------------------------------------------------------------------- Mitsuba dictionary and XML

def mitsuba_dict(params: dict) -> dict:
    """`params` with every RGB list as {"type": "rgb", "value": [...]}: the form both
    `gonio.load` and Mitsuba 3's `load_dict` accept (Mitsuba refuses a plain list for a colour)."""
    out = {}
    for k, v in params.items():
        if isinstance(v, dict):
            out[k] = mitsuba_dict(v)
        elif isinstance(v, (list, tuple)) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v):
            out[k] = {"type": "rgb", "value": [float(x) for x in v]}
        else:
            out[k] = v
    return out


def _xml_value(name: str, v: Any) -> ET.Element:
    if isinstance(v, bool):
        return ET.Element("boolean", name=name, value="true" if v else "false")
    if isinstance(v, (int, float)):
        return ET.Element("float", name=name, value=repr(float(v)))
    if isinstance(v, str):
        return ET.Element("string", name=name, value=v)
    if isinstance(v, (list, tuple)) and len(v) == 3:
        return ET.Element("rgb", name=name, value=", ".join(repr(float(x)) for x in v))
    if isinstance(v, dict):
        return _xml_bsdf(v, name)
    raise ValueError(f"parameter '{name}': cannot write {v!r} as a Mitsuba XML property")


def _xml_bsdf(d: dict, name: str | None = None) -> ET.Element:
    e = ET.Element("bsdf", type=str(d["type"]))
    if name:
        e.set("name", name)
    for k, v in d.items():
        if k != "type":
            e.append(_xml_value(k, v))
    return e


def mitsuba_xml(params: dict, comment: str | None = None) -> str:
    """A Mitsuba 3 `<bsdf>` element for a gonio/Mitsuba dictionary (nested BSDFs nested)."""
    e = _xml_bsdf(params)
    e.set("version", "3.0.0")   # Mitsuba's load_string needs it on the root element
    ET.indent(e)
    text = ET.tostring(e, encoding="unicode")
    if comment:
        text = f"<!-- {comment.replace('--', '- -')} -->\n" + text
    return text + "\n"


def dict_from_xml(text: str) -> dict:
    """The dictionary of a `<bsdf>` element as `mitsuba_xml` writes it (the inverse, for reading back)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ValueError(f"not a Mitsuba XML <bsdf> element: {e}") from None
    if root.tag != "bsdf":
        raise ValueError(f"expected a <bsdf> element, got <{root.tag}>")
    return _dict_of(root)


def _dict_of(e: ET.Element) -> dict:
    d: dict = {"type": e.get("type")}
    for i, c in enumerate(e):
        name, v = c.get("name"), c.get("value")
        if c.tag == "bsdf":
            d[name or f"bsdf_{i}"] = _dict_of(c)
        elif c.tag == "float":
            d[name] = float(v)
        elif c.tag == "rgb":
            d[name] = [float(x) for x in v.replace(",", " ").split()]
        elif c.tag == "boolean":
            d[name] = v == "true"
        elif c.tag == "string":
            d[name] = v
        else:
            raise ValueError(f"<{c.tag} name='{name}'>: not a property mitsuba_xml writes")
    return d


# ----------------------------------------------------------------------------- the shared PBR description

def _rgb(v, default=1.0) -> np.ndarray:
    a = np.asarray(default if v is None else v, dtype=np.float64)
    return np.broadcast_to(a, (3,)).copy()


def _ior(v, default: str) -> float:
    from . import materials
    v = default if v is None else v
    return materials.ior(v) if isinstance(v, str) else float(v)


def _conductor_f0(d: dict) -> np.ndarray:
    """F(0) of a conductor dictionary (material name or η, k; 'none' = 1)."""
    from . import fresnel, materials
    if "eta" in d or "k" in d:
        return np.asarray(fresnel.conductor(1.0, _rgb(d.get("eta"), 0.0), _rgb(d.get("k"), 1.0)), dtype=np.float64)
    name = d.get("material", "none")
    return np.ones(3) if name == "none" else np.asarray(materials.metal_f0(name), dtype=np.float64)


def _alpha(d: dict, notes: list, default: float = 0.1) -> float:
    if "alpha_u" in d or "alpha_v" in d:
        au, av = float(d.get("alpha_u", default)), float(d.get("alpha_v", default))
        if abs(au - av) > 1e-6 * max(au, av):
            notes.append(f"anisotropic αu = {au:.4g}, αv = {av:.4g} exported as the isotropic √(αu αv)")
        return math.sqrt(au * av)
    return float(d.get("alpha", default))


def _pbr(metallic=0.0, base=(0, 0, 0), alpha=0.1, spec=0.0, spec_color=(1, 1, 1), ior=1.5, coat=0.0, coat_alpha=0.01):
    """The fields shared by the glTF and OpenPBR exports (α, not roughness)."""
    return {"metallic": float(metallic), "base": np.clip(_rgb(base), 0, 1), "alpha": float(alpha), "spec": float(np.clip(spec, 0, 1)),
            "spec_color": np.clip(_rgb(spec_color), 0, None), "ior": float(ior), "coat": float(np.clip(coat, 0, 1)),
            "coat_alpha": float(coat_alpha)}


def _from_roughconductor(d, notes):
    if d.get("distribution", "beckmann") == "beckmann":
        notes.append("Beckmann α taken as GGX α (glTF has GGX only)")
    f0 = _conductor_f0(d) * _rgb(d.get("specular_reflectance"), 1.0)
    notes.append("conductor Fresnel → Schlick with F0 = F(0) of η, k")
    return _pbr(metallic=1.0, base=f0, alpha=_alpha(d, notes))


def _from_principled(d, notes):
    base = _rgb(d.get("base_color"), 0.5)
    eta = float(d["eta"]) if "eta" in d else 2.0 / (1.0 - math.sqrt(0.08 * float(d.get("specular", 0.5)))) - 1.0
    tint = float(d.get("spec_tint", 0.0))
    lum = float(base @ np.array([0.2126, 0.7152, 0.0722]))
    color = (1 - tint) + tint * (base / lum if lum > 0 else np.ones(3))
    for k in ("sheen", "flatness", "spec_trans", "anisotropic"):
        if float(d.get(k, 0.0)) != 0.0:
            notes.append(f"{k} = {float(d[k]):.4g} dropped (no glTF counterpart used)")
    notes.append("the retro-reflective Disney diffuse exported as Lambert")
    r = float(d.get("roughness", 0.5))
    cc = float(d.get("clearcoat", 0.0))
    g = float(d.get("clearcoat_gloss", 0.0))
    if cc:
        notes.append("clearcoat: factor 0.25·clearcoat (Burley's weight), GTR1 α = lerp(0.1, 0.001, gloss) taken as GGX α")
    return _pbr(metallic=float(d.get("metallic", 0.0)), base=base, alpha=max(r * r, 1e-3), spec=1.0,
                spec_color=color, ior=eta, coat=0.25 * cc, coat_alpha=0.1 + (0.001 - 0.1) * g)


def _from_cook_torrance(d, notes):
    ks = _rgb(d.get("specular_reflectance"), 0.5)
    rho = _rgb(d.get("diffuse_reflectance"), 0.5)
    s = float(ks.max())
    notes.append("Beckmann m taken as GGX α; V-cavity G → Smith-GGX")
    if any(k in d for k in ("material", "eta", "k")):
        f0 = _conductor_f0(d) * ks
        notes.append("conductor Fresnel → Schlick (ior = 0, specularColor = ks·F(0))")
        return _pbr(base=rho, alpha=d.get("alpha", 0.2), spec=s, spec_color=f0 / max(s, 1e-9), ior=0.0)
    eta = _ior(d.get("int_ior"), "polypropylene") / _ior(d.get("ext_ior"), "air")
    f0 = ((eta - 1) / (eta + 1)) ** 2
    return _pbr(base=rho / (1 - s * f0), alpha=d.get("alpha", 0.2), spec=s, spec_color=ks / max(s, 1e-9), ior=eta)


def _from_glossy(d, notes):
    """ward, blinn_phong, phong: ρd + a Fresnel-free lobe of albedo ρs."""
    t = d["type"]
    rs, rho = _rgb(d.get("specular_reflectance"), 0.2), _rgb(d.get("diffuse_reflectance"), 0.5)
    if t == "ward":
        alpha = _alpha(d, notes)
        notes.append("Ward's Beckmann-like lobe taken as GGX with the same α")
    else:
        n = float(d.get("exponent", 30.0)) * (4.0 if t == "phong" else 1.0)
        alpha = math.sqrt(2.0 / (n + 2.0))
        notes.append(f"{t} exponent → GGX α = √(2/(n + 2))" + (" with Blinn's n = 4 × Phong's" if t == "phong" else ""))
    s = float(rs.max())
    notes.append("the lobe's albedo ρs as a Schlick F0 (ior = 0): it rises toward grazing, which the model's lobe does not")
    return _pbr(base=rho / max(1 - s, 1e-6), alpha=alpha, spec=s, spec_color=rs / max(s, 1e-9), ior=0.0)


def _with_lambert(p, w, rho, notes):
    """(1 − w)·p + w·Lambert(ρ), in the same fields."""
    if p["metallic"] == 1.0:
        p = _pbr(base=np.zeros(3), alpha=p["alpha"], spec=1.0, spec_color=p["base"], ior=0.0, coat=p["coat"], coat_alpha=p["coat_alpha"])
    elif p["metallic"] > 0.0:
        notes.append("a partly metallic model blended with Lambert: the metal keeps the mixed base colour (approximate)")
    m = p["metallic"]
    m2 = (1 - w) * m
    s2 = p["spec"] * (1 - w) * (1 - m) / max(1 - m2, 1e-9)
    f0m = float(np.max(np.minimum(_f0_ior(p["ior"]) * p["spec_color"], 1.0)))
    diffuse = (1 - w) * (1 - m) * (1 - p["spec"] * f0m) * p["base"] + w * _rgb(rho)
    base = diffuse / max((1 - m2) * (1 - s2 * f0m), 1e-9)
    notes.append(f"blend weight w = {w:.4g}: specular × (1 − w), diffuse mixed with w·ρ")
    return {**p, "metallic": m2, "base": np.clip(base, 0, 1), "spec": s2, "coat": p["coat"] * (1 - w)}


def _two_lobes(d, notes):
    """(1 − v)·A + v·B, two specular lobes (a coat over a base): the sharper one becomes glTF's clearcoat."""
    a, b, v = d.get("bsdf_0", {}), d.get("bsdf_1", {}), float(d.get("weight", 0.5))
    if a.get("type") not in _FROM or b.get("type") not in _FROM:
        return None
    pa, pb = _FROM[a["type"]](a, notes), _FROM[b["type"]](b, notes)
    if pb["alpha"] > pa["alpha"]:
        pa, pb, v = pb, pa, 1.0 - v
    f0 = float(np.max(pb["base"])) if pb["metallic"] == 1.0 else pb["spec"] * float(np.max(np.minimum(_f0_ior(pb["ior"]) * pb["spec_color"], 1.0)))
    coat = v * f0 / 0.04
    notes.append(f"the sharper lobe (α = {pb['alpha']:.3g}, weight {v:.3g}) as the clearcoat: white, F0 = 4 %, factor v·F0/0.04"
                 + (f" = {coat:.3g} clamped to 1" if coat > 1 else ""))
    base = _with_lambert(pa, v, np.zeros(3), notes)
    return {**base, "coat": float(min(coat, 1.0)), "coat_alpha": pb["alpha"]}


_FROM = {"roughconductor": _from_roughconductor, "principled": _from_principled, "cook_torrance": _from_cook_torrance,
         "ward": _from_glossy, "blinn_phong": _from_glossy, "phong": _from_glossy}


def _f0_ior(ior: float) -> float:
    return 1.0 if ior == 0.0 else ((ior - 1.0) / (ior + 1.0)) ** 2


def pbr_fields(params: dict) -> tuple[dict | None, list[str]]:
    """(shared PBR fields, notes) of a fitted dictionary, or (None, [why not]) when the model does not map."""
    notes: list[str] = []
    d = params
    if d.get("type") == "diffuse":
        return _pbr(base=_rgb(d.get("reflectance"), 0.5), spec=0.0), ["Lambert: specularFactor 0"]
    if d.get("type") == "blendbsdf" and d.get("bsdf_0", {}).get("type") == "blendbsdf":
        p = _two_lobes(d["bsdf_0"], notes)
        lam = d.get("bsdf_1", {})
        if p is None or lam.get("type") != "diffuse":
            return None, [f"blendbsdf of {d['bsdf_0'].get('type')} and {lam.get('type')}: no mapping"]
        return _with_lambert(p, float(d.get("weight", 0.5)), lam.get("reflectance", 0.5), notes), notes
    if d.get("type") == "blendbsdf":
        inner, lam = d.get("bsdf_0", {}), d.get("bsdf_1", {})
        if lam.get("type") != "diffuse" or inner.get("type") not in _FROM:
            return None, [f"blendbsdf of {inner.get('type')} and {lam.get('type')}: no mapping"]
        p = _FROM[inner["type"]](inner, notes)
        return _with_lambert(p, float(d.get("weight", 0.5)), lam.get("reflectance", 0.5), notes), notes
    f = _FROM.get(d.get("type"))
    if f is None:
        return None, [f"model '{d.get('type')}' has no glTF / OpenPBR mapping in gonio"]
    return f(d, notes), notes


# ----------------------------------------------------------------------------- glTF 2.0

def gltf_document(params: dict, name: str = "gonio fit", extras: dict | None = None) -> dict | None:
    """A glTF 2.0 document holding one material for a fitted dictionary, or None if it does not map."""
    p, notes = pbr_fields(params)
    if p is None:
        return None
    mat = {"name": name, "pbrMetallicRoughness": {"baseColorFactor": [*map(float, p["base"]), 1.0],
                                                  "metallicFactor": p["metallic"],
                                                  "roughnessFactor": float(np.clip(math.sqrt(p["alpha"]), 0, 1))}}
    ext = {"KHR_materials_ior": {"ior": p["ior"]},
           "KHR_materials_specular": {"specularFactor": p["spec"], "specularColorFactor": [*map(float, p["spec_color"])]}}
    if p["coat"] > 0:
        ext["KHR_materials_clearcoat"] = {"clearcoatFactor": p["coat"],
                                          "clearcoatRoughnessFactor": float(np.clip(math.sqrt(p["coat_alpha"]), 0, 1))}
    mat["extensions"] = ext
    mat["extras"] = {"gonio": {"source": params, "notes": notes, **(extras or {})}}
    return {"asset": {"version": "2.0", "generator": "gonio fit"}, "extensionsUsed": sorted(ext), "materials": [mat]}


class GltfBSDF:
    """The BRDF of a glTF 2.0 material (Appendix B + the three extensions), evaluated in numpy."""

    def __init__(self, material: dict, fresnel: str = "schlick"):
        pm = material.get("pbrMetallicRoughness", {})
        ext = material.get("extensions", {})
        self.base = np.asarray(pm.get("baseColorFactor", [1, 1, 1, 1])[:3], dtype=np.float64)
        self.metallic = float(pm.get("metallicFactor", 1.0))
        self.alpha = max(float(pm.get("roughnessFactor", 1.0)) ** 2, 1e-4)
        sp = ext.get("KHR_materials_specular", {})
        self.spec = float(sp.get("specularFactor", 1.0))
        self.spec_color = np.asarray(sp.get("specularColorFactor", [1, 1, 1]), dtype=np.float64)
        self.ior = float(ext.get("KHR_materials_ior", {}).get("ior", 1.5))
        cc = ext.get("KHR_materials_clearcoat", {})
        self.coat = float(cc.get("clearcoatFactor", 0.0))
        self.coat_alpha = max(float(cc.get("clearcoatRoughnessFactor", 0.0)) ** 2, 1e-4)
        self.fresnel = fresnel

    @staticmethod
    def _ggx(alpha, nl, nv, nh):
        a2 = alpha * alpha
        d = a2 / (np.pi * (nh * nh * (a2 - 1) + 1) ** 2)
        g1 = lambda x: 2 * x / (x + np.sqrt(a2 + (1 - a2) * x * x))
        return d * g1(nl) * g1(nv) / (4 * nl * nv)

    def _dielectric_fr(self, vh):
        f0 = np.minimum(_f0_ior(self.ior) * self.spec_color, 1.0)
        if self.fresnel == "exact" and self.ior > 0:
            from . import fresnel
            return fresnel.dielectric(vh, self.ior)[..., None] * self.spec_color
        return f0 + (1 - f0) * ((1 - vh) ** 5)[..., None]

    def eval(self, wi, wo):
        wi, wo = (np.asarray(x, dtype=np.float64).reshape(-1, 3) for x in (wi, wo))
        wi = wi / np.linalg.norm(wi, axis=1, keepdims=True)
        wo = wo / np.linalg.norm(wo, axis=1, keepdims=True)
        nl, nv = wi[:, 2], wo[:, 2]
        up = (nl > 0) & (nv > 0)
        nl, nv = np.where(up, nl, 1.0), np.where(up, nv, 1.0)
        h = wi + wo
        h /= np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-12)
        nh, vh = np.clip(h[:, 2], 0, 1), np.clip(np.abs((wo * h).sum(1)), 0, 1)
        spec = self._ggx(self.alpha, nl, nv, nh)[:, None]
        schlick = ((1 - vh) ** 5)[:, None]
        metal = spec * (self.base + (1 - self.base) * schlick)
        fr = self._dielectric_fr(vh)
        scale = fr if self.fresnel == "schlick" else self._dielectric_fr(nv)
        dielectric = (1 - self.spec * scale.max(1, keepdims=True)) * self.base / np.pi + self.spec * fr * spec
        f = (1 - self.metallic) * dielectric + self.metallic * metal
        if self.coat > 0:
            fc = (0.04 + 0.96 * (1 - nv) ** 5)[:, None]
            f = (1 - self.coat * fc) * f + self.coat * fc * self._ggx(self.coat_alpha, nl, nv, nh)[:, None]
        return np.where(up[:, None], f, 0.0)


def gltf_problems(doc: dict) -> list[str]:
    """Structural problems of a glTF 2.0 material document (empty when valid): required
    fields, types and ranges of the core material and the three extensions."""
    out = []
    if doc.get("asset", {}).get("version") != "2.0":
        out.append("asset.version must be '2.0'")
    mats = doc.get("materials")
    if not isinstance(mats, list) or not mats:
        return out + ["materials must be a non-empty array"]
    used = set(doc.get("extensionsUsed", []))
    for i, m in enumerate(mats):
        pm = m.get("pbrMetallicRoughness", {})
        bc = pm.get("baseColorFactor", [1, 1, 1, 1])
        if len(bc) != 4 or not all(0 <= x <= 1 for x in bc):
            out.append(f"materials[{i}].baseColorFactor must be 4 numbers in [0, 1]")
        for k in ("metallicFactor", "roughnessFactor"):
            if not 0 <= pm.get(k, 1.0) <= 1:
                out.append(f"materials[{i}].{k} must be in [0, 1]")
        ext = m.get("extensions", {})
        for k in ext:
            if k not in used:
                out.append(f"materials[{i}]: extension {k} is not listed in extensionsUsed")
        ior = ext.get("KHR_materials_ior", {}).get("ior", 1.5)
        if not (ior == 0 or ior >= 1):
            out.append(f"materials[{i}].KHR_materials_ior.ior must be 0 or ≥ 1, got {ior}")
        sp = ext.get("KHR_materials_specular", {})
        if not 0 <= sp.get("specularFactor", 1.0) <= 1 or any(x < 0 for x in sp.get("specularColorFactor", [1, 1, 1])) \
                or len(sp.get("specularColorFactor", [1, 1, 1])) != 3:
            out.append(f"materials[{i}].KHR_materials_specular: specularFactor in [0, 1], specularColorFactor 3 numbers ≥ 0")
        cc = ext.get("KHR_materials_clearcoat", {})
        for k in ("clearcoatFactor", "clearcoatRoughnessFactor"):
            if not 0 <= cc.get(k, 0.0) <= 1:
                out.append(f"materials[{i}].KHR_materials_clearcoat.{k} must be in [0, 1]")
    return out


# ----------------------------------------------------------------------------- OpenPBR

def openpbr_parameters(params: dict, extras: dict | None = None) -> dict | None:
    """OpenPBR Surface 1.1 parameters for a fitted dictionary, or None if it does not map."""
    p, notes = pbr_fields(params)
    if p is None:
        return None
    ior, color, weight = p["ior"], p["spec_color"], p["spec"]
    if ior == 0.0 and weight > 0:   # a Schlick lobe of f0 = weight·colour: the dielectric whose F(0) is max(f0)
        f0 = float(np.clip(weight * color.max(), 1e-6, 0.999))
        ior, color, weight = (1 + math.sqrt(f0)) / (1 - math.sqrt(f0)), weight * color / f0, 1.0
        notes = notes + ["the ior = 0 Schlick lobe as a dielectric: specular_ior with F(0) = max(f0), specular_color = f0/max(f0)"]
    elif ior == 0.0:
        ior = 1.5
    return {"openpbr_version": "1.1",
            "base_weight": 1.0, "base_color": [*map(float, p["base"])], "base_metalness": p["metallic"],
            "specular_weight": float(weight), "specular_color": [*map(float, color)],
            "specular_roughness": float(np.clip(math.sqrt(p["alpha"]), 0, 1)), "specular_ior": float(ior),
            "coat_weight": p["coat"], "coat_roughness": float(np.clip(math.sqrt(p["coat_alpha"]), 0, 1)), "coat_ior": 1.5,
            "gonio": {"source": params, "notes": notes, **(extras or {})}}


def openpbr_bsdf(op: dict) -> GltfBSDF:
    """The single-scattering reading of OpenPBR parameters (exact dielectric Fresnel)."""
    mat = {"pbrMetallicRoughness": {"baseColorFactor": [*op["base_color"], 1.0], "metallicFactor": op["base_metalness"],
                                    "roughnessFactor": op["specular_roughness"]},
           "extensions": {"KHR_materials_ior": {"ior": op["specular_ior"]},
                          "KHR_materials_specular": {"specularFactor": op["specular_weight"], "specularColorFactor": op["specular_color"]},
                          "KHR_materials_clearcoat": {"clearcoatFactor": op["coat_weight"], "clearcoatRoughnessFactor": op["coat_roughness"]}}}
    b = GltfBSDF(mat, fresnel="exact")
    b.base = b.base * float(op.get("base_weight", 1.0))
    return b


# ----------------------------------------------------------------------------- re-fitting an export's own parameters

#: The fitter's smallest α (`gonio.fit`'s bound): a sharper lobe is a spike that the fit's pairs cannot see
#: but the dense validation set can, so the roughness factors (√α) start there.
_MIN_ROUGHNESS = math.sqrt(1e-3)
#: The fields a glTF re-fit varies: (where, key, size, lo, hi); `where` is pbrMetallicRoughness or an extension
#: (the clearcoat only where the mapping made one). Ranges are the format's (glTF 2.0 and its extensions); the
#: IOR is held to [1, 3] as the fitter's, and a Schlick lobe (ior = 0) keeps ior = 0 (F0 = specularColor).
_GLTF_FIELDS = (("pbrMetallicRoughness", "baseColorFactor", 3, 0.0, 1.0), ("pbrMetallicRoughness", "metallicFactor", 1, 0.0, 1.0),
                ("pbrMetallicRoughness", "roughnessFactor", 1, _MIN_ROUGHNESS, 1.0), ("KHR_materials_specular", "specularFactor", 1, 0.0, 1.0),
                ("KHR_materials_specular", "specularColorFactor", 3, 0.0, 1.0), ("KHR_materials_ior", "ior", 1, 1.0, 3.0),
                ("KHR_materials_clearcoat", "clearcoatFactor", 1, 0.0, 1.0),
                ("KHR_materials_clearcoat", "clearcoatRoughnessFactor", 1, _MIN_ROUGHNESS, 1.0))
#: OpenPBR Surface 1.1's parameters the re-fit varies, within their ranges (specular_ior: [1, 3] as the fitter's;
#: the coat only where the mapping made one).
_OPENPBR_FIELDS = (("base_color", 3, 0.0, 1.0), ("base_metalness", 1, 0.0, 1.0), ("specular_weight", 1, 0.0, 1.0),
                   ("specular_color", 3, 0.0, 1.0), ("specular_roughness", 1, _MIN_ROUGHNESS, 1.0), ("specular_ior", 1, 1.0, 3.0),
                   ("coat_weight", 1, 0.0, 1.0), ("coat_roughness", 1, _MIN_ROUGHNESS, 1.0))
#: Pairs of the re-fit's own set (drawn as the fit's, with another seed than the validation set).
REFIT_PAIRS = 2000


class _Slots:
    """Numbers inside a nested document, read and written as one vector with bounds."""

    def __init__(self, doc, slots):
        self.doc, self.slots = doc, []     # (container, key, size, lo, hi)
        for c, k, s, lo, hi in slots:
            if c is None or k not in c:
                continue
            v = np.atleast_1d(np.asarray(c[k], dtype=np.float64))[:s]
            if k == "ior" and v[0] == 0.0:
                continue                   # the Schlick form: F0 = specularColor, no IOR
            self.slots.append((c, k, s, min(lo, float(v.min())), max(hi, float(v.max()))))

    def get(self) -> np.ndarray:
        return np.concatenate([np.atleast_1d(np.asarray(c[k], dtype=np.float64))[:s] for c, k, s, _, _ in self.slots])

    def bounds(self):
        lo = np.concatenate([np.full(s, lo) for _, _, s, lo, _ in self.slots])
        hi = np.concatenate([np.full(s, hi) for _, _, s, _, hi in self.slots])
        return lo, hi

    def set(self, x):
        i = 0
        for c, k, s, _, _ in self.slots:
            v = [float(t) for t in x[i:i + s]]
            if isinstance(c[k], list):
                c[k] = v + list(c[k][s:])        # baseColorFactor keeps its alpha
            else:
                c[k] = v[0]
            i += s


def _refit(doc: dict, slots: _Slots, bsdf_of, fs, metric: str, max_nfev: int = 20) -> tuple[dict, float, float]:
    """Bounded least squares (scipy's trust-region reflective, forward differences) of the export's own
    parameters against the fit set `fs`, from the mapped values: (doc, error before, error after) on `fs`."""
    from scipy.optimize import least_squares

    from . import metric as _metric
    sw = np.sqrt(fs.weight)[:, None] / math.sqrt(fs.target.size)
    lo, hi = slots.bounds()
    span = np.where(hi > lo, hi - lo, 1.0)
    x0 = slots.get()

    def res(u):
        slots.set(lo + u * span)
        return (_metric.residual(metric, fs.values(bsdf_of(doc)), fs.target, fs.cos_i) * sw).ravel()

    u0 = np.clip((x0 - lo) / span, 0.0, 1.0)
    before = float(np.sqrt(np.sum(res(u0) ** 2)))
    r = least_squares(res, u0, bounds=(0.0, 1.0), method="trf", diff_step=1e-3, max_nfev=max_nfev)
    after = float(np.sqrt(np.sum(r.fun ** 2)))
    slots.set(lo + (r.x if after < before else u0) * span)
    return doc, before, min(before, after)


def refit_gltf(doc: dict, fs, metric: str = "rms") -> dict:
    """`doc` (a `gltf_document`) with its material's factors re-fitted to the fit set `fs`
    (a `gonio.metric.ValidationSet`), within glTF's ranges; a note records both errors."""
    m = doc["materials"][0]
    where = {w: (m["pbrMetallicRoughness"] if w == "pbrMetallicRoughness" else m.get("extensions", {}).get(w)) for w, *_ in _GLTF_FIELDS}
    slots = _Slots(doc, [(where[w], k, s, lo, hi) for w, k, s, lo, hi in _GLTF_FIELDS])
    doc, before, after = _refit(doc, slots, lambda d: GltfBSDF(d["materials"][0]), fs, metric)
    m["extras"]["gonio"]["notes"].append(f"factors re-fitted to the data within glTF's ranges, from the mapped values: "
                                         f"{metric} {before:.4g} → {after:.4g} on the fit's pairs")
    return doc


def refit_openpbr(op: dict, fs, metric: str = "rms") -> dict:
    """`op` (`openpbr_parameters`) re-fitted to the fit set `fs` within OpenPBR's ranges; a note records both errors."""
    coat = op.get("coat_weight", 0.0) > 0
    slots = _Slots(op, [(op, k, s, lo, hi) for k, s, lo, hi in _OPENPBR_FIELDS if coat or not k.startswith("coat")])
    op, before, after = _refit(op, slots, openpbr_bsdf, fs, metric)
    op["gonio"]["notes"].append(f"parameters re-fitted to the data within OpenPBR's ranges, from the mapped values: "
                                f"{metric} {before:.4g} → {after:.4g} on the fit's pairs")
    return op


# ----------------------------------------------------------------------------- writing and reading back

def read_back(fmt: str, path) -> Any:
    """The BSDF an export file describes, read from the file (for its error)."""
    text = Path(path).read_text(encoding="utf-8")
    if fmt == "json":
        return _bsdf.load(json.loads(text))
    if fmt == "xml":
        return _bsdf.load(dict_from_xml(text.split("-->", 1)[-1] if text.startswith("<!--") else text))
    if fmt == "gltf":
        return GltfBSDF(json.loads(text)["materials"][0])
    if fmt == "openpbr":
        return openpbr_bsdf(json.loads(text))
    raise ValueError(f"unknown export format '{fmt}' (one of {', '.join(FORMATS)})")


def _texts(params: dict, stem: str, fs=None, metric: str = "rms") -> dict:
    """{format: (text, notes)} of every format the model maps to; with a fit set `fs`, the glTF and
    OpenPBR parameters are re-fitted to it (`refit_gltf`, `refit_openpbr`)."""
    out = {"json": (json.dumps(mitsuba_dict(params), indent=2) + "\n", []),
           "xml": (mitsuba_xml(params, comment=f"gonio fit: {stem}"), [])}
    if not _all_mitsuba(params):
        out["xml"] = (out["xml"][0], ["a gonio model: Mitsuba 3 cannot load this snippet, gonio's scene reader can"])
    doc = gltf_document(params, name=stem)
    if doc is not None and fs is not None:
        doc = refit_gltf(doc, fs, metric)
    if doc is not None:
        out["gltf"] = (json.dumps(doc, indent=2) + "\n", doc["materials"][0]["extras"]["gonio"]["notes"])
    op = openpbr_parameters(params)
    if op is not None and fs is not None:
        op = refit_openpbr(op, fs, metric)
    if op is not None:
        out["openpbr"] = (json.dumps(op, indent=2) + "\n", op["gonio"]["notes"])
    return out


# The models whose dictionary is Mitsuba 3's own, as the core declares them.
_MITSUBA_TYPES = {m["name"] for m in _bsdf.models() if m["mitsuba"]}


def _all_mitsuba(d: dict) -> bool:
    return d.get("type") in _MITSUBA_TYPES and all(_all_mitsuba(v) for v in d.values() if isinstance(v, dict))


def export(result, out_dir, stem: str | None = None, error=None, refit: bool = True) -> list[dict]:
    """Write every form of `result`'s material into `out_dir`; return one entry per file with its
    error and standard error, re-evaluated from the file by `error(bsdf) -> {metric: Estimate}`
    (default: `scorer(result)`, the dense error of `gonio.metric`). refit: the glTF and OpenPBR
    parameters are re-fitted to the target (on `REFIT_PAIRS` pairs drawn apart from the validation
    set), from the mapped values, so each states the best error its format reaches, not the mapping's."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = stem or f"{Path(result.target).stem}__{result.model}"
    score = error or scorer(result)
    fs = None
    if refit:
        from . import metric
        fs = metric.validation_set(_target_of(result), n=REFIT_PAIRS, seed=1)
    entries = []
    for fmt, (text, notes) in _texts(result.params, stem, fs, result.metric).items():
        path = out / (stem + _SUFFIX[fmt])
        write_text(path, text)
        e = score(read_back(fmt, path))
        entries.append({"format": fmt, "path": os.fspath(path), "error": {m: v.value for m, v in e.items()},
                        "stderr": {m: v.stderr for m, v in e.items()}, "notes": notes})
    return entries


def _target_of(result):
    return result._target_obj if result._target_obj is not None else result.target


def scorer(result):
    """A function bsdf -> {metric: Estimate}: the dense error of `gonio.metric` against `result`'s
    target (60,000 importance-sampled pairs, the set `gonio.fit` validates on), drawn once."""
    from . import metric

    vs = metric.validation_set(_target_of(result))

    def score(bsdf):
        f = vs.values(bsdf)
        return {m: vs.error_of(f, m) for m in metric.METRICS}
    return score


# ----------------------------------------------------------------------------- loading a saved fit

def fit_params(data: Any, where: str = "the fit JSON") -> dict:
    """The material dictionary in a saved fit: a fit report (`report.json`, a
    `FitResult.to_dict()`), a one-fit `results.json` list, or a plain dictionary."""
    if isinstance(data, list):
        ok = [r for r in data if isinstance(r, dict) and "params" in r]
        if len(ok) > 1:
            raise ValueError(f"{where}: a list of {len(ok)} fits; load one of them (gonio.load_fit(path, index=N))")
        data = ok[0] if ok else data
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a JSON dictionary (a BSDF dictionary or a fit report), got {type(data).__name__}")
    if "failed" in data:
        raise ValueError(f"{where}: this fit failed ({data['failed']}); it has no material")
    if "params" in data and "model" in data:
        data = data["params"]
    if not isinstance(data, dict) or "type" not in data:
        raise ValueError(f"{where}: no material dictionary (a fit report has 'params', a BSDF dictionary 'type')")
    return data


def load_fit(path, index: int | None = None):
    """The fitted BSDF saved in `path`: `report.json` of `gonio fit -o`, an entry of
    `results.json` (`index`), or an exported material JSON. Errors name the file."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"{p}: no such file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{p}: not a JSON fit report: {e}") from None
    if index is not None:
        if not isinstance(data, list) or not -len(data) <= index < len(data):
            raise ValueError(f"{p}: no fit number {index}")
        data = data[index]
    params = fit_params(data, where=os.fspath(p))
    try:
        return _bsdf.load(params)
    except (ValueError, TypeError) as e:
        raise ValueError(f"{p}: the fitted material does not load: {e}") from None
