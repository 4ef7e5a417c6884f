//! Adversarial numerics beyond the fixed grid of `adversarial.rs`: proptest
//! draws a model of the catalogue, values for any of its parameters from the
//! declared ranges (the ends of a range, just inside them, uniform and
//! log-uniform between; η near 1; nested models for blendbsdf and twosided),
//! and directions that include the exact horizon, just above and below it and
//! the poles. For every draw: `eval` and `pdf` finite and ≥ 0; `sample` a unit
//! direction with finite weight, pdf > 0 and η > 0, or no sample; `eval_pdf`
//! equal to `eval` and `pdf`; the chunk kernels (`eval_chunk`, `pdf_chunk`,
//! what `gonio::batch` and the Python layer run) equal to the scalar path; and
//! the batch entry points finite with unit or explicitly invalid samples.
//!
//! `PROPTEST_CASES` sets the number of random models (default 256);
//! `make adversarial` runs a long campaign.

mod common;
use common::partner;
use gonio::bsdf::{Bsdf, Context, TransportMode};
use gonio::catalogue;
use gonio::params::{Default as D, Dict, Kind, ParamDecl, Value};
use gonio::simd::{Dirs, Mask, Rgbs, LANES};
use gonio::Vec3;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Models that load without a data file.
fn loadable() -> Vec<&'static gonio::Model> {
    catalogue::models().iter().copied().filter(|m| !m.params.iter().any(|p| p.kind == Kind::File && p.default == D::None)).collect()
}

/// Finite bounds to draw from: the declared range, with an infinite end replaced by a huge value.
fn bounds(p: &ParamDecl) -> (f64, f64) {
    (if p.min.is_finite() { p.min } else { -1e12 }, if p.max.is_finite() { p.max } else { 1e12 })
}

/// A number in [lo, hi]: an end, just inside an end, uniform, or log-uniform (wide ranges).
fn number(lo: f64, hi: f64, eta_like: bool) -> BoxedStrategy<f64> {
    let span = hi - lo;
    let mut s = vec![
        Just(lo).boxed(),
        Just(hi).boxed(),
        Just(lo + span * 1e-7).boxed(),
        Just(hi - span * 1e-7).boxed(),
        (0.0..=1.0f64).prop_map(move |t| lo + t * span).boxed(),
    ];
    if lo >= 0.0 && hi > 1e-3 {
        let l0 = lo.max(1e-9).ln();
        let l1 = hi.ln();
        s.push((0.0..=1.0f64).prop_map(move |t| (l0 + t * (l1 - l0)).exp().clamp(lo, hi)).boxed());
    }
    if eta_like && lo < 1.0 && hi > 1.0 {
        s.push(prop_oneof![Just(1.0), Just(1.0 + 1e-6), Just(1.0 - 1e-6), Just(1.0 + 1e-3)].boxed());
    }
    proptest::strategy::Union::new(s).boxed()
}

/// A value for one declaration, or `None` to leave it at its default.
fn value(p: &'static ParamDecl) -> BoxedStrategy<Option<Value>> {
    let (lo, hi) = bounds(p);
    let eta_like = p.name.contains("eta") || p.name.contains("ior");
    let some = match p.kind {
        Kind::Float => number(lo, hi, eta_like).prop_map(Value::Float).boxed(),
        Kind::Ior => {
            let names: Vec<&'static str> = gonio::materials::IORS.iter().map(|(n, _)| *n).collect();
            prop_oneof![number(lo, hi, true).prop_map(Value::Float), proptest::sample::select(names).prop_map(|n| Value::Str(n.into()))].boxed()
        }
        Kind::Rgb => prop_oneof![
            number(lo, hi, eta_like).prop_map(Value::Float),
            [number(lo, hi, eta_like), number(lo, hi, eta_like), number(lo, hi, eta_like)]
                .prop_map(|c| Value::List(c.into_iter().map(Value::Float).collect())),
        ]
        .boxed(),
        Kind::Int => ((lo as i64)..=(hi.min(1e9) as i64)).prop_map(Value::Int).boxed(),
        Kind::Bool => any::<bool>().prop_map(Value::Bool).boxed(),
        Kind::Enum(opts) => proptest::sample::select(opts.to_vec()).prop_map(|o| Value::Str(o.into())).boxed(),
        // Free strings, files and declared nested BSDFs: their defaults.
        Kind::Str | Kind::File | Kind::UvTransform | Kind::Point | Kind::Transform => return Just(None).boxed(),
    };
    prop_oneof![1 => Just(None), 1 => some.prop_map(Some)].boxed()
}


/// A random dictionary of `m`; `depth` bounds nesting.
fn model_dict(m: &'static gonio::Model, depth: usize) -> BoxedStrategy<Dict> {
    let values: Vec<_> = m.params.iter().map(value).collect();
    let leaf: Vec<&'static gonio::Model> = loadable().into_iter().filter(|c| c.nested == 0).collect();
    let n_nested = if depth == 0 { 0 } else { m.nested.min(2) };
    let children = proptest::collection::vec(proptest::sample::select(leaf).prop_flat_map(move |c| model_dict(c, depth - 1)), n_nested);
    (values, children)
        .prop_map(move |(vals, kids)| {
            let mut d = Dict::new().with("type", Value::Str(m.name.into()));
            for (p, v) in m.params.iter().zip(&vals) {
                if let Some(v) = v {
                    d.set(p.name, v.clone());
                }
            }
            // Anisotropic pairs go together (alpha_u with alpha_v, nu with nv): a documented rule.
            for (p, v) in m.params.iter().zip(&vals) {
                if let (Some(v), Some(q)) = (v, partner(p.name)) {
                    if m.param(&q).is_some() && d.get(&q).is_none() {
                        d.set(q, v.clone());
                    }
                }
            }
            for (i, k) in kids.into_iter().enumerate() {
                d.set(format!("bsdf_{i}"), Value::Dict(k));
            }
            d
        })
        .boxed()
}

fn any_model() -> BoxedStrategy<Dict> {
    proptest::sample::select(loadable()).prop_flat_map(|m| model_dict(m, 1)).boxed()
}

/// Directions that break naive code, and ordinary ones.
fn direction() -> BoxedStrategy<Vec3> {
    let phi = 0.0..std::f32::consts::TAU;
    prop_oneof![
        4 => (0.0..1.0f32, 0.0..1.0f32).prop_map(|(a, b)| gonio::sampling::square_to_uniform_sphere(gonio::geometry::Vec2::new(a, b))),
        1 => phi.clone().prop_map(|p| Vec3::new(p.cos(), p.sin(), 0.0)),
        1 => (phi.clone(), prop_oneof![Just(1e-7f32), Just(-1e-7), Just(1e-20), Just(-1e-20), Just(1e-3), Just(-1e-3)])
            .prop_map(|(p, z)| Vec3::new(p.cos(), p.sin(), z).normalize()),
        1 => (phi, prop_oneof![Just(1e-7f32), Just(1e-4), Just(0.0)], any::<bool>())
            .prop_map(|(p, s, up)| Vec3::new(s * p.cos(), s * p.sin(), if up { 1.0 } else { -1.0 }).normalize()),
        1 => proptest::sample::select(vec![Vec3::Z, -Vec3::Z, Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y]),
    ]
    .boxed()
}

fn uniforms() -> BoxedStrategy<Vec3> {
    let u = prop_oneof![4 => 0.0..1.0f32, 1 => Just(0.0f32), 1 => Just(1.0 - f32::EPSILON / 2.0), 1 => Just(0.5f32)];
    (u.clone(), u.clone(), u).prop_map(|(a, b, c)| Vec3::new(a, b, c)).boxed()
}

/// The kernel variant set for a scope, the one before restored when it ends
/// (also when a `prop_assert!` returns early).
struct AtLevel(gonio::simd::Level);

impl AtLevel {
    fn set(l: gonio::simd::Level) -> AtLevel {
        let before = gonio::simd::level();
        gonio::simd::set_level(l);
        AtLevel(before)
    }
}

impl Drop for AtLevel {
    fn drop(&mut self) {
        gonio::simd::set_level(self.0);
    }
}

fn close(a: f32, b: f32) -> bool {
    a == b || (a - b).abs() <= 2e-3 * a.abs().max(b.abs()) + 1e-5
}

/// Violations found by this test in models it may not change, reported and
/// still open; each is recognized narrowly (model and symptom) and counted.
/// Every invariant for one BSDF and a set of (wi, wo, u).
fn check(label: &str, b: &dyn Bsdf, pairs: &[(Vec3, Vec3, Vec3)]) -> Result<(), TestCaseError> {
    for mode in [TransportMode::Radiance, TransportMode::Importance] {
        let ctx = Context { mode, ..Default::default() };
        for &(wi, wo, u) in pairs {
            let f = b.eval(&ctx, wi, wo);
            prop_assert!(f.is_finite() && f.min_element() >= 0.0, "{label}: eval({wi:?}, {wo:?}) = {f:?}");
            let p = b.pdf(&ctx, wi, wo);
            prop_assert!(p.is_finite() && p >= 0.0, "{label}: pdf({wi:?}, {wo:?}) = {p}");
            let (f2, p2) = b.eval_pdf(&ctx, wi, wo);
            prop_assert!(
                (0..3).all(|c| close(f[c], f2[c])) && close(p, p2),
                "{label}: eval_pdf({wi:?}, {wo:?}) = ({f2:?}, {p2}), eval and pdf = ({f:?}, {p})"
            );
            if let Some(s) = b.sample(&ctx, wo, u) {
                prop_assert!(s.wi.is_finite() && (s.wi.length() - 1.0).abs() < 1e-3, "{label}: sample({wo:?}, {u:?}).wi = {:?}", s.wi);
                prop_assert!(s.weight.is_finite() && s.weight.min_element() >= 0.0, "{label}: sample({wo:?}, {u:?}).weight = {:?}", s.weight);
                prop_assert!(s.pdf.is_finite() && s.pdf > 0.0, "{label}: sample({wo:?}, {u:?}).pdf = {}", s.pdf);
                prop_assert!(s.eta.is_finite() && s.eta > 0.0, "{label}: sample({wo:?}, {u:?}).eta = {}", s.eta);
            }
        }
        // The chunk kernels against the scalar path, in the portable variant: the
        // scalar path's own arithmetic. The FMA variants round each fused
        // multiply-add once, and the ranges' ends magnify that (roughdielectric at
        // η = 0.001: the Fresnel term of a half vector within 1e-3 rad of wo
        // multiplies the rounding of 1 − cos θ by 1/η² = 1e6, 50 % either way);
        // they are held to the scalar path on the catalogue's configs in
        // batch_kernels.rs, and to finite, non-negative results below.
        let _portable = AtLevel::set(gonio::simd::Level::Portable);
        for chunk in pairs.chunks(LANES) {
            let (mut a, mut c) = (Dirs::default(), Dirs::default());
            let mut valid: Mask = [0.0; LANES];
            for (i, &(wi, wo, _)) in chunk.iter().enumerate() {
                a.set(i, wi);
                c.set(i, wo);
                valid[i] = 1.0;
            }
            let mut out = Rgbs::default();
            b.eval_chunk(&ctx, &a, &c, &valid, chunk.len(), &mut out);
            let mut pdfs = [0.0f32; LANES];
            b.pdf_chunk(&ctx, &a, &c, &valid, chunk.len(), &mut pdfs);
            for (i, &(wi, wo, _)) in chunk.iter().enumerate() {
                let (f, p) = (b.eval(&ctx, wi, wo), b.pdf(&ctx, wi, wo));
                let g = out.get(i);
                prop_assert!((0..3).all(|k| close(f[k], g[k])), "{label}: eval_chunk lane {i} ({wi:?}, {wo:?}) = {g:?}, eval = {f:?}");
                prop_assert!(close(p, pdfs[i]), "{label}: pdf_chunk lane {i} ({wi:?}, {wo:?}) = {}, pdf = {p}", pdfs[i]);
            }
        }
        drop(_portable);
        // The batch entry points (sanitizing, threads above a threshold).
        let wi: Vec<[f32; 3]> = pairs.iter().map(|p| p.0.to_array()).collect();
        let wo: Vec<[f32; 3]> = pairs.iter().map(|p| p.1.to_array()).collect();
        let us: Vec<[f32; 3]> = pairs.iter().map(|p| p.2.to_array()).collect();
        let n = pairs.len();
        let mut f = vec![[0f32; 3]; n];
        gonio::batch::eval(b, &ctx, &wi, &wo, &mut f);
        let mut p = vec![0f32; n];
        gonio::batch::pdf(b, &ctx, &wi, &wo, &mut p);
        prop_assert!(f.iter().flatten().all(|x| x.is_finite() && *x >= 0.0) && p.iter().all(|x| x.is_finite() && *x >= 0.0), "{label}: batch eval / pdf");
        let (mut swi, mut sw, mut sp, mut sl, mut se) = (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![0f32; n], vec![0u32; n], vec![0f32; n]);
        gonio::batch::sample(b, &ctx, &wo, &us, gonio::batch::SampleOut { wi: (&mut swi).into(), weight: (&mut sw).into(), pdf: &mut sp, lobe: &mut sl, eta: &mut se });
        for i in 0..n {
            if sl[i] != 0 {
                let len = Vec3::from_array(swi[i]).length();
                prop_assert!((len - 1.0).abs() < 1e-3 && sp[i] > 0.0 && sw[i].iter().all(|x| x.is_finite() && *x >= 0.0), "{label}: batch sample {i}");
            } else {
                prop_assert!(sp[i] == 0.0 && sw[i] == [0.0; 3], "{label}: batch sample {i} without a lobe has pdf {} weight {:?}", sp[i], sw[i]);
            }
        }
    }
    Ok(())
}

/// The declared parameter of a model in `d` (or a nested one) that `msg` is about.
fn named_parameter(d: &Dict, msg: &str) -> Option<String> {
    let own = d.type_name().and_then(|t| catalogue::model(t).ok()).and_then(|m| m.params.iter().find(|p| msg.contains(&format!("parameter '{}'", p.name))));
    own.map(|p| p.name.to_string()).or_else(|| d.0.iter().find_map(|(_, v)| if let Value::Dict(inner) = v { named_parameter(inner, msg) } else { None }))
}

/// Remove `name` (and its anisotropic partner) wherever `d` sets it; false if it was nowhere.
fn remove(d: &mut Dict, name: &str) -> bool {
    let partner = partner(name);
    let before = d.0.len();
    d.0.retain(|(k, _)| k != name && Some(k) != partner.as_ref());
    let mut found = d.0.len() != before;
    for (_, v) in d.0.iter_mut() {
        if let Value::Dict(inner) = v {
            found |= remove(inner, name);
        }
    }
    found
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(256)
}

#[test]
fn random_models_random_directions() {
    // Shrinking is bounded: a failure is reported within seconds, not after a long search.
    let cfg = Config { cases: cases(), failure_persistence: None, max_shrink_iters: 256, max_shrink_time: 60_000, ..Config::default() };
    // A fixed seed: the same draws on every run (set PROPTEST_SEED for others).
    let seed: u64 = std::env::var("PROPTEST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x6f6e_696f);
    let mut seed_bytes = [0u8; 32];
    seed_bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let mut runner = TestRunner::new_with_rng(cfg, TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes));
    let (loaded, refused) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let strategy = (any_model(), proptest::collection::vec((direction(), direction(), uniforms()), 1..150));
    let result = runner.run(&strategy, |(d, pairs)| {
        // A documented rule between values (η = 1 for a rough interface, 'eta' or
        // 'int_ior'/'ext_ior', 'material' or 'eta' and 'k', equal interior and exterior IORs)
        // may refuse a draw, with an error that names a parameter of the model: the draw
        // goes on without that parameter. (Single values in range must load: adversarial.rs.)
        let mut d = d;
        let mut tries = 0;
        let l = loop {
            match catalogue::load(&d) {
                Ok(l) => break l,
                Err(e) => {
                    let msg = e.to_string();
                    if std::env::var_os("GONIO_SHOW_REFUSED").is_some() {
                        eprintln!("refused: {msg}");
                    }
                    let named = named_parameter(&d, &msg);
                    match named {
                        Some(p) if tries < 4 && remove(&mut d, &p) => tries += 1,
                        Some(_) => {
                            refused.set(refused.get() + 1);
                            return Ok(());
                        }
                        None => return Err(TestCaseError::fail(format!("{d:?}: values inside the declared ranges must load, got: {msg}"))),
                    }
                }
            }
        };
        let label = format!("{d:?}");
        loaded.set(loaded.get() + 1);
        check(&label, &*l.bsdf, &pairs)
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (loaded, refused) = (loaded.get(), refused.get());
    eprintln!("{loaded} random models checked, {refused} refused by a documented rule");
    assert!(loaded >= 3 * refused, "most draws inside the declared ranges load ({loaded} loaded, {refused} refused)");
}
