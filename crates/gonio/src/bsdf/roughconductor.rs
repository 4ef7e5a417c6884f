//! # `roughconductor`: a rough metal (microfacet reflection)
//!
//! A conductor whose surface is a random field of mirror microfacets with
//! normal distribution D (Beckmann or GGX, isotropic or anisotropic):
//!
//! f(wi, wo) = F(wo·h) D(h) G(wi, wo, h) / (4 cos θi cos θo),  h = (wi + wo)/|wi + wo|,
//!
//! with the exact complex Fresnel reflectance F of the metal and Smith's
//! masking-shadowing G (separable G1(wi) G1(wo) as in Mitsuba 3; the
//! height-correlated form with `height_correlated`). Sampling draws a
//! microfacet normal (visible normals by default) and reflects `wo` about it.
//! One-sided: zero when either direction is below the surface.
//!
//! Parameters (Mitsuba 3's `roughconductor`, same defaults): `distribution`
//! ("beckmann" | "ggx", beckmann), `alpha` (0.1) or `alpha_u` and `alpha_v`
//! (anisotropic: U along the tangent x, V along y), `sample_visible` (true),
//! `material` ("none" = 100 % reflecting, or a metal of `materials::METALS`)
//! or `eta` and `k` (rgb), `specular_reflectance` (rgb or texture, 1.0);
//! gonio's extension `height_correlated` (false).
//!
//! References: Cook & Torrance 1982; Walter, Marschner, Li & Torrance 2007,
//! "Microfacet Models for Refraction through Rough Surfaces" (EGSR);
//! Heitz 2014, "Understanding the Masking-Shadowing Function in
//! Microfacet-Based BRDFs" (JCGT 3(2)); Heitz & d'Eon 2014 and Heitz 2018,
//! "Sampling the GGX Distribution of Visible Normals" (JCGT 7(4)); Mitsuba 3
//! `roughconductor.cpp`.

use super::chunk_constants::ChunkConstants;
use super::rough::{Roughness, ALPHA, ALPHA_U, ALPHA_V, DISTRIBUTION, HEIGHT_CORRELATED, SAMPLE_VISIBLE};
use super::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::batch::{EvalTask, PdfTask, SampleTask};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel::conductor_rgb;
use crate::geometry::Vec3;
use crate::microfacet::Microfacet;
use crate::params::{ParamDecl, Params};
use crate::real::{Real, Rgb as RgbR, V3};
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use crate::texture::Tex;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    DISTRIBUTION,
    ALPHA,
    ALPHA_U,
    ALPHA_V,
    SAMPLE_VISIBLE,
    ParamDecl::choice(
        "material",
        super::conductor::METAL_NAMES,
        "none",
        "named metal (complex IOR from materials::METALS); 'none' = 100 % reflecting",
    ),
    ParamDecl::rgb("eta", 0.0, 0.0, 100.0, "real part η of the complex IOR (instead of material)").optional().no_texture().ui(0.0, 5.0),
    ParamDecl::rgb("k", 1.0, 0.0, 100.0, "imaginary part k (absorption) of the complex IOR").optional().no_texture().ui(0.0, 10.0),
    ParamDecl::rgb("specular_reflectance", 1.0, 0.0, 1.0, "tint of the reflection (not physical)"),
    HEIGHT_CORRELATED,
];

pub static MODEL: Model = Model {
    name: "roughconductor",
    summary: "rough metal: microfacet reflection (Beckmann or GGX) with complex Fresnel",
    paper: "Walter et al. 2007, Microfacet Models for Refraction through Rough Surfaces; Heitz 2014; Heitz 2018",
    params: PARAMS,
    anisotropic: true,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let (eta, k) = super::conductor::complex_ior(p)?;
    let mut b = RoughConductor {
        rough: Roughness::from_params(p)?,
        eta,
        k,
        specular_reflectance: p.tex("specular_reflectance")?,
        uniform: ChunkConstants::none(),
    };
    b.uniform = ChunkConstants::new(!b.is_spatially_varying(), |ctx| b.lane_constants(ctx));
    Ok(Arc::new(b))
}

#[derive(Debug, Clone)]
pub struct RoughConductor {
    pub rough: Roughness,
    pub eta: Rgb,
    pub k: Rgb,
    pub specular_reflectance: Tex,
    /// The chunk kernels' constants, made at load where nothing is textured.
    uniform: ChunkConstants<LaneConstants>,
}

/// A chunk's (or a scalar call's) microfacet, complex IOR η + ik and tint,
/// over any [`Real`] (f32 for the scalar path and the lane kernels; dual
/// numbers give derivatives from the same formulas). The Fresnel constants
/// η² − k², 4η²k² are loop-invariant in the lane loops.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneConstants<R: Real = f32> {
    pub(crate) mf: Microfacet<R>,
    pub(crate) eta: RgbR<R>,
    pub(crate) k: RgbR<R>,
    pub(crate) tint: RgbR<R>,
}

impl LaneConstants {
    /// These constants over a lane kernel's number type.
    #[inline(always)]
    fn cast<S: Real>(&self) -> LaneConstants<S> {
        LaneConstants { mf: self.mf.cast(), eta: self.eta.cast(), k: self.k.cast(), tint: self.tint.cast() }
    }
}

impl RoughConductor {
    fn lane_constants(&self, ctx: &Context) -> LaneConstants {
        LaneConstants { mf: self.rough.at(ctx.uv), eta: self.eta.into(), k: self.k.into(), tint: self.specular_reflectance.eval(ctx.uv).into() }
    }

    #[inline(always)]
    fn chunk_constants<'a>(&'a self, ctx: &Context, made: &'a mut Option<LaneConstants>) -> &'a LaneConstants {
        self.uniform.get(ctx, made, |c| self.lane_constants(c))
    }
}

impl Bsdf for RoughConductor {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION
    }

    // The scalar path is the one-lane instance of the chunk kernels' formulas.
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        eval_lane(&self.lane_constants(ctx), wi.into(), wo.into(), 1.0).into()
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        pdf_lane(&self.lane_constants(ctx).mf, wi.into(), wo.into(), 1.0)
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        let k = self.lane_constants(ctx);
        (eval_lane(&k, wi.into(), wo.into(), 1.0).into(), pdf_lane(&k.mf, wi.into(), wo.into(), 1.0))
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let (wi, weight, pdf, ok) = sample_lane(&self.lane_constants(ctx), wo.into(), u.y, u.z, 1.0);
        ok.then_some(Sample { wi: wi.into(), weight: weight.into(), pdf, lobe: Lobe::GLOSSY_REFLECTION, eta: 1.0 })
    }

    fn is_spatially_varying(&self) -> bool {
        self.rough.is_spatially_varying() || !self.specular_reflectance.is_const()
    }

    fn eval_task(&self, ctx: &Context, t: &EvalTask<'_>) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(R => k.mf.variant(), eval_task_lanes(k, t))
    }

    fn pdf_task(&self, ctx: &Context, t: &PdfTask<'_>) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(R => k.mf.variant(), pdf_task_lanes(k, t))
    }

    fn sample_task(&self, ctx: &Context, t: &SampleTask<'_>) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(R => k.mf.variant(), sample_task_lanes(k, t))
    }

    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(R => k.mf.variant(), eval_lanes(k, wi, wo, valid, out))
    }

    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(R => k.mf.variant(), pdf_lanes(k, wi, wo, valid, out))
    }

    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(R => k.mf.variant(), sample_lanes(k, wo, u, valid, out))
    }
}

/// f(wi, wo) = F(wo·h) D(h) G / (4 cos θo cos θi); 0 unless both directions
/// are above the surface and D(h) ≠ 0.
#[inline(always)]
pub(crate) fn eval_lane<R: Real>(k: &LaneConstants<R>, wi: V3<R>, wo: V3<R>, valid: f32) -> RgbR<R> {
    let mf = &k.mf;
    if mf.is_ggx() {
        return ggx_eval_lane(k, wi, wo, valid);
    }
    let zero = R::c(0.0);
    let h = (wi + wo).normalize();
    let d = mf.d(h);
    let g = if mf.height_correlated { mf.g(wo, wi, h) } else { mf.smith_g1(wo, h) * mf.smith_g1(wi, h) };
    let f = conductor_rgb(wo.dot(h), k.eta, k.k) * k.tint * (d * g / (wo.z * wi.z * 4.0));
    let ok = valid != 0.0 && wo.z > zero && wi.z > zero && d != zero;
    RgbR::select(ok, f, RgbR::splat(zero))
}

/// GGX f(wi, wo) with the algebra done once: three square roots and one
/// division for D·G / (4 cos θo cos θi) (against 3 and 6 in
/// the term-by-term form). Square roots and divisions are what a lane
/// kernel waits on, at any vector width. With H = wi + wo, L = |H|²
/// (unit inputs): h·wo = √L / 2, D = L² / (π αu αv q²) with
/// q = Hx²/αu² + Hy²/αv² + Hz², and Smith's G1(v) = 2 v.z / (v.z + s(v)),
/// s(v) = √(v.z² + αu² v.x² + αv² v.y²) (Walter et al. 2007, eq. 34, times
/// v.z / v.z), so D·G / (4 wo.z wi.z) = D / ((wo.z + s(wo)) (wi.z + s(wi)))
/// separable, D / (2 (s(wi) wo.z + s(wo) wi.z)) height-correlated
/// (Heitz 2014, eq. 99).
#[inline(always)]
fn ggx_eval_lane<R: Real>(k: &LaneConstants<R>, wi: V3<R>, wo: V3<R>, valid: f32) -> RgbR<R> {
    let mf = &k.mf;
    let zero = R::c(0.0);
    let h = wi + wo;
    let l = h.length_squared();
    let root_l = l.sqrt();
    let q = mf.ggx_q(h);
    let (s_i, s_o) = (mf.ggx_s(wi), mf.ggx_s(wo));
    let denom = if mf.height_correlated { s_o.mul_add(wi.z, s_i * wo.z) * 2.0 } else { (wo.z + s_o) * (wi.z + s_i) };
    let scale = l * l * mf.d_norm() / (q * q * denom);
    let f = conductor_rgb(root_l * 0.5, k.eta, k.k) * k.tint * scale;
    // As `Microfacet::d`: D·cos θm ≤ 1e-20 flushes to 0 (D·cos θm = L √L d_norm Hz / q²).
    let d_ok = l * root_l * mf.d_norm() * h.z > q * q * 1e-20;
    let ok = valid != 0.0 && wo.z > zero && wi.z > zero && d_ok && !mf.ggx_tan_overflows(wi) && !mf.ggx_tan_overflows(wo);
    RgbR::select(ok, f, RgbR::splat(zero))
}

/// The density of `sample`: it only exists where both directions see the
/// facet (as in Mitsuba's pdf()).
#[inline(always)]
pub(crate) fn pdf_lane<R: Real>(mf: &Microfacet<R>, wi: V3<R>, wo: V3<R>, valid: f32) -> R {
    let zero = R::c(0.0);
    if mf.is_ggx() && mf.sample_visible {
        // D G1(wo) / (4 wo.z) = L² d_norm / (2 q² (wo.z + s(wo))) with H = wi + wo
        // unnormalized (see `ggx_eval_lane`): one square root, one division.
        let h = wi + wo;
        let l = h.length_squared();
        let q = mf.ggx_q(h);
        let p = l * l * mf.d_norm() / (q * q * (wo.z + mf.ggx_s(wo)) * 2.0);
        let d_ok = l * l.sqrt() * mf.d_norm() * h.z > q * q * 1e-20;
        let ok = valid != 0.0 && wo.z > zero && wi.z > zero && d_ok && wo.dot(h) > zero && wi.dot(h) > zero && !mf.ggx_tan_overflows(wo);
        return R::select(ok, p, zero);
    }
    let h = (wi + wo).normalize();
    let d = mf.d(h);
    let (dot_o, dot_i) = (wo.dot(h), wi.dot(h));
    let pdf = if mf.sample_visible { d * mf.smith_g1(wo, h) / (wo.z * 4.0) } else { d * h.z / (dot_i * 4.0) };
    let ok = valid != 0.0 && wo.z > zero && wi.z > zero && d != zero && dot_o > zero && dot_i > zero;
    R::select(ok, pdf, zero)
}

/// (wi, weight = f cos θi / pdf simplified as in Mitsuba, pdf, drawn?) for
/// the uniforms (u1, u2): a microfacet normal, `wo` reflected about it.
#[inline(always)]
pub(crate) fn sample_lane<R: Real>(k: &LaneConstants<R>, wo: V3<R>, u1: R, u2: R, valid: f32) -> (V3<R>, RgbR<R>, R, bool) {
    let mf = &k.mf;
    let zero = R::c(0.0);
    let (m, pdf_num, pdf_den) = mf.sample_fraction(wo, u1, u2);
    let dot_o = wo.dot(m);
    let wi = m.mul_add(dot_o * 2.0, -wo);
    let dot_i = wi.dot(m);
    let w = if mf.sample_visible && !mf.height_correlated {
        mf.smith_g1(wi, m)
    } else if mf.sample_visible {
        mf.g(wo, wi, m) / mf.smith_g1(wo, m)
    } else {
        mf.g(wo, wi, m) * dot_o / (wo.z * m.z)
    };
    let pdf = pdf_num / (pdf_den * dot_i * 4.0);
    let weight = conductor_rgb(dot_o, k.eta, k.k) * k.tint * w;
    let inf = R::c(f32::INFINITY);
    let ok = valid != 0.0 && wo.z > zero && pdf_num > zero && wi.z > zero && w > zero && pdf > zero && pdf < inf && weight.sum().abs() < inf;
    (V3::select(ok, wi, V3::splat(zero)), RgbR::select(ok, weight, RgbR::splat(zero)), R::select(ok, pdf, zero), ok)
}

#[inline(always)]
fn eval_lanes<R: Real, const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    let k = LaneConstants { mf: k.mf.fixed::<GGX, VIS, HC>(), ..*k }.cast::<R>();
    for i in 0..LANES {
        out.set(i, eval_lane(&k, V3::from_vec3(wi.get(i)), V3::from_vec3(wo.get(i)), valid[i]).value());
    }
}

#[inline(always)]
fn pdf_lanes<R: Real, const GGX: bool, const VIS: bool, const HC: bool>(
    k: &LaneConstants,
    wi: &Dirs,
    wo: &Dirs,
    valid: &Mask,
    out: &mut [f32; LANES],
) {
    let mf = k.mf.fixed::<GGX, VIS, HC>().cast::<R>();
    for i in 0..LANES {
        out[i] = pdf_lane(&mf, V3::from_vec3(wi.get(i)), V3::from_vec3(wo.get(i)), valid[i]).value();
    }
}

#[inline(always)]
fn sample_lanes<R: Real, const GGX: bool, const VIS: bool, const HC: bool>(
    k: &LaneConstants,
    wo: &Dirs,
    u: &Dirs,
    valid: &Mask,
    out: &mut SampleLanes,
) {
    let k = LaneConstants { mf: k.mf.fixed::<GGX, VIS, HC>(), ..*k }.cast::<R>();
    for i in 0..LANES {
        let (wi, weight, pdf, ok) = sample_lane(&k, V3::from_vec3(wo.get(i)), R::c(u.y[i]), R::c(u.z[i]), valid[i]);
        out.wi.set(i, wi.value());
        out.weight.set(i, weight.value());
        out.pdf[i] = pdf.value();
        out.lobe[i] = if ok { Lobe::GLOSSY_REFLECTION.0 } else { 0 };
        out.eta[i] = 1.0;
    }
}

// The `batch::Lanes` glue of this model's lane kernels (shared with the other rough microfacet model).
super::rough::microfacet_task_lanes!();

#[cfg(test)]
mod tests {
    use super::*;
    use crate::microfacet::Distribution;
    use crate::real::Dual;

    /// The model's formula over dual numbers: ∂f/∂αu and ∂f/∂αv per channel
    /// against central differences of the f32 instance (the lane kernels' code).
    #[test]
    fn derivatives_in_alpha_match_central_differences() {
        let consts = |mf| LaneConstants { mf, eta: RgbR::new(0.2, 0.45, 1.4), k: RgbR::new(3.6, 2.4, 1.8), tint: RgbR::new(1.0, 0.9, 0.8) };
        let dual = |v: [f32; 3]| RgbR::new(Dual::c(v[0]), Dual::c(v[1]), Dual::c(v[2]));
        let (wi, wo) = (glam::Vec3::new(0.3, -0.2, 0.8).normalize(), glam::Vec3::new(-0.25, 0.1, 0.9).normalize());
        for dist in [Distribution::Ggx, Distribution::Beckmann] {
            for hc in [false, true] {
                let (au, av) = (0.23f32, 0.41f32);
                let mf = Microfacet::from_alpha(dist, Dual::<2>::var(au, 0), Dual::var(av, 1), true).with_height_correlated(hc);
                let k = LaneConstants { mf, eta: dual([0.2, 0.45, 1.4]), k: dual([3.6, 2.4, 1.8]), tint: dual([1.0, 0.9, 0.8]) };
                let f = eval_lane(&k, V3::from_vec3(wi), V3::from_vec3(wo), 1.0);
                let at = |au: f32, av: f32| -> glam::Vec3 { eval_lane(&consts(Microfacet::new(dist, au, av, true).with_height_correlated(hc)), wi.into(), wo.into(), 1.0).into() };
                assert!((f.value() - at(au, av)).abs().max_element() <= 1e-6 * at(au, av).max_element(), "{dist:?}: the dual value is the f32 instance's");
                let h = 1e-3;
                let fd = [(at(au + h, av) - at(au - h, av)) / (2.0 * h), (at(au, av + h) - at(au, av - h)) / (2.0 * h)];
                for (j, fd) in fd.iter().enumerate() {
                    let ad = glam::Vec3::new(f.x.d[j], f.y.d[j], f.z.d[j]);
                    assert!((ad - *fd).abs().max_element() <= 2e-3 * fd.abs().max_element().max(1e-3), "{dist:?} hc {hc} ∂/∂α{j}: {ad} vs {fd}");
                }
            }
        }
    }
}
