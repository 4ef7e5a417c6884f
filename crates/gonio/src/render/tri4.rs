//! Four triangles tested against a ray at once: Möller–Trumbore (1997) on
//! precomputed edges, in structure-of-arrays form, with the same operations
//! in the same order as the one-triangle test [`super::bvh::intersect_tri`]
//! (so both give the same hits to the last bit). Unused lanes hold
//! degenerate triangles (zero edges), which the determinant test rejects.
//! Where the walk runs its AVX2 instance, a leaf of two packets is tested in
//! one eight-lane register ([`avx2::intersect_pair`]).

use super::bvh::{Tri, TriHit};
use super::ray::Ray;
use glam::{BVec4A, Vec4};

/// A ray with each coordinate splat across the four lanes.
#[derive(Clone, Copy, Debug)]
pub struct Ray4 {
    o: [Vec4; 3],
    d: [Vec4; 3],
}

impl Ray4 {
    pub fn new(r: &Ray) -> Ray4 {
        Ray4 {
            o: [Vec4::splat(r.o.x), Vec4::splat(r.o.y), Vec4::splat(r.o.z)],
            d: [Vec4::splat(r.d.x), Vec4::splat(r.d.y), Vec4::splat(r.d.z)],
        }
    }
}

#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub struct Tri4 {
    v0: [Vec4; 3],
    e1: [Vec4; 3],
    e2: [Vec4; 3],
    shape: [u32; 4],
    prim: [u32; 4],
}

#[inline(always)]
fn cross(a: &[Vec4; 3], b: &[Vec4; 3]) -> [Vec4; 3] {
    [a[1] * b[2] - b[1] * a[2], a[2] * b[0] - b[2] * a[0], a[0] * b[1] - b[0] * a[1]]
}

#[inline(always)]
fn dot(a: &[Vec4; 3], b: &[Vec4; 3]) -> Vec4 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Of the lanes set in `bits` (at least one), the one with the smallest `t`; the lowest on a tie.
#[inline(always)]
fn closest_lane(mut bits: u32, t: &[f32]) -> usize {
    let mut k = bits.trailing_zeros() as usize;
    bits &= bits - 1;
    while bits != 0 {
        let j = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        if t[j] < t[k] {
            k = j;
        }
    }
    k
}

impl Tri4 {
    /// Up to four triangles; missing lanes are degenerate.
    pub fn new<'a>(tris: impl Iterator<Item = &'a Tri>) -> Tri4 {
        let mut p = Tri4 { v0: [Vec4::ZERO; 3], e1: [Vec4::ZERO; 3], e2: [Vec4::ZERO; 3], shape: [u32::MAX; 4], prim: [u32::MAX; 4] };
        for (k, t) in tris.take(4).enumerate() {
            for a in 0..3 {
                p.v0[a][k] = t.v0[a];
                p.e1[a][k] = t.e1[a];
                p.e2[a][k] = t.e2[a];
            }
            p.shape[k] = t.shape;
            p.prim[k] = t.prim;
        }
        p
    }

    /// The closest of the four hits with t in (0, tmax).
    #[inline]
    pub fn intersect(&self, r: &Ray4, tmax: f32) -> Option<TriHit> {
        let pv = cross(&r.d, &self.e2);
        let det = dot(&self.e1, &pv);
        let mut ok: BVec4A = det.cmpne(Vec4::ZERO) & det.is_finite_mask();
        let inv = Vec4::ONE / det;
        let tv = [r.o[0] - self.v0[0], r.o[1] - self.v0[1], r.o[2] - self.v0[2]];
        let b1 = dot(&tv, &pv) * inv;
        ok &= b1.cmpge(Vec4::ZERO) & b1.cmple(Vec4::ONE);
        let qv = cross(&tv, &self.e1);
        let b2 = dot(&r.d, &qv) * inv;
        ok &= b2.cmpge(Vec4::ZERO) & (b1 + b2).cmple(Vec4::ONE);
        let t = dot(&self.e2, &qv) * inv;
        ok &= t.cmpgt(Vec4::ZERO) & t.cmplt(Vec4::splat(tmax));
        let bits = ok.bitmask();
        if bits == 0 {
            return None;
        }
        let ta = t.to_array();
        let k = closest_lane(bits, &ta);
        Some(TriHit { t: ta[k], b1: b1[k], b2: b2[k], shape: self.shape[k], prim: self.prim[k] })
    }
}

/// Two packets (eight triangles) in one AVX register, for leaves of two
/// packets when the walk runs its AVX2 instance: [`Tri4::intersect`]'s
/// operations lane for lane (no FMA contraction), so the same hits to the
/// last bit; the closest of the eight, the lowest lane on a tie, is the hit
/// the two packets tested one after the other give.
#[cfg(target_arch = "x86_64")]
pub mod avx2 {
    use super::{Tri4, TriHit};
    use crate::render::ray::Ray;
    use glam::Vec4;
    use std::arch::x86_64::*;

    /// # Safety
    /// The processor must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub unsafe fn intersect_pair(a: &Tri4, b: &Tri4, ray: &Ray, tmax: f32) -> Option<TriHit> {
        // Packet `a` in the low four lanes, `b` in the high four.
        let ld = |x: &Vec4, y: &Vec4| _mm256_set_m128(__m128::from(*y), __m128::from(*x));
        let ld3 = |x: &[Vec4; 3], y: &[Vec4; 3]| [ld(&x[0], &y[0]), ld(&x[1], &y[1]), ld(&x[2], &y[2])];
        let (v0, e1, e2) = (ld3(&a.v0, &b.v0), ld3(&a.e1, &b.e1), ld3(&a.e2, &b.e2));
        let o = [_mm256_set1_ps(ray.o.x), _mm256_set1_ps(ray.o.y), _mm256_set1_ps(ray.o.z)];
        let d = [_mm256_set1_ps(ray.d.x), _mm256_set1_ps(ray.d.y), _mm256_set1_ps(ray.d.z)];
        let (mul, sub, add) = (|x, y| _mm256_mul_ps(x, y), |x, y| _mm256_sub_ps(x, y), |x, y| _mm256_add_ps(x, y));
        let cross = |p: &[__m256; 3], q: &[__m256; 3]| {
            [sub(mul(p[1], q[2]), mul(q[1], p[2])), sub(mul(p[2], q[0]), mul(q[2], p[0])), sub(mul(p[0], q[1]), mul(q[0], p[1]))]
        };
        let dot = |p: &[__m256; 3], q: &[__m256; 3]| add(add(mul(p[0], q[0]), mul(p[1], q[1])), mul(p[2], q[2]));
        let (zero, one) = (_mm256_setzero_ps(), _mm256_set1_ps(1.0));
        let pv = cross(&d, &e2);
        let det = dot(&e1, &pv);
        let abs = _mm256_andnot_ps(_mm256_set1_ps(-0.0), det);
        let mut ok = _mm256_and_ps(_mm256_cmp_ps::<_CMP_NEQ_UQ>(det, zero), _mm256_cmp_ps::<_CMP_LT_OQ>(abs, _mm256_set1_ps(f32::INFINITY)));
        let inv = _mm256_div_ps(one, det);
        let tv = [sub(o[0], v0[0]), sub(o[1], v0[1]), sub(o[2], v0[2])];
        let b1 = mul(dot(&tv, &pv), inv);
        ok = _mm256_and_ps(ok, _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(b1, zero), _mm256_cmp_ps::<_CMP_LE_OQ>(b1, one)));
        let qv = cross(&tv, &e1);
        let b2 = mul(dot(&d, &qv), inv);
        ok = _mm256_and_ps(ok, _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(b2, zero), _mm256_cmp_ps::<_CMP_LE_OQ>(add(b1, b2), one)));
        let t = mul(dot(&e2, &qv), inv);
        ok = _mm256_and_ps(ok, _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(t, zero), _mm256_cmp_ps::<_CMP_LT_OQ>(t, _mm256_set1_ps(tmax))));
        let bits = _mm256_movemask_ps(ok) as u32;
        if bits == 0 {
            return None;
        }
        let (mut ta, mut b1a, mut b2a) = ([0f32; 8], [0f32; 8], [0f32; 8]);
        _mm256_storeu_ps(ta.as_mut_ptr(), t);
        _mm256_storeu_ps(b1a.as_mut_ptr(), b1);
        _mm256_storeu_ps(b2a.as_mut_ptr(), b2);
        let k = super::closest_lane(bits, &ta);
        let p = if k < 4 { a } else { b };
        Some(TriHit { t: ta[k], b1: b1a[k], b2: b2a[k], shape: p.shape[k & 3], prim: p.prim[k & 3] })
    }
}
