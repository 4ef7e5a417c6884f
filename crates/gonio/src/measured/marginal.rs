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
//!
//! The queries are written once, over `W` lanes ([`lanes`]): the chunk
//! kernels run them over [`LANES`](crate::simd::LANES) queries, the scalar
//! path over one.

/// Clamp of samples away from the domain boundary (Mitsuba's Epsilon/OneMinusEpsilon for f32).
const EPS: f32 = f32::EPSILON / 2.0;
const ONE_MINUS_EPS: f32 = 1.0 - f32::EPSILON / 2.0;

mod lanes;
pub use lanes::{LaneBlend, Lanes};

#[inline(always)]
pub fn lerp(a: f32, b: f32, t: f32) -> f32 {
    b * t + (a - a * t)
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
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    /// `$body` with `$b` the one-lane blend of the parameter point `$par` (its live slices).
    macro_rules! one_lane {
        ($m:expr, $par:expr, |$b:ident| $body:expr) => {{
            let (m, par): (&Marginal2D, &[f32]) = ($m, $par);
            let (p0, p1) = ([par.first().copied().unwrap_or(0.0)], [par.get(1).copied().unwrap_or(0.0)]);
            let (n, keep) = m.live_slices();
            match n {
                4 => {
                    let mut $b = LaneBlend::<4, 1>::default();
                    m.blend_lanes(&p0, &p1, keep, &mut $b);
                    $body
                }
                2 => {
                    let mut $b = LaneBlend::<2, 1>::default();
                    m.blend_lanes(&p0, &p1, keep, &mut $b);
                    $body
                }
                _ => {
                    let mut $b = LaneBlend::<1, 1>::default();
                    m.blend_lanes(&p0, &p1, keep, &mut $b);
                    $body
                }
            }
        }};
    }

    /// The density at `pos` (the one-lane instance of the queries).
    pub(crate) fn eval(m: &Marginal2D, pos: [f32; 2], par: &[f32]) -> f32 {
        one_lane!(m, par, |b| {
            let mut o = [0.0];
            m.eval_lanes(&[[pos[0]], [pos[1]]], &b, &mut o);
            o[0]
        })
    }

    /// (position, density) for the uniforms `u`.
    pub(crate) fn sample(m: &Marginal2D, u: [f32; 2], par: &[f32]) -> ([f32; 2], f32) {
        one_lane!(m, par, |b| {
            let (mut x, mut pdf) = ([[0.0]; 2], [0.0]);
            m.sample_lanes(&[u[0]], &[u[1]], &b, &mut x, &mut pdf);
            ([x[0][0], x[1][0]], pdf[0])
        })
    }

    /// (uniforms, density) of the position `pos`.
    pub(crate) fn invert(m: &Marginal2D, pos: [f32; 2], par: &[f32]) -> ([f32; 2], f32) {
        one_lane!(m, par, |b| {
            let (mut u, mut pdf) = ([[0.0]; 2], [0.0]);
            m.invert_lanes(&[[pos[0]], [pos[1]]], &b, &mut u, &mut pdf);
            ([u[0][0], u[1][0]], pdf[0])
        })
    }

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
                let got = eval(m, pos, &par) as f64;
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
                let (x, pdf) = sample(&m, u, &[p]);
                let (u2, pdf2) = invert(&m, x, &[p]);
                assert!((u2[0] - u[0]).abs() < 2e-4 && (u2[1] - u[1]).abs() < 2e-4, "{u:?} {u2:?}");
                assert!((pdf - pdf2).abs() < 1e-3 * pdf.max(1.0));
                assert!((eval(&m, x, &[p]) - pdf).abs() < 1e-3 * pdf.max(1.0));
            }
            // Midpoint rule over a fine grid: the density integrates to 1.
            let n = 400;
            let mut sum = 0f64;
            for i in 0..n {
                for j in 0..n {
                    sum += eval(&m, [(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32], &[p]) as f64;
                }
            }
            assert!((sum / (n * n) as f64 - 1.0).abs() < 1e-3, "{}", sum / (n * n) as f64);
        }
    }
}
