//! Emitters (Mitsuba 3's): `point`, `directional`, `spot`, `area` (on a
//! shape, one-sided), `constant` (a uniform sky) and `envmap`. Light
//! sampling returns the direction toward the light, the emitted radiance (or
//! intensity / irradiance for delta lights, already divided by r²), and the
//! solid-angle density.

use super::envmap::Envmap;
use super::shape::Shape;
use super::transform::Transform;
use crate::color::Rgb;
use crate::geometry::{Vec2, Vec3};
use crate::sampling::square_to_uniform_sphere;
use crate::texture::Tex;
use std::f32::consts::PI;

#[derive(Debug)]
pub enum Emitter {
    Point { pos: Vec3, intensity: Rgb },
    /// `dir`: the direction light travels.
    Directional { dir: Vec3, irradiance: Rgb },
    Spot { pos: Vec3, to_world: Transform, intensity: Rgb, cos_cutoff: f32, cutoff: f32, beam_width: f32 },
    Area { shape: usize, radiance: Tex },
    Constant { radiance: Rgb },
    Envmap(Envmap),
}

/// A light sample as seen from a reference point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the reference point toward the light.
    pub wi: Vec3,
    /// Distance to the light (∞ for lights at infinity).
    pub dist: f32,
    /// Emitted radiance toward the point (delta lights: intensity/r² or irradiance).
    pub value: Rgb,
    /// Solid-angle density (1 for delta lights).
    pub pdf: f32,
    pub delta: bool,
}

/// A light sample's radiance: known, or an environment map's still to be
/// read at (u, v) (after the shadow ray, and only if it is unoccluded).
#[derive(Clone, Copy, Debug)]
pub enum Radiance {
    Known(Rgb),
    Envmap(Vec2),
}

impl Emitter {
    pub fn is_infinite(&self) -> bool {
        matches!(self, Emitter::Constant { .. } | Emitter::Envmap(_) | Emitter::Directional { .. })
    }

    /// Radiance arriving from infinity along direction `d` (pointing away from the scene).
    pub fn eval_env(&self, d: Vec3) -> Rgb {
        match self {
            Emitter::Constant { radiance } => *radiance,
            Emitter::Envmap(e) => e.eval(d),
            _ => Rgb::ZERO,
        }
    }

    /// Solid-angle density of `sample` producing direction `d` toward an infinite light.
    pub fn pdf_env(&self, d: Vec3) -> f32 {
        match self {
            Emitter::Constant { .. } => 1.0 / (4.0 * PI),
            Emitter::Envmap(e) => e.pdf(d),
            _ => 0.0,
        }
    }

    /// `eval_env` and `pdf_env` together.
    pub fn eval_pdf_env(&self, d: Vec3) -> (Rgb, f32) {
        match self {
            Emitter::Envmap(e) => e.eval_pdf(d),
            _ => (self.eval_env(d), self.pdf_env(d)),
        }
    }

    /// A hint that `sample(.., u)` comes soon (an environment map starts loading its table entry).
    #[inline]
    pub fn prefetch_sample(&self, u: Vec2) {
        if let Emitter::Envmap(e) = self {
            e.prefetch_sample(u);
        }
    }

    /// Sample a direction toward this emitter from `p`.
    pub fn sample(&self, shapes: &[Shape], p: Vec3, u: Vec2) -> Option<LightSample> {
        let (mut ls, r) = self.sample_deferred(shapes, p, u)?;
        ls.value = self.radiance(r);
        Some(ls)
    }

    /// `sample` with the radiance left to [`Emitter::radiance`] (`value` is zero until then).
    pub fn sample_deferred(&self, shapes: &[Shape], p: Vec3, u: Vec2) -> Option<(LightSample, Radiance)> {
        if let Emitter::Envmap(e) = self {
            let (wi, uv, pdf) = e.sample_direction(u)?;
            return Some((LightSample { wi, dist: f32::INFINITY, value: Rgb::ZERO, pdf, delta: false }, Radiance::Envmap(uv)));
        }
        let ls = self.sample_now(shapes, p, u)?;
        Some((ls, Radiance::Known(ls.value)))
    }

    /// The radiance of a deferred sample.
    #[inline]
    pub fn radiance(&self, r: Radiance) -> Rgb {
        match (r, self) {
            (Radiance::Known(v), _) => v,
            (Radiance::Envmap(uv), Emitter::Envmap(e)) => e.radiance(uv),
            (Radiance::Envmap(_), _) => Rgb::ZERO,
        }
    }

    /// Start loading what `radiance(r)` reads.
    #[inline]
    pub fn prefetch_radiance(&self, r: Radiance) {
        if let (Radiance::Envmap(uv), Emitter::Envmap(e)) = (r, self) {
            e.prefetch_radiance(uv);
        }
    }

    fn sample_now(&self, shapes: &[Shape], p: Vec3, u: Vec2) -> Option<LightSample> {
        match self {
            Emitter::Point { pos, intensity } => {
                let d = *pos - p;
                let r2 = d.length_squared();
                let dist = r2.sqrt();
                (dist > 0.0).then(|| LightSample { wi: d / dist, dist, value: *intensity / r2, pdf: 1.0, delta: true })
            }
            Emitter::Directional { dir, irradiance } => Some(LightSample { wi: -*dir, dist: f32::INFINITY, value: *irradiance, pdf: 1.0, delta: true }),
            Emitter::Spot { pos, to_world, intensity, cos_cutoff, cutoff, beam_width } => {
                let d = *pos - p;
                let r2 = d.length_squared();
                let dist = r2.sqrt();
                if dist <= 0.0 {
                    return None;
                }
                let local = to_world.inv_vector(-d / dist).normalize_or_zero();
                let ct = local.z;
                if ct <= *cos_cutoff {
                    return None;
                }
                // Mitsuba's falloff: 1 inside the beam, linear in angle out to the cutoff.
                let theta = ct.clamp(-1.0, 1.0).acos();
                let f = if theta <= *beam_width { 1.0 } else { ((cutoff - theta) / (cutoff - beam_width)).clamp(0.0, 1.0) };
                Some(LightSample { wi: d / dist, dist, value: *intensity * (f / r2), pdf: 1.0, delta: true })
            }
            Emitter::Area { shape, radiance } => {
                let s = &shapes[*shape];
                let ps = s.sample_position(p, u)?;
                let d = ps.p - p;
                let r2 = d.length_squared();
                let dist = r2.sqrt();
                if dist <= 0.0 {
                    return None;
                }
                let wi = d / dist;
                let cos_l = -ps.n.dot(wi);
                if cos_l <= 0.0 {
                    return None; // the back of a one-sided light
                }
                let pdf = if ps.solid_angle { ps.pdf } else { ps.pdf * r2 / cos_l };
                Some(LightSample { wi, dist, value: radiance.eval(ps.uv), pdf, delta: false })
            }
            Emitter::Constant { radiance } => {
                let wi = square_to_uniform_sphere(u);
                Some(LightSample { wi, dist: f32::INFINITY, value: *radiance, pdf: 1.0 / (4.0 * PI), delta: false })
            }
            Emitter::Envmap(e) => {
                let (wi, value, pdf) = e.sample(u)?;
                Some(LightSample { wi, dist: f32::INFINITY, value, pdf, delta: false })
            }
        }
    }
}
