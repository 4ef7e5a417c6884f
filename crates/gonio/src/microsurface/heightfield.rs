//! Periodic height fields on an n × n grid (vertex heights, spacing 1),
//! each cell split into two triangles along its (0,0)–(1,1) diagonal.
//!
//! Kinds:
//! Cells alternate their diagonal in a checkerboard (see
//! [`HeightField::main_diagonal`]), so n must be even.
//!
//! - `gaussian`: white Gaussian noise filtered by a periodic Gaussian kernel
//!   of standard deviation `corr` cells: a Gaussian random field. A facet's
//!   slopes are linear combinations of heights, hence jointly Gaussian with
//!   zero mean: Beckmann-distributed normals (D(m) = P22(slope)/cos⁴θm with
//!   P22 Gaussian). Heights are rescaled so that the facet-averaged
//!   E[tan²θm] = E[sx² + sy²] equals α² exactly (Beckmann: each slope
//!   component has variance α²/2). On one triangle the two slopes are
//!   finite differences at shifted places and correlate by about
//!   ±1/(4 corr²), the sign set by the diagonal: the checkerboard cancels
//!   it on average; [`SlopeStats`] measures what is left. A realization
//!   has about n²/(8π corr²) independent slope samples: the tests use
//!   n = 2048, corr = 1.5 for ~10⁵.
//! - `ggx`: the same Gaussian field, its facet slopes then remapped to
//!   GGX's distribution (see [`super::remap`] and [`HeightField::ggx`]).
//! - `woven`: a plain weave of `threads` × `threads` round threads, over and
//!   under (meso scale, for BTFs).
//! - `bumps`: a square lattice of spherical-cap bumps (an embossed pattern).
//! - `flat`: zero everywhere (a BTF of it is its base BRDF).

use crate::error::{Error, Result};
use crate::sampling::Pcg32;

/// Largest grid side [`HeightField::ggx`] builds (about 1.7 GB of scratch at 4096²).
pub const GGX_MAX_N: usize = 4096;

#[derive(Clone, Debug)]
pub struct HeightField {
    pub n: usize,
    /// Heights at vertices, index j · n + i (i along x, j along y).
    pub h: Vec<f32>,
    pub hmin: f32,
    pub hmax: f32,
    /// Largest vertex height of each cell (for skipping cells in the tracer).
    pub cell_max: Vec<f32>,
}

/// Slope statistics over all facets (each triangle weighs its projected area, ½).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlopeStats {
    pub var_x: f64,
    pub var_y: f64,
    /// Correlation coefficient of the two slopes of a facet.
    pub corr_xy: f64,
    /// Excess kurtosis of each slope component (0 for a Gaussian).
    pub kurtosis_x: f64,
    pub kurtosis_y: f64,
    /// E[tan² θm] = E[sx² + sy²] (α² for Beckmann).
    pub mean_tan2: f64,
    /// Equivalent Beckmann roughness √E[tan²θm].
    pub alpha: f64,
    /// Median of tan θm = |∇h| (α for GGX, α √ln 2 for Beckmann).
    pub median_tan: f64,
}

fn check_random(n: usize, alpha: f64, corr: f64) -> Result<()> {
    if n < 2 || !n.is_multiple_of(2) {
        return Err(Error::value("heightfield", "n", format!("must be even and ≥ 2, got {n}")));
    }
    if !(alpha > 0.0 && alpha <= 2.0) {
        return Err(Error::value("heightfield", "alpha", format!("must lie in (0, 2], got {alpha}")));
    }
    if !(corr >= 1.0 && corr * 6.0 <= n as f64) {
        return Err(Error::value("heightfield", "corr", format!("must lie in [1, n/6] = [1, {}] cells, got {corr}", n / 6)));
    }
    Ok(())
}

/// White Gaussian noise blurred by a periodic Gaussian kernel of standard
/// deviation `corr` cells, mean removed: a Gaussian random field.
fn gaussian_noise(n: usize, corr: f64, seed: u64) -> Vec<f64> {
    let mut rng = Pcg32::new(seed, 0x6a09e667);
    // Box-Muller white noise.
    let mut w = vec![0f64; n * n];
    for k in (0..n * n).step_by(2) {
        let (u1, u2) = (1.0 - rng.next_f64(), rng.next_f64());
        let r = (-2.0 * u1.ln()).sqrt();
        w[k] = r * (2.0 * std::f64::consts::PI * u2).cos();
        if k + 1 < n * n {
            w[k + 1] = r * (2.0 * std::f64::consts::PI * u2).sin();
        }
    }
    // Separable periodic Gaussian blur.
    let rad = (4.0 * corr).ceil() as i64;
    let ker: Vec<f64> = (-rad..=rad).map(|k| (-(k * k) as f64 / (2.0 * corr * corr)).exp()).collect();
    let ni = n as i64;
    let mut tmp = vec![0f64; n * n];
    for j in 0..n {
        for i in 0..n {
            let mut s = 0.0;
            for (t, kv) in ker.iter().enumerate() {
                let ii = (i as i64 + t as i64 - rad).rem_euclid(ni) as usize;
                s += kv * w[j * n + ii];
            }
            tmp[j * n + i] = s;
        }
    }
    for j in 0..n {
        for i in 0..n {
            let mut s = 0.0;
            for (t, kv) in ker.iter().enumerate() {
                let jj = (j as i64 + t as i64 - rad).rem_euclid(ni) as usize;
                s += kv * tmp[jj * n + i];
            }
            w[j * n + i] = s;
        }
    }
    let mean = w.iter().sum::<f64>() / (n * n) as f64;
    w.iter_mut().for_each(|x| *x -= mean);
    w
}

impl HeightField {
    pub fn from_heights(n: usize, h: Vec<f32>) -> Result<HeightField> {
        if n < 2 || !n.is_multiple_of(2) || h.len() != n * n {
            return Err(Error::value("heightfield", "heights", format!("need an n × n array with n even and ≥ 2, got {} values for n = {n}", h.len())));
        }
        if let Some(x) = h.iter().find(|x| !x.is_finite()) {
            return Err(Error::value("heightfield", "heights", format!("every height must be finite, got {x}")));
        }
        let mut hf = HeightField { n, h, hmin: 0.0, hmax: 0.0, cell_max: vec![] };
        hf.update_bounds();
        Ok(hf)
    }

    fn update_bounds(&mut self) {
        let n = self.n;
        self.hmin = self.h.iter().copied().fold(f32::INFINITY, f32::min);
        self.hmax = self.h.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        self.cell_max = (0..n * n)
            .map(|c| {
                let (i, j) = (c % n, c / n);
                self.at(i, j).max(self.at(i + 1, j)).max(self.at(i, j + 1)).max(self.at(i + 1, j + 1))
            })
            .collect();
    }

    /// Height at vertex (i, j), wrapping around.
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> f32 {
        self.h[(j % self.n) * self.n + (i % self.n)]
    }

    pub fn flat(n: usize) -> HeightField {
        HeightField::from_heights(n, vec![0.0; n * n]).expect("valid")
    }

    /// Beckmann microsurface of roughness `alpha`, correlation length `corr` cells.
    pub fn gaussian(n: usize, alpha: f64, corr: f64, seed: u64) -> Result<HeightField> {
        check_random(n, alpha, corr)?;
        let w = gaussian_noise(n, corr, seed);
        let mut hf = HeightField::from_heights(n, w.iter().map(|&x| x as f32).collect())?;
        let st = hf.slope_stats();
        hf.scale_heights(alpha / st.mean_tan2.sqrt());
        Ok(hf)
    }

    /// GGX microsurface of roughness `alpha`: the Gaussian field of
    /// correlation `corr` cells, its facet-slope magnitudes then driven to
    /// GGX's, P(tan θm ≤ t) = t²/(α² + t²), by [`super::remap`]
    /// (6 rounds of 10 conjugate-gradient steps); heights finally scaled so
    /// that the median tan θm is α exactly (GGX's median; its E[tan²θm] is
    /// infinite, so the Beckmann normalization does not apply).
    pub fn ggx(n: usize, alpha: f64, corr: f64, seed: u64) -> Result<HeightField> {
        check_random(n, alpha, corr)?;
        if n > GGX_MAX_N {
            return Err(Error::value("heightfield", "n", format!("must be ≤ {GGX_MAX_N} for 'ggx' (the construction needs ~100 bytes per vertex), got {n}")));
        }
        let w = gaussian_noise(n, corr, seed);
        let quantile = move |u: f64| alpha * (u / (1.0 - u)).sqrt();
        let h = super::remap::impose_slope_magnitudes(w, n, &quantile, 6, 10);
        let mut hf = HeightField::from_heights(n, h.iter().map(|&x| x as f32).collect())?;
        let med = hf.slope_stats().median_tan;
        hf.scale_heights(alpha / med);
        Ok(hf)
    }

    fn scale_heights(&mut self, s: f64) {
        for x in self.h.iter_mut() {
            *x = (*x as f64 * s) as f32;
        }
        self.update_bounds();
    }

    /// A plain weave: `threads` threads each way, height amplitude
    /// `amplitude` (fraction of the tile width).
    pub fn woven(n: usize, threads: usize, amplitude: f64) -> Result<HeightField> {
        if threads == 0 || threads * 4 > n {
            return Err(Error::value("heightfield", "threads", format!("must lie in [1, n/4] = [1, {}], got {threads}", n / 4)));
        }
        let k = threads as f64;
        let scale = amplitude * n as f64;
        let h = (0..n * n)
            .map(|c| {
                let (x, y) = ((c % n) as f64 / n as f64, (c / n) as f64 / n as f64);
                let thread = |a: f64, b: f64| {
                    // Round cross-section across the thread, undulating along it,
                    // alternating over/under with the thread index.
                    let ia = (a * k).floor();
                    let fa = a * k - ia;
                    let across = (1.0 - (2.0 * fa - 1.0).powi(2)).max(0.0).sqrt();
                    let sign = if (ia as i64) % 2 == 0 { 1.0 } else { -1.0 };
                    0.5 * across + 0.25 * sign * (std::f64::consts::PI * b * k).cos()
                };
                let warp = thread(x, y);
                let weft = thread(y, x + 1.0 / k);
                (scale * warp.max(weft)) as f32
            })
            .collect();
        HeightField::from_heights(n, h)
    }

    /// A `count` × `count` lattice of spherical-cap bumps of relative
    /// radius `radius` (of a lattice cell) and height `amplitude` (fraction of the tile width).
    pub fn bumps(n: usize, count: usize, radius: f64, amplitude: f64) -> Result<HeightField> {
        if count == 0 || count * 4 > n {
            return Err(Error::value("heightfield", "count", format!("must lie in [1, n/4] = [1, {}], got {count}", n / 4)));
        }
        if !(radius > 0.0 && radius <= 0.5) {
            return Err(Error::value("heightfield", "radius", format!("must lie in (0, 0.5], got {radius}")));
        }
        let k = count as f64;
        let scale = amplitude * n as f64;
        let h = (0..n * n)
            .map(|c| {
                let (x, y) = ((c % n) as f64 / n as f64 * k, (c / n) as f64 / n as f64 * k);
                let (dx, dy) = (x.fract() - 0.5, y.fract() - 0.5);
                let r2 = (dx * dx + dy * dy) / (radius * radius);
                (scale * (1.0 - r2).max(0.0).sqrt()) as f32
            })
            .collect();
        HeightField::from_heights(n, h)
    }

    /// Whether cell (i, j) is split along its (0,0)–(1,1) diagonal; the
    /// other cells (a checkerboard) use (1,0)–(0,1). Alternating cancels the
    /// slope correlation that one fixed diagonal gives (±1/(4 corr²)).
    #[inline]
    pub fn main_diagonal(i: usize, j: usize) -> bool {
        (i + j).is_multiple_of(2)
    }

    /// Corner offsets of triangle `k` of cell (i, j).
    #[inline]
    pub fn triangle(i: usize, j: usize, k: usize) -> [(usize, usize); 3] {
        match (Self::main_diagonal(i, j), k) {
            (true, 0) => [(0, 0), (1, 0), (1, 1)],
            (true, _) => [(0, 0), (1, 1), (0, 1)],
            (false, 0) => [(0, 0), (1, 0), (0, 1)],
            (false, _) => [(1, 0), (1, 1), (0, 1)],
        }
    }

    /// Slopes (∂h/∂x, ∂h/∂y) of triangle `k` of cell (i, j).
    #[inline]
    pub fn slopes(&self, i: usize, j: usize, k: usize) -> (f32, f32) {
        let (h00, h10, h01, h11) = (self.at(i, j), self.at(i + 1, j), self.at(i, j + 1), self.at(i + 1, j + 1));
        match (Self::main_diagonal(i, j), k) {
            (true, 0) => (h10 - h00, h11 - h10),
            (true, _) => (h11 - h01, h01 - h00),
            (false, 0) => (h10 - h00, h01 - h00),
            (false, _) => (h11 - h01, h11 - h10),
        }
    }

    pub fn slope_stats(&self) -> SlopeStats {
        let n = self.n;
        let (mut sx2, mut sy2, mut sxy, mut sx4, mut sy4) = (0f64, 0f64, 0f64, 0f64, 0f64);
        let (mut mx, mut my) = (0f64, 0f64);
        let m = (2 * n * n) as f64;
        let mut mags = Vec::with_capacity(2 * n * n);
        for j in 0..n {
            for i in 0..n {
                for k in 0..2 {
                    let (a, b) = self.slopes(i, j, k);
                    let (a, b) = (a as f64, b as f64);
                    mags.push(a.hypot(b));
                    mx += a;
                    my += b;
                    sx2 += a * a;
                    sy2 += b * b;
                    sxy += a * b;
                    sx4 += a.powi(4);
                    sy4 += b.powi(4);
                }
            }
        }
        let (vx, vy) = (sx2 / m - (mx / m).powi(2), sy2 / m - (my / m).powi(2));
        let safe = |v: f64| if v > 0.0 { v } else { f64::NAN };
        SlopeStats {
            var_x: vx,
            var_y: vy,
            corr_xy: (sxy / m) / (safe(vx) * safe(vy)).sqrt(),
            kurtosis_x: (sx4 / m) / safe(vx * vx) - 3.0,
            kurtosis_y: (sy4 / m) / safe(vy * vy) - 3.0,
            mean_tan2: (sx2 + sy2) / m,
            alpha: ((sx2 + sy2) / m).sqrt(),
            median_tan: median(&mut mags),
        }
    }

    /// Facet slopes (∂h/∂x, ∂h/∂y) of a sparse, nearly independent subset:
    /// one triangle every `stride` cells each way, cycling through the four
    /// kinds (two diagonals × two triangles), whose slopes correlate
    /// differently; a test of the slope distribution needs them equally.
    pub fn slope_sample(&self, stride: usize) -> Vec<(f32, f32)> {
        let stride = stride.max(2);
        let half = (stride / 2) | 1; // odd: flips the diagonal
        let mut out = vec![];
        for (oi, oj, k) in [(0, 0, 0), (half, 0, 0), (0, half, 1), (half, half, 1)] {
            for j in (oj..self.n).step_by(stride) {
                for i in (oi..self.n).step_by(stride) {
                    out.push(self.slopes(i, j, k));
                }
            }
        }
        out
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = v.len() / 2;
    let (_, hi, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    let hi = *hi;
    if v.len() % 2 == 1 {
        return hi;
    }
    let lo = v[..k].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_field_has_beckmann_slopes() {
        let hf = HeightField::gaussian(256, 0.4, 5.0, 7).unwrap();
        let s = hf.slope_stats();
        assert!((s.alpha - 0.4).abs() < 1e-4, "{s:?}");
        // Each component: variance α²/2, Gaussian (excess kurtosis ≈ 0), nearly uncorrelated.
        assert!((s.var_x / (0.08) - 1.0).abs() < 0.1 && (s.var_y / 0.08 - 1.0).abs() < 0.1, "{s:?}");
        assert!(s.kurtosis_x.abs() < 0.15 && s.kurtosis_y.abs() < 0.15, "{s:?}");
        assert!(s.corr_xy.abs() < 0.05, "{s:?}");
    }

    #[test]
    fn bad_parameters_are_named() {
        assert!(HeightField::gaussian(64, 0.0, 3.0, 1).unwrap_err().to_string().contains("alpha"));
        assert!(HeightField::gaussian(64, 0.5, 30.0, 1).unwrap_err().to_string().contains("corr"));
        assert!(HeightField::from_heights(3, vec![0.0; 8]).is_err());
        assert!(HeightField::ggx(63, 0.5, 3.0, 1).unwrap_err().to_string().contains("even"));
        assert!(HeightField::ggx(8192, 0.5, 3.0, 1).unwrap_err().to_string().contains("4096"));
    }
}
