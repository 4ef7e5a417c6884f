//! Affine transforms (Mitsuba's `to_world`): a 4×4 matrix and its inverse,
//! built from `<lookat>`, `<matrix>`, `<rotate>`, `<scale>` and `<translate>`.

use crate::geometry::Vec3;
use glam::{Mat3, Mat4, Vec4};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    pub m: Mat4,
    pub inv: Mat4,
}

impl Default for Transform {
    fn default() -> Self {
        Transform::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform { m: Mat4::IDENTITY, inv: Mat4::IDENTITY };

    /// A transform from a matrix; `None` when it cannot be inverted (degenerate).
    pub fn new(m: Mat4) -> Option<Transform> {
        if !m.is_finite() {
            return None;
        }
        let lin = Mat3::from_mat4(m);
        let scale = lin.x_axis.length().max(lin.y_axis.length()).max(lin.z_axis.length());
        if !(scale > 0.0) || lin.determinant().abs() <= 1e-12 * scale * scale * scale {
            return None;
        }
        let inv = m.inverse();
        inv.is_finite().then_some(Transform { m, inv })
    }

    /// Row-major 16 numbers, as Mitsuba's `<matrix value="...">`.
    pub fn from_rows(v: &[f64; 16]) -> Mat4 {
        let f = |i: usize| v[i] as f32;
        Mat4::from_cols(
            Vec4::new(f(0), f(4), f(8), f(12)),
            Vec4::new(f(1), f(5), f(9), f(13)),
            Vec4::new(f(2), f(6), f(10), f(14)),
            Vec4::new(f(3), f(7), f(11), f(15)),
        )
    }

    /// Mitsuba's look-at: camera space +z looks at `target`, +y is `up`, +x is left.
    pub fn look_at(origin: Vec3, target: Vec3, up: Vec3) -> Option<Mat4> {
        let dir = (target - origin).normalize_or_zero();
        let left = up.normalize_or_zero().cross(dir).normalize_or_zero();
        if dir == Vec3::ZERO || left == Vec3::ZERO || !origin.is_finite() {
            return None;
        }
        let new_up = dir.cross(left);
        Some(Mat4::from_cols(left.extend(0.0), new_up.extend(0.0), dir.extend(0.0), origin.extend(1.0)))
    }

    pub fn then(&self, outer: &Transform) -> Transform {
        Transform { m: outer.m * self.m, inv: self.inv * outer.inv }
    }

    #[inline]
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.m.transform_point3(p)
    }
    #[inline]
    pub fn vector(&self, v: Vec3) -> Vec3 {
        self.m.transform_vector3(v)
    }
    /// Normals transform with the inverse transpose.
    #[inline]
    pub fn normal(&self, n: Vec3) -> Vec3 {
        self.inv.transpose().transform_vector3(n)
    }
    #[inline]
    pub fn inv_vector(&self, v: Vec3) -> Vec3 {
        self.inv.transform_vector3(v)
    }
    #[inline]
    pub fn inv_point(&self, p: Vec3) -> Vec3 {
        self.inv.transform_point3(p)
    }
    /// Whether the transform mirrors space (flips triangle winding).
    pub fn flips_handedness(&self) -> bool {
        Mat3::from_mat4(self.m).determinant() < 0.0
    }
}
