//! # `cook_torrance`: the Cook-Torrance model as the lecture writes it
//!
//!   f(wi, wo) = ρd/π + ks · F(wi·h) · G · D(h) / (4 cos θi cos θo)
//!
//! with h the half vector, D the Beckmann distribution of RMS slope m =
//! `alpha`, D(h) = exp(−tan²θh/m²)/(π m² cos⁴θh) (normalized: ∫ D cos θh dω = 1),
//! and the V-cavity masking-shadowing term of Torrance & Sparrow (1967):
//!
//!   G = min(1, 2(n·h)(n·wo)/(wo·h), 2(n·h)(n·wi)/(wo·h)).
//!
//! F is the exact unpolarized Fresnel reflectance: of a dielectric with
//! relative IOR `int_ior`/`ext_ior` (the default, a plastic), or of a
//! conductor when `material` or `eta`/`k` are given (then `material` =
//! "none" is a perfect mirror, F = 1). The 1982 paper writes the
//! denominator as π cos θi cos θo with Beckmann's D lacking the 1/π; the two
//! forms are the same function. Reciprocal. The V-cavity model with a
//! normalized D reflects at most F·ks, so the model conserves energy when
//! ρd + ks ≤ 1 (the defaults); the diffuse term is not reduced by the
//! Fresnel reflection (as in the lecture). Isotropic. One-sided.
//!
//! Sampling: the first uniform picks the glossy lobe with probability
//! lum(ks·F(wo·n))/(lum(ρd) + lum(ks·F(wo·n))); it draws h from D(h) cos θh
//! (Beckmann, `microfacet::Microfacet` without visible normals: the
//! V-cavity G is not Smith's) and reflects `wo`, pdf(wi) = D cos θh/(4 wo·h);
//! else a cosine hemisphere sample.
//!
//! Parameters: `diffuse_reflectance` ρd (rgb or texture, 0.5),
//! `specular_reflectance` ks (rgb or texture, 0.5), `alpha` m (0.2),
//! `int_ior` ("polypropylene" = 1.49), `ext_ior` ("air"), or `material` /
//! `eta`, `k` for a metal.
//!
//! Reference: R. L. Cook and K. E. Torrance, "A reflectance model for
//! computer graphics", ACM Transactions on Graphics 1(1), 7–24, 1982;
//! K. E. Torrance and E. M. Sparrow, "Theory for off-specular reflection
//! from roughened surfaces", JOSA 57(9), 1967.

use super::conductor::METAL_NAMES;
use super::lobes::{glossy_probability, reflect_half, DiffuseGlossy};
use super::{Bsdf, Build, Model};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::fresnel;
use crate::real::Real;
use crate::geometry::{Vec2, Vec3};
use crate::materials;
use crate::microfacet::{Distribution, Microfacet};
use crate::params::{ParamDecl, Params};
use crate::texture::Tex;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::rgb("diffuse_reflectance", 0.5, 0.0, 1.0, "diffuse albedo ρd"),
    ParamDecl::rgb("specular_reflectance", 0.5, 0.0, 1.0, "weight ks of the microfacet term"),
    ParamDecl::float("alpha", 0.2, 1e-3, 2.0, "RMS slope m of the Beckmann distribution").ui(0.01, 0.7),
    ParamDecl::ior("int_ior", "polypropylene", "interior IOR of a dielectric (number or name)"),
    ParamDecl::ior("ext_ior", "air", "exterior IOR (number or name)"),
    ParamDecl::choice("material", METAL_NAMES, "none", "a named metal: conductor Fresnel instead of the dielectric one ('none' = F = 1)").optional(),
    ParamDecl::rgb("eta", 0.0, 0.0, 100.0, "real part η of a conductor's complex IOR (instead of material)").optional().no_texture().ui(0.0, 5.0),
    ParamDecl::rgb("k", 1.0, 0.0, 100.0, "imaginary part k of a conductor's complex IOR").optional().no_texture().ui(0.0, 10.0),
];

pub static MODEL: Model = Model {
    name: "cook_torrance",
    summary: "Cook-Torrance: ρd/π + ks·F·G·D/(4 cos θi cos θo), Beckmann D, V-cavity G",
    paper: "Cook & Torrance 1982, ACM TOG 1(1); Torrance & Sparrow 1967",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

/// Which Fresnel term the glossy lobe uses.
#[derive(Debug, Clone, Copy)]
pub enum CtFresnel {
    /// Relative IOR int_ior / ext_ior.
    Dielectric(f32),
    /// Complex IOR η + i k (per channel).
    Conductor(Rgb, Rgb),
}

impl CtFresnel {
    fn eval(&self, cos: f32) -> Rgb {
        match *self {
            CtFresnel::Dielectric(eta) => Rgb::splat(fresnel::dielectric(cos, eta).0),
            CtFresnel::Conductor(eta, k) => fresnel::conductor_rgb(cos, eta, k).into(),
        }
    }
}

/// The Fresnel term of [`glossy_real`]: a dielectric's relative IOR, or a conductor's η, k per channel.
#[derive(Debug, Clone, Copy)]
pub enum FresnelReal<R> {
    Dielectric(R),
    Conductor([R; 3], [R; 3]),
}

/// The glossy term ks·F(wi·h)·G·D(h)/(4 cos θi cos θo) for wi, wo above the
/// surface, over any [`Real`] (the f32 path of `eval` and, with dual numbers,
/// its derivatives in ks, α and the Fresnel parameters).
#[inline(always)]
pub fn glossy_real<R: Real>(ks: [R; 3], alpha: R, fresnel: FresnelReal<R>, wi: Vec3, wo: Vec3) -> [R; 3] {
    let h = (wi + wo).normalize_or_zero();
    let g = v_cavity_g(wi, wo, h);
    if h.z <= 0.0 || g <= 0.0 {
        return [R::c(0.0); 3];
    }
    // Beckmann D(h) = exp(−tan²θh/α²)/(π α² cos⁴θh), 0 where it underflows (as Microfacet::d).
    let (c2, t2) = (h.z * h.z, (h.x * h.x + h.y * h.y) / (h.z * h.z));
    let a2 = alpha * alpha;
    let d = (-(R::c(t2) / a2)).exp() / (a2 * (std::f32::consts::PI * c2 * c2));
    let d = R::select(d.value() * h.z > 1e-20, d, R::c(0.0));
    let s = d * (g / (4.0 * wi.z * wo.z));
    let c = wi.dot(h);
    let f = match fresnel {
        FresnelReal::Dielectric(eta) => [fresnel::dielectric(R::c(c), eta).0; 3],
        FresnelReal::Conductor(eta, k) => [0, 1, 2].map(|j| fresnel::conductor(R::c(c), eta[j], k[j])),
    };
    [0, 1, 2].map(|j| ks[j] * f[j] * s)
}

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let conductor = p.has("material") || p.has("eta") || p.has("k");
    let fresnel = if conductor {
        if p.has("int_ior") || p.has("ext_ior") {
            return Err(Error::value(p.model, "int_ior", "give either a dielectric ('int_ior'/'ext_ior') or a conductor ('material' or 'eta'/'k'), not both"));
        }
        let material = p.opt_string("material").unwrap_or_else(|| "none".into());
        if material != "none" && (p.has("eta") || p.has("k")) {
            return Err(Error::value(p.model, "material", "give either 'material' or 'eta' and 'k', not both"));
        }
        if material == "none" {
            CtFresnel::Conductor(p.opt_rgb("eta")?.unwrap_or(Rgb::ZERO), p.opt_rgb("k")?.unwrap_or(Rgb::ONE))
        } else {
            let m = materials::metal(&material).expect("declared metal names are in the table");
            CtFresnel::Conductor(m.eta_rgb(), m.k_rgb())
        }
    } else {
        CtFresnel::Dielectric(p.float("int_ior")? / p.float("ext_ior")?)
    };
    Ok(Arc::new(CookTorrance {
        diffuse_reflectance: p.tex("diffuse_reflectance")?,
        specular_reflectance: p.tex("specular_reflectance")?,
        distribution: Microfacet::isotropic(Distribution::Beckmann, p.float("alpha")?, false),
        fresnel,
    }))
}

#[derive(Debug, Clone)]
pub struct CookTorrance {
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
    pub distribution: Microfacet,
    pub fresnel: CtFresnel,
}

/// The V-cavity masking-shadowing term (Torrance & Sparrow 1967).
#[inline]
pub fn v_cavity_g(wi: Vec3, wo: Vec3, h: Vec3) -> f32 {
    let d = wo.dot(h);
    if d <= 0.0 {
        return 0.0;
    }
    (2.0 * h.z * wo.z / d).min(2.0 * h.z * wi.z / d).min(1.0)
}

impl DiffuseGlossy for CookTorrance {
    fn textures(&self) -> (&Tex, &Tex) {
        (&self.diffuse_reflectance, &self.specular_reflectance)
    }
    fn glossy_f(&self, ks: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        let fresnel = match self.fresnel {
            CtFresnel::Dielectric(eta) => FresnelReal::Dielectric(eta),
            CtFresnel::Conductor(eta, k) => FresnelReal::Conductor(eta.to_array(), k.to_array()),
        };
        Rgb::from_array(glossy_real(ks.to_array(), self.distribution.alpha_u, fresnel, wi, wo))
    }
    /// The glossy lobe is weighted by ks·F at the viewing angle.
    fn glossy_probability(&self, kd: Rgb, ks: Rgb, wo: Vec3) -> f32 {
        glossy_probability(kd, ks * self.fresnel.eval(wo.z))
    }
    /// The distribution's density of h, times the Jacobian 1/(4 wo·h) of reflection.
    fn glossy_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        let h = (wi + wo).normalize_or_zero();
        let d = wo.dot(h);
        if h.z > 0.0 && d > 0.0 {
            self.distribution.pdf(wo, h) / (4.0 * d)
        } else {
            0.0
        }
    }
    fn sample_glossy(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        reflect_half(wo, self.distribution.sample(wo, u.x, u.y).0.into())
    }
}

#[cfg(test)]
mod tests {
    use crate::test_support::*;
    use super::*;
    use crate::geometry::spherical_direction;

    fn ct(kd: f32, alpha: f32, fresnel: CtFresnel) -> CookTorrance {
        CookTorrance {
            diffuse_reflectance: Tex::Const(Rgb::splat(kd)),
            specular_reflectance: Tex::Const(Rgb::splat(1.0 - kd)),
            distribution: Microfacet::isotropic(Distribution::Beckmann, alpha, false),
            fresnel,
        }
    }

    #[test]
    fn mirror_fresnel_albedo_is_at_most_one() {
        // F = 1, ks = 1: the V-cavity model's albedo is ≤ 1 (and close to 1 near the normal).
        for alpha in [0.05, 0.2, 0.5, 1.0] {
            let b = ct(0.0, alpha, CtFresnel::Conductor(Rgb::ZERO, Rgb::ONE));
            for t in [0.0f32, 0.6, 1.1, 1.5] {
                let a = albedo(&b, spherical_direction(t, 0.0), 64, 512).x;
                assert!(a <= 1.0 + 2e-3, "α {alpha}, θo {t}: {a}");
                if t == 0.0 && alpha <= 0.2 {
                    assert!(a > 0.95, "α {alpha}: {a}");
                }
            }
        }
    }

    #[test]
    fn reciprocal_and_consistent() {
        let b = ct(0.3, 0.3, CtFresnel::Dielectric(1.5));
        assert_reciprocal(&b, 1e-4);
        assert_sample_consistent(&b);
        assert_pdf_normalized(&b);
    }
}
