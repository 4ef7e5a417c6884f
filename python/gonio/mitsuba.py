"""gonio's BSDFs inside Mitsuba 3: a BSDF plugin registered with `mi.register_bsdf`.

>>> import mitsuba as mi
>>> mi.set_variant("llvm_ad_rgb")             # or scalar_rgb, cuda_ad_rgb, ...
>>> import gonio.mitsuba
>>> gonio.mitsuba.register()                  # the plugin type "gonio"
>>> bsdf = mi.load_dict({"type": "gonio", "model": "ward", "alpha_u": 0.1, "alpha_v": 0.3})
>>> bsdf = mi.load_dict({"type": "gonio", "model": '{"type": "lafortune", "lobes": ...}'})  # a gonio dict as JSON

In a scene file: ``<bsdf type="gonio"><string name="model" value="oren_nayar"/>
<float name="sigma" value="0.3"/></bsdf>``. Every other property is a
parameter of the gonio model (floats, integers, booleans, strings, RGB
values). This gives Mitsuba the models it lacks: ward, lafortune, phong,
blinn_phong, ashikhmin_shirley, oren_nayar, cook_torrance, merl, tabulated.

eval, sample and pdf call gonio's batch API on the whole wavefront: a Dr.Jit
(3, N) direction array becomes an (N, 3) Fortran-ordered numpy array (its
transpose), which the core reads in place as columns.

Conventions (docs/conventions.md, "Mitsuba 3"): Mitsuba's `si.wi` is gonio's
`wo` (toward the viewer) and the direction Mitsuba passes to `eval` or
samples is gonio's `wi`; Mitsuba's `eval` includes |cos θ| of that direction,
gonio's does not; the sample weight f·|cos θi|/pdf and the pdf are the same
in both. Spatially varying gonio models (textured parameters, btf) are
refused: the batch API has no per-lane (u, v) for sample and pdf.
"""

from __future__ import annotations

import json

import numpy as np

from ._bsdf import BSDF, Lobe, load

PLUGIN = "gonio"

# gonio's lobe bits → the names of Mitsuba's BSDFFlags
_LOBES = {
    Lobe.DIFFUSE_REFLECTION: "DiffuseReflection", Lobe.GLOSSY_REFLECTION: "GlossyReflection",
    Lobe.DELTA_REFLECTION: "DeltaReflection", Lobe.DIFFUSE_TRANSMISSION: "DiffuseTransmission",
    Lobe.GLOSSY_TRANSMISSION: "GlossyTransmission", Lobe.DELTA_TRANSMISSION: "DeltaTransmission",
}


def _model_dict(props) -> dict:
    """The gonio dictionary of a plugin's properties: `model` (a name or a JSON dict) and the parameters."""
    names = list(props.keys())
    if "model" not in names:
        raise ValueError("gonio Mitsuba plugin: property 'model' (a gonio model name or a JSON dictionary) is required")
    model = props["model"]
    if not isinstance(model, str):
        raise TypeError(f"gonio Mitsuba plugin: property 'model' must be a string, got {type(model).__name__}")
    if model.lstrip().startswith("{"):
        try:
            d = json.loads(model)
        except json.JSONDecodeError as e:
            raise ValueError(f"gonio Mitsuba plugin: property 'model' is not valid JSON: {e}") from None
    else:
        d = {"type": model}
    for k in names:
        if k in ("model", "id") or k.startswith("_"):
            continue
        v = props[k]
        if isinstance(v, (bool, int, float, str)):
            d[k] = v
        else:  # Mitsuba's colours and vectors
            try:
                d[k] = [float(x) for x in v]
            except TypeError:
                raise TypeError(f"gonio Mitsuba plugin: property '{k}' of type {type(v).__name__} has no gonio "
                                "equivalent (give floats, integers, booleans, strings or RGB values)") from None
    return d


def _columns(v) -> np.ndarray:
    """A Dr.Jit 3-vector (scalar or wavefront) as (N, 3) float32; (3, N) arrays give their
    transpose, Fortran-ordered, which gonio reads in place."""
    a = np.asarray(v, dtype=np.float32)
    return a.reshape(1, 3) if a.ndim == 1 else a.T


def register(name: str = PLUGIN) -> None:
    """Register the plugin type `name` for the variant set now (`mi.set_variant` first).
    Registering again (e.g. for another variant) replaces the earlier class.

    In a JIT variant (llvm_*, cuda_*) this also turns off Dr.Jit's symbolic loops and
    calls (`JitFlag.SymbolicLoops`, `JitFlag.SymbolicCalls`): the plugin hands gonio
    whole evaluated wavefronts, which a symbolic (recorded, not yet run) loop does not
    have. Mitsuba then renders in its evaluated (wavefront) mode."""
    import drjit as dr
    import mitsuba as mi

    flag_of = {int(lobe): int(getattr(mi.BSDFFlags, f)) for lobe, f in _LOBES.items()}
    scalar = not dr.is_array_v(mi.Float)
    if not scalar:
        dr.set_flag(dr.JitFlag.SymbolicLoops, False)
        dr.set_flag(dr.JitFlag.SymbolicCalls, False)

    def evaluated():
        if not scalar and dr.flag(dr.JitFlag.SymbolicScope):
            raise RuntimeError("gonio Mitsuba plugin: called inside a symbolic Dr.Jit loop or call; gonio reads evaluated "
                               "wavefronts: keep dr.JitFlag.SymbolicLoops and SymbolicCalls off (gonio.mitsuba.register() sets them)")

    def lane_flags(lobe: np.ndarray) -> np.ndarray:
        out = np.zeros(lobe.shape, np.uint32)
        for g, m in flag_of.items():
            out[lobe == g] = m
        return out

    def to_float(x: np.ndarray):
        return mi.Float(float(x[0])) if scalar else mi.Float(x)

    def to_color(x: np.ndarray):
        return mi.Color3f(*(float(c) for c in x[0])) if scalar else mi.Color3f(x[:, 0], x[:, 1], x[:, 2])

    class GonioBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.model = _model_dict(props)
            if self.model.get("type") == "btf" or any(isinstance(v, dict) for v in self.model.values()):
                raise ValueError(f"gonio Mitsuba plugin: '{self.model.get('type')}' is spatially varying "
                                 "(textures or a BTF), which the plugin does not pass to gonio yet")
            self.bsdf: BSDF = load(self.model)
            lobes = int(self.bsdf.flags)
            flags = 0
            for g, m in flag_of.items():
                if lobes & g == g:
                    flags |= m
            self.m_flags = flags | int(mi.BSDFFlags.FrontSide)
            self.m_components = [self.m_flags]

        def _importance(self, ctx) -> bool:
            return ctx.mode == mi.TransportMode.Importance

        def sample(self, ctx, si, sample1, sample2, active=True):
            evaluated()
            wo = _columns(si.wi)
            # u = (sample1, sample2.x, sample2.y), the uniforms Mitsuba's own plugins use in that order
            u = np.stack([np.atleast_1d(np.asarray(x, np.float32)) for x in (sample1, sample2.x, sample2.y)], axis=1)
            s = self.bsdf.sample(wo, u, importance=self._importance(ctx))
            bs = mi.BSDFSample3f()
            bs.wo = mi.Vector3f(*(float(c) for c in s.wi[0])) if scalar else mi.Vector3f(s.wi[:, 0], s.wi[:, 1], s.wi[:, 2])
            bs.pdf = to_float(s.pdf)
            bs.eta = to_float(s.eta)
            bs.sampled_type = mi.UInt32(int(lane_flags(s.lobe)[0])) if scalar else mi.UInt32(lane_flags(s.lobe))
            bs.sampled_component = mi.UInt32(0)
            ok = active & (to_float(s.pdf) > 0)
            return bs, dr.select(ok, to_color(s.weight), 0.0)

        def eval(self, ctx, si, wo, active=True):
            evaluated()
            wi = _columns(wo)  # Mitsuba's wo is gonio's wi
            f = self.bsdf.eval(wi, _columns(si.wi), importance=self._importance(ctx)) * np.abs(wi[:, 2:3])
            return dr.select(active, to_color(f), 0.0)

        def pdf(self, ctx, si, wo, active=True):
            evaluated()
            p = self.bsdf.pdf(_columns(wo), _columns(si.wi), importance=self._importance(ctx))
            return dr.select(active, to_float(p), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"GonioBSDF[{self.bsdf!r}]"

    mi.register_bsdf(name, lambda props: GonioBSDF(props))
