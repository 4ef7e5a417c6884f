//! Forward-mode dual numbers: a value and its derivatives with respect to
//! `N` parameters, carried through a formula written over [`Real`]
//! (Griewank & Walther, "Evaluating Derivatives", SIAM 2008, ch. 3). The
//! fitter evaluates a model's formula over `Dual<N>` to get f and ∂f/∂θ in
//! one pass instead of `N + 1` finite-difference evaluations.
//!
//! Comparisons and `select` act on values, so at a kink (min, max, clamp)
//! the derivative is that of the branch taken, a one-sided derivative.

use super::Real;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// `v + Σ d[j] εⱼ` with εⱼ εₖ = 0: the value and its gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    pub v: f32,
    pub d: [f32; N],
}

impl<const N: usize> Default for Dual<N> {
    #[inline(always)]
    fn default() -> Self {
        Dual { v: 0.0, d: [0.0; N] }
    }
}

impl<const N: usize> Dual<N> {
    /// The `j`-th independent variable at value `v` (∂/∂θⱼ = 1).
    #[inline(always)]
    pub fn var(v: f32, j: usize) -> Self {
        let mut d = [0.0; N];
        d[j] = 1.0;
        Dual { v, d }
    }
    /// `a·self` in the derivatives and `f` as the value: the chain rule f(g(θ)) with f′(g) = a.
    #[inline(always)]
    fn chain(self, f: f32, a: f32) -> Self {
        let mut d = self.d;
        for x in d.iter_mut() {
            *x *= a;
        }
        Dual { v: f, d }
    }
}

impl<const N: usize> PartialOrd for Dual<N> {
    #[inline(always)]
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        self.v.partial_cmp(&o.v)
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for (a, b) in self.d.iter_mut().zip(o.d) {
            *a += b;
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        for (a, b) in self.d.iter_mut().zip(o.d) {
            *a -= b;
        }
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for j in 0..N {
            d[j] = self.d[j] * o.v + self.v * o.d[j];
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let r = 1.0 / o.v;
        let q = self.v * r;
        let mut d = [0.0; N];
        for j in 0..N {
            d[j] = (self.d[j] - q * o.d[j]) * r;
        }
        Dual { v: q, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.v, -1.0)
    }
}

impl<const N: usize> AddAssign for Dual<N> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<const N: usize> SubAssign for Dual<N> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<const N: usize> MulAssign for Dual<N> {
    #[inline(always)]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl<const N: usize> Add<f32> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: f32) -> Self {
        self.v += o;
        self
    }
}
impl<const N: usize> Sub<f32> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: f32) -> Self {
        self.v -= o;
        self
    }
}
impl<const N: usize> Mul<f32> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f32) -> Self {
        self.chain(self.v * o, o)
    }
}
impl<const N: usize> Div<f32> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f32) -> Self {
        let r = 1.0 / o;
        self.chain(self.v * r, r)
    }
}

impl<const N: usize> Real for Dual<N> {
    #[inline(always)]
    fn c(v: f32) -> Self {
        Dual { v, d: [0.0; N] }
    }
    #[inline(always)]
    fn value(self) -> f32 {
        self.v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        // d√x = dx / (2√x); at x = 0 the derivative is infinite, kept finite (0) for the optimizer.
        self.chain(s, if s > 0.0 { 0.5 / s } else { 0.0 })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.chain(self.v.abs(), if self.v < 0.0 { -1.0 } else { 1.0 })
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        // d atan2(y, x) = (x dy − y dx) / (x² + y²)
        let r = 1.0 / (self.v * self.v + x.v * x.v);
        let mut d = [0.0; N];
        for j in 0..N {
            d[j] = (x.v * self.d[j] - self.v * x.d[j]) * r;
        }
        Dual { v: self.v.atan2(x.v), d }
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        self * a + b
    }
    #[inline(always)]
    fn powf(self, e: Self) -> Self {
        // x^e with d = e x^(e−1) dx + x^e ln x de; 0^e = 0 (e > 0) with a zero derivative.
        if self.v <= 0.0 {
            return Self::c(if self.v == 0.0 && e.v > 0.0 { 0.0 } else { self.v.powf(e.v) });
        }
        let p = self.v.powf(e.v);
        let a = e.v * p / self.v;
        let b = p * self.v.ln();
        let mut d = [0.0; N];
        for j in 0..N {
            d[j] = a * self.d[j] + b * e.d[j];
        }
        Dual { v: p, d }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type D = Dual<2>;

    /// Central difference in f64 of a two-argument function given as f32 formula over Real.
    fn check(f: impl Fn(D, D) -> D, g: impl Fn(f64, f64) -> f64, x: f64, y: f64) {
        let r = f(D::var(x as f32, 0), D::var(y as f32, 1));
        let h = 1e-6;
        let dx = (g(x + h, y) - g(x - h, y)) / (2.0 * h);
        let dy = (g(x, y + h) - g(x, y - h)) / (2.0 * h);
        assert!((r.v as f64 - g(x, y)).abs() <= 1e-5 * g(x, y).abs().max(1.0), "value {} vs {}", r.v, g(x, y));
        for (a, b) in [(r.d[0] as f64, dx), (r.d[1] as f64, dy)] {
            assert!((a - b).abs() <= 1e-4 * b.abs().max(1e-3), "derivative {a} vs {b}");
        }
    }

    #[test]
    fn rules_match_central_differences() {
        check(|x, y| x * y + x / y - y * 3.0 + x / 2.0, |x, y| x * y + x / y - 3.0 * y + x / 2.0, 0.7, 1.3);
        check(|x, y| (x * y).sqrt().exp() - y.ln(), |x, y| (x * y).sqrt().exp() - y.ln(), 0.4, 2.1);
        check(|x, y| { let (s, c) = (x * y).sin_cos(); s * c + x.abs() }, |x, y| (x * y).sin() * (x * y).cos() + x.abs(), -0.8, 0.9);
        check(|x, y| y.atan2(x) + x.powf(y), |x, y| y.atan2(x) + x.powf(y), 0.6, 1.7);
        check(|x, y| (-x).max(y).recip(), |x, y| 1.0 / (-x).max(y), 0.2, 0.9);
    }

    #[test]
    fn comparisons_use_values() {
        let (a, b) = (D::var(1.0, 0), D::var(2.0, 1));
        assert!(a < b && Real::min(a, b) == a && Real::max(a, b) == b);
        assert_eq!(D::c(3.0).d, [0.0, 0.0]);
        assert_eq!(Real::clamp(D::var(5.0, 0), 0.0, 1.0).d, [0.0, 0.0]);
    }
}
