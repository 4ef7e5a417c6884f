//! Triangle meshes (world space) and the built-in tessellated shapes
//! (`rectangle`, `disk`, `cube`), laid out as Mitsuba 3 lays them out.

use super::transform::Transform;
use crate::error::{Error, Result};
use crate::geometry::{Vec2, Vec3};

#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub name: String,
    pub p: Vec<Vec3>,
    /// Per-vertex shading normals (empty: flat shading).
    pub n: Vec<Vec3>,
    /// Per-vertex (u, v) (empty: the barycentrics, as Mitsuba does).
    pub uv: Vec<Vec2>,
    pub tri: Vec<[u32; 3]>,
}

impl Mesh {
    /// Check indices and values; a malformed mesh is an error naming it.
    pub fn validate(&self) -> Result<()> {
        let nv = self.p.len();
        if self.tri.is_empty() {
            return Err(Error::Invalid(format!("mesh '{}' has no triangles", self.name)));
        }
        if !self.n.is_empty() && self.n.len() != nv || !self.uv.is_empty() && self.uv.len() != nv {
            return Err(Error::Invalid(format!("mesh '{}': normal/uv count differs from the vertex count", self.name)));
        }
        if let Some(t) = self.tri.iter().find(|t| t.iter().any(|&i| i as usize >= nv)) {
            return Err(Error::Invalid(format!("mesh '{}': triangle {:?} refers past its {nv} vertices", self.name, t)));
        }
        if self.p.iter().any(|p| !p.is_finite()) {
            return Err(Error::Invalid(format!("mesh '{}' has a non-finite vertex position", self.name)));
        }
        Ok(())
    }

    pub fn transform(&mut self, t: &Transform) {
        for p in &mut self.p {
            *p = t.point(*p);
        }
        for n in &mut self.n {
            *n = t.normal(*n).normalize_or_zero();
        }
        if t.flips_handedness() {
            // Keep the geometric normal (the winding) consistent with the shading normals.
            for tri in &mut self.tri {
                tri.swap(1, 2);
            }
        }
    }

    /// Smooth vertex normals, angle weighted (Thürmer & Wüthrich 1998), as
    /// Mitsuba recomputes them for meshes that come without normals.
    pub fn recompute_normals(&mut self) {
        let mut n = vec![Vec3::ZERO; self.p.len()];
        for t in &self.tri {
            let v = [self.p[t[0] as usize], self.p[t[1] as usize], self.p[t[2] as usize]];
            let face = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero();
            if face == Vec3::ZERO {
                continue;
            }
            for i in 0..3 {
                let e1 = (v[(i + 1) % 3] - v[i]).normalize_or_zero();
                let e2 = (v[(i + 2) % 3] - v[i]).normalize_or_zero();
                let angle = e1.dot(e2).clamp(-1.0, 1.0).acos();
                n[t[i] as usize] += face * angle;
            }
        }
        for x in &mut n {
            *x = x.normalize_or_zero();
        }
        self.n = n;
    }

    pub fn area(&self, i: usize) -> f32 {
        let t = self.tri[i];
        let (a, b, c) = (self.p[t[0] as usize], self.p[t[1] as usize], self.p[t[2] as usize]);
        0.5 * (b - a).cross(c - a).length()
    }
}

/// Mitsuba's `rectangle`: [-1, 1]² in the z = 0 plane, normal +z, uv = (x+1, y+1)/2.
pub fn rectangle() -> Mesh {
    let p = vec![Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0)];
    let uv = p.iter().map(|p| Vec2::new(0.5 * (p.x + 1.0), 0.5 * (p.y + 1.0))).collect();
    Mesh { name: "rectangle".into(), n: vec![Vec3::Z; 4], p, uv, tri: vec![[0, 1, 2], [0, 2, 3]] }
}

/// Mitsuba's `disk` (unit radius, z = 0, normal +z), as a fine triangle fan;
/// uv = (r, φ/2π) as Mitsuba's. 256 segments: area within 1e-4 of π.
pub fn disk() -> Mesh {
    const N: usize = 256;
    let mut m = Mesh { name: "disk".into(), ..Default::default() };
    m.p.push(Vec3::ZERO);
    m.uv.push(Vec2::ZERO);
    for i in 0..=N {
        let phi = i as f32 / N as f32 * std::f32::consts::TAU;
        m.p.push(Vec3::new(phi.cos(), phi.sin(), 0.0));
        m.uv.push(Vec2::new(1.0, i as f32 / N as f32));
    }
    for i in 0..N as u32 {
        m.tri.push([0, i + 1, i + 2]);
    }
    m.n = vec![Vec3::Z; m.p.len()];
    m
}

/// Mitsuba's `cube`: [-1, 1]³, flat faces with outward normals.
pub fn cube() -> Mesh {
    let mut m = Mesh { name: "cube".into(), ..Default::default() };
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            // Two tangents so that (s, t, n) is right handed.
            let mut s = Vec3::ZERO;
            s[(axis + 1) % 3] = 1.0;
            let t = n.cross(s);
            let base = m.p.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                m.p.push(n + s * a + t * b);
                m.n.push(n);
                m.uv.push(Vec2::new(0.5 * (a + 1.0), 0.5 * (b + 1.0)));
            }
            m.tri.push([base, base + 1, base + 2]);
            m.tri.push([base, base + 2, base + 3]);
        }
    }
    m
}
