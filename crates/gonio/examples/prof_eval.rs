use gonio::bsdf::Context;
use gonio::params::{Dict, Value};
use gonio::sampling::Pcg32;
use std::time::Instant;
fn main() {
    let mut d = Dict::new();
    d.set("type", Value::Str("roughconductor".into()));
    d.set("material", Value::Str("Au".into()));
    d.set("alpha_u", Value::Float(0.1));
    d.set("alpha_v", Value::Float(0.3));
    d.set("distribution", Value::Str(std::env::var("DIST").unwrap_or("ggx".into())));
    let b = gonio::load(&d).expect("load").bsdf;
    let ctx = Context::default();
    let mut rng = Pcg32::new(1, 1);
    let n = 1 << 20;
    let cosine = std::env::var("COS").is_ok();
    let dir = |rng: &mut Pcg32| if cosine { gonio::sampling::square_to_cosine_hemisphere(rng.next_vec2()).to_array() } else { let v = gonio::sampling::square_to_uniform_sphere(rng.next_vec2()); [v.x, v.y, v.z.abs()] };
    let wi: Vec<[f32; 3]> = (0..n).map(|_| dir(&mut rng)).collect();
    let wo: Vec<[f32; 3]> = (0..n).map(|_| dir(&mut rng)).collect();
    let u: Vec<[f32; 3]> = (0..n).map(|_| rng.next_vec3().to_array()).collect();
    let mut f = vec![[0f32; 3]; n];
    let (mut a, mut g, mut p, mut l, mut e) = (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![0f32; n], vec![0u32; n], vec![0f32; n]);
    let sample = std::env::var("SAMPLE").is_ok();
    let reps: usize = std::env::var("REPS").ok().and_then(|r| r.parse().ok()).unwrap_or(100);
    let cpu = || { let st = std::fs::read_to_string("/proc/self/stat").unwrap(); let f: Vec<&str> = st.rsplit(')').next().unwrap().split_whitespace().collect(); (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0 };
    let c0 = cpu();
    let t = Instant::now();
    for _ in 0..reps {
        if sample { gonio::batch::sample(&*b, &ctx, &wo, &u, gonio::batch::SampleOut { wi: &mut a, weight: &mut g, pdf: &mut p, lobe: &mut l, eta: &mut e }); }
        else { gonio::batch::eval(&*b, &ctx, &wi, &wo, &mut f); }
    }
    let _wall = t.elapsed().as_secs_f64() / reps as f64;
    let te = (cpu() - c0) / reps as f64;
    println!("{} {:.1} Mpairs/s {:.2} ns/pair [{}]", if sample {"sample"} else {"eval"}, n as f64 / te / 1e6, te / n as f64 * 1e9, gonio::simd::variant());
}
