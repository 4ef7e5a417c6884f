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

use super::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::batch::{EvalTask, Lanes, PdfTask, SampleTask};
use crate::error::Result;
use crate::geometry::Vec3;
use crate::params::{ParamDecl, Params};
use crate::sampling::cosine_hemisphere;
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
    build: Build::Leaf(build),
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

    // The scalar path is the one-lane instance of the chunk kernels' formulas.
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        eval_lane(self.reflectance.eval(ctx.uv) * FRAC_1_PI, wi.z, wo.z, 1.0)
    }

    fn pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        pdf_lane(wi.z, wo.z, 1.0)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let (wi, weight, pdf, ok) = sample_lane(self.reflectance.eval(ctx.uv) * FRAC_1_PI, wo.z, u.y, u.z, 1.0);
        ok.then_some(Sample { wi, weight, pdf, lobe: Lobe::DIFFUSE_REFLECTION, eta: 1.0 })
    }

    fn is_spatially_varying(&self) -> bool {
        !self.reflectance.is_const()
    }

    fn eval_task(&self, ctx: &Context, t: &EvalTask<'_>) {
        let f = self.reflectance.eval(ctx.uv) * FRAC_1_PI;
        crate::simd_dispatch!(t.run(&Kernels(f)))
    }

    fn pdf_task(&self, _ctx: &Context, t: &PdfTask<'_>) {
        crate::simd_dispatch!(t.run(&Kernels(Rgb::ZERO)))
    }

    fn sample_task(&self, ctx: &Context, t: &SampleTask<'_>) {
        let f = self.reflectance.eval(ctx.uv) * FRAC_1_PI;
        crate::simd_dispatch!(t.run(&Kernels(f)))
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

/// f = ρ/π where both directions are above the surface.
#[inline(always)]
fn eval_lane(f: Rgb, wi_z: f32, wo_z: f32, valid: f32) -> Rgb {
    let m = if wi_z > 0.0 && wo_z > 0.0 { valid } else { 0.0 };
    f * m
}

/// cos θi / π where both directions are above the surface.
#[inline(always)]
fn pdf_lane(wi_z: f32, wo_z: f32, valid: f32) -> f32 {
    let m = if wi_z > 0.0 && wo_z > 0.0 { valid } else { 0.0 };
    wi_z * FRAC_1_PI * m
}

/// (wi, weight, pdf, drawn?): Malley's method on the concentric disk.
#[inline(always)]
fn sample_lane(f: Rgb, wo_z: f32, u1: f32, u2: f32, valid: f32) -> (Vec3, Rgb, f32, bool) {
    let (px, py, z) = cosine_hemisphere(u1, u2);
    let pdf = FRAC_1_PI * z;
    let ok = valid != 0.0 && wo_z > 0.0 && pdf > 0.0;
    let k = z / pdf;
    (if ok { Vec3::new(px, py, z) } else { Vec3::ZERO }, if ok { f * k } else { Rgb::ZERO }, if ok { pdf } else { 0.0 }, ok)
}

#[inline(always)]
fn eval_lanes(f: Rgb, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    for i in 0..LANES {
        out.set(i, eval_lane(f, wi.z[i], wo.z[i], valid[i]));
    }
}

#[inline(always)]
fn pdf_lanes(wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    for i in 0..LANES {
        out[i] = pdf_lane(wi.z[i], wo.z[i], valid[i]);
    }
}

#[inline(always)]
fn sample_lanes(f: Rgb, wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    for i in 0..LANES {
        let (wi, weight, pdf, ok) = sample_lane(f, wo.z[i], u.y[i], u.z[i], valid[i]);
        out.wi.set(i, wi);
        out.weight.set(i, weight);
        out.pdf[i] = pdf;
        out.lobe[i] = if ok { Lobe::DIFFUSE_REFLECTION.0 } else { 0 };
        out.eta[i] = 1.0;
    }
}

/// The lane kernels with f = ρ/π, as a `batch::Task` runs them (a struct with
/// `#[inline(always)]` methods, not a closure: see `batch::Lanes`).
struct Kernels(Rgb);

impl Lanes<Rgbs> for Kernels {
    #[inline(always)]
    fn lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _s: usize, _n: usize, out: &mut Rgbs) {
        eval_lanes(self.0, wi, wo, valid, out)
    }
}

impl Lanes<[f32; LANES]> for Kernels {
    #[inline(always)]
    fn lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _s: usize, _n: usize, out: &mut [f32; LANES]) {
        pdf_lanes(wi, wo, valid, out)
    }
}

impl Lanes<SampleLanes> for Kernels {
    #[inline(always)]
    fn lanes(&self, wo: &Dirs, u: &Dirs, valid: &Mask, _s: usize, _n: usize, out: &mut SampleLanes) {
        sample_lanes(self.0, wo, u, valid, out)
    }
}
