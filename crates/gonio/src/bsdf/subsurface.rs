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
//! default skin1), whose values `sigma_a` and `sigma_s` (σa and σs′ in
//! mm⁻¹) override, or else `reflectance` and `mfp` (total diffuse
//! reflectance and diffuse mean free path in mm, Jensen & Buhler 2002);
//! `eta` (1.3); `scale` (mm per scene unit, 1).
//!
//! Outside a renderer this BSDF is only the boundary: `eval` and `pdf` are
//! 0 (both lobes are delta), and the transmitted weight is the light that
//! enters the medium, not light that leaves.

use super::{Bsdf, Build, Context, Lobe, Model, Sample};
use crate::bssrdf::Dipole;
use crate::color::Rgb;
use crate::error::Result;
use crate::fresnel;
use crate::geometry::{reflect, Vec3};
use crate::params::{ParamDecl, Params};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::string("material", "skin1", "a measured medium of Jensen et al. 2001 (apple, chicken, cream, ketchup, marble, potato, skimmilk, skin1, skin2, wholemilk)"),
    ParamDecl::rgb("sigma_a", 0.0, 0.0, 1e4, "absorption coefficient σa (mm⁻¹), overrides the material's").optional().no_texture(),
    ParamDecl::rgb("sigma_s", 0.0, 0.0, 1e4, "reduced scattering coefficient σs′ (mm⁻¹), overrides the material's").optional().no_texture(),
    ParamDecl::rgb("reflectance", 0.5, 0.0, 0.999, "total diffuse reflectance (the colour; the artist's way in, with mfp)").optional().no_texture(),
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
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    // Start from the preset; sigma_a / sigma_s, or reflectance / mfp, override its values.
    let eta = p.float("eta")?;
    let base = Dipole::preset(&p.string("material")?)?;
    let coeffs = p.has("sigma_a") || p.has("sigma_s");
    let artist = p.has("reflectance") || p.has("mfp");
    let dipole = if coeffs && artist {
        return Err(p.error("sigma_a", "give sigma_a/sigma_s or reflectance/mfp, not both"));
    } else if artist {
        let rd = p.opt_rgb("reflectance")?.unwrap_or(base.total_rd());
        let mfp = p.opt_rgb("mfp")?.unwrap_or(base.mfp());
        Dipole::from_reflectance(rd, mfp, eta)?
    } else {
        let sa = p.opt_rgb("sigma_a")?.unwrap_or(base.sigma_a());
        let ss = p.opt_rgb("sigma_s")?.unwrap_or(base.sigma_s_prime());
        Dipole::new(sa, ss, eta)?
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
