//! Piecewise-constant 1-D and 2-D distributions (pbrt-v4 §A.1, §A.5): the
//! importance sampling tables of environment maps.

use crate::geometry::Vec2;

#[derive(Clone, Debug)]
pub struct Distribution1D {
    pub func: Vec<f32>,
    cdf: Vec<f32>,
    pub integral: f32,
}

impl Distribution1D {
    pub fn new(func: Vec<f32>) -> Distribution1D {
        let n = func.len();
        let mut cdf = vec![0f32; n + 1];
        let mut acc = 0f64;
        for i in 0..n {
            acc += func[i].max(0.0) as f64 / n as f64;
            cdf[i + 1] = acc as f32;
        }
        let integral = acc as f32;
        if integral > 0.0 {
            for c in &mut cdf {
                *c /= integral;
            }
        } else {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f32 / n as f32;
            }
        }
        Distribution1D { func, cdf, integral }
    }

    /// (x in [0, 1), density, index).
    pub fn sample(&self, u: f32) -> (f32, f32, usize) {
        let n = self.func.len();
        let i = (self.cdf.partition_point(|&c| c <= u).max(1) - 1).min(n - 1);
        let w = self.cdf[i + 1] - self.cdf[i];
        let du = if w > 0.0 { (u - self.cdf[i]) / w } else { 0.5 };
        let pdf = if self.integral > 0.0 { self.func[i] / self.integral } else { 1.0 };
        (((i as f32 + du.clamp(0.0, 1.0)) / n as f32).min(1.0 - f32::EPSILON), pdf, i)
    }

    pub fn pdf(&self, x: f32) -> f32 {
        let n = self.func.len();
        let i = ((x * n as f32) as usize).min(n - 1);
        if self.integral > 0.0 { self.func[i] / self.integral } else { 1.0 }
    }
}

/// p(u, v) = p(v) p(u | v) over [0, 1]², rows along v.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    rows: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    /// `func` is row-major, `w` columns (u) by `h` rows (v).
    pub fn new(func: &[f32], w: usize, h: usize) -> Distribution2D {
        let rows: Vec<Distribution1D> = (0..h).map(|y| Distribution1D::new(func[y * w..(y + 1) * w].to_vec())).collect();
        let marginal = Distribution1D::new(rows.iter().map(|r| r.integral).collect());
        Distribution2D { rows, marginal }
    }
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (v, pv, row) = self.marginal.sample(u.y);
        let (x, pu, _) = self.rows[row].sample(u.x);
        (Vec2::new(x, v), pv * pu)
    }
    pub fn pdf(&self, p: Vec2) -> f32 {
        let h = self.rows.len();
        let row = ((p.y * h as f32) as usize).min(h - 1);
        self.marginal.pdf(p.y) * self.rows[row].pdf(p.x)
    }
}
