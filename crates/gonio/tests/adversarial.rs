//! Adversarial numerics for every registered model (those that read a file
//! with files made here): grazing, exactly
//! horizontal and below-the-surface directions, mirror and back-to-back
//! pairs, and every parameter at the ends of its declared range. For finite
//! input nothing may come out NaN or infinite, `pdf` is never negative, and
//! `sample` returns a unit direction with a finite weight or no sample.
//!
//! `GONIO_ADVERSARIAL_PER_MODEL` sets the number of evaluations per model
//! (one evaluation: `eval`, `pdf` and `sample` of one direction pair), spread
//! over the model's configurations and both transport modes, on top of the
//! fixed grid of special directions (default 40,000; `make adversarial` runs
//! 10⁷ per model and prints the count of every model).

mod common;
use common::partner;
use gonio::bsdf::{Context, TransportMode};
use gonio::catalogue;
use gonio::params::{Default as D, Dict, Kind, ParamDecl, Value};
use gonio::sampling::Pcg32;
use gonio::Vec3;

fn per_model() -> usize {
    std::env::var("GONIO_ADVERSARIAL_PER_MODEL").ok().and_then(|s| s.parse().ok()).unwrap_or(40_000)
}

/// Directions that break naive code.
fn special_dirs() -> Vec<Vec3> {
    let mut v = vec![
        Vec3::Z,
        -Vec3::Z,
        Vec3::X,
        Vec3::Y,
        -Vec3::X,
        Vec3::new(1.0, 0.0, 1e-7).normalize(),
        Vec3::new(1.0, 0.0, -1e-7).normalize(),
        Vec3::new(0.0, 1.0, 1e-20).normalize(),
        Vec3::new(1e-8, 0.0, 1.0).normalize(),
        Vec3::new(0.6, 0.8, 0.0),
        Vec3::new(0.0, 0.0, 1.0 - 1e-7).normalize(),
    ];
    for t in [1e-4f32, 0.3, 1.2, 1.5, 1.57, 1.5707963, 1.5708, 1.6, 3.0, 3.14159] {
        v.push(gonio::geometry::spherical_direction(t, 0.7));
    }
    v
}

/// A data file for each model that reads one, made here (the RGL one is the fuzz seed):
/// a MERL table of a rough conductor, a 2 × 2-texel BTF with varied values.
fn data_file(model: &str) -> Option<String> {
    use std::sync::OnceLock;
    static DIR: OnceLock<std::path::PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("gonio-adversarial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let metal = catalogue::load(&Dict::new().with("type", Value::Str("roughconductor".into())).with("material", Value::Str("Au".into())).with("alpha", Value::Float(0.2))).unwrap();
        gonio::measured::merl::export(&*metal.bsdf, &dir.join("gold.binary")).unwrap();
        let mut t = gonio::microsurface::btf_file::BtfTable::zeros(2, 2, 4, 4);
        let mut rng = Pcg32::new(11, 3);
        t.data.iter_mut().for_each(|x| *x = rng.next_f32() * 2.0);
        t.write(&dir.join("table.gbtf")).unwrap();
        dir
    });
    let rgl = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/tensor/tiny_rgl.bsdf");
    let p = match model {
        "measured" => rgl,
        "merl" => dir.join("gold.binary"),
        "tabulated" | "btf" => dir.join("table.gbtf"),
        _ => return None,
    };
    Some(p.display().to_string())
}

fn base_dict(m: &gonio::Model) -> Dict {
    let mut d = Dict::new().with("type", Value::Str(m.name.into()));
    if let Some(f) = data_file(m.name) {
        d.set("filename", Value::Str(f));
    }
    // Nested models get diffuse children.
    for i in 0..m.nested.min(2) {
        d.set(format!("bsdf_{i}"), Value::Dict(Dict::new().with("type", Value::Str("diffuse".into()))));
    }
    d
}

fn extremes(p: &ParamDecl) -> Vec<Value> {
    match p.kind {
        Kind::Float | Kind::Ior => {
            let mut v = vec![p.min, p.max, p.ui_min, p.ui_max];
            if p.name.contains("eta") || p.name.contains("ior") {
                v.extend([1.0001, 0.9999]); // η → 1
            }
            v.retain(|x| x.is_finite());
            v.into_iter().map(Value::Float).collect()
        }
        Kind::Rgb => [p.min, p.max, p.ui_min, p.ui_max]
            .into_iter()
            .filter(|x| x.is_finite())
            .map(|x| Value::List(vec![Value::Float(x), Value::Float(p.ui_min.max(p.min)), Value::Float(x)]))
            .collect(),
        Kind::Int => vec![Value::Int(p.min as i64), Value::Int(p.max as i64)],
        Kind::Bool => vec![Value::Bool(true), Value::Bool(false)],
        Kind::Enum(opts) => opts.iter().map(|o| Value::Str(o.to_string())).collect(),
        Kind::Str | Kind::File | Kind::UvTransform | Kind::Point | Kind::Transform => vec![],
    }
}


/// (model, label, dictionary) of every configuration.
fn configurations() -> Vec<(&'static str, String, Dict)> {
    let mut out = vec![];
    for m in catalogue::models() {
        if m.params.iter().any(|p| p.kind == Kind::File && p.default == D::None) && data_file(m.name).is_none() {
            panic!("{}: reads a file this test cannot make yet (add it to data_file)", m.name);
        }
        out.push((m.name, format!("{} defaults", m.name), base_dict(m)));
        for p in m.params {
            for v in extremes(p) {
                let mut d = base_dict(m);
                d.set(p.name, v.clone());
                // Anisotropic pairs are given together (alpha_u with alpha_v, nu with nv).
                if let Some(partner) = partner(p.name) {
                    if m.params.iter().any(|q| q.name == partner) {
                        d.set(partner, v.clone());
                    }
                }
                out.push((m.name, format!("{} {}={:?}", m.name, p.name, v), d));
            }
        }
    }
    out
}

fn check_one(label: &str, b: &dyn gonio::Bsdf, ctx: &Context, wi: Vec3, wo: Vec3, u: Vec3) {
    let f = b.eval(ctx, wi, wo);
    assert!(f.is_finite() && f.min_element() >= 0.0, "{label}: eval({wi:?}, {wo:?}) = {f:?}");
    let p = b.pdf(ctx, wi, wo);
    assert!(p.is_finite() && p >= 0.0, "{label}: pdf({wi:?}, {wo:?}) = {p}");
    if let Some(s) = b.sample(ctx, wo, u) {
        assert!(s.wi.is_finite() && (s.wi.length() - 1.0).abs() < 1e-3, "{label}: sample({wo:?}, {u:?}).wi = {:?}", s.wi);
        assert!(s.weight.is_finite() && s.weight.min_element() >= 0.0, "{label}: sample({wo:?}, {u:?}).weight = {:?}", s.weight);
        assert!(s.pdf.is_finite() && s.pdf > 0.0, "{label}: sample({wo:?}, {u:?}).pdf = {}", s.pdf);
        assert!(s.eta.is_finite() && s.eta > 0.0, "{label}: sample eta = {}", s.eta);
    }
}

/// The BSDF of a configuration, or `None` where a documented constraint refuses it
/// (e.g. η = 1 for a rough interface) with an error that names the parameter.
fn load(label: &str, d: &Dict) -> Option<catalogue::Loaded> {
    match catalogue::load(d) {
        Ok(l) => Some(l),
        Err(gonio::Error::ParameterValue { name, reason, .. }) if label.contains(&format!(" {name}=")) => {
            eprintln!("{label}: refused: {reason}");
            None
        }
        Err(e) => panic!("{label}: a value inside its declared range must load, got: {e}"),
    }
}

/// Evaluations of one configuration: the special grid in both modes, then `n` random pairs per mode.
fn run_configuration(label: &str, b: &dyn gonio::Bsdf, n: usize, seed: u64) -> usize {
    let special = special_dirs();
    let us = [Vec3::ZERO, Vec3::splat(0.5), Vec3::splat(1.0 - f32::EPSILON / 2.0), Vec3::new(0.0, 1.0 - 1e-7, 0.0), Vec3::new(0.999_999, 0.0, 1e-7)];
    let mut evaluated = 0;
    for mode in [TransportMode::Radiance, TransportMode::Importance] {
        let ctx = Context { mode, ..Default::default() };
        for &wi in &special {
            for &wo in &special {
                for &u in &us {
                    check_one(label, b, &ctx, wi, wo, u);
                }
                check_one(label, b, &ctx, wi, -wi, Vec3::splat(0.3));
                evaluated += us.len() + 1;
            }
        }
        let mut rng = Pcg32::new(seed, 7 + mode as u64);
        for _ in 0..n {
            let wi = gonio::sampling::square_to_uniform_sphere(rng.next_vec2());
            let wo = gonio::sampling::square_to_uniform_sphere(rng.next_vec2());
            check_one(label, b, &ctx, wi, wo, rng.next_vec3());
        }
        evaluated += n;
    }
    evaluated
}

#[test]
fn every_model_survives_adversarial_inputs() {
    use rayon::prelude::*;
    let target = per_model();
    let configs: Vec<_> = configurations().into_iter().filter_map(|(m, label, d)| load(&label, &d).map(|l| (m, label, l))).collect();
    // Random pairs per loaded configuration and mode, so that every model reaches `target`.
    let mut per_config = std::collections::BTreeMap::<&str, usize>::new();
    for (m, _, _) in &configs {
        *per_config.entry(m).or_default() += 1;
    }
    let counts: Vec<(&str, usize)> = configs
        .par_iter()
        .enumerate()
        .map(|(k, (m, label, l))| (*m, run_configuration(label, &*l.bsdf, target.div_ceil(2 * per_config[m]), k as u64)))
        .collect();
    let mut per_model = std::collections::BTreeMap::<&str, usize>::new();
    for (m, n) in counts {
        *per_model.entry(m).or_default() += n;
    }
    let line: Vec<String> = per_model.iter().map(|(m, n)| format!("{m} {n}")).collect();
    eprintln!("evaluations (eval + pdf + sample) per model, target {target}: {}", line.join(", "));
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("gonio-adversarial-{}", std::process::id())));
    assert_eq!(per_model.len(), catalogue::models().len(), "every registered model is checked");
    for (m, n) in &per_model {
        assert!(*n >= target, "{m}: only {n} evaluations, fewer than {target} (all its configurations refused?)");
    }
}
