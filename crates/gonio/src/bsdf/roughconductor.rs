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

use super::rough::{Roughness, ALPHA, ALPHA_U, ALPHA_V, DISTRIBUTION, HEIGHT_CORRELATED, SAMPLE_VISIBLE};
use super::{Bsdf, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel::conductor_rgb;
use crate::geometry::{reflect_about, Vec2, Vec3};
use crate::params::{ParamDecl, Params};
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
    Ok(Arc::new(RoughConductor {
        rough: Roughness::from_params(p)?,
        eta,
        k,
        specular_reflectance: p.tex("specular_reflectance")?,
    }))
}

#[derive(Debug, Clone)]
pub struct RoughConductor {
    pub rough: Roughness,
    pub eta: Rgb,
    pub k: Rgb,
    pub specular_reflectance: Tex,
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
}
