//! The number type a formula is written over, so that each model's physics
//! is written once (as Mitsuba 3 writes it once over `Float`).
//!
//! A formula generic over [`Real`] is branch-free (comparisons give `bool`,
//! [`Real::select`] picks), so that:
//! - with `f32` it is the scalar path, and called per lane inside a
//!   `for i in 0..LANES` loop under `simd_dispatch!` it is the chunk kernel
//!   (LLVM vectorizes the monomorphized code);
//! - with a forward-mode dual number it gives parameter derivatives for the
//!   fitter from the same code.
//!
//! [`V3`] is the three-vector over any `Real` (glam's `Vec3` is `f32` only);
//! [`Rgb`] is the same type read as linear Rec.709 RGB (as `color::Rgb` is
//! glam's `Vec3`), with channel-wise products for a model's colour formula.

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

mod dual;
pub use dual::Dual;

/// A real number type: `f32`, or a type carrying `f32` values plus extra
/// information (derivatives). Comparisons compare values.
pub trait Real:
    Copy
    + Default
    + PartialEq
    + PartialOrd
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Add<f32, Output = Self>
    + Sub<f32, Output = Self>
    + Mul<f32, Output = Self>
    + Div<f32, Output = Self>
{
    /// A constant (derivative 0).
    fn c(v: f32) -> Self;
    /// The value, without derivatives.
    fn value(self) -> f32;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    fn sin_cos(self) -> (Self, Self);
    fn atan2(self, x: Self) -> Self;
    /// `self · a + b`.
    fn mul_add(self, a: Self, b: Self) -> Self;

    /// 2^self.
    #[inline(always)]
    fn exp2(self) -> Self {
        (self * std::f32::consts::LN_2).exp()
    }
    #[inline(always)]
    fn recip(self) -> Self {
        Self::c(1.0) / self
    }
    #[inline(always)]
    fn sqr(self) -> Self {
        self * self
    }
    #[inline(always)]
    fn powf(self, e: Self) -> Self {
        (self.ln() * e).exp()
    }
    /// `a` where `cond`, else `b` (both are computed: no branch).
    #[inline(always)]
    fn select(cond: bool, a: Self, b: Self) -> Self {
        if cond {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Self::select(self < o, self, o)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Self::select(self > o, self, o)
    }
    #[inline(always)]
    fn clamp(self, lo: f32, hi: f32) -> Self {
        self.max(Self::c(lo)).min(Self::c(hi))
    }
    /// √max(self, 0).
    #[inline(always)]
    fn safe_sqrt(self) -> Self {
        self.max(Self::c(0.0)).sqrt()
    }
    /// The value's sign bit (−0 counts as negative, as Dr.Jit's `mulsign`).
    #[inline(always)]
    fn is_sign_negative(self) -> bool {
        self.value().is_sign_negative()
    }
}

/// `f32`'s transcendental functions are the branch-free polynomials of
/// [`crate::simd::math`] (within 2 ulp of libm), not libm calls: a libm call
/// keeps a `for i in 0..LANES` loop over a generic formula from vectorizing,
/// and the scalar path must be the one-lane instance of the same arithmetic.
impl Real for f32 {
    #[inline(always)]
    fn c(v: f32) -> f32 {
        v
    }
    #[inline(always)]
    fn value(self) -> f32 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f32 {
        f32::abs(self)
    }
    #[inline(always)]
    fn exp(self) -> f32 {
        crate::simd::math::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> f32 {
        crate::simd::math::ln(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (f32, f32) {
        crate::simd::math::sincos(self)
    }
    #[inline(always)]
    fn atan2(self, x: f32) -> f32 {
        crate::simd::math::atan2(self, x)
    }
    #[inline(always)]
    fn mul_add(self, a: f32, b: f32) -> f32 {
        self * a + b
    }
    #[inline(always)]
    fn exp2(self) -> f32 {
        crate::simd::math::exp2(self)
    }
}

/// `f32` whose [`Real::mul_add`] is one fused multiply-add (`f32::mul_add`,
/// rounded once): the lane kernels' number type in `simd_dispatch!`'s arms
/// whose processor has FMA (AVX2 + FMA and AVX-512 on x86-64, every aarch64),
/// as Dr.Jit fuses `fmadd` there. It is not the scalar path's type: on
/// x86-64's baseline `f32::mul_add` is a libm call that also keeps a lane
/// loop from vectorizing, so the portable instance and the scalar path stay
/// `f32`, where `mul_add` is `a * b + c` and a formula written with it has
/// the bits of the unfused form. Everything else is `f32`'s arithmetic.
#[derive(Clone, Copy, Debug, Default, PartialEq, PartialOrd)]
#[repr(transparent)]
pub struct Fused(pub f32);

macro_rules! fused_binary_ops {
    ($($tr:ident $f:ident $tra:ident $fa:ident $op:tt),*) => {$(
        impl $tr for Fused {
            type Output = Fused;
            #[inline(always)]
            fn $f(self, o: Fused) -> Fused {
                Fused(self.0 $op o.0)
            }
        }
        impl $tr<f32> for Fused {
            type Output = Fused;
            #[inline(always)]
            fn $f(self, o: f32) -> Fused {
                Fused(self.0 $op o)
            }
        }
        impl $tra for Fused {
            #[inline(always)]
            fn $fa(&mut self, o: Fused) {
                self.0 = self.0 $op o.0;
            }
        }
    )*};
}
fused_binary_ops!(Add add AddAssign add_assign +, Sub sub SubAssign sub_assign -, Mul mul MulAssign mul_assign *);

impl Div for Fused {
    type Output = Fused;
    #[inline(always)]
    fn div(self, o: Fused) -> Fused {
        Fused(self.0 / o.0)
    }
}

impl Div<f32> for Fused {
    type Output = Fused;
    #[inline(always)]
    fn div(self, o: f32) -> Fused {
        Fused(self.0 / o)
    }
}

impl Neg for Fused {
    type Output = Fused;
    #[inline(always)]
    fn neg(self) -> Fused {
        Fused(-self.0)
    }
}

impl Real for Fused {
    #[inline(always)]
    fn c(v: f32) -> Fused {
        Fused(v)
    }
    #[inline(always)]
    fn value(self) -> f32 {
        self.0
    }
    #[inline(always)]
    fn sqrt(self) -> Fused {
        Fused(self.0.sqrt())
    }
    #[inline(always)]
    fn abs(self) -> Fused {
        Fused(self.0.abs())
    }
    #[inline(always)]
    fn exp(self) -> Fused {
        Fused(Real::exp(self.0))
    }
    #[inline(always)]
    fn ln(self) -> Fused {
        Fused(Real::ln(self.0))
    }
    #[inline(always)]
    fn sin_cos(self) -> (Fused, Fused) {
        let (s, c) = Real::sin_cos(self.0);
        (Fused(s), Fused(c))
    }
    #[inline(always)]
    fn atan2(self, x: Fused) -> Fused {
        Fused(Real::atan2(self.0, x.0))
    }
    #[inline(always)]
    fn mul_add(self, a: Fused, b: Fused) -> Fused {
        Fused(self.0.mul_add(a.0, b.0))
    }
    #[inline(always)]
    fn exp2(self) -> Fused {
        Fused(Real::exp2(self.0))
    }
}

/// A three-vector over any [`Real`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V3<R> {
    pub x: R,
    pub y: R,
    pub z: R,
}

impl<R: Real> V3<R> {
    #[inline(always)]
    pub fn new(x: R, y: R, z: R) -> V3<R> {
        V3 { x, y, z }
    }
    #[inline(always)]
    pub fn from_vec3(v: glam::Vec3) -> V3<R> {
        V3::new(R::c(v.x), R::c(v.y), R::c(v.z))
    }
    #[inline(always)]
    pub fn value(self) -> glam::Vec3 {
        glam::Vec3::new(self.x.value(), self.y.value(), self.z.value())
    }
    // Products feeding sums are written `mul_add` (fused in the FMA lane
    // instances, `a * b + c` in f32: these bits are the unfused form's).
    #[inline(always)]
    pub fn dot(self, o: V3<R>) -> R {
        self.z.mul_add(o.z, self.x.mul_add(o.x, self.y * o.y))
    }
    #[inline(always)]
    pub fn cross(self, o: V3<R>) -> V3<R> {
        V3::new(self.y.mul_add(o.z, -(self.z * o.y)), self.z.mul_add(o.x, -(self.x * o.z)), self.x.mul_add(o.y, -(self.y * o.x)))
    }
    /// `self · s + a`, per component.
    #[inline(always)]
    pub fn mul_add(self, s: R, a: V3<R>) -> V3<R> {
        V3::new(self.x.mul_add(s, a.x), self.y.mul_add(s, a.y), self.z.mul_add(s, a.z))
    }
    #[inline(always)]
    pub fn length_squared(self) -> R {
        self.dot(self)
    }
    #[inline(always)]
    pub fn length(self) -> R {
        self.length_squared().sqrt()
    }
    #[inline(always)]
    pub fn scale(self, s: R) -> V3<R> {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
    #[inline(always)]
    pub fn normalize(self) -> V3<R> {
        self.scale(self.length().recip())
    }
    #[inline(always)]
    pub fn select(cond: bool, a: V3<R>, b: V3<R>) -> V3<R> {
        V3::new(R::select(cond, a.x, b.x), R::select(cond, a.y, b.y), R::select(cond, a.z, b.z))
    }
    /// `self` negated where `s` has its sign bit set (Dr.Jit's `mulsign`).
    #[inline(always)]
    pub fn mulsign(self, s: R) -> V3<R> {
        V3::select(s.is_sign_negative(), -self, self)
    }
}

/// Linear Rec.709 RGB over any [`Real`] (x, y, z = r, g, b, as
/// `color::Rgb`): a model's colour formula written once for the scalar path,
/// the lane kernels and dual numbers. `a * b` is channel-wise, `a * s` scales.
pub type Rgb<R> = V3<R>;

impl<R: Real> V3<R> {
    /// All three channels `v`.
    #[inline(always)]
    pub fn splat(v: R) -> V3<R> {
        V3::new(v, v, v)
    }
    /// The sum of the three channels.
    #[inline(always)]
    pub fn sum(self) -> R {
        self.x + self.y + self.z
    }
}

impl V3<f32> {
    /// The same values over another [`Real`] (a lane kernel's instance type).
    #[inline(always)]
    pub fn cast<S: Real>(self) -> V3<S> {
        V3::new(S::c(self.x), S::c(self.y), S::c(self.z))
    }
}

impl From<glam::Vec3> for V3<f32> {
    #[inline(always)]
    fn from(v: glam::Vec3) -> V3<f32> {
        V3::new(v.x, v.y, v.z)
    }
}

impl From<V3<f32>> for glam::Vec3 {
    #[inline(always)]
    fn from(v: V3<f32>) -> glam::Vec3 {
        glam::Vec3::new(v.x, v.y, v.z)
    }
}

impl<R: Real> Add for V3<R> {
    type Output = V3<R>;
    #[inline(always)]
    fn add(self, o: V3<R>) -> V3<R> {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<R: Real> Sub for V3<R> {
    type Output = V3<R>;
    #[inline(always)]
    fn sub(self, o: V3<R>) -> V3<R> {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<R: Real> Neg for V3<R> {
    type Output = V3<R>;
    #[inline(always)]
    fn neg(self) -> V3<R> {
        V3::new(-self.x, -self.y, -self.z)
    }
}

impl<R: Real> Mul for V3<R> {
    type Output = V3<R>;
    /// Channel-wise (Hadamard) product.
    #[inline(always)]
    fn mul(self, o: V3<R>) -> V3<R> {
        V3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
}

impl<R: Real> Mul<R> for V3<R> {
    type Output = V3<R>;
    #[inline(always)]
    fn mul(self, s: R) -> V3<R> {
        self.scale(s)
    }
}

impl<R: Real> AddAssign for V3<R> {
    #[inline(always)]
    fn add_assign(&mut self, o: V3<R>) {
        *self = *self + o;
    }
}

impl<R: Real> MulAssign for V3<R> {
    #[inline(always)]
    fn mul_assign(&mut self, o: V3<R>) {
        *self = *self * o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v3_matches_glam() {
        let (a, b) = (glam::Vec3::new(0.3, -1.2, 2.0), glam::Vec3::new(-0.7, 0.4, 0.9));
        let (ga, gb) = (V3::<f32>::from_vec3(a), V3::<f32>::from_vec3(b));
        assert_eq!(ga.dot(gb), a.dot(b));
        assert_eq!(ga.cross(gb).value(), a.cross(b));
        assert!((ga.normalize().value() - a.normalize()).length() < 1e-7);
        assert_eq!(f32::select(false, 1.0, 2.0), 2.0);
        assert_eq!(Real::max(1.0f32, 3.0), 3.0);
        assert_eq!(Real::clamp(-1.0f32, 0.0, 1.0), 0.0);
    }

    /// (1 + 2⁻¹²)² − (1 + 2⁻¹¹) is 2⁻²⁴ exactly; rounding the product first gives 0.
    fn residual<R: Real>() -> f32 {
        let a = R::c(1.0 + 1.0 / 4096.0);
        a.mul_add(a, R::c(-(1.0 + 1.0 / 2048.0))).value()
    }

    #[test]
    fn fused_rounds_a_multiply_add_once_and_f32_twice() {
        assert_eq!(residual::<Fused>(), 2f32.powi(-24));
        assert_eq!(residual::<f32>(), 0.0);
        // The dispatch arms: fused where the variant has FMA, f32's two roundings in the portable one.
        let got = crate::simd_dispatch!(R => residual::<R>());
        assert_eq!(got, if crate::simd::level().fuses() { 2f32.powi(-24) } else { 0.0 }, "level {:?}", crate::simd::level());
    }

    #[test]
    fn rgb_is_channel_wise_as_glam() {
        let (a, b) = (glam::Vec3::new(0.3, 0.5, 0.9), glam::Vec3::new(0.2, 0.7, 1.5));
        let (ra, rb) = (Rgb::<f32>::from(a), Rgb::<f32>::from(b));
        assert_eq!(glam::Vec3::from(ra * rb), a * b);
        assert_eq!(glam::Vec3::from(ra * 2.5f32), a * 2.5);
        let mut c = ra;
        c += rb;
        c *= rb;
        assert_eq!(c.value(), (a + b) * b);
        assert_eq!(Rgb::splat(2.0f32).sum(), 6.0);
        // Over dual numbers the derivative goes through each channel: d(x·(2, 3, 4))/dx = (2, 3, 4).
        let x = Dual::<1>::var(1.5, 0);
        let y = Rgb::new(Dual::c(2.0), Dual::c(3.0), Dual::c(4.0)) * x;
        assert_eq!((y.x.d[0], y.y.d[0], y.z.d[0]), (2.0, 3.0, 4.0));
        assert_eq!(y.value(), glam::Vec3::new(3.0, 4.5, 6.0));
    }
}
