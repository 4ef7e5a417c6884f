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

use crate::fresnel;
use crate::geometry::{reflect_about, Vec2, Vec3};
use crate::sampling::square_to_uniform_disk_concentric;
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

/// A microfacet distribution with its roughness and sampling strategy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    pub distribution: Distribution,
    pub alpha_u: f32,
    pub alpha_v: f32,
    /// Sample visible normals (Heitz & d'Eon 2014) instead of D·cos θm.
    pub sample_visible: bool,
    /// Height-correlated Smith G2 instead of the separable product.
    pub height_correlated: bool,
}

/// Mitsuba's lower bound on the roughness (smooth surfaces need the delta models).
pub const MIN_ALPHA: f32 = 1e-4;

impl Microfacet {
    /// A distribution; roughness values are clamped to ≥ 1e-4 as in Mitsuba.
    pub fn new(distribution: Distribution, alpha_u: f32, alpha_v: f32, sample_visible: bool) -> Microfacet {
        Microfacet {
            distribution,
            alpha_u: alpha_u.max(MIN_ALPHA),
            alpha_v: alpha_v.max(MIN_ALPHA),
            sample_visible,
            height_correlated: false,
        }
    }

    pub fn isotropic(distribution: Distribution, alpha: f32, sample_visible: bool) -> Microfacet {
        Microfacet::new(distribution, alpha, alpha, sample_visible)
    }

    pub fn with_height_correlated(mut self, on: bool) -> Microfacet {
        self.height_correlated = on;
        self
    }

    pub fn is_isotropic(&self) -> bool {
        self.alpha_u == self.alpha_v
    }

    /// Multiply both roughness values (Walter et al.'s sampling widening).
    pub fn scale_alpha(&mut self, s: f32) {
        self.alpha_u *= s;
        self.alpha_v *= s;
    }

    /// The normal distribution D(m), normalized so that ∫ D(m) cos θm dω = 1.
    pub fn d(&self, m: Vec3) -> f32 {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let cos2 = m.z * m.z;
        let sx = m.x / au;
        let sy = m.y / av;
        let r = match self.distribution {
            Distribution::Beckmann => (-(sx * sx + sy * sy) / cos2).exp() / (PI * au * av * cos2 * cos2),
            Distribution::Ggx => {
                let t = sx * sx + sy * sy + cos2;
                1.0 / (PI * au * av * t * t)
            }
        };
        if r * m.z > 1e-20 {
            r
        } else {
            0.0
        }
    }

    /// α² tan²θ of `v` projected on its azimuth: (αu² x² + αv² y²) / z².
    #[inline]
    fn tan_theta_alpha_2(&self, v: Vec3) -> (f32, f32) {
        let ax = self.alpha_u * v.x;
        let ay = self.alpha_v * v.y;
        let xy = ax * ax + ay * ay;
        (xy, xy / (v.z * v.z))
    }

    /// Smith's masking function G1(v, m) as Mitsuba 3 computes it.
    pub fn smith_g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let (xy, t2) = self.tan_theta_alpha_2(v);
        if xy == 0.0 {
            return 1.0;
        }
        match self.distribution {
            Distribution::Beckmann => {
                let a = 1.0 / t2.sqrt();
                if a >= 1.6 {
                    1.0
                } else {
                    let a2 = a * a;
                    (3.535 * a + 2.181 * a2) / (1.0 + 2.276 * a + 2.577 * a2)
                }
            }
            Distribution::Ggx => 2.0 / (1.0 + (1.0 + t2).sqrt()),
        }
    }

    /// Smith's Λ(v) (exact: Heitz 2014 eqs. 72 and 86), so that G1 = 1/(1 + Λ).
    pub fn lambda(&self, v: Vec3) -> f32 {
        let (xy, t2) = self.tan_theta_alpha_2(v);
        if xy == 0.0 {
            return 0.0;
        }
        match self.distribution {
            Distribution::Beckmann => {
                let a = 1.0 / (t2 as f64).sqrt();
                let l = 0.5 * (erf(a) - 1.0) + (-a * a).exp() / (2.0 * a * std::f64::consts::PI.sqrt());
                l.max(0.0) as f32
            }
            Distribution::Ggx => 0.5 * ((1.0 + t2).sqrt() - 1.0),
        }
    }

    /// Masking-shadowing G(wi, wo, m): separable (Mitsuba) or height-correlated.
    pub fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        if self.height_correlated {
            if wi.dot(m) * wi.z <= 0.0 || wo.dot(m) * wo.z <= 0.0 {
                return 0.0;
            }
            1.0 / (1.0 + self.lambda(wi) + self.lambda(wo))
        } else {
            self.smith_g1(wi, m) * self.smith_g1(wo, m)
        }
    }

    /// Density (solid angle, of `m`) of [`Microfacet::sample`] for the direction `w`.
    pub fn pdf(&self, w: Vec3, m: Vec3) -> f32 {
        let d = self.d(m);
        if self.sample_visible {
            d * self.smith_g1(w, m) * w.dot(m).abs() / w.z
        } else {
            d * m.z
        }
    }

    /// Draw a microfacet normal for the direction `w` (upper hemisphere) with
    /// the uniforms `u`; returns the normal and its density.
    pub fn sample(&self, w: Vec3, u: Vec2) -> (Vec3, f32) {
        if self.sample_visible {
            self.sample_visible_normal(w, u)
        } else {
            self.sample_d_cos(u)
        }
    }

    /// D(m) cos θm sampling (Walter et al. 2007, eqs. 28, 35; anisotropic
    /// azimuth as in Mitsuba 3).
    fn sample_d_cos(&self, u: Vec2) -> (Vec3, f32) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let (sin_phi, cos_phi, alpha_2) = if self.is_isotropic() {
            let (s, c) = (2.0 * PI * u.y).sin_cos();
            (s, c, au * au)
        } else {
            let ratio = av / au;
            let tmp = ratio * (2.0 * PI * u.y).tan();
            let c = (1.0 / (tmp * tmp + 1.0).sqrt()).copysign((u.y - 0.5).abs() - 0.25);
            let s = c * tmp;
            let a2 = 1.0 / ((c / au) * (c / au) + (s / av) * (s / av));
            (s, c, a2)
        };
        let (cos_theta, pdf) = match self.distribution {
            Distribution::Beckmann => {
                let ct = 1.0 / (1.0 - alpha_2 * (1.0 - u.x).ln()).sqrt();
                let c2 = ct * ct;
                let c3 = (c2 * ct).max(1e-20);
                (ct, (1.0 - u.x) / (PI * au * av * c3))
            }
            Distribution::Ggx => {
                let tan2 = alpha_2 * u.x / (1.0 - u.x);
                let ct = 1.0 / (1.0 + tan2).sqrt();
                let c2 = ct * ct;
                let temp = 1.0 + tan2 / alpha_2;
                let c3 = (c2 * ct).max(1e-20);
                (ct, 1.0 / (PI * au * av * c3 * temp * temp))
            }
        };
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        (Vec3::new(cos_phi * sin_theta, sin_phi * sin_theta, cos_theta), pdf)
    }

    /// Visible-normal sampling (Heitz & d'Eon 2014): stretch, sample the
    /// α = 1 slopes, rotate and unstretch.
    fn sample_visible_normal(&self, w: Vec3, u: Vec2) -> (Vec3, f32) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let wp = Vec3::new(au * w.x, av * w.y, w.z).normalize();
        let (sin_phi, cos_phi) = mitsuba_sincos_phi(wp);
        let slope = self.sample_visible_11(wp.z, u);
        let sx = (cos_phi * slope.x - sin_phi * slope.y) * au;
        let sy = (sin_phi * slope.x + cos_phi * slope.y) * av;
        let m = Vec3::new(-sx, -sy, 1.0).normalize();
        let pdf = self.d(m) * self.smith_g1(w, m) * w.dot(m).abs() / w.z;
        (m, pdf)
    }

    /// Slopes of the visible normals of the α = 1 distribution for incidence cos θ.
    fn sample_visible_11(&self, cos_theta_i: f32, u: Vec2) -> Vec2 {
        match self.distribution {
            Distribution::Beckmann => {
                // Jakob 2014: Newton inversion of the visible-slope CDF in the
                // erf() domain, started from the analytic θ = π/2 solution.
                // Single precision with Dr.Jit's erf/erfinv, as Mitsuba 3.
                let ct = cos_theta_i;
                let tan_theta_i = (1.0 - ct * ct).max(0.0).sqrt() / ct;
                let cot_theta_i = 1.0 / tan_theta_i;
                let maxval = erf_f32(cot_theta_i);
                let ux = u.x.clamp(1e-6, 1.0 - 1e-6);
                let uy = u.y.clamp(1e-6, 1.0 - 1e-6);
                let mut x = maxval - (maxval + 1.0) * erf_f32((-ux.ln()).sqrt());
                const INV_SQRT_PI: f32 = 0.564_189_6;
                let target = ux * (1.0 + maxval + INV_SQRT_PI * tan_theta_i * (-cot_theta_i * cot_theta_i).exp());
                for _ in 0..3 {
                    let slope = erfinv_f32(x);
                    let value = 1.0 + x + INV_SQRT_PI * tan_theta_i * (-slope * slope).exp() - target;
                    let derivative = 1.0 - slope * tan_theta_i;
                    x -= value / derivative;
                }
                Vec2::new(erfinv_f32(x), erfinv_f32(2.0 * uy - 1.0))
            }
            Distribution::Ggx => {
                // Heitz 2017: a concentric disk sample, squeezed onto the
                // projected visible hemisphere, lifted and turned into a slope.
                let mut p = square_to_uniform_disk_concentric(u);
                let s = 0.5 * (1.0 + cos_theta_i);
                let h = (1.0 - p.x * p.x).max(0.0).sqrt();
                p.y = h + (p.y - h) * s;
                let (x, y) = (p.x, p.y);
                let z = (1.0 - p.length_squared()).max(0.0).sqrt();
                let sin_theta_i = (1.0 - cos_theta_i * cos_theta_i).max(0.0).sqrt();
                let norm = 1.0 / (sin_theta_i * y + cos_theta_i * z);
                Vec2::new((cos_theta_i * y - sin_theta_i * z) * norm, x * norm)
            }
        }
    }
}

/// (sin φ, cos φ) of `v` as Mitsuba's `Frame3f::sincos_phi`: from x² + y²,
/// and (0, 1) within 4ε of the pole.
#[inline]
fn mitsuba_sincos_phi(v: Vec3) -> (f32, f32) {
    let s2 = v.x * v.x + v.y * v.y;
    // Dr.Jit's Epsilon is 2⁻²⁴ (half of f32::EPSILON).
    if s2 <= 4.0 * 0.5 * f32::EPSILON {
        return (0.0, 1.0);
    }
    let inv = 1.0 / s2.sqrt();
    ((v.y * inv).clamp(-1.0, 1.0), (v.x * inv).clamp(-1.0, 1.0))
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
    let mut mf = *mf;
    mf.sample_visible = true;
    let (nodes, weights) = if eta > 1.0 { gl_nodes(32) } else { gl_nodes(128) };
    let mut acc = 0.0f32;
    for (&ny, &wy) in nodes.iter().zip(weights) {
        for (&nx, &wx) in nodes.iter().zip(weights) {
            let u = Vec2::new(nx * 0.5 + 0.5, ny * 0.5 + 0.5);
            let (m, _) = mf.sample(w, u);
            let cos_i = w.dot(m);
            let (f, cos_t, _, eta_ti) = fresnel::dielectric(cos_i, eta);
            let v = if transmission {
                let wt = m * (cos_i * eta_ti + cos_t) - w * eta_ti;
                if wt.z * w.z >= 0.0 {
                    0.0
                } else {
                    mf.smith_g1(wt, m) * (1.0 - f)
                }
            } else {
                let wr = reflect_about(w, m);
                if wr.z <= 0.0 || w.z <= 0.0 {
                    0.0
                } else {
                    mf.smith_g1(wr, m) * f
                }
            };
            acc += v * wx * wy * 0.25;
        }
    }
    acc
}

/// The error function in double precision (Dr.Jit's minimax fits, ≤ 4 ulp
/// on [−6, 6]: a polynomial in x² on [0, 1], 1 − 2^(r(|x|)·|x|) beyond).
pub fn erf(x: f64) -> f64 {
    const C0: [f64; 12] = [
        std::f64::consts::FRAC_2_SQRT_PI, -0.37612638903183515, 0.1128379167094418, -0.02686617064311138, 0.005223977606118389,
        -0.0008548325929314459, 0.00012055293576900698, -1.4924712302009883e-05, 1.6447131571279942e-06,
        -1.6206313758500694e-07, 1.3710980398062716e-08, -7.779468489026829e-10,
    ];
    const N: [f64; 8] = [
        -1.6279070192506333, -3.091387544190524, -2.778281283727587, -1.4815783978163848, -0.4952607190854153,
        -0.10079526078777583, -0.010893819805040573, -0.00039123080868543183,
    ];
    const D: [f64; 8] = [
        1.0, 1.334805514456256, 0.862495412855951, 0.31887932626961807, 0.06858112119043447, 0.007545445326131894,
        0.00027123875407616895, -4.726046337220765e-10,
    ];
    let xa = x.abs();
    if xa < 1.0 {
        return x * horner64(&C0, x * x);
    }
    let xb = 1.0 - (horner64(&N, xa) / horner64(&D, xa) * xa).exp2();
    (if xb.is_finite() { xb } else { 1.0 }).copysign(x)
}

/// The error function in single precision, as Dr.Jit (and so Mitsuba 3's
/// scalar variants) computes it (≤ 3.8 ulp).
pub fn erf_f32(x: f32) -> f32 {
    const C0: [f32; 6] = [1.1283791065216064, -0.37612321972846985, 0.11280174553394318, -0.026711273938417435, 0.004917544312775135, -0.0005631422391161323];
    const C1: [f32; 7] = [
        -1.6282821893692017, -0.916246235370636, -0.15359553694725037, 0.03469531983137131, -0.005498334299772978,
        0.0005341702490113676, -2.3643011445528828e-05,
    ];
    let xa = x.abs();
    if xa < 1.0 {
        return x * horner32(&C0, x * x);
    }
    let xb = 1.0 - (horner32(&C1, xa) * xa).exp2();
    (if xb.is_finite() { xb } else { 1.0 }).copysign(x)
}

/// The inverse error function in single precision: Giles' approximation
/// ("Approximating the erfinv function", GPU Computing Gems, 2011), as Dr.Jit.
pub fn erfinv_f32(x: f32) -> f32 {
    const P1: [f32; 9] = [1.50140941, 0.246640727, -0.00417768164, -0.00125372503, 0.00021858087, -4.39150654e-06, -3.5233877e-06, 3.43273939e-07, 2.81022636e-08];
    const P2: [f32; 9] = [2.83297682, 1.00167406, 0.00943887047, -0.0076224613, 0.00573950773, -0.00367342844, 0.00134934322, 0.000100950558, -0.000200214257];
    let w = -((1.0 - x) * (1.0 + x)).ln();
    let p = if w < 5.0 { horner32(&P1, w - 2.5) } else { horner32(&P2, w.sqrt() - 3.0) };
    p * x
}

/// The inverse error function in double precision on (−1, 1): Giles'
/// approximation refined by two Newton steps on [`erf`].
pub fn erfinv(x: f64) -> f64 {
    if x <= -1.0 {
        return f64::NEG_INFINITY;
    }
    if x >= 1.0 {
        return f64::INFINITY;
    }
    let mut y = erfinv_f32(x as f32) as f64;
    let c = 2.0 / std::f64::consts::PI.sqrt();
    for _ in 0..2 {
        let d = c * (-y * y).exp();
        if !(d > 0.0) {
            break;
        }
        y -= (erf(y) - x) / d;
    }
    y
}

#[inline]
fn horner32(c: &[f32], x: f32) -> f32 {
    c.iter().rev().fold(0.0, |acc, &k| acc * x + k)
}

#[inline]
fn horner64(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * x + k)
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
    fn erf_and_erfinv() {
        // Reference values (Abramowitz & Stegun table 7.1).
        for (x, e) in [(0.1, 0.1124629160), (0.5, 0.5204998778), (1.0, 0.8427007929), (2.0, 0.9953222650), (3.5, 0.9999992569)] {
            assert!((erf(x) - e).abs() < 1e-9, "erf({x}) = {}", erf(x));
            assert!((erf(-x) + e).abs() < 1e-9);
        }
        for y in [-0.999999, -0.9, -0.3, 0.0, 0.01, 0.5, 0.99, 0.9999] {
            assert!((erf(erfinv(y)) - y).abs() < 1e-12, "erfinv({y})");
            let y32 = y as f32;
            let e = erf_f32(erfinv_f32(y32)) - y32;
            assert!(e.abs() <= 4e-7 * (1.0 + 1e-6 / (1.0 - y32.abs())), "erfinv_f32({y}): {e}");
            assert!(((erf_f32(y32 * 2.0) as f64) - erf(y * 2.0)).abs() < 1e-6);
        }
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
                    let (m, pdf) = mf.sample(w, rng.next_vec2());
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
}
