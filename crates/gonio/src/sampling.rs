//! Warps from the unit square to disks, hemispheres and spheres, with their
//! densities, and a small PCG32 random number generator.
//!
//! The warps are the ones Mitsuba 3 uses (`include/mitsuba/core/warp.h`), so
//! that the same uniforms give the same directions in both systems.

use crate::geometry::{Vec2, Vec3};
use crate::real::Real;
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, PI, TAU};

/// Shirley & Chiu's concentric map (1997), in Dave Cline's branch-reduced
/// form, with selects only: the one formulation for the scalar path, lane
/// loops and dual numbers.
#[inline(always)]
pub fn disk_concentric<R: Real>(u1: R, u2: R) -> (R, R) {
    let (x, y) = (u1.mul_add(R::c(2.0), R::c(-1.0)), u2.mul_add(R::c(2.0), R::c(-1.0)));
    let q = x.abs() < y.abs();
    let (r, rp) = (R::select(q, y, x), R::select(q, x, y));
    let phi = rp * FRAC_PI_4 / r;
    let phi = R::select(q, R::c(FRAC_PI_2) - phi, phi);
    let zero = x == R::c(0.0) && y == R::c(0.0);
    let (s, c) = R::select(zero, R::c(0.0), phi).sin_cos();
    let r = R::select(zero, R::c(0.0), r);
    (r * c, r * s)
}

/// Malley's method on the concentric disk: a cosine-weighted direction (x, y, z).
#[inline(always)]
pub fn cosine_hemisphere<R: Real>(u1: R, u2: R) -> (R, R, R) {
    let (px, py) = disk_concentric(u1, u2);
    (px, py, (R::c(1.0) - px.mul_add(px, py * py)).safe_sqrt())
}

/// [`disk_concentric`] on a `Vec2`.
#[inline]
pub fn square_to_uniform_disk_concentric(u: Vec2) -> Vec2 {
    let (x, y) = disk_concentric(u.x, u.y);
    Vec2::new(x, y)
}

pub fn square_to_uniform_disk(u: Vec2) -> Vec2 {
    let r = u.x.sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    Vec2::new(r * c, r * s)
}

/// Cosine-weighted hemisphere ([`cosine_hemisphere`] on a `Vec2`).
#[inline]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let (x, y, z) = cosine_hemisphere(u.x, u.y);
    Vec3::new(x, y, z)
}

#[inline]
pub fn square_to_cosine_hemisphere_pdf(w: Vec3) -> f32 {
    FRAC_1_PI * w.z.max(0.0)
}

pub fn square_to_uniform_hemisphere(u: Vec2) -> Vec3 {
    let z = u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

#[inline]
pub fn square_to_uniform_hemisphere_pdf(w: Vec3) -> f32 {
    if w.z >= 0.0 {
        0.5 * FRAC_1_PI
    } else {
        0.0
    }
}

pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

pub const UNIFORM_SPHERE_PDF: f32 = 0.25 * FRAC_1_PI;

/// Uniform cone of directions around +z with cos θ ≥ `cos_max`.
pub fn square_to_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let cos_t = (1.0 - u.x) + u.x * cos_max;
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    Vec3::new(c * sin_t, s * sin_t, cos_t)
}

pub fn square_to_uniform_cone_pdf(w: Vec3, cos_max: f32) -> f32 {
    if w.z >= cos_max {
        1.0 / (TAU * (1.0 - cos_max))
    } else {
        0.0
    }
}

/// Uniform point on a triangle as barycentrics (b1, b2).
pub fn square_to_uniform_triangle(u: Vec2) -> Vec2 {
    let t = (1.0 - u.x).sqrt();
    Vec2::new(1.0 - t, u.y * t)
}

/// Directions distributed as cosⁿ θ around +z (Phong lobes); pdf = (n+1)/(2π) cosⁿ θ.
pub fn square_to_cosine_power(u: Vec2, n: f32) -> Vec3 {
    let cos_t = u.x.powf(1.0 / (n + 1.0));
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    Vec3::new(c * sin_t, s * sin_t, cos_t)
}

pub fn square_to_cosine_power_pdf(w: Vec3, n: f32) -> f32 {
    if w.z <= 0.0 {
        0.0
    } else {
        (n + 1.0) / TAU * w.z.powf(n)
    }
}

/// Pick index by the first uniform and rescale it for reuse.
#[inline]
pub fn remap_uniform(u: f32, lo: f32, hi: f32) -> f32 {
    ((u - lo) / (hi - lo)).clamp(0.0, 1.0 - f32::EPSILON / 2.0)
}

pub const INV_FOUR_PI: f32 = 0.25 * FRAC_1_PI;
pub const PI_F: f32 = PI;

/// PCG32 (O'Neill 2014): small, fast, statistically solid, and seekable by stream.
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    const MULT: u64 = 0x5851_f42d_4c95_7f2d;

    pub fn new(seed: u64, stream: u64) -> Pcg32 {
        let mut rng = Pcg32 { state: 0, inc: (stream << 1) | 1 };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in [0, 1), 24 bits of mantissa.
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    pub fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        (hi | lo) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    pub fn next_vec2(&mut self) -> Vec2 {
        Vec2::new(self.next_f32(), self.next_f32())
    }

    pub fn next_vec3(&mut self) -> Vec3 {
        Vec3::new(self.next_f32(), self.next_f32(), self.next_f32())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_hemisphere_is_unit_and_upper() {
        let mut rng = Pcg32::new(7, 1);
        for _ in 0..10_000 {
            let w = square_to_cosine_hemisphere(rng.next_vec2());
            assert!((w.length() - 1.0).abs() < 1e-4 && w.z >= 0.0);
        }
    }

    #[test]
    fn cosine_hemisphere_mean_cos_is_two_thirds() {
        // E[cos θ] under pdf cos θ/π is 2/3.
        let mut rng = Pcg32::new(3, 0);
        let n = 200_000;
        let mean: f64 = (0..n).map(|_| square_to_cosine_hemisphere(rng.next_vec2()).z as f64).sum::<f64>() / n as f64;
        assert!((mean - 2.0 / 3.0).abs() < 3e-3, "{mean}");
    }

    #[test]
    fn rng_is_uniform() {
        let mut rng = Pcg32::new(42, 54);
        let n = 100_000;
        let mean: f64 = (0..n).map(|_| rng.next_f32() as f64).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 5e-3);
    }
}
