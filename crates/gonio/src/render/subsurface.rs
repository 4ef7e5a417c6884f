//! The renderer's subsurface step for the `subsurface` material: from the
//! point where light enters, find where it leaves, by probe rays (pbrt-v3
//! §15.4, King et al. 2013). A radius drawn from the dipole profile and a
//! projection axis (the shading normal with probability ½, each tangent ¼)
//! give a probe segment through the surface; every intersection of the
//! segment with the same shape is a candidate, one is chosen uniformly; its
//! density is the sum over the three axes and channels
//! ([`Dipole::pdf_exit`]) over the number of candidates. The returned weight
//! R_d(|p_o − p_i|) / pdf is dimensionless (both per mm²).

use super::ray::Ray;
use super::scene::Scene;
use super::shape::Interaction;
use crate::bssrdf::Dipole;
use crate::color::Rgb;
use crate::sampling::Pcg32;

/// Where the light leaves, and the throughput factor of the move.
pub struct Exit {
    pub it: Interaction,
    pub weight: Rgb,
}

/// Most candidates gathered along one probe segment.
const MAX_HITS: usize = 16;

pub fn exit(scene: &Scene, it: &Interaction, dipole: &Dipole, scale: f32, rng: &mut Pcg32) -> Option<Exit> {
    let p_mm = it.p * scale;
    let probe = dipole.sample_probe(p_mm, &it.frame, rng.next_f32(), [rng.next_f32(), rng.next_f32()])?;
    let (a, b) = (probe.p0 / scale, probe.p1 / scale);
    let seg = b - a;
    let len = seg.length();
    if !(len > 0.0) {
        return None;
    }
    let d = seg / len;
    let mut hits: Vec<Interaction> = Vec::new();
    let (mut o, mut remaining) = (a, len);
    while hits.len() < MAX_HITS && remaining > 0.0 {
        let Some(h) = scene.intersect(&Ray { o, d, tmax: remaining }) else { break };
        if h.shape == it.shape {
            hits.push(h);
        }
        let eps = 1e-4 * h.p.abs().max_element().max(1.0);
        let adv = h.t + eps;
        o += d * adv;
        remaining -= adv;
    }
    if hits.is_empty() {
        return None;
    }
    let k = ((rng.next_f32() * hits.len() as f32) as usize).min(hits.len() - 1);
    let h = hits[k];
    let pdf = dipole.pdf_exit(p_mm, &it.frame, h.p * scale, h.frame.n) / hits.len() as f32;
    if !(pdf > 0.0) {
        return None;
    }
    let r = (h.p - it.p).length() * scale;
    let weight = dipole.rd(r) / pdf;
    if !weight.is_finite() {
        return None;
    }
    Some(Exit { it: h, weight })
}
