//! # `blendbsdf`: a linear blend of two BSDFs
//!
//! f = (1 − w) f₀ + w f₁ with the blend weight w in [0, 1] (a number or a
//! texture, clamped as in Mitsuba), f₀ and f₁ the two nested BSDFs in the
//! order given. A convex combination of plausible BSDFs is plausible (it stays
//! reciprocal and energy conserving). Useful for mixtures that are not
//! layered: dust over metal, a masked decal.
//!
//! Sampling (Mitsuba 3.9's): `u.x` picks BSDF 1 when u.x ≤ w and BSDF 0
//! otherwise, rescaled for reuse; the chosen BSDF draws `wi`, and the
//! returned pdf and weight are those of the whole mixture,
//! pdf = (1 − w) p₀ + w p₁ and weight = f cos θi / pdf (one-sample MIS with
//! the balance heuristic). For a delta lobe the other BSDF's density is
//! meaningless (a discrete probability cannot be added to a density), so
//! there gonio returns the chosen lobe's discrete probability times its
//! selection probability and its own weight; Mitsuba 3.9 mixes them, which
//! differs only where the other BSDF is non-zero in the mirror direction.
//!
//! Parameters: `weight` (number or texture; Mitsuba requires it, gonio
//! defaults to 0.5), and two nested BSDF dictionaries (any key names, in
//! order). Without nested BSDFs gonio blends a `diffuse` and a
//! `roughconductor` with their defaults, so `{"type": "blendbsdf"}` loads.
//!
//! Reference: Mitsuba 3 `blendbsdf.cpp`; Veach 1997 §9.2 (one-sample MIS).

use super::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::params::{ParamDecl, Params};
use crate::simd::{Dirs, Mask, Rgbs, LANES};
use crate::texture::Tex;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] =
    &[ParamDecl::float("weight", 0.5, 0.0, 1.0, "blend weight w: f = (1 − w)·f(first BSDF) + w·f(second BSDF)").textured()];

pub static MODEL: Model = Model {
    name: "blendbsdf",
    summary: "linear blend (1 − w)·f₀ + w·f₁ of two nested BSDFs",
    paper: "Mitsuba 3 blendbsdf; Veach 1997 §9.2 (one-sample MIS)",
    params: PARAMS,
    anisotropic: true,
    plausible: true,
    mitsuba: true,
    nested: 2,
    build: Build::Nested { build, defaults: &["diffuse", "roughconductor"] },
};

fn build(p: &Params, nested: Vec<Arc<dyn Bsdf>>) -> Result<Arc<dyn Bsdf>> {
    if nested.len() != 2 {
        return Err(Error::Invalid(format!("blendbsdf: needs exactly two nested BSDFs, got {}", nested.len())));
    }
    Ok(Arc::new(BlendBsdf { weight: p.tex("weight")?, bsdfs: [nested[0].clone(), nested[1].clone()] }))
}

#[derive(Debug, Clone)]
pub struct BlendBsdf {
    pub weight: Tex,
    pub bsdfs: [Arc<dyn Bsdf>; 2],
}

impl BlendBsdf {
    fn w(&self, ctx: &Context) -> f32 {
        self.weight.eval_f(ctx.uv).clamp(0.0, 1.0)
    }
}

impl Bsdf for BlendBsdf {
    fn flags(&self) -> Lobe {
        self.bsdfs[0].flags() | self.bsdfs[1].flags()
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        let w = self.w(ctx);
        self.bsdfs[0].eval(ctx, wi, wo) * (1.0 - w) + self.bsdfs[1].eval(ctx, wi, wo) * w
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        let w = self.w(ctx);
        self.bsdfs[0].pdf(ctx, wi, wo) * (1.0 - w) + self.bsdfs[1].pdf(ctx, wi, wo) * w
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        let w = self.w(ctx);
        let (f0, p0) = self.bsdfs[0].eval_pdf(ctx, wi, wo);
        let (f1, p1) = self.bsdfs[1].eval_pdf(ctx, wi, wo);
        (f0 * (1.0 - w) + f1 * w, p0 * (1.0 - w) + p1 * w)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let w = self.w(ctx);
        // (chosen index, probability of the chosen one, rescaled u.x)
        // (w = 0 never picks BSDF 1, even for u.x = 0, where Mitsuba divides 0 by 0.)
        let (k, pk, ux) = if u.x > w || w == 0.0 { (0, 1.0 - w, ((u.x - w) / (1.0 - w)).max(0.0)) } else { (1, w, u.x / w) };
        // u.x equal to the weight rescales to 1; the nested BSDF expects [0, 1).
        let ux = ux.min(1.0 - f32::EPSILON / 2.0);
        let s = self.bsdfs[k].sample(ctx, wo, Vec3::new(ux, u.y, u.z))?;
        if s.lobe.is_delta() {
            let pdf = s.pdf * pk;
            return (pdf > 0.0).then_some(Sample { pdf, ..s });
        }
        let (fo, po) = self.bsdfs[1 - k].eval_pdf(ctx, s.wi, wo);
        let pdf = pk * s.pdf + (1.0 - pk) * po;
        if !(pdf > 0.0) {
            return None;
        }
        let weight = (s.weight * (pk * s.pdf) + fo * ((1.0 - pk) * s.wi.z.abs())) / pdf;
        if !weight.is_finite() {
            return None;
        }
        Some(Sample { weight, pdf, ..s })
    }

    fn is_spatially_varying(&self) -> bool {
        !self.weight.is_const() || self.bsdfs.iter().any(|b| b.is_spatially_varying())
    }

    // Chunks: both nested BSDFs' chunk kernels, blended (sample stays per pair).
    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut Rgbs) {
        let w = self.w(ctx);
        let mut f1 = Rgbs::default();
        self.bsdfs[0].eval_chunk(ctx, wi, wo, valid, n, out);
        self.bsdfs[1].eval_chunk(ctx, wi, wo, valid, n, &mut f1);
        crate::simd_dispatch!(blend_rgb(w, &f1, out));
    }

    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, n: usize, out: &mut [f32; LANES]) {
        let w = self.w(ctx);
        let mut p1 = [0.0; LANES];
        self.bsdfs[0].pdf_chunk(ctx, wi, wo, valid, n, out);
        self.bsdfs[1].pdf_chunk(ctx, wi, wo, valid, n, &mut p1);
        crate::simd_dispatch!(blend_f32(w, &p1, out));
    }
}

/// out = (1 − w) out + w f1, per channel.
#[inline(always)]
fn blend_rgb(w: f32, f1: &Rgbs, out: &mut Rgbs) {
    for i in 0..LANES {
        out.x[i] = out.x[i] * (1.0 - w) + f1.x[i] * w;
        out.y[i] = out.y[i] * (1.0 - w) + f1.y[i] * w;
        out.z[i] = out.z[i] * (1.0 - w) + f1.z[i] * w;
    }
}

#[inline(always)]
fn blend_f32(w: f32, p1: &[f32; LANES], out: &mut [f32; LANES]) {
    for i in 0..LANES {
        out[i] = out[i] * (1.0 - w) + p1[i] * w;
    }
}
