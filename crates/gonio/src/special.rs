//! The error function and its inverse, once, over any [`Real`]: the scalar
//! path, the lane kernels (f32 in a `for i in 0..LANES` loop) and dual
//! numbers share these coefficient tables.
//!
//! - erf: Dr.Jit's single-precision minimax fit (as Mitsuba 3 computes it,
//!   ≤ 3.8 ulp): x·p(x²) on |x| < 1, 1 − 2^(r(|x|)·|x|) beyond.
//! - erfinv: Giles, "Approximating the erfinv function" (GPU Computing Gems
//!   Jade Edition, 2011), as Dr.Jit.
//!
//! Branch-free: both pieces are computed and one is selected.

use crate::real::Real;

/// erf on |x| < 1: x · p(x²).
const ERF_NEAR: [f32; 6] =
    [1.1283791065216064, -0.37612321972846985, 0.11280174553394318, -0.026711273938417435, 0.004917544312775135, -0.0005631422391161323];
/// erf on |x| ≥ 1: 1 − 2^(r(|x|)·|x|).
const ERF_FAR: [f32; 7] = [
    -1.6282821893692017,
    -0.916246235370636,
    -0.15359553694725037,
    0.03469531983137131,
    -0.005498334299772978,
    0.0005341702490113676,
    -2.3643011445528828e-05,
];
/// Giles' central (w < 5) and tail polynomials.
const ERFINV_CENTRAL: [f32; 9] = [
    1.50140941,
    0.246640727,
    -0.00417768164,
    -0.00125372503,
    0.00021858087,
    -4.39150654e-06,
    -3.5233877e-06,
    3.43273939e-07,
    2.81022636e-08,
];
const ERFINV_TAIL: [f32; 9] =
    [2.83297682, 1.00167406, 0.00943887047, -0.0076224613, 0.00573950773, -0.00367342844, 0.00134934322, 0.000100950558, -0.000200214257];

#[inline(always)]
fn horner<R: Real, const N: usize>(c: &[f32; N], x: R) -> R {
    let mut acc = R::c(0.0);
    let mut i = N;
    while i > 0 {
        i -= 1;
        acc = acc * x + c[i];
    }
    acc
}

/// The error function.
#[inline(always)]
pub fn erf<R: Real>(x: R) -> R {
    let xa = x.abs();
    let near = x * horner(&ERF_NEAR, x * x);
    let far = R::c(1.0) - erfc_far(xa);
    // 2^(r·x) underflows to 0 far out; guard a NaN from the polynomial anyway.
    let far = R::select(far.abs() < R::c(f32::INFINITY), far, R::c(1.0));
    let far = R::select(x < R::c(0.0), -far, far);
    R::select(xa < R::c(1.0), near, far)
}

/// 1 − erf(x) for x ≥ 1, without cancellation (the far piece of [`erf`]).
#[inline(always)]
pub fn erfc_far<R: Real>(x: R) -> R {
    (horner(&ERF_FAR, x) * x).exp2()
}

/// The inverse error function on (−1, 1).
#[inline(always)]
pub fn erfinv<R: Real>(x: R) -> R {
    let w = -((R::c(1.0) - x) * (R::c(1.0) + x)).ln();
    let central = horner(&ERFINV_CENTRAL, w - 2.5);
    let tail = horner(&ERFINV_TAIL, w.sqrt() - 3.0);
    R::select(w < R::c(5.0), central, tail) * x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// erf in double precision by its Maclaurin series (|x| ≤ 2) or the
    /// continued fraction of erfc (|x| > 2): independent of the fits above.
    fn erf_f64(x: f64) -> f64 {
        let a = x.abs();
        let v = if a <= 2.0 {
            let (mut term, mut sum, mut n) = (a, a, 0.0);
            while term.abs() > 1e-17 * sum.abs() {
                n += 1.0;
                term *= -a * a / n;
                sum += term / (2.0 * n + 1.0);
            }
            sum * std::f64::consts::FRAC_2_SQRT_PI
        } else {
            // erfc(a) = exp(−a²)/√π · 1/(a + 1/2/(a + 1/(a + 3/2/(a + ...)))).
            let mut f = 0.0;
            for k in (1..200).rev() {
                f = (k as f64 * 0.5) / (a + f);
            }
            1.0 - (-a * a).exp() / std::f64::consts::PI.sqrt() / (a + f)
        };
        v.copysign(x)
    }

    #[test]
    fn erf_matches_reference() {
        // Abramowitz & Stegun table 7.1, then the independent series.
        for (x, e) in [(0.1f64, 0.1124629160), (0.5, 0.5204998778), (1.0, 0.8427007929), (2.0, 0.9953222650), (3.5, 0.9999992569)] {
            assert!((erf_f64(x) - e).abs() < 1e-9, "reference erf({x})");
            let x = x as f32;
            assert!((erf(x) as f64 - e).abs() < 4e-7, "erf({x}) = {}", erf(x));
            assert!((erf(-x) as f64 + e).abs() < 4e-7);
        }
        let mut worst = 0f64;
        for i in -60_000..=60_000 {
            let x = i as f32 * 1e-4;
            worst = worst.max((erf(x) as f64 - erf_f64(x as f64)).abs());
        }
        assert!(worst < 4e-7, "erf abs error {worst}");
        assert_eq!(erf(20.0f32), 1.0);
        assert_eq!(erf(-20.0f32), -1.0);
        for x in [1.0f32, 1.5, 2.5, 3.5] {
            let exact = 1.0 - erf_f64(x as f64);
            assert!(((erfc_far(x) as f64 - exact) / exact).abs() < 1e-5, "erfc({x})");
        }
    }

    #[test]
    fn erfinv_inverts_erf() {
        let mut worst = 0f64;
        for i in -9999..=9999 {
            // The f32 input exactly: near ±1 its rounding dominates otherwise.
            let y = (i as f64 / 10_000.0) as f32 as f64;
            let x = erfinv(y as f32) as f64;
            // |erf(x) − y| over the slope of erf at x: the error in x.
            let slope = std::f64::consts::FRAC_2_SQRT_PI * (-x * x).exp();
            worst = worst.max((erf_f64(x) - y).abs() / slope / x.abs().max(1e-3));
        }
        assert!(worst < 2e-6, "erfinv relative error {worst}");
        assert_eq!(erfinv(0.0f32), 0.0);
    }
}
