//! Conditional 2D warps over linear interpolants: the sample-warping scheme
//! of the RGL material format (Dupuy & Jakob 2018, §5), as Mitsuba 3's
//! `Marginal2D<Float, D, Continuous = true>` defines it.
//!
//! A `w × h` grid of values over [0, 1]² is read as a bilinear interpolant.
//! With `D` extra parameters (e.g. the incident angles φi, θi), there is one
//! grid per parameter combination ("slice"), and every lookup blends the
//! neighbouring slices linearly. Sampling draws the row from the continuous
//! marginal (integral of each row's linear interpolant, itself linear
//! between rows) and then the column from the continuous conditional, so the
//! map from [0, 1]² to samples is smooth and invertible; `invert` is its
//! exact inverse, and the density is the normalized interpolant itself.

/// Clamp of samples away from the domain boundary (Mitsuba's Epsilon/OneMinusEpsilon for f32).
const EPS: f32 = f32::EPSILON / 2.0;
const ONE_MINUS_EPS: f32 = 1.0 - f32::EPSILON / 2.0;

mod lanes;
pub use lanes::{LaneBlend, Lanes, UNIT};

#[inline]
pub fn lerp(a: f32, b: f32, t: f32) -> f32 {
    b * t + (a - a * t)
}

/// First index in [start, end] whose predicate is false (`end` if none).
#[inline]
fn binary_search(mut start: usize, mut end: usize, pred: impl Fn(usize) -> bool) -> usize {
    while start < end {
        let mid = (start + end) >> 1;
        if pred(mid) {
            start = (mid + 1).min(end);
        } else {
            end = mid;
        }
    }
    start
}

/// Stride of the coarse copy of the conditional CDFs.
pub(crate) const COARSE: usize = 16;

/// Entries `min(COARSE·k, n) − 1`, k = 1..=⌈n/COARSE⌉, of each row of `n`
/// entries: the probes of the first steps of a search over a row (those of
/// at least `COARSE` entries), gathered into a table small enough for L1.
fn coarse_cdf(cond: &[f32], n: usize) -> Vec<f32> {
    let k = n.div_ceil(COARSE);
    cond.chunks_exact(n).flat_map(|row| (1..=k).map(move |j| row[(COARSE * j).min(n) - 1])).collect()
}

#[derive(Clone, Debug)]
pub struct Marginal2D {
    /// Grid resolution (width = x, height = y).
    w: usize,
    h: usize,
    patch_size: [f32; 2],
    inv_patch_size: [f32; 2],
    param_values: Vec<Vec<f32>>,
    param_strides: Vec<usize>,
    /// Number of slices. Every table stores entry i of slice s at `i · n_slices + s`
    /// (slices innermost), so the neighbouring slices a lookup blends share cache lines.
    n_slices: usize,
    data: Vec<f32>,
    marg_cdf: Vec<f32>,
    cond_cdf: Vec<f32>,
    /// Every `COARSE`-th entry of each row of `cond_cdf` (see [`coarse_cdf`]).
    coarse_cdf: Vec<f32>,
    normalized: bool,
}

/// `slices` runs of `len / slices` values, one per slice, to slices innermost.
fn slices_inner(v: &[f32], slices: usize) -> Vec<f32> {
    let size = v.len() / slices;
    let mut out = vec![0f32; v.len()];
    for (s, run) in v.chunks_exact(size.max(1)).enumerate() {
        for (i, x) in run.iter().enumerate() {
            out[i * slices + s] = *x;
        }
    }
    out
}

/// Up to three parameters: weights of the lower and upper neighbour per parameter.
type Weights = [f32; 6];

impl Marginal2D {
    /// `data` holds `slices × h × w` values, slices ordered with the first
    /// parameter slowest. `param_values[k]` are the sorted grid positions
    /// of parameter k. With `normalize`, each slice is scaled to integrate
    /// to 1; `sampling` builds the CDFs needed by `sample` / `invert`.
    pub fn new(data: &[f32], w: usize, h: usize, param_values: Vec<Vec<f32>>, normalize: bool, sampling: bool) -> Marginal2D {
        assert!(w >= 2 && h >= 2 && param_values.len() <= 2);
        let mut strides = vec![0; param_values.len()];
        let mut slices = 1usize;
        for k in (0..param_values.len()).rev() {
            let n = param_values[k].len();
            assert!(n >= 1);
            strides[k] = if n > 1 { slices } else { 0 };
            slices *= n;
        }
        let n_data = w * h;
        assert_eq!(data.len(), slices * n_data);
        let (n_marg, n_cond) = (h - 1, (w - 1) * h);
        let (scale_x, scale_y) = (0.5 / (w - 1) as f64, 0.5 / (h - 1) as f64);
        let mut out = vec![0f32; slices * n_data];
        let (mut marg, mut cond) = (vec![], vec![]);
        if sampling {
            marg = vec![0f32; slices * n_marg];
            cond = vec![0f32; slices * n_cond];
        }
        let mut row_sum = vec![0f64; h];
        for s in 0..slices {
            let d = &data[s * n_data..(s + 1) * n_data];
            let mut norm = 1f32;
            if sampling {
                let c = &mut cond[s * n_cond..(s + 1) * n_cond];
                for y in 0..h {
                    let mut acc = 0f64;
                    for x in 0..w - 1 {
                        acc += scale_x * (d[y * w + x] as f64 + d[y * w + x + 1] as f64);
                        c[y * (w - 1) + x] = acc as f32;
                    }
                    row_sum[y] = acc;
                }
                let m = &mut marg[s * n_marg..(s + 1) * n_marg];
                let mut acc = 0f64;
                for y in 0..h - 1 {
                    acc += scale_y * (row_sum[y] + row_sum[y + 1]);
                    m[y] = acc as f32;
                }
                if normalize {
                    norm = (1.0 / acc) as f32;
                }
                c.iter_mut().for_each(|v| *v *= norm);
                m.iter_mut().for_each(|v| *v *= norm);
            } else if normalize {
                let mut sum = 0f64;
                for y in 0..h - 1 {
                    for x in 0..w - 1 {
                        let i = y * w + x;
                        sum += d[i] as f64 + d[i + 1] as f64 + d[i + w] as f64 + d[i + w + 1] as f64;
                    }
                }
                norm = (1.0 / (scale_x * scale_y * sum)) as f32;
            }
            for (o, v) in out[s * n_data..(s + 1) * n_data].iter_mut().zip(d) {
                *o = v * norm;
            }
        }
        let n_patches = [(w - 1) as f32, (h - 1) as f32];
        Marginal2D {
            w,
            h,
            patch_size: [1.0 / n_patches[0], 1.0 / n_patches[1]],
            inv_patch_size: n_patches,
            param_values,
            param_strides: strides,
            n_slices: slices,
            data: slices_inner(&out, slices),
            coarse_cdf: slices_inner(&coarse_cdf(&cond, w - 1), slices),
            marg_cdf: slices_inner(&marg, slices),
            cond_cdf: slices_inner(&cond, slices),
            normalized: normalize,
        }
    }

    pub fn has_sampling(&self) -> bool {
        !self.marg_cdf.is_empty()
    }

    /// Slice offset and interpolation weights for the parameters.
    fn weights(&self, param: &[f32]) -> (usize, Weights) {
        let mut wgt = [1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
        let mut offset = 0;
        for (dim, vals) in self.param_values.iter().enumerate() {
            if vals.len() == 1 {
                continue;
            }
            let p = param[dim];
            // find_interval: the last i with vals[i] < p, within [0, len-2].
            let idx = binary_search(1, vals.len() - 1, |i| vals[i] < p) - 1;
            let (p0, p1) = (vals[idx], vals[idx + 1]);
            let t = ((p - p0) / (p1 - p0)).clamp(0.0, 1.0);
            wgt[2 * dim + 1] = t;
            wgt[2 * dim] = 1.0 - t;
            offset += self.param_strides[dim] * idx;
        }
        (offset, wgt)
    }

    /// The (normalized, if requested) interpolant at `pos` ∈ [0, 1]².
    pub fn eval(&self, pos: [f32; 2], param: &[f32]) -> f32 {
        self.eval_with(pos, &self.blend(param))
    }

    fn sample_segment(s: f32, inv_width: f32, v0: f32, v1: f32) -> f32 {
        let non_const = (v0 - v1).abs() > 1e-4 * (v0 + v1);
        let divisor = if non_const { v0 - v1 } else { v0 + v1 };
        let mut s = s * 2.0 * inv_width;
        if non_const {
            s = v0 - (v0 * v0 + s * (v1 - v0)).max(0.0).sqrt();
        }
        if divisor != 0.0 {
            s /= divisor;
        }
        s
    }

    fn invert_segment(s: f32, width: f32, v0: f32, v1: f32) -> f32 {
        s * lerp(v0, v1, 0.5 * s) * width
    }

    /// The neighbouring slices of a point in parameter space (at most two
    /// parameters) and their bilinear weights. Tables over the same
    /// parameter grids share one `Blend`, so a caller computes it once per
    /// query instead of once per table lookup.
    pub fn blend(&self, param: &[f32]) -> Blend {
        assert!(self.param_values.len() <= 2, "Marginal2D::blend takes at most two parameters");
        let (off, wgt) = self.weights(param);
        let s0 = self.param_strides.first().copied().unwrap_or(0);
        let s1 = self.param_strides.get(1).copied().unwrap_or(0);
        // A parameter with one grid value has stride 0 and weights (1, 0): its
        // second slice repeats the first with weight 0.
        Blend { slice: [off, off + s0, off + s1, off + s0 + s1], w: [wgt[0] * wgt[2], wgt[1] * wgt[2], wgt[0] * wgt[3], wgt[1] * wgt[3]] }
    }

    /// The interpolant at `pos` for the slices of `b`.
    #[inline]
    pub fn eval_with(&self, pos: [f32; 2], b: &Blend) -> f32 {
        self.eval_slices(pos, b)
    }

    #[inline(always)]
    fn eval_slices(&self, pos: [f32; 2], b: &Blend) -> f32 {
        let mut p = [pos[0].clamp(0.0, 1.0) * self.inv_patch_size[0], pos[1].clamp(0.0, 1.0) * self.inv_patch_size[1]];
        let ox = (p[0] as usize).min(self.w - 2);
        let oy = (p[1] as usize).min(self.h - 2);
        p[0] -= ox as f32;
        p[1] -= oy as f32;
        let i = ox + oy * self.w;
        let (mut v00, mut v10, mut v01, mut v11) = (0.0, 0.0, 0.0, 0.0);
        let (n, d) = (self.n_slices, &self.data);
        for k in 0..4 {
            let (wk, sk) = (b.w[k], b.slice[k]);
            // Same sums as adding the zero-weight slices, but a non-finite value there stays out.
            if wk == 0.0 {
                continue;
            }
            v00 += wk * d[i * n + sk];
            v10 += wk * d[(i + 1) * n + sk];
            v01 += wk * d[(i + self.w) * n + sk];
            v11 += wk * d[(i + self.w + 1) * n + sk];
        }
        lerp(lerp(v00, v10, p[0]), lerp(v01, v11, p[0]), p[1])
    }

    /// Warp a uniform sample to the distribution: (position, density).
    pub fn sample(&self, u: [f32; 2], param: &[f32]) -> ([f32; 2], f32) {
        self.sample_with(u, &self.blend(param))
    }

    /// [`sample`](Self::sample) for the slices of `b`.
    pub fn sample_with(&self, u: [f32; 2], b: &Blend) -> ([f32; 2], f32) {
        let (w, h) = (self.w, self.h);
        let n_marg = h - 1;
        let mut sx = u[0].clamp(EPS, ONE_MINUS_EPS);
        let mut sy = u[1].clamp(EPS, ONE_MINUS_EPS);
        let marg = |i: usize| b.at(&self.marg_cdf, i, self.n_slices);
        if !self.normalized {
            sy *= marg(n_marg - 1);
        }
        let row = binary_search(0, n_marg - 1, |i| marg(i) < sy);
        if row > 0 {
            sy -= marg(row - 1);
        }
        let off_cond = row * (w - 1);
        let r0 = b.at(&self.cond_cdf, off_cond + w - 2, self.n_slices);
        let r1 = b.at(&self.cond_cdf, off_cond + 2 * (w - 1) - 1, self.n_slices);
        sy = Self::sample_segment(sy, self.inv_patch_size[1], r0, r1);
        sx *= lerp(r0, r1, sy);
        let cond = |i: usize| {
            let v0 = b.at(&self.cond_cdf, off_cond + i, self.n_slices);
            let v1 = b.at(&self.cond_cdf, off_cond + i + w - 1, self.n_slices);
            lerp(v0, v1, sy)
        };
        // Roundoff can make every entry fall short; the last column is w-2.
        let col = binary_search(0, w - 1, |i| cond(i) < sx).min(w - 2);
        if col > 0 {
            sx -= cond(col - 1);
        }
        let off_data = row * w + col;
        let v00 = b.at(&self.data, off_data, self.n_slices);
        let v10 = b.at(&self.data, off_data + 1, self.n_slices);
        let v01 = b.at(&self.data, off_data + w, self.n_slices);
        let v11 = b.at(&self.data, off_data + w + 1, self.n_slices);
        let c0 = lerp(v00, v01, sy);
        let c1 = lerp(v10, v11, sy);
        sx = Self::sample_segment(sx, self.inv_patch_size[0], c0, c1);
        (
            [(col as f32 + sx) * self.patch_size[0], (row as f32 + sy) * self.patch_size[1]],
            lerp(c0, c1, sx),
        )
    }

    /// Inverse of [`sample`](Self::sample): (uniform sample, density at `pos`).
    pub fn invert(&self, pos: [f32; 2], param: &[f32]) -> ([f32; 2], f32) {
        self.invert_with(pos, &self.blend(param))
    }

    /// [`invert`](Self::invert) for the slices of `b`.
    pub fn invert_with(&self, pos: [f32; 2], b: &Blend) -> ([f32; 2], f32) {
        let (w, h) = (self.w, self.h);
        let n_marg = h - 1;
        let mut sx = pos[0].clamp(0.0, 1.0) * self.inv_patch_size[0];
        let mut sy = pos[1].clamp(0.0, 1.0) * self.inv_patch_size[1];
        let px = (sx as usize).min(w - 2);
        let py = (sy as usize).min(h - 2);
        sx -= px as f32;
        sy -= py as f32;
        let off_data = py * w + px;
        let v00 = b.at(&self.data, off_data, self.n_slices);
        let v10 = b.at(&self.data, off_data + 1, self.n_slices);
        let v01 = b.at(&self.data, off_data + w, self.n_slices);
        let v11 = b.at(&self.data, off_data + w + 1, self.n_slices);
        let c0 = lerp(v00, v01, sy);
        let c1 = lerp(v10, v11, sy);
        let pdf = lerp(c0, c1, sx);
        sx = Self::invert_segment(sx, self.patch_size[0], c0, c1);
        let off_cond = py * (w - 1);
        if px > 0 {
            let v0 = b.at(&self.cond_cdf, off_cond + px - 1, self.n_slices);
            let v1 = b.at(&self.cond_cdf, off_cond + px - 1 + w - 1, self.n_slices);
            sx += lerp(v0, v1, sy);
        }
        let r0 = b.at(&self.cond_cdf, off_cond + w - 2, self.n_slices);
        let r1 = b.at(&self.cond_cdf, off_cond + 2 * (w - 1) - 1, self.n_slices);
        sx /= lerp(r0, r1, sy);
        sy = Self::invert_segment(sy, self.patch_size[1], r0, r1);
        if py > 0 {
            sy += b.at(&self.marg_cdf, py - 1, self.n_slices);
        }
        if !self.normalized {
            sy /= b.at(&self.marg_cdf, n_marg - 1, self.n_slices);
        }
        ([sx, sy], pdf)
    }
}

/// Slices and weights of one parameter point ([`Marginal2D::blend`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Blend {
    /// Slice indices (not yet multiplied by the slice length).
    pub slice: [usize; 4],
    pub w: [f32; 4],
}

impl Blend {
    /// Σ_k w_k · (entry `i` of slice k): entry `i` of the blended slice, in a table of `n` slices (slices innermost).
    #[inline(always)]
    fn at(&self, table: &[f32], i: usize, n: usize) -> f32 {
        let t = &table[i * n..];
        self.w[0] * t[self.slice[0]] + self.w[1] * t[self.slice[1]] + self.w[2] * t[self.slice[2]] + self.w[3] * t[self.slice[3]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    fn table() -> Marginal2D {
        // 5 x 4 grid, two slices over one parameter.
        let mut d = vec![];
        for s in 0..2 {
            for y in 0..4 {
                for x in 0..5 {
                    d.push(0.1 + (x * (y + 1) + 3 * s) as f32 * 0.37 % 1.3);
                }
            }
        }
        Marginal2D::new(&d, 5, 4, vec![vec![0.0, 1.0]], true, true)
    }

    #[test]
    fn eval_is_the_normalized_interpolant_blended_over_slices() {
        // Two parameters (3 x 4 grid values), and one of them only; an
        // independent f64 reference: per-slice bilinear interpolant over its
        // integral, blended with hat weights of each parameter grid.
        let (w, h) = (4, 3);
        let (p0, p1) = (vec![-1.0f32, 0.5, 2.0], vec![0.0f32, 0.2, 0.5, 1.0]);
        let d: Vec<f32> = (0..3 * 4 * w * h).map(|k| 0.05 + (k as f32 * 0.731).sin().abs()).collect();
        let hat = |grid: &[f32], p: f32| -> Vec<f64> {
            let p = p.clamp(grid[0], grid[grid.len() - 1]) as f64;
            (0..grid.len())
                .map(|i| {
                    let g = |j: usize| grid[j] as f64;
                    let left = if i > 0 && p <= g(i) && p >= g(i - 1) { (p - g(i - 1)) / (g(i) - g(i - 1)) } else { 0.0 };
                    let right = if i + 1 < grid.len() && p >= g(i) && p <= g(i + 1) { (g(i + 1) - p) / (g(i + 1) - g(i)) } else { 0.0 };
                    if grid.len() == 1 { 1.0 } else { left.max(right) }
                })
                .collect()
        };
        let slice_value = |s: usize, pos: [f32; 2]| -> f64 {
            let img: Vec<f64> = d[s * w * h..(s + 1) * w * h].iter().map(|&v| v as f64).collect();
            let v = |x: usize, y: usize| img[y * w + x];
            let mut integral = 0.0;
            for y in 0..h - 1 {
                for x in 0..w - 1 {
                    integral += (v(x, y) + v(x + 1, y) + v(x, y + 1) + v(x + 1, y + 1)) / 4.0 / ((w - 1) * (h - 1)) as f64;
                }
            }
            let (x, y) = (pos[0] as f64 * (w - 1) as f64, pos[1] as f64 * (h - 1) as f64);
            let (ix, iy) = ((x as usize).min(w - 2), (y as usize).min(h - 2));
            let (fx, fy) = (x - ix as f64, y - iy as f64);
            ((1.0 - fy) * ((1.0 - fx) * v(ix, iy) + fx * v(ix + 1, iy)) + fy * ((1.0 - fx) * v(ix, iy + 1) + fx * v(ix + 1, iy + 1))) / integral
        };
        let two = Marginal2D::new(&d, w, h, vec![p0.clone(), p1.clone()], true, true);
        let one = Marginal2D::new(&d[..4 * w * h], w, h, vec![vec![7.0], p1.clone()], true, true);
        let mut rng = Pcg32::new(3, 5);
        for _ in 0..500 {
            let pos = [rng.next_f32(), rng.next_f32()];
            let par = [rng.next_f32() * 4.0 - 1.5, rng.next_f32() * 1.2 - 0.1];
            for (m, grid0) in [(&two, &p0[..]), (&one, &[7.0f32][..])] {
                let (h0, h1) = (hat(grid0, par[0]), hat(&p1, par[1]));
                let mut expected = 0.0;
                for (i, a) in h0.iter().enumerate() {
                    for (j, b) in h1.iter().enumerate() {
                        expected += a * b * slice_value(i * p1.len() + j, pos);
                    }
                }
                let got = m.eval(pos, &par) as f64;
                assert!((got - expected).abs() <= 1e-5 * expected.abs().max(1.0), "{pos:?} {par:?}: {got} vs {expected}");
            }
        }
    }

    #[test]
    fn sample_inverts_and_density_integrates_to_one() {
        let m = table();
        let mut rng = Pcg32::new(7, 1);
        for &p in &[0.0f32, 0.3, 1.0] {
            for _ in 0..2000 {
                let u = [rng.next_f32(), rng.next_f32()];
                let (x, pdf) = m.sample(u, &[p]);
                let (u2, pdf2) = m.invert(x, &[p]);
                assert!((u2[0] - u[0]).abs() < 2e-4 && (u2[1] - u[1]).abs() < 2e-4, "{u:?} {u2:?}");
                assert!((pdf - pdf2).abs() < 1e-3 * pdf.max(1.0));
                assert!((m.eval(x, &[p]) - pdf).abs() < 1e-3 * pdf.max(1.0));
            }
            // Midpoint rule over a fine grid: the density integrates to 1.
            let n = 400;
            let mut sum = 0f64;
            for i in 0..n {
                for j in 0..n {
                    sum += m.eval([(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32], &[p]) as f64;
                }
            }
            assert!((sum / (n * n) as f64 - 1.0).abs() < 1e-3, "{}", sum / (n * n) as f64);
        }
    }
}
