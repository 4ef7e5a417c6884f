//! Branch-free per-lane forms of the microfacet pieces of [`crate::microfacet`]
//! (Beckmann and GGX D, Smith G1 and Λ, separable and height-correlated G,
//! visible-normal and D·cos θm sampling), for chunk kernels.
//!
//! [`MfLanes`] takes a [`Microfacet`]'s constants once (1/α, α², the D
//! normalization); its methods are `#[inline(always)]` and use selects only,
//! so a `for i in 0..LANES` loop that calls them vectorizes under
//! [`crate::simd_dispatch!`]. Kernels are monomorphized on the distribution,
//! the sampling strategy and the G form with [`MfLanes::fixed`], so the
//! unused branches fold away instead of being computed and discarded.
//!
//! The formulas are the scalar ones, in the same order of operations where
//! it matters (the scalar code, Mitsuba 3's `microfacet.h`, is the
//! reference and the tests compare against it): Walter et al. 2007 (D,
//! Beckmann G1, D·cos sampling), Heitz 2014 (Λ, height-correlated G),
//! Heitz & d'Eon 2014 and Heitz 2017/2018 (visible normals of GGX), Jakob
//! 2014 (visible normals of Beckmann).

use crate::geometry::Vec3;
use crate::microfacet::{Distribution, Microfacet};
use crate::simd::math;
use std::f32::consts::PI;

/// A microfacet distribution's constants for lane kernels.
#[derive(Clone, Copy, Debug)]
pub struct MfLanes {
    pub ggx: bool,
    pub visible: bool,
    pub height_correlated: bool,
    pub isotropic: bool,
    pub alpha_u: f32,
    pub alpha_v: f32,
    inv_alpha_u: f32,
    inv_alpha_v: f32,
    /// 1 / (π αu αv).
    d_norm: f32,
    /// αv / αu, for the anisotropic azimuth of D·cos sampling.
    ratio: f32,
}

/// The three compile-time choices of a kernel: (GGX, visible normals, height-correlated G).
pub type Variant = (bool, bool, bool);

impl MfLanes {
    pub fn new(mf: &Microfacet) -> MfLanes {
        let (au, av) = (mf.alpha_u, mf.alpha_v);
        MfLanes {
            ggx: mf.distribution == Distribution::Ggx,
            visible: mf.sample_visible,
            height_correlated: mf.height_correlated,
            isotropic: mf.is_isotropic(),
            alpha_u: au,
            alpha_v: av,
            inv_alpha_u: 1.0 / au,
            inv_alpha_v: 1.0 / av,
            d_norm: 1.0 / (PI * au * av),
            ratio: av / au,
        }
    }

    pub fn variant(&self) -> Variant {
        (self.ggx, self.visible, self.height_correlated)
    }

    /// This distribution with its choices replaced by constants (call inside a
    /// kernel generic over them; the caller guarantees they equal `variant()`).
    #[inline(always)]
    pub fn fixed<const GGX: bool, const VIS: bool, const HC: bool>(self) -> MfLanes {
        MfLanes { ggx: GGX, visible: VIS, height_correlated: HC, ..self }
    }

    /// This distribution with both roughness values multiplied by `s`
    /// (`Microfacet::scale_alpha`), for a per-lane widening.
    #[inline(always)]
    pub fn scaled(&self, s: f32) -> MfLanes {
        let inv = 1.0 / s;
        MfLanes {
            alpha_u: self.alpha_u * s,
            alpha_v: self.alpha_v * s,
            inv_alpha_u: self.inv_alpha_u * inv,
            inv_alpha_v: self.inv_alpha_v * inv,
            d_norm: self.d_norm * inv * inv,
            ..*self
        }
    }

    /// D(m), flushed to 0 where D·cos θm ≤ 1e-20.
    #[inline(always)]
    pub fn d(&self, m: Vec3) -> f32 {
        let cos2 = m.z * m.z;
        let sx = m.x * self.inv_alpha_u;
        let sy = m.y * self.inv_alpha_v;
        let r = if self.ggx {
            let t = sx * sx + sy * sy + cos2;
            self.d_norm / (t * t)
        } else {
            math::exp(-(sx * sx + sy * sy) / cos2) * self.d_norm / (cos2 * cos2)
        };
        if r * m.z > 1e-20 {
            r
        } else {
            0.0
        }
    }

    /// 1 / (π αu αv).
    #[inline(always)]
    pub fn d_norm(&self) -> f32 {
        self.d_norm
    }

    /// GGX's q(H) = Hx²/αu² + Hy²/αv² + Hz² of an unnormalized half vector:
    /// D(H / |H|) = |H|⁴ / (π αu αv q²).
    #[inline(always)]
    pub fn ggx_q(&self, h: Vec3) -> f32 {
        let (sx, sy) = (h.x * self.inv_alpha_u, h.y * self.inv_alpha_v);
        sx * sx + sy * sy + h.z * h.z
    }

    /// s(v) = √(v.z² + αu² v.x² + αv² v.y²): GGX's G1(v) = 2 v.z / (v.z + s(v)) and
    /// Λ(v) = (s(v) / v.z − 1) / 2 for v.z > 0.
    #[inline(always)]
    pub fn ggx_s(&self, v: Vec3) -> f32 {
        let (ax, ay) = (self.alpha_u * v.x, self.alpha_v * v.y);
        (v.z * v.z + ax * ax + ay * ay).sqrt()
    }

    /// GGX's G(wi, wo, m) as a fraction (num, den), so that a kernel can fold
    /// its division into another: separable 4 |zi zo| / ((|zi| + si)(|zo| + so)),
    /// height-correlated 2 |zi zo| / (si |zo| + so |zi|) (see `ggx_s`), with the
    /// checks of `g` (χ⁺ on either side, f32 overflow of α² tan² θ) giving (0, 1).
    /// `m` may be any positive multiple of the microfacet normal. Needs zi, zo ≠ 0.
    #[inline(always)]
    pub fn ggx_g_fraction(&self, wi: Vec3, wo: Vec3, m: Vec3) -> (f32, f32) {
        let (zi, zo) = (wi.z.abs(), wo.z.abs());
        let (si, so) = (self.ggx_s(wi), self.ggx_s(wo));
        let (num, den) = if self.height_correlated { (2.0 * zi * zo, si * zo + so * zi) } else { (4.0 * zi * zo, (zi + si) * (zo + so)) };
        let ok = wi.dot(m) * wi.z > 0.0 && wo.dot(m) * wo.z > 0.0 && !self.ggx_tan_overflows(wi) && !self.ggx_tan_overflows(wo);
        if ok {
            (num, den)
        } else {
            (0.0, 1.0)
        }
    }

    /// Whether α² tan² θ of `v` overflows f32, as in the scalar path's
    /// (αu² x² + αv² y²) / z²: there G1 and 1 / (1 + Λ) are 0. The one-division
    /// forms would give the (tiny) exact value instead; this keeps them equal
    /// to the scalar path, and so to Mitsuba, at grazing angles.
    #[inline(always)]
    pub fn ggx_tan_overflows(&self, v: Vec3) -> bool {
        let (ax, ay) = (self.alpha_u * v.x, self.alpha_v * v.y);
        !(ax * ax + ay * ay <= v.z * v.z * f32::MAX)
    }

    /// (αu² x² + αv² y², that over z²).
    #[inline(always)]
    fn tan_theta_alpha_2(&self, v: Vec3) -> (f32, f32) {
        let ax = self.alpha_u * v.x;
        let ay = self.alpha_v * v.y;
        let xy = ax * ax + ay * ay;
        (xy, xy / (v.z * v.z))
    }

    /// Smith G1(v, m) (Mitsuba's forms; 0 where χ⁺ fails).
    #[inline(always)]
    pub fn smith_g1(&self, v: Vec3, m: Vec3) -> f32 {
        let (xy, t2) = if self.ggx { (0.0, 0.0) } else { self.tan_theta_alpha_2(v) };
        let g = if self.ggx {
            // 2 / (1 + √(1 + α² tan² θ)) times |z| / |z|: one division, not two.
            let az = v.z.abs();
            let g = 2.0 * az / (az + self.ggx_s(v));
            if self.ggx_tan_overflows(v) {
                0.0
            } else {
                g
            }
        } else {
            let a = 1.0 / t2.sqrt();
            let a2 = a * a;
            let r = (3.535 * a + 2.181 * a2) / (1.0 + 2.276 * a + 2.577 * a2);
            if a >= 1.6 {
                1.0
            } else {
                r
            }
        };
        let along_alpha_zero = if self.ggx { self.alpha_u * v.x == 0.0 && self.alpha_v * v.y == 0.0 } else { xy == 0.0 };
        let g = if along_alpha_zero { 1.0 } else { g };
        if v.dot(m) * v.z <= 0.0 {
            0.0
        } else {
            g
        }
    }

    /// Smith Λ(v), exact (Beckmann in single precision, with 1 − erf taken
    /// from the fit's tail form so that it does not cancel).
    #[inline(always)]
    pub fn lambda(&self, v: Vec3) -> f32 {
        let (xy, t2) = self.tan_theta_alpha_2(v);
        let l = if self.ggx {
            0.5 * ((1.0 + t2).sqrt() - 1.0)
        } else {
            let a = 1.0 / t2.sqrt();
            let erf_m1 = if a < 1.0 { math::erf(a) - 1.0 } else { -math::erfc_far(a) };
            const INV_2_SQRT_PI: f32 = 0.282_094_8;
            (0.5 * erf_m1 + math::exp(-a * a) * INV_2_SQRT_PI / a).max(0.0)
        };
        if xy == 0.0 {
            0.0
        } else {
            l
        }
    }

    /// G(wi, wo, m): separable G1·G1 or height-correlated 1/(1 + Λ + Λ).
    #[inline(always)]
    pub fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        if self.height_correlated {
            let ok = wi.dot(m) * wi.z > 0.0 && wo.dot(m) * wo.z > 0.0;
            let g = if self.ggx {
                // 1 / (1 + Λi + Λo) with Λ = (s / |z| − 1) / 2: 2 |zi zo| / (si |zo| + so |zi|).
                let (zi, zo) = (wi.z.abs(), wo.z.abs());
                let g = 2.0 * zi * zo / (self.ggx_s(wi) * zo + self.ggx_s(wo) * zi);
                let flat = |v: Vec3| self.alpha_u * v.x == 0.0 && self.alpha_v * v.y == 0.0;
                let g = if flat(wi) && flat(wo) { 1.0 } else { g };
                if self.ggx_tan_overflows(wi) || self.ggx_tan_overflows(wo) {
                    0.0
                } else {
                    g
                }
            } else {
                1.0 / (1.0 + self.lambda(wi) + self.lambda(wo))
            };
            if ok {
                g
            } else {
                0.0
            }
        } else {
            self.smith_g1(wi, m) * self.smith_g1(wo, m)
        }
    }

    /// Density of [`MfLanes::sample`] (of `m`, for the direction `w`).
    #[inline(always)]
    pub fn pdf(&self, w: Vec3, m: Vec3) -> f32 {
        let d = self.d(m);
        if self.visible {
            d * self.smith_g1(w, m) * w.dot(m).abs() / w.z
        } else {
            d * m.z
        }
    }

    /// A normal for `w` (upper hemisphere) from the uniforms (u1, u2), and its density.
    #[inline(always)]
    pub fn sample(&self, w: Vec3, u1: f32, u2: f32) -> (Vec3, f32) {
        if self.visible {
            self.sample_visible_normal(w, u1, u2)
        } else {
            self.sample_d_cos(u1, u2)
        }
    }

    #[inline(always)]
    fn sample_d_cos(&self, u1: f32, u2: f32) -> (Vec3, f32) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let (s, c) = math::sincos(2.0 * PI * u2);
        // Anisotropic azimuth (Mitsuba): tan φ' = (αv/αu) tan 2πu.
        let tmp = self.ratio * (s / c);
        let ca = (1.0 / (tmp * tmp + 1.0).sqrt()).copysign((u2 - 0.5).abs() - 0.25);
        let sa = ca * tmp;
        let a2_aniso = 1.0 / ((ca / au) * (ca / au) + (sa / av) * (sa / av));
        let (sin_phi, cos_phi, alpha_2) = if self.isotropic { (s, c, au * au) } else { (sa, ca, a2_aniso) };
        let (cos_theta, pdf) = if self.ggx {
            let tan2 = alpha_2 * u1 / (1.0 - u1);
            let ct = 1.0 / (1.0 + tan2).sqrt();
            let temp = 1.0 + tan2 / alpha_2;
            let c3 = (ct * ct * ct).max(1e-20);
            (ct, self.d_norm / (c3 * temp * temp))
        } else {
            let ct = 1.0 / (1.0 - alpha_2 * math::ln(1.0 - u1)).sqrt();
            let c3 = (ct * ct * ct).max(1e-20);
            (ct, (1.0 - u1) * self.d_norm / c3)
        };
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        (Vec3::new(cos_phi * sin_theta, sin_phi * sin_theta, cos_theta), pdf)
    }

    #[inline(always)]
    fn sample_visible_normal(&self, w: Vec3, u1: f32, u2: f32) -> (Vec3, f32) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let wp = Vec3::new(au * w.x, av * w.y, w.z).normalize();
        // Mitsuba's Frame3f::sincos_phi: (0, 1) where sin²θ ≤ 2ε (4 × Dr.Jit's ε = 2⁻²⁴).
        let s2 = wp.x * wp.x + wp.y * wp.y;
        let pole = s2 <= 2.0 * f32::EPSILON;
        let inv = 1.0 / s2.sqrt();
        let sin_phi = if pole { 0.0 } else { (wp.y * inv).clamp(-1.0, 1.0) };
        let cos_phi = if pole { 1.0 } else { (wp.x * inv).clamp(-1.0, 1.0) };
        let (slope_x, slope_y) = if self.ggx { ggx_visible_11(wp.z, u1, u2) } else { beckmann_visible_11(wp.z, u1, u2) };
        let sx = (cos_phi * slope_x - sin_phi * slope_y) * au;
        let sy = (sin_phi * slope_x + cos_phi * slope_y) * av;
        let m = Vec3::new(-sx, -sy, 1.0).normalize();
        let pdf = if self.ggx {
            // D(m) G1(w) |w·m| / w.z with D = d_norm / q², G1 = 2 w.z / (w.z + s(w)):
            // one division instead of three; the checks are those of `d` and `smith_g1`.
            let q = self.ggx_q(m);
            let p = 2.0 * self.d_norm * w.dot(m).abs() / (q * q * (w.z + self.ggx_s(w)));
            let ok = w.z > 0.0 && w.dot(m) > 0.0 && self.d_norm * m.z > 1e-20 * (q * q) && !self.ggx_tan_overflows(w);
            if ok {
                p
            } else {
                0.0
            }
        } else {
            self.d(m) * self.smith_g1(w, m) * w.dot(m).abs() / w.z
        };
        (m, pdf)
    }
}

/// Heitz 2017: slopes of the visible normals of the α = 1 GGX distribution.
#[inline(always)]
fn ggx_visible_11(cos_theta_i: f32, u1: f32, u2: f32) -> (f32, f32) {
    let (px, py) = crate::sampling::disk_concentric_lane(u1, u2);
    let s = 0.5 * (1.0 + cos_theta_i);
    let h = (1.0 - px * px).max(0.0).sqrt();
    let py = h + (py - h) * s;
    let z = (1.0 - (px * px + py * py)).max(0.0).sqrt();
    let sin_theta_i = (1.0 - cos_theta_i * cos_theta_i).max(0.0).sqrt();
    let norm = 1.0 / (sin_theta_i * py + cos_theta_i * z);
    ((cos_theta_i * py - sin_theta_i * z) * norm, px * norm)
}

/// Jakob 2014: Newton inversion of the α = 1 Beckmann visible-slope CDF.
#[inline(always)]
fn beckmann_visible_11(ct: f32, u1: f32, u2: f32) -> (f32, f32) {
    const INV_SQRT_PI: f32 = 0.564_189_6;
    let tan_theta_i = (1.0 - ct * ct).max(0.0).sqrt() / ct;
    let cot_theta_i = 1.0 / tan_theta_i;
    let maxval = math::erf(cot_theta_i);
    let ux = u1.clamp(1e-6, 1.0 - 1e-6);
    let uy = u2.clamp(1e-6, 1.0 - 1e-6);
    let mut x = maxval - (maxval + 1.0) * math::erf((-math::ln(ux)).sqrt());
    let target = ux * (1.0 + maxval + INV_SQRT_PI * tan_theta_i * math::exp(-cot_theta_i * cot_theta_i));
    let newton = |x: f32| {
        let slope = math::erfinv(x);
        let value = 1.0 + x + INV_SQRT_PI * tan_theta_i * math::exp(-slope * slope) - target;
        let derivative = 1.0 - slope * tan_theta_i;
        x - value / derivative
    };
    // Three steps written out: an inner `for` loop this large is not fully
    // unrolled, and the lane loop around it then is not innermost and stays scalar.
    x = newton(x);
    x = newton(x);
    x = newton(x);
    (math::erfinv(x), math::erfinv(2.0 * uy - 1.0))
}

/// Call a kernel generic over `<GGX, VIS, HC>` with the instance that matches
/// `variant`, under `simd_dispatch!`: `mf_dispatch!(mf.variant(), kernel(args))`.
#[macro_export]
macro_rules! mf_dispatch {
    ($v:expr, $f:ident ( $($a:expr),* $(,)? )) => {
        match $v {
            (false, false, false) => $crate::simd_dispatch!($f::<false, false, false>($($a),*)),
            (false, false, true) => $crate::simd_dispatch!($f::<false, false, true>($($a),*)),
            (false, true, false) => $crate::simd_dispatch!($f::<false, true, false>($($a),*)),
            (false, true, true) => $crate::simd_dispatch!($f::<false, true, true>($($a),*)),
            (true, false, false) => $crate::simd_dispatch!($f::<true, false, false>($($a),*)),
            (true, false, true) => $crate::simd_dispatch!($f::<true, false, true>($($a),*)),
            (true, true, false) => $crate::simd_dispatch!($f::<true, true, false>($($a),*)),
            (true, true, true) => $crate::simd_dispatch!($f::<true, true, true>($($a),*)),
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::spherical_direction;
    use crate::sampling::Pcg32;
    use crate::simd::{Dirs, LANES};

    fn all() -> Vec<Microfacet> {
        crate::microfacet::tests::distributions(true)
    }

    fn close(a: f32, b: f32, rel: f32, abs: f32) -> bool {
        (a - b).abs() <= abs + rel * a.abs().max(b.abs()) || (a.is_nan() && b.is_nan())
    }

    /// Every lane quantity in a LANES-wide loop (the form kernels use) against the scalar code.
    #[inline(always)]
    fn lanes<const GGX: bool, const VIS: bool, const HC: bool>(mf: MfLanes, a: &Dirs, b: &Dirs, u: &Dirs, out: &mut [[f32; 10]; LANES]) {
        let mf = mf.fixed::<GGX, VIS, HC>();
        for i in 0..LANES {
            let (wi, wo) = (a.get(i), b.get(i));
            let h = (wi + wo).normalize();
            let (m, pdf) = mf.sample(wo, u.x[i], u.y[i]);
            out[i] = [mf.d(h), mf.smith_g1(wi, h), mf.smith_g1(wo, h), mf.lambda(wi), mf.g(wi, wo, h), mf.pdf(wo, h), m.x, m.y, m.z, pdf];
        }
    }

    #[test]
    fn lanes_match_the_scalar_microfacet() {
        let mut rng = Pcg32::new(5, 9);
        for mf in all() {
            let lm = MfLanes::new(&mf);
            let mut worst = [0usize; 10];
            for _ in 0..40 {
                let (mut a, mut b, mut u) = (Dirs::default(), Dirs::default(), Dirs::default());
                for i in 0..LANES {
                    let wi = crate::sampling::square_to_uniform_sphere(rng.next_vec2());
                    // wo in the upper hemisphere (sampling needs it), some near grazing.
                    let t = if i % 8 == 0 { 1.5 + 0.07 * rng.next_f32() } else { 1.5 * rng.next_f32() };
                    let wo = spherical_direction(t, 6.283 * rng.next_f32());
                    a.set(i, wi);
                    b.set(i, wo);
                    u.set(i, rng.next_vec3());
                }
                let mut out = [[0f32; 10]; LANES];
                crate::mf_dispatch!(lm.variant(), lanes(lm, &a, &b, &u, &mut out));
                for i in 0..LANES {
                    let (wi, wo) = (a.get(i), b.get(i));
                    let h = (wi + wo).normalize();
                    let (m, pdf) = mf.sample(wo, crate::geometry::Vec2::new(u.x[i], u.y[i]));
                    let want = [mf.d(h), mf.smith_g1(wi, h), mf.smith_g1(wo, h), mf.lambda(wi), mf.g(wi, wo, h), mf.pdf(wo, h), m.x, m.y, m.z, pdf];
                    for k in 0..10 {
                        let (rel, abs) = if (6..9).contains(&k) { (1e-4, 2e-5) } else { (2e-4, 1e-6) };
                        if !close(out[i][k], want[k], rel, abs) {
                            worst[k] += 1;
                            if worst[k] < 3 {
                                eprintln!("{mf:?} quantity {k}: lane {} scalar {} (wi {wi:?} wo {wo:?} u {:?})", out[i][k], want[k], u.get(i));
                            }
                        }
                    }
                }
            }
            // Beckmann's Newton iteration may land a hair apart near u → 0 or 1.
            assert!(worst.iter().all(|&w| w <= 2), "{mf:?}: mismatches per quantity {worst:?}");
        }
    }
}
