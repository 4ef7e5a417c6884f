//! Sensors (Mitsuba 3's): `perspective` (pinhole; `fov` along `fov_axis`)
//! and `orthographic`. Camera space looks along +z with +y up and +x to the
//! left, as Mitsuba's look-at builds it, so image x runs to the right.

use super::ray::Ray;
use super::transform::Transform;
use crate::geometry::{Vec2, Vec3};

#[derive(Clone, Copy, Debug)]
pub enum Projection {
    /// Half-extents of the image plane at z = 1.
    Perspective { tan_x: f32, tan_y: f32 },
    Orthographic { aspect: f32 },
}

#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub to_world: Transform,
    pub projection: Projection,
    pub near_clip: f32,
    pub far_clip: f32,
}

impl Camera {
    /// Mitsuba's fov_axis rules: the fov spans x, y, the diagonal, or the smaller / larger side.
    pub fn perspective(to_world: Transform, fov_deg: f32, fov_axis: &str, width: usize, height: usize, near_clip: f32, far_clip: f32) -> Camera {
        let aspect = width as f32 / height as f32;
        let t = (fov_deg.to_radians() * 0.5).tan();
        let axis = match fov_axis {
            "smaller" => if aspect > 1.0 { "y" } else { "x" },
            "larger" => if aspect > 1.0 { "x" } else { "y" },
            a => a,
        };
        let (tan_x, tan_y) = match axis {
            "y" => (t * aspect, t),
            "diagonal" => {
                let d = (1.0 + 1.0 / (aspect * aspect)).sqrt();
                (t / d, t / d / aspect)
            }
            _ => (t, t / aspect),
        };
        Camera { to_world, projection: Projection::Perspective { tan_x, tan_y }, near_clip, far_clip }
    }

    /// A primary ray through normalized film position `s` in [0, 1]² (x right, y down).
    pub fn ray(&self, s: Vec2) -> Ray {
        match self.projection {
            Projection::Perspective { tan_x, tan_y } => {
                let d = Vec3::new((1.0 - 2.0 * s.x) * tan_x, (1.0 - 2.0 * s.y) * tan_y, 1.0).normalize();
                let o = self.to_world.point(Vec3::ZERO);
                let dw = self.to_world.vector(d).normalize();
                let near = self.near_clip / d.z;
                Ray { o: o + dw * near, d: dw, tmax: self.far_clip / d.z - near }
            }
            Projection::Orthographic { aspect } => {
                let local = Vec3::new(1.0 - 2.0 * s.x, (1.0 - 2.0 * s.y) / aspect, 0.0);
                let dw = self.to_world.vector(Vec3::Z);
                let len = dw.length();
                let dw = dw / len;
                let o = self.to_world.point(local);
                Ray { o: o + dw * self.near_clip * len, d: dw, tmax: (self.far_clip - self.near_clip) * len }
            }
        }
    }
}
