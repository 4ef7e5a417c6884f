//! Rays and ray offsets.

use crate::geometry::Vec3;

#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
    pub tmax: f32,
}

impl Ray {
    pub fn new(o: Vec3, d: Vec3) -> Ray {
        Ray { o, d, tmax: f32::INFINITY }
    }
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Offset a ray origin off a surface along its geometric normal, toward the
/// side `d` leaves on (self-intersection avoidance, scaled to the coordinates).
#[inline]
pub fn offset(p: Vec3, ng: Vec3, d: Vec3) -> Vec3 {
    let eps = 1e-4 * p.abs().max_element().max(1.0);
    p + ng * eps.copysign(ng.dot(d))
}
