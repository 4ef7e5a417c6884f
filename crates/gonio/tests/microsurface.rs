//! The virtual gonio-reflectometer against the analytic microfacet BRDF.

use gonio::microsurface::analytic::{self, Distribution};
use gonio::microsurface::grid::{square_to_dir, Grid};
use gonio::microsurface::simulate::{simulate, Facet, Settings};
use gonio::microsurface::HeightField;
use gonio::Vec3;

/// Expected fraction of rays per bin: ∫_bin f cos dω = π ∫_cell f du dv (midpoint rule).
fn expected(grid: Grid, wi: Vec3, alpha: f64, hc: bool) -> Vec<f64> {
    let n = grid.n;
    let sub = 12;
    let w = [wi.x as f64, wi.y as f64, wi.z as f64];
    (0..grid.cells())
        .map(|c| {
            let (iu, iv) = (c % n, c / n);
            let mut s = 0.0;
            for a in 0..sub {
                for b in 0..sub {
                    let u = (iu as f64 + (a as f64 + 0.5) / sub as f64) / n as f64;
                    let v = (iv as f64 + (b as f64 + 0.5) / sub as f64) / n as f64;
                    let o = square_to_dir(u, v);
                    s += analytic::brdf(Distribution::Beckmann, alpha, w, [o.x as f64, o.y as f64, o.z as f64], hc, |_| 1.0);
                }
            }
            s * std::f64::consts::PI / (sub * sub * n * n) as f64
        })
        .collect()
}

/// Single scattering of a Beckmann height field (α = 0.5, 2048², corr 1.5
/// cells) vs f = D G2 / (4 cos cos) with white mirrors. Per bin the count c
/// is binomial (σ = √(Np(1−p))); the tolerance is 4σ plus 4 % of Np, the
/// stated allowance for the height field's true masking versus Smith's
/// (measured: +2–4 % more single scattering in the grazing ring θo > 48°,
/// within noise elsewhere). The total single-scattering energy agrees to 1.5 %.
#[test]
fn single_scattering_matches_beckmann() {
    let alpha = 0.5;
    let hf = HeightField::gaussian(2048, alpha, 1.5, 11).unwrap();
    let st = hf.slope_stats();
    assert!(st.corr_xy.abs() < 0.01 && st.kurtosis_x.abs() < 0.02 && (st.var_x / 0.125 - 1.0).abs() < 0.01, "{st:?}");
    let grid = Grid::new(8);
    for theta in [0.3f32, 0.9] {
        let wi = Vec3::new(theta.sin(), 0.0, theta.cos());
        let rays = 400_000u64;
        let h = simulate(&hf, &Facet::WhiteMirror, wi, grid, Settings { rays, max_bounces: 100, seed: 5 });
        let e = expected(grid, wi, alpha, true);
        let mut inner_chi2 = 0.0;
        let mut inner_bins = 0;
        for c in 0..grid.cells() {
            let np = e[c] * rays as f64;
            if np < 100.0 {
                continue;
            }
            let sd = (np * (1.0 - e[c])).sqrt();
            let dev = (h.count_single[c] as f64 - np).abs();
            assert!(dev <= 4.0 * sd + 0.04 * np, "θi {theta}, bin {c}: count {} vs expected {np:.0} (σ {sd:.0})", h.count_single[c]);
            if grid.center(c).z > 0.6 {
                inner_chi2 += (dev / sd).powi(2);
                inner_bins += 1;
            }
        }
        // Away from grazing exit, pure noise: χ² per bin near 1.
        assert!(inner_chi2 / (inner_bins as f64) < 2.0, "θi {theta}: inner χ²/bin {}", inner_chi2 / inner_bins as f64);
        let (s, m) = h.energy();
        let es: f64 = e.iter().sum();
        assert!((s[0] - es).abs() < 0.015, "θi {theta}: single {} vs analytic {es}", s[0]);
        assert!((s[0] + m[0] - 1.0).abs() < 1e-4 && h.lost < 10, "white mirrors conserve energy: {s:?} + {m:?}, lost {}", h.lost);
    }
}
