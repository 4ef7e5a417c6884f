//! # `roughplastic`: a rough dielectric coating over a diffuse base
//!
//! The rough sibling of `plastic`: a microfacet dielectric interface
//! (Beckmann or GGX, isotropic) over an ideal diffuse base of albedo ρ. The
//! specular part is microfacet reflection at the coating,
//!
//! f_s = R(wo·h) D(h) G(wi, wo, h) / (4 cos θi cos θo),
//!
//! and the diffuse part is the base seen through the rough interface,
//!
//! f_d = ρ T(θi) T(θo) / (π η² (1 − F_int))   (or 1 − ρ F_int with `nonlinear`),
//!
//! where T(θ) is the rough interface's directional transmittance from
//! outside and F_int its hemispherical reflectance from inside, both
//! integrated numerically over visible microfacets when the BSDF is built
//! (Gauss-Legendre quadrature, a 64-entry table in cos θ, as Mitsuba 3's
//! `eval_transmittance` / `eval_reflectance`). This is the energy-aware
//! layering of Weidlich & Wilkie 2007 and Kelemen & Szirmay-Kalos 2001 in
//! Mitsuba's form.
//!
//! Sampling (Mitsuba 3's): the specular lobe with probability ∝
//! (1 − T(θo))·w_s, the diffuse one ∝ T(θo)·(1 − w_s), w_s being the
//! specular_sampling_weight mean(ks)/(mean(kd) + mean(ks)); the specular lobe
//! by microfacet normals (visible by default), the diffuse one
//! cosine-weighted; `pdf` is the mixture of both.
//!
//! Parameters (Mitsuba 3's `roughplastic`, same defaults):
//! `diffuse_reflectance` (0.5), `specular_reflectance` (1.0), `int_ior`
//! ("polypropylene" = 1.49), `ext_ior` ("air"), or `eta` (extension),
//! `nonlinear` (false), `distribution` (beckmann), `alpha` (0.1; isotropic
//! only, as in Mitsuba), `sample_visible` (true); `height_correlated`
//! (false, extension, for the specular lobe).
//!
//! References: Weidlich & Wilkie 2007, "Arbitrarily Layered Micro-Facet
//! Surfaces"; Kelemen & Szirmay-Kalos 2001, "A Microfacet Based Coupled
//! Specular-Matte BRDF Model with Importance Sampling"; Walter et al. 2007;
//! Mitsuba 3 `roughplastic.cpp`.

use super::plastic::tex_mean;
use super::rough::{Roughness, ALPHA, ALPHA_U, ALPHA_V, DISTRIBUTION, HEIGHT_CORRELATED, SAMPLE_VISIBLE};
use super::{weighted, Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel;
use crate::geometry::{reflect_about, Vec2, Vec3};
use crate::microfacet::{eval_reflectance, eval_transmittance, Microfacet};
use crate::params::{ParamDecl, Params};
use crate::sampling::{square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf};
use crate::texture::Tex;
use std::f32::consts::FRAC_1_PI;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "albedo ρ of the diffuse base under the coating"),
    ParamDecl::rgb("specular_reflectance", 1.0, 0.0, 1.0, "tint of the specular reflection (not physical)"),
    ParamDecl::ior("int_ior", "polypropylene", "index of refraction of the coating (number or name)"),
    ParamDecl::ior("ext_ior", "air", "exterior index of refraction (number or name)"),
    ParamDecl::float("eta", 1.49, 1e-3, 100.0, "relative IOR int_ior/ext_ior (instead of int_ior and ext_ior)").optional().ui(1.0, 3.0),
    ParamDecl::boolean("nonlinear", false, "account for the base's absorption on internal bounces (1 − ρ·F instead of 1 − F)"),
    DISTRIBUTION,
    ParamDecl { texture: false, ..ALPHA },
    ParamDecl { texture: false, doc: "as alpha_v; roughplastic is isotropic, so alpha_u must equal alpha_v", ..ALPHA_U },
    ParamDecl { texture: false, doc: "as alpha_u; roughplastic is isotropic, so alpha_u must equal alpha_v", ..ALPHA_V },
    SAMPLE_VISIBLE,
    HEIGHT_CORRELATED,
];

pub static MODEL: Model = Model {
    name: "roughplastic",
    summary: "rough dielectric coating (microfacet) over a diffuse base, with internal scattering",
    paper: "Weidlich & Wilkie 2007, Arbitrarily Layered Micro-Facet Surfaces; Walter et al. 2007; Mitsuba 3 roughplastic",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

/// Size of the rough-transmittance table in cos θ (Mitsuba's MI_ROUGH_TRANSMITTANCE_RES).
const TABLE_RES: usize = 64;

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let eta = super::dielectric::relative_ior(p)?;
    if eta == 1.0 {
        let name = if p.has("eta") { "eta" } else { "int_ior" };
        return Err(p.error(name, "the interior and exterior indices of refraction must differ"));
    }
    let rough = Roughness::from_params(p)?;
    let (au, av) = (rough.alpha_u.eval_f(Vec2::ZERO), rough.alpha_v.eval_f(Vec2::ZERO));
    if au != av {
        return Err(p.error("alpha_u", "roughplastic does not support anisotropic roughness (alpha_u must equal alpha_v), as in Mitsuba 3"));
    }
    let mf = Microfacet::isotropic(rough.distribution, au, rough.sample_visible).with_height_correlated(rough.height_correlated);
    let diffuse_reflectance = p.tex("diffuse_reflectance")?;
    let specular_reflectance = p.tex("specular_reflectance")?;
    let (d_mean, s_mean) = (tex_mean(&diffuse_reflectance), tex_mean(&specular_reflectance));
    let (external_transmittance, internal_reflectance) = cached_tables(&mf, eta);
    Ok(Arc::new(RoughPlastic {
        eta,
        inv_eta_2: 1.0 / (eta * eta),
        mf,
        external_transmittance,
        internal_reflectance,
        specular_sampling_weight: s_mean / (d_mean + s_mean),
        nonlinear: p.boolean("nonlinear")?,
        diffuse_reflectance,
        specular_reflectance,
    }))
}

/// [`rough_tables`] with a small memo: loading the same roughplastic again
/// (re-loads, tests, a UI toggling other parameters) skips the quadrature.
fn cached_tables(mf: &Microfacet, eta: f32) -> (Vec<f32>, f32) {
    use std::sync::Mutex;
    type Key = (crate::microfacet::Distribution, u32, u32);
    static CACHE: Mutex<Vec<(Key, (Vec<f32>, f32))>> = Mutex::new(Vec::new());
    let key = (mf.distribution, mf.alpha_u.to_bits(), eta.to_bits());
    if let Some((_, v)) = CACHE.lock().unwrap_or_else(|e| e.into_inner()).iter().find(|(k, _)| *k == key) {
        return v.clone();
    }
    let v = rough_tables(mf, eta);
    let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if c.len() >= 32 {
        c.remove(0);
    }
    c.push((key, v.clone()));
    v
}

/// T(cos θ) on a uniform grid of cos θ in [0, 1] (from outside) and the
/// cosine-weighted hemispherical reflectance of the interface from inside.
pub fn rough_tables(mf: &Microfacet, eta: f32) -> (Vec<f32>, f32) {
    // The quadratures assume the separable Smith G1 of the distribution.
    let mut base = *mf;
    base.height_correlated = false;
    use rayon::prelude::*;
    let rows: Vec<(f32, f32)> = (0..TABLE_RES)
        .into_par_iter()
        .map(|i| {
            let mu = (i as f32 / (TABLE_RES - 1) as f32).max(1e-6);
            let w = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            (eval_transmittance(&base, w, eta), eval_reflectance(&base, w, 1.0 / eta) * w.z)
        })
        .collect();
    let internal: f32 = rows.iter().map(|r| r.1).sum();
    (rows.iter().map(|r| r.0).collect(), internal / TABLE_RES as f32 * 2.0)
}

#[derive(Debug, Clone)]
pub struct RoughPlastic {
    pub eta: f32,
    pub inv_eta_2: f32,
    pub mf: Microfacet,
    pub external_transmittance: Vec<f32>,
    pub internal_reflectance: f32,
    pub specular_sampling_weight: f32,
    pub nonlinear: bool,
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
}

impl RoughPlastic {
    /// Linear interpolation in the transmittance table (Mitsuba's lerp_gather).
    fn transmittance(&self, cos_theta: f32) -> f32 {
        let x = cos_theta * (TABLE_RES - 1) as f32;
        let i = (x as usize).min(TABLE_RES - 2);
        let (v0, v1) = (self.external_transmittance[i], self.external_transmittance[i + 1]);
        v0 + (v1 - v0) * (x - i as f32)
    }

    fn prob_specular(&self, t_o: f32) -> f32 {
        // The tabulated transmittance overshoots 1 slightly for η near 1.
        let t_o = t_o.clamp(0.0, 1.0);
        let ps = (1.0 - t_o) * self.specular_sampling_weight;
        let pd = t_o * (1.0 - self.specular_sampling_weight);
        // Both lobes empty (a black coating at grazing angles): choose diffuse.
        if ps + pd > 0.0 {
            ps / (ps + pd)
        } else {
            0.0
        }
    }
}

impl Bsdf for RoughPlastic {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION | Lobe::DIFFUSE_REFLECTION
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
        let mf = &self.mf;
        let h = (wi + wo).normalize();
        let d = mf.d(h);
        let g1_wo = mf.smith_g1(wo, h);
        let g = if mf.height_correlated { mf.g(wo, wi, h) } else { g1_wo * mf.smith_g1(wi, h) };
        let f_r = fresnel::dielectric(wo.dot(h), self.eta).0;
        let spec = self.specular_reflectance.eval(ctx.uv) * (f_r * d * g / (4.0 * wo.z * wi.z));

        let (t_o, t_i) = (self.transmittance(wo.z), self.transmittance(wi.z));
        let r = self.diffuse_reflectance.eval(ctx.uv);
        let base = if self.nonlinear { r / (Rgb::ONE - r * self.internal_reflectance) } else { r / (1.0 - self.internal_reflectance) };
        let diff = base * (FRAC_1_PI * self.inv_eta_2 * t_o * t_i);

        let ps = self.prob_specular(t_o);
        let spec_pdf = if mf.sample_visible { d * g1_wo / (4.0 * wo.z) } else { mf.pdf(wo, h) / (4.0 * wi.dot(h)) };
        let pdf = spec_pdf * ps + (1.0 - ps) * square_to_cosine_hemisphere_pdf(wi);
        (spec + diff, pdf)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if !(wo.z > 0.0) {
            return None;
        }
        let ps = self.prob_specular(self.transmittance(wo.z));
        let u2 = Vec2::new(u.y, u.z);
        let (wi, lobe) = if u.x < ps {
            let (m, _) = self.mf.sample(wo, u2.x, u2.y);
            let m = Vec3::from(m);
            (reflect_about(wo, m), Lobe::GLOSSY_REFLECTION)
        } else {
            (square_to_cosine_hemisphere(u2), Lobe::DIFFUSE_REFLECTION)
        };
        let (f, pdf) = self.eval_pdf(ctx, wi, wo);
        weighted(wi, f, pdf, lobe, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        !(self.diffuse_reflectance.is_const() && self.specular_reflectance.is_const())
    }
}
