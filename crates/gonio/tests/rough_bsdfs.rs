//! Properties of the Mitsuba-compatible glossy models (roughconductor,
//! roughdielectric, plastic, roughplastic, blendbsdf, twosided) that hold
//! independently of Mitsuba: sample/eval/pdf consistency, reciprocity, the
//! adjoint relation of importance and radiance transport, energy bounds,
//! and the limits of the rough-plastic tables.

use gonio::bsdf::{Bsdf, Context, TransportMode};
use gonio::catalogue::load;
use gonio::geometry::{spherical_direction, Vec3};
use gonio::params::{Dict, Value};
use gonio::sampling::Pcg32;
use std::sync::Arc;

fn s(x: &str) -> Value {
    Value::Str(x.into())
}
fn f(x: f64) -> Value {
    Value::Float(x)
}

fn bsdf(pairs: &[(&str, Value)]) -> Arc<dyn Bsdf> {
    let mut d = Dict::new();
    for (k, v) in pairs {
        d.set(*k, v.clone());
    }
    load(&d).unwrap_or_else(|e| panic!("{e}")).bsdf
}

fn dict(pairs: &[(&str, Value)]) -> Value {
    let mut d = Dict::new();
    for (k, v) in pairs {
        d.set(*k, v.clone());
    }
    Value::Dict(d)
}

fn models() -> Vec<(&'static str, Arc<dyn Bsdf>)> {
    vec![
        ("roughconductor beckmann", bsdf(&[("type", s("roughconductor")), ("alpha", f(0.3)), ("material", s("Au"))])),
        ("roughconductor ggx aniso", bsdf(&[("type", s("roughconductor")), ("distribution", s("ggx")), ("alpha_u", f(0.1)), ("alpha_v", f(0.5))])),
        (
            "roughconductor d·cos hc",
            bsdf(&[("type", s("roughconductor")), ("alpha", f(0.4)), ("sample_visible", Value::Bool(false)), ("height_correlated", Value::Bool(true))]),
        ),
        ("roughdielectric", bsdf(&[("type", s("roughdielectric")), ("alpha", f(0.2))])),
        (
            "roughdielectric ggx aniso d·cos",
            bsdf(&[
                ("type", s("roughdielectric")),
                ("distribution", s("ggx")),
                ("alpha_u", f(0.3)),
                ("alpha_v", f(0.1)),
                ("sample_visible", Value::Bool(false)),
                ("int_ior", s("water")),
            ]),
        ),
        ("roughdielectric hc", bsdf(&[("type", s("roughdielectric")), ("distribution", s("ggx")), ("alpha", f(0.3)), ("height_correlated", Value::Bool(true))])),
        ("plastic", bsdf(&[("type", s("plastic")), ("nonlinear", Value::Bool(true))])),
        ("roughplastic", bsdf(&[("type", s("roughplastic")), ("distribution", s("ggx")), ("alpha", f(0.2))])),
        (
            "blendbsdf",
            bsdf(&[
                ("type", s("blendbsdf")),
                ("weight", f(0.3)),
                ("a", dict(&[("type", s("diffuse"))])),
                ("b", dict(&[("type", s("roughconductor")), ("alpha", f(0.2))])),
            ]),
        ),
        ("twosided", bsdf(&[("type", s("twosided")), ("a", dict(&[("type", s("roughconductor")), ("alpha", f(0.3))]))])),
    ]
}

fn random_dir(rng: &mut Pcg32, lower: bool) -> Vec3 {
    let z: f32 = if lower { 2.0 * rng.next_f32() - 1.0 } else { rng.next_f32() };
    spherical_direction(z.clamp(-1.0, 1.0).acos(), 2.0 * std::f32::consts::PI * rng.next_f32())
}

#[test]
fn sample_weight_is_f_cos_over_pdf_and_pdf_is_consistent() {
    let mut rng = Pcg32::new(11, 1);
    let ctx = Context::default();
    for (name, b) in models() {
        let mut n_ok = 0;
        for _ in 0..3000 {
            let wo = random_dir(&mut rng, true);
            let Some(smp) = b.sample(&ctx, wo, rng.next_vec3()) else { continue };
            if smp.lobe.is_delta() {
                continue;
            }
            let fv = b.eval(&ctx, smp.wi, wo);
            let p = b.pdf(&ctx, smp.wi, wo);
            let expect = fv * smp.wi.z.abs() / smp.pdf;
            assert!((p - smp.pdf).abs() <= 2e-3 * smp.pdf + 1e-6, "{name}: pdf {p} vs sample pdf {}", smp.pdf);
            assert!((expect - smp.weight).abs().max_element() <= 2e-3 * smp.weight.max_element() + 1e-6, "{name}: weight {} vs f cos/pdf {expect}", smp.weight);
            n_ok += 1;
        }
        assert!(n_ok > 300, "{name}: only {n_ok} samples");
    }
}

#[test]
fn reflection_is_reciprocal() {
    let mut rng = Pcg32::new(5, 2);
    let ctx = Context::default();
    for (name, b) in models() {
        for _ in 0..2000 {
            let (wi, wo) = (random_dir(&mut rng, false), random_dir(&mut rng, false));
            let (a, c) = (b.eval(&ctx, wi, wo), b.eval(&ctx, wo, wi));
            assert!((a - c).abs().max_element() <= 1e-4 * a.max_element().max(1.0), "{name}: f(wi,wo) {a} ≠ f(wo,wi) {c}");
        }
    }
}

#[test]
fn importance_transport_is_the_adjoint_of_radiance_transport() {
    // f_importance(wi, wo) = f_radiance(wo, wi), transmission included (Veach 1997 §5.2).
    let mut rng = Pcg32::new(9, 3);
    let rad = Context::default();
    let imp = Context { mode: TransportMode::Importance, ..Context::default() };
    for eta in [1.5, 0.7] {
        let b = bsdf(&[("type", s("roughdielectric")), ("distribution", s("ggx")), ("alpha", f(0.3)), ("eta", f(eta))]);
        let mut transmitted = 0;
        for _ in 0..4000 {
            let (wi, wo) = (random_dir(&mut rng, true), random_dir(&mut rng, true));
            let (a, c) = (b.eval(&imp, wi, wo).x, b.eval(&rad, wo, wi).x);
            // f32 Fresnel and half vectors from either side: agreement to ~1e-3.
            assert!((a - c).abs() <= 3e-3 * a.max(c) + 1e-5, "η={eta} wi={wi} wo={wo}: {a} vs {c}");
            if wi.z * wo.z < 0.0 && a > 1e-3 {
                transmitted += 1;
            }
        }
        assert!(transmitted > 100, "η={eta}: too few transmission pairs ({transmitted})");
    }
}

/// Directional albedo ∫ f |cos θi| dωi as the mean sample weight.
fn albedo(b: &dyn Bsdf, ctx: &Context, wo: Vec3, n: usize) -> (f64, f64) {
    let mut rng = Pcg32::new(1, 9);
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let w = b.sample(ctx, wo, rng.next_vec3()).map_or(0.0, |s| s.weight.x as f64);
        s1 += w;
        s2 += w * w;
    }
    let m = s1 / n as f64;
    (m, ((s2 / n as f64 - m * m) / n as f64).sqrt())
}

#[test]
fn energy_is_conserved() {
    let imp = Context { mode: TransportMode::Importance, ..Context::default() };
    for alpha in [0.05, 0.3, 1.0] {
        for dist in ["beckmann", "ggx"] {
            let rc = bsdf(&[("type", s("roughconductor")), ("distribution", s(dist)), ("alpha", f(alpha))]);
            let rd = bsdf(&[("type", s("roughdielectric")), ("distribution", s(dist)), ("alpha", f(alpha))]);
            let rp = bsdf(&[("type", s("roughplastic")), ("distribution", s(dist)), ("alpha", f(alpha)), ("diffuse_reflectance", f(1.0))]);
            for theta in [0.0f32, 0.8, 1.4] {
                for (name, b, wo) in [
                    ("roughconductor", &rc, spherical_direction(theta, 0.3)),
                    ("roughdielectric (outside)", &rd, spherical_direction(theta, 0.3)),
                    ("roughdielectric (inside)", &rd, spherical_direction(std::f32::consts::PI - theta, 0.3)),
                    ("roughplastic", &rp, spherical_direction(theta, 0.3)),
                ] {
                    let (a, sd) = albedo(b.as_ref(), &imp, wo, 20000);
                    assert!(a <= 1.0 + 4.0 * sd + 1e-3, "{name} {dist} α={alpha} θ={theta}: albedo {a} ± {sd}");
                    // (Single-scattering microfacet models lose energy at α = 1: roughplastic keeps 0.2–0.3, as Mitsuba's.)
                    assert!(a > 0.1, "{name} {dist} α={alpha} θ={theta}: albedo {a} is implausibly low");
                }
            }
        }
    }
}

#[test]
fn smooth_limits() {
    // A nearly smooth rough conductor without tint reflects ~100 % at normal incidence
    // (Smith masking removes nothing there).
    let rc = bsdf(&[("type", s("roughconductor")), ("alpha", f(0.01))]);
    let (a, sd) = albedo(rc.as_ref(), &Context::default(), Vec3::Z, 4000);
    assert!((a - 1.0).abs() < 1e-3 + 3.0 * sd, "albedo {a}");
    // Rough-plastic's table at low roughness is 1 − Fresnel.
    let mf = gonio::microfacet::Microfacet::isotropic(gonio::microfacet::Distribution::Ggx, 0.002, true);
    let (table, internal) = gonio::bsdf::roughplastic::rough_tables(&mf, 1.5);
    for (i, t) in table.iter().enumerate().skip(8) {
        let mu = i as f32 / 63.0;
        let fr = gonio::fresnel::dielectric(mu, 1.5).0;
        assert!((t - (1.0 - fr)).abs() < 5e-3, "cos θ = {mu}: T = {t}, 1 − F = {}", 1.0 - fr);
    }
    // ... and its internal reflectance is the smooth interface's diffuse reflectance from inside.
    let fdr = gonio::fresnel::dielectric_diffuse_reflectance(1.0 / 1.5);
    assert!((internal - fdr).abs() < 0.02, "internal {internal} vs F_dr {fdr}");
}

#[test]
fn twosided_mirrors_the_back() {
    let b = bsdf(&[("type", s("twosided")), ("a", dict(&[("type", s("roughplastic"))]))]);
    let one = bsdf(&[("type", s("roughplastic"))]);
    let ctx = Context::default();
    let mut rng = Pcg32::new(3, 3);
    let flip = |v: Vec3| Vec3::new(v.x, v.y, -v.z);
    for _ in 0..500 {
        let (wi, wo) = (random_dir(&mut rng, false), random_dir(&mut rng, false));
        let a = b.eval(&ctx, flip(wi), flip(wo));
        let c = one.eval(&ctx, wi, wo);
        assert!((a - c).abs().max_element() <= 1e-6 * c.max_element().max(1.0));
        assert_eq!(one.eval(&ctx, flip(wi), flip(wo)), gonio::Rgb::ZERO);
        // A sample from below stays below.
        if let Some(smp) = b.sample(&ctx, flip(wo), rng.next_vec3()) {
            assert!(smp.wi.z < 0.0);
        }
    }
}

#[test]
fn blend_weight_interpolates() {
    let a = dict(&[("type", s("diffuse")), ("reflectance", f(0.8))]);
    let c = dict(&[("type", s("roughconductor")), ("alpha", f(0.3))]);
    let ctx = Context::default();
    let b0 = bsdf(&[("type", s("blendbsdf")), ("weight", f(0.0)), ("a", a.clone()), ("b", c.clone())]);
    let b1 = bsdf(&[("type", s("blendbsdf")), ("weight", f(1.0)), ("a", a.clone()), ("b", c.clone())]);
    let bh = bsdf(&[("type", s("blendbsdf")), ("weight", f(0.25)), ("a", a), ("b", c)]);
    let wi = spherical_direction(0.5, 0.2);
    let wo = spherical_direction(0.6, 3.0);
    let expect = b0.eval(&ctx, wi, wo) * 0.75 + b1.eval(&ctx, wi, wo) * 0.25;
    assert!((bh.eval(&ctx, wi, wo) - expect).abs().max_element() < 1e-6);
    assert!((b0.eval(&ctx, wi, wo).x - 0.8 / std::f32::consts::PI).abs() < 1e-6);
}

#[test]
fn textured_roughness() {
    let tex = dict(&[("type", s("checkerboard")), ("color0", f(0.1)), ("color1", f(0.5))]);
    let b = bsdf(&[("type", s("roughconductor")), ("distribution", s("ggx")), ("alpha", tex)]);
    assert!(b.is_spatially_varying());
    let wi = spherical_direction(0.5, 0.2);
    let wo = spherical_direction(0.6, 3.0);
    for (uv, alpha) in [((0.25, 0.25), 0.1), ((0.75, 0.25), 0.5)] {
        let ctx = Context { uv: gonio::Vec2::new(uv.0, uv.1), ..Context::default() };
        let c = bsdf(&[("type", s("roughconductor")), ("distribution", s("ggx")), ("alpha", f(alpha))]);
        assert_eq!(b.eval(&ctx, wi, wo), c.eval(&Context::default(), wi, wo), "uv {uv:?}");
        assert_eq!(b.pdf(&ctx, wi, wo), c.pdf(&Context::default(), wi, wo));
    }
}

/// From Rust a `bitmap` texture loads with no set-up call: the catalogue lists
/// it (there is no registry to fill first). Each texel of a 2 × 1 EXR is the ρ
/// of a diffuse BSDF, f = ρ/π, looked up nearest at the texel's centre.
#[test]
fn bitmap_texture_loads_with_no_set_up_call() {
    let path = std::env::temp_dir().join(format!("gonio-bitmap-{}.exr", std::process::id()));
    let img = gonio::render::image::Image { width: 2, height: 1, data: vec![gonio::Rgb::new(0.2, 0.4, 0.6), gonio::Rgb::new(0.9, 0.1, 0.3)] };
    gonio::render::image::write(&img, &path).unwrap();
    let tex = dict(&[("type", s("bitmap")), ("filename", s(path.to_str().unwrap())), ("filter_type", s("nearest"))]);
    let loaded = load(&Dict::new().with("type", s("diffuse")).with("reflectance", tex));
    std::fs::remove_file(&path).unwrap();
    let b = loaded.unwrap_or_else(|e| panic!("{e}")).bsdf;
    for (u, rho) in [(0.25, img.data[0]), (0.75, img.data[1])] {
        let ctx = Context { uv: gonio::Vec2::new(u, 0.5), ..Context::default() };
        let f = b.eval(&ctx, Vec3::Z, Vec3::Z);
        assert!((f - rho / std::f32::consts::PI).abs().max_element() < 1e-6, "u {u}: {f:?}");
    }
}

#[test]
fn blend_with_extreme_weights_samples_one_bsdf() {
    let a = dict(&[("type", s("diffuse"))]);
    let c = dict(&[("type", s("roughconductor")), ("alpha", f(0.3))]);
    let ctx = Context::default();
    let wo = spherical_direction(0.4, 0.0);
    for (w, lobe) in [(0.0, gonio::Lobe::DIFFUSE_REFLECTION), (1.0, gonio::Lobe::GLOSSY_REFLECTION)] {
        let b = bsdf(&[("type", s("blendbsdf")), ("weight", f(w)), ("a", a.clone()), ("b", c.clone())]);
        for ux in [0.0f32, 0.5, 0.999_999] {
            let smp = b.sample(&ctx, wo, Vec3::new(ux, 0.3, 0.6)).expect("a sample");
            assert_eq!(smp.lobe, lobe, "w = {w}, u.x = {ux}");
            assert!(smp.weight.is_finite() && smp.pdf.is_finite());
        }
    }
}

#[test]
fn interpolated_tables_follow_the_quadrature() {
    use gonio::bsdf::roughplastic::{exact_tables, grid_nodes, interpolated_tables, GRID_ALPHA, GRID_ETA, TABLE_RES};
    use gonio::microfacet::{eval_reflectance, eval_transmittance, quadrature_etas, Distribution, Microfacet};
    // Visible normals shared over η: bit for bit the single-η quadratures.
    let mf = Microfacet::isotropic(Distribution::Ggx, 0.3, true);
    let w = Vec3::new(0.6, 0.0, 0.8);
    assert_eq!(quadrature_etas(&mf, w, &[1.3, 1.7], true), vec![eval_transmittance(&mf, w, 1.3), eval_transmittance(&mf, w, 1.7)]);
    assert_eq!(quadrature_etas(&mf, w, &[0.8], false), vec![eval_reflectance(&mf, w, 0.8)]);
    let (alphas, etas) = grid_nodes();
    let mut rng = Pcg32::new(11, 0);
    for d in [Distribution::Beckmann, Distribution::Ggx] {
        // At a node the stored grid is the quadrature (the file matches the code).
        let (a, e) = (alphas[20], etas[9]);
        let ex = exact_tables(d, &[a], &[e]);
        let (t, f) = interpolated_tables(d, a, e).unwrap();
        for k in 0..TABLE_RES {
            assert!((t[k] - ex[k]).abs() < 2e-6, "{d:?} node α {a}, η {e}: T[{k}] {} vs {}", t[k], ex[k]);
        }
        assert!((f - ex[TABLE_RES]).abs() < 2e-6, "{d:?} node α {a}, η {e}: F_int {f} vs {}", ex[TABLE_RES]);
        // Between nodes, within the error measured by examples/roughplastic_tables.rs
        // (α ≥ 0.01; below, F_int is off by up to 3e-2).
        for _ in 0..2 {
            let a = (0.01f32.ln() + (GRID_ALPHA.1 / 0.01).ln() * rng.next_f32()).exp();
            let e = GRID_ETA.0 + (GRID_ETA.1 - GRID_ETA.0) * rng.next_f32();
            let ex = exact_tables(d, &[a], &[e]);
            let (t, f) = interpolated_tables(d, a, e).unwrap();
            for k in 0..TABLE_RES {
                assert!((t[k] - ex[k]).abs() <= 1e-3 * ex[k].max(1e-2), "{d:?} α {a}, η {e}: T[{k}] {} vs {}", t[k], ex[k]);
            }
            let r = (1.0 - ex[TABLE_RES]) / (1.0 - f) - 1.0;
            assert!(r.abs() < 5e-3, "{d:?} α {a}, η {e}: 1/(1 − F_int) off by {r}");
        }
    }
    // Outside the grid: none (the BSDF then uses the quadrature).
    assert!(interpolated_tables(Distribution::Ggx, 0.3, 0.8).is_none() && interpolated_tables(Distribution::Ggx, 5.0, 1.5).is_none());
}
