//! The `measured` (RGL) model's formulas, written once over `W` lanes: the
//! chunk kernels of the batch path (`W` = [`LANES`], compiled per SIMD
//! variant) and the scalar `eval`/`pdf`/`sample` (`W` = 1).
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
//! (2 of 4 for an isotropic file). The Mitsuba cross-checks
//! (tests/test_measured.py) test this one formulation; `tests/batch_kernels.rs`
//! holds the chunk instance, in every SIMD variant, to the one-lane instance.

use super::Rgl;
use crate::bsdf::{Lobe, Sample};
use crate::color::Rgb;
use crate::geometry::Vec3;
use crate::measured::marginal::{LaneBlend, Lanes};
use crate::simd::{math, Dirs, Mask, Rgbs, SampleLanes, LANES};
use std::f32::consts::{FRAC_PI_2, PI, TAU};

/// Per-lane angles of a query in table coordinates.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Angles<const W: usize> {
    ok: Mask<W>,
    phi_i: [f32; W],
    theta_i: [f32; W],
    /// Table coordinates of the conditioning direction (θ, φ) and of the microfacet normal.
    u_wi: [[f32; W]; 2],
    u_m: [[f32; W]; 2],
    /// pdf = p_vndf · p_lum / jac.
    jac: [f32; W],
}

impl<const W: usize> Default for Angles<W> {
    fn default() -> Angles<W> {
        Angles { ok: [0.0; W], phi_i: [0.0; W], theta_i: [0.0; W], u_wi: [[0.0; W]; 2], u_m: [[0.0; W]; 2], jac: [0.0; W] }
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

/// Elevation of a unit vector (Mitsuba's 2·asin(|d − ẑ|/2) in value, and as stable at the pole).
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
fn pair_angles<const W: usize>(reduction: i32, isotropic: bool, a: &Dirs<W>, b: &Dirs<W>, valid: &Mask<W>, g: &mut Angles<W>) {
    for i in 0..W {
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
fn sample_angles<const W: usize>(reduction: i32, wo: &Dirs<W>, valid: &Mask<W>, g: &mut Angles<W>, a: &mut Dirs<W>, signs: &mut [[f32; W]; 2]) {
    for i in 0..W {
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
struct Drawn<const W: usize> {
    u_m: [[f32; W]; 2],
    /// p_vndf · p_lum, and the reflectance times cosine.
    pdf: [f32; W],
    spec: Rgbs<W>,
}

impl<const W: usize> Default for Drawn<W> {
    fn default() -> Drawn<W> {
        Drawn { u_m: [[0.0; W]; 2], pdf: [0.0; W], spec: Rgbs::default() }
    }
}

#[inline(always)]
fn sample_records<const W: usize>(isotropic: bool, a: &Dirs<W>, g: &Angles<W>, signs: &[[f32; W]; 2], d: &Drawn<W>, out: &mut SampleLanes<W>) {
    for i in 0..W {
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

/// (f·cos θ, pdf) queries: geometry, the shared slice blend, and the `vndf` inverse.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Inverted<const N: usize, const W: usize> {
    g: Angles<W>,
    b: LaneBlend<N, W>,
    sample: [Lanes<W>; 2],
    vndf_pdf: Lanes<W>,
}

impl<const N: usize, const W: usize> Default for Inverted<N, W> {
    fn default() -> Self {
        Inverted { g: Angles::default(), b: LaneBlend::default(), sample: [[0.0; W]; 2], vndf_pdf: [0.0; W] }
    }
}

#[inline(always)]
fn invert_pairs<const N: usize, const W: usize>(m: &Rgl, keep: [usize; 4], wi: &Dirs<W>, wo: &Dirs<W>, valid: &Mask<W>, q: &mut Inverted<N, W>) {
    pair_angles(m.reduction, m.isotropic, wo, wi, valid, &mut q.g);
    m.vndf.blend_lanes(&q.g.phi_i, &q.g.theta_i, keep, &mut q.b);
    m.vndf.invert_lanes(&q.g.u_m, &q.b, &mut q.sample, &mut q.vndf_pdf);
}

/// The reflectance times cosine at warped positions `sample`, for the slices of `b`:
/// rgb(sample) · D(u_m) / (4 σ(u_wi)) where the file asks for the Jacobian.
#[inline(always)]
fn spectrum<const N: usize, const W: usize>(m: &Rgl, sample: &[Lanes<W>; 2], b: &LaneBlend<N, W>, u_m: &[Lanes<W>; 2], u_wi: &[Lanes<W>; 2], s: &mut [Lanes<W>; 3]) {
    m.rgb.eval_lanes(sample, b, s);
    if m.jacobian {
        let (mut d, mut sigma) = ([0.0; W], [0.0; W]);
        m.ndf.eval_lanes(u_m, &LaneBlend::UNIT, &mut d);
        m.sigma.eval_lanes(u_wi, &LaneBlend::UNIT, &mut sigma);
        for i in 0..W {
            let k = d[i] / (4.0 * sigma[i]);
            for c in s.iter_mut() {
                c[i] *= k;
            }
        }
    }
}

/// f (with `F`) and the density of `sample` (with `P`) of pairs (wi, wo).
#[inline(always)]
fn eval_pdf_kernel<const N: usize, const W: usize, const F: bool, const P: bool>(
    m: &Rgl,
    keep: [usize; 4],
    wi: &Dirs<W>,
    wo: &Dirs<W>,
    valid: &Mask<W>,
    f: &mut Rgbs<W>,
    pdf: &mut [f32; W],
) {
    let mut q = Inverted::<N, W>::default();
    invert_pairs(m, keep, wi, wo, valid, &mut q);
    if F {
        let mut s = [[0.0; W]; 3];
        spectrum(m, &q.sample, &q.b, &q.g.u_m, &q.g.u_wi, &mut s);
        for i in 0..W {
            let ok = q.g.ok[i] != 0.0;
            let inv_cos = 1.0 / wi.z[i];
            f.x[i] = if ok { s[0][i] * inv_cos } else { 0.0 };
            f.y[i] = if ok { s[1][i] * inv_cos } else { 0.0 };
            f.z[i] = if ok { s[2][i] * inv_cos } else { 0.0 };
        }
    }
    if P {
        let mut lum = [0.0; W];
        m.luminance.eval_lanes(&q.sample, &q.b, &mut lum);
        for i in 0..W {
            pdf[i] = if q.g.ok[i] != 0.0 { q.vndf_pdf[i] * lum[i] / q.g.jac[i] } else { 0.0 };
        }
    }
}

/// Draw wi for each lane's wo through the luminance and vndf warps.
#[inline(always)]
fn sample_kernel<const N: usize, const W: usize>(m: &Rgl, keep: [usize; 4], wo: &Dirs<W>, u: &Dirs<W>, valid: &Mask<W>, out: &mut SampleLanes<W>) {
    let mut g = Angles::default();
    let mut a = Dirs::default();
    let mut signs = [[0.0; W]; 2];
    sample_angles(m.reduction, wo, valid, &mut g, &mut a, &mut signs);
    let mut b = LaneBlend::<N, W>::default();
    m.vndf.blend_lanes(&g.phi_i, &g.theta_i, keep, &mut b);
    // Mitsuba passes (sample2.y, sample2.x) to the luminance warp.
    let (mut sample, mut lum_pdf) = ([[0.0; W]; 2], [0.0; W]);
    m.luminance.sample_lanes(&u.z, &u.y, &b, &mut sample, &mut lum_pdf);
    let mut d = Drawn::default();
    let mut vndf_pdf = [0.0; W];
    m.vndf.sample_lanes(&sample[0], &sample[1], &b, &mut d.u_m, &mut vndf_pdf);
    let mut s = [[0.0; W]; 3];
    spectrum(m, &sample, &b, &d.u_m, &g.u_wi, &mut s);
    for i in 0..W {
        d.pdf[i] = vndf_pdf[i] * lum_pdf[i];
        d.spec.x[i] = s[0][i];
        d.spec.y[i] = s[1][i];
        d.spec.z[i] = s[2][i];
    }
    sample_records(m.isotropic, &a, &g, &signs, &d, out);
}

/// Run `$kernel::<N, ..>` for the number of live slices of the `vndf` blend
/// (in the best SIMD variant with `dispatch`).
macro_rules! by_slices {
    (dispatch $m:expr, $kernel:ident::<$($c:tt),*>($($arg:expr),*)) => {{
        let (n, keep) = $m.vndf.live_slices();
        match n {
            4 => crate::simd_dispatch!($kernel::<4, $($c),*>($m, keep, $($arg),*)),
            2 => crate::simd_dispatch!($kernel::<2, $($c),*>($m, keep, $($arg),*)),
            _ => crate::simd_dispatch!($kernel::<1, $($c),*>($m, keep, $($arg),*)),
        }
    }};
    ($m:expr, $kernel:ident::<$($c:tt),*>($($arg:expr),*)) => {{
        let (n, keep) = $m.vndf.live_slices();
        match n {
            4 => $kernel::<4, $($c),*>($m, keep, $($arg),*),
            2 => $kernel::<2, $($c),*>($m, keep, $($arg),*),
            _ => $kernel::<1, $($c),*>($m, keep, $($arg),*),
        }
    }};
}

impl Rgl {
    pub(super) fn eval_lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut Rgbs) {
        by_slices!(dispatch self, eval_pdf_kernel::<LANES, true, false>(wi, wo, valid, out, &mut [0.0; LANES]))
    }

    pub(super) fn pdf_lanes(&self, wi: &Dirs, wo: &Dirs, valid: &Mask, _n: usize, out: &mut [f32; LANES]) {
        by_slices!(dispatch self, eval_pdf_kernel::<LANES, false, true>(wi, wo, valid, &mut Rgbs::default(), out))
    }

    pub(super) fn sample_lanes(&self, wo: &Dirs, u: &Dirs, valid: &Mask, _n: usize, out: &mut SampleLanes) {
        by_slices!(dispatch self, sample_kernel::<LANES>(wo, u, valid, out))
    }

    /// (f(wi, wo), pdf) of one pair, as wanted: the one-lane instance.
    pub(super) fn eval_pdf_one<const F: bool, const P: bool>(&self, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        let (mut f, mut pdf) = (Rgbs::<1>::default(), [0.0]);
        by_slices!(self, eval_pdf_kernel::<1, F, P>(&Dirs::one(wi), &Dirs::one(wo), &[1.0], &mut f, &mut pdf));
        (f.get(0), pdf[0])
    }

    /// A sample for one `wo`: the one-lane instance.
    pub(super) fn sample_one(&self, wo: Vec3, u: Vec3) -> Option<Sample> {
        let mut s = SampleLanes::<1>::default();
        by_slices!(self, sample_kernel::<1>(&Dirs::one(wo), &Dirs::one(u), &[1.0], &mut s));
        (s.lobe[0] != 0).then(|| Sample { wi: s.wi.get(0), weight: s.weight.get(0), pdf: s.pdf[0], lobe: Lobe(s.lobe[0]), eta: s.eta[0] })
    }
}
