//! Hemisphere bins for the virtual gonio-reflectometer.
//!
//! The unit square maps to the upper hemisphere by Shirley & Chiu's
//! concentric map followed by Malley's projection (the cosine warp of
//! [`crate::sampling::square_to_cosine_hemisphere`]). Both steps preserve
//! area up to constants, so an n × n grid of the square cuts the hemisphere
//! into n² bins of equal *projected* solid angle π/n². A histogram of exit
//! directions then is a BRDF estimate directly: f ≈ (bin weight) / (N · π/n²).

use crate::geometry::{Vec2, Vec3};
use crate::sampling::square_to_cosine_hemisphere;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// Inverse of the concentric disk map: a point of the unit disk to [0, 1]².
pub fn disk_to_square(x: f64, y: f64) -> (f64, f64) {
    if x == 0.0 && y == 0.0 {
        return (0.5, 0.5);
    }
    let r = (x * x + y * y).sqrt();
    let (a, b) = if x.abs() >= y.abs() {
        let a = r.copysign(x);
        (a, a * (y / x).atan() / FRAC_PI_4)
    } else {
        let b = r.copysign(y);
        let phi = (y / b).atan2(x / b);
        ((FRAC_PI_2 - phi) / FRAC_PI_4 * b, b)
    };
    (((a + 1.0) * 0.5).clamp(0.0, 1.0), ((b + 1.0) * 0.5).clamp(0.0, 1.0))
}

/// A direction of the upper hemisphere to its point of the unit square.
pub fn dir_to_square(w: Vec3) -> (f64, f64) {
    disk_to_square(w.x as f64, w.y as f64)
}

/// A point of the unit square to its direction.
pub fn square_to_dir(u: f64, v: f64) -> Vec3 {
    square_to_cosine_hemisphere(Vec2::new(u as f32, v as f32))
}

/// An n × n grid of equal-projected-solid-angle bins.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    pub n: usize,
}

impl Grid {
    pub fn new(n: usize) -> Grid {
        Grid { n }
    }
    pub fn cells(&self) -> usize {
        self.n * self.n
    }
    /// Projected solid angle of one bin.
    pub fn proj_solid_angle(&self) -> f64 {
        PI / (self.n * self.n) as f64
    }
    /// The bin of an upper-hemisphere direction (index = iv · n + iu).
    pub fn cell(&self, w: Vec3) -> usize {
        let (u, v) = dir_to_square(w);
        let n = self.n as f64;
        let iu = ((u * n) as usize).min(self.n - 1);
        let iv = ((v * n) as usize).min(self.n - 1);
        iv * self.n + iu
    }
    /// The direction at a bin's centre.
    pub fn center(&self, cell: usize) -> Vec3 {
        let (iu, iv) = (cell % self.n, cell / self.n);
        let n = self.n as f64;
        square_to_dir((iu as f64 + 0.5) / n, (iv as f64 + 0.5) / n)
    }
    /// Bilinear weights over bin centres: up to four (cell, weight) pairs.
    pub fn bilinear(&self, w: Vec3) -> [(usize, f32); 4] {
        let (u, v) = dir_to_square(w);
        let n = self.n as f64;
        let (su, sv) = ((u * n - 0.5).clamp(0.0, n - 1.0), (v * n - 0.5).clamp(0.0, n - 1.0));
        let (i0, j0) = ((su as usize).min(self.n.saturating_sub(2)), (sv as usize).min(self.n.saturating_sub(2)));
        if self.n == 1 {
            return [(0, 1.0), (0, 0.0), (0, 0.0), (0, 0.0)];
        }
        let (fu, fv) = ((su - i0 as f64) as f32, (sv - j0 as f64) as f32);
        let c = |i: usize, j: usize| j * self.n + i;
        [
            (c(i0, j0), (1.0 - fu) * (1.0 - fv)),
            (c(i0 + 1, j0), fu * (1.0 - fv)),
            (c(i0, j0 + 1), (1.0 - fu) * fv),
            (c(i0 + 1, j0 + 1), fu * fv),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    #[test]
    fn square_round_trip() {
        let mut rng = Pcg32::new(1, 2);
        for _ in 0..10_000 {
            let (u, v) = (rng.next_f64(), rng.next_f64());
            let w = square_to_dir(u, v);
            let (u2, v2) = dir_to_square(w);
            assert!((u - u2).abs() < 1e-5 && (v - v2).abs() < 1e-5, "{u} {v} -> {u2} {v2}");
        }
    }

    #[test]
    fn bins_have_equal_projected_solid_angle() {
        // Uniform-sphere directions weighted by 2 cos θ: each bin expects 1/n²
        // of the weight (independent of the concentric map).
        let g = Grid::new(8);
        let mut rng = Pcg32::new(3, 4);
        let mut acc = vec![0f64; g.cells()];
        let n = 640_000;
        for _ in 0..n {
            let w = crate::sampling::square_to_uniform_hemisphere(Vec2::new(rng.next_f32(), rng.next_f32()));
            acc[g.cell(w)] += 2.0 * w.z as f64;
        }
        for a in acc {
            let rel = a / n as f64 * g.cells() as f64;
            assert!((rel - 1.0).abs() < 0.04, "{rel}");
        }
    }
}
