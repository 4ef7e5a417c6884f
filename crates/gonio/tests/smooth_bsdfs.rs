//! The lecture's statements about the first models, as tests.

use gonio::bsdf::{Context, Lobe, TransportMode};
use gonio::geometry::{sin_theta, spherical_direction, Vec3};
use gonio::params::{Dict, Value};
use gonio::sampling::Pcg32;
use gonio::{fresnel, load, Error};
use proptest::prelude::*;

fn dict(ty: &str, kv: &[(&str, Value)]) -> Dict {
    let mut d = Dict::new().with("type", Value::Str(ty.into()));
    for (k, v) in kv {
        d.set(*k, v.clone());
    }
    d
}

#[test]
fn lambert_reflectance_is_pi_f() {
    let b = load(&dict("diffuse", &[("reflectance", Value::Float(0.8))])).unwrap().bsdf;
    let ctx = Context::default();
    let mut rng = Pcg32::new(1, 2);
    for _ in 0..1000 {
        let wi = gonio::sampling::square_to_uniform_hemisphere(rng.next_vec2());
        let wo = gonio::sampling::square_to_uniform_hemisphere(rng.next_vec2());
        let f = b.eval(&ctx, wi, wo);
        assert!((std::f32::consts::PI * f.x - 0.8).abs() < 1e-6);
        // Reciprocity.
        assert_eq!(f, b.eval(&ctx, wo, wi));
        // Sampled weight is the albedo exactly.
        let s = b.sample(&ctx, wo, rng.next_vec3()).unwrap();
        assert!((s.weight.x - 0.8).abs() < 1e-5 && s.lobe == Lobe::DIFFUSE_REFLECTION);
        assert!((s.pdf - b.pdf(&ctx, s.wi, wo)).abs() < 1e-5);
    }
    // One-sided.
    assert_eq!(b.eval(&ctx, Vec3::new(0.0, 0.0, -1.0), Vec3::Z).x, 0.0);
    assert!(b.sample(&ctx, -Vec3::Z, Vec3::splat(0.5)).is_none());
}

#[test]
fn mirror_reflects_with_metal_fresnel() {
    let b = load(&dict("conductor", &[("material", Value::Str("Au".into()))])).unwrap().bsdf;
    let ctx = Context::default();
    let wo = spherical_direction(0.4, 1.0);
    let s = b.sample(&ctx, wo, Vec3::splat(0.3)).unwrap();
    assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
    assert!(s.lobe.is_delta() && s.pdf == 1.0);
    let m = gonio::materials::metal("Au").unwrap();
    assert!((s.weight.y - fresnel::conductor(wo.z, m.eta[1], m.k[1])).abs() < 1e-6);
    assert_eq!(b.eval(&ctx, s.wi, wo), gonio::Rgb::ZERO);
    // Default: a perfect mirror.
    let perfect = load(&dict("conductor", &[])).unwrap().bsdf;
    let s = perfect.sample(&ctx, wo, Vec3::splat(0.3)).unwrap();
    assert!((s.weight - gonio::Rgb::ONE).abs().max_element() < 1e-5, "{:?}", s.weight);
}

#[test]
fn dielectric_obeys_snell_fresnel_and_eta_squared() {
    let eta = 1.333f32;
    let b = load(&dict("dielectric", &[("int_ior", Value::Str("water".into())), ("ext_ior", Value::Float(1.0))])).unwrap().bsdf;
    let radiance = Context::default();
    let importance = Context { mode: TransportMode::Importance, ..Default::default() };
    let mut rng = Pcg32::new(9, 9);
    for _ in 0..2000 {
        // From either side.
        let mut wo = gonio::sampling::square_to_uniform_sphere(rng.next_vec2());
        if wo.z.abs() < 1e-3 {
            wo.z = 0.5;
            wo = wo.normalize();
        }
        let u = rng.next_vec3();
        let s = b.sample(&radiance, wo, u).unwrap();
        let (r, _, _, _) = fresnel::dielectric(wo.z, eta);
        if s.lobe == Lobe::DELTA_TRANSMISSION {
            // Snell: η_o sin θo = η_i sin θi, opposite sides, coplanar.
            let (n_o, n_i) = if wo.z > 0.0 { (1.0, eta) } else { (eta, 1.0) };
            assert!((n_o * sin_theta(wo) - n_i * sin_theta(s.wi)).abs() < 1e-4);
            assert!(s.wi.z * wo.z < 0.0);
            assert!((s.pdf - (1.0 - r)).abs() < 1e-6);
            // Radiance scales by (η_o/η_i)², importance does not.
            let w_imp = b.sample(&importance, wo, u).unwrap().weight.x;
            assert!((w_imp - 1.0).abs() < 1e-6);
            assert!((s.weight.x - (n_o / n_i) * (n_o / n_i)).abs() < 1e-4, "{} vs {}", s.weight.x, (n_o / n_i).powi(2));
        } else {
            assert_eq!(s.lobe, Lobe::DELTA_REFLECTION);
            assert!((s.pdf - r).abs() < 1e-6);
            assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
        }
    }
    // Total internal reflection from inside beyond the critical angle.
    let tc = fresnel::critical_angle(eta, 1.0).unwrap();
    let wo = spherical_direction(std::f32::consts::PI - (tc + 0.05), 0.3);
    for i in 0..10 {
        let s = b.sample(&radiance, wo, Vec3::new(i as f32 / 10.0, 0.5, 0.5)).unwrap();
        assert_eq!(s.lobe, Lobe::DELTA_REFLECTION);
        assert_eq!(s.pdf, 1.0);
    }
}

#[test]
fn r_plus_t_is_one_and_energy_is_conserved_in_importance_mode() {
    let b = load(&dict("dielectric", &[("eta", Value::Float(1.5))])).unwrap().bsdf;
    let ctx = Context { mode: TransportMode::Importance, ..Default::default() };
    let wo = spherical_direction(1.0, 0.0);
    // Expected sampled energy = R·1 + T·1 = 1 with weights 1; check the probabilities sum.
    let (r, _, _, _) = fresnel::dielectric(wo.z, 1.5);
    let n = 20000;
    let mut refl = 0;
    let mut rng = Pcg32::new(4, 4);
    for _ in 0..n {
        if b.sample(&ctx, wo, rng.next_vec3()).unwrap().lobe == Lobe::DELTA_REFLECTION {
            refl += 1;
        }
    }
    let frac = refl as f32 / n as f32;
    assert!((frac - r).abs() < 4.0 * (r * (1.0 - r) / n as f32).sqrt() + 1e-3, "{frac} vs {r}");
}

#[test]
fn unknown_names_are_errors_with_suggestions() {
    match load(&dict("difuse", &[])) {
        Err(Error::UnknownModel { suggestions, .. }) => assert_eq!(suggestions[0], "diffuse"),
        other => panic!("{other:?}"),
    }
    match load(&dict("diffuse", &[("reflectanse", Value::Float(0.5))])) {
        Err(Error::UnknownParameter { name, suggestions, .. }) => {
            assert_eq!(name, "reflectanse");
            assert_eq!(suggestions[0], "reflectance");
        }
        other => panic!("{other:?}"),
    }
    let e = load(&dict("diffuse", &[("reflectance", Value::Float(1.5))])).unwrap_err();
    assert!(e.to_string().contains("reflectance") && e.to_string().contains("range"), "{e}");
    let e = load(&dict("diffuse", &[("reflectance", Value::Float(f64::NAN))])).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    let e = load(&dict("diffuse", &[("reflectance", Value::Str("red".into()))])).unwrap_err();
    assert!(matches!(e, Error::ParameterType { .. }), "{e}");
    let e = load(&dict("dielectric", &[("int_ior", Value::Str("watr".into()))])).unwrap_err();
    assert!(e.to_string().contains("water"), "{e}");
    let e = load(&dict("conductor", &[("material", Value::Str("Au".into())), ("eta", Value::Float(0.2))])).unwrap_err();
    assert!(e.to_string().contains("not both"), "{e}");
}

proptest! {
    #[test]
    fn batch_never_returns_nan(x in -1e30f32..1e30, y in -1e30f32..1e30, z in -1e30f32..1e30, bad in 0usize..4) {
        let b = load(&dict("diffuse", &[])).unwrap().bsdf;
        let mut wi = [x, y, z];
        match bad { 1 => wi[0] = f32::NAN, 2 => wi = [0.0; 3], 3 => wi[2] = f32::INFINITY, _ => {} }
        let mut out = [[1.0f32; 3]];
        gonio::batch::eval(&*b, &Context::default(), &[wi], &[[0.0, 0.0, 1.0]], &mut out);
        prop_assert!(out[0].iter().all(|v| v.is_finite() && *v >= 0.0));
        let mut p = [1.0f32];
        gonio::batch::pdf(&*b, &Context::default(), &[wi], &[[0.0, 0.0, 1.0]], &mut p);
        prop_assert!(p[0].is_finite() && p[0] >= 0.0);
    }

    #[test]
    fn dielectric_sample_is_unit_and_finite(theta in 0.0f32..std::f32::consts::PI, phi in 0.0f32..6.28, u in 0.0f32..1.0, eta in 1.0001f32..3.0) {
        let b = load(&dict("dielectric", &[("eta", Value::Float(eta as f64))])).unwrap().bsdf;
        let wo = spherical_direction(theta, phi);
        if let Some(s) = b.sample(&Context::default(), wo, Vec3::new(u, 0.5, 0.5)) {
            prop_assert!((s.wi.length() - 1.0).abs() < 1e-3);
            prop_assert!(s.weight.is_finite() && s.pdf > 0.0 && s.pdf <= 1.0);
        }
    }
}
