//! Local shading frames, spherical coordinates, half/difference angles,
//! reflection and refraction.
//!
//! Convention (docs/conventions.md): in the local frame `z` is the normal N, `x` the
//! tangent U and `y` the bitangent V = N × U. Directions point away from the
//! surface and are unit length.

pub use glam::{Vec2, Vec3};

/// An orthonormal frame (s, t, n): `s` = tangent U, `t` = bitangent V, `n` = normal N.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub s: Vec3,
    pub t: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// A frame around `n` with an arbitrary (but continuous) tangent:
    /// Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 2017.
    pub fn from_normal(n: Vec3) -> Frame {
        let sign = 1f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }

    /// A frame from a normal and a tangent (e.g. a brushing direction); the
    /// tangent is Gram-Schmidt orthogonalized against `n`.
    pub fn from_normal_tangent(n: Vec3, tangent: Vec3) -> Frame {
        let s = (tangent - n * n.dot(tangent)).normalize_or_zero();
        if s == Vec3::ZERO {
            return Frame::from_normal(n);
        }
        Frame { s, t: n.cross(s), n }
    }

    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }

    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

#[inline]
pub fn cos_theta(w: Vec3) -> f32 {
    w.z
}
#[inline]
pub fn cos2_theta(w: Vec3) -> f32 {
    w.z * w.z
}
#[inline]
pub fn sin2_theta(w: Vec3) -> f32 {
    (1.0 - w.z * w.z).max(0.0)
}
#[inline]
pub fn sin_theta(w: Vec3) -> f32 {
    sin2_theta(w).sqrt()
}
#[inline]
pub fn tan2_theta(w: Vec3) -> f32 {
    sin2_theta(w) / cos2_theta(w)
}
/// (cos φ, sin φ) of a direction; (1, 0) at the pole.
#[inline]
pub fn sincos_phi(w: Vec3) -> (f32, f32) {
    let r2 = w.x * w.x + w.y * w.y;
    if r2 <= 0.0 {
        return (1.0, 0.0);
    }
    let inv = 1.0 / r2.sqrt();
    ((w.x * inv).clamp(-1.0, 1.0), (w.y * inv).clamp(-1.0, 1.0))
}

/// Direction from spherical angles (θ from the normal, φ from the tangent).
pub fn spherical_direction(theta: f32, phi: f32) -> Vec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    Vec3::new(st * cp, st * sp, ct)
}

/// (θ, φ) of a unit direction, φ in [0, 2π).
pub fn spherical_angles(w: Vec3) -> (f32, f32) {
    let theta = w.z.clamp(-1.0, 1.0).acos();
    let mut phi = w.y.atan2(w.x);
    if phi < 0.0 {
        phi += std::f32::consts::TAU;
    }
    (theta, phi)
}

/// Rusinkiewicz's half/difference angles (θh, φh, θd, φd) of a direction pair
/// ("A New Change of Variables for Efficient BRDF Representation", 1998),
/// the parameterization of MERL data. Computed in f64 for stability.
pub fn half_diff_angles(wi: Vec3, wo: Vec3) -> (f64, f64, f64, f64) {
    let wi = wi.as_dvec3();
    let wo = wo.as_dvec3();
    let h = (wi + wo).normalize_or_zero();
    if h == glam::DVec3::ZERO {
        return (0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0);
    }
    let theta_h = h.z.clamp(-1.0, 1.0).acos();
    let phi_h = h.y.atan2(h.x);
    // Rotate wi by -φh around z, then by -θh around y.
    let rot_z = |v: glam::DVec3, a: f64| {
        let (s, c) = a.sin_cos();
        glam::DVec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    };
    let rot_y = |v: glam::DVec3, a: f64| {
        let (s, c) = a.sin_cos();
        glam::DVec3::new(c * v.x + s * v.z, v.y, -s * v.x + c * v.z)
    };
    let d = rot_y(rot_z(wi, -phi_h), -theta_h);
    let theta_d = d.z.clamp(-1.0, 1.0).acos();
    let phi_d = d.y.atan2(d.x);
    (theta_h, phi_h, theta_d, phi_d)
}

/// Inverse of [`half_diff_angles`]: (wi, wo) from (θh, φh, θd, φd).
pub fn from_half_diff_angles(theta_h: f64, phi_h: f64, theta_d: f64, phi_d: f64) -> (Vec3, Vec3) {
    let sph = |t: f64, p: f64| glam::DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
    let rot_y = |v: glam::DVec3, a: f64| {
        let (s, c) = a.sin_cos();
        glam::DVec3::new(c * v.x + s * v.z, v.y, -s * v.x + c * v.z)
    };
    let rot_z = |v: glam::DVec3, a: f64| {
        let (s, c) = a.sin_cos();
        glam::DVec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    };
    let d = sph(theta_d, phi_d);
    let wi = rot_z(rot_y(d, theta_h), phi_h);
    let h = sph(theta_h, phi_h);
    let wo = 2.0 * wi.dot(h) * h - wi;
    (wi.as_vec3(), wo.as_vec3())
}

/// Mirror `w` about the local normal (0, 0, 1).
#[inline]
pub fn reflect(w: Vec3) -> Vec3 {
    Vec3::new(-w.x, -w.y, w.z)
}

/// Mirror `w` about the unit vector `m`.
#[inline]
pub fn reflect_about(w: Vec3, m: Vec3) -> Vec3 {
    2.0 * w.dot(m) * m - w
}

/// Refract `w` (pointing away from the surface) through the interface with
/// normal `n` = (0, 0, 1) and relative IOR `eta` = η_t / η_i for `w` on the
/// side of +n (for `w.z < 0` the roles swap, as in Mitsuba's `fresnel`).
/// Returns `None` under total internal reflection.
pub fn refract(w: Vec3, eta: f32) -> Option<Vec3> {
    refract_about(w, Vec3::Z, eta)
}

/// Refraction about an arbitrary unit normal `m` (e.g. a microfacet normal).
pub fn refract_about(w: Vec3, m: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = w.dot(m);
    let eta_ti = if cos_i >= 0.0 { 1.0 / eta } else { eta };
    let cos_t2 = 1.0 - eta_ti * eta_ti * (1.0 - cos_i * cos_i);
    if cos_t2 < 0.0 {
        return None;
    }
    let cos_t = cos_t2.sqrt().copysign(-cos_i);
    Some(m * (cos_i * eta_ti + cos_t) - w * eta_ti)
}

/// True where every component is finite.
#[inline]
pub fn is_finite3(v: Vec3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal() {
        for n in [Vec3::Z, -Vec3::Z, Vec3::new(0.3, -0.4, 0.866).normalize(), Vec3::X] {
            let f = Frame::from_normal(n);
            assert!((f.s.length() - 1.0).abs() < 1e-5);
            assert!((f.t.length() - 1.0).abs() < 1e-5);
            assert!(f.s.dot(f.t).abs() < 1e-5 && f.s.dot(f.n).abs() < 1e-5);
            assert!((f.s.cross(f.t) - f.n).length() < 1e-5, "right-handed");
            let v = Vec3::new(0.2, 0.5, -0.3);
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-5);
        }
    }

    #[test]
    fn half_diff_round_trip() {
        let wi = Vec3::new(0.3, 0.2, 0.9).normalize();
        let wo = Vec3::new(-0.5, 0.1, 0.7).normalize();
        let (th, ph, td, pd) = half_diff_angles(wi, wo);
        let (wi2, wo2) = from_half_diff_angles(th, ph, td, pd);
        assert!((wi - wi2).length() < 1e-5 && (wo - wo2).length() < 1e-5);
    }

    #[test]
    fn snell_holds_for_refraction() {
        let eta = 1.5;
        let w = spherical_direction(0.7, 1.1);
        let t = refract(w, eta).unwrap();
        assert!((sin_theta(w) - eta * sin_theta(t)).abs() < 1e-5);
        assert!(t.z < 0.0 && (t.length() - 1.0).abs() < 1e-5);
        // Coplanar and on the opposite side in azimuth.
        assert!((w.x * t.y - w.y * t.x).abs() < 1e-5 && w.x * t.x <= 0.0);
        // From inside, beyond the critical angle: total internal reflection.
        let inside = spherical_direction(std::f32::consts::PI - 0.8, 0.0);
        assert!(refract(inside, eta).is_none());
    }
}
