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
use super::{Bsdf, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel::conductor_rgb;
use crate::geometry::{reflect_about, Vec2, Vec3};
use crate::microfacet_lanes::MfLanes;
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
    ParamDecl::choice("material", super::conductor::METAL_NAMES, "none", "named metal (complex IOR from materials::METALS); 'none' = 100 % reflecting"),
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
    build,
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let (eta, k) = super::conductor::complex_ior(p)?;
    let mut b = RoughConductor { rough: Roughness::from_params(p)?, eta, k, specular_reflectance: p.tex("specular_reflectance")?, uniform: ChunkConstants::none() };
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

/// A chunk's microfacet and Fresnel constants and its tint.
type LaneConstants = (MfLanes, ConductorLanes, Rgb);

impl RoughConductor {
    fn lane_constants(&self, ctx: &Context) -> LaneConstants {
        (MfLanes::new(&self.rough.at(ctx.uv)), ConductorLanes::new(self.eta, self.k), self.specular_reflectance.eval(ctx.uv))
    }

    #[inline(always)]
    fn chunk_constants<'a>(&'a self, ctx: &Context, made: &'a mut Option<LaneConstants>) -> &'a LaneConstants {
        self.uniform.get(ctx, made, |c| self.lane_constants(c))
    }
}

/// The exact conductor Fresnel term of `fresnel::conductor` with its
/// per-channel constants (η² − k², 4η²k²) taken once per chunk (a few
/// products for 64 lanes; kept out of the struct so that `eta` and `k` stay
/// plain public fields).
#[derive(Debug, Clone, Copy)]
pub struct ConductorLanes {
    e2mk2: [f32; 3],
    four_e2k2: [f32; 3],
}

impl ConductorLanes {
    pub fn new(eta: Rgb, k: Rgb) -> ConductorLanes {
        let c = |e: f32, k: f32| (e * e - k * k, 4.0 * k * k * e * e);
        let (r, g, b) = (c(eta.x, k.x), c(eta.y, k.y), c(eta.z, k.z));
        ConductorLanes { e2mk2: [r.0, g.0, b.0], four_e2k2: [r.1, g.1, b.1] }
    }

    /// Unpolarized reflectance per channel for cos θi (clamped to [0, 1]).
    #[inline(always)]
    pub fn eval(&self, cos_theta_i: f32) -> Rgb {
        let c = cos_theta_i.clamp(0.0, 1.0);
        let c2 = c * c;
        let s2 = 1.0 - c2;
        let s4 = s2 * s2;
        let fix = |x: f32| if x.abs() < f32::INFINITY { x.clamp(0.0, 1.0) } else { 1.0 };
        let channel = |j: usize| {
            let t1 = self.e2mk2[j] - s2;
            let a2pb2 = (t1 * t1 + self.four_e2k2[j]).max(0.0).sqrt();
            let a = (0.5 * (a2pb2 + t1)).max(0.0).sqrt();
            let term1 = a2pb2 + c2;
            let term2 = 2.0 * c * a;
            let term3 = a2pb2 * c2 + s4;
            let term4 = term2 * s2;
            // rs = (t1 − t2) / (t1 + t2), rp = rs (t3 − t4) / (t3 + t4): one division for both.
            let inv = 1.0 / ((term1 + term2) * (term3 + term4));
            let rs = (term1 - term2) * (term3 + term4) * inv;
            let rp = (term1 - term2) * (term3 - term4) * inv;
            0.5 * (fix(rs) + fix(rp))
        };
        Rgb::new(channel(0), channel(1), channel(2))
    }
}

impl Bsdf for RoughConductor {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.eval_pdf(ctx, wi, wo).0
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.eval_pdf(ctx, wi, wo).1
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return (Rgb::ZERO, 0.0);
        }
        let h = (wi + wo).normalize();
        let mf = self.rough.at(ctx.uv);
        let d = mf.d(h);
        if d == 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let g1_wo = mf.smith_g1(wo, h);
        let g = if mf.height_correlated { mf.g(wo, wi, h) } else { g1_wo * mf.smith_g1(wi, h) };
        let f = conductor_rgb(wo.dot(h), self.eta, self.k) * self.specular_reflectance.eval(ctx.uv) * (d * g / (4.0 * wo.z * wi.z));
        // The density only exists where both directions see the facet (as in Mitsuba's pdf()).
        let pdf = if wo.dot(h) > 0.0 && wi.dot(h) > 0.0 {
            if mf.sample_visible {
                d * g1_wo / (4.0 * wo.z)
            } else {
                mf.pdf(wo, h) / (4.0 * wi.dot(h))
            }
        } else {
            0.0
        };
        (f, pdf)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if !(wo.z > 0.0) {
            return None;
        }
        let mf = self.rough.at(ctx.uv);
        let (m, pdf_m) = mf.sample(wo, Vec2::new(u.y, u.z));
        let wi = reflect_about(wo, m);
        if !(pdf_m > 0.0) || !(wi.z > 0.0) {
            return None;
        }
        // weight = f cos θi / pdf, simplified as in Mitsuba.
        let w = if mf.height_correlated {
            let g1 = mf.smith_g1(wo, m);
            if mf.sample_visible {
                mf.g(wo, wi, m) / g1
            } else {
                mf.g(wo, wi, m) * wo.dot(m) / (wo.z * m.z)
            }
        } else if mf.sample_visible {
            mf.smith_g1(wi, m)
        } else {
            mf.g(wo, wi, m) * wo.dot(m) / (wo.z * m.z)
        };
        let pdf = pdf_m / (4.0 * wi.dot(m));
        let weight = conductor_rgb(wo.dot(m), self.eta, self.k) * self.specular_reflectance.eval(ctx.uv) * w;
        if !(w > 0.0) || !pdf.is_finite() || !(pdf > 0.0) || !weight.is_finite() {
            return None;
        }
        Some(Sample { wi, weight, pdf, lobe: Lobe::GLOSSY_REFLECTION, eta: 1.0 })
    }

    fn is_spatially_varying(&self) -> bool {
        self.rough.is_spatially_varying() || !self.specular_reflectance.is_const()
    }

    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(k.0.variant(), eval_lanes(k, wi, wo, valid, out))
    }

    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(k.0.variant(), pdf_lanes(k, wi, wo, valid, out))
    }

    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        crate::mf_dispatch!(k.0.variant(), sample_lanes(k, wo, u, valid, out))
    }
}

/// f and pdf of one pair, as `eval_pdf` (0 where it returns early).
#[inline(always)]
fn eval_pdf_lane(mf: &MfLanes, fresnel: &ConductorLanes, tint: Rgb, wi: Vec3, wo: Vec3, valid: f32) -> (Rgb, f32) {
    let h = (wi + wo).normalize();
    let d = mf.d(h);
    let g1_wo = mf.smith_g1(wo, h);
    let g = if mf.height_correlated { mf.g(wo, wi, h) } else { g1_wo * mf.smith_g1(wi, h) };
    let (dot_o, dot_i) = (wo.dot(h), wi.dot(h));
    let f = fresnel.eval(dot_o) * tint * (d * g / (4.0 * wo.z * wi.z));
    let pdf = if mf.visible { d * g1_wo / (4.0 * wo.z) } else { d * h.z / (4.0 * dot_i) };
    let ok = valid != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d != 0.0;
    let pdf_ok = ok && dot_o > 0.0 && dot_i > 0.0;
    (if ok { f } else { Rgb::ZERO }, if pdf_ok { pdf } else { 0.0 })
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn eval_lanes<const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    let (mf, fresnel, tint) = (k.0.fixed::<GGX, VIS, HC>(), k.1, k.2);
    for i in 0..LANES {
        let f = if GGX {
            ggx_eval_lane(&mf, &fresnel, tint, wi.get(i), wo.get(i), valid[i])
        } else {
            // The pdf half is dead code here and is dropped by the optimizer.
            eval_pdf_lane(&mf, &fresnel, tint, wi.get(i), wo.get(i), valid[i]).0
        };
        out.set(i, f);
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
fn ggx_eval_lane(mf: &MfLanes, fresnel: &ConductorLanes, tint: Rgb, wi: Vec3, wo: Vec3, valid: f32) -> Rgb {
    let h = wi + wo;
    let l = h.length_squared();
    let root_l = l.sqrt();
    let q = mf.ggx_q(h);
    let (s_i, s_o) = (mf.ggx_s(wi), mf.ggx_s(wo));
    let denom = if mf.height_correlated { 2.0 * (s_i * wo.z + s_o * wi.z) } else { (wo.z + s_o) * (wi.z + s_i) };
    let scale = l * l * mf.d_norm() / (q * q * denom);
    let f = fresnel.eval(0.5 * root_l) * tint * scale;
    // As `MfLanes::d`: D·cos θm ≤ 1e-20 flushes to 0 (D·cos θm = L √L d_norm Hz / q²).
    let d_ok = l * root_l * mf.d_norm() * h.z > 1e-20 * (q * q);
    let ok = valid != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d_ok && !mf.ggx_tan_overflows(wi) && !mf.ggx_tan_overflows(wo);
    if ok {
        f
    } else {
        Rgb::ZERO
    }
}

#[inline(always)]
fn pdf_lanes<const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    let mf = k.0.fixed::<GGX, VIS, HC>();
    for i in 0..LANES {
        let (wi, wo) = (wi.get(i), wo.get(i));
        if GGX && VIS {
            // D G1(wo) / (4 wo.z) = L² d_norm / (2 q² (wo.z + s(wo))) with H = wi + wo
            // unnormalized (see `ggx_eval_lane`): one square root, one division.
            let h = wi + wo;
            let l = h.length_squared();
            let q = mf.ggx_q(h);
            let p = l * l * mf.d_norm() / (2.0 * q * q * (wo.z + mf.ggx_s(wo)));
            let d_ok = l * l.sqrt() * mf.d_norm() * h.z > 1e-20 * (q * q);
            let ok = valid[i] != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d_ok && wo.dot(h) > 0.0 && wi.dot(h) > 0.0 && !mf.ggx_tan_overflows(wo);
            out[i] = if ok { p } else { 0.0 };
            continue;
        }
        let h = (wi + wo).normalize();
        let d = mf.d(h);
        let (dot_o, dot_i) = (wo.dot(h), wi.dot(h));
        let pdf = if mf.visible { d * mf.smith_g1(wo, h) / (4.0 * wo.z) } else { d * h.z / (4.0 * dot_i) };
        let ok = valid[i] != 0.0 && wo.z > 0.0 && wi.z > 0.0 && d != 0.0 && dot_o > 0.0 && dot_i > 0.0;
        out[i] = if ok { pdf } else { 0.0 };
    }
}

#[inline(always)]
fn sample_lanes<const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    let (mf, fresnel, tint) = (k.0.fixed::<GGX, VIS, HC>(), k.1, k.2);
    for i in 0..LANES {
        let wo_i = wo.get(i);
        let (m, pdf_m) = mf.sample(wo_i, u.y[i], u.z[i]);
        let dot_o = wo_i.dot(m);
        let wi = 2.0 * dot_o * m - wo_i;
        let dot_i = wi.dot(m);
        let w = if mf.visible && !mf.height_correlated {
            mf.smith_g1(wi, m)
        } else if mf.visible {
            mf.g(wo_i, wi, m) / mf.smith_g1(wo_i, m)
        } else {
            mf.g(wo_i, wi, m) * dot_o / (wo_i.z * m.z)
        };
        let pdf = pdf_m / (4.0 * dot_i);
        let weight = fresnel.eval(dot_o) * tint * w;
        let ok = valid[i] != 0.0
            && wo_i.z > 0.0
            && pdf_m > 0.0
            && wi.z > 0.0
            && w > 0.0
            && pdf > 0.0
            && pdf < f32::INFINITY
            && (weight.x + weight.y + weight.z).abs() < f32::INFINITY;
        out.wi.set(i, if ok { wi } else { Vec3::ZERO });
        out.weight.set(i, if ok { weight } else { Rgb::ZERO });
        out.pdf[i] = if ok { pdf } else { 0.0 };
        out.lobe[i] = if ok { Lobe::GLOSSY_REFLECTION.0 } else { 0 };
        out.eta[i] = 1.0;
    }
}

