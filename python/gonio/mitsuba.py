"""gonio's BSDFs inside Mitsuba 3: a BSDF plugin registered with `mi.register_bsdf`.

>>> import mitsuba as mi
>>> mi.set_variant("llvm_ad_rgb")             # or scalar_rgb, cuda_ad_rgb, ...
>>> import gonio.mitsuba
>>> gonio.mitsuba.register()                  # the plugin type "gonio"
>>> bsdf = mi.load_dict({"type": "gonio", "model": "ward", "alpha_u": 0.1, "alpha_v": 0.3})
>>> bsdf = mi.load_dict({"type": "gonio", "model": '{"type": "lafortune", "lobes": ...}'})  # a gonio dict as JSON
>>> bsdf = mi.load_dict({"type": "gonio", "model": "btf", "filename": "weave.gbtf"})
>>> bsdf = mi.load_dict({"type": "gonio", "model": json.dumps(
...     {"type": "ward", "alpha_u": {"type": "bitmap", "filename": "alpha.exr"}, "alpha_v": 0.3})})

In a scene file: ``<bsdf type="gonio"><string name="model" value="oren_nayar"/>
<float name="sigma" value="0.3"/></bsdf>``. Every other property is a
parameter of the gonio model (floats, integers, booleans, strings, RGB
values); textures (and any other nested object) are written inside the gonio
dictionary given as JSON in `model`. Relative file names (`filename`, at any
depth) are resolved by Mitsuba's file resolver, which knows the scene's folder.
This gives Mitsuba the models it lacks: ward, lafortune, phong, blinn_phong,
ashikhmin_shirley, oren_nayar, cook_torrance, merl, tabulated and btf, and
textured parameters on every one of them.

eval, sample and pdf call gonio's batch API on the whole wavefront: a Dr.Jit
(3, N) direction array becomes an (N, 3) Fortran-ordered numpy array (its
transpose), which the core reads in place as columns. A spatially varying
model (textured parameters, a btf) is also handed `si.uv`, the (2, N) array's
transpose, and evaluated per lane at its own (u, v); a uniform one is not.

Conventions (docs/conventions.md, "Mitsuba 3"): Mitsuba's `si.wi` is gonio's
`wo` (toward the viewer) and the direction Mitsuba passes to `eval` or
samples is gonio's `wi`; Mitsuba's `eval` includes |cos θ| of that direction,
gonio's does not; the sample weight f·|cos θi|/pdf and the pdf are the same
in both. Surface coordinates are Mitsuba's `si.uv`, which for Mitsuba's
shapes are those of gonio's renderer (a sphere's (φ/2π, θ/π), a mesh's
texture coordinates), so a texture lands where it does in either renderer.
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
                                "equivalent (give floats, integers, booleans, strings or RGB values; write textures "
                                "inside the gonio dictionary given as JSON in 'model')") from None
    return d


def _resolve_files(d, resolve):
    """`d` with every relative `filename` (at any depth) passed through `resolve`."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            v = _resolve_files(v, resolve)
        elif k == "filename" and isinstance(v, str):
            v = resolve(v)
        out[k] = v
    return out


def _columns(v) -> np.ndarray:
    """A Dr.Jit 3-vector (scalar or wavefront) as (N, 3) float32; (3, N) arrays give their
    transpose, Fortran-ordered, which gonio reads in place."""
    a = np.asarray(v, dtype=np.float32)
    return a.reshape(1, 3) if a.ndim == 1 else a.T


def _uv_columns(uv) -> np.ndarray:
    """Mitsuba's `si.uv` (scalar or wavefront) as (N, 2) float32, Fortran-ordered as `_columns`.
    Lanes Mitsuba leaves undefined (inactive ones) may hold NaN: they become (0, 0),
    as gonio refuses non-finite uv and those lanes are masked out anyway."""
    a = np.asarray(uv, dtype=np.float32)
    a = a.reshape(1, 2) if a.ndim == 1 else a.T
    return a if np.isfinite(a).all() else np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)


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
            resolver = mi.file_resolver()
            self.model = _resolve_files(_model_dict(props), lambda f: str(resolver.resolve(f)))
            self.bsdf: BSDF = load(self.model)
            # Only a spatially varying model is handed si.uv (a uniform one would ignore it).
            self.textured = self.bsdf.spatially_varying
            lobes = int(self.bsdf.flags)
            flags = 0
            for g, m in flag_of.items():
                if lobes & g == g:
                    flags |= m
            self.m_flags = flags | int(mi.BSDFFlags.FrontSide)
            self.m_components = [self.m_flags]

        def _importance(self, ctx) -> bool:
            return ctx.mode == mi.TransportMode.Importance

        def _uv(self, si):
            return _uv_columns(si.uv) if self.textured else None

        def sample(self, ctx, si, sample1, sample2, active=True):
            evaluated()
            wo = _columns(si.wi)
            # u = (sample1, sample2.x, sample2.y), the uniforms Mitsuba's own plugins use in that order
            # as columns (Fortran order) like wo, so that the outputs are columns too: no transposes
            u = np.stack([np.atleast_1d(np.asarray(x, np.float32)) for x in (sample1, sample2.x, sample2.y)]).T
            s = self.bsdf.sample(wo, u, self._uv(si), importance=self._importance(ctx))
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
            f = self.bsdf.eval(wi, _columns(si.wi), self._uv(si), importance=self._importance(ctx)) * np.abs(wi[:, 2:3])
            return dr.select(active, to_color(f), 0.0)

        def pdf(self, ctx, si, wo, active=True):
            evaluated()
            p = self.bsdf.pdf(_columns(wo), _columns(si.wi), self._uv(si), importance=self._importance(ctx))
            return dr.select(active, to_float(p), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"GonioBSDF[{self.bsdf!r}]"

    mi.register_bsdf(name, lambda props: GonioBSDF(props))
