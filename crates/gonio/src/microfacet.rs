//! Microfacet machinery: the Beckmann and GGX (Trowbridge-Reitz) normal
//! distributions, isotropic or anisotropic, Smith masking-shadowing, and the
//! sampling of microfacet normals (all visible normals, or D·cos θm).
//!
//! Conventions: the local frame has z = N; `alpha_u` is the roughness along
//! the tangent x, `alpha_v` along the bitangent y. `m` is a microfacet normal
//! (upper hemisphere). The direction `w` a visible-normal method samples for
//! is the one that "sees" the normals: in a BSDF it is our `wo` (Mitsuba's
//! `si.wi`), so that the same uniforms give the same normal as Mitsuba 3.
//!
//! The formulas follow Mitsuba 3's `include/mitsuba/render/microfacet.h` so
//! that values agree to single precision:
//!
//! - D(m): Beckmann exp(−(x²/αu² + y²/αv²)/cos²θm) / (π αu αv cos⁴θm);
//!   GGX 1 / (π αu αv (x²/αu² + y²/αv² + z²)²) (Walter et al. 2007, eqs. 25
//!   and 33, anisotropic form of Heitz 2014 §5). Values with D·cos θm ≤ 1e-20
//!   are flushed to 0, as Mitsuba does.
//! - Smith G1: GGX exact, 2 / (1 + √(1 + α² tan²θ)); Beckmann by Walter et
//!   al.'s rational approximation in a = 1/(α tan θ) (< 0.35 % error), 1 for
//!   a ≥ 1.6. Both are 0 where the side of `v` relative to `m` disagrees with
//!   its side relative to N (χ⁺).
//! - G(wi, wo, m): separable G1(wi) G1(wo) (Mitsuba's, the default), or
//!   height-correlated 1 / (1 + Λ(wi) + Λ(wo)) with the exact Λ of Heitz 2014
//!   (eqs. 72 and 86), an extension.
//! - Visible normals: Heitz & d'Eon 2014 (stretch, sample the α = 1 slope
//!   distribution, rotate, unstretch); for GGX the α = 1 step is Heitz's exact
//!   concentric-disk routine ("A Simpler and Exact Sampling Routine for the
//!   GGX Distribution of Visible Normals", 2017; the same distribution as
//!   Heitz 2018, JCGT 7(4) "Sampling the GGX Distribution of Visible
//!   Normals"); for Beckmann Jakob's numerical inversion ("An Improved
//!   Visible Normal Sampling Routine for the Beckmann Distribution", 2014).
//!   Density D_w(m) = G1(w, m) |w·m| D(m) / cos θw.
//! - Plain sampling (`sample_visible = false`): density D(m) cos θm (Walter
//!   et al. 2007 §5.2).
//!
//! Each formula is written once, generic over [`Real`] and branch-free in the
//! data (selects; branches only on the distribution and the two options): the
//! scalar path is the one-lane instance, a chunk kernel calls the same methods
//! per lane inside its `for i in 0..LANES` loop (with the options made
//! constants by [`Microfacet::fixed`] and [`mf_dispatch!`]), and a dual number
//! gives derivatives in α. Where a product of terms allows it, the forms fold
//! divisions together (GGX G1 as 2|z| / (|z| + s), the visible-normal pdf),
//! since divisions and square roots bound the lane kernels.

use crate::fresnel;
use crate::geometry::{reflect_about, Vec3};
use crate::real::{Real, V3};
use crate::sampling::disk_concentric;
use crate::special::{erf, erfc_far, erfinv};
use std::f32::consts::PI;

/// The normal distribution family.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Distribution {
    /// Beckmann (Gaussian slopes); Mitsuba's default.
    Beckmann,
    /// GGX / Trowbridge-Reitz (long tails).
    Ggx,
}

/// The names the `distribution` parameter accepts.
pub const DISTRIBUTION_NAMES: &[&str] = &["beckmann", "ggx"];

impl Distribution {
    pub fn from_name(name: &str) -> Option<Distribution> {
        match name.to_ascii_lowercase().as_str() {
            "beckmann" => Some(Distribution::Beckmann),
            "ggx" => Some(Distribution::Ggx),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Distribution::Beckmann => "beckmann",
            Distribution::Ggx => "ggx",
        }
    }
}

/// A microfacet distribution with its roughness and sampling strategy, over
/// any [`Real`] (f32 for the scalar path and lane kernels; dual numbers for
/// derivatives in α).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet<R = f32> {
    pub distribution: Distribution,
    pub alpha_u: R,
    pub alpha_v: R,
    /// Sample visible normals (Heitz & d'Eon 2014) instead of D·cos θm.
    pub sample_visible: bool,
    /// Height-correlated Smith G2 instead of the separable product.
    pub height_correlated: bool,
    // Kept in step with the α by every constructor and `scale_alpha`.
    inv_alpha_u: R,
    inv_alpha_v: R,
    /// 1 / (π αu αv).
    d_norm: R,
}

/// Mitsuba's lower bound on the roughness (smooth surfaces need the delta models).
pub const MIN_ALPHA: f32 = 1e-4;

/// The three compile-time choices of a lane kernel: (GGX, visible normals, height-correlated G).
pub type Variant = (bool, bool, bool);

impl Microfacet<f32> {
    /// A distribution; roughness values are clamped to ≥ 1e-4 as in Mitsuba.
    pub fn new(distribution: Distribution, alpha_u: f32, alpha_v: f32, sample_visible: bool) -> Microfacet {
        Microfacet::from_alpha(distribution, alpha_u, alpha_v, sample_visible)
    }

    pub fn isotropic(distribution: Distribution, alpha: f32, sample_visible: bool) -> Microfacet {
        Microfacet::new(distribution, alpha, alpha, sample_visible)
    }
}

impl Microfacet<f32> {
    /// The same distribution over another [`Real`] (a lane kernel's instance type).
    #[inline(always)]
    pub fn cast<S: Real>(&self) -> Microfacet<S> {
        Microfacet {
            distribution: self.distribution,
            alpha_u: S::c(self.alpha_u),
            alpha_v: S::c(self.alpha_v),
            sample_visible: self.sample_visible,
            height_correlated: self.height_correlated,
            inv_alpha_u: S::c(self.inv_alpha_u),
            inv_alpha_v: S::c(self.inv_alpha_v),
            d_norm: S::c(self.d_norm),
        }
    }
}

impl<R: Real> Microfacet<R> {
    /// [`Microfacet::new`] for any [`Real`] roughness.
    pub fn from_alpha(distribution: Distribution, alpha_u: R, alpha_v: R, sample_visible: bool) -> Microfacet<R> {
        let (au, av) = (alpha_u.max(R::c(MIN_ALPHA)), alpha_v.max(R::c(MIN_ALPHA)));
        Microfacet {
            distribution,
            alpha_u: au,
            alpha_v: av,
            sample_visible,
            height_correlated: false,
            inv_alpha_u: au.recip(),
            inv_alpha_v: av.recip(),
            d_norm: (au * av * PI).recip(),
        }
    }

    pub fn with_height_correlated(mut self, on: bool) -> Microfacet<R> {
        self.height_correlated = on;
        self
    }

    pub fn is_isotropic(&self) -> bool {
        self.alpha_u == self.alpha_v
    }

    #[inline(always)]
    pub fn is_ggx(&self) -> bool {
        self.distribution == Distribution::Ggx
    }

    /// Multiply both roughness values (Walter et al.'s sampling widening).
    pub fn scale_alpha(&mut self, s: R) {
        *self = self.scaled(s);
    }

    /// This distribution with both roughness values multiplied by `s` (one
    /// division, for a per-lane widening).
    #[inline(always)]
    pub fn scaled(&self, s: R) -> Microfacet<R> {
        let inv = s.recip();
        Microfacet {
            alpha_u: self.alpha_u * s,
            alpha_v: self.alpha_v * s,
            inv_alpha_u: self.inv_alpha_u * inv,
            inv_alpha_v: self.inv_alpha_v * inv,
            d_norm: self.d_norm * inv * inv,
            ..*self
        }
    }

    /// The kernel choices, for [`crate::mf_dispatch!`].
    pub fn variant(&self) -> Variant {
        (self.is_ggx(), self.sample_visible, self.height_correlated)
    }

    /// This distribution with its choices replaced by constants (call inside a
    /// kernel generic over them; the caller guarantees they equal `variant()`),
    /// so that the unused forms fold away instead of being computed and discarded.
    #[inline(always)]
    pub fn fixed<const GGX: bool, const VIS: bool, const HC: bool>(self) -> Microfacet<R> {
        let distribution = if GGX { Distribution::Ggx } else { Distribution::Beckmann };
        Microfacet { distribution, sample_visible: VIS, height_correlated: HC, ..self }
    }

    /// 1 / (π αu αv).
    #[inline(always)]
    pub fn d_norm(&self) -> R {
        self.d_norm
    }

    /// The normal distribution D(m), normalized so that ∫ D(m) cos θm dω = 1;
    /// flushed to 0 where D·cos θm ≤ 1e-20, as Mitsuba does.
    #[inline(always)]
    pub fn d(&self, m: impl Into<V3<R>>) -> R {
        let m = m.into();
        let cos2 = m.z * m.z;
        let sx = m.x * self.inv_alpha_u;
        let sy = m.y * self.inv_alpha_v;
        let r = if self.is_ggx() {
            let t = m.z.mul_add(m.z, sx.mul_add(sx, sy * sy));
            self.d_norm / (t * t)
        } else {
            (-sx.mul_add(sx, sy * sy) / cos2).exp() * self.d_norm / (cos2 * cos2)
        };
        R::select(r * m.z > R::c(1e-20), r, R::c(0.0))
    }

    /// GGX's q(H) = Hx²/αu² + Hy²/αv² + Hz² of an unnormalized half vector:
    /// D(H / |H|) = |H|⁴ / (π αu αv q²).
    #[inline(always)]
    pub fn ggx_q(&self, h: impl Into<V3<R>>) -> R {
        let h = h.into();
        let (sx, sy) = (h.x * self.inv_alpha_u, h.y * self.inv_alpha_v);
        h.z.mul_add(h.z, sx.mul_add(sx, sy * sy))
    }

    /// s(v) = √(v.z² + αu² v.x² + αv² v.y²): GGX's G1(v) = 2 v.z / (v.z + s(v)) and
    /// Λ(v) = (s(v) / v.z − 1) / 2 for v.z > 0.
    #[inline(always)]
    pub fn ggx_s(&self, v: impl Into<V3<R>>) -> R {
        let v = v.into();
        let (ax, ay) = (self.alpha_u * v.x, self.alpha_v * v.y);
        ay.mul_add(ay, ax.mul_add(ax, v.z * v.z)).sqrt()
    }

    /// GGX's G(wi, wo, m) as a fraction (num, den), so that a kernel can fold
    /// its division into another: separable 4 |zi zo| / ((|zi| + si)(|zo| + so)),
    /// height-correlated 2 |zi zo| / (si |zo| + so |zi|) (see `ggx_s`), with the
    /// checks of `g` (χ⁺ on either side, f32 overflow of α² tan² θ) giving (0, 1).
    /// `m` may be any positive multiple of the microfacet normal. Needs zi, zo ≠ 0.
    #[inline(always)]
    pub fn ggx_g_fraction(&self, wi: impl Into<V3<R>>, wo: impl Into<V3<R>>, m: impl Into<V3<R>>) -> (R, R) {
        let (wi, wo, m) = (wi.into(), wo.into(), m.into());
        let (zi, zo) = (wi.z.abs(), wo.z.abs());
        let (si, so) = (self.ggx_s(wi), self.ggx_s(wo));
        let (num, den) = if self.height_correlated { (zi * zo * 2.0, so.mul_add(zi, si * zo)) } else { (zi * zo * 4.0, (zi + si) * (zo + so)) };
        let ok = wi.dot(m) * wi.z > R::c(0.0) && wo.dot(m) * wo.z > R::c(0.0) && !self.ggx_tan_overflows(wi) && !self.ggx_tan_overflows(wo);
        (R::select(ok, num, R::c(0.0)), R::select(ok, den, R::c(1.0)))
    }

    /// Whether α² tan² θ of `v`, (αu² x² + αv² y²) / z², overflows f32: there
    /// G1 and 1 / (1 + Λ) are 0 (as Mitsuba's two-division form gives). The
    /// one-division forms would give the (tiny) exact value instead.
    #[inline(always)]
    pub fn ggx_tan_overflows(&self, v: impl Into<V3<R>>) -> bool {
        let v = v.into();
        let (ax, ay) = (self.alpha_u * v.x, self.alpha_v * v.y);
        !(ax.mul_add(ax, ay * ay) <= v.z * v.z * f32::MAX)
    }

    /// (αu² x² + αv² y², that over z²).
    #[inline(always)]
    fn tan_theta_alpha_2(&self, v: V3<R>) -> (R, R) {
        let ax = self.alpha_u * v.x;
        let ay = self.alpha_v * v.y;
        let xy = ax.mul_add(ax, ay * ay);
        (xy, xy / (v.z * v.z))
    }

    /// Smith's masking function G1(v, m) as Mitsuba 3 computes it: GGX exact,
    /// 2 / (1 + √(1 + α² tan²θ)) (written 2|z| / (|z| + s(v)), one division);
    /// Beckmann by Walter et al.'s rational approximation in a = 1/(α tan θ)
    /// (< 0.35 % error), 1 for a ≥ 1.6. 0 where χ⁺ fails.
    #[inline(always)]
    pub fn smith_g1(&self, v: impl Into<V3<R>>, m: impl Into<V3<R>>) -> R {
        let (v, m) = (v.into(), m.into());
        let (g, flat) = if self.is_ggx() {
            let az = v.z.abs();
            let g = az * 2.0 / (az + self.ggx_s(v));
            let g = R::select(self.ggx_tan_overflows(v), R::c(0.0), g);
            (g, self.alpha_u * v.x == R::c(0.0) && self.alpha_v * v.y == R::c(0.0))
        } else {
            let (xy, t2) = self.tan_theta_alpha_2(v);
            let a = t2.sqrt().recip();
            let a2 = a * a;
            let r = a2.mul_add(R::c(2.181), a * 3.535) / a2.mul_add(R::c(2.577), a.mul_add(R::c(2.276), R::c(1.0)));
            (R::select(a >= R::c(1.6), R::c(1.0), r), xy == R::c(0.0))
        };
        let g = R::select(flat, R::c(1.0), g);
        R::select(v.dot(m) * v.z <= R::c(0.0), R::c(0.0), g)
    }

    /// Smith's Λ(v), exact (Heitz 2014 eqs. 72 and 86), so that G1 = 1/(1 + Λ);
    /// Beckmann's 1 − erf from the fit's tail form, so that it does not cancel.
    #[inline(always)]
    pub fn lambda(&self, v: impl Into<V3<R>>) -> R {
        let (xy, t2) = self.tan_theta_alpha_2(v.into());
        let l = if self.is_ggx() {
            ((t2 + 1.0).sqrt() - 1.0) * 0.5
        } else {
            let a = t2.sqrt().recip();
            let erf_m1 = R::select(a < R::c(1.0), erf(a) - 1.0, -erfc_far(a));
            const INV_2_SQRT_PI: f32 = 0.282_094_8;
            (erf_m1 * 0.5 + (-a * a).exp() * INV_2_SQRT_PI / a).max(R::c(0.0))
        };
        R::select(xy == R::c(0.0), R::c(0.0), l)
    }

    /// Masking-shadowing G(wi, wo, m): separable G1(wi) G1(wo) (Mitsuba's, the
    /// default), or height-correlated 1 / (1 + Λ(wi) + Λ(wo)) (Heitz 2014).
    #[inline(always)]
    pub fn g(&self, wi: impl Into<V3<R>>, wo: impl Into<V3<R>>, m: impl Into<V3<R>>) -> R {
        let (wi, wo, m) = (wi.into(), wo.into(), m.into());
        if self.height_correlated {
            let ok = wi.dot(m) * wi.z > R::c(0.0) && wo.dot(m) * wo.z > R::c(0.0);
            let g = if self.is_ggx() {
                // 1 / (1 + Λi + Λo) with Λ = (s / |z| − 1) / 2: 2 |zi zo| / (si |zo| + so |zi|).
                let (zi, zo) = (wi.z.abs(), wo.z.abs());
                let g = zi * zo * 2.0 / self.ggx_s(wo).mul_add(zi, self.ggx_s(wi) * zo);
                let flat = |v: V3<R>| self.alpha_u * v.x == R::c(0.0) && self.alpha_v * v.y == R::c(0.0);
                let g = R::select(flat(wi) && flat(wo), R::c(1.0), g);
                R::select(self.ggx_tan_overflows(wi) || self.ggx_tan_overflows(wo), R::c(0.0), g)
            } else {
                (self.lambda(wi) + self.lambda(wo) + 1.0).recip()
            };
            R::select(ok, g, R::c(0.0))
        } else {
            self.smith_g1(wi, m) * self.smith_g1(wo, m)
        }
    }

    /// Density (solid angle, of `m`) of [`Microfacet::sample`] for the direction `w`.
    #[inline(always)]
    pub fn pdf(&self, w: impl Into<V3<R>>, m: impl Into<V3<R>>) -> R {
        let (w, m) = (w.into(), m.into());
        let d = self.d(m);
        if self.sample_visible {
            d * self.smith_g1(w, m) * w.dot(m).abs() / w.z
        } else {
            d * m.z
        }
    }

    /// Draw a microfacet normal for the direction `w` (upper hemisphere) with
    /// the uniforms (u1, u2); returns the normal and its density.
    #[inline(always)]
    pub fn sample(&self, w: impl Into<V3<R>>, u1: R, u2: R) -> (V3<R>, R) {
        let (m, num, den) = self.sample_fraction(w, u1, u2);
        (m, num / den)
    }

    /// [`Microfacet::sample`] with the density as a fraction (num, den), den > 0,
    /// so that a BSDF can fold its division into its own (GGX visible normals;
    /// den is 1 otherwise).
    #[inline(always)]
    pub fn sample_fraction(&self, w: impl Into<V3<R>>, u1: R, u2: R) -> (V3<R>, R, R) {
        if self.sample_visible {
            self.sample_visible_normal(w.into(), u1, u2)
        } else {
            let (m, pdf) = self.sample_d_cos(u1, u2);
            (m, pdf, R::c(1.0))
        }
    }

    /// D(m) cos θm sampling (Walter et al. 2007, eqs. 28, 35; anisotropic
    /// azimuth as in Mitsuba 3: tan φ' = (αv/αu) tan 2πu).
    #[inline(always)]
    fn sample_d_cos(&self, u1: R, u2: R) -> (V3<R>, R) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let (s, c) = (u2 * (2.0 * PI)).sin_cos();
        let tmp = av * self.inv_alpha_u * (s / c);
        let ca = tmp.mul_add(tmp, R::c(1.0)).sqrt().recip();
        let ca = R::select((u2 - 0.5).abs() - 0.25 < R::c(0.0), -ca, ca);
        let sa = ca * tmp;
        let (cu, sv) = (ca * self.inv_alpha_u, sa * self.inv_alpha_v);
        let a2_aniso = cu.mul_add(cu, sv * sv).recip();
        let iso = self.is_isotropic();
        let (sin_phi, cos_phi, alpha_2) = (R::select(iso, s, sa), R::select(iso, c, ca), R::select(iso, au * au, a2_aniso));
        let (cos_theta, pdf) = if self.is_ggx() {
            let tan2 = alpha_2 * u1 / (R::c(1.0) - u1);
            let ct = (tan2 + 1.0).sqrt().recip();
            let temp = tan2 / alpha_2 + 1.0;
            let c3 = (ct * ct * ct).max(R::c(1e-20));
            (ct, self.d_norm / (c3 * temp * temp))
        } else {
            let ct = (-alpha_2).mul_add((R::c(1.0) - u1).ln(), R::c(1.0)).sqrt().recip();
            let c3 = (ct * ct * ct).max(R::c(1e-20));
            ((ct), (R::c(1.0) - u1) * self.d_norm / c3)
        };
        let sin_theta = (-cos_theta).mul_add(cos_theta, R::c(1.0)).safe_sqrt();
        (V3::new(cos_phi * sin_theta, sin_phi * sin_theta, cos_theta), pdf)
    }

    /// Visible-normal sampling (Heitz & d'Eon 2014): stretch, sample the
    /// α = 1 slopes, rotate and unstretch.
    #[inline(always)]
    fn sample_visible_normal(&self, w: V3<R>, u1: R, u2: R) -> (V3<R>, R, R) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let wp = V3::new(au * w.x, av * w.y, w.z).normalize();
        // Mitsuba's Frame3f::sincos_phi: (0, 1) where sin²θ ≤ 2ε (4 × Dr.Jit's ε = 2⁻²⁴).
        // Kept in Mitsuba's order of operations: near the pole its sin θ = √(1 − cos²θ)
        // turns one ulp of cos θ into a visible change of the sampled normal.
        let s2 = wp.x.mul_add(wp.x, wp.y * wp.y);
        let pole = s2 <= R::c(2.0 * f32::EPSILON);
        let inv = s2.sqrt().recip();
        let sin_phi = R::select(pole, R::c(0.0), (wp.y * inv).clamp(-1.0, 1.0));
        let cos_phi = R::select(pole, R::c(1.0), (wp.x * inv).clamp(-1.0, 1.0));
        let (slope_x, slope_y) = if self.is_ggx() { ggx_visible_11(wp.z, u1, u2) } else { beckmann_visible_11(wp.z, u1, u2) };
        let sx = cos_phi.mul_add(slope_x, -(sin_phi * slope_y)) * au;
        let sy = sin_phi.mul_add(slope_x, cos_phi * slope_y) * av;
        let m = V3::new(-sx, -sy, R::c(1.0)).normalize();
        if self.is_ggx() {
            let (num, den) = self.ggx_visible_pdf_fraction(w, m);
            (m, num, den)
        } else {
            (m, self.d(m) * self.smith_g1(w, m) * w.dot(m).abs() / w.z, R::c(1.0))
        }
    }

    /// GGX's visible-normal density D(m) G1(w) |w·m| / w.z.
    #[inline(always)]
    pub fn ggx_visible_pdf(&self, w: V3<R>, m: V3<R>) -> R {
        let (num, den) = self.ggx_visible_pdf_fraction(w, m);
        num / den
    }

    /// [`Microfacet::ggx_visible_pdf`] as a fraction (num, den), den > 0: with
    /// D = d_norm / q² and G1 = 2 w.z / (w.z + s(w)), one division instead of
    /// three (or none, folded into a caller's); the checks are those of `d` and
    /// `smith_g1`, and w.z ≤ 0 gives 0.
    #[inline(always)]
    pub fn ggx_visible_pdf_fraction(&self, w: V3<R>, m: V3<R>) -> (R, R) {
        let q = self.ggx_q(m);
        let ok = w.z > R::c(0.0) && w.dot(m) > R::c(0.0) && self.d_norm * m.z > q * q * 1e-20 && !self.ggx_tan_overflows(w);
        let num = self.d_norm * 2.0 * w.dot(m).abs();
        (R::select(ok, num, R::c(0.0)), R::select(ok, q * q * (w.z + self.ggx_s(w)), R::c(1.0)))
    }
}

/// Heitz 2017: slopes of the visible normals of the α = 1 GGX distribution (a
/// concentric disk sample, squeezed onto the projected visible hemisphere,
/// lifted and turned into a slope).
#[inline(always)]
fn ggx_visible_11<R: Real>(cos_theta_i: R, u1: R, u2: R) -> (R, R) {
    let (px, py) = disk_concentric(u1, u2);
    let s = (cos_theta_i + 1.0) * 0.5;
    let one = R::c(1.0);
    let h = (-px).mul_add(px, one).safe_sqrt();
    let py = (py - h).mul_add(s, h);
    let z = (one - px.mul_add(px, py * py)).safe_sqrt();
    let sin_theta_i = (-cos_theta_i).mul_add(cos_theta_i, one).safe_sqrt();
    let norm = cos_theta_i.mul_add(z, sin_theta_i * py).recip();
    (cos_theta_i.mul_add(py, -(sin_theta_i * z)) * norm, px * norm)
}

/// Jakob 2014: Newton inversion of the α = 1 Beckmann visible-slope CDF in the
/// erf() domain, started from the analytic θ = π/2 solution; single precision
/// with Dr.Jit's erf/erfinv, as Mitsuba 3.
#[inline(always)]
fn beckmann_visible_11<R: Real>(ct: R, u1: R, u2: R) -> (R, R) {
    const INV_SQRT_PI: f32 = 0.564_189_6;
    let tan_theta_i = (R::c(1.0) - ct * ct).safe_sqrt() / ct;
    let cot_theta_i = tan_theta_i.recip();
    let maxval = erf(cot_theta_i);
    let ux = u1.clamp(1e-6, 1.0 - 1e-6);
    let uy = u2.clamp(1e-6, 1.0 - 1e-6);
    let x = maxval - (maxval + 1.0) * erf((-ux.ln()).sqrt());
    let target = ux * (maxval + 1.0 + tan_theta_i * INV_SQRT_PI * (-cot_theta_i * cot_theta_i).exp());
    let newton = |x: R| {
        let slope = erfinv(x);
        let value = x + 1.0 + tan_theta_i * INV_SQRT_PI * (-slope * slope).exp() - target;
        let derivative = R::c(1.0) - slope * tan_theta_i;
        x - value / derivative
    };
    // Three steps written out: an inner `for` loop this large is not fully
    // unrolled, and the lane loop around it then is not innermost and stays scalar.
    let x = newton(newton(newton(x)));
    (erfinv(x), erfinv(uy * 2.0 - 1.0))
}

/// Call a kernel generic over `<GGX, VIS, HC>` with the instance that matches
/// `variant`, under `simd_dispatch!`: `mf_dispatch!(mf.variant(), kernel(args))`.
#[macro_export]
macro_rules! mf_dispatch {
    ($r:ident => $v:expr, $f:ident ( $($a:expr),* $(,)? )) => {
        match $v {
            (false, false, false) => $crate::simd_dispatch!($r => $f::<$r, false, false, false>($($a),*)),
            (false, false, true) => $crate::simd_dispatch!($r => $f::<$r, false, false, true>($($a),*)),
            (false, true, false) => $crate::simd_dispatch!($r => $f::<$r, false, true, false>($($a),*)),
            (false, true, true) => $crate::simd_dispatch!($r => $f::<$r, false, true, true>($($a),*)),
            (true, false, false) => $crate::simd_dispatch!($r => $f::<$r, true, false, false>($($a),*)),
            (true, false, true) => $crate::simd_dispatch!($r => $f::<$r, true, false, true>($($a),*)),
            (true, true, false) => $crate::simd_dispatch!($r => $f::<$r, true, true, false>($($a),*)),
            (true, true, true) => $crate::simd_dispatch!($r => $f::<$r, true, true, true>($($a),*)),
        }
    };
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

/// Directional albedo of a rough dielectric interface in reflection,
/// ∫ F G1 D_w over visible normals, by Gauss-Legendre quadrature on the
/// sample space (Mitsuba's `eval_reflectance`: 32² nodes for η > 1, else 128²).
/// Needs visible-normal sampling.
pub fn eval_reflectance(mf: &Microfacet, w: Vec3, eta: f32) -> f32 {
    quadrature(mf, w, eta, false)
}

/// As [`eval_reflectance`], for the transmitted fraction (Mitsuba's `eval_transmittance`).
pub fn eval_transmittance(mf: &Microfacet, w: Vec3, eta: f32) -> f32 {
    quadrature(mf, w, eta, true)
}

/// Gauss-Legendre nodes and weights on [−1, 1] in single precision, computed once.
fn gl_nodes(n: usize) -> (&'static [f32], &'static [f32]) {
    use std::sync::OnceLock;
    type Table = (Vec<f32>, Vec<f32>);
    static N32: OnceLock<Table> = OnceLock::new();
    static N128: OnceLock<Table> = OnceLock::new();
    fn to32<const N: usize>() -> Table {
        let (x, w) = fresnel::gauss_legendre::<N>();
        (x.iter().map(|&v| v as f32).collect(), w.iter().map(|&v| v as f32).collect())
    }
    let t = if n == 32 { N32.get_or_init(to32::<32>) } else { N128.get_or_init(to32::<128>) };
    (&t.0, &t.1)
}

fn quadrature(mf: &Microfacet, w: Vec3, eta: f32, transmission: bool) -> f32 {
    quadrature_etas(mf, w, &[eta], transmission)[0]
}

/// [`eval_reflectance`] (`transmission` false) or [`eval_transmittance`] for
/// several η on the same side of 1 at once: the visible normals, the costly
/// part, are sampled once and shared. Each η's sum runs over the nodes in the
/// same order as a single call, so each entry equals it bit for bit.
pub fn quadrature_etas(mf: &Microfacet, w: Vec3, etas: &[f32], transmission: bool) -> Vec<f32> {
    use crate::geometry::Vec2;
    let mut mf = *mf;
    mf.sample_visible = true;
    let above = etas.first().is_some_and(|&e| e > 1.0);
    assert!(etas.iter().all(|&e| (e > 1.0) == above), "quadrature_etas: all η must be on the same side of 1");
    let (nodes, weights) = if above { gl_nodes(32) } else { gl_nodes(128) };
    let mut acc = vec![0.0f32; etas.len()];
    for (&ny, &wy) in nodes.iter().zip(weights) {
        for (&nx, &wx) in nodes.iter().zip(weights) {
            let u = Vec2::new(nx * 0.5 + 0.5, ny * 0.5 + 0.5);
            let (m, _) = mf.sample(w, u.x, u.y);
            let m = Vec3::from(m);
            let cos_i = w.dot(m);
            let wr = reflect_about(w, m);
            let g1_r = if wr.z <= 0.0 || w.z <= 0.0 { 0.0 } else { mf.smith_g1(wr, m) };
            for (a, &eta) in acc.iter_mut().zip(etas) {
                let (f, cos_t, _, eta_ti) = fresnel::dielectric(cos_i, eta);
                let v = if transmission {
                    let wt = m * (cos_i * eta_ti + cos_t) - w * eta_ti;
                    if wt.z * w.z >= 0.0 {
                        0.0
                    } else {
                        mf.smith_g1(wt, m) * (1.0 - f)
                    }
                } else {
                    g1_r * f
                };
                *a += v * wx * wy * 0.25;
            }
        }
    }
    acc
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::spherical_direction;
    use crate::sampling::Pcg32;

    /// Both distributions, isotropic and anisotropic, both sampling strategies
    /// (and with `height_correlated`, both G forms): the cases tests sweep.
    pub(crate) fn distributions(height_correlated: bool) -> Vec<Microfacet> {
        let mut v = vec![];
        for d in [Distribution::Beckmann, Distribution::Ggx] {
            for (au, av) in [(0.05, 0.05), (0.3, 0.3), (0.8, 0.8), (0.1, 0.5), (0.7, 0.2)] {
                for vis in [true, false] {
                    for hc in if height_correlated { &[false, true][..] } else { &[false][..] } {
                        v.push(Microfacet::new(d, au, av, vis).with_height_correlated(*hc));
                    }
                }
            }
        }
        v
    }

    fn all() -> Vec<Microfacet> {
        distributions(false)
    }

    /// ∫ over the hemisphere of g(m) dω by a (θ, φ) midpoint rule with θ
    /// mapped so that nodes cluster near the pole (sharp lobes).
    fn hemisphere_integral(f: impl Fn(Vec3) -> f64, n: usize) -> f64 {
        let mut acc = 0.0;
        for i in 0..n {
            // θ = (π/2) t², dθ = π t dt
            let t = (i as f64 + 0.5) / n as f64;
            let theta = std::f64::consts::FRAC_PI_2 * t * t;
            let dtheta = std::f64::consts::PI * t / n as f64;
            for j in 0..n {
                let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
                let m = spherical_direction(theta as f32, phi as f32);
                acc += f(m) * theta.sin() * dtheta * (2.0 * std::f64::consts::PI / n as f64);
            }
        }
        acc
    }

    #[test]
    fn d_is_normalized() {
        for mf in all() {
            let i = hemisphere_integral(|m| mf.d(m) as f64 * m.z as f64, 400);
            assert!((i - 1.0).abs() < 2e-3, "{mf:?}: ∫D cos = {i}");
        }
    }

    #[test]
    fn visible_normal_pdf_integrates_to_one() {
        for mf in all().into_iter().filter(|m| m.sample_visible) {
            for theta in [0.0f32, 0.6, 1.2, 1.5] {
                let w = spherical_direction(theta, 0.7);
                let i = hemisphere_integral(|m| mf.pdf(w, m) as f64, 400);
                // GGX's G1 is exact; Beckmann's rational approximation is within 0.35 %.
                let tol = if mf.distribution == Distribution::Ggx { 3e-3 } else { 6e-3 };
                assert!((i - 1.0).abs() < tol, "{mf:?} θ={theta}: ∫pdf = {i}");
            }
        }
    }

    #[test]
    fn exact_lambda_matches_rational_g1() {
        let mf = Microfacet::isotropic(Distribution::Beckmann, 0.5, true);
        for theta in [0.2f32, 0.8, 1.2, 1.45, 1.55] {
            let w = spherical_direction(theta, 0.3);
            let exact = 1.0 / (1.0 + mf.lambda(w));
            let approx = mf.smith_g1(w, Vec3::Z);
            assert!((exact - approx).abs() / exact < 4e-3, "θ={theta}: {exact} vs {approx}");
        }
        let mf = Microfacet::isotropic(Distribution::Ggx, 0.5, true);
        let w = spherical_direction(1.1, 0.3);
        assert!((1.0 / (1.0 + mf.lambda(w)) - mf.smith_g1(w, Vec3::Z)).abs() < 1e-6);
    }

    #[test]
    fn rough_interface_reflectance_and_transmittance() {
        // Small roughness: the smooth interface's Fresnel; any roughness: R + T ≤ 1
        // (single scattering loses energy, more at grazing angles).
        for d in [Distribution::Beckmann, Distribution::Ggx] {
            let smooth = Microfacet::isotropic(d, 0.002, true);
            for theta in [0.1f32, 0.7, 1.2] {
                let w = spherical_direction(theta, 0.0);
                let f = fresnel::dielectric(w.z, 1.5).0;
                assert!((eval_reflectance(&smooth, w, 1.5) - f).abs() < 2e-3, "{d:?} θ={theta}");
                assert!((eval_transmittance(&smooth, w, 1.5) - (1.0 - f)).abs() < 2e-3, "{d:?} θ={theta}");
            }
            let rough = Microfacet::isotropic(d, 0.5, true);
            for theta in [0.0f32, 0.7, 1.2, 1.5] {
                let w = spherical_direction(theta, 0.0);
                for eta in [1.5f32, 1.0 / 1.5] {
                    let (r, t) = (eval_reflectance(&rough, w, eta), eval_transmittance(&rough, w, eta));
                    assert!(r >= 0.0 && t >= 0.0 && r + t <= 1.0 + 1e-4, "{d:?} θ={theta} η={eta}: R={r} T={t}");
                    // Little is lost from outside; from inside, light reflected by
                    // normals tilted past the critical angle leaves below the
                    // horizon (lost to single scattering), so only R + T ≤ 1 there.
                    if theta < 1.0 && eta > 1.0 {
                        assert!(r + t > 0.9, "{d:?} θ={theta} η={eta}: R + T = {}", r + t);
                    }
                }
            }
        }
    }

    #[test]
    fn height_correlated_is_at_least_separable() {
        // Heitz 2014 §6: G2 ≥ G1 G1 (both use the same Λ here: GGX is exact).
        let mf = Microfacet::isotropic(Distribution::Ggx, 0.6, true);
        let hc = mf.with_height_correlated(true);
        let wi = spherical_direction(1.2, 0.0);
        let wo = spherical_direction(0.9, 2.0);
        let m = (wi + wo).normalize();
        assert!(hc.g(wi, wo, m) >= mf.g(wi, wo, m));
        assert!(hc.g(wi, wo, m) < 1.0);
    }

    /// Histogram of sampled normals over (s, φ) cells, with 1 − cos θ = s⁴ so
    /// that sharp lobes span several rows, against the integral of the pdf
    /// over each cell: a chi-square style comparison.
    #[test]
    fn sample_matches_pdf() {
        let mut rng = Pcg32::new(7, 3);
        for mf in all() {
            for theta in [0.3f32, 1.3] {
                let w = spherical_direction(theta, 0.4);
                let (nt, np) = (16usize, 16usize);
                let n = 100_000;
                let mut hist = vec![0f64; nt * np];
                for _ in 0..n {
                    let u = rng.next_vec2();
                    let (m, pdf) = mf.sample(w, u.x, u.y);
                    let m = Vec3::from(m);
                    assert!(m.z > 0.0 && pdf > 0.0, "{mf:?}");
                    assert!((pdf - mf.pdf(w, m)).abs() <= 1e-3 * pdf.max(1.0), "{mf:?}: {pdf} vs {}", mf.pdf(w, m));
                    let t = ((1.0 - m.z.min(1.0)).max(0.0).powf(0.25) * nt as f32) as usize;
                    let phi = m.y.atan2(m.x).rem_euclid(2.0 * PI);
                    let p = ((phi / (2.0 * PI)) * np as f32) as usize;
                    hist[t.min(nt - 1) * np + p.min(np - 1)] += 1.0;
                }
                // Expected counts: midpoint rule over each cell, dω = 4 s³ ds dφ.
                let sub = 12;
                let mut chi2 = 0.0;
                let mut dof = 0;
                let mut pooled = (0.0, 0.0);
                for ti in 0..nt {
                    for pi in 0..np {
                        let mut e = 0.0f64;
                        for a in 0..sub {
                            for b in 0..sub {
                                let sv = (ti as f64 + (a as f64 + 0.5) / sub as f64) / nt as f64;
                                let z = 1.0 - sv.powi(4);
                                let phi = 2.0 * std::f64::consts::PI * (pi as f64 + (b as f64 + 0.5) / sub as f64) / np as f64;
                                let r = (1.0 - z * z).max(0.0).sqrt();
                                let m = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                                e += mf.pdf(w, m) as f64 * 4.0 * sv.powi(3);
                            }
                        }
                        e *= (1.0 / nt as f64) * (2.0 * std::f64::consts::PI / np as f64) / (sub * sub) as f64 * n as f64;
                        let o = hist[ti * np + pi];
                        if e < 5.0 {
                            pooled.0 += e;
                            pooled.1 += o;
                        } else {
                            chi2 += (o - e) * (o - e) / e;
                            dof += 1;
                        }
                    }
                }
                if pooled.0 > 5.0 {
                    chi2 += (pooled.1 - pooled.0) * (pooled.1 - pooled.0) / pooled.0;
                    dof += 1;
                }
                // Mean dof, sd √(2 dof); quadrature error on sharp cells adds a little.
                let limit = dof as f64 + 6.0 * (2.0 * dof as f64).sqrt() + 30.0;
                assert!(chi2 < limit, "{mf:?} θ={theta}: χ² = {chi2:.1} for {dof} cells");
            }
        }
    }

    /// Every quantity in a LANES-wide loop (the form chunk kernels use, under
    /// `mf_dispatch!`) against the one-lane calls: the same formulation, so
    /// the same bits at every dispatch level (no FMA contraction in Rust).
    #[inline(always)]
    fn lanes<const GGX: bool, const VIS: bool, const HC: bool>(
        mf: Microfacet,
        a: &crate::simd::Dirs,
        b: &crate::simd::Dirs,
        u: &crate::simd::Dirs,
        out: &mut [[f32; 10]; crate::simd::LANES],
    ) {
        let mf = mf.fixed::<GGX, VIS, HC>();
        for i in 0..crate::simd::LANES {
            out[i] = quantities(&mf, a.get(i), b.get(i), u.x[i], u.y[i]);
        }
    }

    #[inline(always)]
    fn quantities(mf: &Microfacet, wi: Vec3, wo: Vec3, u1: f32, u2: f32) -> [f32; 10] {
        let h = (wi + wo).normalize();
        let (m, pdf) = mf.sample(wo, u1, u2);
        [mf.d(h), mf.smith_g1(wi, h), mf.smith_g1(wo, h), mf.lambda(wi), mf.g(wi, wo, h), mf.pdf(wo, h), m.x, m.y, m.z, pdf]
    }

    #[test]
    fn lane_loops_give_the_scalar_bits() {
        use crate::simd::{Dirs, Level, LANES};
        let mut rng = Pcg32::new(5, 9);
        let before = crate::simd::level();
        for level in [Level::Portable, Level::Avx2, Level::Avx512] {
            if crate::simd::set_level(level) != level {
                continue;
            }
            for mf in distributions(true) {
                let (mut a, mut b, mut u) = (Dirs::default(), Dirs::default(), Dirs::default());
                for i in 0..LANES {
                    // wo in the upper hemisphere (sampling needs it), some near grazing.
                    let t = if i % 8 == 0 { 1.5 + 0.07 * rng.next_f32() } else { 1.5 * rng.next_f32() };
                    a.set(i, crate::sampling::square_to_uniform_sphere(rng.next_vec2()));
                    b.set(i, spherical_direction(t, 6.283 * rng.next_f32()));
                    u.set(i, rng.next_vec3());
                }
                let mut out = [[0f32; 10]; LANES];
                crate::mf_dispatch!(mf.variant(), lanes(mf, &a, &b, &u, &mut out));
                for i in 0..LANES {
                    let want = quantities(&mf, a.get(i), b.get(i), u.x[i], u.y[i]);
                    for k in 0..10 {
                        assert!(
                            out[i][k].to_bits() == want[k].to_bits() || (out[i][k].is_nan() && want[k].is_nan()),
                            "{level:?} {mf:?} quantity {k} lane {i}: {} vs {}",
                            out[i][k],
                            want[k]
                        );
                    }
                }
            }
        }
        crate::simd::set_level(before);
    }
}
