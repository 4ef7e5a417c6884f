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
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel::conductor_rgb;
use crate::geometry::Vec3;
use crate::microfacet::Microfacet;
use crate::params::{ParamDecl, Params};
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

/// A chunk's (or a scalar call's) microfacet, complex IOR η + ik and tint.
/// The Fresnel constants η² − k², 4η²k² are loop-invariant in the lane loops.
#[derive(Debug, Clone, Copy)]
struct LaneConstants {
    mf: Microfacet,
    eta: Rgb,
    k: Rgb,
    tint: Rgb,
}

impl RoughConductor {
    fn lane_constants(&self, ctx: &Context) -> LaneConstants {
        LaneConstants { mf: self.rough.at(ctx.uv), eta: self.eta, k: self.k, tint: self.specular_reflectance.eval(ctx.uv) }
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
        eval_lane(&self.lane_constants(ctx), wi, wo, 1.0)
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        pdf_lane(&self.lane_constants(ctx).mf, wi, wo, 1.0)
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        let k = self.lane_constants(ctx);
        (eval_lane(&k, wi, wo, 1.0), pdf_lane(&k.mf, wi, wo, 1.0))
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let (wi, weight, pdf, ok) = sample_lane(&self.lane_constants(ctx), wo, u.y, u.z, 1.0);
        ok.then_some(Sample { wi, weight, pdf, lobe: Lobe::GLOSSY_REFLECTION, eta: 1.0 })
    }

    fn is_spatially_varying(&self) -> bool {
        self.rough.is_spatially_varying() || !self.specular_reflectance.is_const()
    }

    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(k.mf.variant(), eval_lanes(k, wi, wo, valid, out))
    }

    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(k.mf.variant(), pdf_lanes(k, wi, wo, valid, out))
    }

    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(k.mf.variant(), sample_lanes(k, wo, u, valid, out))
    }
}

/// f(wi, wo) = F(wo·h) D(h) G / (4 cos θo cos θi); 0 unless both directions
/// are above the surface and D(h) ≠ 0.
#[inline(always)]
fn eval_lane(k: &LaneConstants, wi: Vec3, wo: Vec3, valid: f32) -> Rgb {
    let mf = &k.mf;
    if mf.is_ggx() {
        return ggx_eval_lane(k, wi, wo, valid);
    }
    let h = (wi + wo).normalize();
    let d = mf.d(h);
    let g = if mf.height_correlated { mf.g(wo, wi, h) } else { mf.smith_g1(wo, h) * mf.smith_g1(wi, h) };
    let f = conductor_rgb(wo.dot(h), k.eta, k.k) * k.tint * (d * g / (4.0 * wo.z * wi.z));
    let ok = valid != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d != 0.0;
    if ok {
        f
    } else {
        Rgb::ZERO
    }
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
fn ggx_eval_lane(k: &LaneConstants, wi: Vec3, wo: Vec3, valid: f32) -> Rgb {
    let mf = &k.mf;
    let h = wi + wo;
    let l = h.length_squared();
    let root_l = l.sqrt();
    let q = mf.ggx_q(h);
    let (s_i, s_o) = (mf.ggx_s(wi), mf.ggx_s(wo));
    let denom = if mf.height_correlated { 2.0 * (s_i * wo.z + s_o * wi.z) } else { (wo.z + s_o) * (wi.z + s_i) };
    let scale = l * l * mf.d_norm() / (q * q * denom);
    let f = conductor_rgb(0.5 * root_l, k.eta, k.k) * k.tint * scale;
    // As `Microfacet::d`: D·cos θm ≤ 1e-20 flushes to 0 (D·cos θm = L √L d_norm Hz / q²).
    let d_ok = l * root_l * mf.d_norm() * h.z > 1e-20 * (q * q);
    let ok = valid != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d_ok && !mf.ggx_tan_overflows(wi) && !mf.ggx_tan_overflows(wo);
    if ok {
        f
    } else {
        Rgb::ZERO
    }
}

/// The density of `sample`: it only exists where both directions see the
/// facet (as in Mitsuba's pdf()).
#[inline(always)]
fn pdf_lane(mf: &Microfacet, wi: Vec3, wo: Vec3, valid: f32) -> f32 {
    if mf.is_ggx() && mf.sample_visible {
        // D G1(wo) / (4 wo.z) = L² d_norm / (2 q² (wo.z + s(wo))) with H = wi + wo
        // unnormalized (see `ggx_eval_lane`): one square root, one division.
        let h = wi + wo;
        let l = h.length_squared();
        let q = mf.ggx_q(h);
        let p = l * l * mf.d_norm() / (2.0 * q * q * (wo.z + mf.ggx_s(wo)));
        let d_ok = l * l.sqrt() * mf.d_norm() * h.z > 1e-20 * (q * q);
        let ok = valid != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d_ok && wo.dot(h) > 0.0 && wi.dot(h) > 0.0 && !mf.ggx_tan_overflows(wo);
        return if ok { p } else { 0.0 };
    }
    let h = (wi + wo).normalize();
    let d = mf.d(h);
    let (dot_o, dot_i) = (wo.dot(h), wi.dot(h));
    let pdf = if mf.sample_visible { d * mf.smith_g1(wo, h) / (4.0 * wo.z) } else { d * h.z / (4.0 * dot_i) };
    let ok = valid != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d != 0.0 && dot_o > 0.0 && dot_i > 0.0;
    if ok {
        pdf
    } else {
        0.0
    }
}

/// (wi, weight = f cos θi / pdf simplified as in Mitsuba, pdf, drawn?) for
/// the uniforms (u1, u2): a microfacet normal, `wo` reflected about it.
#[inline(always)]
fn sample_lane(k: &LaneConstants, wo: Vec3, u1: f32, u2: f32, valid: f32) -> (Vec3, Rgb, f32, bool) {
    let mf = &k.mf;
    let (m, pdf_m) = mf.sample(wo, u1, u2);
    let m = Vec3::from(m);
    let dot_o = wo.dot(m);
    let wi = 2.0 * dot_o * m - wo;
    let dot_i = wi.dot(m);
    let w = if mf.sample_visible && !mf.height_correlated {
        mf.smith_g1(wi, m)
    } else if mf.sample_visible {
        mf.g(wo, wi, m) / mf.smith_g1(wo, m)
    } else {
        mf.g(wo, wi, m) * dot_o / (wo.z * m.z)
    };
    let pdf = pdf_m / (4.0 * dot_i);
    let weight = conductor_rgb(dot_o, k.eta, k.k) * k.tint * w;
    let ok = valid != 0.0
        && wo.z > 0.0
        && pdf_m > 0.0
        && wi.z > 0.0
        && w > 0.0
        && pdf > 0.0
        && pdf < f32::INFINITY
        && (weight.x + weight.y + weight.z).abs() < f32::INFINITY;
    (if ok { wi } else { Vec3::ZERO }, if ok { weight } else { Rgb::ZERO }, if ok { pdf } else { 0.0 }, ok)
}

#[inline(always)]
fn eval_lanes<const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    let k = LaneConstants { mf: k.mf.fixed::<GGX, VIS, HC>(), ..*k };
    for i in 0..LANES {
        out.set(i, eval_lane(&k, wi.get(i), wo.get(i), valid[i]));
    }
}

#[inline(always)]
fn pdf_lanes<const GGX: bool, const VIS: bool, const HC: bool>(
    k: &LaneConstants,
    wi: &Dirs,
    wo: &Dirs,
    valid: &Mask,
    out: &mut [f32; LANES],
) {
    let mf = k.mf.fixed::<GGX, VIS, HC>();
    for i in 0..LANES {
        out[i] = pdf_lane(&mf, wi.get(i), wo.get(i), valid[i]);
    }
}

#[inline(always)]
fn sample_lanes<const GGX: bool, const VIS: bool, const HC: bool>(
    k: &LaneConstants,
    wo: &Dirs,
    u: &Dirs,
    valid: &Mask,
    out: &mut SampleLanes,
) {
    let k = LaneConstants { mf: k.mf.fixed::<GGX, VIS, HC>(), ..*k };
    for i in 0..LANES {
        let (wi, weight, pdf, ok) = sample_lane(&k, wo.get(i), u.y[i], u.z[i], valid[i]);
        out.wi.set(i, wi);
        out.weight.set(i, weight);
        out.pdf[i] = pdf;
        out.lobe[i] = if ok { Lobe::GLOSSY_REFLECTION.0 } else { 0 };
        out.eta[i] = 1.0;
    }
}
