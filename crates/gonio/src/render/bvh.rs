//! A bounding volume hierarchy over triangles: binned surface area
//! heuristic build (Wald 2007, "On fast construction of SAH-based bounding
//! volume hierarchies"; pbrt-v4 §7.3), flattened depth-first, traversed near
//! child first; Möller–Trumbore triangle tests on precomputed edges.
//!
//! The project's own (some 250 lines) rather than a crate: it needs nothing
//! but triangles, builds 10⁶ triangles in well under a second on two cores,
//! and keeps the hit record (barycentrics, primitive ids) in gonio's types.

use super::ray::Ray;
use crate::geometry::Vec3;

#[derive(Clone, Copy, Debug)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }
    pub fn area(&self) -> f32 {
        let d = (self.max - self.min).max(Vec3::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
}

/// A triangle as the traversal reads it.
#[derive(Clone, Copy, Debug)]
pub struct Tri {
    pub v0: Vec3,
    pub e1: Vec3,
    pub e2: Vec3,
    pub shape: u32,
    pub prim: u32,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    min: Vec3,
    /// Leaf: first triangle; interior: index of the second child (the first follows this node).
    offset: u32,
    max: Vec3,
    /// Leaf: triangle count (> 0); interior: 0.
    count: u16,
    axis: u16,
}

#[derive(Clone, Copy, Debug)]
pub struct TriHit {
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
    pub shape: u32,
    pub prim: u32,
}

#[derive(Debug, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    pub tris: Vec<Tri>,
}

const BINS: usize = 16;
const LEAF: usize = 4;

impl Bvh {
    pub fn build(tris: Vec<Tri>) -> Bvh {
        if tris.is_empty() {
            return Bvh::default();
        }
        let bounds: Vec<Aabb> = tris
            .iter()
            .map(|t| {
                let mut b = Aabb::EMPTY;
                b.grow(t.v0);
                b.grow(t.v0 + t.e1);
                b.grow(t.v0 + t.e2);
                b
            })
            .collect();
        let centroids: Vec<Vec3> = bounds.iter().map(|b| (b.min + b.max) * 0.5).collect();
        let mut idx: Vec<u32> = (0..tris.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF + 1);
        build_rec(&mut nodes, &mut idx, 0, &bounds, &centroids);
        let tris = idx.iter().map(|&i| tris[i as usize]).collect();
        Bvh { nodes, tris }
    }

    pub fn bounds(&self) -> Aabb {
        self.nodes.first().map(|n| Aabb { min: n.min, max: n.max }).unwrap_or(Aabb::EMPTY)
    }

    /// The closest hit with t in (0, ray.tmax); with `any`, the first found.
    pub fn intersect(&self, ray: &Ray, any: bool) -> Option<TriHit> {
        if self.nodes.is_empty() {
            return None;
        }
        let inv = Vec3::ONE / ray.d;
        let neg = [inv.x < 0.0, inv.y < 0.0, inv.z < 0.0];
        let mut tmax = ray.tmax;
        let mut best: Option<TriHit> = None;
        let mut stack = [0u32; 64];
        let mut sp = 0usize;
        let mut ni = 0usize;
        loop {
            let n = &self.nodes[ni];
            if slab(n.min, n.max, ray.o, inv, tmax) {
                if n.count > 0 {
                    for k in n.offset as usize..n.offset as usize + n.count as usize {
                        let tri = &self.tris[k];
                        if let Some((t, b1, b2)) = intersect_tri(tri, ray, tmax) {
                            tmax = t;
                            best = Some(TriHit { t, b1, b2, shape: tri.shape, prim: tri.prim });
                            if any {
                                return best;
                            }
                        }
                    }
                } else {
                    // Near child first: push the far one.
                    let (near, far) = if neg[n.axis as usize] { (n.offset as usize, ni + 1) } else { (ni + 1, n.offset as usize) };
                    stack[sp] = far as u32;
                    sp += 1;
                    ni = near;
                    continue;
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            ni = stack[sp] as usize;
        }
        best
    }
}

#[inline]
fn slab(min: Vec3, max: Vec3, o: Vec3, inv: Vec3, tmax: f32) -> bool {
    let t0 = (min - o) * inv;
    let t1 = (max - o) * inv;
    let tn = t0.min(t1).max_element().max(0.0);
    let tf = t0.max(t1).min_element().min(tmax);
    tn <= tf
}

#[inline]
pub fn intersect_tri(tri: &Tri, ray: &Ray, tmax: f32) -> Option<(f32, f32, f32)> {
    let pv = ray.d.cross(tri.e2);
    let det = tri.e1.dot(pv);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let tv = ray.o - tri.v0;
    let b1 = tv.dot(pv) * inv;
    if !(0.0..=1.0).contains(&b1) {
        return None;
    }
    let qv = tv.cross(tri.e1);
    let b2 = ray.d.dot(qv) * inv;
    if b2 < 0.0 || b1 + b2 > 1.0 {
        return None;
    }
    let t = tri.e2.dot(qv) * inv;
    (t > 0.0 && t < tmax).then_some((t, b1, b2))
}

fn build_rec(nodes: &mut Vec<Node>, idx: &mut [u32], first: u32, bounds: &[Aabb], cent: &[Vec3]) -> usize {
    let mut bb = Aabb::EMPTY;
    let mut cb = Aabb::EMPTY;
    for &i in idx.iter() {
        bb = bb.union(&bounds[i as usize]);
        cb.grow(cent[i as usize]);
    }
    let me = nodes.len();
    nodes.push(Node { min: bb.min, max: bb.max, offset: first, count: idx.len() as u16, axis: 0 });
    if idx.len() <= LEAF {
        return me;
    }
    let ext = cb.max - cb.min;
    let axis = if ext.x >= ext.y && ext.x >= ext.z { 0 } else if ext.y >= ext.z { 1 } else { 2 };
    let mut mid = idx.len() / 2;
    if ext[axis] > 0.0 {
        // Binned SAH along the widest centroid axis.
        let lo = cb.min[axis];
        let scale = BINS as f32 / ext[axis];
        let bin_of = |i: u32| (((cent[i as usize][axis] - lo) * scale) as usize).min(BINS - 1);
        let mut bins = [(Aabb::EMPTY, 0usize); BINS];
        for &i in idx.iter() {
            let b = &mut bins[bin_of(i)];
            b.0 = b.0.union(&bounds[i as usize]);
            b.1 += 1;
        }
        let mut right_area = [0f32; BINS];
        let mut right_count = [0usize; BINS];
        let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
        for k in (1..BINS).rev() {
            acc = acc.union(&bins[k].0);
            cnt += bins[k].1;
            right_area[k] = acc.area();
            right_count[k] = cnt;
        }
        let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
        let mut best = (f32::INFINITY, 0);
        for k in 1..BINS {
            acc = acc.union(&bins[k - 1].0);
            cnt += bins[k - 1].1;
            if cnt == 0 || right_count[k] == 0 {
                continue;
            }
            let cost = acc.area() * cnt as f32 + right_area[k] * right_count[k] as f32;
            if cost < best.0 {
                best = (cost, k);
            }
        }
        let leaf_cost = bb.area() * idx.len() as f32;
        // Traversal cost ~ one triangle test per unit of area-weighted count.
        if best.1 == 0 || (best.0 + bb.area() >= leaf_cost && idx.len() <= 16) {
            if best.1 == 0 {
                idx.sort_unstable_by(|a, b| cent[*a as usize][axis].total_cmp(&cent[*b as usize][axis]));
            } else {
                return me;
            }
        } else {
            let split = best.1;
            let mut l = 0;
            for k in 0..idx.len() {
                if bin_of(idx[k]) < split {
                    idx.swap(k, l);
                    l += 1;
                }
            }
            mid = l;
        }
    }
    if mid == 0 || mid == idx.len() {
        mid = idx.len() / 2;
    }
    nodes[me].count = 0;
    nodes[me].axis = axis as u16;
    let (left, right) = idx.split_at_mut(mid);
    build_rec(nodes, left, first, bounds, cent);
    let r = build_rec(nodes, right, first + mid as u32, bounds, cent);
    nodes[me].offset = r as u32;
    me
}
