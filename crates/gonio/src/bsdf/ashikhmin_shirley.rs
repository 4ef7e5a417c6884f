//! # `ashikhmin_shirley`: the anisotropic Phong BRDF of Ashikhmin & Shirley
//!
//! A glossy half-vector lobe with Phong exponents `nu` (along the tangent U)
//! and `nv` (along V), Schlick's Fresnel term, and a diffuse term that takes
//! away what the glossy layer reflects (eqs. 4–5 of the paper):
//!
//!   f_s = √((nu+1)(nv+1))/(8π) · (n·h)^(nu cos²φh + nv sin²φh) / ((h·k) max(cos θi, cos θo)) · F(h·k),
//!   F(c) = Rs + (1 − Rs)(1 − c)⁵,
//!   f_d = 28 Rd/(23π) · (1 − Rs) · (1 − (1 − cos θi/2)⁵) · (1 − (1 − cos θo/2)⁵),
//!
//! with k = wi or wo (h·wi = h·wo). Reciprocal. The authors designed it to
//! conserve energy for Rd, Rs ≤ 1 (the diffuse term's (1 − Rs) and the
//! max(cos θi, cos θo) of the glossy one); the tests measure the albedo over
//! a sweep. Anisotropic when nu ≠ nv. One-sided.
//!
//! Sampling (the paper's eq. 9): the first uniform picks the glossy lobe with
//! probability lum(Rs)/(lum(Rs) + lum((1−Rs)Rd)); it draws h with
//! φ = atan(√((nu+1)/(nv+1)) tan(πu/2)) (per quadrant) and
//! cos θh = (1−u′)^(1/(nu cos²φ + nv sin²φ + 1)), of density
//! √((nu+1)(nv+1))/(2π)·(n·h)^(nu cos²φ + nv sin²φ), then reflects `wo`:
//! pdf(wi) = p(h)/(4 h·wo). Else a cosine hemisphere sample.
//!
//! Parameters: `diffuse_reflectance` Rd (rgb or texture, 0.5),
//! `specular_reflectance` Rs (the normal-incidence reflectance of the glossy
//! layer; rgb or texture, 0.05), `nu`, `nv` (exponents, 100).
//!
//! Reference: M. Ashikhmin and P. Shirley, "An anisotropic Phong BRDF
//! model", Journal of Graphics Tools 5(2), 25–32, 2000.

use super::lobes::{glossy_probability, reflect_half, DiffuseGlossy};
use super::{Bsdf, Build, Model};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel::schlick_rgb;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::texture::Tex;
use std::f32::consts::{FRAC_PI_2, PI, TAU};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "diffuse reflectance Rd of the substrate"),
    ParamDecl::rgb("specular_reflectance", 0.05, 0.0, 1.0, "normal-incidence reflectance Rs of the glossy layer (Schlick's F0)"),
    ParamDecl::float("nu", 100.0, 0.0, 100000.0, "Phong exponent along the tangent U").ui(1.0, 1000.0),
    ParamDecl::float("nv", 100.0, 0.0, 100000.0, "Phong exponent along the bitangent V").ui(1.0, 1000.0),
];

pub static MODEL: Model = Model {
    name: "ashikhmin_shirley",
    summary: "anisotropic Phong half-vector lobe with Schlick Fresnel over a coupled diffuse term",
    paper: "Ashikhmin & Shirley 2000, JGT 5(2)",
    params: PARAMS,
    anisotropic: true,
    plausible: true,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    Ok(Arc::new(AshikhminShirley {
        diffuse_reflectance: p.tex("diffuse_reflectance")?,
        specular_reflectance: p.tex("specular_reflectance")?,
        nu: p.float("nu")?,
        nv: p.float("nv")?,
    }))
}

#[derive(Debug, Clone)]
pub struct AshikhminShirley {
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
    pub nu: f32,
    pub nv: f32,
}

impl AshikhminShirley {
    fn exponent(&self, h: Vec3) -> f32 {
        let s2 = h.x * h.x + h.y * h.y;
        if s2 <= 1e-12 {
            // At the pole the exponent is immaterial: (n·h)^e = 1.
            return 0.5 * (self.nu + self.nv);
        }
        (self.nu * h.x * h.x + self.nv * h.y * h.y) / s2
    }
    /// Density of h: √((nu+1)(nv+1))/(2π)·(n·h)^e.
    fn pdf_h(&self, h: Vec3) -> f32 {
        if h.z <= 0.0 {
            return 0.0;
        }
        ((self.nu + 1.0) * (self.nv + 1.0)).sqrt() / TAU * h.z.powf(self.exponent(h))
    }
    /// h from the paper's eq. 9, the first uniform spread over four quadrants.
    fn sample_h(&self, u: Vec2) -> Vec3 {
        let q = (u.x * 4.0).floor().min(3.0);
        let t = u.x * 4.0 - q;
        let base = (((self.nu + 1.0) / (self.nv + 1.0)).sqrt() * (FRAC_PI_2 * t).tan()).atan();
        let phi = match q as u32 {
            0 => base,
            1 => PI - base,
            2 => PI + base,
            _ => TAU - base,
        };
        let (sp, cp) = phi.sin_cos();
        let e = self.nu * cp * cp + self.nv * sp * sp;
        let cos_t = (1.0 - u.y).powf(1.0 / (e + 1.0));
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        Vec3::new(sin_t * cp, sin_t * sp, cos_t)
    }
}

impl DiffuseGlossy for AshikhminShirley {
    fn textures(&self) -> (&Tex, &Tex) {
        (&self.diffuse_reflectance, &self.specular_reflectance)
    }
    /// The coupled diffuse term: Rd(1 − Rs) scaled so that energy the
    /// glossy lobe reflects is not reflected twice.
    fn diffuse_f(&self, rd: Rgb, rs: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let pow5 = |x: f32| x * x * x * x * x;
        rd * (Rgb::ONE - rs) * (28.0 / (23.0 * PI) * (1.0 - pow5(1.0 - 0.5 * wi.z)) * (1.0 - pow5(1.0 - 0.5 * wo.z)))
    }
    fn glossy_f(&self, rs: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let h = (wi + wo).normalize_or_zero();
        let hk = wi.dot(h);
        if h.z <= 0.0 || hk <= 0.0 {
            return Rgb::ZERO;
        }
        let norm = ((self.nu + 1.0) * (self.nv + 1.0)).sqrt() / (8.0 * PI);
        schlick_rgb(hk, rs) * (norm * h.z.powf(self.exponent(h)) / (hk * wi.z.max(wo.z)))
    }
    /// The lobes are weighted by what each reflects: Rd(1 − Rs) against Rs.
    fn glossy_probability(&self, rd: Rgb, rs: Rgb, _wo: Vec3) -> f32 {
        glossy_probability(rd * (Rgb::ONE - rs), rs)
    }
    /// p(h), times the Jacobian 1/(4 wo·h) of reflection.
    fn glossy_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        let h = (wi + wo).normalize_or_zero();
        let d = wo.dot(h);
        if d > 0.0 {
            self.pdf_h(h) / (4.0 * d)
        } else {
            0.0
        }
    }
    fn sample_glossy(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        reflect_half(wo, self.sample_h(u))
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::geometry::spherical_direction;

    fn as_(rd: f32, rs: f32, nu: f32, nv: f32) -> AshikhminShirley {
        AshikhminShirley { diffuse_reflectance: Tex::Const(Rgb::splat(rd)), specular_reflectance: Tex::Const(Rgb::splat(rs)), nu, nv }
    }

    #[test]
    fn half_vector_density_is_normalized() {
        // ∫ p(h) dω_h = 1 over the hemisphere, anisotropic exponents included.
        let b = as_(0.0, 1.0, 20.0, 300.0);
        let n = 400;
        let mut acc = 0.0f64;
        for i in 0..n {
            for j in 0..2 * n {
                let mu = (i as f64 + 0.5) / n as f64;
                let phi = (j as f64 + 0.5) / (2 * n) as f64 * std::f64::consts::TAU;
                let s = (1.0 - mu * mu).sqrt();
                let h = Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, mu as f32);
                acc += b.pdf_h(h) as f64 / (n * 2 * n) as f64 * std::f64::consts::TAU;
            }
        }
        assert!((acc - 1.0).abs() < 5e-3, "{acc}");
    }

    #[test]
    fn albedo_bounded_reciprocal_consistent() {
        let b = as_(1.0, 0.3, 10.0, 200.0);
        for t in [0.0f32, 0.7, 1.2, 1.5] {
            let a = albedo(&b, spherical_direction(t, 0.9), 64, 512).x;
            assert!(a <= 1.0 + 2e-3, "{t}: {a}");
        }
        assert_reciprocal(&b, 1e-3);
        assert_sample_consistent(&b);
        assert_pdf_normalized(&b);
    }
}
