//! # `principled`: the Disney principled BSDF as Mitsuba 3 implements it
//!
//! Burley's artist-friendly model: one `base_color` and a handful of [0, 1]
//! sliders blend a diffuse lobe with Schlick retro-reflection (and an
//! optional Hanrahan-Krueger-like "flatness"), a sheen lobe for cloth, a GGX
//! specular lobe whose Fresnel blends a true dielectric (η from `specular`
//! or `eta`), a tint toward the base colour and a metallic Schlick term, a
//! rough dielectric transmission lobe (`spec_trans`), and a clearcoat lobe
//! with the GTR1 distribution (α from 0.1 to 0.001 as `clearcoat_gloss` goes
//! from 0 to 1), Schlick F0 = 0.04 and separable Smith-GGX masking with
//! α = 0.25. The formulas, defaults, lobe weights, sampling probabilities and
//! edge cases are Mitsuba 3.9's (`src/bsdfs/principled.cpp`,
//! `principledhelpers.h`), so values agree with its `scalar_rgb` variant:
//!
//! - weights brdf = (1 − metallic)(1 − spec_trans), bsdf = (1 − metallic)·spec_trans;
//! - main lobe: GGX with αu = max(0.001, r²/√(1 − 0.9 a)), αv = max(0.001, r²·√(1 − 0.9 a))
//!   (r = `roughness`, a = `anisotropic`), separable Smith G, visible-normal
//!   sampling; reflection F·D·G/(4|cos θi cos θo|), transmission with the
//!   rough-dielectric form of Walter et al. 2007 times √base_color·bsdf;
//! - diffuse: brdf·base_color/π·[(1 − Fi/2)(1 − Fo/2) + Rr(Fo + Fi + Fo Fi (Rr − 1))],
//!   Rr = 2·roughness·cos²θd, F = (1 − cos θ)⁵;
//! - sheen: sheen·(1 − metallic)·(1 − cos θd)⁵·lerp(1, tint, sheen_tint);
//! - clearcoat: 0.25·clearcoat·F·D·G, which is Mitsuba's expression
//!   (it lacks the 1/(4 cos θi cos θo) of a microfacet lobe; kept for agreement);
//! - from below the surface only the dielectric reflection and transmission
//!   of the main lobe remain (weighted by bsdf).
//!
//! The lobe flags follow Mitsuba: a parameter that is given and not 0 turns
//! its lobe on; `spec_trans` given also replaces η = 1 by 1.001 and
//! specular = 0 by 0.001 (η = 1 cannot transmit).
//!
//! Not physically plausible (`plausible: false`): clearcoat and sheen are
//! added on top of the base without taking their energy from it, the
//! retro-reflection term of a rough diffuse base makes its albedo exceed 1
//! (measured by the tests), and transmission is not reciprocal (by design,
//! radiance scaling). Anisotropic when `anisotropic` > 0.
//!
//! One deviation from Mitsuba, for consistency of `pdf` with `sample`: when
//! `wo` is below the surface and the transmission weight
//! (1 − metallic)·spec_trans is 0, Mitsuba's `pdf` reports a density
//! although its `sample` draws nothing there; gonio's `pdf` returns 0 (`eval`
//! is 0 in both).
//!
//! Parameters (Mitsuba's names and defaults): `base_color` (0.5),
//! `roughness` (0.5), `anisotropic` (0), `metallic` (0), `spec_trans` (0),
//! `specular` (0.5, η = 2/(1 − √(0.08·specular)) − 1) or `eta`, `spec_tint`
//! (0), `sheen` (0), `sheen_tint` (0), `flatness` (0), `clearcoat` (0),
//! `clearcoat_gloss` (0), `main_specular_sampling_rate` (1),
//! `clearcoat_sampling_rate` (1), `diffuse_reflectance_sampling_rate` (1).
//!
//! Reference: B. Burley, "Physically based shading at Disney", SIGGRAPH 2012
//! course notes; B. Burley, "Extending the Disney BRDF to a BSDF with
//! integrated subsurface scattering", SIGGRAPH 2015 course notes;
//! Mitsuba 3 `principled` plugin.

use super::chunk_constants::ChunkConstants;
use super::{weighted, Bsdf, Context, Lobe, Model, Sample, TransportMode};
use crate::color::{luminance, Rgb};
use crate::error::{Error, Result};
use crate::fresnel;
use crate::geometry::{Vec2, Vec3};
use crate::microfacet::{Distribution, Microfacet};
use crate::params::{ParamDecl, Params, Parsed};
use crate::sampling::{square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf};
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use crate::texture::Tex;
use super::principled_lanes::{self as lanes, eval_lanes, pdf_lanes, sample_lanes, PrincipledLanes};
use std::f32::consts::{FRAC_1_PI, PI, TAU};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("base_color", 0.5, 0.0, 1.0, "colour of the diffuse, metallic and tinted lobes"),
    ParamDecl::float("roughness", 0.5, 0.0, 1.0, "roughness of the main specular lobes (α = roughness²) and of the retro-reflection").textured(),
    ParamDecl::float("anisotropic", 0.0, 0.0, 1.0, "degree of anisotropy of the main lobe (0 = isotropic; αu along U is the larger)").textured(),
    ParamDecl::float("metallic", 0.0, 0.0, 1.0, "blend from dielectric (0) to metal (1)").textured(),
    ParamDecl::float("spec_trans", 0.0, 0.0, 1.0, "blend of the opaque base (0) and rough dielectric transmission (1)").textured(),
    ParamDecl::float("specular", 0.5, 0.0, 1.0, "Fresnel strength: η = 2/(1 − √(0.08·specular)) − 1 (instead of eta)"),
    ParamDecl::float("eta", 1.5, 1e-3, 100.0, "relative IOR of the dielectric (instead of specular)").optional().ui(1.0, 3.0),
    ParamDecl::float("spec_tint", 0.0, 0.0, 1.0, "fraction of the dielectric reflection tinted toward base_color").textured(),
    ParamDecl::float("sheen", 0.0, 0.0, 1.0, "strength of the grazing sheen lobe (cloth)").textured(),
    ParamDecl::float("sheen_tint", 0.0, 0.0, 1.0, "fraction of the sheen tinted toward base_color").textured(),
    ParamDecl::float("flatness", 0.0, 0.0, 1.0, "blend of the diffuse lobe toward the fake subsurface lobe").textured(),
    ParamDecl::float("clearcoat", 0.0, 0.0, 1.0, "strength of the clearcoat lobe").textured(),
    ParamDecl::float("clearcoat_gloss", 0.0, 0.0, 1.0, "gloss of the clearcoat (GTR1 α from 0.1 to 0.001)").textured(),
    ParamDecl::float("main_specular_sampling_rate", 1.0, 0.0, 1000.0, "relative rate of sampling the main specular lobes").ui(0.0, 4.0),
    ParamDecl::float("clearcoat_sampling_rate", 1.0, 0.0, 1000.0, "relative rate of sampling the clearcoat").ui(0.0, 4.0),
    ParamDecl::float("diffuse_reflectance_sampling_rate", 1.0, 0.0, 1000.0, "relative rate of sampling the diffuse lobe").ui(0.0, 4.0),
];

pub static MODEL: Model = Model {
    name: "principled",
    summary: "Disney principled BSDF (diffuse, retro, sheen, GGX specular, metal, transmission, clearcoat), Mitsuba 3's",
    paper: "Burley 2012 and 2015, SIGGRAPH course notes; Mitsuba 3 principled",
    params: PARAMS,
    anisotropic: true,
    plausible: false,
    mitsuba: true,
    nested: 0,
    build,
};

/// Mitsuba's `get_flag`: given, and not the number 0.
fn flag(p: &Params, name: &str) -> bool {
    match p.get(name) {
        None => false,
        Some(Parsed::Float(x)) => *x != 0.0,
        Some(Parsed::Int(i)) => *i != 0,
        Some(_) => true,
    }
}

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let has_spec_trans = flag(p, "spec_trans");
    let eta = if let Some(eta) = p.opt_float("eta")? {
        if p.has("specular") {
            return Err(Error::value(p.model, "eta", "give either 'eta' or 'specular', not both (they determine each other)"));
        }
        if has_spec_trans && eta == 1.0 {
            1.001
        } else {
            eta
        }
    } else {
        let mut s = p.float("specular")?;
        if has_spec_trans && s == 0.0 {
            s = 1e-3;
        }
        2.0 / (1.0 - (0.08 * s).sqrt()) - 1.0
    };
    let mut b = Principled {
        base_color: p.tex("base_color")?,
        roughness: p.tex("roughness")?,
        anisotropic: p.tex("anisotropic")?,
        metallic: p.tex("metallic")?,
        spec_trans: p.tex("spec_trans")?,
        spec_tint: p.tex("spec_tint")?,
        sheen: p.tex("sheen")?,
        sheen_tint: p.tex("sheen_tint")?,
        flatness: p.tex("flatness")?,
        clearcoat: p.tex("clearcoat")?,
        clearcoat_gloss: p.tex("clearcoat_gloss")?,
        eta,
        spec_srate: p.float("main_specular_sampling_rate")?,
        clearcoat_srate: p.float("clearcoat_sampling_rate")?,
        diff_refl_srate: p.float("diffuse_reflectance_sampling_rate")?,
        has_anisotropic: flag(p, "anisotropic"),
        has_spec_trans,
        has_sheen: flag(p, "sheen"),
        has_sheen_tint: flag(p, "sheen_tint"),
        has_flatness: flag(p, "flatness"),
        has_spec_tint: flag(p, "spec_tint"),
        has_metallic: flag(p, "metallic"),
        has_clearcoat: flag(p, "clearcoat"),
        uniform_lanes: ChunkConstants::none(),
    };
    b.uniform_lanes = ChunkConstants::new(!b.is_spatially_varying(), |ctx| b.lane_constants(ctx));
    Ok(Arc::new(b))
}

#[derive(Debug, Clone)]
pub struct Principled {
    pub base_color: Tex,
    pub roughness: Tex,
    pub anisotropic: Tex,
    pub metallic: Tex,
    pub spec_trans: Tex,
    pub spec_tint: Tex,
    pub sheen: Tex,
    pub sheen_tint: Tex,
    pub flatness: Tex,
    pub clearcoat: Tex,
    pub clearcoat_gloss: Tex,
    /// Relative IOR int/ext.
    pub eta: f32,
    pub spec_srate: f32,
    pub clearcoat_srate: f32,
    pub diff_refl_srate: f32,
    has_anisotropic: bool,
    has_spec_trans: bool,
    has_sheen: bool,
    has_sheen_tint: bool,
    has_flatness: bool,
    has_spec_tint: bool,
    has_metallic: bool,
    has_clearcoat: bool,
    /// The lane constants, made at load where no parameter is textured.
    uniform_lanes: ChunkConstants<PrincipledLanes>,
}

/// (1 − cos)⁵ with the argument clamped to [0, 1].
#[inline]
fn schlick_weight(c: f32) -> f32 {
    let m = (1.0 - c).clamp(0.0, 1.0);
    let m2 = m * m;
    m2 * m2 * m
}

/// Schlick's approximation with F0 = `r0`; for η_it < 1 it uses the cosine of
/// the transmitted direction (Mitsuba's `calc_schlick`).
fn calc_schlick<T>(r0: T, cos_i: f32, eta: f32) -> T
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<T, Output = T> + std::ops::Sub<T, Output = T> + From1,
{
    let outside = cos_i >= 0.0;
    let (eta_it, eta_ti) = if outside { (eta, 1.0 / eta) } else { (1.0 / eta, eta) };
    let cos_t2 = 1.0 - (1.0 - cos_i * cos_i) * eta_ti * eta_ti;
    let cos_t = cos_t2.max(0.0).sqrt();
    let w = if eta_it > 1.0 { schlick_weight(cos_i.abs()) } else { schlick_weight(cos_t) };
    // lerp(w, 1, r0) = w(1 − r0) + r0
    r0 + (T::one() - r0) * w
}

/// A unit constant for `calc_schlick` over f32 and Rgb.
trait From1 {
    fn one() -> Self;
}
impl From1 for f32 {
    fn one() -> f32 {
        1.0
    }
}
impl From1 for Rgb {
    fn one() -> Rgb {
        Rgb::ONE
    }
}

#[inline]
fn schlick_r0_eta(eta: f32) -> f32 {
    let r = (eta - 1.0) / (eta + 1.0);
    r * r
}

/// m oriented to the side of `cos_i` (Mitsuba's mulsign).
#[inline]
fn mulsign(m: Vec3, s: f32) -> Vec3 {
    if s.is_sign_negative() {
        -m
    } else {
        m
    }
}

/// Whether the micro- and macro-surface agree on the sides of wi and wo
/// (Mitsuba's `mac_mic_compatibility`; wi here is Mitsuba's si.wi).
#[inline]
fn mac_mic(m: Vec3, wi: Vec3, wo: Vec3, cos_i: f32, reflection: bool) -> bool {
    let ms = mulsign(m, cos_i);
    if reflection {
        wi.dot(ms) > 0.0 && wo.dot(ms) > 0.0
    } else {
        wi.dot(ms) > 0.0 && wo.dot(-ms) > 0.0
    }
}

/// Burley's GTR1 distribution of the clearcoat (isotropic, normalized).
#[derive(Clone, Copy)]
struct Gtr1 {
    alpha: f32,
}

impl Gtr1 {
    fn d(&self, m: Vec3) -> f32 {
        let a2 = self.alpha * self.alpha;
        let r = (a2 - 1.0) / (PI * a2.ln() * (1.0 + (a2 - 1.0) * m.z * m.z));
        if r * m.z > 1e-20 {
            r
        } else {
            0.0
        }
    }
    fn pdf(&self, m: Vec3) -> f32 {
        if m.z < 0.0 {
            0.0
        } else {
            m.z * self.d(m)
        }
    }
    fn sample(&self, u: Vec2) -> Vec3 {
        let (sp, cp) = (TAU * u.x).sin_cos();
        let a2 = self.alpha * self.alpha;
        let cos2 = (1.0 - a2.powf(1.0 - u.y)) / (1.0 - a2);
        let sin_t = (1.0 - cos2).max(0.0).sqrt();
        let cos_t = cos2.max(0.0).sqrt();
        Vec3::new(cp * sin_t, sp * sin_t, cos_t)
    }
}

/// Separable Smith masking of GGX for the clearcoat (Mitsuba's `smith_ggx1`).
fn smith_ggx1(v: Vec3, m: Vec3, alpha: f32) -> f32 {
    if v.dot(m) * v.z <= 0.0 {
        return 0.0;
    }
    if v.z == 1.0 {
        return 1.0;
    }
    let c2 = v.z * v.z;
    let t2 = (1.0 - c2) / c2;
    2.0 / (1.0 + (1.0 + alpha * alpha * t2).sqrt())
}

/// Per-point values of the parameters.
struct Point {
    base: Rgb,
    roughness: f32,
    metallic: f32,
    clearcoat: f32,
    brdf: f32,
    bsdf: f32,
    spec: Microfacet,
}

impl Principled {
    fn point(&self, ctx: &Context, for_sample: bool) -> Point {
        let uv = ctx.uv;
        let anisotropic = if self.has_anisotropic { self.anisotropic.eval_f(uv) } else { 0.0 };
        let roughness = self.roughness.eval_f(uv);
        let spec_trans = if self.has_spec_trans { self.spec_trans.eval_f(uv) } else { 0.0 };
        let metallic = if self.has_metallic { self.metallic.eval_f(uv) } else { 0.0 };
        let clearcoat = if self.has_clearcoat { self.clearcoat.eval_f(uv) } else { 0.0 };
        let brdf = (1.0 - metallic) * (1.0 - spec_trans);
        // Mitsuba's sample() zeroes the bsdf weight without a transmission lobe; eval/pdf get 0 from spec_trans = 0 anyway.
        let bsdf = if for_sample && !self.has_spec_trans { 0.0 } else { (1.0 - metallic) * spec_trans };
        let r2 = roughness * roughness;
        let (ax, ay) = if self.has_anisotropic {
            let aspect = (1.0 - 0.9 * anisotropic).sqrt();
            ((r2 / aspect).max(0.001), (r2 * aspect).max(0.001))
        } else {
            (r2.max(0.001), r2.max(0.001))
        };
        Point {
            base: self.base_color.eval(uv),
            roughness,
            metallic,
            clearcoat,
            brdf,
            bsdf,
            spec: Microfacet::new(Distribution::Ggx, ax, ay, true),
        }
    }

    /// The four lobe probabilities (spec reflect, spec trans, clearcoat,
    /// diffuse), normalized, for the side `front` and dielectric Fresnel `f`.
    fn probabilities(&self, pt: &Point, front: bool, f: f32) -> [f32; 4] {
        let (bsdf, brdf) = (pt.bsdf, pt.brdf);
        let mut sr = if front { self.spec_srate * (1.0 - bsdf * (1.0 - f)) } else { f };
        let mut st = if self.has_spec_trans {
            if front {
                self.spec_srate * bsdf * (1.0 - f)
            } else {
                1.0 - f
            }
        } else {
            0.0
        };
        let mut cc = if self.has_clearcoat && front { 0.25 * pt.clearcoat * self.clearcoat_srate } else { 0.0 };
        let mut di = if front { brdf * self.diff_refl_srate } else { 0.0 };
        let rcp = 1.0 / (sr + st + cc + di);
        sr *= rcp;
        st *= rcp;
        cc *= rcp;
        di *= rcp;
        [sr, st, cc, di]
    }

    /// The principled Fresnel of the main lobe (Mitsuba's `principled_fresnel`).
    #[allow(clippy::too_many_arguments)]
    fn principled_fresnel(&self, f_d: f32, metallic: f32, spec_tint: f32, base: Rgb, lum: f32, cos_i: f32, front: bool, bsdf: f32) -> Rgb {
        let eta_it = if cos_i >= 0.0 { self.eta } else { 1.0 / self.eta };
        let mut fs = Rgb::ZERO;
        if self.has_metallic {
            fs += calc_schlick(base, cos_i, self.eta) * metallic;
        }
        if self.has_spec_tint {
            let c_tint = if lum > 0.0 { base / lum } else { Rgb::ONE };
            let f0 = c_tint * schlick_r0_eta(eta_it);
            fs += calc_schlick(f0, cos_i, self.eta) * ((1.0 - metallic) * spec_tint);
        }
        if front {
            Rgb::splat((1.0 - metallic) * (1.0 - spec_tint) * f_d) + fs
        } else {
            Rgb::splat(bsdf * f_d)
        }
    }

    /// f in gonio's convention; `mi_wi` is Mitsuba's si.wi (our wo), `mi_wo` Mitsuba's wo (our wi).
    fn eval_mi(&self, ctx: &Context, mi_wi: Vec3, mi_wo: Vec3) -> Rgb {
        let ci = mi_wi.z;
        let co = mi_wo.z;
        if ci == 0.0 {
            return Rgb::ZERO;
        }
        let uv = ctx.uv;
        let pt = self.point(ctx, false);
        let flatness = if self.has_flatness { self.flatness.eval_f(uv) } else { 0.0 };
        let sheen = if self.has_sheen { self.sheen.eval_f(uv) } else { 0.0 };
        let (brdf, bsdf, metallic, base) = (pt.brdf, pt.bsdf, pt.metallic, pt.base);
        let reflect = ci * co > 0.0;
        let refract = ci * co < 0.0;
        let front = ci > 0.0;
        let eta_path = if front { self.eta } else { 1.0 / self.eta };
        let inv_eta_path = 1.0 / eta_path;
        let wh = (mi_wi + mi_wo * if reflect { 1.0 } else { eta_path }).normalize();
        let wh = mulsign(wh, wh.z);
        let (f_d, _, _, _) = fresnel::dielectric(mi_wi.dot(wh), self.eta);
        let refl_ok = mac_mic(wh, mi_wi, mi_wo, ci, true);
        let refr_ok = mac_mic(wh, mi_wi, mi_wo, ci, false);
        let spec_reflect_active = reflect && refl_ok && f_d > 0.0;
        let clearcoat_active = self.has_clearcoat && pt.clearcoat > 0.0 && reflect && refl_ok && front;
        let spec_trans_active = self.has_spec_trans && bsdf > 0.0 && refract && refr_ok && f_d < 1.0;
        let diffuse_active = brdf > 0.0 && reflect && front;
        let sheen_active = self.has_sheen && sheen > 0.0 && reflect && 1.0 - metallic > 0.0 && front;

        let d = pt.spec.d(wh);
        let g = pt.spec.g(mi_wi, mi_wo, wh);
        let mut value = Rgb::ZERO;
        let (aci, aco) = (ci.abs(), co.abs());

        if spec_reflect_active {
            let lum = if self.has_spec_tint { luminance(base) } else { 1.0 };
            let spec_tint = if self.has_spec_tint { self.spec_tint.eval_f(uv) } else { 0.0 };
            let fp = self.principled_fresnel(f_d, metallic, spec_tint, base, lum, mi_wi.dot(wh), front, bsdf);
            value += fp * (d * g / (4.0 * aci * aco));
        }
        if spec_trans_active {
            let scale = if ctx.mode == TransportMode::Radiance { inv_eta_path * inv_eta_path } else { 1.0 };
            let (dih, doh) = (mi_wi.dot(wh), mi_wo.dot(wh));
            let den = dih + eta_path * doh;
            let t = (scale * (1.0 - f_d) * d * g * eta_path * eta_path * dih * doh / (ci * den * den)).abs();
            value += Rgb::new(base.x.sqrt(), base.y.sqrt(), base.z.sqrt()) * (bsdf * t / aco);
        }
        if clearcoat_active {
            let gloss = self.clearcoat_gloss.eval_f(uv);
            let fcc = calc_schlick(0.04f32, mi_wi.dot(wh), self.eta);
            let dcc = Gtr1 { alpha: 0.1 + (0.001 - 0.1) * gloss }.d(wh);
            let gcc = smith_ggx1(mi_wi, wh, 0.25) * smith_ggx1(mi_wo, wh, 0.25);
            // Mitsuba multiplies this by |cos θo| in its cosine-weighted eval: f itself has no cosine factors.
            value += Rgb::splat(pt.clearcoat * 0.25 * fcc * dcc * gcc);
        }
        if diffuse_active {
            let fo = schlick_weight(aco);
            let fi = schlick_weight(aci);
            let f_diff = (1.0 - 0.5 * fi) * (1.0 - 0.5 * fo);
            let cos_d = wh.dot(mi_wo);
            let rr = 2.0 * pt.roughness * cos_d * cos_d;
            let f_retro = rr * (fo + fi + fo * fi * (rr - 1.0));
            let lobe = if self.has_flatness {
                let fss90 = rr / 2.0;
                let fss = (1.0 + (fss90 - 1.0) * fo) * (1.0 + (fss90 - 1.0) * fi);
                let f_ss = 1.25 * (fss * (1.0 / (aco + aci) - 0.5) + 0.5);
                (f_diff + f_retro) + (f_ss - (f_diff + f_retro)) * flatness
            } else {
                f_diff + f_retro
            };
            value += base * (brdf * FRAC_1_PI * lobe);
            if sheen_active {
                let fd = schlick_weight(cos_d.abs());
                let c_sheen = if self.has_sheen_tint {
                    let st = self.sheen_tint.eval_f(uv);
                    let lum = luminance(base);
                    let c_tint = if lum > 0.0 { base / lum } else { Rgb::ONE };
                    Rgb::ONE + (c_tint - Rgb::ONE) * st
                } else {
                    Rgb::ONE
                };
                value += c_sheen * (sheen * (1.0 - metallic) * fd);
            }
        }
        if value.is_finite() {
            value
        } else {
            Rgb::ZERO
        }
    }

    /// The chunk constants of the lane kernels (every lane shares `ctx`).
    #[inline(always)]
    fn chunk_constants<'a>(&'a self, ctx: &Context, made: &'a mut Option<PrincipledLanes>) -> &'a PrincipledLanes {
        self.uniform_lanes.get(ctx, made, |c| self.lane_constants(c))
    }

    fn lane_constants(&self, ctx: &Context) -> PrincipledLanes {
        let uv = ctx.uv;
        let pt = self.point(ctx, false);
        let base = pt.base;
        let lum = luminance(base);
        let c_tint = if lum > 0.0 { base / lum } else { Rgb::ONE };
        let sheen_color = if self.has_sheen_tint { Rgb::ONE + (c_tint - Rgb::ONE) * self.sheen_tint.eval_f(uv) } else { Rgb::ONE };
        let gloss = if self.has_clearcoat { self.clearcoat_gloss.eval_f(uv) } else { 0.0 };
        let cc_alpha = 0.1 + (0.001 - 0.1) * gloss;
        let cc_a2 = cc_alpha * cc_alpha;
        PrincipledLanes {
            spec: pt.spec,
            eta: self.eta,
            inv_eta: 1.0 / self.eta,
            radiance: ctx.mode == TransportMode::Radiance,
            base,
            sqrt_base: Rgb::new(base.x.sqrt(), base.y.sqrt(), base.z.sqrt()),
            roughness: pt.roughness,
            metallic: pt.metallic,
            clearcoat: pt.clearcoat,
            brdf: pt.brdf,
            bsdf: pt.bsdf,
            spec_tint: if self.has_spec_tint { self.spec_tint.eval_f(uv) } else { 0.0 },
            tint_f0_front: c_tint * schlick_r0_eta(self.eta),
            tint_f0_back: c_tint * schlick_r0_eta(1.0 / self.eta),
            sheen: if self.has_sheen { self.sheen.eval_f(uv) } else { 0.0 },
            sheen_color,
            flatness: if self.has_flatness { self.flatness.eval_f(uv) } else { 0.0 },
            cc_a2,
            cc_norm: (cc_a2 - 1.0) / (PI * cc_a2.ln()),
            cc_ln_a2: cc_a2.ln(),
            spec_srate: self.spec_srate,
            clearcoat_srate: self.clearcoat_srate,
            diff_refl_srate: self.diff_refl_srate,
            has_spec_trans: self.has_spec_trans,
            has_metallic: self.has_metallic,
            has_spec_tint: self.has_spec_tint,
            has_sheen: self.has_sheen,
            has_flatness: self.has_flatness,
            has_clearcoat: self.has_clearcoat,
        }
    }

    fn pdf_mi(&self, ctx: &Context, mi_wi: Vec3, mi_wo: Vec3) -> f32 {
        let ci = mi_wi.z;
        if ci == 0.0 {
            return 0.0;
        }
        let pt = self.point(ctx, false);
        let front = ci > 0.0;
        if !front && !(self.has_spec_trans && pt.bsdf > 0.0) {
            // sample() draws nothing from below without transmission (see the doc block).
            return 0.0;
        }
        let eta_path = if front { self.eta } else { 1.0 / self.eta };
        let co = mi_wo.z;
        let reflect = ci * co > 0.0;
        let refract = ci * co < 0.0;
        let wh = (mi_wi + mi_wo * if reflect { 1.0 } else { eta_path }).normalize();
        let wh = mulsign(wh, wh.z);
        let (f_d, _, _, _) = fresnel::dielectric(mi_wi.dot(wh), self.eta);
        let [p_sr, p_st, p_cc, p_di] = self.probabilities(&pt, front, f_d);
        let (dih, doh) = (mi_wi.dot(wh), mi_wo.dot(wh));
        let dwh_dwo = if self.has_spec_trans {
            if reflect {
                (1.0 / (4.0 * doh)).abs()
            } else {
                (eta_path * eta_path * doh / ((dih + eta_path * doh) * (dih + eta_path * doh))).abs()
            }
        } else {
            (1.0 / (4.0 * doh)).abs()
        };
        let w_up = mulsign(mi_wi, ci);
        let mut pdf = 0.0;
        let refl_macmic = mac_mic(wh, mi_wi, mi_wo, ci, true) && reflect;
        if refl_macmic {
            pdf += p_sr * pt.spec.pdf(w_up, wh) * dwh_dwo;
        }
        if reflect {
            pdf += p_di * square_to_cosine_hemisphere_pdf(mi_wo);
        }
        if self.has_spec_trans && mac_mic(wh, mi_wi, mi_wo, ci, false) && refract {
            pdf += p_st * pt.spec.pdf(w_up, wh) * dwh_dwo;
        }
        if self.has_clearcoat && refl_macmic {
            let gloss = self.clearcoat_gloss.eval_f(ctx.uv);
            pdf += p_cc * Gtr1 { alpha: 0.1 + (0.001 - 0.1) * gloss }.pdf(wh) * dwh_dwo;
        }
        if pdf.is_finite() {
            pdf
        } else {
            0.0
        }
    }
}

impl Bsdf for Principled {
    fn flags(&self) -> Lobe {
        let mut f = Lobe::DIFFUSE_REFLECTION | Lobe::GLOSSY_REFLECTION;
        if self.has_spec_trans {
            f = f | Lobe::GLOSSY_TRANSMISSION;
        }
        f
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.eval_mi(ctx, wo, wi)
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.pdf_mi(ctx, wo, wi)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let mi_wi = wo;
        let ci = mi_wi.z;
        if ci == 0.0 {
            return None;
        }
        let pt = self.point(ctx, true);
        let front = ci > 0.0;
        if !(front || pt.bsdf > 0.0) {
            return None;
        }
        let u2 = Vec2::new(u.y, u.z);
        let (m_spec, _) = pt.spec.sample(mulsign(mi_wi, ci), u2.x, u2.y);
        let m_spec = Vec3::from(m_spec);
        let (f_d, cos_t, eta_it, eta_ti) = fresnel::dielectric(mi_wi.dot(m_spec), self.eta);
        let [_, p_st, p_cc, p_di] = self.probabilities(&pt, front, f_d);
        let s1 = u.x;
        let (wi, lobe, eta) = if s1 < p_di {
            let w = square_to_cosine_hemisphere(u2);
            if ci * w.z <= 0.0 {
                return None;
            }
            (w, Lobe::DIFFUSE_REFLECTION, 1.0)
        } else if self.has_clearcoat && s1 < p_di + p_cc {
            let gloss = self.clearcoat_gloss.eval_f(ctx.uv);
            let m = Gtr1 { alpha: 0.1 + (0.001 - 0.1) * gloss }.sample(u2);
            let w = 2.0 * mi_wi.dot(m) * m - mi_wi;
            if !(mac_mic(m, mi_wi, w, ci, true) && ci * w.z > 0.0) {
                return None;
            }
            (w, Lobe::GLOSSY_REFLECTION, 1.0)
        } else if self.has_spec_trans && s1 < p_di + p_cc + p_st {
            let w = m_spec * (mi_wi.dot(m_spec) * eta_ti + cos_t) - mi_wi * eta_ti;
            if !(mac_mic(m_spec, mi_wi, w, ci, false) && ci * w.z < 0.0) {
                return None;
            }
            (w, Lobe::GLOSSY_TRANSMISSION, eta_it)
        } else {
            let w = 2.0 * mi_wi.dot(m_spec) * m_spec - mi_wi;
            if !(mac_mic(m_spec, mi_wi, w, ci, true) && ci * w.z > 0.0) {
                return None;
            }
            (w, Lobe::GLOSSY_REFLECTION, 1.0)
        };
        let pdf = self.pdf_mi(ctx, mi_wi, wi);
        let f = self.eval_mi(ctx, mi_wi, wi);
        weighted(wi, f, pdf, lobe, eta)
    }

    fn eval_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, eval_lanes(k, wi, wo, valid, out))
    }

    fn pdf_chunk(&self, ctx: &Context, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, pdf_lanes(k, wi, wo, valid, out))
    }

    fn sample_chunk(&self, ctx: &Context, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        let mut made = None;
        let k = self.chunk_constants(ctx, &mut made);
        lanes::with_switches!(k, sample_lanes(k, wo, u, valid, out))
    }

    fn is_spatially_varying(&self) -> bool {
        [
            &self.base_color,
            &self.roughness,
            &self.anisotropic,
            &self.metallic,
            &self.spec_trans,
            &self.spec_tint,
            &self.sheen,
            &self.sheen_tint,
            &self.flatness,
            &self.clearcoat,
            &self.clearcoat_gloss,
        ]
        .iter()
        .any(|t| !t.is_const())
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::params::{Dict, Value};

    fn load(pairs: &[(&str, f64)]) -> Arc<dyn Bsdf> {
        let mut d = Dict::new().with("type", Value::Str("principled".into()));
        for (k, v) in pairs {
            d.set(*k, Value::Float(*v));
        }
        crate::bsdf::load(&d).unwrap().bsdf
    }

    #[test]
    fn sample_matches_pdf_and_eval() {
        let b = load(&[("roughness", 0.4), ("metallic", 0.3), ("clearcoat", 0.5), ("clearcoat_gloss", 0.6), ("sheen", 0.4), ("anisotropic", 0.5), ("spec_tint", 0.3)]);
        assert_sample_consistent(&*b);
        assert_pdf_normalized(&*b);
    }

    #[test]
    fn rough_diffuse_base_reflects_more_than_it_receives() {
        // The retro-reflection term: a white, rough, non-metallic base has albedo > 1 at grazing view.
        let b = load(&[("base_color", 1.0), ("roughness", 1.0), ("specular", 0.0)]);
        let a = albedo(&*b, crate::geometry::spherical_direction(1.4, 0.0), 64, 256).x;
        assert!(a > 1.0, "{a}");
    }

    #[test]
    fn eta_and_specular_are_exclusive() {
        let d = Dict::new().with("type", Value::Str("principled".into())).with("eta", Value::Float(1.5)).with("specular", Value::Float(0.5));
        let e = crate::bsdf::load(&d).unwrap_err().to_string();
        assert!(e.contains("eta") && e.contains("specular"), "{e}");
    }
}
