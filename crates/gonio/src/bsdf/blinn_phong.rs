//! # `blinn_phong`: the normalized Blinn-Phong model
//!
//! f(wi, wo) = ρd/π + ρs·cₙ·cosⁿθh, with θh the angle between the normal and
//! the half vector h = (wi + wo)/|wi + wo| (Blinn 1977). Reciprocal by
//! construction. The normalization cₙ makes the glossy lobe's directional
//! albedo at normal incidence exactly ρs:
//!
//!   cₙ = (n+2)(n+4) / (8π·(n + 2^(−n/2))),
//!
//! the closed form of 1/∫ cosⁿ(θ/2) cos θ dω (with θh = θi/2 at normal
//! incidence). The often quoted (n+8)/(8π) (Akenine-Möller et al.,
//! *Real-Time Rendering*) is an approximation of it that is a few percent
//! too large for moderate n (the lobe then reflects more than ρs), so it is
//! not used here. At other incidences the half-vector lobe spreads and is cut
//! by the horizon, so the albedo stays ≤ ρd + ρs (measured by the tests): the
//! model is energy conserving when ρd + ρs ≤ 1. One-sided.
//!
//! Sampling: the first uniform picks the glossy lobe with probability
//! lum(ρs)/(lum(ρd)+lum(ρs)); it draws h from (n+1)/(2π)·cosⁿθh and reflects
//! `wo` about it, pdf(wi) = p(h)/(4 wo·h); else a cosine hemisphere sample.
//!
//! Parameters: `diffuse_reflectance` ρd (rgb or texture, 0.5),
//! `specular_reflectance` ρs (rgb or texture, 0.2), `exponent` n (30).
//!
//! Reference: J. F. Blinn, "Models of light reflection for computer
//! synthesized pictures", SIGGRAPH 1977; normalization as in F. Giesen,
//! "The normalization factor for Blinn-Phong" (2009), derived exactly here.

use super::lobes::{reflect_half, DiffuseGlossy};
use super::{Bsdf, Build, Model};
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::sampling::{square_to_cosine_power, square_to_cosine_power_pdf};
use crate::texture::Tex;
#[cfg(test)]
use std::f32::consts::FRAC_1_PI;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "diffuse albedo ρd"),
    ParamDecl::rgb("specular_reflectance", 0.2, 0.0, 1.0, "albedo ρs of the glossy lobe at normal incidence"),
    ParamDecl::float("exponent", 30.0, 0.0, 100000.0, "Blinn-Phong exponent n of cosⁿθh").ui(1.0, 1000.0),
];

pub static MODEL: Model = Model {
    name: "blinn_phong",
    summary: "normalized Blinn-Phong, ρd/π + ρs·cₙ·cosⁿθh (half-vector lobe)",
    paper: "Blinn 1977, SIGGRAPH; exact normalization (Giesen 2009)",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let n = p.float("exponent")?;
    Ok(Arc::new(BlinnPhong {
        diffuse_reflectance: p.tex("diffuse_reflectance")?,
        specular_reflectance: p.tex("specular_reflectance")?,
        exponent: n,
        norm: normalization(n),
    }))
}

/// cₙ = (n+2)(n+4) / (8π(n + 2^(−n/2))), in f64 for large n.
pub fn normalization(n: f32) -> f32 {
    let n = n as f64;
    ((n + 2.0) * (n + 4.0) / (8.0 * std::f64::consts::PI * (n + (-0.5 * n).exp2()))) as f32
}

#[derive(Debug, Clone)]
pub struct BlinnPhong {
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
    pub exponent: f32,
    norm: f32,
}

impl DiffuseGlossy for BlinnPhong {
    fn textures(&self) -> (&Tex, &Tex) {
        (&self.diffuse_reflectance, &self.specular_reflectance)
    }
    fn glossy_f(&self, ks: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let h = (wi + wo).normalize_or_zero();
        if h.z > 0.0 {
            ks * (self.norm * h.z.powf(self.exponent))
        } else {
            Rgb::ZERO
        }
    }
    /// cosⁿ density of h, times the Jacobian 1/(4 wo·h) of reflection.
    fn glossy_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        let h = (wi + wo).normalize_or_zero();
        let d = wo.dot(h);
        if h.z > 0.0 && d > 0.0 {
            square_to_cosine_power_pdf(h, self.exponent) / (4.0 * d)
        } else {
            0.0
        }
    }
    fn sample_glossy(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        reflect_half(wo, square_to_cosine_power(u, self.exponent))
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::geometry::spherical_direction;
    use std::f32::consts::PI;

    fn bp(kd: f32, ks: f32, n: f32) -> BlinnPhong {
        BlinnPhong { diffuse_reflectance: Tex::Const(Rgb::splat(kd)), specular_reflectance: Tex::Const(Rgb::splat(ks)), exponent: n, norm: normalization(n) }
    }

    #[test]
    fn normalization_is_exact_at_normal_incidence() {
        assert!((normalization(0.0) - FRAC_1_PI).abs() < 1e-7);
        for n in [1.0, 7.0, 40.0, 200.0] {
            let a = albedo(&bp(0.0, 1.0, n), Vec3::Z, 64, 256).x;
            assert!((a - 1.0).abs() < 2e-3, "n = {n}: {a}");
            // The Real-Time Rendering factor overshoots.
            assert!((n + 8.0) / (8.0 * PI) > normalization(n));
        }
    }

    #[test]
    fn albedo_bounded_reciprocal_consistent() {
        let b = bp(0.3, 0.7, 20.0);
        for t in [0.3f32, 0.8, 1.2, 1.5] {
            let a = albedo(&b, spherical_direction(t, 0.4), 32, 256).x;
            assert!(a <= 1.0 + 1e-3, "{t}: {a}");
        }
        assert_reciprocal(&b, 1e-4);
        assert_sample_consistent(&b);
        assert_pdf_normalized(&b);
    }
}
