//! The film (`hdrfilm`) and reconstruction filters (`box`, `gaussian`):
//! each sample is splatted into every pixel within the filter radius with
//! the filter's weight, and a pixel is the weighted mean of its samples
//! (Mitsuba 3's ImageBlock). Tiles keep their own margins and are merged in
//! a fixed order, so an image does not depend on the thread count.

use crate::color::Rgb;

#[derive(Clone, Copy, Debug)]
pub enum Filter {
    /// One pixel (radius ½).
    Box,
    /// exp(−x²/2σ²) − exp(−r²/2σ²), r = 4σ (Mitsuba's default, σ = 0.5).
    Gaussian { stddev: f32 },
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
        match self {
            Filter::Box => if x.abs() <= 0.5 { 1.0 } else { 0.0 },
            Filter::Gaussian { stddev } => {
                let r = 4.0 * stddev;
                let a = -0.5 / (stddev * stddev);
                ((a * x * x).exp() - (a * r * r).exp()).max(0.0)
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

/// A rectangle of pixels with a margin for the filter footprint.
pub struct Block {
    pub x0: i64,
    pub y0: i64,
    pub w: usize,
    pub h: usize,
    pub sum: Vec<Rgb>,
    pub weight: Vec<f32>,
}

impl Block {
    pub fn new(x0: i64, y0: i64, w: usize, h: usize) -> Block {
        Block { x0, y0, w, h, sum: vec![Rgb::ZERO; w * h], weight: vec![0.0; w * h] }
    }

    /// Add a sample at film position (px, py) in pixels.
    pub fn put(&mut self, filter: &Filter, px: f32, py: f32, v: Rgb, film: &Film) {
        let v = if v.is_finite() { v } else { Rgb::ZERO };
        if let Filter::Box = filter {
            let (x, y) = (px.floor() as i64 - self.x0, py.floor() as i64 - self.y0);
            if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
                let k = y as usize * self.w + x as usize;
                self.sum[k] += v;
                self.weight[k] += 1.0;
            }
            return;
        }
        let r = filter.radius();
        let xa = ((px - r - 0.5).ceil() as i64).max(0);
        let xb = ((px + r - 0.5).floor() as i64).min(film.width as i64 - 1);
        let ya = ((py - r - 0.5).ceil() as i64).max(0);
        let yb = ((py + r - 0.5).floor() as i64).min(film.height as i64 - 1);
        let mut wx = [0f32; 16];
        for x in xa..=xb.min(xa + 15) {
            wx[(x - xa) as usize] = filter.eval(x as f32 + 0.5 - px);
        }
        for y in ya..=yb {
            let wy = filter.eval(y as f32 + 0.5 - py);
            if wy == 0.0 {
                continue;
            }
            let by = y - self.y0;
            if by < 0 || by as usize >= self.h {
                continue;
            }
            for x in xa..=xb.min(xa + 15) {
                let bx = x - self.x0;
                if bx < 0 || bx as usize >= self.w {
                    continue;
                }
                let w = wx[(x - xa) as usize] * wy;
                let k = by as usize * self.w + bx as usize;
                self.sum[k] += v * w;
                self.weight[k] += w;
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
                let (k, kf) = (y * self.w + x, fy as usize * full.w + fx as usize);
                full.sum[kf] += self.sum[k];
                full.weight[kf] += self.weight[k];
            }
        }
    }
}
