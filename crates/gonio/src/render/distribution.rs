//! Piecewise-constant 1-D and 2-D distributions (pbrt-v4 §A.1, §A.5): the
//! importance sampling tables of environment maps, sampled by the alias
//! method (Walker 1977; Vose 1991, "A linear algorithm for generating random
//! numbers with a given distribution"). A sample reads one 16-byte entry —
//! the bucket's threshold, its alias and both cells' densities — instead of
//! a binary search over a CDF: one cache miss per row instead of several,
//! which matters for a table of a whole environment map.
//!
//! Within the chosen cell the position is uniform (the remainder of the
//! bucket's coordinate, rescaled), so the density is exactly piecewise
//! constant: `func[i] / integral` on cell i.

use crate::geometry::Vec2;

/// One bucket: choose cell `self` below threshold `q`, else `alias`; the densities of both.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
struct Entry {
    q: f32,
    alias: u32,
    pdf: f32,
    pdf_alias: f32,
}

/// Build the alias table of `func` (negative values count as 0) into `out`; returns the integral over [0, 1).
fn tabulate(func: &[f32], out: &mut [Entry]) -> f32 {
    let n = func.len();
    let sum: f64 = func.iter().map(|&f| f.max(0.0) as f64).sum();
    let integral = (sum / n as f64) as f32;
    if !(sum > 0.0) || !sum.is_finite() {
        for (i, e) in out.iter_mut().enumerate() {
            *e = Entry { q: 1.0, alias: i as u32, pdf: 1.0, pdf_alias: 1.0 };
        }
        return 0.0;
    }
    let pdf = |i: usize| (func[i].max(0.0) as f64 / sum * n as f64) as f32;
    // Vose: scaled probabilities, mean 1; small ones take the rest of their bucket from a large one.
    let mut p: Vec<f64> = func.iter().map(|&f| f.max(0.0) as f64 / sum * n as f64).collect();
    let (mut small, mut large): (Vec<usize>, Vec<usize>) = (0..n).partition(|&i| p[i] < 1.0);
    let mut alias: Vec<usize> = (0..n).collect();
    let mut q = vec![1f64; n];
    while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
        small.pop();
        q[s] = p[s];
        alias[s] = l;
        p[l] -= 1.0 - p[s];
        if p[l] < 1.0 {
            large.pop();
            small.push(l);
        }
    }
    // What remains is 1 up to rounding: those buckets keep their own cell.
    for i in 0..n {
        let a = alias[i];
        out[i] = Entry { q: q[i].min(1.0) as f32, alias: a as u32, pdf: pdf(i), pdf_alias: pdf(a) };
    }
    integral
}

/// The largest f32 below 1.
const ONE_BELOW: f32 = 1.0 - f32::EPSILON / 2.0;

#[inline(always)]
fn sample_in(t: &[Entry], u: f32) -> (f32, f32, usize) {
    let n = t.len();
    let x = u * n as f32;
    let b = (x as usize).min(n - 1);
    let f = (x - b as f32).clamp(0.0, 1.0);
    let e = &t[b];
    let (cell, du, pdf) = if f < e.q { (b, f / e.q, e.pdf) } else { (e.alias as usize, (f - e.q) / (1.0 - e.q), e.pdf_alias) };
    (((cell as f32 + du.clamp(0.0, ONE_BELOW)) / n as f32).min(ONE_BELOW), pdf, cell)
}

/// The cell `sample_in(t, u)` picks (its position within the cell is not needed: no division).
#[inline(always)]
fn cell_in(t: &[Entry], u: f32) -> usize {
    let n = t.len();
    let x = u * n as f32;
    let b = (x as usize).min(n - 1);
    let f = (x - b as f32).clamp(0.0, 1.0);
    let e = &t[b];
    if f < e.q { b } else { e.alias as usize }
}

#[inline(always)]
fn pdf_in(t: &[Entry], x: f32) -> f32 {
    let n = t.len();
    t[((x * n as f32) as usize).min(n - 1)].pdf
}

#[derive(Clone, Debug)]
pub struct Distribution1D {
    pub func: Vec<f32>,
    table: Vec<Entry>,
    pub integral: f32,
}

impl Distribution1D {
    pub fn new(func: Vec<f32>) -> Distribution1D {
        let mut table = vec![Entry::default(); func.len()];
        let integral = tabulate(&func, &mut table);
        Distribution1D { func, table, integral }
    }

    /// (x in [0, 1), density, cell).
    pub fn sample(&self, u: f32) -> (f32, f32, usize) {
        sample_in(&self.table, u)
    }

    pub fn pdf(&self, x: f32) -> f32 {
        pdf_in(&self.table, x)
    }
}

/// p(u, v) = p(v) p(u | v) over [0, 1]², rows along v, every row's table in one buffer.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    w: usize,
    rows: Vec<Entry>,
    marginal: Distribution1D,
    /// p(v) p(u | v) per cell, the same products `sample` returns: `pdf` reads
    /// one float of a table a quarter the size of `rows` (it is looked up at
    /// random places, once per escaping ray).
    joint: Vec<f32>,
}

impl Distribution2D {
    /// `func` is row-major, `w` columns (u) by `h` rows (v).
    pub fn new(func: &[f32], w: usize, h: usize) -> Distribution2D {
        let mut rows = vec![Entry::default(); w * h];
        let integrals: Vec<f32> = (0..h).map(|y| tabulate(&func[y * w..(y + 1) * w], &mut rows[y * w..(y + 1) * w])).collect();
        let marginal = Distribution1D::new(integrals);
        let joint = (0..w * h).map(|k| marginal.table[k / w].pdf * rows[k].pdf).collect();
        Distribution2D { w, rows, marginal, joint }
    }

    #[inline]
    fn row(&self, y: usize) -> &[Entry] {
        &self.rows[y * self.w..(y + 1) * self.w]
    }

    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (v, pv, row) = self.marginal.sample(u.y);
        let (x, pu, _) = sample_in(self.row(row), u.x);
        (Vec2::new(x, v), pv * pu)
    }

    /// Start loading the table entry `sample(u)` will read.
    #[inline]
    pub fn prefetch(&self, u: Vec2) {
        let row = cell_in(&self.marginal.table, u.y);
        let b = ((u.x * self.w as f32) as usize).min(self.w - 1);
        super::prefetch(&self.rows[row * self.w + b]);
    }

    pub fn pdf(&self, p: Vec2) -> f32 {
        let h = self.marginal.func.len();
        let row = ((p.y * h as f32) as usize).min(h - 1);
        let col = ((p.x * self.w as f32) as usize).min(self.w - 1);
        self.joint[row * self.w + col]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    fn spiky(rng: &mut Pcg32, n: usize, peak: f32) -> Vec<f32> {
        // Zero runs (never to be chosen), tiny cells and a lone large one.
        let mut f: Vec<f32> = (0..n).map(|i| if (i / 37) % 3 == 0 { 0.0 } else { rng.next_f32().powi(6) }).collect();
        f[n / 2 + 61] = peak;
        f
    }

    #[test]
    fn alias_table_holds_each_cells_probability() {
        // Exact bookkeeping: the probability mass the buckets send to each cell is func/sum.
        let mut rng = Pcg32::new(3, 5);
        let d = Distribution1D::new(spiky(&mut rng, 700, 1e4));
        let n = d.func.len();
        let sum: f64 = d.func.iter().map(|&f| f as f64).sum();
        let mut mass = vec![0f64; n];
        for (b, e) in d.table.iter().enumerate() {
            mass[b] += e.q as f64 / n as f64;
            mass[e.alias as usize] += (1.0 - e.q as f64) / n as f64;
        }
        for i in 0..n {
            let want = d.func[i] as f64 / sum;
            assert!((mass[i] - want).abs() < 1e-6 * want.max(1e-3), "cell {i}: {} vs {want}", mass[i]);
            assert!((d.table[i].pdf as f64 - want * n as f64).abs() <= 1e-5 * want * n as f64 + 1e-12);
        }
    }

    #[test]
    fn samples_follow_the_density() {
        let mut rng = Pcg32::new(11, 2);
        let d = Distribution1D::new(spiky(&mut rng, 300, 20.0));
        let n = d.func.len();
        let sum: f64 = d.func.iter().map(|&f| f as f64).sum();
        let m = 400_000;
        let (mut count, mut within) = (vec![0usize; n], [0usize; 4]);
        for _ in 0..m {
            let (x, pdf, i) = d.sample(rng.next_f32());
            assert!(d.func[i] > 0.0 && (pdf as f64 - d.func[i] as f64 / sum * n as f64).abs() <= 1e-5 * pdf as f64, "cell {i} at x = {x}");
            // x lies in cell i (or, rounded, on its upper edge).
            let k = x * n as f32;
            assert!(k >= i as f32 && k <= (i + 1) as f32, "cell {i} at x = {x}");
            count[i] += 1;
            within[((x * n as f32).fract() * 4.0) as usize % 4] += 1;
        }
        // Pearson χ² over cells with expected counts ≥ 20 (≈ 190 cells: a 6σ bound).
        let (mut chi2, mut dof) = (0.0, 0);
        for i in 0..n {
            let e = d.func[i] as f64 / sum * m as f64;
            if e >= 20.0 {
                chi2 += (count[i] as f64 - e).powi(2) / e;
                dof += 1;
            }
        }
        assert!(dof > 50 && chi2 < dof as f64 + 6.0 * (2.0 * dof as f64).sqrt(), "χ² = {chi2} over {dof} cells");
        // Positions within a cell are uniform (quarters equally often).
        for w in within {
            assert!((w as f64 / m as f64 - 0.25).abs() < 0.005, "{within:?}");
        }
    }

    #[test]
    fn cell_in_is_the_cell_sample_in_picks() {
        let mut rng = Pcg32::new(5, 1);
        let d = Distribution1D::new(spiky(&mut rng, 500, 300.0));
        for _ in 0..50_000 {
            let u = rng.next_f32();
            assert_eq!(cell_in(&d.table, u), d.sample(u).2, "u = {u}");
        }
    }

    #[test]
    fn joint_pdf_is_the_density_sample_reports() {
        let mut rng = Pcg32::new(7, 9);
        let (w, h) = (37, 23);
        let func: Vec<f32> = (0..w * h).map(|k| if k % 11 == 0 { 0.0 } else { rng.next_f32().powi(3) }).collect();
        let d = Distribution2D::new(&func, w, h);
        let sum: f64 = func.iter().map(|&f| f as f64).sum();
        for _ in 0..20_000 {
            let (p, pdf) = d.sample(rng.next_vec2());
            assert_eq!(d.pdf(p).to_bits(), pdf.to_bits(), "at {p}");
        }
        // Against the density computed from func: f / (sum / (w h)).
        for j in 0..h {
            for i in 0..w {
                let p = Vec2::new((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
                let want = func[j * w + i] as f64 / sum * (w * h) as f64;
                assert!((d.pdf(p) as f64 - want).abs() <= 1e-5 * want + 1e-9, "cell ({i}, {j}): {} vs {want}", d.pdf(p));
            }
        }
    }
}
