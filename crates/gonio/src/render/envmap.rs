//! Mitsuba's `envmap`: a latitude-longitude environment map (EXR, Radiance
//! HDR or PNG) around the scene. Direction ↔ (u, v) as Mitsuba 3:
//! u = atan2(d.x, −d.z)/2π, v = acos(d.y)/π in the emitter's frame
//! (`to_world`); bilinear lookup, texel-centred in φ (periodic), corner-aligned
//! in θ. Importance sampled by luminance × sin θ, piecewise constant on the
//! pixel grid: each cell weighted by the exact mean of the bilinear
//! lookup's luminance over the cell and the mean of sin θ over its rows
//! (the density matches the radiance closely, and is positive wherever
//! radiance is). Texels are held as [`Texels`] (half floats when lossless);
//! a light sample's radiance can be looked up after its shadow ray
//! ([`Envmap::sample_direction`], [`Envmap::prefetch_radiance`],
//! [`Envmap::radiance`]), so that occluded samples never read it.

use super::distribution::Distribution2D;
use super::image::Image;
use super::texels::Texels;
use super::transform::Transform;
use crate::color::{luminance, Rgb};
use crate::geometry::{Vec2, Vec3};
use std::f32::consts::{PI, TAU};

#[derive(Debug)]
pub struct Envmap {
    pub texels: Texels,
    pub scale: f32,
    pub to_world: Transform,
    dist: Distribution2D,
}

/// ∫ from −∞ to t of the hat max(0, 1 − |x|): the bilinear weight's antiderivative.
fn hat_integral(t: f64) -> f64 {
    if t <= -1.0 {
        0.0
    } else if t <= 0.0 {
        0.5 * (t + 1.0) * (t + 1.0)
    } else if t <= 1.0 {
        1.0 - 0.5 * (1.0 - t) * (1.0 - t)
    } else {
        1.0
    }
}

impl Envmap {
    pub fn new(image: Image, scale: f32, to_world: Transform) -> Envmap {
        let (w, h) = (image.width, image.height);
        // Cell (i, j) covers u ∈ [i/w, (i+1)/w), v ∈ [j/h, (j+1)/h): in texel
        // coordinates x ∈ [i − ½, i + ½) (the mean bilinear weights of
        // columns i − 1, i, i + 1 are ⅛, ¾, ⅛) and y ∈ [j, j + 1)·(h − 1)/h.
        let lum: Vec<f32> = image.data.iter().map(|&c| luminance(c).max(0.0)).collect();
        let mut func = vec![0f32; w * h];
        let mut row_lum = vec![0f32; w];
        for j in 0..h {
            let (v0, v1) = (j as f64 / h as f64, (j + 1) as f64 / h as f64);
            let sin_mean = (((v0 * std::f64::consts::PI).cos() - (v1 * std::f64::consts::PI).cos()) / ((v1 - v0) * std::f64::consts::PI)) as f32;
            let (y0, y1) = (v0 * (h - 1) as f64, v1 * (h - 1) as f64);
            row_lum.iter_mut().for_each(|x| *x = 0.0);
            for r in (y0.floor() as usize)..=((y1.ceil() as usize).min(h - 1)) {
                let wy = (hat_integral(y1 - r as f64) - hat_integral(y0 - r as f64)) / (y1 - y0);
                if wy > 0.0 {
                    for (acc, l) in row_lum.iter_mut().zip(&lum[r * w..(r + 1) * w]) {
                        *acc += wy as f32 * l;
                    }
                }
            }
            for i in 0..w {
                let m = 0.125 * row_lum[(i + w - 1) % w] + 0.75 * row_lum[i] + 0.125 * row_lum[(i + 1) % w];
                func[j * w + i] = m * sin_mean;
            }
        }
        let dist = Distribution2D::new(&func, w, h);
        Envmap { texels: Texels::new(&image), scale, to_world, dist }
    }

    /// (u, v) of a world direction, and sin θ there (from the direction: √(1 − y²), not a sine of the angle).
    fn uv_of(&self, d_world: Vec3) -> (Vec2, f32) {
        let d = self.to_world.inv_vector(d_world).normalize_or_zero();
        let u = d.x.atan2(-d.z) / TAU;
        let y = d.y.clamp(-1.0, 1.0);
        (Vec2::new(u - super::floor(u), y.acos() / PI), (1.0 - y * y).max(0.0).sqrt())
    }

    fn dir_of(&self, uv: Vec2) -> (Vec3, f32) {
        let (theta, phi) = (uv.y * PI, uv.x * TAU);
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        (self.to_world.vector(Vec3::new(sp * st, ct, -cp * st)).normalize_or_zero(), st)
    }

    /// The bilinear lookup's texels: (x0, x1, y0, y1) and weights (fx, fy).
    #[inline(always)]
    fn footprint(&self, uv: Vec2) -> (usize, usize, usize, usize, f32, f32) {
        let (w, h) = (self.texels.width, self.texels.height);
        let x = uv.x * w as f32 - 0.5;
        let y = uv.y.clamp(0.0, 1.0) * (h - 1) as f32;
        let (x0, y0) = (super::floor(x), super::floor(y));
        // x0 ≥ −1 for u in [0, 1]: wrap without a division where it can.
        let xi = if x0 >= 0.0 && (x0 as usize) < w { x0 as usize } else { (x0 as i64).rem_euclid(w as i64) as usize };
        let x1 = if xi + 1 == w { 0 } else { xi + 1 };
        let yi = (y0 as usize).min(h - 1);
        let y1 = (yi + 1).min(h - 1);
        (xi, x1, yi, y1, x - x0, y - y0)
    }

    fn lookup(&self, uv: Vec2) -> Rgb {
        let (xi, x1, yi, y1, fx, fy) = self.footprint(uv);
        let g = |a: usize, b: usize| self.texels.get(a, b);
        ((g(xi, yi) * (1.0 - fx) + g(x1, yi) * fx) * (1.0 - fy) + (g(xi, y1) * (1.0 - fx) + g(x1, y1) * fx) * fy) * self.scale
    }

    /// Radiance arriving from direction `d` (world, pointing away from the scene).
    pub fn eval(&self, d: Vec3) -> Rgb {
        self.lookup(self.uv_of(d).0)
    }

    /// Start loading what `sample(u)` will read (its table entry).
    #[inline]
    pub fn prefetch_sample(&self, u: Vec2) {
        self.dist.prefetch(u);
    }

    /// (direction, radiance, solid-angle pdf).
    pub fn sample(&self, u: Vec2) -> Option<(Vec3, Rgb, f32)> {
        let (d, uv, pdf) = self.sample_direction(u)?;
        Some((d, self.radiance(uv), pdf))
    }

    /// `sample` without the radiance: (direction, its (u, v) for [`Envmap::radiance`], solid-angle pdf).
    pub fn sample_direction(&self, u: Vec2) -> Option<(Vec3, Vec2, f32)> {
        let (uv, pdf_uv) = self.dist.sample(u);
        let (d, st) = self.dir_of(uv);
        if st <= 0.0 || pdf_uv <= 0.0 {
            return None;
        }
        Some((d, uv, pdf_uv / (2.0 * PI * PI * st)))
    }

    /// The radiance at (u, v), as `eval` of the direction there.
    #[inline]
    pub fn radiance(&self, uv: Vec2) -> Rgb {
        self.lookup(uv)
    }

    /// Start loading the texels `radiance(uv)` reads (both rows).
    #[inline]
    pub fn prefetch_radiance(&self, uv: Vec2) {
        let (xi, _, yi, y1, _, _) = self.footprint(uv);
        self.texels.prefetch(xi, yi);
        self.texels.prefetch(xi, y1);
    }

    pub fn pdf(&self, d: Vec3) -> f32 {
        let (uv, st) = self.uv_of(d);
        self.pdf_uv(uv, st)
    }

    /// `eval` and `pdf` together (one direction → (u, v) conversion).
    pub fn eval_pdf(&self, d: Vec3) -> (Rgb, f32) {
        let (uv, st) = self.uv_of(d);
        (self.lookup(uv), self.pdf_uv(uv, st))
    }

    /// The density at (u, v), where sin θ = `st`.
    fn pdf_uv(&self, uv: Vec2, st: f32) -> f32 {
        if st <= 0.0 {
            return 0.0;
        }
        self.dist.pdf(uv) / (2.0 * PI * PI * st)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{square_to_uniform_sphere, Pcg32};

    /// 64 × 32: a dim sky, a black band (zero radiance) and a small bright sun near the pole.
    fn sky() -> Envmap {
        let (w, h) = (64, 32);
        let mut img = Image::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let c = if (12..16).contains(&y) { Rgb::ZERO } else { Rgb::new(0.2 + 0.01 * x as f32, 0.3, 0.1 + 0.02 * y as f32) };
                img.data[y * w + x] = c;
            }
        }
        img.data[2 * w + 40] = Rgb::new(40.0, 30.0, 20.0);
        let m = glam::Mat4::from_rotation_x(0.4) * glam::Mat4::from_rotation_y(-1.1);
        Envmap::new(img, 2.0, Transform::new(m).unwrap())
    }

    #[test]
    fn sampling_matches_pdf_and_radiance() {
        let e = sky();
        let mut rng = Pcg32::new(17, 3);
        let n = 200_000;
        let (mut is_est, mut uni_est, mut pdf_int, mut off) = (Rgb::ZERO, Rgb::ZERO, 0f64, 0);
        for _ in 0..n {
            let (d, value, pdf) = e.sample(rng.next_vec2()).expect("a sample");
            // The density and radiance at the sampled direction are what eval/pdf report there
            // (but for directions that round into the neighbouring cell on the way back).
            let (v2, p2) = e.eval_pdf(d);
            if (pdf - p2).abs() > 1e-3 * pdf || (value - v2).abs().max_element() > 1e-3 * value.max_element() + 1e-6 {
                off += 1;
            }
            is_est += value / pdf;
            let w = square_to_uniform_sphere(rng.next_vec2());
            uni_est += e.eval(w) * (4.0 * PI);
            pdf_int += e.pdf(w) as f64 * 4.0 * std::f64::consts::PI;
        }
        assert!(off < n / 500, "{off} of {n} samples disagree with eval_pdf");
        // The density integrates to 1; importance and uniform sampling estimate the same irradiance integral.
        assert!((pdf_int / n as f64 - 1.0).abs() < 0.01, "∫pdf = {}", pdf_int / n as f64);
        let (a, b) = (is_est / n as f32, uni_est / n as f32);
        assert!(((a - b) / b).abs().max_element() < 0.03, "{a} vs {b}");
    }
}
