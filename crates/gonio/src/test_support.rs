//! Checks shared by the models' unit tests: directional albedo by quadrature,
//! reciprocity, sample/pdf/eval consistency, pdf normalization.

use crate::bsdf::{Bsdf, Context};
use crate::color::Rgb;
use crate::fresnel::gauss_legendre;
use crate::geometry::{spherical_direction, Vec3};
use crate::sampling::Pcg32;

/// Directional albedo ∫ f(wi, wo) cos θi dωi by composite Gauss-Legendre
/// in cos θ (`segments` × 16 nodes) and the midpoint rule in φ.
pub fn albedo(b: &dyn Bsdf, wo: Vec3, segments: usize, n_phi: usize) -> Rgb {
    integrate_cos(b, wo, segments, n_phi, false)
}

/// Power reflected for light arriving from `wi`: ∫ f(wi, wo) cos θo dωo
/// (equal to `albedo` for reciprocal models).
pub fn reflected_from(b: &dyn Bsdf, wi: Vec3, segments: usize, n_phi: usize) -> Rgb {
    integrate_cos(b, wi, segments, n_phi, true)
}

fn integrate_cos(b: &dyn Bsdf, fixed: Vec3, segments: usize, n_phi: usize, swap: bool) -> Rgb {
    let (x, w) = gauss_legendre::<16>();
    let ctx = Context::default();
    let mut acc = glam::DVec3::ZERO;
    for s in 0..segments {
        let (lo, hi) = (s as f64 / segments as f64, (s + 1) as f64 / segments as f64);
        for k in 0..16 {
            let mu = lo + (hi - lo) * 0.5 * (x[k] + 1.0);
            let wmu = w[k] * 0.5 * (hi - lo);
            let sin = (1.0 - mu * mu).max(0.0).sqrt();
            for j in 0..n_phi {
                let phi = (j as f64 + 0.5) / n_phi as f64 * std::f64::consts::TAU;
                let w = Vec3::new((sin * phi.cos()) as f32, (sin * phi.sin()) as f32, mu as f32);
                let f = if swap { b.eval(&ctx, fixed, w) } else { b.eval(&ctx, w, fixed) }.as_dvec3();
                acc += f * mu * wmu * std::f64::consts::TAU / n_phi as f64;
            }
        }
    }
    acc.as_vec3()
}

/// Random upper-hemisphere direction.
pub fn upper(rng: &mut Pcg32) -> Vec3 {
    let t = rng.next_f32() * 1.5;
    let p = rng.next_f32() * std::f32::consts::TAU;
    spherical_direction(t, p)
}

/// f(wi, wo) = f(wo, wi) on random pairs.
pub fn assert_reciprocal(b: &dyn Bsdf, rel: f32) {
    let mut rng = Pcg32::new(11, 3);
    let ctx = Context::default();
    for _ in 0..2000 {
        let (wi, wo) = (upper(&mut rng), upper(&mut rng));
        let (a, c) = (b.eval(&ctx, wi, wo), b.eval(&ctx, wo, wi));
        assert!((a - c).abs().max_element() <= rel * a.abs().max_element().max(1e-4), "{wi} {wo}: {a} vs {c}");
    }
}

/// weight·pdf = f·cos θi and pdf(sample) = sample.pdf on random samples.
pub fn assert_sample_consistent(b: &dyn Bsdf) {
    let mut rng = Pcg32::new(5, 9);
    let ctx = Context::default();
    let mut n = 0;
    for _ in 0..4000 {
        let wo = upper(&mut rng);
        let Some(s) = b.sample(&ctx, wo, rng.next_vec3()) else { continue };
        n += 1;
        assert!((s.wi.length() - 1.0).abs() < 1e-4);
        let f = b.eval(&ctx, s.wi, wo);
        let p = b.pdf(&ctx, s.wi, wo);
        assert!((p - s.pdf).abs() <= 2e-3 * p.max(1e-3), "pdf {p} vs sample {}", s.pdf);
        let lhs = s.weight * s.pdf;
        let rhs = f * s.wi.z.abs();
        assert!((lhs - rhs).abs().max_element() <= 2e-3 * rhs.max_element().max(1e-3), "{lhs} vs {rhs}");
    }
    assert!(n > 1000, "too few samples drawn: {n}");
}

/// ∫ pdf dωi ≤ 1 (by quadrature over the upper hemisphere) for a few wo.
pub fn assert_pdf_normalized(b: &dyn Bsdf) {
    let (x, w) = gauss_legendre::<16>();
    let ctx = Context::default();
    for theta_o in [0.0f32, 0.6, 1.2, 1.5] {
        let wo = spherical_direction(theta_o, 0.3);
        let mut acc = 0.0f64;
        let (segs, nphi) = (32, 256);
        for s in 0..segs {
            let (lo, hi) = (s as f64 / segs as f64, (s + 1) as f64 / segs as f64);
            for k in 0..16 {
                let mu = lo + (hi - lo) * 0.5 * (x[k] + 1.0);
                let sin = (1.0 - mu * mu).max(0.0).sqrt();
                for j in 0..nphi {
                    let phi = (j as f64 + 0.5) / nphi as f64 * std::f64::consts::TAU;
                    let wi = Vec3::new((sin * phi.cos()) as f32, (sin * phi.sin()) as f32, mu as f32);
                    acc += b.pdf(&ctx, wi, wo) as f64 * w[k] * 0.5 * (hi - lo) * std::f64::consts::TAU / nphi as f64;
                }
            }
        }
        assert!(acc <= 1.0 + 2e-3, "θo = {theta_o}: ∫pdf = {acc}");
        assert!(acc > 0.3, "θo = {theta_o}: ∫pdf = {acc} (most samples lost?)");
    }
}
