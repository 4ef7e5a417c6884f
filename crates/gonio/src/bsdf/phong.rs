//! # `phong`: the physically plausible (modified) Phong model
//!
//! f(wi, wo) = ρd/π + ρs·(n+2)/(2π)·cosⁿα, where α is the angle between
//! `wi` and the mirror direction of `wo` (cos α clamped at 0). Unlike
//! Phong's original shading formula (`phong_original`) it is reciprocal
//! (cos α is symmetric in wi and wo) and the factor (n+2)/(2π) normalizes the
//! glossy lobe so that its directional albedo at normal incidence is exactly
//! ρs; at every other incidence part of the lobe is cut off by the horizon
//! and weighted by a smaller cosine, so the albedo is at most ρd + ρs. Hence
//! the model conserves energy exactly when ρd + ρs ≤ 1 (and not otherwise:
//! the albedo at normal incidence is ρd + ρs). One-sided.
//!
//! Sampling: the first uniform picks the glossy lobe with probability
//! lum(ρs)/(lum(ρd)+lum(ρs)), which then draws `wi` from the cosⁿ lobe about
//! the mirror direction (directions below the horizon are rejected); else a
//! cosine-weighted hemisphere sample.
//!
//! Parameters: `diffuse_reflectance` ρd (rgb or texture, 0.5),
//! `specular_reflectance` ρs (rgb or texture, 0.2), `exponent` n (30).
//! (The defaults are those of Mitsuba 0.5's `phong` plugin.)
//!
//! Reference: E. P. Lafortune and Y. D. Willems, "Using the modified Phong
//! reflectance model for physically based rendering", Tech. Rep. CW197,
//! KU Leuven, 1994; E. Lewis, "Making shaders more physically plausible",
//! Computer Graphics Forum 13(2), 1994.

use super::lobes::{cosine_power_about_pdf, mirror, sample_cosine_power_about, DiffuseGlossy};
use super::{Bsdf, Build, Model};
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::texture::Tex;
use std::f32::consts::TAU;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "diffuse albedo ρd (the lecture's kd)"),
    ParamDecl::rgb("specular_reflectance", 0.2, 0.0, 1.0, "albedo ρs of the glossy lobe at normal incidence (the lecture's ks)"),
    ParamDecl::float("exponent", 30.0, 0.0, 100000.0, "Phong exponent n (larger = sharper highlight)").ui(1.0, 500.0),
];

pub static MODEL: Model = Model {
    name: "phong",
    summary: "modified Phong, ρd/π + ρs(n+2)/(2π)cosⁿα: reciprocal, energy conserving for ρd+ρs ≤ 1",
    paper: "Lafortune & Willems 1994 (CW197); Lewis 1994",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    Ok(Arc::new(Phong {
        diffuse_reflectance: p.tex("diffuse_reflectance")?,
        specular_reflectance: p.tex("specular_reflectance")?,
        exponent: p.float("exponent")?,
    }))
}

#[derive(Debug, Clone)]
pub struct Phong {
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
    pub exponent: f32,
}

impl DiffuseGlossy for Phong {
    fn textures(&self) -> (&Tex, &Tex) {
        (&self.diffuse_reflectance, &self.specular_reflectance)
    }
    fn glossy_f(&self, ks: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let c = mirror(wo).dot(wi);
        if c <= 0.0 {
            return Rgb::ZERO;
        }
        ks * ((self.exponent + 2.0) / TAU * c.powf(self.exponent))
    }
    fn glossy_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        cosine_power_about_pdf(mirror(wo), self.exponent, wi)
    }
    fn sample_glossy(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        Some(sample_cosine_power_about(mirror(wo), self.exponent, u))
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::geometry::spherical_direction;

    fn phong(kd: f32, ks: f32, n: f32) -> Phong {
        Phong { diffuse_reflectance: Tex::Const(Rgb::splat(kd)), specular_reflectance: Tex::Const(Rgb::splat(ks)), exponent: n }
    }

    #[test]
    fn albedo_at_normal_incidence_is_rho_d_plus_rho_s() {
        for (kd, ks, n) in [(0.3, 0.7, 10.0), (0.6, 0.6, 50.0), (0.0, 1.0, 1.0)] {
            let a = albedo(&phong(kd, ks, n), Vec3::Z, 32, 256).x;
            assert!((a - (kd + ks)).abs() < 2e-3, "{kd} {ks} {n}: {a}");
        }
    }

    #[test]
    fn albedo_never_exceeds_rho_d_plus_rho_s() {
        let b = phong(0.4, 0.6, 20.0);
        for t in [0.2f32, 0.7, 1.2, 1.5] {
            let a = albedo(&b, spherical_direction(t, 1.0), 32, 256).x;
            assert!(a <= 1.0 + 1e-3, "θo {t}: {a}");
        }
    }

    #[test]
    fn reciprocal_and_consistent() {
        let b = phong(0.4, 0.5, 25.0);
        assert_reciprocal(&b, 1e-4);
        assert_sample_consistent(&b);
        assert_pdf_normalized(&b);
    }
}
