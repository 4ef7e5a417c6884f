//! # `subsurface`: a translucent material: the dipole BSSRDF under a smooth dielectric boundary
//!
//! At the boundary light is reflected specularly with the dielectric
//! Fresnel reflectance R(θ) of `eta`; the rest (probability 1 − R, weight 1)
//! enters the medium, drawn as a delta transmission lobe. That lobe is not
//! a BSDF's business: the renderer (`render::subsurface`) carries the light
//! to an exit point found by probe rays against the same shape (pbrt-v3
//! §15.4, King et al. 2013, "BSSRDF Importance Sampling"), weights it by
//! the dipole profile R_d(r) (Jensen et al. 2001) over the exit point's
//! density, and leaves it through the boundary with Jensen's exit lobe
//! F_t(θo)/π. The whole is Jensen's S_d = F_t(θi) R_d(r) F_t(θo)/π.
//!
//! Parameters: `material` (a preset of Jensen et al. 2001: apple, chicken,
//! cream, ketchup, marble, potato, skimmilk, skin1, skin2, wholemilk;
//! default skin1), or `sigma_a` and `sigma_s` (σa and σs′ in mm⁻¹), or
//! `reflectance` and `mfp` (total diffuse reflectance and diffuse mean free
//! path in mm, Jensen & Buhler 2002); `eta` (1.3); `scale` (mm per scene
//! unit, 1).
//!
//! Outside a renderer this BSDF is only the boundary: `eval` and `pdf` are
//! 0 (both lobes are delta), and the transmitted weight is the light that
//! enters the medium, not light that leaves.

use super::{Bsdf, Context, Lobe, Model, Sample};
use crate::bssrdf::Dipole;
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel;
use crate::geometry::{reflect, Vec3};
use crate::params::{ParamDecl, Params};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::string("material", "skin1", "a measured medium of Jensen et al. 2001 (apple, chicken, cream, ketchup, marble, potato, skimmilk, skin1, skin2, wholemilk)"),
    ParamDecl::rgb("sigma_a", 0.0, 0.0, 1e4, "absorption coefficient σa (mm⁻¹), with sigma_s instead of material").optional().no_texture(),
    ParamDecl::rgb("sigma_s", 0.0, 0.0, 1e4, "reduced scattering coefficient σs′ (mm⁻¹), with sigma_a").optional().no_texture(),
    ParamDecl::rgb("reflectance", 0.5, 0.0, 0.999, "total diffuse reflectance (the colour), with mfp: the artist's way in").optional().no_texture(),
    ParamDecl::rgb("mfp", 1.0, 1e-6, 1e6, "diffuse mean free path ℓd = 1/σtr (mm), with reflectance").optional().no_texture(),
    ParamDecl::float("eta", 1.3, 1.0, 3.0, "relative IOR of the boundary (the F_dr fit holds for 1–3)"),
    ParamDecl::float("scale", 1.0, 1e-9, 1e9, "millimetres per scene unit"),
];

pub static MODEL: Model = Model {
    name: "subsurface",
    summary: "translucent medium: dipole diffusion BSSRDF under a smooth dielectric boundary (needs the renderer)",
    paper: "Jensen, Marschner, Levoy & Hanrahan 2001; Jensen & Buhler 2002; King et al. 2013",
    params: PARAMS,
    anisotropic: false,
    plausible: false,
    mitsuba: false,
    nested: 0,
    build,
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let eta = p.float("eta")?;
    let dipole = match (p.opt_rgb("sigma_a")?, p.opt_rgb("sigma_s")?, p.opt_rgb("reflectance")?, p.opt_rgb("mfp")?) {
        (Some(sa), Some(ss), None, None) => Dipole::new(sa, ss, eta)?,
        (None, None, Some(rd), Some(mfp)) => Dipole::from_reflectance(rd, mfp, eta)?,
        (None, None, None, None) => {
            let d = Dipole::preset(&p.string("material")?)?;
            if p.has("eta") { Dipole::new(d.sigma_a(), d.sigma_s_prime(), eta)? } else { d }
        }
        _ => return Err(p.error("sigma_a", "give a material, or sigma_a with sigma_s, or reflectance with mfp")),
    };
    Ok(Arc::new(Subsurface { dipole, eta, scale: p.float("scale")? }))
}

#[derive(Debug, Clone)]
pub struct Subsurface {
    pub dipole: Dipole,
    pub eta: f32,
    pub scale: f32,
}

impl Bsdf for Subsurface {
    fn flags(&self) -> Lobe {
        Lobe::DELTA_REFLECTION | Lobe::DELTA_TRANSMISSION
    }
    fn eval(&self, _: &Context, _: Vec3, _: Vec3) -> Rgb {
        Rgb::ZERO
    }
    fn pdf(&self, _: &Context, _: Vec3, _: Vec3) -> f32 {
        0.0
    }
    fn sample(&self, _ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if wo.z <= 0.0 {
            return None;
        }
        let r = fresnel::dielectric(wo.z, self.eta).0;
        if u.x < r {
            Some(Sample { wi: reflect(wo), weight: Rgb::ONE, pdf: r, lobe: Lobe::DELTA_REFLECTION, eta: 1.0 })
        } else {
            Some(Sample { wi: -Vec3::Z, weight: Rgb::ONE, pdf: 1.0 - r, lobe: Lobe::DELTA_TRANSMISSION, eta: 1.0 })
        }
    }
    fn bssrdf(&self) -> Option<(&Dipole, f32)> {
        Some((&self.dipole, self.scale))
    }
}
