//! # `conductor`: the ideal mirror (smooth metal)
//!
//! A perfectly smooth metal surface: light is reflected only into the mirror
//! direction ωr = (−x, −y, z), with the exact Fresnel reflectance of a
//! conductor with complex index of refraction η + i k (Born & Wolf,
//! *Principles of Optics*, §14.2). A delta lobe: `eval` and `pdf` are 0,
//! `sample` returns the mirror direction with weight
//! `specular_reflectance · F(cos θ)` and discrete pdf 1.
//!
//! Parameters (Mitsuba 3's `conductor`): `material` (a named metal of
//! `materials::METALS`, or `none`: η = 0, k = 1, a 100 % reflecting mirror;
//! the default), or `eta` and `k` (rgb) directly; `specular_reflectance`
//! (rgb or texture, 1.0, a tint that is not physical but useful).
//!
//! Reference: pbrt-v4 §9.3; Mitsuba 3 `src/bsdfs/conductor.cpp`.

use super::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::fresnel::conductor_rgb;
use crate::geometry::{reflect, Vec3};
use crate::materials;
use crate::params::{ParamDecl, Params};
use crate::texture::Tex;
use std::sync::Arc;

pub const METAL_NAMES: &[&str] = &["none", "Au", "Ag", "Cu", "Al", "Cr"];

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::choice("material", METAL_NAMES, "none", "named metal (complex IOR from materials::METALS); 'none' = perfect mirror"),
    ParamDecl::rgb("eta", 0.0, 0.0, 100.0, "real part η of the complex IOR (instead of material)").optional().no_texture().ui(0.0, 5.0),
    ParamDecl::rgb("k", 1.0, 0.0, 100.0, "imaginary part k (absorption) of the complex IOR").optional().no_texture().ui(0.0, 10.0),
    ParamDecl::rgb("specular_reflectance", 1.0, 0.0, 1.0, "tint of the reflection (not physical)"),
];

pub static MODEL: Model = Model {
    name: "conductor",
    summary: "ideal mirror: smooth metal with exact complex Fresnel",
    paper: "Born & Wolf, Principles of Optics §14.2; pbrt-v4 §9.3",
    params: PARAMS,
    anisotropic: false,
    plausible: true,
    mitsuba: true,
    nested: 0,
    build: Build::Leaf(build),
};

/// Resolve (η, k) from `material` or explicit `eta`/`k`, as Mitsuba 3 does.
pub fn complex_ior(p: &Params) -> Result<(Rgb, Rgb)> {
    let material = p.string("material")?;
    if p.has("eta") || p.has("k") || material == "none" {
        if material != "none" && p.has("material") {
            return Err(Error::value(p.model, "material", "give either 'material' or 'eta' and 'k', not both"));
        }
        Ok((p.opt_rgb("eta")?.unwrap_or(Rgb::ZERO), p.opt_rgb("k")?.unwrap_or(Rgb::ONE)))
    } else {
        let m = materials::metal(&material).expect("declared metal names are in the table");
        Ok((m.eta_rgb(), m.k_rgb()))
    }
}

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let (eta, k) = complex_ior(p)?;
    Ok(Arc::new(Conductor { eta, k, specular_reflectance: p.tex("specular_reflectance")? }))
}

#[derive(Debug, Clone)]
pub struct Conductor {
    pub eta: Rgb,
    pub k: Rgb,
    pub specular_reflectance: Tex,
}

impl Bsdf for Conductor {
    fn flags(&self) -> Lobe {
        Lobe::DELTA_REFLECTION
    }
    fn eval(&self, _: &Context, _: Vec3, _: Vec3) -> Rgb {
        Rgb::ZERO
    }
    fn pdf(&self, _: &Context, _: Vec3, _: Vec3) -> f32 {
        0.0
    }
    fn sample(&self, ctx: &Context, wo: Vec3, _u: Vec3) -> Option<Sample> {
        if wo.z <= 0.0 {
            return None;
        }
        let f = Rgb::from(conductor_rgb(wo.z, self.eta, self.k)) * self.specular_reflectance.eval(ctx.uv);
        Some(Sample { wi: reflect(wo), weight: f, pdf: 1.0, lobe: Lobe::DELTA_REFLECTION, eta: 1.0 })
    }
    fn is_spatially_varying(&self) -> bool {
        !self.specular_reflectance.is_const()
    }
}
