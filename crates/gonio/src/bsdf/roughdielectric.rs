//! # `roughdielectric`: a rough interface between two dielectrics (frosted glass)
//!
//! Walter et al.'s microfacet BSDF: each microfacet is a smooth dielectric
//! interface, so light is reflected or refracted about the microfacet normal
//! h with Fresnel's R(wo·h) and 1 − R. With η the relative IOR of the side
//! of `wi` over the side of `wo` (the surface can be hit from either side):
//!
//! reflection:   f = R D G / (4 |cos θi| |cos θo|),       h ∝ wi + wo
//! transmission: f = (1 − R) D G η² |wi·h| |wo·h| / (|cos θi| |cos θo| (wo·h + η wi·h)²) · s,
//!               h ∝ −(wo + η wi),
//!
//! where s = 1/η² in radiance mode (radiance is compressed with the solid
//! angle when it crosses into a denser medium, "the missing term" of Mitsuba
//! 3; Veach 1997 §5.2) and 1 in importance mode; transmission is therefore
//! not symmetric. G is Smith's masking-shadowing (separable, or
//! height-correlated with `height_correlated`). Sampling draws a microfacet
//! normal (visible normals by default; otherwise D·cos θm with Walter's
//! widened roughness α·(1.2 − 0.2 √|cos θo|)), then reflects with
//! probability R and refracts otherwise, exactly as Mitsuba 3 does. One
//! deliberate difference: with `sample_visible = false` the sample weight
//! includes the ratio D/D_widened, so that weight = f·|cos θi|/pdf holds;
//! Mitsuba 3 leaves it out (its weight is then off by up to a few percent).
//!
//! Parameters (Mitsuba 3's `roughdielectric`, same defaults): `int_ior`
//! (number or name, "bk7" = 1.5046), `ext_ior` ("air"), or `eta` = int/ext
//! (gonio extension); `distribution` (beckmann), `alpha` (0.1) or `alpha_u`
//! and `alpha_v`, `sample_visible` (true), `specular_reflectance`,
//! `specular_transmittance` (rgb or texture, 1.0, not physical);
//! `height_correlated` (false, extension).
//!
//! References: Walter, Marschner, Li & Torrance 2007, "Microfacet Models for
//! Refraction through Rough Surfaces" (EGSR), eqs. 20–21, 28–29, 38–41;
//! Heitz 2014, "Understanding the Masking-Shadowing Function"; Heitz 2018,
//! "Sampling the GGX Distribution of Visible Normals"; Mitsuba 3
//! `roughdielectric.cpp`.

use super::chunk_constants::ChunkConstants;
use super::rough::{Roughness, ALPHA, ALPHA_U, ALPHA_V, DISTRIBUTION, HEIGHT_CORRELATED, SAMPLE_VISIBLE};
use super::{Bsdf, Build, Context, Lobe, Model, Sample, TransportMode};
use crate::batch::{EvalTask, PdfTask, SampleTask};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel;
use crate::geometry::Vec3;
use crate::microfacet::Microfacet;
use crate::params::{ParamDecl, Params};
use crate::real::{Real, Rgb as RgbR, V3};
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use crate::texture::Tex;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::ior("int_ior", "bk7", "interior index of refraction (number or name, e.g. 'water', 'diamond')"),
    ParamDecl::ior("ext_ior", "air", "exterior index of refraction (number or name)"),
    ParamDecl::float("eta", 1.5, 1e-3, 100.0, "relative IOR int_ior/ext_ior (instead of int_ior and ext_ior)").optional().ui(1.0, 3.0),
    DISTRIBUTION,
    ALPHA,
    ALPHA_U,
    ALPHA_V,
    SAMPLE_VISIBLE,
    ParamDecl::rgb("specular_reflectance", 1.0, 0.0, 1.0, "tint of the reflection (not physical)"),
    ParamDecl::rgb("specular_transmittance", 1.0, 0.0, 1.0, "tint of the transmission (not physical)"),
    HEIGHT_CORRELATED,
];

pub static MODEL: Model = Model {
    name: "roughdielectric",
    summary: "rough dielectric interface: microfacet reflection and refraction (frosted glass), from either side",
    paper: "Walter et al. 2007, Microfacet Models for Refraction through Rough Surfaces",
    params: PARAMS,
    anisotropic: true,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let eta = super::dielectric::relative_ior(p)?;
    if eta == 1.0 {
        let name = if p.has("eta") { "eta" } else { "int_ior" };
        return Err(p.error(name, "the interior and exterior indices of refraction must differ"));
    }
    let mut b = RoughDielectric {
        eta,
        rough: Roughness::from_params(p)?,
        specular_reflectance: p.tex("specular_reflectance")?,
        specular_transmittance: p.tex("specular_transmittance")?,
        uniform: ChunkConstants::none(),
    };
    b.uniform = ChunkConstants::new(!b.is_spatially_varying(), |ctx| b.lane_constants(ctx));
    Ok(Arc::new(b))
}

#[derive(Debug, Clone)]
pub struct RoughDielectric {
    /// int_ior / ext_ior.
    pub eta: f32,
    pub rough: Roughness,
    pub specular_reflectance: Tex,
    pub specular_transmittance: Tex,
    /// The lane constants, made at load where nothing is textured.
    uniform: ChunkConstants<LaneConstants>,
}

impl Bsdf for RoughDielectric {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION | Lobe::GLOSSY_TRANSMISSION
    }

    // The scalar path is the one-lane instance of the chunk kernels' formulas.
    // In Mitsuba's terms its si.wi is our `wo` and its wo our `wi`.
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        eval_lane(&self.lane_constants(ctx), wi.into(), wo.into(), 1.0).into()
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        pdf_lane(&self.lane_constants(ctx), wi.into(), wo.into(), 1.0)
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        let k = self.lane_constants(ctx);
        (eval_lane(&k, wi.into(), wo.into(), 1.0).into(), pdf_lane(&k, wi.into(), wo.into(), 1.0))
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let s = sample_lane(&self.lane_constants(ctx), wo.into(), u.into(), 1.0);
        s.ok.then_some(Sample { wi: s.wi.into(), weight: s.weight.into(), pdf: s.pdf, lobe: s.lobe, eta: s.eta })
    }

    fn is_spatially_varying(&self) -> bool {
        self.rough.is_spatially_varying() || !(self.specular_reflectance.is_const() && self.specular_transmittance.is_const())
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

/// What the lane kernels need of a chunk (its `ctx` is shared by every lane),
/// over any [`Real`] (f32 for the scalar path and the lane kernels; dual
/// numbers give derivatives from the same formulas).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneConstants<R: Real = f32> {
    mf: Microfacet<R>,
    eta: R,
    inv_eta: R,
    radiance: bool,
    refl: RgbR<R>,
    trans: RgbR<R>,
}

impl LaneConstants {
    /// These constants over a lane kernel's number type.
    #[inline(always)]
    fn cast<S: Real>(&self) -> LaneConstants<S> {
        LaneConstants {
            mf: self.mf.cast(),
            eta: S::c(self.eta),
            inv_eta: S::c(self.inv_eta),
            radiance: self.radiance,
            refl: self.refl.cast(),
            trans: self.trans.cast(),
        }
    }
}

impl RoughDielectric {
    #[inline(always)]
    fn chunk_constants<'a>(&'a self, ctx: &Context, made: &'a mut Option<LaneConstants>) -> &'a LaneConstants {
        self.uniform.get(ctx, made, |c| self.lane_constants(c))
    }

    fn lane_constants(&self, ctx: &Context) -> LaneConstants {
        LaneConstants {
            mf: self.rough.at(ctx.uv),
            eta: self.eta,
            inv_eta: 1.0 / self.eta,
            radiance: ctx.mode == TransportMode::Radiance,
            refl: self.specular_reflectance.eval(ctx.uv).into(),
            trans: self.specular_transmittance.eval(ctx.uv).into(),
        }
    }
}

/// `w` flipped to the upper hemisphere (Mitsuba's mulsign(w, cos θ)).
#[inline(always)]
fn upper<R: Real>(w: V3<R>) -> V3<R> {
    w.mulsign(w.z)
}

/// The distribution that `sample` draws from (Walter's widening without
/// visible-normal sampling).
#[inline(always)]
fn sampling_lane<R: Real>(mf: &Microfacet<R>, cos_o: R) -> Microfacet<R> {
    if mf.sample_visible {
        *mf
    } else {
        mf.scaled(R::c(1.2) - cos_o.abs().sqrt() * 0.2)
    }
}

/// The generalized half vector (Walter et al. 2007, eq. 16) on the upper side,
/// normalized, and the relative IOR η (and 1/η) seen from `wo`'s side.
#[inline(always)]
fn half_vector<R: Real>(k: &LaneConstants<R>, wi: V3<R>, wo: V3<R>) -> (V3<R>, bool, R, R) {
    let zero = R::c(0.0);
    let reflect = wo.z * wi.z > zero;
    let front = wo.z > zero;
    let eta = R::select(front, k.eta, k.inv_eta);
    let inv_eta = R::select(front, k.inv_eta, k.eta);
    (upper(wi.mul_add(R::select(reflect, R::c(1.0), eta), wo).normalize()), reflect, eta, inv_eta)
}

/// f(wi, wo): Walter et al.'s reflection and refraction terms; 0 where either
/// direction is in the plane or the value is not finite.
#[inline(always)]
pub(crate) fn eval_lane<R: Real>(k: &LaneConstants<R>, wi: V3<R>, wo: V3<R>, valid: f32) -> RgbR<R> {
    let mf = &k.mf;
    let zero = R::c(0.0);
    let (cos_o, cos_i) = (wo.z, wi.z);
    let ok = valid != 0.0 && cos_o != zero && cos_i != zero;
    let reflect = cos_o * cos_i > zero;
    if mf.is_ggx() {
        let (v, d_ok) = ggx_eval_lane(k, wi, wo, reflect);
        let ok = ok && d_ok && v < R::c(f32::INFINITY);
        return RgbR::select(ok, RgbR::select(reflect, k.refl, k.trans) * v, RgbR::splat(zero));
    }
    let (m, _, eta, inv_eta) = half_vector(k, wi, wo);
    let d = mf.d(m);
    let (dot_o, dot_i) = (wo.dot(m), wi.dot(m));
    let (f_r, _, _, _) = fresnel::dielectric(dot_o, k.eta);
    let denom = eta.mul_add(dot_i, dot_o);
    let g = mf.g(wo, wi, m);
    let scale = R::select(k.radiance, inv_eta * inv_eta, R::c(1.0));
    // One division for the lobe taken (v_r, v_t and the 1 / |cos θi| in one).
    let inv = (cos_i.abs() * R::select(reflect, cos_o.abs() * 4.0, cos_o * denom * denom)).recip();
    let v_r = f_r * d * g * inv;
    let v_t = (scale * (R::c(1.0) - f_r) * d * g * eta * eta * dot_o * dot_i * inv).abs();
    let f = RgbR::select(reflect, k.refl * v_r, k.trans * v_t);
    let ok = ok && f.sum().abs() < R::c(f32::INFINITY);
    RgbR::select(ok, f, RgbR::splat(zero))
}

/// The density of `sample`: both directions must agree with the facet on their side.
#[inline(always)]
pub(crate) fn pdf_lane<R: Real>(k: &LaneConstants<R>, wi: V3<R>, wo: V3<R>, valid: f32) -> R {
    let zero = R::c(0.0);
    let (cos_o, cos_i) = (wo.z, wi.z);
    let (m, reflect, eta, _) = half_vector(k, wi, wo);
    let (dot_o, dot_i) = (wo.dot(m), wi.dot(m));
    let (f_r, _, _, _) = fresnel::dielectric(dot_o, k.eta);
    let denom = eta.mul_add(dot_i, dot_o);
    let dwh_dwi = R::select(reflect, (dot_i * 4.0).recip(), eta * eta * dot_i / (denom * denom));
    let prob = sampling_lane(&k.mf, cos_o).pdf(upper(wo), m) * R::select(reflect, f_r, R::c(1.0) - f_r);
    let p = prob * dwh_dwi.abs();
    let ok = valid != 0.0 && cos_o != zero && cos_i != zero && dot_o * cos_o > zero && dot_i * cos_i > zero && p < R::c(f32::INFINITY);
    R::select(ok, p, zero)
}

#[inline(always)]
fn eval_lanes<R: Real, const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    // A local copy: its fields live in registers across the lane loop.
    let k = LaneConstants { mf: k.mf.fixed::<GGX, VIS, HC>(), ..*k }.cast::<R>();
    for i in 0..LANES {
        out.set(i, eval_lane(&k, V3::from_vec3(wi.get(i)), V3::from_vec3(wo.get(i)), valid[i]).value());
    }
}

#[inline(always)]
fn pdf_lanes<R: Real, const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    let k = LaneConstants { mf: k.mf.fixed::<GGX, VIS, HC>(), ..*k }.cast::<R>();
    for i in 0..LANES {
        out[i] = pdf_lane(&k, V3::from_vec3(wi.get(i)), V3::from_vec3(wo.get(i)), valid[i]).value();
    }
}

/// GGX f(wi, wo) of one lane before the tint, and whether D is not flushed,
/// with one division and four square roots (one for the flush test only),
/// against three and seven term by term: with H the generalized half vector
/// (Walter et al. 2007, eq. 16) left unnormalized, L = |H|², D = L² / (π αu αv q²)
/// (see `Microfacet::ggx_q`), G a fraction (`Microfacet::ggx_g_fraction`),
/// (wo·m)(wi·m) / (wo·m + η wi·m)² independent of |H|, and Fresnel's R a
/// fraction of the unnormalized wo·H (`fresnel::dielectric_fraction`): every
/// division folds into one, and no square root waits on another. In radiance
/// mode the 1/η² of the transmitted radiance cancels the η² of the Jacobian.
/// The checks are those of the term-by-term path.
#[inline(always)]
fn ggx_eval_lane<R: Real>(k: &LaneConstants<R>, wi: V3<R>, wo: V3<R>, reflect: bool) -> (R, bool) {
    let mf = &k.mf;
    let one = R::c(1.0);
    let (cos_o, cos_i) = (wo.z, wi.z);
    let eta = R::select(cos_o > R::c(0.0), k.eta, k.inv_eta);
    let h = upper(wi.mul_add(R::select(reflect, one, eta), wo));
    let l = h.length_squared();
    let (hdo, hdi) = (wo.dot(h), wi.dot(h));
    let (r_num, r_den) = fresnel::dielectric_fraction(hdo, l, k.eta);
    let q = mf.ggx_q(h);
    // As `Microfacet::d`: D·cos θm = L^1.5 d_norm Hz / q² ≤ 1e-20 flushes to 0.
    let d_ok = l * l * mf.d_norm() * h.z > q * q * 1e-20 * l.sqrt();
    let (g_num, g_den) = mf.ggx_g_fraction(wi, wo, h);
    let denom = eta.mul_add(hdi, hdo);
    let num = R::select(reflect, r_num, R::select(k.radiance, one, eta * eta) * (r_den - r_num) * hdo * hdi);
    let den = r_den * q * q * g_den * cos_i.abs() * R::select(reflect, cos_o.abs() * 4.0, cos_o * denom * denom);
    ((num * l * l * mf.d_norm() * g_num / den).abs(), d_ok)
}

/// One sample record; `ok` false means "no sample" (the other fields are then
/// zero, lobe 0 and η 1).
pub(crate) struct LaneSample<R> {
    wi: V3<R>,
    weight: RgbR<R>,
    pdf: R,
    lobe: Lobe,
    eta: R,
    ok: bool,
}

/// Draw a normal from the (widened) distribution, choose reflection or
/// refraction by Fresnel with u.x, and weight by G (and D/D_s when widened:
/// Mitsuba 3 omits this ratio, so its weight is not f cos/pdf there).
#[inline(always)]
pub(crate) fn sample_lane<R: Real>(k: &LaneConstants<R>, wo: V3<R>, u: V3<R>, valid: f32) -> LaneSample<R> {
    let mf = &k.mf;
    let (zero, one) = (R::c(0.0), R::c(1.0));
    let cos_o = wo.z;
    let sd = sampling_lane(mf, cos_o);
    let w_up = upper(wo);
    let (m, pdf_num, pdf_den) = sd.sample_fraction(w_up, u.y, u.z);
    let dot_o = wo.dot(m);
    let (f_r, cos_t, eta_it, eta_ti) = fresnel::dielectric(dot_o, k.eta);
    let selected_r = u.x <= f_r;
    let wi_r = m.mul_add(dot_o * 2.0, -wo);
    // Refraction about m (Mitsuba's refract(wi, m, cos θt, η_ti)), renormalized:
    // for η far from 1 the two terms cancel in f32 and the length drifts from 1.
    let t = m.mul_add(dot_o.mul_add(eta_ti, cos_t), -wo.scale(eta_ti));
    let wi_t = t.scale(t.length().recip());
    let wi = V3::select(selected_r, wi_r, wi_t);
    let dot_i = wi.dot(m);
    let denom = eta_it.mul_add(dot_i, dot_o);
    // The normal's density times the Jacobian of the lobe drawn, over one division.
    let dwh_dwi = R::select(selected_r, one, eta_it * eta_it * dot_i) / (pdf_den * R::select(selected_r, dot_i * 4.0, denom * denom));
    let tint = RgbR::select(selected_r, k.refl, k.trans * R::select(k.radiance, eta_ti * eta_ti, one));
    let g = if mf.sample_visible && mf.height_correlated {
        mf.g(wo, wi, m) / mf.smith_g1(w_up, m)
    } else if mf.sample_visible {
        mf.smith_g1(wi, m)
    } else {
        mf.g(wo, wi, m) * dot_o / (cos_o * m.z) * (mf.d(m) / sd.d(m))
    };
    let weight = tint * g;
    let pdf = pdf_num * R::select(selected_r, f_r, one - f_r) * dwh_dwi.abs();
    let inf = R::c(f32::INFINITY);
    let ok = valid != 0.0
        && cos_o != zero
        && pdf_num > zero
        && g > zero
        && pdf > zero
        && pdf < inf
        && weight.sum().abs() < inf
        && wi.z != zero;
    let lobe = if selected_r { Lobe::GLOSSY_REFLECTION } else { Lobe::GLOSSY_TRANSMISSION };
    LaneSample {
        wi: V3::select(ok, wi, V3::splat(zero)),
        weight: RgbR::select(ok, weight, RgbR::splat(zero)),
        pdf: R::select(ok, pdf, zero),
        lobe: if ok { lobe } else { Lobe::NONE },
        eta: R::select(ok && !selected_r, eta_it, one),
        ok,
    }
}

#[inline(always)]
fn sample_lanes<R: Real, const GGX: bool, const VIS: bool, const HC: bool>(k: &LaneConstants, wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    // A local copy: its fields live in registers across the lane loop.
    let k = LaneConstants { mf: k.mf.fixed::<GGX, VIS, HC>(), ..*k }.cast::<R>();
    for i in 0..LANES {
        let s = sample_lane(&k, V3::from_vec3(wo.get(i)), V3::from_vec3(u.get(i)), valid[i]);
        out.wi.set(i, s.wi.value());
        out.weight.set(i, s.weight.value());
        out.pdf[i] = s.pdf.value();
        out.lobe[i] = s.lobe.0;
        out.eta[i] = s.eta.value();
    }
}

// The `batch::Lanes` glue of this model's lane kernels (shared with the other rough microfacet model).
super::rough::microfacet_task_lanes!();
