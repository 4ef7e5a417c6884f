//! The analytic microfacet BRDF to compare the simulation with:
//! f(wi, wo) = F(wi·h) D(h) G2(wi, wo, h) / (4 cos θi cos θo)
//! (Cook & Torrance 1982; Walter et al. 2007, "Microfacet Models for
//! Refraction through Rough Surfaces"), with Smith's masking
//! G1 = 1/(1 + Λ) and either the separable G2 = G1 G1 (Mitsuba's default)
//! or the height-correlated G2 = 1/(1 + Λi + Λo) (Heitz 2014,
//! "Understanding the Masking-Shadowing Function in Microfacet-Based
//! BRDFs", §5; the better model of a random height field).
//!
//! Kept here, in f64, so the virtual gonio-reflectometer does not depend on
//! the glossy models' `microfacet.rs`.

use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Distribution {
    Beckmann,
    Ggx,
}

impl Distribution {
    pub fn parse(s: &str) -> Option<Distribution> {
        match s.to_ascii_lowercase().as_str() {
            "beckmann" => Some(Distribution::Beckmann),
            "ggx" => Some(Distribution::Ggx),
            _ => None,
        }
    }
}

/// Error function (Abramowitz & Stegun 7.1.26, |error| < 1.5e-7).
pub fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let y = 1.0 - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592) * t * (-x * x).exp();
    s * y
}

/// Normal distribution D(m) for a unit m in the local frame (per unit
/// projected area of the macro surface: ∫ D cos θm dω = 1).
pub fn d(dist: Distribution, alpha: f64, m: [f64; 3]) -> f64 {
    let c = m[2];
    if c <= 0.0 {
        return 0.0;
    }
    let c2 = c * c;
    let t2 = (1.0 - c2).max(0.0) / c2;
    let a2 = alpha * alpha;
    match dist {
        Distribution::Beckmann => (-t2 / a2).exp() / (PI * a2 * c2 * c2),
        Distribution::Ggx => {
            let k = 1.0 + t2 / a2;
            1.0 / (PI * a2 * c2 * c2 * k * k)
        }
    }
}

/// Smith's Λ of a direction.
pub fn lambda(dist: Distribution, alpha: f64, w: [f64; 3]) -> f64 {
    let c = w[2];
    if c <= 0.0 {
        return f64::INFINITY;
    }
    let s = (1.0 - c * c).max(0.0).sqrt();
    if s == 0.0 {
        return 0.0;
    }
    let tan = s / c;
    match dist {
        Distribution::Beckmann => {
            let a = 1.0 / (alpha * tan);
            0.5 * (erf(a) - 1.0) + (-a * a).exp() / (2.0 * a * PI.sqrt())
        }
        Distribution::Ggx => 0.5 * (-1.0 + (1.0 + alpha * alpha * tan * tan).sqrt()),
    }
}

pub fn g1(dist: Distribution, alpha: f64, w: [f64; 3]) -> f64 {
    1.0 / (1.0 + lambda(dist, alpha, w))
}

/// G2 of the pair, separable or height-correlated.
pub fn g2(dist: Distribution, alpha: f64, wi: [f64; 3], wo: [f64; 3], height_correlated: bool) -> f64 {
    if height_correlated {
        1.0 / (1.0 + lambda(dist, alpha, wi) + lambda(dist, alpha, wo))
    } else {
        g1(dist, alpha, wi) * g1(dist, alpha, wo)
    }
}

/// Single-scattering microfacet reflection f = F D G2 / (4 cos θi cos θo),
/// with F given as a function of cos(wi, h) (white mirrors: |_| 1.0).
pub fn brdf(dist: Distribution, alpha: f64, wi: [f64; 3], wo: [f64; 3], height_correlated: bool, fresnel: impl Fn(f64) -> f64) -> f64 {
    if wi[2] <= 0.0 || wo[2] <= 0.0 {
        return 0.0;
    }
    let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
    let l = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    if l == 0.0 {
        return 0.0;
    }
    let h = [h[0] / l, h[1] / l, h[2] / l];
    let cd = wi[0] * h[0] + wi[1] * h[1] + wi[2] * h[2];
    fresnel(cd) * d(dist, alpha, h) * g2(dist, alpha, wi, wo, height_correlated) / (4.0 * wi[2] * wo[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_values() {
        assert!((erf(0.5) - 0.520_499_877_8).abs() < 2e-7);
        assert!((erf(-1.5) + 0.966_105_146_5).abs() < 2e-7);
    }

    #[test]
    fn d_is_normalized_and_masking_holds() {
        // ∫ D cos θm dω = 1, and ∫ G1(wo) max(0, wo·m) D dω = cos θo (Heitz 2014 eq. 2).
        for dist in [Distribution::Beckmann, Distribution::Ggx] {
            for alpha in [0.1, 0.5, 1.0] {
                let (nt, np) = (4000, 64);
                let wo = [0.6f64.sin(), 0.0, 0.6f64.cos()];
                let (mut norm, mut proj) = (0.0, 0.0);
                for i in 0..nt {
                    let t = (i as f64 + 0.5) / nt as f64 * PI / 2.0;
                    for j in 0..np {
                        let p = (j as f64 + 0.5) / np as f64 * 2.0 * PI;
                        let m = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
                        let dw = t.sin() * (PI / 2.0 / nt as f64) * (2.0 * PI / np as f64);
                        let dm = d(dist, alpha, m);
                        norm += dm * m[2] * dw;
                        let c = (wo[0] * m[0] + wo[2] * m[2]).max(0.0);
                        proj += g1(dist, alpha, wo) * c * dm * dw;
                    }
                }
                assert!((norm - 1.0).abs() < 5e-3, "{dist:?} {alpha}: {norm}");
                assert!((proj - wo[2]).abs() < 5e-3, "{dist:?} {alpha}: {proj} vs {}", wo[2]);
            }
        }
    }
}
