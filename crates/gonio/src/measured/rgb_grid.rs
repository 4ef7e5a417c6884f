//! The reflectance table of an RGL material (`rgb`, Dupuy & Jakob 2018) with
//! the three channels of a pixel side by side.
//!
//! The file stores each channel as its own image per slice; a lookup then
//! touches three separate images per slice and corner. Here a pixel's
//! channels of all slices are side by side (slices inner, then pixels), so
//! the values a lookup blends lie in four short runs (two pixels of two
//! rows), a few cache lines instead of one per slice, channel and row.
//! Slices are blended with the
//! [`LaneBlend`] of the `vndf` / `luminance` warps (same incident-angle grids);
//! the value is the bilinear interpolant of `Marginal2D::eval_lanes` (without
//! normalization).

use super::marginal::{lerp, LaneBlend, Lanes};

#[derive(Clone, Debug)]
pub struct RgbGrid {
    w: usize,
    h: usize,
    slices: usize,
    inv_patch_size: [f32; 2],
    /// h × w × slices × 3.
    data: Vec<f32>,
}

impl RgbGrid {
    /// From `slices × 3 × h × w` values (the file's layout).
    pub fn new(planar: &[f32], w: usize, h: usize) -> RgbGrid {
        assert!(w >= 2 && h >= 2 && planar.len().is_multiple_of(3 * w * h));
        assert!(planar.len() < i32::MAX as usize, "RGB table too large for 32-bit lane indices");
        let n = w * h;
        let slices = planar.len() / (3 * n);
        let mut data = vec![0f32; planar.len()];
        for (s, src) in planar.chunks_exact(3 * n).enumerate() {
            for c in 0..3 {
                for (p, v) in src[c * n..(c + 1) * n].iter().enumerate() {
                    data[(p * slices + s) * 3 + c] = *v;
                }
            }
        }
        RgbGrid { w, h, slices, inv_patch_size: [(w - 1) as f32, (h - 1) as f32], data }
    }

    /// The three channels at `pos` ∈ [0, 1]² (clamped), bilinear in the
    /// cell, for the slices of `b`, per lane (W = 1: the scalar path).
    #[inline(always)]
    pub fn eval_lanes<const N: usize, const W: usize>(&self, pos: &[Lanes<W>; 2], b: &LaneBlend<N, W>, out: &mut [Lanes<W>; 3]) {
        let (w, h) = (self.w as i32, self.h as i32);
        let px = 3 * self.slices as i32;
        let row = px * w;
        let inv = self.inv_patch_size;
        let data = &self.data[..];
        for i in 0..W {
            let x = pos[0][i].clamp(0.0, 1.0) * inv[0];
            let y = pos[1][i].clamp(0.0, 1.0) * inv[1];
            let (ox, oy) = (cell_index(x, w - 2), cell_index(y, h - 2));
            let (fx, fy) = (x - ox as f32, y - oy as f32);
            let cell = px * (ox + oy * w);
            let mut v = [[0f32; 3]; 4];
            for k in 0..N {
                let s = cell + 3 * b.slice[k][i];
                let wk = b.w[k][i];
                for c in 0..3usize {
                    let s = s + c as i32;
                    let a = [at(data, s), at(data, s + px), at(data, s + row), at(data, s + row + px)];
                    for (vj, aj) in v.iter_mut().zip(a) {
                        vj[c] = if k == 0 { wk * aj } else { vj[c] + wk * aj };
                    }
                }
            }
            for c in 0..3 {
                out[c][i] = lerp(lerp(v[0][c], v[1][c], fx), lerp(v[2][c], v[3][c], fx), fy);
            }
        }
    }
}

#[inline(always)]
fn at(table: &[f32], i: i32) -> f32 {
    debug_assert!(i >= 0 && (i as usize) < table.len());
    // SAFETY: cells are clamped into the grid and slices come from a blend over its slices.
    unsafe { *table.get_unchecked(i as usize) }
}

/// `(x as usize).min(last)` for x ≥ 0 or NaN (NaN gives 0).
#[inline(always)]
fn cell_index(x: f32, last: i32) -> i32 {
    let x = x.max(0.0).min(last as f32);
    // SAFETY: x is in [0, last] (max turns NaN into 0).
    unsafe { x.to_int_unchecked::<i32>() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measured::marginal::Marginal2D;
    use crate::sampling::Pcg32;
    use crate::simd::LANES;

    #[test]
    fn equals_the_planar_table_per_channel() {
        let (w, h) = (5, 4);
        let mut rng = Pcg32::new(21, 4);
        let (p0, p1) = (vec![0.0f32, 1.0], vec![0.0f32, 0.4, 0.7, 1.0]);
        let planar: Vec<f32> = (0..2 * 4 * 3 * w * h).map(|_| rng.next_f32()).collect();
        let grid = RgbGrid::new(&planar, w, h);
        // Independent reference: bilinear interpolation of each planar image, blended over the slices.
        let image = |slice: usize, c: usize, at: [f32; 2]| -> f32 {
            let img = &planar[(slice * 3 + c) * w * h..][..w * h];
            let x = at[0].clamp(0.0, 1.0) * (w - 1) as f32;
            let y = at[1].clamp(0.0, 1.0) * (h - 1) as f32;
            let (ix, iy) = ((x as usize).min(w - 2), (y as usize).min(h - 2));
            let (fx, fy) = (x - ix as f32, y - iy as f32);
            let v = |dx: usize, dy: usize| img[(iy + dy) * w + ix + dx];
            (1.0 - fy) * ((1.0 - fx) * v(0, 0) + fx * v(1, 0)) + fy * ((1.0 - fx) * v(0, 1) + fx * v(1, 1))
        };
        let warp = Marginal2D::new(&planar[..2 * 4 * w * h], w, h, vec![p0, p1], true, true);
        let (mut par, mut pos) = ([[0.0; LANES]; 2], [[0.0; LANES]; 2]);
        for i in 0..LANES {
            for d in 0..2 {
                par[d][i] = rng.next_f32() * 1.4 - 0.2;
                pos[d][i] = if i % 5 == 0 { (i % 2) as f32 } else { rng.next_f32() * 1.2 - 0.1 };
            }
        }
        let mut b = LaneBlend::<4>::default();
        warp.blend_lanes(&par[0], &par[1], warp.live_slices().1, &mut b);
        let mut lanes = [[0.0; LANES]; 3];
        grid.eval_lanes(&pos, &b, &mut lanes);
        for i in 0..LANES {
            let (at, p) = ([pos[0][i], pos[1][i]], [par[0][i], par[1][i]]);
            for c in 0..3 {
                let planar: f32 = (0..4).map(|k| b.w[k][i] * image(b.slice[k][i] as usize, c, at)).sum();
                assert!((planar - lanes[c][i]).abs() <= 1e-5 * planar.abs().max(1.0), "channel {c} at {at:?} {p:?}: {planar} vs {}", lanes[c][i]);
            }
        }
    }
}
