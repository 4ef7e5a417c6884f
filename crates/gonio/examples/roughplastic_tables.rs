//! The precomputed grid behind roughplastic's `tables = "interpolated"`.
//!
//! `write`: computes the grid by the quadrature (both distributions) into
//! crates/gonio/src/bsdf/roughplastic_tables.bin (a few CPU-minutes).
//! `error N`: the interpolation error against the quadrature at N random
//! (α, η) inside the grid per distribution (log-uniform α, uniform 1/η²),
//! as the worst relative error of T (floor 1e-2) and of 1/(1 − F_int), the
//! factor the diffuse lobe scales with; and where it peaks.
use gonio::bsdf::roughplastic::{exact_tables, grid_data, interpolated_tables, GRID_ALPHA, GRID_ETA, TABLE_RES};
use gonio::microfacet::Distribution;
use gonio::sampling::Pcg32;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("write") => {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/bsdf/roughplastic_tables.bin");
            let mut bytes = Vec::new();
            for d in [Distribution::Beckmann, Distribution::Ggx] {
                let t = std::time::Instant::now();
                bytes.extend(grid_data(d).iter().flat_map(|v| v.to_le_bytes()));
                eprintln!("{d:?}: {:.1} s", t.elapsed().as_secs_f64());
            }
            let tmp = format!("{path}.tmp");
            std::fs::write(&tmp, &bytes).and_then(|_| std::fs::rename(&tmp, path)).expect("writing the grid");
            eprintln!("wrote {path} ({} bytes)", bytes.len());
        }
        Some("error") => {
            let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(40);
            let (a0, a1, _) = GRID_ALPHA;
            let (e0, e1, _) = GRID_ETA;
            let mut rng = Pcg32::new(7, 0);
            for d in [Distribution::Beckmann, Distribution::Ggx] {
                let (mut wt, mut wf) = ((0.0f64, 0.0, 0.0, 0), (0.0f64, 0.0, 0.0));
                let mut bands = [0.0f64; 4];
                for _ in 0..n {
                    let a = (a0.ln() + (a1 / a0).ln() * rng.next_f32()).exp();
                    let y = 1.0 / (e0 * e0) + (1.0 / (e1 * e1) - 1.0 / (e0 * e0)) * rng.next_f32();
                    let e = 1.0 / y.sqrt();
                    let ex = exact_tables(d, &[a], &[e]);
                    let (t, f) = interpolated_tables(d, a, e).expect("inside the grid");
                    for k in 0..TABLE_RES {
                        let r = (t[k] as f64 - ex[k] as f64).abs() / (ex[k] as f64).abs().max(1e-2);
                        if r > wt.0 {
                            wt = (r, a, e, k);
                        }
                    }
                    let r = ((1.0 - ex[TABLE_RES] as f64) / (1.0 - f as f64) - 1.0).abs();
                    if r > wf.0 {
                        wf = (r, a, e);
                    }
                    let band = [0.01, 0.1, 0.5].iter().filter(|&&b| a >= b).count();
                    bands[band] = bands[band].max(r);
                }
                println!(
                    "{d:?}, {n} points: T worst {:.2e} (α {:.4}, η {:.3}, row {}); 1/(1 − F_int) worst {:.2e} (α {:.4}, η {:.3}); by α < 0.01 / < 0.1 / < 0.5 / ≥ 0.5: {:.1e} / {:.1e} / {:.1e} / {:.1e}",
                    wt.0, wt.1, wt.2, wt.3, wf.0, wf.1, wf.2, bands[0], bands[1], bands[2], bands[3]
                );
            }
        }
        _ => eprintln!("usage: roughplastic_tables write | error [N]"),
    }
}
