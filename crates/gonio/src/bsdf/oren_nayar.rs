//! # `oren_nayar`: rough diffuse reflection (Oren & Nayar 1994)
//!
//! A surface of long symmetric V-cavities with Lambertian facets whose slope
//! angles are normally distributed with standard deviation σ (`sigma`, in
//! radians). Masking, shadowing and interreflection between the facets make
//! it brighter toward the light source than a Lambertian surface (the full
//! moon looks flat, not shaded like a Lambertian sphere). σ = 0 is Lambert.
//!
//! `approximation` selects the formula (α = max(θi, θo), β = min(θi, θo),
//! Δφ = φi − φo):
//!
//! - `full` (default): the paper's functional approximation of the
//!   single-bounce term with C1, C2, C3 plus the two-bounce interreflection
//!   term (eqs. 30–32 of the 1994 paper):
//!   f = ρ/π [C1 + cos Δφ·C2·tan β + (1 − |cos Δφ|)·C3·tan((α+β)/2)]
//!       + 0.17 ρ²/π · σ²/(σ²+0.13) · [1 − cos Δφ·(2β/π)²],
//!   C1 = 1 − 0.5 σ²/(σ²+0.33),
//!   C2 = 0.45 σ²/(σ²+0.09)·sin α (cos Δφ ≥ 0) or 0.45 σ²/(σ²+0.09)·(sin α − (2β/π)³),
//!   C3 = 0.125 σ²/(σ²+0.09)·(4αβ/π²)².
//! - `qualitative`: the simplified model (the paper's eq. 30 without C3 and
//!   interreflection, as in pbrt): f = ρ/π [A + B·max(0, cos Δφ)·sin α·tan β],
//!   A = 1 − 0.5 σ²/(σ²+0.33), B = 0.45 σ²/(σ²+0.09).
//!
//! Both are reciprocal (symmetric in θi, θo), but neither is energy
//! conserving: both are fits, not integrals, of the V-cavity model, and
//! near grazing view they reflect more than they receive. Measured for
//! ρ = 1 (quadrature, confirmed by Monte Carlo): max directional albedo 1.046
//! (`full`, σ = 0.3, θo → 90°) and 1.015 (`qualitative`, σ = 0.2); for
//! σ ≥ 0.7 both stay below 1. Hence `plausible: false` (Fujii 2012,
//! "A tiny improvement of Oren-Nayar reflectance model", makes the same
//! observation). Sampled by cosine-weighted hemisphere sampling. One-sided.
//!
//! Parameters: `reflectance` ρ (rgb or texture, 0.5), `sigma` (radians, 0.3),
//! `approximation` ("full").
//!
//! Reference: M. Oren and S. K. Nayar, "Generalization of Lambert's
//! reflectance model", SIGGRAPH 1994.

use super::{weighted, Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::sampling::{square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf};
use crate::texture::Tex;
use std::f32::consts::{FRAC_1_PI, PI};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("reflectance", 0.5, 0.0, 1.0, "albedo ρ of the Lambertian facets"),
    ParamDecl::float("sigma", 0.3, 0.0, 1.5, "standard deviation σ of the facet slope angle, radians (0 = Lambert)").ui(0.0, 1.0),
    ParamDecl::choice("approximation", &["full", "qualitative"], "full", "'full' (C1, C2, C3 and interreflection) or 'qualitative' (A, B)"),
];

pub static MODEL: Model = Model {
    name: "oren_nayar",
    summary: "rough diffuse (V-cavities of Lambertian facets): retro-reflective, flat full moon",
    paper: "Oren & Nayar 1994, SIGGRAPH",
    params: PARAMS,
    anisotropic: false,
    plausible: false,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    Ok(Arc::new(OrenNayar { reflectance: p.tex("reflectance")?, sigma: p.float("sigma")?, full: p.string("approximation")? == "full" }))
}

#[derive(Debug, Clone)]
pub struct OrenNayar {
    pub reflectance: Tex,
    pub sigma: f32,
    pub full: bool,
}

impl OrenNayar {
    fn f(&self, rho: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let s2 = self.sigma * self.sigma;
        let (ti, to) = (wi.z.clamp(-1.0, 1.0).acos(), wo.z.clamp(-1.0, 1.0).acos());
        let (alpha, beta) = (ti.max(to), ti.min(to));
        let (si, so) = ((wi.x * wi.x + wi.y * wi.y).sqrt(), (wo.x * wo.x + wo.y * wo.y).sqrt());
        let cos_dphi = if si > 1e-6 && so > 1e-6 { ((wi.x * wo.x + wi.y * wo.y) / (si * so)).clamp(-1.0, 1.0) } else { 0.0 };
        // sin α and tan β from the directions, not from the angles: in f32,
        // tan(acos(small)) can land past π/2 and turn negative at grazing angles.
        let (sin_alpha, tan_beta) = if wi.z > wo.z { (so, si / wi.z) } else { (si, so / wo.z) };
        if !self.full {
            let a = 1.0 - 0.5 * s2 / (s2 + 0.33);
            let b = 0.45 * s2 / (s2 + 0.09);
            return rho * (FRAC_1_PI * (a + b * cos_dphi.max(0.0) * sin_alpha * tan_beta));
        }
        let half = (0.5 * (alpha + beta)).min(std::f32::consts::FRAC_PI_2 - 1e-6);
        let c1 = 1.0 - 0.5 * s2 / (s2 + 0.33);
        let b3 = (2.0 * beta / PI).powi(3);
        let c2 = 0.45 * s2 / (s2 + 0.09) * if cos_dphi >= 0.0 { sin_alpha } else { sin_alpha - b3 };
        let c3 = 0.125 * s2 / (s2 + 0.09) * (4.0 * alpha * beta / (PI * PI)).powi(2);
        let l1 = FRAC_1_PI * (c1 + cos_dphi * c2 * tan_beta + (1.0 - cos_dphi.abs()) * c3 * half.tan());
        let l2 = 0.17 * FRAC_1_PI * s2 / (s2 + 0.13) * (1.0 - cos_dphi * (2.0 * beta / PI).powi(2));
        // The full fit can dip below zero at grazing β with cos Δφ < 0; a BRDF cannot.
        rho * l1.max(0.0) + rho * rho * l2.max(0.0)
    }
}

impl Bsdf for OrenNayar {
    fn flags(&self) -> Lobe {
        Lobe::DIFFUSE_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        self.f(self.reflectance.eval(ctx.uv), wi, wo)
    }

    fn pdf(&self, _: &Context, wi: Vec3, wo: Vec3) -> f32 {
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
        if wi.z <= 0.0 {
            return None;
        }
        weighted(wi, self.f(self.reflectance.eval(ctx.uv), wi, wo), square_to_cosine_hemisphere_pdf(wi), Lobe::DIFFUSE_REFLECTION, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        !self.reflectance.is_const()
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::geometry::spherical_direction;

    #[test]
    fn lambert_at_zero_sigma_and_brighter_toward_the_light() {
        let ctx = Context::default();
        for full in [true, false] {
            let b = OrenNayar { reflectance: Tex::Const(Rgb::splat(0.8)), sigma: 0.0, full };
            let f = b.eval(&ctx, spherical_direction(0.4, 0.1), spherical_direction(1.1, 2.0)).x;
            assert!((f - 0.8 * FRAC_1_PI).abs() < 1e-6);
            // Rough: back-scattering (wo near wi) beats forward scattering.
            let b = OrenNayar { reflectance: Tex::Const(Rgb::splat(0.8)), sigma: 0.5, full };
            let wi = spherical_direction(1.0, 0.0);
            let back = b.eval(&ctx, wi, spherical_direction(1.0, 0.0)).x;
            let fwd = b.eval(&ctx, wi, spherical_direction(1.0, PI)).x;
            assert!(back > 1.3 * fwd, "{back} {fwd}");
            assert_reciprocal(&b, 1e-4);
            assert_sample_consistent(&b);
        }
    }
}
