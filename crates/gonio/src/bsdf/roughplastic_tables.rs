//! roughplastic's rough-interface tables, continuous in (α, η).
//!
//! A roughplastic needs its interface's directional transmittance T(cos θ)
//! from outside (64 entries in cos θ) and its cosine-weighted hemispherical
//! reflectance F_int from inside ([`super::roughplastic::rough_tables`]: the
//! Gauss-Legendre quadratures of Mitsuba 3, 0.3–0.6 s for one (α, η)). Both
//! are smooth in the roughness and the IOR, so they are tabulated once, on a
//! grid uniform in ln α and in ln(η − 1) (finer toward η = 1, where the
//! Fresnel term changes fastest) for each distribution, and interpolated by
//! cubic Lagrange polynomials through 4 × 4 nodes: continuous in (α, η) and
//! exact for cubics; the derivative ([`Lookup`] is generic over `Real`)
//! jumps by O(h³) at the nodes, which a fit does not feel (Catmull-Rom
//! splines, C¹, missed roughplastic's 2e-4 Mitsuba agreement). The grid nodes are the exact
//! quadratures (the same sums in the same order); the file
//! `data/roughplastic_tables.bin` is made by
//! `cargo run --release -p gonio --example roughplastic_tables` (≈ 30 CPU-s),
//! and its error against the exact quadrature between nodes is measured by
//! the tests (`interpolation_matches_the_quadrature`). Outside the grid
//! (α < 0.01 or > 2, η < 1.05 or > 3) roughplastic computes the
//! quadrature itself.

use crate::microfacet::{quadrature_etas, Distribution, Microfacet};
use crate::geometry::Vec3;
use crate::real::Real;

/// Entries of T(cos θ), on a uniform grid of cos θ in [0, 1] (Mitsuba's MI_ROUGH_TRANSMITTANCE_RES).
pub const RES: usize = 64;
/// Values per grid node: T at the RES cos θ, then F_int.
pub const NODE: usize = RES + 1;
/// Grid in ln α: nodes LN_ALPHA0 + i·LN_ALPHA_STEP, i < N_ALPHA; interpolated on [node 1, node N − 2] ⊇ [1e-3, 2].
pub const N_ALPHA: usize = 33;
pub const LN_ALPHA0: f32 = -7.17;
pub const LN_ALPHA_STEP: f32 = 0.26;
/// Below this α the grazing entries change too fast in ln α for the grid (3e-2 relative at α = 0.0025):
/// smaller α are integrated.
pub const ALPHA_MIN: f32 = 0.01;
/// Grid in ln(η − 1): nodes LN_ETA0 + j·LN_ETA_STEP, j < N_ETA; interpolated on [node 1, node N − 2] ⊇ [1.05, 3].
pub const N_ETA: usize = 22;
pub const LN_ETA0: f32 = -3.2;
pub const LN_ETA_STEP: f32 = 0.2;
/// The two distributions, in the file's order.
pub const DISTRIBUTIONS: [Distribution; 2] = [Distribution::Beckmann, Distribution::Ggx];

const HEADER: usize = 16;
const MAGIC: &[u8; 4] = b"GRP1";
static DATA: &[u8] = include_bytes!("../../data/roughplastic_tables.bin");

// The file must match the grid above (regenerate it when the grid changes).
const _: () = assert!(DATA.len() == HEADER + 4 * DISTRIBUTIONS.len() * N_ALPHA * N_ETA * NODE, "roughplastic_tables.bin: wrong size");
const _: () = assert!(DATA[0] == MAGIC[0] && DATA[1] == MAGIC[1] && DATA[2] == MAGIC[2] && DATA[3] == MAGIC[3]);
const _: () = assert!(DATA[4] as usize == N_ALPHA && DATA[8] as usize == N_ETA && DATA[12] as usize == RES);

pub fn node_alpha(i: usize) -> f32 {
    (LN_ALPHA0 + i as f32 * LN_ALPHA_STEP).exp()
}

pub fn node_eta(j: usize) -> f32 {
    1.0 + (LN_ETA0 + j as f32 * LN_ETA_STEP).exp()
}

/// The exact tables at α for every η node: N_ETA × NODE values.
pub fn column(dist: Distribution, alpha: f32) -> Vec<f32> {
    use rayon::prelude::*;
    // (as rough_tables: the quadratures assume the separable Smith G1)
    let mf = Microfacet::isotropic(dist, alpha, true);
    let etas: Vec<f32> = (0..N_ETA).map(node_eta).collect();
    let inv: Vec<f32> = etas.iter().map(|&x| 1.0 / x).collect();
    let rows: Vec<Vec<f32>> = (0..RES)
        .into_par_iter()
        .map(|i| {
            let mu = (i as f32 / (RES - 1) as f32).max(1e-6);
            let w = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let (mut t, mut r) = (vec![0.0; N_ETA], vec![0.0; N_ETA]);
            quadrature_etas(&mf, w, &etas, true, &mut t);
            quadrature_etas(&mf, w, &inv, false, &mut r);
            t.into_iter().chain(r.into_iter().map(|x| x * w.z)).collect()
        })
        .collect();
    let mut out = vec![0.0; N_ETA * NODE];
    for j in 0..N_ETA {
        let mut internal = 0.0f32;
        for (i, row) in rows.iter().enumerate() {
            out[j * NODE + i] = row[j];
            internal += row[N_ETA + j];
        }
        out[j * NODE + RES] = internal / RES as f32 * 2.0;
    }
    out
}

/// The file's bytes for the whole grid (the generator's output).
pub fn file_bytes() -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    for n in [N_ALPHA, N_ETA, RES] {
        out.extend_from_slice(&(n as u32).to_le_bytes());
    }
    for d in DISTRIBUTIONS {
        for i in 0..N_ALPHA {
            for v in column(d, node_alpha(i)) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    out
}

fn stored(d: usize, i: usize, j: usize, k: usize) -> f32 {
    let o = HEADER + 4 * (((d * N_ALPHA + i) * N_ETA + j) * NODE + k);
    f32::from_le_bytes([DATA[o], DATA[o + 1], DATA[o + 2], DATA[o + 3]])
}

/// Cubic Lagrange weights of the nodes i0 .. i0 + 3 at x (in units of the grid), or None outside [1, n − 2].
fn lagrange<R: Real>(x: R, n: usize) -> Option<(usize, [R; 4])> {
    let xv = x.value();
    if !(xv >= 1.0 && xv <= (n - 2) as f32) {
        return None;
    }
    let i = (xv as usize).min(n - 3);
    let t = x - R::c(i as f32);
    let (tp, tm, tm2) = (t + 1.0, t - 1.0, t - 2.0);
    let w = [-(t * tm * tm2) * (1.0 / 6.0), tp * tm * tm2 * 0.5, -(tp * t * tm2) * 0.5, tp * t * tm * (1.0 / 6.0)];
    Some((i - 1, w))
}

/// The interpolation weights of one (α, η): its entries are smooth functions of both.
pub struct Lookup<R> {
    d: usize,
    i0: usize,
    wa: [R; 4],
    j0: usize,
    we: [R; 4],
}

impl<R: Real> Lookup<R> {
    /// None outside the grid (or for a distribution it has no table of).
    pub fn new(dist: Distribution, alpha: R, eta: R) -> Option<Lookup<R>> {
        let d = DISTRIBUTIONS.iter().position(|&x| x == dist)?;
        if !(alpha.value() > 0.0) {
            return None;
        }
        if !(alpha.value() >= ALPHA_MIN) {
            return None;
        }
        let (i0, wa) = lagrange((alpha.ln() - R::c(LN_ALPHA0)) * (1.0 / LN_ALPHA_STEP), N_ALPHA)?;
        if !(eta.value() > 1.0) {
            return None;
        }
        let (j0, we) = lagrange(((eta - R::c(1.0)).ln() - R::c(LN_ETA0)) * (1.0 / LN_ETA_STEP), N_ETA)?;
        Some(Lookup { d, i0, wa, j0, we })
    }

    /// Entry k: T at cos θ = k/(RES − 1) for k < RES, F_int for k = RES.
    pub fn entry(&self, k: usize) -> R {
        let mut acc = R::c(0.0);
        for (a, &wa) in self.wa.iter().enumerate() {
            let mut row = R::c(0.0);
            for (e, &we) in self.we.iter().enumerate() {
                row = row + we * stored(self.d, self.i0 + a, self.j0 + e, k);
            }
            acc = acc + wa * row;
        }
        acc
    }

    /// T(cos θ), linear between the entries (as roughplastic's own table).
    pub fn transmittance(&self, cos_theta: f32) -> R {
        let x = cos_theta * (RES - 1) as f32;
        let i = (x as usize).min(RES - 2);
        let (v0, v1) = (self.entry(i), self.entry(i + 1));
        v0 + (v1 - v0) * (x - i as f32)
    }
}

/// (T table, F_int) at (α, η) from the grid, or None outside it.
pub fn tables(dist: Distribution, alpha: f32, eta: f32) -> Option<(Vec<f32>, f32)> {
    let l = Lookup::new(dist, alpha, eta)?;
    Some(((0..RES).map(|k| l.entry(k)).collect(), l.entry(RES)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::roughplastic::rough_tables;

    #[test]
    fn grid_covers_the_fitting_range() {
        for a in [0.01f32, 0.3, 2.0] {
            for e in [1.05f32, 1.5, 3.0] {
                assert!(tables(Distribution::Ggx, a, e).is_some(), "α {a}, η {e}");
            }
        }
        assert!(tables(Distribution::Ggx, 5e-3, 1.5).is_none());
        assert!(tables(Distribution::Beckmann, 0.1, 1.01).is_none());
        assert!(tables(Distribution::Beckmann, 0.1, 0.8).is_none());
    }

    #[test]
    fn interpolation_matches_the_quadrature() {
        // Midway between nodes in both ln α and ln(η − 1) (the spline's worst place), each distribution,
        // low to high roughness; the bound is what roughplastic's Mitsuba comparison (2e-4 relative) leaves.
        let mut worst = 0.0f32;
        for (d, i, j) in [(0, 10, 17), (1, 12, 6), (0, 21, 11), (1, 28, 3), (1, 18, 9)] {
            let (alpha, eta) = ((LN_ALPHA0 + (i as f32 + 0.5) * LN_ALPHA_STEP).exp(), 1.0 + (LN_ETA0 + (j as f32 + 0.5) * LN_ETA_STEP).exp());
            let mf = Microfacet::isotropic(DISTRIBUTIONS[d], alpha, true);
            let (t, f) = rough_tables(&mf, eta);
            let (ti, fi) = tables(DISTRIBUTIONS[d], alpha, eta).unwrap();
            let mut e = 0.0f32;
            for k in 1..RES {
                e = e.max((ti[k] - t[k]).abs() / t[k].max(1e-3));
            }
            e = e.max((fi - f).abs() / (1.0 - f));
            eprintln!("{:?} α {alpha:.4} η {eta:.3}: largest relative error of T and 1 − F_int {e:.2e}", DISTRIBUTIONS[d]);
            worst = worst.max(e);
        }
        assert!(worst < 2e-4, "{worst}");
    }

    #[test]
    fn nodes_are_the_quadrature() {
        // A stored node against rough_tables at the same (α, η): the same sums.
        for (d, i, j) in [(0, 9, 7), (1, 20, 12)] {
            let mf = Microfacet::isotropic(DISTRIBUTIONS[d], node_alpha(i), true);
            let (t, f) = rough_tables(&mf, node_eta(j));
            for k in 0..RES {
                assert_eq!(stored(d, i, j, k), t[k], "node ({d}, {i}, {j}) entry {k}");
            }
            assert_eq!(stored(d, i, j, RES), f);
        }
    }
}
