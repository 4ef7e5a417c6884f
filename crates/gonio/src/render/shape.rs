//! Shapes: triangle meshes and analytic spheres; surface interactions with
//! Mitsuba's (u, v) parameterizations and dp/du tangents (the anisotropic
//! models' U axis); uniform area sampling (spheres: by solid angle).

use super::mesh::Mesh;
use super::transform::Transform;
use crate::bsdf::Bsdf;
use crate::geometry::{Frame, Vec2, Vec3};
use crate::sampling::{square_to_uniform_cone, square_to_uniform_sphere, square_to_uniform_triangle};
use std::f32::consts::{PI, TAU};
use std::sync::Arc;

#[derive(Debug)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
    /// Unit sphere (object space) to world, for (u, v) and tangents.
    pub to_world: Transform,
}

#[derive(Debug)]
pub enum Geometry {
    Mesh(Mesh),
    Sphere(Sphere),
}

#[derive(Debug)]
pub struct Shape {
    pub geom: Geometry,
    pub flip_normals: bool,
    pub bsdf: Arc<dyn Bsdf>,
    /// Index into the scene's emitters when this shape is an area light.
    pub emitter: Option<usize>,
    /// Cumulative triangle areas (for area sampling).
    pub cdf: Vec<f32>,
    pub area: f32,
    /// A mesh's triangles as a hit reads them (empty for a sphere).
    corners: Vec<Corners>,
}

/// What a hit reads of a triangle, in one place: its three vertices'
/// positions, shading normals and (u, v) (zero where the mesh has none).
/// One 96-byte record (two cache lines fetched at once) instead of the
/// index triple and then three vertices, two dependent cache misses per hit
/// (the surface interaction's main cost in the profile).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Corners {
    p: [Vec3; 3],
    n: [Vec3; 3],
    uv: [Vec2; 3],
}

/// A surface point seen from a ray.
#[derive(Clone, Copy, Debug)]
pub struct Interaction {
    pub p: Vec3,
    pub t: f32,
    /// Geometric normal (after flip_normals).
    pub ng: Vec3,
    /// Shading frame: n = shading normal, s along dp/du.
    pub frame: Frame,
    pub uv: Vec2,
    pub shape: usize,
}

/// A point sampled on a shape for light sampling.
#[derive(Clone, Copy, Debug)]
pub struct PositionSample {
    pub p: Vec3,
    pub n: Vec3,
    pub uv: Vec2,
    /// Density: per area unless `solid_angle`.
    pub pdf: f32,
    pub solid_angle: bool,
}

impl Shape {
    pub fn new(geom: Geometry, flip_normals: bool, bsdf: Arc<dyn Bsdf>) -> Shape {
        let mut s = Shape { geom, flip_normals, bsdf, emitter: None, cdf: vec![], area: 0.0, corners: vec![] };
        match &s.geom {
            Geometry::Mesh(m) => {
                s.corners = m
                    .tri
                    .iter()
                    .map(|t| {
                        let c = t.map(|i| i as usize);
                        Corners {
                            p: c.map(|i| m.p[i]),
                            n: c.map(|i| m.n.get(i).copied().unwrap_or(Vec3::ZERO)),
                            uv: c.map(|i| m.uv.get(i).copied().unwrap_or(Vec2::ZERO)),
                        }
                    })
                    .collect();
                let mut acc = 0f64;
                s.cdf = (0..m.tri.len()).map(|i| {
                    acc += m.area(i) as f64;
                    acc as f32
                }).collect();
                s.area = acc as f32;
            }
            Geometry::Sphere(sp) => s.area = 4.0 * PI * sp.radius * sp.radius,
        }
        s
    }

    /// Ray-sphere intersection (the nearest root in (0, tmax)).
    pub fn intersect_sphere(sp: &Sphere, o: Vec3, d: Vec3, tmax: f32) -> Option<f32> {
        // Solved in f64 around the centre: robust for large spheres far away.
        let oc = (o - sp.center).as_dvec3();
        let dd = d.as_dvec3();
        let a = dd.length_squared();
        let b = 2.0 * oc.dot(dd);
        let c = oc.length_squared() - (sp.radius as f64).powi(2);
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        let q = if b < 0.0 { -0.5 * (b - sq) } else { -0.5 * (b + sq) };
        let (mut t0, mut t1) = (q / a, c / q);
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        let tmin = 1e-5 * (sp.radius as f64).max(1.0);
        for t in [t0, t1] {
            if t > tmin && t < tmax as f64 {
                return Some(t as f32);
            }
        }
        None
    }

    /// Start loading what [`Shape::interaction`] reads of triangle `prim` (its 96-byte record: two cache lines).
    #[inline(always)]
    pub fn prefetch_hit(&self, prim: usize) {
        if let Some(c) = self.corners.get(prim) {
            let b = c as *const Corners as *const u8;
            for off in [0, 95] {
                // SAFETY: both offsets lie inside the record.
                super::prefetch(unsafe { &*b.add(off) });
            }
        }
    }

    /// The interaction at a hit: triangle `prim` with barycentrics (b1, b2), or the sphere.
    pub fn interaction(&self, shape: usize, prim: usize, b1: f32, b2: f32, p_ray: Vec3, t: f32) -> Interaction {
        let (p, mut ng, mut ns, uv, dpdu) = match &self.geom {
            Geometry::Mesh(m) => {
                let c = &self.corners[prim];
                let b0 = 1.0 - b1 - b2;
                let [p0, p1, p2] = c.p;
                let p = p0 * b0 + p1 * b1 + p2 * b2;
                let (dp0, dp1) = (p1 - p0, p2 - p0);
                let ng = dp0.cross(dp1).normalize_or_zero();
                let (uv, mut dpdu) = if m.uv.is_empty() {
                    (Vec2::new(b1, b2), dp0)
                } else {
                    let [t0, t1, t2] = c.uv;
                    let uv = t0 * b0 + t1 * b1 + t2 * b2;
                    let (du0, du1) = (t1 - t0, t2 - t0);
                    let det = du0.x * du1.y - du0.y * du1.x;
                    let dpdu = if det.abs() > 1e-12 { (dp0 * du1.y - dp1 * du0.y) / det } else { dp0 };
                    (uv, dpdu)
                };
                if !dpdu.is_finite() {
                    dpdu = dp0;
                }
                let ns = if m.n.is_empty() {
                    ng
                } else {
                    let n = (c.n[0] * b0 + c.n[1] * b1 + c.n[2] * b2).normalize_or_zero();
                    if n == Vec3::ZERO { ng } else { n }
                };
                (p, ng, ns, uv, dpdu)
            }
            Geometry::Sphere(sp) => {
                let mut n = (p_ray - sp.center).normalize_or_zero();
                if n == Vec3::ZERO {
                    n = Vec3::Z;
                }
                let p = sp.center + n * sp.radius;
                let local = sp.to_world.inv_vector(n * sp.radius).normalize_or_zero();
                let mut phi = local.y.atan2(local.x);
                if phi < 0.0 {
                    phi += TAU;
                }
                let theta = local.z.clamp(-1.0, 1.0).acos();
                let uv = Vec2::new(phi / TAU, theta / PI);
                let mut dpdu = sp.to_world.vector(Vec3::new(-local.y, local.x, 0.0));
                if dpdu.length_squared() < 1e-12 {
                    dpdu = sp.to_world.vector(Vec3::X);
                }
                (p, n, n, uv, dpdu)
            }
        };
        if self.flip_normals {
            ng = -ng;
            ns = -ns;
        }
        let frame = Frame::from_normal_tangent(ns, dpdu);
        Interaction { p, t, ng, frame, uv, shape }
    }

    /// A point on the shape for a light-sample toward `ref_p`.
    pub fn sample_position(&self, ref_p: Vec3, u: Vec2) -> Option<PositionSample> {
        match &self.geom {
            Geometry::Mesh(_) => {
                if !(self.area > 0.0) {
                    return None;
                }
                // Choose a triangle by area, reuse the remainder of u.x.
                let x = u.x * self.area;
                let i = self.cdf.partition_point(|&c| c <= x).min(self.cdf.len() - 1);
                let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
                let w = self.cdf[i] - lo;
                let ux = if w > 0.0 { ((x - lo) / w).clamp(0.0, 1.0 - f32::EPSILON) } else { 0.5 };
                let b = square_to_uniform_triangle(Vec2::new(ux, u.y));
                let it = self.interaction(usize::MAX, i, b.x, b.y, Vec3::ZERO, 0.0);
                Some(PositionSample { p: it.p, n: it.ng, uv: it.uv, pdf: 1.0 / self.area, solid_angle: false })
            }
            Geometry::Sphere(sp) => {
                let dc = sp.center - ref_p;
                let dist2 = dc.length_squared();
                let r2 = sp.radius * sp.radius;
                if dist2 > r2 * 1.0001 && !self.flip_normals {
                    // Outside: sample the cone of directions the sphere subtends.
                    let sin2_max = r2 / dist2;
                    let cos_max = (1.0 - sin2_max).max(0.0).sqrt();
                    let frame = Frame::from_normal(dc / dist2.sqrt());
                    let d = frame.to_world(square_to_uniform_cone(u, cos_max));
                    let t = Shape::intersect_sphere(sp, ref_p, d, f32::INFINITY).unwrap_or_else(|| dc.dot(d));
                    let p = ref_p + d * t;
                    let n = (p - sp.center).normalize_or_zero();
                    let it = self.interaction(usize::MAX, 0, 0.0, 0.0, p, 0.0);
                    let pdf = 1.0 / (TAU * (1.0 - cos_max));
                    Some(PositionSample { p: sp.center + n * sp.radius, n: it.ng, uv: it.uv, pdf, solid_angle: true })
                } else {
                    let n = square_to_uniform_sphere(u);
                    let it = self.interaction(usize::MAX, 0, 0.0, 0.0, sp.center + n * sp.radius, 0.0);
                    Some(PositionSample { p: it.p, n: it.ng, uv: it.uv, pdf: 1.0 / self.area, solid_angle: false })
                }
            }
        }
    }

    /// Solid-angle density of `sample_position` from `ref_p` hitting `p` (normal `n`).
    pub fn pdf_direction(&self, ref_p: Vec3, p: Vec3, n: Vec3) -> f32 {
        if let Geometry::Sphere(sp) = &self.geom {
            let dist2 = (sp.center - ref_p).length_squared();
            let r2 = sp.radius * sp.radius;
            if dist2 > r2 * 1.0001 && !self.flip_normals {
                let cos_max = (1.0 - r2 / dist2).max(0.0).sqrt();
                return 1.0 / (TAU * (1.0 - cos_max));
            }
        }
        let d = p - ref_p;
        let dist2 = d.length_squared();
        let cos = (n.dot(d) / dist2.sqrt()).abs();
        if cos <= 0.0 || self.area <= 0.0 {
            return 0.0;
        }
        dist2 / (cos * self.area)
    }
}
