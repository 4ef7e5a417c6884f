//! The batch entry points with per-pair (u, v) (`batch::eval_uv`, `pdf_uv`,
//! `sample_uv`) against the model's scalar `eval`, `pdf` and `sample` called
//! pair by pair with `Context.uv` set to that pair's (u, v): a bitmap-textured
//! diffuse, a roughconductor whose α is a bitmap, and a btf. Above the
//! parallel threshold, with unusable directions and a non-finite uv, in both
//! uv layouts; a uniform model ignores uv.

use gonio::batch::{self, SampleOut, Uvs, Vecs};
use gonio::bsdf::{Bsdf, Context};
use gonio::microsurface::btf_file::BtfTable;
use gonio::params::{Dict, Value};
use gonio::render::image::Image;
use gonio::sampling::{square_to_uniform_sphere, Pcg32};
use gonio::{Rgb, Vec2, Vec3};
use std::path::{Path, PathBuf};

/// A fresh folder in the temporary directory, one per process.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-batch-uv-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small EXR of random linear colours in [lo, hi).
fn bitmap(path: &Path, w: usize, h: usize, lo: f32, hi: f32, rng: &mut Pcg32) {
    let mut img = Image::new(w, h);
    for c in &mut img.data {
        *c = Rgb::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * (hi - lo) + Rgb::splat(lo);
    }
    gonio::render::image::write(&img, path).unwrap();
}

fn dict(ty: &str, kv: &[(&str, Value)]) -> Dict {
    let mut d = Dict::new();
    d.set("type", Value::Str(ty.into()));
    for (k, v) in kv {
        d.set(*k, v.clone());
    }
    d
}

fn texture(path: &Path) -> Value {
    Value::Dict(dict("bitmap", &[("filename", Value::Str(path.display().to_string()))]))
}

/// The three spatially varying models, their files in `dir`.
fn models(dir: &Path) -> Vec<(&'static str, std::sync::Arc<dyn Bsdf>)> {
    let mut rng = Pcg32::new(3, 5);
    let (albedo, alpha) = (dir.join("albedo.exr"), dir.join("alpha.exr"));
    bitmap(&albedo, 7, 5, 0.05, 0.95, &mut rng);
    bitmap(&alpha, 6, 4, 0.05, 0.6, &mut rng);
    let mut t = BtfTable::zeros(4, 3, 4, 4);
    for x in &mut t.data {
        *x = rng.next_f32();
    }
    let btf = dir.join("tiny.gbtf");
    t.write(&btf).unwrap();
    let load = |d: Dict| gonio::load(&d).unwrap_or_else(|e| panic!("{e}")).bsdf;
    let s = |x: &str| Value::Str(x.into());
    vec![
        ("bitmap diffuse", load(dict("diffuse", &[("reflectance", texture(&albedo))]))),
        ("roughconductor, bitmap alpha", load(dict("roughconductor", &[("distribution", s("ggx")), ("alpha", texture(&alpha)), ("material", s("Au"))]))),
        ("btf", load(dict("btf", &[("filename", Value::Str(btf.display().to_string()))]))),
    ]
}

/// Upper-hemisphere unit directions (a few below it), every 97th unusable.
fn directions(rng: &mut Pcg32, n: usize) -> Vec<[f32; 3]> {
    (0..n)
        .map(|i| match i % 97 {
            0 => [0.0; 3],
            1 => [f32::NAN, 0.2, 0.9],
            _ => {
                let v = square_to_uniform_sphere(rng.next_vec2());
                let z = if i % 13 == 0 { v.z } else { v.z.abs() };
                [v.x, v.y, z]
            }
        })
        .collect()
}

struct Case {
    wi: Vec<[f32; 3]>,
    wo: Vec<[f32; 3]>,
    u: Vec<[f32; 3]>,
    uv: Vec<[f32; 2]>,
}

fn case(n: usize) -> Case {
    let mut rng = Pcg32::new(11, 7);
    let (wi, wo) = (directions(&mut rng, n), directions(&mut rng, n));
    let u = (0..n).map(|_| rng.next_vec3().to_array()).collect();
    // Outside [0, 1)² too (textures and the btf repeat); one non-finite uv.
    let mut uv: Vec<[f32; 2]> = (0..n).map(|_| [3.0 * rng.next_f32() - 1.0, 3.0 * rng.next_f32() - 1.0]).collect();
    uv[5] = [f32::NAN, 0.5];
    Case { wi, wo, u, uv }
}

type Outputs = (Vec<[f32; 3]>, Vec<f32>, Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<f32>, Vec<u32>, Vec<f32>);

fn run_batch(b: &dyn Bsdf, c: &Case, uv: Uvs<'_>) -> Outputs {
    let n = c.wi.len();
    let ctx = Context::default();
    let (wi, wo, u): (Vecs, Vecs, Vecs) = (c.wi.as_slice().into(), c.wo.as_slice().into(), c.u.as_slice().into());
    let mut f = vec![[0f32; 3]; n];
    let mut p = vec![0f32; n];
    let (mut swi, mut sw, mut sp, mut sl, mut se) = (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![0f32; n], vec![0u32; n], vec![0f32; n]);
    batch::eval_uv(b, &ctx, wi, wo, uv, &mut f);
    batch::pdf_uv(b, &ctx, wi, wo, uv, &mut p);
    batch::sample_uv(b, &ctx, wo, u, uv, SampleOut { wi: (&mut swi).into(), weight: (&mut sw).into(), pdf: &mut sp, lobe: &mut sl, eta: &mut se });
    (f, p, swi, sw, sp, sl, se)
}

/// What the scalar calls give at each pair's (u, v), in the batch's output
/// convention (0 and the zero record where nothing is defined).
fn run_scalar(b: &dyn Bsdf, c: &Case) -> Outputs {
    let n = c.wi.len();
    let mut out: Outputs = (vec![[0.0; 3]; n], vec![0.0; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n], vec![0.0; n], vec![0; n], vec![1.0; n]);
    let one = 1.0 - f32::EPSILON / 2.0;
    for i in 0..n {
        let uv = Vec2::from_array(c.uv[i]);
        if !uv.is_finite() {
            continue;
        }
        let ctx = Context { uv, ..Context::default() };
        let (wi, wo) = (batch::sanitize(c.wi[i]), batch::sanitize(c.wo[i]));
        if let (Some(a), Some(o)) = (wi, wo) {
            let (f, p) = (b.eval(&ctx, a, o), b.pdf(&ctx, a, o));
            // The batch's output convention: non-finite f and non-positive pdf (-0 included) are 0.
            out.0[i] = if f.is_finite() { f.to_array() } else { [0.0; 3] };
            out.1[i] = if p > 0.0 && p.is_finite() { p } else { 0.0 };
        }
        let u = Vec3::from_array(c.u[i]).clamp(Vec3::ZERO, Vec3::splat(one));
        if let Some(s) = wo.and_then(|o| b.sample(&ctx, o, u)).filter(|s| s.pdf > 0.0 && s.lobe.0 != 0) {
            (out.2[i], out.3[i], out.4[i], out.5[i], out.6[i]) = (s.wi.to_array(), s.weight.to_array(), s.pdf, s.lobe.0, s.eta);
        }
    }
    out
}

fn bits3(v: &[[f32; 3]]) -> Vec<u32> {
    v.as_flattened().iter().map(|x| x.to_bits()).collect()
}

/// Where two runs differ, by output (eval, pdf, sample wi, weight, pdf, lobe, eta).
fn differences(a: &Outputs, b: &Outputs) -> [usize; 7] {
    let count3 = |x: &[[f32; 3]], y: &[[f32; 3]]| x.iter().zip(y).filter(|(p, q)| bits3(&[**p]) != bits3(&[**q])).count();
    let count1 = |x: &[f32], y: &[f32]| x.iter().zip(y).filter(|(p, q)| p.to_bits() != q.to_bits()).count();
    [count3(&a.0, &b.0), count1(&a.1, &b.1), count3(&a.2, &b.2), count3(&a.3, &b.3), count1(&a.4, &b.4), a.5.iter().zip(&b.5).filter(|(p, q)| p != q).count(), count1(&a.6, &b.6)]
}

#[test]
fn batch_with_uv_equals_the_scalar_calls_at_each_pairs_uv() {
    let dir = scratch("models");
    // Above the parallel threshold, with a partial last chunk.
    let n = 2 * batch::PARALLEL_THRESHOLD + 37;
    let c = case(n);
    let (u_col, v_col): (Vec<f32>, Vec<f32>) = c.uv.iter().map(|p| (p[0], p[1])).unzip();
    for (name, b) in models(&dir) {
        assert!(b.is_spatially_varying(), "{name}");
        let rows = run_batch(&*b, &c, c.uv.as_slice().into());
        let scalar = run_scalar(&*b, &c);
        assert_eq!(differences(&rows, &scalar), [0; 7], "{name}: the batch at per-pair uv differs from the scalar calls");
        assert!(rows.0.iter().filter(|f| f.iter().any(|&x| x > 0.0)).count() > n / 2, "{name}: too few nonzero f");
        assert!(rows.5.iter().filter(|&&l| l != 0).count() > n / 2, "{name}: too few samples drawn");
        assert_eq!(bits3(&rows.0[5..6]), vec![0; 3], "{name}: a non-finite uv gives 0");
        assert_eq!(differences(&rows, &run_batch(&*b, &c, Uvs::cols(&u_col, &v_col))), [0; 7], "{name}: uv columns changed a result");
        // The uv matters: one uv for the whole batch (the batch API without uv) gives other values.
        let fixed = vec![[0.3, 0.6]; n];
        let d = differences(&rows, &run_batch(&*b, &c, fixed.as_slice().into()));
        assert!(d[0] > n / 2 && d[3] > n / 4, "{name}: uv changed too few results: {d:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_uniform_model_ignores_uv() {
    let b = gonio::load(&dict("roughconductor", &[("alpha", Value::Float(0.2)), ("material", Value::Str("Cu".into()))])).unwrap().bsdf;
    assert!(!b.is_spatially_varying());
    let c = case(4096 + 11);
    let ctx = Context::default();
    let n = c.wi.len();
    let mut f = vec![[0f32; 3]; n];
    let mut p = vec![0f32; n];
    let (mut swi, mut sw, mut sp, mut sl, mut se) = (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![0f32; n], vec![0u32; n], vec![0f32; n]);
    batch::eval(&*b, &ctx, &c.wi, &c.wo, &mut f);
    batch::pdf(&*b, &ctx, &c.wi, &c.wo, &mut p);
    batch::sample(&*b, &ctx, &c.wo, &c.u, SampleOut { wi: (&mut swi).into(), weight: (&mut sw).into(), pdf: &mut sp, lobe: &mut sl, eta: &mut se });
    let without = (f, p, swi, sw, sp, sl, se);
    assert_eq!(differences(&without, &run_batch(&*b, &c, c.uv.as_slice().into())), [0; 7]);
}
