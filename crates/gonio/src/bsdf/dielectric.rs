//! # `dielectric`: ideal refraction at a smooth interface (glass, water)
//!
//! A smooth boundary between two dielectrics with IORs `ext_ior` (outside,
//! the side of +N) and `int_ior` (inside). Light is either reflected into the
//! mirror direction or refracted by Snell's law (η_i sin θi = η_t sin θt),
//! with probabilities given by the unpolarized Fresnel reflectance R and
//! T = 1 − R; beyond the critical angle arcsin(η_t/η_i) all light is
//! reflected (total internal reflection). Both lobes are delta. In radiance
//! mode refracted radiance is scaled by (η_i/η_t)² ("radiance scales by
//! η²" as the solid angle is compressed; Veach 1997 §5.2).
//!
//! Sampling chooses reflection when `u.x ≤ R`, so `weight` is the tint alone
//! (times the η² factor for transmission) and `pdf` is R or T: exactly
//! Mitsuba 3's `dielectric`.
//!
//! Parameters: `int_ior` (number or name, "bk7" = 1.5046), `ext_ior`
//! ("air" = 1.000277), or `eta` = int_ior/ext_ior directly (an extension);
//! `specular_reflectance`, `specular_transmittance` (rgb or texture, 1.0).
//!
//! Reference: Hecht, *Optics* §4.6; pbrt-v4 §9.3–9.5; Mitsuba 3 `dielectric.cpp`.

use super::{Bsdf, Build, Context, Lobe, Model, Sample, TransportMode};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::fresnel;
use crate::geometry::{reflect, Vec3};
use crate::params::{ParamDecl, Params};
use crate::texture::Tex;
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::ior("int_ior", "bk7", "interior index of refraction (number or name, e.g. 'water', 'diamond')"),
    ParamDecl::ior("ext_ior", "air", "exterior index of refraction (number or name)"),
    ParamDecl::float("eta", 1.5, 1e-3, 100.0, "relative IOR int_ior/ext_ior (instead of int_ior and ext_ior)").optional().ui(1.0, 3.0),
    ParamDecl::rgb("specular_reflectance", 1.0, 0.0, 1.0, "tint of the reflection (not physical)"),
    ParamDecl::rgb("specular_transmittance", 1.0, 0.0, 1.0, "tint of the transmission (not physical)"),
];

pub static MODEL: Model = Model {
    name: "dielectric",
    summary: "ideal refraction and reflection at a smooth dielectric interface (Snell, Fresnel)",
    paper: "Hecht, Optics §4.6; pbrt-v4 §9.3",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

/// The relative IOR of a dielectric interface from `eta` or `int_ior`/`ext_ior`.
pub fn relative_ior(p: &Params) -> Result<f32> {
    if let Some(eta) = p.opt_float("eta")? {
        if p.has("int_ior") || p.has("ext_ior") {
            return Err(Error::value(p.model, "eta", "give either 'eta' or 'int_ior'/'ext_ior', not both"));
        }
        return Ok(eta);
    }
    Ok(p.float("int_ior")? / p.float("ext_ior")?)
}

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    Ok(Arc::new(Dielectric {
        eta: relative_ior(p)?,
        specular_reflectance: p.tex("specular_reflectance")?,
        specular_transmittance: p.tex("specular_transmittance")?,
    }))
}

#[derive(Debug, Clone)]
pub struct Dielectric {
    pub eta: f32,
    pub specular_reflectance: Tex,
    pub specular_transmittance: Tex,
}

impl Bsdf for Dielectric {
    fn flags(&self) -> Lobe {
        Lobe::DELTA_REFLECTION | Lobe::DELTA_TRANSMISSION
    }
    fn eval(&self, _: &Context, _: Vec3, _: Vec3) -> Rgb {
        Rgb::ZERO
    }
    fn pdf(&self, _: &Context, _: Vec3, _: Vec3) -> f32 {
        0.0
    }
    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        let (r, cos_t, eta_it, eta_ti) = fresnel::dielectric(wo.z, self.eta);
        // Strict: with r = 0 (index-matched) u.x = 0 must not pick a zero-probability lobe.
        if u.x < r {
            let w = self.specular_reflectance.eval(ctx.uv);
            Some(Sample { wi: reflect(wo), weight: w, pdf: r, lobe: Lobe::DELTA_REFLECTION, eta: 1.0 })
        } else {
            // Normalized: for extreme η, 1 − cos² loses the tiny sin² that x, y keep.
            let wi = Vec3::new(-eta_ti * wo.x, -eta_ti * wo.y, cos_t).normalize();
            let mut w = self.specular_transmittance.eval(ctx.uv);
            if ctx.mode == TransportMode::Radiance {
                w *= eta_ti * eta_ti;
            }
            Some(Sample { wi, weight: w, pdf: 1.0 - r, lobe: Lobe::DELTA_TRANSMISSION, eta: eta_it })
        }
    }
    fn is_spatially_varying(&self) -> bool {
        !(self.specular_reflectance.is_const() && self.specular_transmittance.is_const())
    }
}
