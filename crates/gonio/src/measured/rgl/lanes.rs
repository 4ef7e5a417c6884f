//! Chunk kernels of the `measured` (RGL) model for the batch path.
//!
//! Each query splits into geometry (folding, half vector, four angles and
//! their table coordinates, the sampling Jacobian) and table work (searches
//! and lookups in the warps of Dupuy & Jakob 2018). Both are straight-line
//! code over the chunk's lanes, compiled per SIMD variant by `simd_dispatch!`:
//! the geometry with a branch-free `atan2` ([`math::atan2`]), the table work with the lane
//! warps of `Marginal2D` (gathers, fixed-count searches) and the interleaved
//! [`RgbGrid`](crate::measured::rgb_grid::RgbGrid). The slice blend of the
//! incident angles is computed once per query and shared by the `vndf`,
//! `luminance` and `rgb` tables, keeping only the slices that can carry weight
//! (2 of 4 for an isotropic file). The scalar `eval`/`pdf`/`sample` of `Rgl`
//! stay the reference: `tests/batch_kernels.rs` checks these kernels against them.

use crate::measured::marginal::{LaneBlend, Lanes, UNIT};
use super::Rgl;
use crate::bsdf::Lobe;
use crate::simd::{math, Dirs, Mask, Rgbs, SampleLanes, LANES};
use std::f32::consts::{FRAC_PI_2, PI, TAU};

/// Per-lane angles of a query in table coordinates.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Angles {
    ok: Mask,
    phi_i: [f32; LANES],
    theta_i: [f32; LANES],
    /// Table coordinates of the conditioning direction (θ, φ) and of the microfacet normal.
    u_wi: [[f32; LANES]; 2],
    u_m: [[f32; LANES]; 2],
    /// pdf = p_vndf · p_lum / jac.
    jac: [f32; LANES],
}

impl Default for Angles {
    fn default() -> Angles {
        Angles { ok: [0.0; LANES], phi_i: [0.0; LANES], theta_i: [0.0; LANES], u_wi: [[0.0; LANES]; 2], u_m: [[0.0; LANES]; 2], jac: [0.0; LANES] }
    }
}

/// Mitsuba's `mulsign_neg`: `a` where `b` is negative (by its sign bit), else −a.
#[inline(always)]
fn mulsign_neg(a: f32, b: f32) -> f32 {
    if b.is_sign_negative() {
        a
    } else {
        -a
    }
}

/// Elevation of a unit vector; equal to the scalar path's 2·asin(|d − ẑ|/2), and as stable at the pole.
#[inline(always)]
fn elevation(x: f32, y: f32, z: f32) -> f32 {
    math::atan2((x * x + y * y).sqrt(), z)
}

#[inline(always)]
fn theta2u(t: f32) -> f32 {
    (t * (2.0 / PI)).sqrt()
}

#[inline(always)]
fn phi2u(p: f32) -> f32 {
    (p + PI) * (1.0 / TAU)
}

/// Geometry of (f, pdf) queries: `a` is the conditioning direction (our wo), `b` the other (our wi).
#[inline(always)]
fn pair_angles(reduction: i32, isotropic: bool, a: &Dirs, b: &Dirs, valid: &Mask, g: &mut Angles) {
    for i in 0..LANES {
        let (mut ax, mut ay, az) = (a.x[i], a.y[i], a.z[i]);
        let (mut bx, mut by, bz) = (b.x[i], b.y[i], b.z[i]);
        if reduction >= 2 {
            let sy = ay;
            let sx = if reduction == 4 { ax } else { sy };
            ax = mulsign_neg(ax, sx);
            ay = mulsign_neg(ay, sy);
            bx = mulsign_neg(bx, sx);
            by = mulsign_neg(by, sy);
        }
        let (hx, hy, hz) = (ax + bx, ay + by, az + bz);
        let inv = 1.0 / (hx * hx + hy * hy + hz * hz).sqrt();
        let (mx, my, mz) = (hx * inv, hy * inv, hz * inv);
        let theta_i = elevation(ax, ay, az);
        let phi_i = math::atan2(ay, ax);
        let theta_m = elevation(mx, my, mz);
        let phi_m = math::atan2(my, mx);
        let u_m0 = theta2u(theta_m);
        let u_m1 = phi2u(if isotropic { phi_m - phi_i } else { phi_m });
        let sin_m = (mx * mx + my * my).sqrt();
        let ok = valid[i] != 0.0 && az > 0.0 && bz > 0.0;
        g.ok[i] = if ok { 1.0 } else { 0.0 };
        g.phi_i[i] = phi_i;
        g.theta_i[i] = theta_i;
        g.u_wi[0][i] = theta2u(theta_i);
        g.u_wi[1][i] = phi2u(phi_i);
        g.u_m[0][i] = u_m0;
        g.u_m[1][i] = u_m1 - u_m1.floor();
        g.jac[i] = (2.0 * PI * PI * u_m0 * sin_m).max(1e-6) * 4.0 * (ax * mx + ay * my + az * mz);
    }
}

/// Geometry of `sample` queries: the folded `wo`, its angles, and the fold signs.
#[inline(always)]
fn sample_angles(reduction: i32, wo: &Dirs, valid: &Mask, g: &mut Angles, a: &mut Dirs, signs: &mut [[f32; LANES]; 2]) {
    for i in 0..LANES {
        let (mut ax, mut ay, az) = (wo.x[i], wo.y[i], wo.z[i]);
        let (mut sx, mut sy) = (-1.0f32, -1.0f32);
        if reduction >= 2 {
            sy = ay;
            sx = if reduction == 4 { ax } else { sy };
            ax = mulsign_neg(ax, sx);
            ay = mulsign_neg(ay, sy);
        }
        let theta_i = elevation(ax, ay, az);
        let phi_i = math::atan2(ay, ax);
        let ok = valid[i] != 0.0 && az > 0.0;
        g.ok[i] = if ok { 1.0 } else { 0.0 };
        g.phi_i[i] = phi_i;
        g.theta_i[i] = theta_i;
        g.u_wi[0][i] = theta2u(theta_i);
        g.u_wi[1][i] = phi2u(phi_i);
        a.x[i] = ax;
        a.y[i] = ay;
        a.z[i] = az;
        signs[0][i] = sx;
        signs[1][i] = sy;
    }
}

/// Table results of `sample` per lane, turned into records by [`sample_records`].
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Drawn {
    u_m: [[f32; LANES]; 2],
    /// p_vndf · p_lum, and the reflectance times cosine.
    pdf: [f32; LANES],
    spec: Rgbs,
}

impl Default for Drawn {
    fn default() -> Drawn {
        Drawn { u_m: [[0.0; LANES]; 2], pdf: [0.0; LANES], spec: Rgbs::default() }
    }
}

#[inline(always)]
fn sample_records(isotropic: bool, a: &Dirs, g: &Angles, signs: &[[f32; LANES]; 2], d: &Drawn, out: &mut SampleLanes) {
    for i in 0..LANES {
        let phi_m = (2.0 * d.u_m[1][i] - 1.0) * PI + if isotropic { g.phi_i[i] } else { 0.0 };
        let theta_m = d.u_m[0][i] * d.u_m[0][i] * FRAC_PI_2;
        let (sp, cp) = math::sincos(phi_m);
        let (st, ct) = math::sincos(theta_m);
        let (mx, my, mz) = (cp * st, sp * st, ct);
        let dot = mx * a.x[i] + my * a.y[i] + mz * a.z[i];
        let jac = (2.0 * PI * PI * d.u_m[0][i] * st).max(1e-6) * 4.0 * dot;
        let (wx, wy, wz) = (mx * (2.0 * dot) - a.x[i], my * (2.0 * dot) - a.y[i], mz * (2.0 * dot) - a.z[i]);
        let pdf = d.pdf[i] / jac;
        let (fx, fy, fz) = (d.spec.x[i] / pdf, d.spec.y[i] / pdf, d.spec.z[i] / pdf);
        let fin = (fx + fy + fz).abs() < f32::INFINITY && pdf < f32::INFINITY;
        let ok = g.ok[i] != 0.0 && wz > 0.0 && pdf > 0.0 && fin;
        let k = |v: f32| if ok { v } else { 0.0 };
        out.wi.x[i] = k(mulsign_neg(wx, signs[0][i]));
        out.wi.y[i] = k(mulsign_neg(wy, signs[1][i]));
        out.wi.z[i] = k(wz);
        out.weight.x[i] = k(fx);
        out.weight.y[i] = k(fy);
        out.weight.z[i] = k(fz);
        out.pdf[i] = k(pdf);
        out.lobe[i] = if ok { Lobe::GLOSSY_REFLECTION.0 } else { 0 };
        out.eta[i] = 1.0;
    }
}

/// (f·cos θ, pdf) queries of a chunk: geometry, the shared slice blend, and the `vndf` inverse.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Inverted<const N: usize> {
    g: Angles,
    b: LaneBlend<N>,
    sample: [Lanes; 2],
    vndf_pdf: Lanes,
}

impl<const N: usize> Default for Inverted<N> {
    fn default() -> Self {
        Inverted { g: Angles::default(), b: LaneBlend::default(), sample: [[0.0; LANES]; 2], vndf_pdf: [0.0; LANES] }
    }
}

#[inline(always)]
fn invert_pairs<const N: usize>(m: &Rgl, keep: [usize; 4], wi: &Dirs, wo: &Dirs, valid: &Mask, q: &mut Inverted<N>) {
    pair_angles(m.reduction, m.isotropic, wo, wi, valid, &mut q.g);
    m.vndf.blend_lanes(&q.g.phi_i, &q.g.theta_i, keep, &mut q.b);
    m.vndf.invert_lanes(&q.g.u_m, &q.b, &mut q.sample, &mut q.vndf_pdf);
}

/// The reflectance times cosine at warped positions `sample`, for the slices of `b`.
#[inline(always)]
fn spectrum<const N: usize>(m: &Rgl, sample: &[Lanes; 2], b: &LaneBlend<N>, u_m: &[Lanes; 2], u_wi: &[Lanes; 2], s: &mut [Lanes; 3]) {
    m.rgb.eval_lanes(sample, b, s);
    if m.jacobian {
        let (mut d, mut sigma) = ([0.0; LANES], [0.0; LANES]);
        m.ndf.eval_lanes(u_m, &UNIT, &mut d);
        m.sigma.eval_lanes(u_wi, &UNIT, &mut sigma);
        for i in 0..LANES {
            let k = d[i] / (4.0 * sigma[i]);
            for c in s.iter_mut() {
                c[i] *= k;
            }
        }
    }
}

#[inline(always)]
fn eval_kernel<const N: usize>(m: &Rgl, keep: [usize; 4], wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    let mut q = Inverted::<N>::default();
    invert_pairs(m, keep, wi, wo, valid, &mut q);
    let mut s = [[0.0; LANES]; 3];
    spectrum(m, &q.sample, &q.b, &q.g.u_m, &q.g.u_wi, &mut s);
    for i in 0..LANES {
        let ok = q.g.ok[i] != 0.0;
        let inv_cos = 1.0 / wi.z[i];
        out.x[i] = if ok { s[0][i] * inv_cos } else { 0.0 };
        out.y[i] = if ok { s[1][i] * inv_cos } else { 0.0 };
        out.z[i] = if ok { s[2][i] * inv_cos } else { 0.0 };
    }
}

#[inline(always)]
fn pdf_kernel<const N: usize>(m: &Rgl, keep: [usize; 4], wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    let mut q = Inverted::<N>::default();
    invert_pairs(m, keep, wi, wo, valid, &mut q);
    let mut lum = [0.0; LANES];
    m.luminance.eval_lanes(&q.sample, &q.b, &mut lum);
    for i in 0..LANES {
        out[i] = if q.g.ok[i] != 0.0 { q.vndf_pdf[i] * lum[i] / q.g.jac[i] } else { 0.0 };
    }
}

#[inline(always)]
fn sample_kernel<const N: usize>(m: &Rgl, keep: [usize; 4], wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    let mut g = Angles::default();
    let mut a = Dirs::default();
    let mut signs = [[0.0; LANES]; 2];
    sample_angles(m.reduction, wo, valid, &mut g, &mut a, &mut signs);
    let mut b = LaneBlend::<N>::default();
    m.vndf.blend_lanes(&g.phi_i, &g.theta_i, keep, &mut b);
    // Mitsuba passes (sample2.y, sample2.x) to the luminance warp.
    let (mut sample, mut lum_pdf) = ([[0.0; LANES]; 2], [0.0; LANES]);
    m.luminance.sample_lanes(&u.z, &u.y, &b, &mut sample, &mut lum_pdf);
    let mut d = Drawn::default();
    let mut vndf_pdf = [0.0; LANES];
    m.vndf.sample_lanes(&sample[0], &sample[1], &b, &mut d.u_m, &mut vndf_pdf);
    let mut s = [[0.0; LANES]; 3];
    spectrum(m, &sample, &b, &d.u_m, &g.u_wi, &mut s);
    for i in 0..LANES {
        d.pdf[i] = vndf_pdf[i] * lum_pdf[i];
        d.spec.x[i] = s[0][i];
        d.spec.y[i] = s[1][i];
        d.spec.z[i] = s[2][i];
    }
    sample_records(m.isotropic, &a, &g, &signs, &d, out);
}

/// Run `$kernel::<N>` for the number of live slices of the `vndf` blend, in the best SIMD variant.
macro_rules! by_slices {
    ($m:expr, $kernel:ident($($arg:expr),*)) => {{
        let (n, keep) = $m.vndf.live_slices();
        match n {
            4 => crate::simd_dispatch!($kernel::<4>($m, keep, $($arg),*)),
            2 => crate::simd_dispatch!($kernel::<2>($m, keep, $($arg),*)),
            _ => crate::simd_dispatch!($kernel::<1>($m, keep, $($arg),*)),
        }
    }};
}

impl Rgl {
    pub(super) fn eval_lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        by_slices!(self, eval_kernel(wi, wo, valid, out))
    }

    pub(super) fn pdf_lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        by_slices!(self, pdf_kernel(wi, wo, valid, out))
    }

    pub(super) fn sample_lanes(&self, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        by_slices!(self, sample_kernel(wo, u, valid, out))
    }
}
