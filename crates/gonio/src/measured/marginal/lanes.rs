//! The queries of [`Marginal2D`] (slice blend, evaluation, inversion,
//! sampling) over `W` queries at once: `W` = [`LANES`] in the chunk kernels
//! of the `measured` model, `W` = 1 for its scalar path (one formulation).
//!
//! Loops over lanes with selects instead of branches, so that LLVM
//! vectorizes them (table reads become gathers). The binary searches are
//! fixed-count branch-free searches (binary lifting over powers of two), the
//! same count for every lane. Slice blends keep only the slices that can
//! have non-zero weight (`N` = 1, 2 or 4): a parameter with one grid value
//! adds no slice of weight 0, so a non-finite value there stays out.
//!
//! Every table index is clamped into its table by construction (whatever the
//! lane holds, NaN included), which is what makes the unchecked reads sound.

use super::{lerp, Marginal2D, COARSE, EPS, ONE_MINUS_EPS};
use crate::simd::{math, LANES};

/// One f32 per lane.
pub type Lanes<const W: usize = LANES> = [f32; W];
type Index<const W: usize> = [i32; W];

/// Per lane: the `N` slices of a parameter point that can carry weight, and their weights.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
pub struct LaneBlend<const N: usize, const W: usize = LANES> {
    pub slice: [Index<W>; N],
    pub w: [Lanes<W>; N],
}

impl<const N: usize, const W: usize> Default for LaneBlend<N, W> {
    fn default() -> Self {
        LaneBlend { slice: [[0; W]; N], w: [[0.0; W]; N] }
    }
}

impl<const W: usize> LaneBlend<1, W> {
    /// The one slice of a table without parameters (`ndf`, `sigma`), weight 1.
    pub const UNIT: LaneBlend<1, W> = LaneBlend { slice: [[0; W]; 1], w: [[1.0; W]; 1] };
}

/// Reads `table[i]` for an index the caller has kept inside the table.
#[inline(always)]
fn at(table: &[f32], i: i32) -> f32 {
    debug_assert!(i >= 0 && (i as usize) < table.len());
    // SAFETY: every index handed here is clamped into its table (module doc).
    unsafe { *table.get_unchecked(i as usize) }
}

/// Σ_k w_k · (entry idx of slice k) per lane, in a table of `n` slices
/// stored innermost.
#[inline(always)]
fn blended<const N: usize, const W: usize>(table: &[f32], b: &LaneBlend<N, W>, n: i32, idx: &Index<W>, out: &mut Lanes<W>) {
    for i in 0..W {
        let base = idx[i] * n;
        let mut acc = b.w[0][i] * at(table, base + b.slice[0][i]);
        for k in 1..N {
            acc += b.w[k][i] * at(table, base + b.slice[k][i]);
        }
        out[i] = acc;
    }
}

/// The position in a segment of width 1/`inv_width` whose linear density
/// runs from v0 to v1 at which its integral reaches `s` (in units of the segment).
#[inline(always)]
fn sample_segment(s: f32, inv_width: f32, v0: f32, v1: f32) -> f32 {
    let non_const = (v0 - v1).abs() > 1e-4 * (v0 + v1);
    let divisor = if non_const { v0 - v1 } else { v0 + v1 };
    let s = s * 2.0 * inv_width;
    let s = if non_const { v0 - (v0 * v0 + s * (v1 - v0)).max(0.0).sqrt() } else { s };
    if divisor != 0.0 {
        s / divisor
    } else {
        s
    }
}

/// Largest power of two ≤ n (n ≥ 1).
#[inline(always)]
fn top_step(n: i32) -> i32 {
    1 << (31 - n.leading_zeros() as i32)
}

impl Marginal2D {
    /// Which of the four neighbouring slices of a parameter point (at most two
    /// parameters: (lower, upper) in the first × (lower, upper) in the second)
    /// can carry weight: a parameter with one grid value doubles its slices
    /// with weight 0. Returns the number kept (1, 2 or 4) and their positions.
    pub fn live_slices(&self) -> (usize, [usize; 4]) {
        assert!(self.param_values.len() <= 2, "Marginal2D::live_slices takes at most two parameters");
        let varies = |d: usize| self.param_values.get(d).is_some_and(|v| v.len() > 1);
        match (varies(0), varies(1)) {
            (true, true) => (4, [0, 1, 2, 3]),
            (true, false) => (2, [0, 1, 0, 0]),
            (false, true) => (2, [0, 2, 0, 0]),
            (false, false) => (1, [0, 0, 0, 0]),
        }
    }

    /// The neighbouring slices of parameter points (`p0`, `p1`) and their
    /// bilinear weights (hat functions over each parameter grid, clamped at
    /// its ends), keeping the slices `keep` of [`live_slices`](Self::live_slices).
    /// Tables over the same parameter grids share one blend.
    #[inline(always)]
    pub fn blend_lanes<const N: usize, const W: usize>(&self, p0: &Lanes<W>, p1: &Lanes<W>, keep: [usize; 4], out: &mut LaneBlend<N, W>) {
        let mut idx = [[0i32; W]; 2];
        let mut t = [[0f32; W]; 2];
        let mut stride = [0i32; 2];
        for (d, p) in [p0, p1].into_iter().enumerate().take(self.param_values.len()) {
            let vals = &self.param_values[d][..];
            if vals.len() == 1 {
                continue;
            }
            stride[d] = self.param_strides[d] as i32;
            // find_interval: the number of interior grid values below p, in [0, len-2].
            for &v in &vals[1..vals.len() - 1] {
                for i in 0..W {
                    idx[d][i] += (v < p[i]) as i32;
                }
            }
            let td = &mut t[d];
            let id = &idx[d];
            for i in 0..W {
                let (a, b) = (at(vals, id[i]), at(vals, id[i] + 1));
                td[i] = ((p[i] - a) / (b - a)).clamp(0.0, 1.0);
            }
        }
        for i in 0..W {
            let off = stride[0] * idx[0][i] + stride[1] * idx[1][i];
            let slice = [off, off + stride[0], off + stride[1], off + stride[0] + stride[1]];
            let (w0, w1, w2, w3) = (1.0 - t[0][i], t[0][i], 1.0 - t[1][i], t[1][i]);
            let w = [w0 * w2, w1 * w2, w0 * w3, w1 * w3];
            for k in 0..N {
                out.slice[k][i] = slice[keep[k]];
                out.w[k][i] = w[keep[k]];
            }
        }
    }

    /// Grid cell and offsets in it of positions `pos` ∈ [0, 1]² (clamped).
    #[inline(always)]
    fn cells<const W: usize>(&self, pos: &[Lanes<W>; 2], cell: &mut Index<W>, frac: &mut [Lanes<W>; 2], row: &mut Index<W>, col: &mut Index<W>) {
        let (w, h) = (self.w as i32, self.h as i32);
        let inv = self.inv_patch_size;
        for i in 0..W {
            let x = pos[0][i].clamp(0.0, 1.0) * inv[0];
            let y = pos[1][i].clamp(0.0, 1.0) * inv[1];
            let ox = math::cell_index(x, w - 2);
            let oy = math::cell_index(y, h - 2);
            frac[0][i] = x - ox as f32;
            frac[1][i] = y - oy as f32;
            cell[i] = ox + oy * w;
            row[i] = oy;
            col[i] = ox;
        }
    }

    /// The four corners of each lane's cell, blended over the slices of `b`.
    #[inline(always)]
    fn corners<const N: usize, const W: usize>(&self, b: &LaneBlend<N, W>, cell: &Index<W>, v: &mut [Lanes<W>; 4]) {
        let n = self.n_slices as i32;
        let (dx, dy) = (n, self.w as i32 * n);
        let data = &self.data[..];
        for i in 0..W {
            let c = cell[i] * n;
            let (mut v00, mut v10, mut v01, mut v11) = (0.0, 0.0, 0.0, 0.0);
            for k in 0..N {
                let s = c + b.slice[k][i];
                let wk = b.w[k][i];
                let (a00, a10, a01, a11) = (at(data, s), at(data, s + dx), at(data, s + dy), at(data, s + dy + dx));
                if k == 0 {
                    (v00, v10, v01, v11) = (wk * a00, wk * a10, wk * a01, wk * a11);
                } else {
                    v00 += wk * a00;
                    v10 += wk * a10;
                    v01 += wk * a01;
                    v11 += wk * a11;
                }
            }
            v[0][i] = v00;
            v[1][i] = v10;
            v[2][i] = v01;
            v[3][i] = v11;
        }
    }

    /// The (normalized, if requested) bilinear interpolant at `pos` ∈ [0, 1]²
    /// (clamped) for the slices of `b`, per lane.
    #[inline(always)]
    pub fn eval_lanes<const N: usize, const W: usize>(&self, pos: &[Lanes<W>; 2], b: &LaneBlend<N, W>, out: &mut Lanes<W>) {
        let (mut cell, mut row, mut col) = ([0; W], [0; W], [0; W]);
        let mut frac = [[0.0; W]; 2];
        self.cells(pos, &mut cell, &mut frac, &mut row, &mut col);
        let mut v = [[0.0; W]; 4];
        self.corners(b, &cell, &mut v);
        for i in 0..W {
            out[i] = lerp(lerp(v[0][i], v[1][i], frac[0][i]), lerp(v[2][i], v[3][i], frac[0][i]), frac[1][i]);
        }
    }

    /// The inverse of [`sample_lanes`](Self::sample_lanes) per lane: the
    /// uniform sample that warps to `pos`, and the density at `pos`.
    #[inline(always)]
    pub fn invert_lanes<const N: usize, const W: usize>(&self, pos: &[Lanes<W>; 2], b: &LaneBlend<N, W>, sample: &mut [Lanes<W>; 2], pdf: &mut Lanes<W>) {
        let (w, h) = (self.w as i32, self.h as i32);
        let (n_marg, ns) = (h - 1, self.n_slices as i32);
        let (mut cell, mut py, mut px) = ([0; W], [0; W], [0; W]);
        let mut frac = [[0.0; W]; 2];
        self.cells(pos, &mut cell, &mut frac, &mut py, &mut px);
        let mut v = [[0.0; W]; 4];
        self.corners(b, &cell, &mut v);
        let ps = self.patch_size;
        let mut sx = [0.0; W];
        for i in 0..W {
            let (fx, fy) = (frac[0][i], frac[1][i]);
            let c0 = lerp(v[0][i], v[2][i], fy);
            let c1 = lerp(v[1][i], v[3][i], fy);
            pdf[i] = lerp(c0, c1, fx);
            sx[i] = fx * lerp(c0, c1, 0.5 * fx) * ps[0];
        }
        // Conditional CDF before the cell (zero in the first column) and at the row ends.
        let cond = &self.cond_cdf[..];
        let (mut prev0, mut prev1, mut r0, mut r1) = ([0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        let mut i_prev = [0; W];
        let mut i_end = [0; W];
        for i in 0..W {
            let off = py[i] * (w - 1);
            i_prev[i] = off + (px[i] - 1).max(0);
            i_end[i] = off + w - 2;
        }
        blended(cond, b, ns, &i_prev, &mut prev0);
        let i_prev1 = i_prev.map(|x| x + w - 1);
        blended(cond, b, ns, &i_prev1, &mut prev1);
        blended(cond, b, ns, &i_end, &mut r0);
        let i_end1 = i_end.map(|x| x + w - 1);
        blended(cond, b, ns, &i_end1, &mut r1);
        let marg = &self.marg_cdf[..];
        let mut m_prev = [0.0; W];
        let i_mprev = py.map(|y| (y - 1).max(0));
        blended(marg, b, ns, &i_mprev, &mut m_prev);
        let mut m_last = [1.0; W];
        if !self.normalized {
            blended(marg, b, ns, &[n_marg - 1; W], &mut m_last);
        }
        for i in 0..W {
            let fy = frac[1][i];
            let mut x = sx[i];
            x += if px[i] > 0 { lerp(prev0[i], prev1[i], fy) } else { 0.0 };
            x /= lerp(r0[i], r1[i], fy);
            let mut y = fy * lerp(r0[i], r1[i], 0.5 * fy) * ps[1];
            y += if py[i] > 0 { m_prev[i] } else { 0.0 };
            if !self.normalized {
                y /= m_last[i];
            }
            sample[0][i] = x;
            sample[1][i] = y;
        }
    }

    /// Warp uniforms (`u0`, `u1`) to the distribution, per lane: position and
    /// density. The row is drawn from the continuous marginal, then the
    /// column from the continuous conditional of that row.
    #[inline(always)]
    pub fn sample_lanes<const N: usize, const W: usize>(&self, u0: &Lanes<W>, u1: &Lanes<W>, b: &LaneBlend<N, W>, pos: &mut [Lanes<W>; 2], pdf: &mut Lanes<W>) {
        let (w, h) = (self.w as i32, self.h as i32);
        let (n_marg, ns) = (h - 1, self.n_slices as i32);
        let marg = &self.marg_cdf[..];
        let cond = &self.cond_cdf[..];
        let mut sx = u0.map(|u| u.clamp(EPS, ONE_MINUS_EPS));
        let mut sy = u1.map(|u| u.clamp(EPS, ONE_MINUS_EPS));
        if !self.normalized {
            let mut last = [0.0; W];
            blended(marg, b, ns, &[n_marg - 1; W], &mut last);
            for i in 0..W {
                sy[i] *= last[i];
            }
        }
        // Row: the first marginal entry ≥ sy among 0..n_marg-1 (else n_marg-1).
        let end = n_marg - 1;
        let mut row = [0i32; W];
        let mut probe = [0i32; W];
        let mut val = [0.0; W];
        let mut step = if end > 0 { top_step(end) } else { 0 };
        while step > 0 {
            for i in 0..W {
                probe[i] = (row[i] + step).min(end) - 1;
            }
            blended(marg, b, ns, &probe, &mut val);
            for i in 0..W {
                let cand = row[i] + step;
                row[i] = if cand <= end && val[i] < sy[i] { cand } else { row[i] };
            }
            step >>= 1;
        }
        for i in 0..W {
            probe[i] = (row[i] - 1).max(0);
        }
        blended(marg, b, ns, &probe, &mut val);
        let mut r0 = [0.0; W];
        let mut r1 = [0.0; W];
        let mut off = [0i32; W];
        for i in 0..W {
            sy[i] -= if row[i] > 0 { val[i] } else { 0.0 };
            off[i] = row[i] * (w - 1);
            probe[i] = off[i] + w - 2;
        }
        blended(cond, b, ns, &probe, &mut r0);
        for i in 0..W {
            probe[i] += w - 1;
        }
        blended(cond, b, ns, &probe, &mut r1);
        let inv = self.inv_patch_size;
        for i in 0..W {
            sy[i] = sample_segment(sy[i], inv[1], r0[i], r1[i]);
            sx[i] *= lerp(r0[i], r1[i], sy[i]);
        }
        // Column: the first conditional entry ≥ sx among 0..w-1, at most w-2.
        let end = w - 1;
        let mut col = [0i32; W];
        let mut v1 = [0.0; W];
        let mut probe1 = [0i32; W];
        let mut step = top_step(end);
        // Steps of COARSE entries or more probe only entries of the coarse copy.
        let kc = (end as usize).div_ceil(COARSE) as i32;
        let coarse = &self.coarse_cdf[..];
        while step >= COARSE as i32 {
            for i in 0..W {
                let k = ((col[i] + step).min(end) + COARSE as i32 - 1) / COARSE as i32;
                probe[i] = row[i] * kc + k - 1;
                probe1[i] = probe[i] + kc;
            }
            blended(coarse, b, ns, &probe, &mut val);
            blended(coarse, b, ns, &probe1, &mut v1);
            for i in 0..W {
                let cand = col[i] + step;
                col[i] = if cand <= end && lerp(val[i], v1[i], sy[i]) < sx[i] { cand } else { col[i] };
            }
            step >>= 1;
        }
        while step > 0 {
            for i in 0..W {
                probe[i] = off[i] + (col[i] + step).min(end) - 1;
                probe1[i] = probe[i] + w - 1;
            }
            blended(cond, b, ns, &probe, &mut val);
            blended(cond, b, ns, &probe1, &mut v1);
            for i in 0..W {
                let cand = col[i] + step;
                col[i] = if cand <= end && lerp(val[i], v1[i], sy[i]) < sx[i] { cand } else { col[i] };
            }
            step >>= 1;
        }
        for i in 0..W {
            col[i] = col[i].min(w - 2);
            probe[i] = off[i] + (col[i] - 1).max(0);
            probe1[i] = probe[i] + w - 1;
        }
        blended(cond, b, ns, &probe, &mut val);
        blended(cond, b, ns, &probe1, &mut v1);
        let mut cell = [0i32; W];
        for i in 0..W {
            sx[i] -= if col[i] > 0 { lerp(val[i], v1[i], sy[i]) } else { 0.0 };
            cell[i] = row[i] * w + col[i];
        }
        let mut v = [[0.0; W]; 4];
        self.corners(b, &cell, &mut v);
        let ps = self.patch_size;
        for i in 0..W {
            let c0 = lerp(v[0][i], v[2][i], sy[i]);
            let c1 = lerp(v[1][i], v[3][i], sy[i]);
            let x = sample_segment(sx[i], inv[0], c0, c1);
            pos[0][i] = (col[i] as f32 + x) * ps[0];
            pos[1][i] = (row[i] as f32 + sy[i]) * ps[1];
            pdf[i] = lerp(c0, c1, x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measured::marginal::tests as one;
    use crate::sampling::Pcg32;

    /// Tables over two parameters (3 × 4 grid values), one (the other with a
    /// single value), and none, each normalized or not.
    fn tables() -> Vec<(Marginal2D, [f32; 2])> {
        let (w, h) = (7, 5);
        let mut rng = Pcg32::new(5, 9);
        let data: Vec<f32> = (0..(12 * w * h).max(4 * 40 * 3)).map(|_| 0.05 + rng.next_f32()).collect();
        let (p0, p1) = (vec![-1.0f32, 0.5, 2.0], vec![0.0f32, 0.2, 0.5, 1.0]);
        let mut out = vec![];
        for normalize in [true, false] {
            out.push((Marginal2D::new(&data[..12 * w * h], w, h, vec![p0.clone(), p1.clone()], normalize, true), [4.0, 1.2]));
            out.push((Marginal2D::new(&data[..4 * w * h], w, h, vec![vec![7.0], p1.clone()], normalize, true), [0.0, 1.2]));
            out.push((Marginal2D::new(&data[..3 * w * h], w, h, vec![p0.clone(), vec![3.0]], normalize, true), [4.0, 0.0]));
            out.push((Marginal2D::new(&data[..w * h], w, h, vec![], normalize, true), [0.0, 0.0]));
            // Rows long enough for the coarse steps of the column search (39 entries: 3 coarse, the last partial).
            out.push((Marginal2D::new(&data[..4 * 40 * 3], 40, 3, vec![vec![7.0], p1.clone()], normalize, true), [0.0, 1.2]));
        }
        out
    }

    /// The chunk instance (W = LANES) against the one-lane instance, query by
    /// query, bit for bit: lanes must not mix, whatever the code generation.
    fn check<const N: usize>(m: &Marginal2D, span: [f32; 2], rng: &mut Pcg32) {
        let (n, keep) = m.live_slices();
        assert_eq!(n, N);
        let mut par = [[0.0; LANES]; 2];
        let (mut pos, mut u) = ([[0.0; LANES]; 2], [[0.0; LANES]; 2]);
        for i in 0..LANES {
            // Parameters past both ends of the grids, positions on and past the domain edges.
            par[0][i] = rng.next_f32() * span[0] - 1.5;
            par[1][i] = rng.next_f32() * span[1] - 0.1;
            for d in 0..2 {
                pos[d][i] = match i % 8 {
                    0 => 0.0,
                    1 => 1.0,
                    2 => rng.next_f32() * 1.2 - 0.1,
                    _ => rng.next_f32(),
                };
                u[d][i] = if i % 8 == 3 { [0.0, 1.0][d] } else { rng.next_f32() };
            }
        }
        let mut b = LaneBlend::<N>::default();
        m.blend_lanes(&par[0], &par[1], keep, &mut b);
        let (mut f, mut inv, mut ipdf, mut smp, mut spdf) = ([0.0; LANES], [[0.0; LANES]; 2], [0.0; LANES], [[0.0; LANES]; 2], [0.0; LANES]);
        m.eval_lanes(&pos, &b, &mut f);
        m.invert_lanes(&pos, &b, &mut inv, &mut ipdf);
        m.sample_lanes(&u[0], &u[1], &b, &mut smp, &mut spdf);
        for i in 0..LANES {
            let p: &[f32] = &[par[0][i], par[1][i]][..m.param_values.len()];
            let at = [pos[0][i], pos[1][i]];
            assert_eq!(f[i].to_bits(), one::eval(m, at, p).to_bits(), "eval at {at:?} {p:?}");
            let (iv, ip) = one::invert(m, at, p);
            assert_eq!([inv[0][i], inv[1][i], ipdf[i]].map(f32::to_bits), [iv[0], iv[1], ip].map(f32::to_bits), "invert at {at:?} {p:?}");
            let (sv, sp) = one::sample(m, [u[0][i], u[1][i]], p);
            assert_eq!([smp[0][i], smp[1][i], spdf[i]].map(f32::to_bits), [sv[0], sv[1], sp].map(f32::to_bits), "sample of {:?} {p:?}", [u[0][i], u[1][i]]);
        }
    }

    #[test]
    fn chunk_warps_equal_the_one_lane_ones() {
        let mut rng = Pcg32::new(17, 3);
        for (m, span) in tables() {
            for _ in 0..40 {
                match m.live_slices().0 {
                    4 => check::<4>(&m, span, &mut rng),
                    2 => check::<2>(&m, span, &mut rng),
                    _ => check::<1>(&m, span, &mut rng),
                }
            }
        }
    }
}
