//! Fresnel's equations: dielectric (s, p and unpolarized, from either side),
//! conductors with an exact complex index of refraction, and Schlick's
//! approximation.
//!
//! `eta` is always the relative IOR η_int / η_ext of the interface, and the
//! sign of `cos_theta_i` says on which side the light arrives (> 0: outside),
//! as in Mitsuba 3's `fresnel()` (Hecht, *Optics*, §4.6; pbrt-v4 §9.3).

use crate::color::Rgb;
use crate::real::{self, Real};

/// Unpolarized dielectric reflectance. Returns (R, cos θt, η_it, η_ti):
/// the signed cosine of the transmitted direction (opposite side to the
/// incident one), and the relative IORs incident/transmitted and back.
/// Under total internal reflection R = 1 and cos θt = 0.
///
/// One formulation for the scalar path and the lane kernels (selects only;
/// ½ (a_s² + a_p²) over one division; 1/η is loop-invariant in a lane loop).
#[inline(always)]
pub fn dielectric<R: Real>(cos_theta_i: R, eta: R) -> (R, R, R, R) {
    let (num, den, ct, eta_it, eta_ti) = dielectric_terms(cos_theta_i, R::c(1.0), eta);
    (num / den, R::select(cos_theta_i >= R::c(0.0), -ct, ct), eta_it, eta_ti)
}

/// [`dielectric`]'s R as a fraction (num, den) for a cosine given unnormalized,
/// `c` = cos θi √l (the incident direction's dot product with a normal of
/// squared length `l`): R is homogeneous of degree 0 in (cos θi, cos θt), and
/// l cos²θt = l − (l − c²)/η², so the normalization's square root and division
/// drop out, and a kernel can fold R's division into its own. R = num / den and
/// 1 − R = (den − num) / den, with den > 0; the special cases of `dielectric`
/// give (1, 1) (total internal reflection, grazing incidence, an underflowing
/// denominator) and (0, 1) (η = 1).
#[inline(always)]
pub fn dielectric_fraction<R: Real>(c: R, l: R, eta: R) -> (R, R) {
    let (num, den, _, _, _) = dielectric_terms(c, l, eta);
    (num, den)
}

/// R = num / den of the cosine c = cos θi √l, with |cos θt| √l, η_it and η_ti.
/// ½ (a_s² + a_p²) over one division (1/η is loop-invariant in a lane loop).
/// With l = 1 these are `dielectric`'s terms (the same operations, the same bits).
#[inline(always)]
fn dielectric_terms<R: Real>(c: R, l: R, eta: R) -> (R, R, R, R, R) {
    let outside = c >= R::c(0.0);
    let inv_eta = eta.recip();
    let eta_it = R::select(outside, eta, inv_eta);
    let eta_ti = R::select(outside, inv_eta, eta);
    let cos_t2 = ((-c).mul_add(c, l) * eta_ti).mul_add(-eta_ti, l);
    let ci = c.abs();
    let ct = cos_t2.safe_sqrt();
    // a_s = ns / ds, a_p = np / dp.
    let (ns, ds) = ((-eta_it).mul_add(ct, ci), eta_it.mul_add(ct, ci));
    let (np, dp) = ((-eta_it).mul_add(ci, ct), eta_it.mul_add(ci, ct));
    let (ns_dp, np_ds) = (ns * dp, np * ds);
    let num = ns_dp.mul_add(ns_dp, np_ds * np_ds) * 0.5;
    let den = (ds * dp) * (ds * dp);
    // Total internal reflection, grazing incidence, and a denominator that
    // underflows (ci² ≈ 0 at TIR: 0/0) all reflect everything. num ≤ den ⇔
    // R ≤ 1 for den > 0 (R rounds to 1 where num just exceeds den); both
    // comparisons fail on NaN.
    let full = ci == R::c(0.0) || cos_t2 <= R::c(0.0) || !(num <= den && den > R::c(0.0));
    let one = R::c(1.0);
    let num = R::select(eta == one, R::c(0.0), R::select(full, one, num));
    (num, R::select(full, one, den), ct, eta_it, eta_ti)
}

/// Dielectric reflectances of s- and p-polarized light (Rs, Rp).
pub fn dielectric_polarized(cos_theta_i: f32, eta: f32) -> (f32, f32) {
    let eta_it = if cos_theta_i >= 0.0 { eta } else { 1.0 / eta };
    let ci = cos_theta_i.abs().min(1.0);
    let cos_t2 = 1.0 - (1.0 - ci * ci) / (eta_it * eta_it);
    if eta == 1.0 {
        return (0.0, 0.0);
    }
    if cos_t2 <= 0.0 || ci == 0.0 {
        return (1.0, 1.0);
    }
    let ct = cos_t2.sqrt();
    let a_s = (ci - eta_it * ct) / (ci + eta_it * ct);
    let a_p = (eta_it * ci - ct) / (eta_it * ci + ct);
    (a_s * a_s, a_p * a_p)
}

/// Unpolarized reflectance of a conductor with complex IOR η + i k relative
/// to the outside medium, for cos θi in [0, 1] (exact; Born & Wolf).
#[inline(always)]
pub fn conductor<R: Real>(cos_theta_i: R, eta: R, k: R) -> R {
    let (rs, rp) = conductor_polarized(cos_theta_i, eta, k);
    (rs + rp) * 0.5
}

/// Conductor reflectances (Rs, Rp) for s- and p-polarized light. Selects
/// only, one division for both; η² − k² and 4η²k² are loop-invariant in a
/// lane loop.
#[inline(always)]
pub fn conductor_polarized<R: Real>(cos_theta_i: R, eta: R, k: R) -> (R, R) {
    let c = cos_theta_i.clamp(0.0, 1.0);
    let c2 = c * c;
    let s2 = (-c).mul_add(c, R::c(1.0));
    let s4 = s2 * s2;
    let t1 = eta.mul_add(eta, -(k * k)) - s2;
    let a2pb2 = t1.mul_add(t1, k * k * eta * eta * 4.0).safe_sqrt();
    let a = ((a2pb2 + t1) * 0.5).safe_sqrt();
    let term1 = a2pb2 + c2;
    let term2 = c * a * 2.0;
    let term3 = a2pb2.mul_add(c2, s4);
    let term4 = term2 * s2;
    // rs = (t1 − t2) / (t1 + t2), rp = rs (t3 − t4) / (t3 + t4).
    let inv = ((term1 + term2) * (term3 + term4)).recip();
    let rs = (term1 - term2) * (term3 + term4) * inv;
    let rp = (term1 - term2) * (term3 - term4) * inv;
    let fix = |x: R| R::select(x.abs() < R::c(f32::INFINITY), x.clamp(0.0, 1.0), R::c(1.0));
    (fix(rs), fix(rp))
}

/// RGB conductor reflectance, over any [`Real`] (η and k per channel).
#[inline(always)]
pub fn conductor_rgb<R: Real>(cos_theta_i: R, eta: impl Into<real::Rgb<R>>, k: impl Into<real::Rgb<R>>) -> real::Rgb<R> {
    let (eta, k) = (eta.into(), k.into());
    real::Rgb::new(conductor(cos_theta_i, eta.x, k.x), conductor(cos_theta_i, eta.y, k.y), conductor(cos_theta_i, eta.z, k.z))
}

/// Schlick's weight (1 − |cos θ|)⁵, clamped to [0, 1], over any [`Real`].
#[inline(always)]
pub fn schlick_weight<R: Real>(cos_theta: R) -> R {
    let m = (R::c(1.0) - cos_theta.abs()).clamp(0.0, 1.0);
    let m2 = m * m;
    m2 * m2 * m
}

/// Schlick's approximation F0 + (1 − F0)(1 − cos θ)⁵ (Schlick 1994).
#[inline]
pub fn schlick(cos_theta: f32, f0: f32) -> f32 {
    f0 + (1.0 - f0) * schlick_weight(cos_theta)
}

#[inline]
pub fn schlick_rgb(cos_theta: f32, f0: Rgb) -> Rgb {
    f0 + (Rgb::ONE - f0) * schlick_weight(cos_theta)
}

/// Normal-incidence reflectance ((η − 1)/(η + 1))² of a dielectric.
#[inline]
pub fn f0_from_ior(eta: f32) -> f32 {
    let r = (eta - 1.0) / (eta + 1.0);
    r * r
}

/// Critical angle arcsin(η_t / η_i) for light going from η_i to η_t; `None`
/// when η_t ≥ η_i (no total internal reflection).
pub fn critical_angle(eta_i: f32, eta_t: f32) -> Option<f32> {
    if eta_t >= eta_i {
        None
    } else {
        Some((eta_t / eta_i).asin())
    }
}

/// Brewster's angle arctan(η_t / η_i), where Rp = 0.
pub fn brewster_angle(eta_i: f32, eta_t: f32) -> f32 {
    (eta_t / eta_i).atan()
}

/// Average dielectric reflectance over the hemisphere weighted by cos θ
/// (2 ∫ F cos θ sin θ dθ), by Gauss-Legendre quadrature. Used for the
/// internal reflection of `plastic` and for closed-form albedo tests.
pub fn dielectric_diffuse_reflectance(eta: f32) -> f32 {
    // Substitute x = cos θ ∈ [0,1]: F̄ = 2 ∫ F(x) x dx.
    let (nodes, weights) = gauss_legendre_32();
    let mut acc = 0.0f64;
    for (x, w) in nodes.iter().zip(weights.iter()) {
        let c = 0.5 * (x + 1.0);
        let (f, _, _, _) = dielectric(c as f32, eta);
        acc += 0.5 * w * 2.0 * f as f64 * c;
    }
    acc as f32
}

/// 32-point Gauss-Legendre nodes and weights on [-1, 1], computed by Newton
/// iteration on the Legendre polynomial.
pub fn gauss_legendre_32() -> ([f64; 32], [f64; 32]) {
    gauss_legendre::<32>()
}

pub fn gauss_legendre<const N: usize>() -> ([f64; N], [f64; N]) {
    let mut x = [0.0; N];
    let mut w = [0.0; N];
    let n = N as f64;
    for i in 0..N {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=N {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            dp = n * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-15 {
                break;
            }
        }
        x[N - 1 - i] = z;
        w[N - 1 - i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unnormalized fraction against `dielectric` of the normalized cosine,
    /// from both sides, through total internal reflection, for |H|² from 0.01 to 100.
    #[test]
    fn dielectric_fraction_is_dielectric_of_the_normalized_cosine() {
        for eta in [1.0f32, 1.000_1, 1.5046, 1.0 / 1.5046, 2.4, 0.3, 40.0] {
            for l in [0.01f32, 0.7, 1.0, 3.9, 100.0] {
                for i in -200..=200 {
                    let cos = i as f32 / 200.0;
                    let (num, den) = dielectric_fraction(cos * l.sqrt(), l, eta);
                    let want = dielectric(cos, eta).0;
                    assert!(den > 0.0 && num >= 0.0 && num <= den, "η {eta} l {l} cos {cos}: {num} / {den}");
                    let r = num / den;
                    // Near the critical angle cos²θt = 1 − (1 − cos²θi)/η² cancels: both
                    // float32 forms lose digits there in proportion to 1/|cos²θt|.
                    let eta_ti = if cos >= 0.0 { 1.0 / eta as f64 } else { eta as f64 };
                    let ct2 = (1.0 - (1.0 - (cos as f64).powi(2)) * eta_ti * eta_ti).abs();
                    let tol = 2e-6 + 2e-5 * want as f64 + 1e-7 / ct2;
                    assert!(((r - want).abs() as f64) <= tol, "η {eta} l {l} cos {cos}: {r} vs {want}");
                }
            }
        }
    }

    #[test]
    fn water_normal_and_grazing() {
        let (r, _, _, _) = dielectric(1.0f32, 1.333);
        assert!((r - 0.0204).abs() < 1e-3, "{r}");
        let (r, _, _, _) = dielectric(1e-4f32, 1.333);
        assert!(r > 0.99, "{r}");
    }

    #[test]
    fn brewster_zeroes_rp() {
        let eta = 1.5;
        let tb = brewster_angle(1.0, eta);
        let (rs, rp) = dielectric_polarized(tb.cos(), eta);
        assert!(rp < 1e-8 && rs > 0.1, "{rs} {rp}");
    }

    #[test]
    fn total_internal_reflection_past_critical_angle() {
        let eta = 1.333;
        let tc = critical_angle(eta, 1.0).unwrap();
        let (r, ct, _, _) = dielectric(-(tc + 0.01).cos(), eta);
        assert_eq!(r, 1.0);
        assert_eq!(ct, 0.0);
        let (r, _, _, _) = dielectric(-(tc - 0.01).cos(), eta);
        assert!(r < 1.0);
    }

    #[test]
    fn polarized_average_is_unpolarized() {
        for i in 0..50 {
            let c = -1.0 + 2.0 * i as f32 / 49.0;
            let (rs, rp) = dielectric_polarized(c, 1.5);
            let (r, _, _, _) = dielectric(c, 1.5);
            assert!((0.5 * (rs + rp) - r).abs() < 1e-5, "{c}");
        }
    }

    #[test]
    fn conductor_with_zero_k_is_dielectric() {
        for i in 1..20 {
            let c = i as f32 / 19.0;
            let a = conductor(c, 1.5, 0.0);
            let (b, _, _, _) = dielectric(c, 1.5);
            assert!((a - b).abs() < 1e-4, "{c}: {a} vs {b}");
        }
    }

    #[test]
    fn gauss_legendre_integrates_polynomials() {
        let (x, w) = gauss_legendre_32();
        let i: f64 = x.iter().zip(w.iter()).map(|(x, w)| w * x.powi(6)).sum();
        assert!((i - 2.0 / 7.0).abs() < 1e-12);
    }

    /// The one-division forms against the textbook two-division amplitudes
    /// in double precision (Hecht §4.6), both sides, TIR and η = 1.
    #[test]
    fn dielectric_at_near_grazing_total_internal_reflection_is_one() {
        // cos θi so small that its square underflows: the amplitudes' 0/0 must not leak (was NaN).
        for eta in [1.5f32, 1.0 / 1.5, 0.9999, 1.0001] {
            for c in [1e-20f32, -1e-20, 1e-30, -1e-30, 1e-45, -1e-45] {
                let (r, cos_t, _, _) = dielectric(c, eta);
                assert!((0.0..=1.0).contains(&r) && cos_t.is_finite(), "eta {eta} cos {c}: R = {r}, cos_t = {cos_t}");
                let tir = 1.0 - (1.0 - c * c) * if c >= 0.0 { 1.0 / (eta * eta) } else { eta * eta } <= 0.0;
                if tir {
                    assert_eq!(r, 1.0, "eta {eta} cos {c}: total internal reflection");
                }
            }
        }
    }

    #[test]
    fn dielectric_and_conductor_match_textbook_forms() {
        for eta in [1.0f64, 1.5, 1.0 / 1.5, 2.4, 1.0 / 2.4] {
            for i in -1000..=1000 {
                let c = i as f64 / 1000.0;
                let eta_it = if c >= 0.0 { eta } else { 1.0 / eta };
                let ci = c.abs();
                let ct2 = 1.0 - (1.0 - ci * ci) / (eta_it * eta_it);
                let want = if eta == 1.0 {
                    0.0
                } else if ct2 <= 0.0 || ci == 0.0 {
                    1.0
                } else {
                    let ct = ct2.sqrt();
                    let a_s = (ci - eta_it * ct) / (ci + eta_it * ct);
                    let a_p = (ct - eta_it * ci) / (ct + eta_it * ci);
                    0.5 * (a_s * a_s + a_p * a_p)
                };
                let (r, cos_t, _, eta_ti) = dielectric(c as f32, eta as f32);
                // f32 rounding of cos²θt is amplified by the square root near the critical angle.
                let tol = 2e-6 + 1e-6 / ct2.abs().sqrt().max(1e-3);
                assert!((r as f64 - want).abs() <= tol, "cos {c} eta {eta}: {r} vs {want}");
                assert!((cos_t as f64 + ct2.max(0.0).sqrt().copysign(c)).abs() <= tol, "cos θt at cos {c} eta {eta}: {cos_t}");
                assert!((eta_ti as f64 * eta_it - 1.0).abs() < 1e-6);
            }
        }
        // Conductor: against |r_s|², |r_p|² from complex arithmetic (Born & Wolf).
        for (eta, k) in [(0.2f64, 3.0f64), (1.5, 0.0), (2.8, 1.5), (0.15, 3.6)] {
            for i in 0..=200 {
                let c = i as f64 / 200.0;
                let (n_re, n_im) = (eta, k);
                let (s2, ci) = (1.0 - c * c, c);
                // cos θt · n = sqrt(n² − sin²θ) (complex).
                let (z_re, z_im) = (n_re * n_re - n_im * n_im - s2, 2.0 * n_re * n_im);
                let r = (z_re * z_re + z_im * z_im).sqrt().sqrt();
                let th = z_im.atan2(z_re) * 0.5;
                let (w_re, w_im) = (r * th.cos(), r * th.sin());
                let abs2 = |re: f64, im: f64| re * re + im * im;
                let rs = abs2(ci - w_re, -w_im) / abs2(ci + w_re, w_im);
                // r_p = (n² cos θ − w) / (n² cos θ + w).
                let (n2_re, n2_im) = (n_re * n_re - n_im * n_im, 2.0 * n_re * n_im);
                let rp = abs2(n2_re * ci - w_re, n2_im * ci - w_im) / abs2(n2_re * ci + w_re, n2_im * ci + w_im);
                let (a, b) = conductor_polarized(c as f32, eta as f32, k as f32);
                let tol = |x: f64| 3e-5 * x.max(1e-2);
                assert!((a as f64 - rs).abs() <= tol(rs) || (c == 0.0 && a == 1.0), "rs c {c} η {eta} k {k}: {a} vs {rs}");
                assert!((b as f64 - rp).abs() <= tol(rp) || (c == 0.0 && b == 1.0), "rp c {c} η {eta} k {k}: {b} vs {rp}");
            }
        }
    }
}
