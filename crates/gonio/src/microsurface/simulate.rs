//! The virtual gonio-reflectometer: light from one incident direction falls
//! uniformly on a periodic tile of a height field; each ray bounces on the
//! facets until it leaves; its exit direction is histogrammed into
//! [`Grid`] bins, single scattering (one bounce) and multiple scattering
//! (two or more) apart. Facets are ideal mirrors (white, dielectric or
//! conductor Fresnel) or any gonio BSDF, sampled as pbrt's particle tracer
//! does (the BSDF's `sample` draws the outgoing direction from the incoming
//! one; gonio's reflection models are reciprocal, so the weight is the same).
//!
//! Estimator: the BRDF of a bin is (Σ weights of rays exiting in it) / (N π/n²).
//! With unit-weight rays (white mirrors) the count c of a bin is binomial,
//! so its standard deviation is √(c (1 − c/N)): the tolerance the tests use.

use super::grid::Grid;
use super::heightfield::HeightField;
use super::trace::{intersect, Trace};
use crate::bsdf::{Bsdf, Context, TransportMode};
use crate::color::Rgb;
use crate::fresnel;
use crate::geometry::{Frame, Vec2, Vec3};
use crate::sampling::Pcg32;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::Arc;

/// What a facet does with light.
#[derive(Clone, Debug)]
pub enum Facet {
    /// Ideal mirror reflecting everything.
    WhiteMirror,
    /// Mirror with dielectric Fresnel reflectance of relative IOR η (the rest is lost).
    DielectricMirror(f32),
    /// Mirror with conductor Fresnel reflectance (complex IOR η + ik per channel).
    ConductorMirror(Rgb, Rgb),
    /// Any BSDF (its reflection; transmission is lost: the field is opaque).
    Bsdf(Arc<dyn Bsdf>),
}

/// The measurement for one incident direction (or one texel of it).
#[derive(Clone, Debug)]
pub struct Histogram {
    pub grid: Grid,
    /// Summed exit weight per bin, single and multiple scattering.
    pub single: Vec<[f64; 3]>,
    pub multi: Vec<[f64; 3]>,
    /// Unweighted counts per bin (for the binomial noise estimate).
    pub count_single: Vec<u64>,
    pub count_multi: Vec<u64>,
    pub rays: u64,
    /// Fraction of the tile this histogram covers (1 / texels): its share of the irradiance.
    pub area: f64,
    /// Rays lost to the bounce limit or to numerical leaks.
    pub lost: u64,
    /// Largest number of bounces seen.
    pub max_bounces_seen: u32,
}

impl Histogram {
    pub fn new(grid: Grid) -> Histogram {
        let c = grid.cells();
        Histogram { grid, single: vec![[0.0; 3]; c], multi: vec![[0.0; 3]; c], count_single: vec![0; c], count_multi: vec![0; c], rays: 0, area: 1.0, lost: 0, max_bounces_seen: 0 }
    }
    fn merge(mut self, o: Histogram) -> Histogram {
        for k in 0..self.single.len() {
            for c in 0..3 {
                self.single[k][c] += o.single[k][c];
                self.multi[k][c] += o.multi[k][c];
            }
            self.count_single[k] += o.count_single[k];
            self.count_multi[k] += o.count_multi[k];
        }
        self.rays += o.rays;
        self.lost += o.lost;
        self.max_bounces_seen = self.max_bounces_seen.max(o.max_bounces_seen);
        self
    }
    /// BRDF estimate per bin (single, multiple).
    pub fn brdf(&self) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let s = 1.0 / (self.rays.max(1) as f64 * self.area * self.grid.proj_solid_angle());
        let conv = |v: &Vec<[f64; 3]>| v.iter().map(|x| [(x[0] * s) as f32, (x[1] * s) as f32, (x[2] * s) as f32]).collect();
        (conv(&self.single), conv(&self.multi))
    }
    /// Fraction of the incident power leaving by single and by multiple scattering.
    pub fn energy(&self) -> ([f64; 3], [f64; 3]) {
        let n = self.rays.max(1) as f64 * self.area;
        let tot = |v: &Vec<[f64; 3]>| {
            let mut a = [0.0; 3];
            for x in v {
                for c in 0..3 {
                    a[c] += x[c] / n;
                }
            }
            a
        };
        (tot(&self.single), tot(&self.multi))
    }
}

/// Where and how a ray left the surface.
struct Exit {
    dir: Vec3,
    weight: Rgb,
    bounces: u32,
    /// Where the exit ray crosses the reference plane z = z_ref (tile coordinates).
    x: f64,
    y: f64,
}

/// Trace one ray arriving from `wi` through (x, y) of the reference plane.
fn trace_one(hf: &HeightField, facet: &Facet, wi: Vec3, x: f64, y: f64, z_ref: f64, max_bounces: u32, rng: &mut Pcg32) -> Option<Exit> {
    let w = wi.as_dvec3();
    let start = (hf.hmax as f64 + 1.0 - z_ref) / w.z;
    let mut o = DVec3::new(x, y, z_ref) + w * start;
    let nn = hf.n as f64;
    o.x = o.x.rem_euclid(nn);
    o.y = o.y.rem_euclid(nn);
    let mut d = -w;
    let mut weight = Rgb::ONE;
    let mut skip = None;
    let mut bounces = 0u32;
    loop {
        match intersect(hf, o, d, skip) {
            Trace::Escaped => {
                if bounces == 0 {
                    return None; // cannot happen for a downward ray: counted lost
                }
                let t = (z_ref - o.z) / d.z;
                let p = o + d * t;
                return Some(Exit { dir: d.as_vec3().normalize(), weight, bounces, x: p.x.rem_euclid(nn), y: p.y.rem_euclid(nn) });
            }
            Trace::Lost => return None,
            Trace::Hit(h) => {
                bounces += 1;
                if bounces > max_bounces {
                    return None;
                }
                let cos_in = -d.dot(h.n);
                if cos_in <= 0.0 {
                    return None; // hit from below: a numerical leak
                }
                let nd = match facet {
                    Facet::WhiteMirror => d + h.n * (2.0 * cos_in),
                    Facet::DielectricMirror(eta) => {
                        weight *= fresnel::dielectric(cos_in as f32, *eta).0;
                        d + h.n * (2.0 * cos_in)
                    }
                    Facet::ConductorMirror(eta, k) => {
                        weight *= Rgb::from(fresnel::conductor_rgb(cos_in as f32, *eta, *k));
                        d + h.n * (2.0 * cos_in)
                    }
                    Facet::Bsdf(b) => {
                        let frame = Frame::from_normal_tangent(h.n.as_vec3(), Vec3::X);
                        let win = frame.to_local((-d).as_vec3());
                        let uv = Vec2::new((h.p.x.rem_euclid(nn) / nn) as f32, (h.p.y.rem_euclid(nn) / nn) as f32);
                        let ctx = Context { mode: TransportMode::Importance, uv };
                        let s = b.sample(&ctx, win, rng.next_vec3())?;
                        if s.wi.z <= 0.0 {
                            return None;
                        }
                        weight *= s.weight;
                        frame.to_world(s.wi).as_dvec3()
                    }
                };
                if weight.max_element() <= 0.0 {
                    return None;
                }
                d = nd.normalize();
                o = h.p;
                skip = Some(h.tri);
            }
        }
    }
}

/// Simulation settings.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    pub rays: u64,
    pub max_bounces: u32,
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings { rays: 1_000_000, max_bounces: 100, seed: 1 }
    }
}

/// The reference plane: the mean height.
pub fn reference_height(hf: &HeightField) -> f64 {
    hf.h.iter().map(|&x| x as f64).sum::<f64>() / hf.h.len() as f64
}

/// Measure the outgoing distribution for light from `wi` (local, z > 0),
/// over the whole tile, into `grid`.
pub fn simulate(hf: &HeightField, facet: &Facet, wi: Vec3, grid: Grid, s: Settings) -> Histogram {
    let mut hs = simulate_texels(hf, facet, wi, grid, 1, 1, s);
    hs.pop().expect("one texel")
}

/// As [`simulate`], with exits attributed to `nu × nv` texels by where the
/// exit ray crosses the reference plane (what a viewer sees at that point).
/// Returns texel histograms, index tv · nu + tu; each holds all rays of the tile
/// and its area fraction, so its BRDF estimate is per texel area.
pub fn simulate_texels(hf: &HeightField, facet: &Facet, wi: Vec3, grid: Grid, nu: usize, nv: usize, s: Settings) -> Vec<Histogram> {
    let wi = wi.normalize();
    let z_ref = reference_height(hf);
    const CHUNK: u64 = 8192;
    let chunks = s.rays.div_ceil(CHUNK);
    let nn = hf.n as f64;
    let texels = nu * nv;
    let empty = || (0..texels).map(|_| Histogram::new(grid)).collect::<Vec<_>>();
    let mut out = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut rng = Pcg32::new(s.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(c), c.wrapping_add(s.seed << 20));
            let mut hs = empty();
            let count = CHUNK.min(s.rays - c * CHUNK);
            let mut lost = 0;
            for _ in 0..count {
                let (x, y) = (rng.next_f64() * nn, rng.next_f64() * nn);
                match trace_one(hf, facet, wi, x, y, z_ref, s.max_bounces, &mut rng) {
                    Some(e) => {
                        let tu = ((e.x / nn * nu as f64) as usize).min(nu - 1);
                        let tv = ((e.y / nn * nv as f64) as usize).min(nv - 1);
                        let h = &mut hs[tv * nu + tu];
                        let b = grid.cell(e.dir);
                        let (acc, cnt) = if e.bounces == 1 { (&mut h.single, &mut h.count_single) } else { (&mut h.multi, &mut h.count_multi) };
                        for ch in 0..3 {
                            acc[b][ch] += e.weight[ch] as f64;
                        }
                        cnt[b] += 1;
                        h.max_bounces_seen = h.max_bounces_seen.max(e.bounces);
                    }
                    None => lost += 1,
                }
            }
            hs[0].lost += lost;
            for h in hs.iter_mut() {
                h.rays += count;
            }
            hs
        })
        .reduce(empty, |a, b| a.into_iter().zip(b).map(|(x, y)| x.merge(y)).collect());
    // A texel covers 1/texels of the tile: its share of the irradiance.
    for h in out.iter_mut() {
        h.area = 1.0 / texels as f64;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_mirrors_conserve_energy() {
        let hf = HeightField::gaussian(128, 0.8, 4.0, 3).unwrap();
        let h = simulate(&hf, &Facet::WhiteMirror, Vec3::new(0.7f32.sin(), 0.0, 0.7f32.cos()), Grid::new(8), Settings { rays: 100_000, max_bounces: 100, seed: 2 });
        let (s, m) = h.energy();
        assert_eq!(h.rays, 100_000);
        assert!(h.lost <= 20, "lost {}", h.lost);
        assert!((s[0] + m[0] - 1.0).abs() <= 2e-4, "{s:?} {m:?}");
        assert!(m[0] > 0.01, "rough mirrors scatter more than once: {m:?}");
    }
}
