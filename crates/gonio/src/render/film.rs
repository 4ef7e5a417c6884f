//! The film (`hdrfilm`) and reconstruction filters (`box`, `gaussian`):
//! each sample is splatted into every pixel within the filter radius with
//! the filter's weight, and a pixel is the weighted mean of its samples
//! (Mitsuba 3's ImageBlock). Tiles keep their own margins and are merged in
//! a fixed order, so an image does not depend on the thread count.
//! Splatting evaluates the Gaussian with [`exp_fast`] (a few ulps from the
//! library's `exp`, and branch-free, so a footprint's weights vectorize).

use crate::color::Rgb;
use glam::Vec4;

#[derive(Clone, Copy, Debug)]
pub enum Filter {
    /// One pixel (radius ½).
    Box,
    /// exp(−x²/2σ²) − exp(−r²/2σ²), r = 4σ (Mitsuba's default, σ = 0.5).
    Gaussian { stddev: f32 },
}

/// eˣ for x in [−87, 88] (clamped outside), relative error below 3·10⁻⁷:
/// Cephes' `expf` (x = n ln 2 + r with |r| ≤ ½ ln 2, a degree-5 polynomial in
/// r, times 2ⁿ built from its bits), without branches.
#[inline(always)]
pub fn exp_fast(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    // Round to nearest by the 1.5·2²³ trick (|x log₂e| < 2²²).
    let n = (x * std::f32::consts::LOG2_E + 12_582_912.0) - 12_582_912.0;
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r + 1.666_666_5e-1) * r + 5.000_000_1e-1;
    let y = p * r * r + r + 1.0;
    y * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

impl Filter {
    pub fn radius(&self) -> f32 {
        match self {
            Filter::Box => 0.5,
            Filter::Gaussian { stddev } => 4.0 * stddev,
        }
    }
    #[inline]
    pub fn eval(&self, x: f32) -> f32 {
        self.eval_biased(x, self.bias())
    }

    /// The Gaussian's value at the radius (subtracted so the filter reaches 0 there).
    #[inline]
    fn bias(&self) -> f32 {
        match self {
            Filter::Box => 0.0,
            Filter::Gaussian { stddev } => {
                let r = 4.0 * stddev;
                let a = -0.5 / (stddev * stddev);
                (a * r * r).exp()
            }
        }
    }

    #[inline]
    fn eval_biased(&self, x: f32, bias: f32) -> f32 {
        match self {
            Filter::Box => if x.abs() <= 0.5 { 1.0 } else { 0.0 },
            Filter::Gaussian { stddev } => {
                let a = -0.5 / (stddev * stddev);
                ((a * x * x).exp() - bias).max(0.0)
            }
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Film {
    pub width: usize,
    pub height: usize,
    pub filter: Filter,
}

/// A rectangle of pixels with a margin for the filter footprint: per pixel
/// the weighted sum of samples (r, g, b) and the sum of weights (w).
pub struct Block {
    pub x0: i64,
    pub y0: i64,
    pub w: usize,
    pub h: usize,
    pub data: Vec<Vec4>,
    /// The Gaussian's (σ, −1/2σ², value at the radius), kept from the last sample.
    gauss: (f32, f32, f32),
}

/// Memory a render holds per film pixel: the full block, the tiles with their
/// margins (about 1.3 times the film) and the output image.
pub const BYTES_PER_PIXEL: usize = 16 + 21 + 12;

impl Block {
    pub fn new(x0: i64, y0: i64, w: usize, h: usize) -> Block {
        Block { x0, y0, w, h, data: vec![Vec4::ZERO; w * h], gauss: (f32::NAN, 0.0, 0.0) }
    }

    /// As [`Block::new`], or an error naming the size when its memory cannot be had.
    pub fn try_new(x0: i64, y0: i64, w: usize, h: usize) -> crate::error::Result<Block> {
        let mut data = Vec::new();
        data.try_reserve_exact(w * h)
            .map_err(|_| crate::error::Error::Invalid(format!("cannot allocate a film block of {w} × {h} pixels ({} bytes)", w as u128 * h as u128 * 16)))?;
        data.resize(w * h, Vec4::ZERO);
        Ok(Block { x0, y0, w, h, data, gauss: (f32::NAN, 0.0, 0.0) })
    }

    /// Add a sample at film position (px, py) in pixels.
    pub fn put(&mut self, filter: &Filter, px: f32, py: f32, v: Rgb, film: &Film) {
        let v = if v.is_finite() { v } else { Rgb::ZERO };
        let s = v.extend(1.0);
        let (alpha, bias) = match filter {
            Filter::Box => {
                let (x, y) = (super::floor(px) as i64 - self.x0, super::floor(py) as i64 - self.y0);
                if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
                    self.data[y as usize * self.w + x as usize] += s;
                }
                return;
            }
            Filter::Gaussian { stddev } => {
                if self.gauss.0 != *stddev {
                    self.gauss = (*stddev, -0.5 / (stddev * stddev), filter.bias());
                }
                (self.gauss.1, self.gauss.2)
            }
        };
        // The footprint, clipped to the film and to this block.
        let r = filter.radius();
        let (bx1, by1) = (self.x0 + self.w as i64 - 1, self.y0 + self.h as i64 - 1);
        let xa = (super::ceil(px - r - 0.5) as i64).max(0).max(self.x0);
        let xb = (super::floor(px + r - 0.5) as i64).min(film.width as i64 - 1).min(bx1).min(xa + 15);
        let ya = (super::ceil(py - r - 0.5) as i64).max(0).max(self.y0);
        let yb = (super::floor(py + r - 0.5) as i64).min(film.height as i64 - 1).min(by1).min(ya + 15);
        if xa > xb || ya > yb {
            return;
        }
        let (nx, ny) = ((xb - xa + 1) as usize, (yb - ya + 1) as usize);
        // Weights of the first n pixels from `first`, four lanes at a time; a
        // function kept inline (as a closure it stayed a call: 2 % of a render's samples, perf on matpreview).
        #[inline(always)]
        fn weights(alpha: f32, bias: f32, first: i64, p: f32, n: usize, out: &mut [f32; 16]) {
            for (c, chunk) in out.chunks_exact_mut(4).take(n.div_ceil(4)).enumerate() {
                for (i, w) in chunk.iter_mut().enumerate() {
                    let d = (first + (4 * c + i) as i64) as f32 + 0.5 - p;
                    *w = (exp_fast(alpha * d * d) - bias).max(0.0);
                }
            }
        }
        let (mut wx, mut wy) = ([0f32; 16], [0f32; 16]);
        weights(alpha, bias, xa, px, nx, &mut wx);
        weights(alpha, bias, ya, py, ny, &mut wy);
        for (j, &wy) in wy[..ny].iter().enumerate() {
            if wy == 0.0 {
                continue;
            }
            let row = (ya - self.y0) as usize * self.w + j * self.w + (xa - self.x0) as usize;
            for (p, w) in self.data[row..row + nx].iter_mut().zip(&wx[..nx]) {
                *p += s * (w * wy);
            }
        }
    }

    /// Add this block into a full-film block.
    pub fn merge_into(&self, full: &mut Block) {
        for y in 0..self.h {
            let fy = self.y0 + y as i64;
            if fy < 0 || fy as usize >= full.h {
                continue;
            }
            for x in 0..self.w {
                let fx = self.x0 + x as i64;
                if fx < 0 || fx as usize >= full.w {
                    continue;
                }
                full.data[fy as usize * full.w + fx as usize] += self.data[y * self.w + x];
            }
        }
    }

    /// Pixel k: the weighted mean of its samples (black where none landed).
    pub fn pixel(&self, k: usize) -> Rgb {
        let p = self.data[k];
        if p.w > 0.0 { p.truncate() / p.w } else { Rgb::ZERO }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_fast_is_within_a_few_ulps() {
        let mut worst = 0f64;
        for k in 0..=200_000 {
            let x = -87.0 + 175.0 * k as f32 / 200_000.0;
            let want = (x as f64).exp();
            worst = worst.max(((exp_fast(x) as f64 - want) / want).abs());
        }
        assert!(worst < 3e-7, "relative error {worst}");
        assert_eq!(exp_fast(0.0), 1.0);
        assert!(exp_fast(-1000.0) > 0.0 && exp_fast(-1000.0) < 1e-37);
    }

    #[test]
    fn splat_weights_are_the_filters() {
        // One sample: each pixel's weight is eval(dx)·eval(dy) (the library's exp, in f64).
        for stddev in [0.5f32, 0.8, 1.5] {
            let f = Filter::Gaussian { stddev };
            let film = Film { width: 40, height: 30, filter: f };
            let mut b = Block::new(0, 0, 40, 30);
            let (px, py) = (17.3f32, 12.81f32);
            b.put(&f, px, py, Rgb::new(1.0, 2.0, 3.0), &film);
            let g = |x: f64| {
                let a = -0.5 / (stddev as f64 * stddev as f64);
                let r = 4.0 * stddev as f64;
                ((a * x * x).exp() - (a * r * r).exp()).max(0.0)
            };
            let mut total = 0.0;
            for y in 0..30 {
                for x in 0..40 {
                    let want = g(x as f64 + 0.5 - px as f64) * g(y as f64 + 0.5 - py as f64);
                    let got = b.data[y * 40 + x];
                    assert!((got.w as f64 - want).abs() <= 1e-6 * want + 1e-12, "σ {stddev} ({x}, {y}): {} vs {want}", got.w);
                    assert!((got.z as f64 - 3.0 * want).abs() <= 3e-6 * want + 1e-12);
                    total += want;
                }
            }
            assert!(total > 0.5, "σ {stddev}: the footprint is empty");
        }
    }
}
