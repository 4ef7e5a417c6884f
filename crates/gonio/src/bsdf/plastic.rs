//! # `plastic`: a smooth dielectric coating over a diffuse base
//!
//! A layered material (plastic, glossy paint, varnished wood): a smooth
//! dielectric interface with relative IOR η above an ideal diffuse base of
//! albedo ρ. Light is mirrored at the interface with Fresnel's R(θo) (a delta
//! lobe), or it enters, scatters diffusely, and leaves again after any
//! number of internal reflections at the interface. Summing that geometric
//! series in closed form gives the diffuse lobe
//!
//! f_d(wi, wo) = (1 − R(θi)) (1 − R(θo)) ρ / (π η² (1 − F_dr,int)),
//!
//! with F_dr,int the interface's diffuse reflectance seen from inside
//! (Mitsuba's fit by d'Eon & Irving 2011, `fresnel_diffuse_reflectance(1/η)`).
//! With `nonlinear` the denominator is 1 − ρ F_dr,int: the base absorbs on
//! each internal bounce, so colours deepen (Mitsuba's option; Weidlich &
//! Wilkie 2007 and Kelemen & Szirmay-Kalos 2001 describe such layerings).
//!
//! Sampling (Mitsuba 3's): the specular lobe is chosen with probability
//! proportional to R(θo)·w_s against (1 − R(θo))(1 − w_s), where
//! w_s = mean(specular_reflectance) / (mean(diffuse_reflectance) +
//! mean(specular_reflectance)) is the `specular_sampling_weight`; the
//! diffuse lobe is sampled cosine-weighted.
//!
//! Parameters (Mitsuba 3's `plastic`, same defaults): `diffuse_reflectance`
//! (rgb or texture, 0.5), `specular_reflectance` (rgb or texture, 1.0),
//! `int_ior` (number or name, "polypropylene" = 1.49), `ext_ior` ("air"),
//! or `eta` = int/ext (extension), `nonlinear` (false).
//!
//! References: Weidlich & Wilkie 2007, "Arbitrarily Layered Micro-Facet
//! Surfaces" (GRAPHITE); d'Eon & Irving 2011, "A Quantized-Diffusion Model
//! for Rendering Translucent Materials" (the F_dr fit); Egan & Hilgeman 1973;
//! Mitsuba 3 `plastic.cpp`.

use super::{weighted, Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel;
use crate::geometry::{reflect, Vec2, Vec3};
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
    ParamDecl::boolean("nonlinear", false, "account for the base's absorption on internal bounces (1 − ρ·F_dr instead of 1 − F_dr)"),
];

pub static MODEL: Model = Model {
    name: "plastic",
    summary: "smooth dielectric coating over a diffuse base, with internal scattering (plastic, varnish)",
    paper: "Weidlich & Wilkie 2007, Arbitrarily Layered Micro-Facet Surfaces; Mitsuba 3 plastic",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

/// Mitsuba 3's `fresnel_diffuse_reflectance(η)`: the cosine-weighted average
/// of the dielectric reflectance, by Egan & Hilgeman's fit for η < 1 and
/// d'Eon & Irving's for η ≥ 1.
/// Clamped to [0, 0.9999]: the fits leave [0, 1] only far outside the IORs
/// they were made for (e.g. η = 100), where they would make the BSDF negative.
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    fresnel_diffuse_reflectance_fit(eta).clamp(0.0, 0.9999)
}

fn fresnel_diffuse_reflectance_fit(eta: f32) -> f32 {
    let inv = 1.0 / eta;
    if eta < 1.0 {
        0.0636 * inv + (eta * (eta * -1.4399 + 0.7099) + 0.6681)
    } else {
        // Horner in 1/η: 0.919317 − 3.4793/η + 6.75335/η² − 7.80989/η³ + 4.98554/η⁴ − 1.36881/η⁵.
        let c = [0.919317f32, -3.4793, 6.75335, -7.80989, 4.98554, -1.36881];
        let mut r = c[5];
        for k in (0..5).rev() {
            r = r * inv + c[k];
        }
        r
    }
}

/// Mitsuba's `Texture::mean()` of an RGB texture: the mean of its channels.
pub fn tex_mean(t: &Tex) -> f32 {
    let m = t.mean();
    (m.x + m.y + m.z) / 3.0
}

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let eta = super::dielectric::relative_ior(p)?;
    let diffuse_reflectance = p.tex("diffuse_reflectance")?;
    let specular_reflectance = p.tex("specular_reflectance")?;
    let (d_mean, s_mean) = (tex_mean(&diffuse_reflectance), tex_mean(&specular_reflectance));
    Ok(Arc::new(Plastic {
        eta,
        inv_eta_2: 1.0 / (eta * eta),
        fdr_int: fresnel_diffuse_reflectance(1.0 / eta),
        specular_sampling_weight: s_mean / (d_mean + s_mean),
        nonlinear: p.boolean("nonlinear")?,
        diffuse_reflectance,
        specular_reflectance,
    }))
}

#[derive(Debug, Clone)]
pub struct Plastic {
    pub eta: f32,
    pub inv_eta_2: f32,
    /// Diffuse reflectance of the interface seen from inside.
    pub fdr_int: f32,
    pub specular_sampling_weight: f32,
    pub nonlinear: bool,
    pub diffuse_reflectance: Tex,
    pub specular_reflectance: Tex,
}

impl Plastic {
    /// ρ / (1 − F_dr) or ρ / (1 − ρ F_dr): the base after all internal bounces.
    fn base(&self, uv: Vec2) -> Rgb {
        let r = self.diffuse_reflectance.eval(uv);
        if self.nonlinear {
            r / (Rgb::ONE - r * self.fdr_int)
        } else {
            r / (1.0 - self.fdr_int)
        }
    }

    /// Probability of choosing the specular lobe, given R(θo), in Mitsuba's
    /// order of operations (it matters where one lobe is rare). Where both
    /// lobes carry nothing (R = 1 and a black coating) the diffuse one is chosen.
    fn prob_specular(&self, f_o: f32) -> f32 {
        let ps = f_o * self.specular_sampling_weight;
        let pd = (1.0 - f_o) * (1.0 - self.specular_sampling_weight);
        if ps + pd > 0.0 {
            ps / (ps + pd)
        } else {
            0.0
        }
    }

    fn prob_diffuse(&self, f_o: f32) -> f32 {
        1.0 - self.prob_specular(f_o)
    }
}

impl Bsdf for Plastic {
    fn flags(&self) -> Lobe {
        Lobe::DELTA_REFLECTION | Lobe::DIFFUSE_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return Rgb::ZERO;
        }
        let f_o = fresnel::dielectric(wo.z, self.eta).0;
        let f_i = fresnel::dielectric(wi.z, self.eta).0;
        self.base(ctx.uv) * (FRAC_1_PI * self.inv_eta_2 * (1.0 - f_o) * (1.0 - f_i))
    }

    fn pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return 0.0;
        }
        let f_o = fresnel::dielectric(wo.z, self.eta).0;
        square_to_cosine_hemisphere_pdf(wi) * self.prob_diffuse(f_o)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if !(wo.z > 0.0) {
            return None;
        }
        let f_o = fresnel::dielectric(wo.z, self.eta).0;
        let prob_specular = self.prob_specular(f_o);
        let prob_diffuse = 1.0 - prob_specular;
        if u.x < prob_specular {
            let weight = self.specular_reflectance.eval(ctx.uv) * (f_o / prob_specular);
            return Some(Sample { wi: reflect(wo), weight, pdf: prob_specular, lobe: Lobe::DELTA_REFLECTION, eta: 1.0 });
        }
        let wi = square_to_cosine_hemisphere(Vec2::new(u.y, u.z));
        let pdf = prob_diffuse * square_to_cosine_hemisphere_pdf(wi);
        let f = self.eval(ctx, wi, wo);
        weighted(wi, f, pdf, Lobe::DIFFUSE_REFLECTION, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        !(self.diffuse_reflectance.is_const() && self.specular_reflectance.is_const())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fdr_fits_agree_with_quadrature() {
        // The fits are within ~1 % of the exact hemispherical average for common IORs.
        for eta in [1.2f32, 1.49, 1.8] {
            let exact = fresnel::dielectric_diffuse_reflectance(eta);
            let fit = fresnel_diffuse_reflectance(eta);
            assert!((exact - fit).abs() < 0.01 * exact.max(0.05), "η={eta}: {exact} vs {fit}");
        }
        let exact = fresnel::dielectric_diffuse_reflectance(1.0 / 1.49);
        let fit = fresnel_diffuse_reflectance(1.0 / 1.49);
        assert!((exact - fit).abs() < 0.01, "inside: {exact} vs {fit}");
    }
}
