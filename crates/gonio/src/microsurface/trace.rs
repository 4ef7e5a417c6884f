//! Ray / height-field intersection: a 2-D DDA (Amanatides & Woo 1987) over
//! the grid cells the ray crosses, two triangles per cell (Möller &
//! Trumbore 1997), periodic in x and y, in f64. A cell is skipped when the
//! ray passes above its highest vertex; the walk ends when an upward ray
//! rises above the highest vertex of the field.

use super::heightfield::HeightField;
use glam::DVec3;

#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f64,
    pub p: DVec3,
    /// Upward unit facet normal.
    pub n: DVec3,
    /// Triangle id: 2 · cell + k.
    pub tri: u32,
}

pub enum Trace {
    Hit(Hit),
    Escaped,
    /// Numerical leak (the ray slipped below the field); counted as lost.
    Lost,
}

#[inline]
fn tri_hit(o: DVec3, d: DVec3, p0: DVec3, p1: DVec3, p2: DVec3) -> Option<f64> {
    let e1 = p1 - p0;
    let e2 = p2 - p0;
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-14 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - p0;
    let u = tv.dot(pv) * inv;
    if !(-1e-9..=1.0 + 1e-9).contains(&u) {
        return None;
    }
    let q = tv.cross(e1);
    let v = d.dot(q) * inv;
    if v < -1e-9 || u + v > 1.0 + 1e-9 {
        return None;
    }
    Some(e2.dot(q) * inv)
}

/// The first triangle hit by o + t d (t > `TMIN`), other than `skip`.
pub fn intersect(hf: &HeightField, o: DVec3, d: DVec3, skip: Option<u32>) -> Trace {
    const TMIN: f64 = 1e-7;
    let n = hf.n as i64;
    let (hmin, hmax) = (hf.hmin as f64, hf.hmax as f64);
    let mut ix = o.x.floor() as i64;
    let mut iy = o.y.floor() as i64;
    let (step_x, step_y) = (if d.x > 0.0 { 1 } else { -1 }, if d.y > 0.0 { 1 } else { -1 });
    let inf = f64::INFINITY;
    let (dt_x, dt_y) = (if d.x != 0.0 { 1.0 / d.x.abs() } else { inf }, if d.y != 0.0 { 1.0 / d.y.abs() } else { inf });
    let mut tmax_x = if d.x > 0.0 { ((ix + 1) as f64 - o.x) / d.x } else if d.x < 0.0 { (ix as f64 - o.x) / d.x } else { inf };
    let mut tmax_y = if d.y > 0.0 { ((iy + 1) as f64 - o.y) / d.y } else if d.y < 0.0 { (iy as f64 - o.y) / d.y } else { inf };
    let mut t_enter = 0.0f64;
    for _ in 0..1_000_000 {
        let t_exit = tmax_x.min(tmax_y);
        let z0 = o.z + d.z * t_enter;
        let z1 = if t_exit.is_finite() { o.z + d.z * t_exit } else if d.z > 0.0 { inf } else { -inf };
        let (ci, cj) = (ix.rem_euclid(n) as usize, iy.rem_euclid(n) as usize);
        let cell = cj * hf.n + ci;
        if z0.min(z1) <= hf.cell_max[cell] as f64 + 1e-9 {
            let (x0, y0) = (ix as f64, iy as f64);
            let v = |a: usize, b: usize| DVec3::new(x0 + a as f64, y0 + b as f64, hf.at(ci + a, cj + b) as f64);
            let mut best: Option<(f64, u32)> = None;
            for k in 0..2 {
                let id = (cell * 2 + k) as u32;
                if Some(id) == skip {
                    continue;
                }
                let [a, b, c] = HeightField::triangle(ci, cj, k).map(|(p, q)| v(p, q));
                if let Some(t) = tri_hit(o, d, a, b, c) {
                    if t > TMIN && best.is_none_or(|(bt, _)| t < bt) {
                        best = Some((t, id));
                    }
                }
            }
            if let Some((t, id)) = best {
                let (sx, sy) = hf.slopes(ci, cj, id as usize % 2);
                let nrm = DVec3::new(-sx as f64, -sy as f64, 1.0).normalize();
                return Trace::Hit(Hit { t, p: o + d * t, n: nrm, tri: id });
            }
        }
        if d.z > 0.0 && z1 > hmax {
            return Trace::Escaped;
        }
        if z1 < hmin - 1e-6 || !t_exit.is_finite() {
            return if d.z > 0.0 { Trace::Escaped } else { Trace::Lost };
        }
        if tmax_x < tmax_y {
            ix += step_x;
            t_enter = tmax_x;
            tmax_x += dt_x;
        } else {
            iy += step_y;
            t_enter = tmax_y;
            tmax_y += dt_y;
        }
    }
    Trace::Lost
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_a_flat_field_where_expected() {
        let hf = HeightField::flat(16);
        let d = DVec3::new(0.3, -0.2, -0.9).normalize();
        let o = DVec3::new(5.5, 7.25, 0.0) - d * 3.0;
        match intersect(&hf, o, d, None) {
            Trace::Hit(h) => {
                assert!((h.p - DVec3::new(5.5, 7.25, 0.0)).length() < 1e-9 && (h.t - 3.0).abs() < 1e-9);
                assert!((h.n - DVec3::Z).length() < 1e-12);
            }
            _ => panic!("missed"),
        }
        assert!(matches!(intersect(&hf, DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.6, 0.0, 0.8), Some(0)), Trace::Escaped));
    }
}
