//! Branch-free `f32` math for lane loops.
//!
//! `f32::sin_cos`, `exp` and `ln` are calls into libm, which stop LLVM from
//! vectorizing the loop they sit in. These are polynomial versions (Cephes'
//! single-precision coefficients, S. L. Moshier) written with selects only,
//! so a `for i in 0..LANES` loop over them becomes AVX2 code under
//! [`crate::simd_dispatch!`]. Accuracy: within 2 ulp of the libm result on the
//! ranges used by sampling (|x| ≤ 10⁴ for `sincos`).

use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, LN_2, PI};

/// (sin x, cos x).
#[inline(always)]
pub fn sincos(x: f32) -> (f32, f32) {
    const FOUR_OVER_PI: f32 = 4.0 * FRAC_1_PI;
    // π/4 split in three parts so that the reduction is exact (Cody & Waite).
    const DP1: f32 = 0.785_156_25;
    const DP2: f32 = 2.418_756_5e-4;
    const DP3: f32 = 3.774_895e-8;
    let ax = x.abs();
    // Octant index as an even float (kept in floats: float→int casts and
    // integer bit tests would stop the loop from vectorizing).
    let q = (ax * FOUR_OVER_PI).floor();
    let y = q + (q - 2.0 * (q * 0.5).floor());
    let r = ((ax - y * DP1) - y * DP2) - y * DP3;
    let z = r * r;
    let ps = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let pc = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    let j = y - 8.0 * (y * 0.125).floor(); // 0, 2, 4 or 6
    let swap = j == 2.0 || j == 6.0;
    let (s, c) = if swap { (pc, ps) } else { (ps, pc) };
    let s_neg = (j >= 4.0) != (x < 0.0);
    let c_neg = j == 2.0 || j == 4.0;
    (if s_neg { -s } else { s }, if c_neg { -c } else { c })
}

/// atan2 with selects only (Cephes' `atanf` polynomial on [0, tan π/8] after
/// reduction), as libm's on signed zeros; error below 2e-7 rad.
#[inline(always)]
pub fn atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    // r = t or (t − 1)/(t + 1) for t = lo/hi, in one division.
    let big = lo > 0.414_213_57 * hi;
    let (num, den) = if big { (lo - hi, lo + hi) } else { (lo, hi) };
    let r = if hi > 0.0 { num / den } else { 0.0 };
    let z = r * r;
    let p = (((8.053_744_5e-2 * z - 1.387_768_6e-1) * z + 1.997_771_1e-1) * z - 3.333_294_9e-1) * z * r + r;
    let a = if big { FRAC_PI_4 + p } else { p };
    let a = if ay > ax { FRAC_PI_2 - a } else { a };
    let a = if x.is_sign_negative() { PI - a } else { a };
    a.copysign(y)
}

/// `(x as usize).min(last)` for x ≥ 0 or NaN (NaN gives 0), without the
/// saturating conversion, which does not vectorize well.
#[inline(always)]
pub fn cell_index(x: f32, last: i32) -> i32 {
    let x = x.max(0.0).min(last as f32);
    // SAFETY: x is in [0, last] (max turns NaN into 0).
    unsafe { x.to_int_unchecked::<i32>() }
}

/// v · 2ⁿ for an integral n in [−149, 128], built from exponent bits in two
/// halves so that neither overflows the exponent field.
#[inline(always)]
fn times_pow2(v: f32, n: f32) -> f32 {
    let n1 = (n * 0.5).floor();
    let n2 = n - n1;
    v * pow2_half(n1) * pow2_half(n2)
}

/// 2ᵏ for an integral k in [−75, 64] (NaN gives 2⁻⁷⁵; the caller's value is
/// NaN then anyway). Not `k as i32`: that saturating conversion has no AVX2
/// instruction, and LLVM turned it into 8 scalar conversions and 16 compares
/// per vector in every kernel with an `exp` (Beckmann D, principled).
#[inline(always)]
fn pow2_half(k: f32) -> f32 {
    // SAFETY: max/min put k (NaN included) in [−75, 64], inside i32.
    let k = unsafe { k.max(-75.0).min(64.0).to_int_unchecked::<i32>() };
    f32::from_bits(((k + 127) << 23) as u32)
}

/// eˣ; 0 below −87.3 and +∞ above 88.7.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const C1: f32 = 0.693_359_4;
    const C2: f32 = -2.121_944_4e-4;
    let xc = x.clamp(-87.33654, 88.72283);
    let n = (xc * LOG2E + 0.5).floor();
    let r = (xc - n * C1) - n * C2;
    let z = r * r;
    let p = ((((1.987_569_1e-4 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r + 1.666_666_5e-1) * r + 5.000_000_1e-1;
    let e = p * z + r + 1.0;
    let v = times_pow2(e, n);
    if x < -87.33654 {
        0.0
    } else if x > 88.72283 {
        f32::INFINITY
    } else {
        v
    }
}

/// ln x for x > 0 (normal or subnormal); −∞ at 0, NaN below 0.
#[inline(always)]
pub fn ln(x: f32) -> f32 {
    const SQRT_HALF: f32 = std::f32::consts::FRAC_1_SQRT_2;
    // Subnormals: scale into the normal range first.
    let tiny = x < f32::MIN_POSITIVE;
    let xs = if tiny { x * 8_388_608.0 } else { x };
    let bits = xs.to_bits();
    let mut e = ((bits >> 23) & 0xff) as i32 - 126;
    let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000); // in [0.5, 1)
    if m < SQRT_HALF {
        e -= 1;
        m = m + m - 1.0;
    } else {
        m -= 1.0;
    }
    let z = m * m;
    let p = ((((((((7.037_683_6e-2 * m - 1.151_461e-1) * m + 1.167_699_9e-1) * m - 1.242_014_1e-1) * m + 1.424_932_3e-1) * m - 1.666_805_8e-1) * m + 2.000_071_4e-1) * m - 2.499_999_4e-1) * m
        + 3.333_333e-1)
        * m
        * z;
    let ef = e as f32 - if tiny { 23.0 } else { 0.0 };
    let y = p - 0.5 * z + m;
    let v = y + ef * LN_2;
    if x == 0.0 {
        f32::NEG_INFINITY
    } else if !(x >= 0.0) {
        f32::NAN
    } else if x == f32::INFINITY {
        f32::INFINITY
    } else {
        v
    }
}

/// 2ˣ: the integer part exactly as an exponent, e^(f ln 2) for the rest
/// (|f| ≤ 1/2); within 3 ulp of libm where the result is normal.
#[inline(always)]
pub fn exp2(x: f32) -> f32 {
    let xc = x.clamp(-149.0, 128.0);
    let n = (xc + 0.5).floor();
    let frac = exp((xc - n) * LN_2);
    let v = times_pow2(frac, n);
    if x < -149.0 {
        0.0
    } else if x >= 128.0 {
        f32::INFINITY
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_matches_libm() {
        let mut rng = crate::sampling::Pcg32::new(11, 3);
        let mut worst = 0f32;
        for k in 0..200_000 {
            let (y, x) = match k % 4 {
                0 => (rng.next_f32() * 2.0 - 1.0, rng.next_f32() * 2.0 - 1.0),
                1 => (1e-6 * (rng.next_f32() - 0.5), rng.next_f32() * 2.0 - 1.0),
                2 => (rng.next_f32() * 2.0 - 1.0, 1e-6 * (rng.next_f32() - 0.5)),
                _ => (1e3 * (rng.next_f32() - 0.5), 1e-3 * (rng.next_f32() - 0.5)),
            };
            worst = worst.max((atan2(y, x) - y.atan2(x)).abs());
        }
        assert!(worst < 4e-7, "worst atan2 error {worst}");
        for (y, x) in [(0.0f32, 0.0f32), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, -0.0)] {
            assert_eq!(atan2(y, x).to_bits(), y.atan2(x).to_bits(), "atan2({y}, {x})");
        }
    }

    fn ulps(a: f32, b: f32) -> f32 {
        (a - b).abs() / (b.abs().max(f32::MIN_POSITIVE) * f32::EPSILON)
    }

    #[test]
    fn sincos_matches_libm() {
        let mut worst: f32 = 0.0;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4 * std::f32::consts::PI;
            let (s, c) = sincos(x);
            let (s0, c0) = (x as f64).sin_cos();
            worst = worst.max((s as f64 - s0).abs() as f32).max((c as f64 - c0).abs() as f32);
        }
        assert!(worst < 2.5e-7, "sincos abs error {worst}");
        assert_eq!(sincos(0.0), (0.0, 1.0));
    }

    #[test]
    fn exp_matches_libm() {
        let mut worst: f32 = 0.0;
        for i in -87_000..=88_000 {
            let x = i as f32 * 1e-3;
            worst = worst.max(ulps(exp(x), (x as f64).exp() as f32));
        }
        assert!(worst <= 2.0, "exp ulps {worst}");
        assert_eq!(exp(-100.0), 0.0);
        assert_eq!(exp(100.0), f32::INFINITY);
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(f32::NAN).is_nan() && exp2(f32::NAN).is_nan());
    }

    #[test]
    fn ln_matches_libm() {
        let mut worst: f32 = 0.0;
        let mut x = 1e-44f32;
        while x < 1e38 {
            let r = (x as f64).ln() as f32;
            if r.abs() > 1e-3 {
                worst = worst.max(ulps(ln(x), r));
            } else {
                assert!((ln(x) - r).abs() < 1e-9);
            }
            x = (x * 1.0137).max(f32::from_bits(x.to_bits() + 1));
        }
        assert!(worst <= 2.0, "ln ulps {worst}");
        assert_eq!(ln(0.0), f32::NEG_INFINITY);
        assert!(ln(-1.0).is_nan());
        assert_eq!(ln(1.0), 0.0);
    }

    #[test]
    fn exp2_matches_libm() {
        for i in -1200..=1200 {
            let x = i as f32 * 0.1;
            assert!(ulps(exp2(x), x.exp2()) <= 3.0, "exp2({x})");
        }
    }
}
