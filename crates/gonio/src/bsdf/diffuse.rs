//! # `diffuse`: the ideal diffuse (Lambertian) reflector
//!
//! Light is scattered equally into every direction of the upper hemisphere:
//! f = ρd / π, where ρd (`reflectance`) is the fraction of incident power
//! reflected (the albedo). One-sided: zero when either direction is below
//! the surface. Sampled by cosine-weighted hemisphere sampling (Malley's
//! method on Shirley & Chiu's concentric disk), so `weight` = ρd exactly.
//!
//! Parameters (Mitsuba 3's `diffuse`): `reflectance` (rgb or texture, 0.5).
//!
//! Reference: J. H. Lambert, *Photometria*, 1760; pbrt-v4 §9.2.

use super::{weighted, Bsdf, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::sampling::{square_to_cosine_hemisphere, cosine_hemisphere, square_to_cosine_hemisphere_pdf};
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use crate::texture::Tex;
use std::f32::consts::FRAC_1_PI;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[ParamDecl::rgb("reflectance", 0.5, 0.0, 1.0, "diffuse albedo ρd (fraction of incident power reflected)")];

pub static MODEL: Model = Model {
    name: "diffuse",
    summary: "Lambertian (ideal diffuse) reflection, f = ρd/π",
    paper: "Lambert 1760; pbrt-v4 §9.2",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build,
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    Ok(Arc::new(Diffuse { reflectance: p.tex("reflectance")? }))
}

#[derive(Debug, Clone)]
pub struct Diffuse {
    pub reflectance: Tex,
}

impl Diffuse {
    pub fn new(reflectance: Rgb) -> Diffuse {
        Diffuse { reflectance: Tex::Const(reflectance) }
    }
}

impl Bsdf for Diffuse {
    fn flags(&self) -> Lobe {
        Lobe::DIFFUSE_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        self.reflectance.eval(ctx.uv) * FRAC_1_PI
    }

    fn pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        square_to_cosine_hemisphere_pdf(wi)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = square_to_cosine_hemisphere(Vec2::new(u.y, u.z));
        let pdf = square_to_cosine_hemisphere_pdf(wi);
        weighted(wi, self.reflectance.eval(ctx.uv) * FRAC_1_PI, pdf, Lobe::DIFFUSE_REFLECTION, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        !self.reflectance.is_const()
    }

    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        let f = self.reflectance.eval(ctx.uv) * FRAC_1_PI;
        crate::simd_dispatch!(eval_lanes(f, wi, wo, valid, out))
    }

    fn pdf_chunk(&self, _ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        crate::simd_dispatch!(pdf_lanes(wi, wo, valid, out))
    }

    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        let f = self.reflectance.eval(ctx.uv) * FRAC_1_PI;
        crate::simd_dispatch!(sample_lanes(f, wo, u, valid, out))
    }
}

#[inline(always)]
fn eval_lanes(f: Rgb, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    for i in 0..LANES {
        let m = if wi.z[i] > 0.0 && wo.z[i] > 0.0 { valid[i] } else { 0.0 };
        out.x[i] = f.x * m;
        out.y[i] = f.y * m;
        out.z[i] = f.z * m;
    }
}

#[inline(always)]
fn pdf_lanes(wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    for i in 0..LANES {
        let m = if wi.z[i] > 0.0 && wo.z[i] > 0.0 { valid[i] } else { 0.0 };
        out[i] = wi.z[i] * FRAC_1_PI * m;
    }
}

/// `sample` per lane: the concentric map of `square_to_cosine_hemisphere`, with selects.
#[inline(always)]
fn sample_lanes(f: Rgb, wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    for i in 0..LANES {
        let (px, py, z) = cosine_hemisphere(u.y[i], u.z[i]);
        let pdf = FRAC_1_PI * z;
        let ok = valid[i] != 0.0 && wo.z[i] > 0.0 && pdf > 0.0;
        let k = z / pdf;
        out.wi.x[i] = if ok { px } else { 0.0 };
        out.wi.y[i] = if ok { py } else { 0.0 };
        out.wi.z[i] = if ok { z } else { 0.0 };
        out.weight.x[i] = if ok { f.x * k } else { 0.0 };
        out.weight.y[i] = if ok { f.y * k } else { 0.0 };
        out.weight.z[i] = if ok { f.z * k } else { 0.0 };
        out.pdf[i] = if ok { pdf } else { 0.0 };
        out.lobe[i] = if ok { Lobe::DIFFUSE_REFLECTION.0 } else { 0 };
        out.eta[i] = 1.0;
    }
}
