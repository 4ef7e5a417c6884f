//! Core batch throughput without Python: `cargo run --release --example batch_throughput -- '{"type":"diffuse"}'`.
//! The dictionary is a flat JSON object of numbers and strings. A second
//! argument `eval` or `sample` runs only that batch operation on 2^20 pairs
//! for about a second (for `perf record` and A/B runs), and prints its
//! throughput per wall-clock second and per CPU second of the process (Linux:
//! /proc/self/stat), which a machine shared with other work distorts less,
//! and the pairs it ran; a third argument sets the seconds (two durations under
//! `perf stat` give instructions and cycles per pair without the set-up), and
//! a fourth, `cols`, passes inputs and outputs as columns (structure of arrays,
//! as Fortran-order NumPy arrays reach the core) instead of rows.

use gonio::bsdf::Context;
use gonio::params::{Dict, Value};
use gonio::sampling::Pcg32;
use std::time::Instant;

fn parse_flat_json(s: &str) -> Dict {
    let mut d = Dict::new();
    let body = s.trim().trim_start_matches('{').trim_end_matches('}');
    for kv in body.split(',').filter(|x| !x.trim().is_empty()) {
        let (k, v) = kv.split_once(':').expect("key: value");
        let k = k.trim().trim_matches('"');
        let v = v.trim();
        let val = if v.starts_with('"') { Value::Str(v.trim_matches('"').into()) } else { Value::Float(v.parse().expect("number")) };
        d.set(k, val);
    }
    d
}

/// CPU seconds (user + system) this process has used so far, if /proc says.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces) in parentheses: utime and stime are the 12th and 13th.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split(' ').collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // clock ticks of 1/100 s (USER_HZ)
}

fn main() {
    let arg = std::env::args().nth(1).unwrap_or_else(|| r#"{"type":"diffuse"}"#.into());
    let b = gonio::load(&parse_flat_json(&arg)).expect("load").bsdf;
    let ctx = Context::default();
    let mut rng = Pcg32::new(1, 1);
    let only = std::env::args().nth(2);
    let seconds: f64 = std::env::args().nth(3).map_or(1.0, |s| s.parse().expect("seconds"));
    let cols = std::env::args().nth(4).as_deref() == Some("cols");
    for n in [1usize << 10, 1 << 16, 1 << 20] {
        let dir = |rng: &mut Pcg32| gonio::sampling::square_to_cosine_hemisphere(rng.next_vec2()).to_array();
        let wi: Vec<[f32; 3]> = (0..n).map(|_| dir(&mut rng)).collect();
        let wo: Vec<[f32; 3]> = (0..n).map(|_| dir(&mut rng)).collect();
        let u: Vec<[f32; 3]> = (0..n).map(|_| rng.next_vec3().to_array()).collect();
        let mut f = vec![[0f32; 3]; n];
        let (mut a, mut g, mut p, mut l, mut e) = (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![0f32; n], vec![0u32; n], vec![0f32; n]);
        let reps = (1 << 24) / n;
        if let Some(op) = only.as_deref() {
            if n != 1 << 20 {
                continue;
            }
            let split = |v: &[[f32; 3]]| -> [Vec<f32>; 3] { std::array::from_fn(|k| v.iter().map(|r| r[k]).collect()) };
            let (ci, co, cu) = (split(&wi), split(&wo), split(&u));
            let (mut cf, mut ca, mut cg) = (split(&f), split(&a), split(&g));
            let t = Instant::now();
            let cpu0 = cpu_seconds();
            let mut calls = 0;
            while t.elapsed().as_secs_f64() < seconds {
                use gonio::batch::{Vecs, VecsMut};
                fn vs(c: &[Vec<f32>; 3]) -> Vecs<'_> {
                    Vecs::cols(&c[0], &c[1], &c[2])
                }
                fn vm(c: &mut [Vec<f32>; 3]) -> VecsMut<'_> {
                    let [x, y, z] = c;
                    VecsMut::cols(x, y, z)
                }
                match (op, cols) {
                    ("eval", false) => gonio::batch::eval(&*b, &ctx, &wi, &wo, &mut f),
                    ("eval", true) => gonio::batch::eval_vecs(&*b, &ctx, vs(&ci), vs(&co), vm(&mut cf)),
                    (_, false) => gonio::batch::sample(&*b, &ctx, &wo, &u, gonio::batch::SampleOut { wi: (&mut a).into(), weight: (&mut g).into(), pdf: &mut p, lobe: &mut l, eta: &mut e }),
                    (_, true) => gonio::batch::sample_vecs(&*b, &ctx, vs(&co), vs(&cu), gonio::batch::SampleOut { wi: vm(&mut ca), weight: vm(&mut cg), pdf: &mut p, lobe: &mut l, eta: &mut e }),
                }
                calls += 1;
            }
            let pairs = (calls * n) as f64 / 1e6;
            let wall = t.elapsed().as_secs_f64();
            let per_cpu = match (cpu0, cpu_seconds()) {
                (Some(a), Some(b)) if b > a => format!(", {:.1} Mpairs per CPU second", pairs / (b - a)),
                _ => String::new(),
            };
            println!("{op}: {:.1} Mpairs/s{per_cpu} [{}], {} pairs", pairs / wall, gonio::simd::variant(), calls * n);
            return;
        }
        let t = Instant::now();
        for _ in 0..reps {
            gonio::batch::eval(&*b, &ctx, &wi, &wo, &mut f);
        }
        let te = t.elapsed().as_secs_f64() / reps as f64;
        let t = Instant::now();
        for _ in 0..reps {
            gonio::batch::sample(&*b, &ctx, &wo, &u, gonio::batch::SampleOut { wi: (&mut a).into(), weight: (&mut g).into(), pdf: &mut p, lobe: &mut l, eta: &mut e });
        }
        let ts = t.elapsed().as_secs_f64() / reps as f64;
        let t = Instant::now();
        let mut acc = 0.0f32;
        for _ in 0..reps {
            for i in 0..n {
                acc += b.eval(&ctx, gonio::Vec3::from_array(wi[i]), gonio::Vec3::from_array(wo[i])).x;
            }
        }
        let tscalar = t.elapsed().as_secs_f64() / reps as f64;
        let t = Instant::now();
        for _ in 0..reps {
            for i in 0..n {
                if let Some(s) = b.sample(&ctx, gonio::Vec3::from_array(wo[i]), gonio::Vec3::from_array(u[i])) {
                    acc += s.pdf;
                }
            }
        }
        let tscalar_s = t.elapsed().as_secs_f64() / reps as f64;
        println!(
            "n = 2^{:<2}  eval {:7.1} Mpairs/s   sample {:7.1} Msamples/s   scalar loops (1 thread): eval {:7.1} sample {:7.1}  [{}] {:.0}",
            n.trailing_zeros(),
            n as f64 / te / 1e6,
            n as f64 / ts / 1e6,
            n as f64 / tscalar / 1e6,
            n as f64 / tscalar_s / 1e6,
            gonio::simd::variant(),
            acc.min(1e9)
        );
    }
}
