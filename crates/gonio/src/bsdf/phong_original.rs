//! # `phong_original`: Phong's 1975 shading formula read as a BRDF
//!
//! Phong's formula L = kd·cos θi + ks·cosⁿα (per unit incident irradiance at
//! normal incidence) is, as a BRDF, f(wi, wo) = kd + ks·cosⁿα / cos θi, with
//! α the angle between `wi` and the mirror direction of `wo`. It is kept on
//! purpose as the lecture's example of a model that is **not physically
//! plausible**: the 1/cos θi factor makes it non-reciprocal
//! (f(wi, wo) ≠ f(wo, wi)), and the power it reflects for light arriving
//! from wi, ∫ f(wi, wo) cos θo dωo, grows as 1/cos θi toward grazing
//! incidence (and the lobe is not normalized), so it does not conserve
//! energy. Flagged `plausible: false`.
//!
//! Units: the lecture's kd is a BRDF value; here kd = ρd/π with ρd =
//! `diffuse_reflectance`, so that ρd means the same albedo as in `phong` and
//! `diffuse`. ks = `specular_reflectance` is used as given (sr⁻¹), as in the
//! shading formula. One-sided.
//!
//! Sampling: as `phong` (cosⁿ lobe about the mirror direction or cosine
//! hemisphere, chosen by lum(ks) against lum(ρd)); the weight carries the
//! 1/cos θi factor.
//!
//! Parameters: `diffuse_reflectance` ρd (rgb or texture, 0.5),
//! `specular_reflectance` ks (rgb or texture, 0.2), `exponent` n (30).
//!
//! Reference: B. T. Phong, "Illumination for computer generated pictures",
//! Communications of the ACM 18(6), 311–317, 1975.

use super::lobes::{cosine_power_about_pdf, mirror, sample_cosine_power_about, DiffuseGlossy};
use super::{Bsdf, Build, Model};
#[cfg(test)]
use super::Context;
use crate::color::Rgb;
use crate::error::Result;
use crate::geometry::{Vec2, Vec3};
use crate::params::{ParamDecl, Params};
use crate::texture::Tex;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "diffuse albedo ρd; the lecture's kd = ρd/π"),
    ParamDecl::rgb("specular_reflectance", 0.2, 0.0, 10.0, "the shading formula's ks (sr⁻¹), used as given").ui(0.0, 1.0),
    ParamDecl::float("exponent", 30.0, 0.0, 100000.0, "Phong exponent n").ui(1.0, 500.0),
];

pub static MODEL: Model = Model {
    name: "phong_original",
    summary: "Phong 1975 as a BRDF, kd + ks cosⁿα / cos θi: neither reciprocal nor energy conserving",
    paper: "Phong 1975, CACM 18(6)",
    params: PARAMS,
    anisotropic: false,
    plausible: false,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    Ok(Arc::new(PhongOriginal {
        diffuse_reflectance: p.tex("diffuse_reflectance")?,
        specular_reflectance: p.tex("specular_reflectance")?,
        exponent: p.float("exponent")?,
    }))
}

#[derive(Debug, Clone)]
pub struct PhongOriginal {
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
    pub exponent: f32,
}

impl DiffuseGlossy for PhongOriginal {
    fn textures(&self) -> (&Tex, &Tex) {
        (&self.diffuse_reflectance, &self.specular_reflectance)
    }
    /// ks·cosⁿα / cos θi: the 1/cos θi that breaks reciprocity.
    fn glossy_f(&self, ks: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let c = mirror(wo).dot(wi);
        if c > 0.0 {
            ks * (c.powf(self.exponent) / wi.z)
        } else {
            Rgb::ZERO
        }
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

    #[test]
    fn not_reciprocal_and_albedo_grows_at_grazing() {
        let b = PhongOriginal { diffuse_reflectance: Tex::Const(Rgb::ZERO), specular_reflectance: Tex::Const(Rgb::splat(0.2)), exponent: 10.0 };
        let ctx = Context::default();
        let (wi, wo) = (spherical_direction(1.3, 0.0), spherical_direction(0.3, std::f32::consts::PI));
        let (a, c) = (b.eval(&ctx, wi, wo).x, b.eval(&ctx, wo, wi).x);
        assert!((a / c - 1.0).abs() > 0.5, "{a} {c}");
        // Light from wi: reflected power ∝ 1/cos θi, > 1 near grazing.
        let a0 = reflected_from(&b, Vec3::Z, 32, 256).x;
        let a1 = reflected_from(&b, spherical_direction(1.5, 0.0), 64, 256).x;
        let a2 = reflected_from(&b, spherical_direction(1.565, 0.0), 64, 256).x;
        assert!((a0 - 0.2 * std::f32::consts::TAU / 12.0).abs() < 2e-3, "{a0}");
        assert!(a2 > 1.0 && a2 > 5.0 * a1 && a1 > a0, "{a0} {a1} {a2}");
        assert_sample_consistent(&b);
    }
}
