//! Shared pieces of the lecture's empirical models (`phong`, `phong_original`,
//! `blinn_phong`, `lafortune`, `ashikhmin_shirley`, `ward`, `cook_torrance`):
//! cosine-power lobes about an arbitrary axis, the choice between a diffuse
//! and a glossy lobe with the first uniform, and [`DiffuseGlossy`], the one
//! `Bsdf` implementation of the models made of a diffuse term plus one
//! glossy lobe (all of the above except `lafortune`, whose several lobes are
//! chosen among by their own probabilities).
//!
//! A cosine-power lobe about a unit axis `a` has the density
//! (n+1)/(2π)·(a·w)ⁿ over the hemisphere of `a` (Lafortune & Willems 1994,
//! "Using the modified Phong reflectance model for physically based
//! rendering"). Parts of it that fall below the surface are rejected by the
//! caller, so the density of the returned directions is that expression
//! restricted to the upper hemisphere (sub-normalized), which is what `pdf`
//! reports.

use super::{weighted, Bsdf, Context, Lobe, Sample};
use crate::color::{luminance, Rgb};
use crate::geometry::{reflect_about, Frame, Vec2, Vec3};
use crate::sampling::{square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf, square_to_cosine_power};
use crate::texture::Tex;
use std::f32::consts::{FRAC_1_PI, TAU};
use std::fmt::Debug;

/// Draw a direction from the cosⁿ lobe about `axis`.
#[inline]
pub fn sample_cosine_power_about(axis: Vec3, n: f32, u: Vec2) -> Vec3 {
    Frame::from_normal(axis).to_world(square_to_cosine_power(u, n))
}

/// Density (n+1)/(2π)·(axis·w)ⁿ, 0 outside the lobe's hemisphere.
#[inline]
pub fn cosine_power_about_pdf(axis: Vec3, n: f32, w: Vec3) -> f32 {
    let c = axis.dot(w);
    if c <= 0.0 {
        0.0
    } else {
        (n + 1.0) / TAU * c.powf(n)
    }
}

/// Probability of choosing the glossy lobe given the two lobes' (luminance)
/// weights; 0.5 when both vanish so that `pdf` stays defined.
#[inline]
pub fn glossy_probability(diffuse: Rgb, glossy: Rgb) -> f32 {
    let d = luminance(diffuse).max(0.0);
    let g = luminance(glossy).max(0.0);
    if d + g <= 0.0 {
        0.5
    } else {
        g / (d + g)
    }
}

/// `wo` reflected about a sampled half vector `h`; `None` where `h` faces
/// away from `wo` (no reflection about it reaches `wo`).
#[inline]
pub fn reflect_half(wo: Vec3, h: Vec3) -> Option<Vec3> {
    if wo.dot(h) <= 0.0 {
        return None;
    }
    Some(reflect_about(wo, h).normalize())
}

/// Mirror direction of `w` about the normal (0, 0, 1).
#[inline]
pub fn mirror(w: Vec3) -> Vec3 {
    Vec3::new(-w.x, -w.y, w.z)
}

/// A one-sided model made of a diffuse term and one glossy lobe, sampled as
/// the mixture of the glossy lobe's own sampling (with probability
/// `glossy_probability`) and the cosine-weighted hemisphere. A model states
/// its formulas here; eval, pdf and sample are written once, in the
/// `Bsdf` implementation below.
pub trait DiffuseGlossy: Send + Sync + Debug {
    /// The diffuse (kd) and specular (ks) reflectance textures.
    fn textures(&self) -> (&Tex, &Tex);

    /// The diffuse term of f; the Lambertian kd/π unless the model couples
    /// it to ks.
    #[inline]
    fn diffuse_f(&self, kd: Rgb, _ks: Rgb, _wi: Vec3, _wo: Vec3) -> Rgb {
        kd * FRAC_1_PI
    }

    /// The glossy term of f (both directions above the surface).
    fn glossy_f(&self, ks: Rgb, wi: Vec3, wo: Vec3) -> Rgb;

    /// Solid-angle density of `wi` under `sample_glossy(wo, ·)`.
    fn glossy_pdf(&self, wi: Vec3, wo: Vec3) -> f32;

    /// Draw `wi` from the glossy lobe; `None` where the drawn direction is
    /// rejected before reflection (e.g. a half vector facing away from `wo`).
    fn sample_glossy(&self, wo: Vec3, u: Vec2) -> Option<Vec3>;

    /// Probability of choosing the glossy lobe.
    #[inline]
    fn glossy_probability(&self, kd: Rgb, ks: Rgb, _wo: Vec3) -> f32 {
        glossy_probability(kd, ks)
    }

    /// The reflectances at (u, v).
    #[inline]
    fn reflectances(&self, ctx: &Context) -> (Rgb, Rgb) {
        let (kd, ks) = self.textures();
        (kd.eval(ctx.uv), ks.eval(ctx.uv))
    }

    #[inline]
    fn f(&self, kd: Rgb, ks: Rgb, wi: Vec3, wo: Vec3) -> Rgb {
        self.diffuse_f(kd, ks, wi, wo) + self.glossy_f(ks, wi, wo)
    }

    /// The mixture density of `sample`.
    #[inline]
    fn mixture_pdf(&self, kd: Rgb, ks: Rgb, wi: Vec3, wo: Vec3) -> f32 {
        let pg = self.glossy_probability(kd, ks, wo);
        pg * self.glossy_pdf(wi, wo) + (1.0 - pg) * square_to_cosine_hemisphere_pdf(wi)
    }
}

impl<T: DiffuseGlossy> Bsdf for T {
    fn flags(&self) -> Lobe {
        Lobe::DIFFUSE_REFLECTION | Lobe::GLOSSY_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        let (kd, ks) = self.reflectances(ctx);
        self.f(kd, ks, wi, wo)
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let (kd, ks) = self.reflectances(ctx);
        self.mixture_pdf(kd, ks, wi, wo)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if wo.z <= 0.0 {
            return None;
        }
        let (kd, ks) = self.reflectances(ctx);
        let u2 = Vec2::new(u.y, u.z);
        let (wi, lobe) = if u.x < self.glossy_probability(kd, ks, wo) {
            (self.sample_glossy(wo, u2)?, Lobe::GLOSSY_REFLECTION)
        } else {
            (square_to_cosine_hemisphere(u2), Lobe::DIFFUSE_REFLECTION)
        };
        if wi.z <= 0.0 {
            return None;
        }
        weighted(wi, self.f(kd, ks, wi, wo), self.mixture_pdf(kd, ks, wi, wo), lobe, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        let (kd, ks) = self.textures();
        !kd.is_const() || !ks.is_const()
    }
}
